#pragma once
/// \file fit_stream.h
/// \brief `thermocal fit` of one regular file without holding its rows (issue 14): the log is read
/// in streamed passes (log_passes.h) and FitLogs (fit_pipeline.h) is given its decimated form and
/// a StreamedRows for the rest.
///
/// One parse (log_passes.h SurveyLog, the rows spilled: chamber/log_spill.h) that also decimates,
/// then replays of the spilled rows (ReplayLog):
/// 1. the parse: the survey (the read report: gaps, so the break rows; the columns, the
///    metadata) and, as the rows are parsed, the decimation: every column's mean over blocks of
///    consecutive rows less than block_s (1 s) apart, never across a gap (a block also starts
///    after every gap candidate of the read, chamber/src/time_steps.h, since the gaps are known
///    only at the end; a log sampled at 1 Hz or slower keeps one row per block: its decimated form
///    is the log itself), every column's totals (ColumnTotals: `check`'s statistics), and the
///    window statistics of every temperature column (chamber::WindowStats:
///    ChooseDerivativeWindow's, exactly). FitLogs finds the static positions and the segments on
///    the decimated rows;
/// 2.–3. motion rejection and reduction (models::MotionReductionStream: 2 passes with motion
///    rejection, rarely 3, 1 without; the first pass's deviations kept in a chamber::SpillFile
///    for the others), the model's T and dT/dt smoothed in the last
///    (chamber::SmoothDerivativeStream: the whole-log smoothing's doubles).
///
/// The same observations as the whole-log path for the same segments, bit for bit; the segments
/// themselves come from the decimated rows, so their boundaries may move by up to a block (1 s)
/// against the whole-log segmentation's (the knot of a broken-line fit to 1 s means instead of the
/// samples), which moves a few rows per boundary between segments: docs/performance.md
/// "Streaming" states the effect on the coefficients (tests/fit_stream_test.cc bounds it).
///
/// Memory: the decimated rows (8 bytes per column and second of log, whatever the sample rate), one
/// motion window (300 s) and one smoothing half-window of rows, the observations. On disk (the
/// spill directory, chamber/log_spill.h, unnamed files freed at the end): 8 bytes per row and
/// column, and 4 per checked row and motion channel.
///
/// A turned unit (positions in several orientations over the logs, or --orientation triad): the
/// positions of the decimated rows only tell that it turned; its positions are then found again
/// from every row (FitFileRows::Positions, two more replays: chamber::PositionStream, the whole
/// log's positions bit for bit), the triad and the gyro g-sensitivity fitted on them, the
/// channels reduced over the positions' rows (the triad, --orientation dominant), and with G the
/// gyro rows corrected by C(n(row)) in every motion and reduction pass (gyro_g_pipeline.h
/// SubtractGyroG at the smoothed model temperature, so the rows are held until it is out, as in
/// the reduction pass): the observations of the whole-log path, bit for bit.
///
/// The lag-predicted temperature (--temperature lag): FitFiles has each streamed log predict it
/// (UseLagTemperature: two more replays, the chain run once on the 10 s block means of the drive)
/// and FitLogs segments its block means; the motion and reduction passes smooth the prediction at
/// every row (models::LagPrediction::Cursor, ahead of each pass): the observations of a log whose
/// sensor column held the prediction, bit for bit.
///
/// A turned unit on the lag prediction: its positions' lag temperatures (the triad's and G's
/// observations) from every row too (PositionsOnLagTemperature, one more replay).
///
/// --rate-table-dps: the rate-table steps from every row (RateSteps: chamber::RateStepStream, two
/// more replays, before the reduction releases the spill), so the gyro scale is the whole read's.
///
/// Not streamed (WholeLogNeeded, the caller reads the log whole): a lag model without decimation
/// (decimate_s 0: the chain at every row) (several logs each on its own: FitFiles; a pipe is
/// copied into a regular file first: log_passes.h LogInput).

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "chamber/reader.h"
#include "fit_pipeline.h"
#include "lag_document.h"
#include "log_passes.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::cli {

/// The block length of the decimated form [s].
inline constexpr double kFitDecimationS = 1.0;

/// A column's extremes and sum over every row of the file, the sum accumulated in row order from
/// 0.0 (so sum / rows is the double a loop over the column read whole gives).
struct ColumnTotals {
  double min = 0.0, max = 0.0, sum = 0.0;
};

class FitFileRows : public StreamedRows {
 public:
  /// The parse (throws chamber::InputError as chamber::StreamLog, and
  /// chamber::UnlistedGapsError when the gaps cannot be listed from a streamed read). With
  /// SurveyKeeps::kNone no spill is written: what the parse gathers (the block means, totals and
  /// window statistics) is all there is, and Reduce throws std::logic_error (check, segment).
  FitFileRows(const std::string& path, const chamber::ReadOptions& read,
              double block_s = kFitDecimationS, SurveyKeeps keeps = SurveyKeeps::kRows);
  ~FitFileRows() override;

  /// The decimated form: the block means, the file's metadata and read report (its gaps' rows
  /// those of the decimated rows).
  const chamber::ChamberLog& decimated() const { return decimated_; }
  /// The survey's log: metadata and report, no rows.
  const chamber::ChamberLog& log() const { return survey_.log; }
  /// The survey: the columns present, the first and last time.
  const LogSurvey& survey() const { return survey_; }
  /// Per column present (survey().Has), its totals over every row (the decimation's).
  const ColumnTotals& totals(chamber::Column c) const { return totals_[static_cast<int>(c)]; }
  /// The times of the first and the last row of decimated row (block) `i`.
  /// The median of the positive time steps between consecutive rows (gaps included; the
  /// decimation's, exact: models::CountedMedian), NaN when time never advances: the sample
  /// period of validate's analyses (thermal_models/hysteresis.h, soak_allan.h).
  double median_positive_step_s() const { return median_positive_step_s_; }
  double BlockStartS(std::size_t i) const { return block_time_s_.at(2 * i); }
  double BlockEndS(std::size_t i) const { return block_time_s_.at(2 * i + 1); }

  std::size_t rows() const override { return survey_.rows(); }
  std::size_t FirstRow(std::size_t decimated_row) const override;
  chamber::WindowChoice ChooseWindow(chamber::Column temperature,
                                     double ramp_rate_c_per_s) override;
  /// From here on the lag-predicted temperature stands for the sensor temperature in
  /// ChooseWindow and Reduce of kSensorTemp (fit --temperature lag; the decimated form keeps the
  /// measured columns): the lag model is run on the block means of its drive over every row (one
  /// replay: models::LagPrediction), then a second replay gives the window statistics of the
  /// prediction at every row and its means over the decimated form's blocks, returned (one per
  /// decimated row: FitPipelineOptions::lag_temperature_c of a streamed log). Throws
  /// chamber::InputError (no drive column, fewer than 2 rows: PredictSensorTemperature's
  /// messages) and std::invalid_argument (a lag model without decimation needs the rows).
  std::vector<double> UseLagTemperature(const LagDocument& lag);
  /// After UseLagTemperature (else null): the lag model's prediction, the decimated form of the
  /// prediction (the time and, as kSensorTemp, the block means; the decimated form's report), and
  /// the prediction's totals over every row (validate's segments and plot ranges).
  const models::LagPrediction* lag() const { return lag_.get(); }
  const chamber::ChamberLog* lag_decimated() const { return lag_ ? &lag_decimated_ : nullptr; }
  const ColumnTotals& lag_totals() const { return lag_totals_; }
  /// Two replays of the spill (chamber::PositionStream).
  chamber::PositionAnalysis Positions(const chamber::PositionOptions& options) override;
  /// One replay of the spill (the lag prediction at every row: after UseLagTemperature, else
  /// std::logic_error).
  chamber::PositionAnalysis PositionsOnLagTemperature(
      const chamber::PositionAnalysis& positions) override;
  /// One or two replays of the spill (chamber::RateStepStream; the second only with steps).
  chamber::RateStepAnalysis RateSteps(const chamber::RateStepOptions& options) override;
  models::MotionSummary Reduce(chamber::Column temperature, double window_s, int poly_order,
                               const std::vector<chamber::Column>& channels,
                               const std::vector<models::RowSpan>& spans,
                               const models::MotionOptions& motion,
                               const models::ReductionOptions& reduction, const GyroGRows& gyro_g,
                               int* next_segment, int* next_block,
                               std::vector<models::FitData>* out) override;
  /// The spill goes (chamber::SpillFile closes a large one on another thread): survey() then has
  /// no rows to replay (WholeLogFromSpill, Reduce: std::logic_error).
  void Release() override { survey_.spill.reset(); }

 private:
  LogSurvey survey_;
  chamber::ChamberLog decimated_;
  std::vector<std::size_t> first_row_;  // per decimated row, then rows()
  std::vector<double> block_time_s_;    // per decimated row: its first and last rows' times
  std::array<ColumnTotals, chamber::kNumColumns> totals_{};
  double median_positive_step_s_ = 0.0;
  std::array<std::unique_ptr<chamber::WindowStats>, chamber::kNumColumns> window_stats_;
  std::unique_ptr<models::LagPrediction> lag_;  // UseLagTemperature's
  std::unique_ptr<chamber::WindowStats> lag_stats_;
  chamber::ChamberLog lag_decimated_;
  ColumnTotals lag_totals_;
};

/// One log of FitFiles: the file, how it is read, and whether it is streamed (FitFileRows) or read
/// whole (chamber::ReadLog).
struct FitFileInput {
  std::string path;
  chamber::ReadOptions read;
  bool streamed = true;
};

/// FitLogs of several files fitted together, each streamed or read whole as given (FitLogs takes
/// the mix: a whole log's positions and segments from every row, a streamed one's from its block
/// means). `read_logs`, when given, receives per file its log without rows (metadata, report)
/// for the read notes. Throws as FitLogs (WholeLogNeeded included) and FitFileRows. When FitLogs
/// throws WholeLogNeeded and `whole_logs` is given, it first receives every file's whole log (a
/// streamed one's from its spill: WholeLogFromSpill, no second parse), to be fitted whole.
FitPipelineResult FitFiles(const std::vector<FitFileInput>& files,
                           const FitPipelineOptions& options, const std::string& command_line,
                           const std::function<void(const std::string&)>& progress = {},
                           std::vector<chamber::ChamberLog>* read_logs = nullptr,
                           std::vector<chamber::ChamberLog>* whole_logs = nullptr);

/// FitFiles of the one regular file `path` streamed (see the file comment); `read_log`, when given,
/// receives the log without rows (metadata, report) for the read notes. Throws as FitLogs
/// (WholeLogNeeded included) and FitFileRows.
FitPipelineResult FitFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                  const FitPipelineOptions& options,
                                  const std::string& command_line,
                                  const std::function<void(const std::string&)>& progress = {},
                                  chamber::ChamberLog* read_log = nullptr);

}  // namespace thermocal::cli
