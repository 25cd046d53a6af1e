#pragma once
/// \file validator.h
/// \brief `thermocal validate`: hysteresis and residual validation of a model on chamber logs.
///
/// Pipeline per log (Validator::AddLog): Compensate() (compensate.h, the same path as
/// `thermocal compensate`), LogModelInputs::Smoothed() (model_inputs.h) for each channel's
/// temperature source (the smoothed temperature the model sees is the binning temperature),
/// SegmentLog() on that source (heating / cooling / soak label per row), then
/// models::AnalyseHysteresis() on the compensated residual and on the raw signal (centred: its mean
/// removed), the log's metrics (LogMetricValues, metrics.h) and the Allan deviation of the
/// compensated residual over the soaks (AnalyseSoakAllan, soak_allan.h: every soak segment one
/// contiguous piece, cut again at gaps; a log with no usable soak keeps the reason). Channels whose
/// temperature source is "lag" see the lag-predicted sensor temperature (PredictSensorTemperature
/// of model.json's lag block, lag_io.h), which is then also what is segmented and binned. Logs are
/// processed one at a time; only the analyses and decimated plot series are kept.
///
/// Channel-level metrics over several logs are the WORST over the logs (MetricDef::worse: the
/// largest value, the smallest for improvement factors), with the log they come from; the per-log
/// numbers are in the report. Repeatability (models::AnalyseRepeatability) needs at least two logs.
/// Verdicts: the spec's limits (spec.h) on the channel's metrics. A model with the accelerometer
/// triad adds the triad's checks per static position (triad_validate.h; reported, not judged by
/// the spec).

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/log.h"
#include "chamber/reader.h"
#include "chamber/segmentation.h"
#include "compensate.h"
#include "gyro_validate.h"
#include "metrics.h"
#include "model_io.h"
#include "soak_allan.h"
#include "spec.h"
#include "thermal_models/hysteresis.h"
#include "triad_validate.h"

namespace thermocal::cli {

struct ValidateOptions {
  models::HysteresisOptions hysteresis;
  /// Segmentation thresholds; `temperature` is overridden by each channel's temperature source.
  chamber::SegmentationOptions segmentation;
  CompensateOptions compensate;
  SoakAllanOptions allan;  ///< the Allan deviation of the soaks (soak_allan.h)
  /// Columns of the x axis for the min/max decimation of what is drawn (plot_decimation.h): at
  /// most 2 points per column and branch reach the SVG. The time plot gets plot_columns (its
  /// plot area is about 463 px of the 900 px SVG: about one column per pixel), each half of the
  /// offset-against-temperature plot (about 345 px) 3/4 of it.
  std::size_t plot_columns = 480;
  std::size_t plot_blocks = 600;  ///< block means kept per channel and log (time plot)
  /// Whether to build the plots' series (ChannelLogResult::plot: report.html's only; false for
  /// `--no-html`, where the series stay empty and the rows are not decimated for them).
  bool plots = true;
  /// A streamed log (validate_stream.h): the most first differences held per channel and kind
  /// (soak, all) for the noise sigma (models::StridedSample): 2^20, 8 MB each, exact up to about
  /// 1 M rows (2.9 h at 100 Hz), an evenly thinned sample beyond.
  std::size_t stream_sample_cap = std::size_t{1} << 20;
  bool IsValid(std::string* why) const;
};

/// One drawn series: the points kept by the min/max decimation (plot_decimation.h) and their
/// x column (a skipped column breaks the drawn line).
struct DrawnSeries {
  std::vector<double> x, y;
  std::vector<std::size_t> column;
};

/// Decimated series of one channel and log for the plots. The drawn series are per branch,
/// indexed by BranchSlot (heating, cooling, soak), decimated over the x range of all rows.
struct PlotSeries {
  std::array<DrawnSeries, 3> raw_vs_temp;          ///< raw (centred) against temperature
  std::array<DrawnSeries, 3> compensated_vs_temp;  ///< compensated against temperature
  std::array<DrawnSeries, 3> compensated_vs_time;  ///< compensated against time [s]
  double time0_s = 0.0;                            ///< time of the first row
  // block means over consecutive rows
  std::vector<double> block_time_s, block_temp_c, block_compensated;
};

struct ChannelLogResult {
  std::size_t log = 0;  ///< index into ValidationResult::logs
  models::HysteresisAnalysis compensated, raw;
  double raw_centre = 0.0;  ///< mean of the raw signal, subtracted before the raw analysis
  MetricValues values;      ///< this log's metrics (the per-log rows of kMetrics)
  SoakAllan allan;          ///< Allan deviation of the compensated residual on the soaks
  PlotSeries plot;
};

struct ChannelResult {
  chamber::Column channel = chamber::Column::kGyroX;
  TemperatureSource source = TemperatureSource::kSensor;
  std::vector<ChannelLogResult> logs;
  std::optional<models::Repeatability> repeatability;  ///< with >= 2 logs
  MetricValues values;                                 ///< channel level (worst over logs)
  std::map<std::string, std::size_t> worst_log;        ///< metric -> log index it came from
  LimitSet limits;
  std::vector<LimitCheck> checks;
  Verdict verdict = Verdict::kNoSpec;
  /// The model's trust (model.json; thermal_models/trust.h): "poor" = the offset does not follow
  /// the temperature. The metric MetricId::kTrust is 1 (good) or 0 (poor) for a spec's
  /// "trust": "good".
  models::Trust trust = models::Trust::kGood;
  std::vector<std::string> trust_reasons;
};

/// The slot of a branch in PlotSeries' arrays: 0 heating, 1 cooling, 2 soak.
inline std::size_t BranchSlot(models::Branch b) {
  return b == models::Branch::kHeating ? 0 : b == models::Branch::kCooling ? 1 : 2;
}

struct LogSummary {
  nlohmann::json read_report;  ///< chamber::ToJson(ReadReport): path, sha256, skipped lines, gaps
  std::size_t rows = 0, rows_clamped = 0;
  std::size_t heating_rows = 0, cooling_rows = 0, soak_rows = 0;  ///< on the first source used
  std::size_t segments = 0;
  std::vector<chamber::Column> not_in_log;  ///< fitted channels missing from this log
  double temp_min_c = 0.0, temp_max_c = 0.0;
  /// A triad model (a turned unit): rows outside every static position (turns, settling), left
  /// out of the channels' analyses as the fit left them out; 0 otherwise.
  std::size_t rows_not_static = 0;
};

struct ValidationResult {
  std::vector<ChannelResult> channels;  ///< canonical order
  std::vector<LogSummary> logs;
  Verdict overall = Verdict::kNoSpec;
  bool has_spec = false;
  /// With a triad model: per position |a| − g and the same-orientation angles (triad_validate.h).
  std::optional<TriadValidation> triad;
  /// With a triad model and the three gyros: the gyro position residuals (gyro_validate.h).
  std::optional<GyroValidation> gyro;
  /// The triad metrics (triad_metrics.h, "<group>.<key>"; NaN when not measurable), the spec's
  /// triad checks and their verdict (kNoSpec without triad limits); part of `overall`.
  MetricValues triad_values;
  std::vector<LimitCheck> triad_checks;
  Verdict triad_verdict = Verdict::kNoSpec;
};

/// Accumulates logs one at a time, then evaluates the spec.
class Validator {
 public:
  /// Throws std::invalid_argument for invalid options.
  Validator(const ModelFile& model, const ValidateOptions& options);
  /// Compensates and analyses one log. Throws chamber::InputError (missing temperature column, no
  /// fitted channel in the log, too few rows).
  void AddLog(const chamber::ChamberLog& log);
  /// The same for the regular file `path` read in streamed passes (validate_stream.h, where the
  /// results may differ). Throws WholeLogNeeded (fit_pipeline.h; nothing was added: the caller
  /// reads it whole), chamber::UnlistedGapsError (the same) and chamber::InputError as AddLog and
  /// chamber::StreamLog. `read_log`, when given, receives the log without rows (metadata, report)
  /// for the read notes.
  void AddFile(const std::string& path, const chamber::ReadOptions& read,
               chamber::ChamberLog* read_log = nullptr);
  /// Channel metrics over the logs, repeatability, verdicts. `spec` may be null (verdict "no
  /// spec"). Throws chamber::InputError when no log was added.
  ValidationResult Finish(const Spec* spec) const;

 private:
  /// A triad model's checks of log `log_index`: its positions and their row sums (position_sums.h;
  /// `gyros`: the sums hold the three gyros raw and compensated) to triad_ and gyro_.
  void AddPositionChecks(const chamber::PositionAnalysis& positions,
                         const std::vector<PositionRowSums>& sums, bool gyros,
                         std::size_t log_index);

  const ModelFile& model_;
  ValidateOptions options_;
  std::vector<LogSummary> logs_;
  std::map<chamber::Column, std::vector<ChannelLogResult>> per_channel_;
  std::optional<TriadValidation> triad_;
  std::optional<GyroValidation> gyro_;
};

}  // namespace thermocal::cli
