#pragma once
/// \file segmentation.h
/// \brief Split a chamber run into soaks, heating ramps and cooling ramps.
///
/// On the chosen temperature (sensor, else case, else chamber), with dT/dt from SmoothDerivative:
/// soak where |dT/dt| < soak_rate_c_per_min for at least min_soak_s, heating where dT/dt > 0,
/// cooling where dT/dt < 0; pieces shorter than min_segment_s are merged into a neighbour.
/// Segments cover every row exactly once, in time order, and never span a recorded time gap.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"

namespace thermocal::chamber {

enum class SegmentKind { kSoak, kHeating, kCooling };
std::string_view ToString(SegmentKind k);  ///< "soak", "heating", "cooling"

struct Segment {
  SegmentKind kind = SegmentKind::kSoak;
  std::size_t begin_row = 0;  ///< first row
  std::size_t end_row = 0;    ///< one past the last row
  double start_s = 0, end_s = 0;
  double start_c = 0, end_c = 0;   ///< smoothed temperature at the ends
  double mean_rate_c_per_min = 0;  ///< (end_c - start_c) / duration
  std::size_t samples() const { return end_row - begin_row; }
};

struct SegmentationOptions {
  std::optional<Column> temperature;  ///< default: log.DefaultTemperature()
  double derivative_window_s = 300.0; ///< smoothing window for dT/dt
  double soak_rate_c_per_min = 0.1;   ///< |dT/dt| below this is a soak
  double min_soak_s = 300.0;          ///< a soak lasts at least this long
  double min_segment_s = 120.0;       ///< shorter pieces are merged into a neighbour
  bool IsValid(std::string* why) const;
};

struct Segmentation {
  Column temperature = Column::kSensorTemp;
  SmoothedSignal smoothed;            ///< smoothed temperature and dT/dt per row [degC, degC/s]
  std::vector<Segment> segments;
  // Summary
  double temp_min_c = 0, temp_max_c = 0;  ///< span of the smoothed temperature
  double heating_coverage_c = 0;          ///< temperature range covered by heating ramps
  double cooling_coverage_c = 0;          ///< temperature range covered by cooling ramps
};

/// Throws InputError (no temperature column, too few rows) or std::invalid_argument (options).
Segmentation SegmentLog(const ChamberLog& log, const SegmentationOptions& options);

}  // namespace thermocal::chamber
