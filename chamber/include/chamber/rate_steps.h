#pragma once
/// \file rate_steps.h
/// \brief Constant-rate steps of a rate table in a chamber log (issue 11 item 4): where the unit
/// turned steadily about one of its axes, at what measured rate, at what temperature.
///
/// The observations of the gyro scale-factor and misalignment fit
/// (thermal_models/gyro_rate_fit.h). The true rate is not in the log: the caller states the
/// table's commanded magnitudes (AssignCommandedRates), the direction is the nominal axis.
///
/// ## Method (per log; needs gyro_x, gyro_y and gyro_z)
/// 1. Blocks of block_s (at least min_block_rows rows) within each gap-free stretch; per block
///    and gyro axis the mean and standard deviation.
/// 2. The rest rate per axis is the median of the block means (the unit is at rest, or turns
///    about other axes and both ways, most of the time), the typical block sd the median of the
///    block sds. A block is STEADY ROTATING when |mean − rest| >= min_rate_rad_s and every axis'
///    sd <= max(steady_sigma · typical, gyro_floor_rad_s): a spin-up or spin-down changes the
///    rate within a block (a 5 s ramp to 100 deg/s changes it by 20 deg/s per second: a block sd
///    of ~10 deg/s, far above a MEMS gyro's ~0.06 deg/s), so those blocks are not steady.
/// 3. Steps: consecutive steady blocks (no gap between them) whose mean lies within
///    rate_tolerance · |step mean| of the step's running mean (a change of the commanded rate,
///    even without a moving block in between, starts a new step). The first and last
///    trim_blocks blocks of a step are dropped (the tail of a smooth ramp can pass the sd test
///    with a mean still a little off), then steps with less than min_step_s are dropped (their
///    rows counted as short).
/// 4. Per step (rows with an axis beyond 6 noise σ of the step's mean, spikes, left out and
///    counted): mean rate vector, its white noise (first differences, 1.4826 MAD / √2) and
///    standard error noise / √rows, the mean accelerometer vector (the up direction during the
///    spin, NaN without accelerometers), temperature mean / min / max, and the nominal axis: the
///    sensor axis (sign included) nearest the mean rate (minus the rest rate); a step whose
///    direction is more than max_axis_angle_deg from every axis is off-axis (kept, flagged; the
///    fit leaves it out with a count).
///
/// Rows: every row is in a step, trimmed (the dropped edge blocks), short (a step too short),
/// or other (at rest, turning, spinning up or down): the four add up to rows.
///
/// WARNING: the commanded rate's magnitude comes from the user (AssignCommandedRates): a
/// measured rate differing from every listed rate by more than the tolerance is refused, never
/// guessed.

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "thermal_models/gyro_rate_fit.h"

namespace thermocal::chamber {

struct RateStepOptions {
  double block_s = 2.0;            ///< block length [s], > 0
  std::size_t min_block_rows = 3;  ///< rows a block needs at least (>= 2)
  /// A steady block turns at least this fast (|mean − rest|) [rad/s], > 0 (0.1 rad/s =
  /// 5.7 deg/s: ~100 × a consumer gyro's per-sample noise, above any thermal offset change).
  double min_rate_rad_s = 0.1;
  double steady_sigma = 4.0;        ///< steady: block sd <= this × the typical block sd (> 0)
  double gyro_floor_rad_s = 0.002;  ///< ... or <= this [rad/s] (>= 0)
  double rate_tolerance = 0.01;     ///< a block joins a step within this relative distance, > 0
  std::size_t trim_blocks = 1;      ///< blocks dropped at each end of a step
  double min_step_s = 10.0;         ///< steady time a step needs after trimming [s], >= 0
  double max_axis_angle_deg = 5.0;  ///< beyond this from every sensor axis a step is off-axis
  /// Temperature for the per-step temperature; default log.DefaultTemperature().
  std::optional<Column> temperature;
  bool IsValid(std::string* why) const;
};

/// One constant-rate interval.
struct RateStep {
  int id = 0;                              ///< 0, 1, ... in time order
  std::size_t begin_row = 0, end_row = 0;  ///< rows [begin_row, end_row) (after trimming)
  std::size_t rows = 0;
  double start_s = 0, end_s = 0;
  Vector3 rate_mean{}, rate_noise{}, rate_se{};  ///< [rad/s]: mean, white noise, standard error
  double rate_norm_rad_s = 0;                    ///< |rate_mean − rest|
  Vector3 accel_mean{};                          ///< [m/s^2]; NaN without accelerometers
  double temp_mean_c = std::numeric_limits<double>::quiet_NaN();
  double temp_min_c = std::numeric_limits<double>::quiet_NaN();
  double temp_max_c = std::numeric_limits<double>::quiet_NaN();
  int axis = 0;               ///< nominal sensor axis 0, 1, 2 (x, y, z) ...
  int sign = 1;               ///< ... and its sign (+1, −1)
  double axis_angle_deg = 0;  ///< angle of the rate (minus rest) from the nominal axis
  bool off_axis = false;      ///< axis_angle_deg > max_axis_angle_deg
  std::size_t spikes = 0;     ///< rows left out of the mean: an axis beyond 6 noise σ of it
  /// The commanded magnitude [rad/s] (AssignCommandedRates); NaN until assigned.
  double commanded_rad_s = std::numeric_limits<double>::quiet_NaN();

  /// "+x", "-z", ...
  std::string AxisLabel() const;
};

struct RateStepAnalysis {
  bool has_gyros = false;  ///< the log has the three gyro channels
  std::string note;        ///< why nothing was detected
  std::vector<RateStep> steps;
  Vector3 rest_rate{};  ///< median block mean per axis [rad/s]
  std::size_t rows = 0, step_rows = 0, trimmed_rows = 0, short_rows = 0, other_rows = 0;
  std::size_t off_axis_steps = 0;

  /// "12 rate steps (+x at 100.0 deg/s, ...) in 1832 rows; 6 trimmed blocks ..."
  std::string Summary() const;
};

/// Throws std::invalid_argument for invalid options. A log without the three gyros gives
/// has_gyros = false and a note, no steps.
RateStepAnalysis FindRateSteps(const ChamberLog& log, const RateStepOptions& options);

/// FindRateSteps over a log handed in pieces, in two passes (issue 14: `fit --rate-table-dps` of a
/// log that is not held whole): pass 1 makes the blocks as the rows pass (their sums run in row
/// order, a short stretch tail's on from the block before, as the whole log's), then the rest
/// rate, the steady blocks and the steps; pass 2 (only when there are steps) takes each step's
/// statistics from its rows, held until the step ends. FindRateSteps is this over one piece: the
/// same analysis, bit for bit, however the rows are cut. Memory: the blocks (about 150 bytes per
/// block_s of log) and the rows of one step (8 bytes per column).
class RateStepStream {
 public:
  /// `rows`: the log's rows; `breaks`: its BreakRows; `has`: its columns; `median_dt_s`: its
  /// read report's median step (the steps' span adds one). Throws std::invalid_argument for
  /// invalid options.
  RateStepStream(const RateStepOptions& options, std::size_t rows, std::vector<std::size_t> breaks,
                 const std::array<bool, kNumColumns>& has, double median_dt_s);
  ~RateStepStream();
  RateStepStream(RateStepStream&&) noexcept;
  RateStepStream& operator=(RateStepStream&&) noexcept;

  /// The columns a piece must hold (time, the gyros, the accelerometers and thermometers
  /// present); none without the three gyros (Finish needs no rows then).
  std::vector<Column> Columns() const;
  /// Pass 1: rows [first_row, first_row + piece.rows()), in order from row 0. Throws
  /// std::logic_error for a piece out of order, past the rows or without a needed column.
  void AddBlocks(const ChamberLog& piece, std::size_t first_row);
  /// After pass 1 (every row added): whether pass 2 is needed (there are steps).
  bool NeedsStatistics();
  /// Pass 2: every row again, in order (std::logic_error as AddBlocks, or out of turn).
  void AddStatistics(const ChamberLog& piece, std::size_t first_row);
  /// The analysis, once the passes needed are complete (std::logic_error otherwise).
  RateStepAnalysis Finish();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Sets every step's commanded_rad_s to the listed magnitude nearest its measured |rate| (rates
/// in deg/s, > 0). Throws InputError(source, ...) naming the step (time span, axis, measured
/// rate) when it is farther than `tolerance` (relative) from every listed rate, or when the
/// list is empty or holds a non-positive rate.
void AssignCommandedRates(const std::vector<double>& rates_dps, double tolerance,
                          const std::string& source, RateStepAnalysis* analysis);

/// The gyro rate fit's observations (thermal_models/gyro_rate_fit.h) from steps with their
/// commanded rates: true rate = sign · commanded · e_axis (the fixture's axes are the sensor's
/// nominal ones), the step's mean temperature, its mean gyro vector and standard errors, the
/// face = the group of its up direction (accelerometer mean within face_angle_deg of a face's
/// first step; 0 for all without accelerometers), id = the step id. Off-axis steps, steps whose
/// temperature moves by more than max_temp_span_c and steps without a commanded rate or a
/// temperature are left out and counted in *skipped (when not null).
std::vector<models::GyroRateObservation> GyroRateObservations(const RateStepAnalysis& a,
                                                              double max_temp_span_c,
                                                              double face_angle_deg = 10.0,
                                                              std::size_t* skipped = nullptr);

/// The "rate_steps" JSON block: options, row counts, steps.
nlohmann::json RateStepsToJson(const RateStepAnalysis& a, const RateStepOptions& options);

}  // namespace thermocal::chamber
