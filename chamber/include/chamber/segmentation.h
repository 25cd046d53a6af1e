#pragma once
/// \file segmentation.h
/// \brief Split a chamber run into soaks, heating ramps and cooling ramps.
///
/// On the chosen temperature (sensor, else case, else chamber), per gap-free stretch
/// (docs/segmentation.md has the details and the reasoning behind the defaults):
/// 1. dT/dt from SmoothDerivative (window derivative_window_s, never across a gap);
/// 2. each row labelled soak (|dT/dt| < soak_rate_c_per_min), heating (> 0) or cooling (< 0);
///    runs of equal labels form pieces;
/// 3. pieces shorter than min_segment_s are merged into their longer neighbour (shortest first);
/// 4. a ramp whose smoothed temperature changes by less than min_ramp_c becomes soak (a single
///    quantisation step or a chamber overshoot is not a ramp);
/// 5. a soak shorter than min_soak_s inside a stretch becomes ramp: the kind of its neighbours if
///    they agree, else it is split at its temperature extremum (heating → peak → cooling); at the
///    ends of a stretch a soak is kept if it lasts min_segment_s (a soak cut by the end of the log
///    or a gap is still a soak); pieces left shorter than min_segment_s are merged again;
/// 6. every boundary between two segments of a stretch is refined by fitting a continuous broken
///    line (two slopes, one knot) by least squares to the raw temperature between the midpoints of
///    the two segments (at most refine_half_width_s either side); the knot, placed at a sample,
///    becomes the boundary. A sharp corner is found to about a sample period (quantised: about a
///    step period q/r); for a thermometer lagging the chamber by a first-order τ the knot sits
///    near the corner of the lagged curve's asymptotes, i.e. the chamber corner + τ.
///
/// Segments cover every row exactly once, in time order, and never span a recorded time gap.
///
/// WARNING: the threshold crossing of the smoothed dT/dt lies up to half a window (and, behind a
/// lag, several τ) away from where the temperature really starts/stops changing; use the refined
/// boundaries (the default), not the threshold crossings, to select soak data.

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "thermal_models/fit_data.h"

namespace thermocal::chamber {

/// A segment's kind is the branch the fit and the hysteresis metrics see (models::Branch:
/// kSoak, kHeating, kCooling), named by models::BranchName (thermal_models/hysteresis.h): "soak",
/// "heating", "cooling". The inverse of BranchName; std::nullopt for anything else.
std::optional<models::Branch> SegmentKindFromString(std::string_view s);

struct Segment {
  models::Branch kind = models::Branch::kSoak;
  std::size_t begin_row = 0;      ///< first row
  std::size_t end_row = 0;        ///< one past the last row
  double start_s = 0, end_s = 0;  ///< times of the first and last rows
  /// Temperature at the first and last rows: from the boundary's broken-line fit where the
  /// boundary was refined, else the smoothed temperature.
  double start_c = 0, end_c = 0;
  double mean_rate_c_per_min = 0;  ///< (end_c - start_c) / (end_s - start_s) * 60; 0 if one row
  std::size_t samples() const { return end_row - begin_row; }
  double duration_s() const { return end_s - start_s; }
};

struct SegmentationOptions {
  std::optional<Column> temperature;   ///< default: log.DefaultTemperature()
  double derivative_window_s = 300.0;  ///< smoothing window for dT/dt [s], > 0
  int derivative_poly_order = 1;       ///< 1 or 2 (1 is the robust choice for quantised data)
  double soak_rate_c_per_min = 0.1;    ///< |dT/dt| below this is a soak, > 0
  double min_soak_s = 300.0;           ///< a soak (inside a stretch) lasts at least this long, >= 0
  double min_segment_s = 120.0;        ///< shorter pieces are merged into a neighbour, >= 0
  double min_ramp_c = 2.0;             ///< a ramp changes the temperature by at least this, >= 0
  bool refine_boundaries = true;       ///< step 6 above
  double refine_half_width_s = 1800.0;  ///< max reach of the boundary fit either side, > 0
  /// False (reason in *why) naming the first field out of range.
  bool IsValid(std::string* why) const;
};

struct Segmentation {
  Column temperature = Column::kSensorTemp;
  SmoothedSignal smoothed;  ///< smoothed temperature and dT/dt per row [degC, degC/s]
  std::vector<Segment> segments;
  // Summary
  double temp_min_c = 0, temp_max_c = 0;  ///< span of the smoothed temperature
  double heating_coverage_c = 0;  ///< length of the union of the heating ramps' temperature ranges
  double cooling_coverage_c = 0;  ///< same for the cooling ramps
  double time_start_s = 0, time_end_s = 0;  ///< first and last sample times
  std::size_t gaps = 0;                     ///< recorded time gaps (segment breaks)
  std::size_t lines_skipped = 0;            ///< from the log's ReadReport

  std::size_t Count(models::Branch k) const;
  double TotalDuration(models::Branch k) const;  ///< sum of duration_s() of segments of kind k
};

/// Throws InputError (no temperature column, the requested one absent, fewer than 2 rows) or
/// std::invalid_argument (invalid options).
Segmentation SegmentLog(const ChamberLog& log, const SegmentationOptions& options);

/// The typical ramp rate of a segmentation [degC/s]: the duration-weighted median of |mean rate|
/// over its heating and cooling segments; 0 when it has none.
double TypicalRampRate(const Segmentation& seg);

/// The "thermocal.segments" version-1 JSON document (docs/segmentation.md): input provenance,
/// options, segments and summary.
nlohmann::json SegmentationToJson(const Segmentation& seg, const ChamberLog& log,
                                  const SegmentationOptions& options);

}  // namespace thermocal::chamber
