#pragma once
/// \file positions.h
/// \brief Static positions of the unit in a chamber log: where it was still, and in which
/// orientation (the gravity direction the accelerometer triad reads).
///
/// A log in which the unit was turned (gravity moves from one axis to another) must not be
/// fitted as if the change were a temperature effect; the triad calibration (issue 11) uses the
/// positions as its observations. docs/segmentation.md describes the output.
///
/// ## Method (per log; needs accel_x, accel_y and accel_z)
/// 1. Blocks: each gap-free stretch is cut into consecutive blocks of block_s (and at least
///    min_block_rows rows; a short tail joins the block before it).
/// 2. Static blocks: per channel (the three accelerometer axes and the gyro axes present) the
///    standard deviation of the samples in the block, s_bc. The typical block s_c is the median
///    of s_bc over the blocks (the unit is still most of the time, so the median is the noise of
///    a still block). A block is STATIC when s_bc <= max(static_sigma * s_c, floor_c) for every
///    channel, floor_c = accel_floor_m_s2 or gyro_floor_rad_s (quantised sensors whose noise is
///    below one step have s_c = 0). A turn moves gravity through the accelerometer axes
///    (g sin 1 deg = 0.17 m/s^2 per degree turned) and shows as a rate on the gyros, so every block
///    it touches is moving; the offsets' thermal drift (mm/s^2 per degC) changes a 5 s block by
///    far less than its noise. A spike also makes its block non-static: a few seconds lost, no new
///    position. A steady rotation (a rate-table spin, chamber/rate_steps.h) is quiet on every
///    channel: a block whose gyro mean lies more than max_static_rate_rad_s from the median block
///    mean of that axis (the offset at rest) is not static either.
/// 3. Positions: the static blocks in time order are grouped; a block joins the current group
///    when its mean accelerometer vector lies within angle_threshold_deg of the group's mean
///    direction (running, weighted by rows), else it starts a new group (a turn, or a slow tilt
///    without a moving block). Groups with less than min_position_s of static data (a pause
///    during a turn) are dropped, their rows counted as unsettled; neighbours left with the same
///    direction merge. Each group is a POSITION (one dwell), id 0, 1, ... in time order. The
///    default threshold, 5 deg, is far above what thermal drift fakes (an offset change Delta
///    perpendicular to gravity tilts the vector by Delta / g: 0.1 m/s^2 over a whole run is
///    0.6 deg) and far below any deliberate turn (a triad calibration turns by 45..180 deg).
/// 4. Orientations: positions whose gravity directions lie within angle_threshold_deg share an
///    ORIENTATION (z up, then x up, then z up again: three positions, two orientations); its
///    direction is the row-weighted mean. The dominant orientation holds the most static rows.
/// Per position: rows, time span, mean / standard deviation / white noise (first differences,
/// 1.4826 MAD / sqrt 2) of the accelerometer and gyro vectors, gravity direction and |a|, mean,
/// min and max temperature and dT/dt (least-squares slope over the static rows).
///
/// Rows: every row is static (in a position), unsettled (static, in a dropped group) or moving
/// (in a non-static block): static_rows + unsettled_rows + moving_rows = rows.
///
/// WARNING: a rotation about the gravity direction does not change the position (the
/// accelerometer cannot see it); a turn in one row between two samples of a very slow log (one
/// block of two or three rows) may leave no moving block, but its gravity change still starts a
/// new position.

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "chamber/log.h"
#include "thermal_models/triad_fit.h"

namespace thermocal::chamber {

using Vector3 = std::array<double, 3>;

struct PositionOptions {
  double block_s = 5.0;             ///< block length of the static test [s], > 0
  std::size_t min_block_rows = 3;   ///< rows a block needs at least (>= 2)
  double static_sigma = 4.0;        ///< static: block sd <= this * the typical block sd (> 0)
  double accel_floor_m_s2 = 0.02;   ///< ... or <= this [m/s^2] (>= 0)
  double gyro_floor_rad_s = 0.002;  ///< ... or <= this [rad/s] (>= 0)
  /// A block rotating faster than this (gyro mean from the median block's) is not static [rad/s]
  /// (> 0; 0.05 rad/s = 2.9 deg/s: beyond what temperature does to a MEMS offset, below any
  /// rate-table step).
  double max_static_rate_rad_s = 0.05;
  double angle_threshold_deg = 5.0;  ///< a new position starts beyond this turn [deg], (0, 90)
  double min_position_s = 30.0;      ///< static time a position needs [s], >= 0
  /// Temperature for the per-position temperature and dT/dt; default log.DefaultTemperature().
  std::optional<Column> temperature;
  bool IsValid(std::string* why) const;
};

/// One dwell of the unit in one orientation. Everything the triad fit needs per position: the
/// mean vectors, their noise, the temperature and its rate, the row range and the time span.
struct Position {
  int id = 0;                              ///< 0, 1, ... in time order (unique within the log)
  int orientation = 0;                     ///< Orientation::id of its gravity direction
  std::size_t begin_row = 0, end_row = 0;  ///< first static row, one past the last
  std::size_t rows = 0;                    ///< static rows in [begin_row, end_row)
  double start_s = 0, end_s = 0;           ///< times of the first and last static rows
  double static_s = 0;                     ///< rows x the median sample period
  Vector3 accel_mean{}, accel_sigma{}, accel_noise{};  ///< [m/s^2]: mean, sample sd, white noise
  Vector3 gyro_mean{}, gyro_sigma{}, gyro_noise{};     ///< [rad/s]; NaN for absent axes
  Vector3 gravity_direction{};  ///< accel_mean / |accel_mean|: the "up" direction, sensor frame
  double accel_norm_m_s2 = 0;   ///< |accel_mean|
  double temp_mean_c = std::numeric_limits<double>::quiet_NaN();
  double temp_min_c = std::numeric_limits<double>::quiet_NaN();
  double temp_max_c = std::numeric_limits<double>::quiet_NaN();
  double dtdt_c_per_s = std::numeric_limits<double>::quiet_NaN();  ///< least-squares slope
  /// Angle of the gravity direction from the previous position's; NaN for the first.
  double angle_from_previous_deg = std::numeric_limits<double>::quiet_NaN();
};

/// Positions that share a gravity direction.
struct Orientation {
  int id = 0;
  Vector3 gravity_direction{};  ///< row-weighted mean of its positions' directions (unit)
  /// (log index, position id) of its positions; the log index is 0 for a single log.
  std::vector<std::pair<std::size_t, int>> positions;
  std::size_t rows = 0;  ///< static rows
  double static_s = 0;
  /// "+z up" when within 5 deg of a sensor axis, else the direction "(0.707, 0.000, 0.707) up".
  std::string Label() const;
};

struct PositionAnalysis {
  /// False when the log has no full accelerometer triad: orientation changes cannot be seen.
  bool has_accelerometer = false;
  std::string note;  ///< why nothing was detected (no accelerometer, too few rows)
  std::vector<Position> positions;
  std::vector<Orientation> orientations;
  int dominant = -1;  ///< orientation id with the most static rows; -1 when none
  std::size_t rows = 0, static_rows = 0, unsettled_rows = 0, moving_rows = 0;
  double sample_period_s = 0;  ///< median time step

  bool ChangesOrientation() const { return orientations.size() > 1; }
  /// One line: "6 positions in 6 orientations (+z up, +x up, ...); the gravity direction turns by
  /// 90.0, 90.0, ... deg between consecutive positions".
  std::string Summary() const;
};

/// Throws std::invalid_argument for invalid options. A log without accelerometer columns gives
/// has_accelerometer = false and a note, no positions. It is a PositionStream over the whole log
/// in one piece.
PositionAnalysis FindPositions(const ChamberLog& log, const PositionOptions& options);

/// FindPositions over a log's rows handed in pieces, in two passes (issue 14: a log read in
/// streamed passes whose unit is turned): first every row to AddBlocks (the blocks and their
/// moments; memory: the blocks, a few hundred bytes per block_s of log), then, when
/// NeedsStatistics (some position was found), every row again to AddStatistics (each position's
/// white noise and temperature; memory: one position's noise differences at a time). Finish gives
/// what FindPositions gives for the same rows, bit for bit: the same sums in the same order,
/// whatever the pieces.
class PositionStream {
 public:
  /// `rows`: the log's rows; `breaks`: its BreakRows (chamber/derivative.h); `has`: its columns
  /// (a piece holds them all). Throws std::invalid_argument for invalid options.
  PositionStream(const PositionOptions& options, std::size_t rows, std::vector<std::size_t> breaks,
                 const std::array<bool, kNumColumns>& has);
  ~PositionStream();
  PositionStream(PositionStream&&) noexcept;
  PositionStream& operator=(PositionStream&&) noexcept;

  /// The columns a piece must hold (time, the accelerometer and gyro axes, the temperature);
  /// none when the rows are not looked at (no accelerometer triad, too few rows: Finish needs no
  /// rows then).
  std::vector<Column> Columns() const;
  /// Pass 1: rows [first_row, first_row + piece.rows()), pieces in order from row 0. Throws
  /// std::logic_error for a piece out of order, past the rows, or without a needed column.
  void AddBlocks(const ChamberLog& piece, std::size_t first_row);
  /// After pass 1 (every row added): whether pass 2 is needed.
  bool NeedsStatistics();
  /// Pass 2: every row again, in order (std::logic_error as AddBlocks, or before pass 1 ended).
  void AddStatistics(const ChamberLog& piece, std::size_t first_row);
  /// The analysis, once the passes needed are complete (std::logic_error otherwise).
  PositionAnalysis Finish();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Groups the positions of several logs of one unit by gravity direction (within
/// angle_threshold_deg of a group's running mean, in time order per log, logs in order), for a
/// fit that pools them. Orientation::positions holds (log index, position id).
std::vector<Orientation> GroupOrientations(const std::vector<const PositionAnalysis*>& logs,
                                           double angle_threshold_deg);

/// The triad fit's observations (thermal_models/triad_fit.h) from positions: the mean
/// accelerometer vector, the mean temperature, sigma = TriadSigma(accel_noise, direction, rows),
/// id = the position id. Positions whose temperature moves by more than max_temp_span_c (max − min:
/// a dwell during a ramp or a settling soak, whose mean mixes temperatures) or whose noise is not
/// finite are left out and counted in *skipped (when not null).
std::vector<models::TriadObservation> TriadObservations(const PositionAnalysis& a,
                                                        double max_temp_span_c,
                                                        std::size_t* skipped = nullptr);

/// Angle between two directions [deg] (0 when either is zero).
double AngleDeg(const Vector3& a, const Vector3& b);

/// The "positions" JSON block (docs/segmentation.md): options, row counts, positions,
/// orientations.
nlohmann::json PositionsToJson(const PositionAnalysis& a, const PositionOptions& options);

}  // namespace thermocal::chamber
