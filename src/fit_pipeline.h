#pragma once
/// \file fit_pipeline.h
/// \brief The `fit` step as a library function: logs in, ModelFile out.
///
/// Per log: segmentation into heating/cooling/soak (chamber::SegmentLog) of the temperature
/// temperature source (model_inputs.h TemperatureSignal: a column or the lag prediction), whose
/// smoothed temperature and dT/dt are also the model inputs (the same values SmoothModelInputs,
/// compensate's path, gives: computed once, taken over from the segmentation), motion rejection
/// over every gyro/accelerometer column present (models::RejectMotion), reduction to short-window
/// averages that never cross a segment (models::ReduceRows). Before that, the static positions of
/// every log (chamber::FindPositions): when the unit changes orientation over the logs (gravity
/// moves between the axes), fitting them as one orientation would read the change as a temperature
/// effect, so FitLogs refuses (InputError naming the positions and the angles) unless
/// options.orientation is kDominant: then only the positions in the orientation with the most
/// static rows enter the fit (the segments are cut to their row ranges), and the model's
/// OrientationRecord says so. Under kTriad (and kAuto when the unit is turned) the accelerometer
/// is calibrated by the triad (triad_pipeline.h: scale factors, non-orthogonality and offsets
/// against T from every static position) and gets no per-channel offset model (the triad's b(T)
/// is its offset: an offset fitted per channel across orientations would hold gravity); the gyro
/// channels are fitted on the static positions' rows (the turns left out); a triad refusal is an
/// InputError under kAuto (the turned-unit message with the triad's reason) and the FitError
/// under kTriad. With the triad and the three gyros the gyro g-sensitivity is fitted next
/// (gyro_g_pipeline.h: options.gyro_g), and the gyro channels are then fitted on ω − C(n(row)). The
/// observations of all logs are pooled per channel and fitted by models::FitOffset, the channels on
/// up to models::DefaultThreads() threads (ParallelForOrdered, thermal_models/parallel.h); the
/// result, the progress messages (all from the calling thread, in channel order) and the error
/// thrown (the first failing channel's) are those of fitting them one after another.

#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "chamber/positions.h"
#include "chamber/segmentation.h"
#include "gyro_g_pipeline.h"
#include "gyro_rate_pipeline.h"
#include "model_io.h"
#include "prior_io.h"
#include "thermal_models/motion.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/population_prior.h"
#include "thermal_models/reduction.h"
#include "thermal_models/structure_lag.h"
#include "triad_pipeline.h"

namespace thermocal::cli {

struct FitPipelineOptions {
  /// Temperature the offsets are a function of. Default: sensor when every log has it, else case,
  /// else chamber.
  std::optional<TemperatureSource> temperature;
  /// For TemperatureSource::kLag: the lag-predicted sensor temperature of each log (same order as
  /// the logs; of a streamed log, its means over the decimated form's blocks:
  /// FitFileRows::UseLagTemperature, which FitFiles calls when this is empty) and the lag model
  /// it came from (issue 4).
  std::vector<std::vector<double>> lag_temperature_c;
  std::optional<LagReference> lag;
  /// Channels to fit. Empty: every sensor channel present in all logs.
  std::vector<chamber::Column> channels;
  models::OffsetFitOptions fit;
  models::ReductionOptions reduction;
  models::MotionOptions motion;
  /// Its derivative_window_s and derivative_poly_order also give the model's dT/dt.
  chamber::SegmentationOptions segmentation;
  /// Lag of the sensing structure behind the temperature source (thermal_models/structure_lag.h):
  /// nullopt = chosen per channel by cross-validation (kept only when it helps significantly),
  /// 0 = none, > 0 = fixed [s].
  std::optional<double> structure_tau_s;
  /// true: the model's T and dT/dt are smoothed with the shortest window the thermometers allow
  /// (chamber::ChooseDerivativeWindow; the segmentation keeps segmentation.derivative_window_s);
  /// false: with segmentation.derivative_window_s.
  bool auto_model_window = false;
  models::StructureLagOptions structure_lag;
  /// Logs in which the unit changes orientation: refused (kSingle), fitted on the dominant
  /// orientation only (kDominant), or the accelerometer triad from all positions (kTriad; kAuto:
  /// the triad when the unit is turned, one orientation otherwise).
  OrientationPolicy orientation = OrientationPolicy::kAuto;
  /// The accelerometer triad (kTriad, kAuto on a turned unit): gravity, orders, loss.
  TriadPipelineOptions triad;
  /// The gyro g-sensitivity with the triad (gyro_g_pipeline.h): mode, latitude.
  GyroGPipelineOptions gyro_g;
  chamber::PositionOptions positions;  ///< its temperature is set to the fit's source
  /// The gyro scale factors and misalignment from rate-table steps (gyro_rate_pipeline.h), fitted
  /// when table_rates_dps is not empty (fit --rate-table-dps).
  GyroRatePipelineOptions gyro_rate;
  models::TrustOptions trust;
  /// A population prior (fit --prior, docs/prior.md): each channel is fitted by
  /// models::FitOffsetMap on the prior's range and terms instead of FitOffset (fit's term options
  /// and robust losses do not apply); needs structure_tau_s = 0 and every channel in the prior.
  /// The model's "prior" block records it (its path and sha256 are left to the caller).
  std::optional<PriorFile> prior;
  models::MapFitOptions map;
  bool IsValid(std::string* why) const;
};

/// What happened per log (for the readable summary).
struct FitLogReport {
  std::string path;
  std::size_t rows = 0, rows_rejected_motion = 0, segments = 0;
  models::MotionSummary motion;
};

struct FitPipelineResult {
  ModelFile model;
  std::vector<FitLogReport> logs;
  std::vector<chamber::PositionAnalysis> positions;  ///< per log
  std::vector<models::OffsetFitSummary> summaries;   ///< per fitted channel, same order
  std::vector<std::string> window_notes;  ///< per log, with auto_model_window: the window chosen
};

/// The gyro g-sensitivity correction of a streamed log's gyro rows (FitLogs with G fitted: the
/// gyro channels' offsets are fitted on ω − C(n(row)), gyro_g_pipeline.h SubtractGyroG at the
/// model's smoothed temperature, before motion rejection and reduction, as LogWithoutGyroG
/// does for a whole log). Both null: none.
struct GyroGRows {
  const TriadRecord* triad = nullptr;
  const GyroGRecord* g = nullptr;
  bool Active() const { return triad && g; }
};

/// A log read in streamed passes rather than whole (issue 14, fit_stream.h). FitLogs is given its
/// decimated form (one row per block of consecutive rows: the block means), on which it finds the
/// static positions and the segments (their rows mapped back through FirstRow), and asks this for
/// what needs every row: the static positions of a turned unit (the triad's and the gyro
/// g-sensitivity's observations), the window statistics of the model's dT/dt and the motion
/// rejection and reduction (their results those of the whole-log path for the same segments, bit
/// for bit).
class StreamedRows {
 public:
  virtual ~StreamedRows() = default;
  virtual std::size_t rows() const = 0;
  /// The first row of decimated row i, for i up to the decimated rows (then rows()).
  virtual std::size_t FirstRow(std::size_t decimated_row) const = 0;
  /// chamber::ChooseDerivativeWindow on the rows of `temperature`.
  virtual chamber::WindowChoice ChooseWindow(chamber::Column temperature,
                                             double ramp_rate_c_per_s) = 0;
  /// chamber::FindPositions on every row (chamber::PositionStream: the whole log's analysis, bit
  /// for bit), in rows of the log, not of its decimated form.
  virtual chamber::PositionAnalysis Positions(const chamber::PositionOptions& options) = 0;
  /// chamber::FindRateSteps on every row (chamber::RateStepStream: the whole log's analysis, bit
  /// for bit), in rows of the log.
  virtual chamber::RateStepAnalysis RateSteps(const chamber::RateStepOptions& options) = 0;
  /// The positions (of Positions) with the lag-predicted temperature's mean, min and max over
  /// each one's rows (PositionsWithLagTemperature over every row), once the log predicts it.
  virtual chamber::PositionAnalysis PositionsOnLagTemperature(
      const chamber::PositionAnalysis& positions) = 0;
  /// models::RejectMotion over every gyro/accelerometer column present and models::ReduceRows of
  /// `channels` over `spans`, the model's T and dT/dt smoothed from `temperature` with
  /// (window_s, poly_order) and the log's breaks, the gyro rows corrected by `gyro_g` first when
  /// it is active; out[c] per channel.
  virtual models::MotionSummary Reduce(chamber::Column temperature, double window_s, int poly_order,
                                       const std::vector<chamber::Column>& channels,
                                       const std::vector<models::RowSpan>& spans,
                                       const models::MotionOptions& motion,
                                       const models::ReductionOptions& reduction,
                                       const GyroGRows& gyro_g, int* next_segment, int* next_block,
                                       std::vector<models::FitData>* out) = 0;
  /// After the log's last Reduce (FitLogs calls it once the log is reduced): its rows are not
  /// needed again, so what holds them may go (a spill's page cache freed while the channels are
  /// fitted, not when the command ends). Reduce may not be called after it.
  virtual void Release() {}
};

/// Thrown for a streamed log that needs the whole-log path (a lag model without decimation:
/// FitFiles): the caller reads it whole.
class WholeLogNeeded : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws chamber::InputError (missing columns, a change of orientation under kSingle, or under
/// kAuto when the triad is refused),
/// models::FitError (refusals, with the channel name prepended) or std::invalid_argument
/// (options). `streamed`: empty, or per log null (the log is whole) or its rows (the log given is
/// then its decimated form; see StreamedRows); throws WholeLogNeeded when such a log cannot be
/// fitted streamed.
FitPipelineResult FitLogs(const std::vector<const chamber::ChamberLog*>& logs,
                          const FitPipelineOptions& options, const std::string& command_line,
                          const std::function<void(const std::string&)>& progress = {},
                          const std::vector<StreamedRows*>& streamed = {});

}  // namespace thermocal::cli
