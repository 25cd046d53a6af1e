#pragma once
/// \file triad_metrics.h
/// \brief The metrics of the triad checks of `thermocal validate` (triad_validate.h): ONE typed
/// table, as metrics.h is for the channels. A spec limits them under its "triad" object, by group
/// ("accelerometer") and key, e.g.
/// \code{.json}
/// "triad": { "accelerometer": { "norm_error_rms_m_s2": 2e-3, "floor_ratio": 2,
///                               "improvement": {"min": 5}, "angle_error_max_mrad": 0.5 },
///            "gyro": { "floor_ratio": 2, "residual_rms_rad_s": 2e-4 } }
/// \endcode
/// Inside the program (spec.h's LimitSet, report.json's triad_checks) a metric is named
/// "<group>.<key>" ("accelerometer.floor_ratio"). A bare number bounds the side that is worse, as
/// for the channels; a limited metric that cannot be measured (NaN: the model has no triad, the
/// logs no gyros, or no two positions in the same placement for the angles) fails.
///
/// Header-only for the same reason as metrics.h: the spec's fuzz target links spec.cc alone.

#include <array>
#include <string>
#include <string_view>

#include "metrics.h"

namespace thermocal::cli {

struct TriadMetricDef {
  std::string_view group;        ///< "accelerometer" (triad_validate.h), "gyro" (gyro_validate.h)
  std::string_view key;          ///< within the group
  std::string_view description;  ///< one line, for the reports
  std::string_view unit;         ///< "m/s^2", "mrad", "ratio"
  Worse worse;
};

// clang-format off
inline constexpr std::array<TriadMetricDef, 11> kTriadMetrics = {{
  {"accelerometer", "norm_error_rms_m_s2", "RMS over the static positions of |K(T)(a - b(T))| - g, compensated", "m/s^2", Worse::kHigher},
  {"accelerometer", "norm_error_max_m_s2", "largest | |K(T)(a - b(T))| - g | over the static positions", "m/s^2", Worse::kHigher},
  {"accelerometer", "floor_ratio", "norm_error_rms / the RMS of the positions' noise floors", "ratio", Worse::kHigher},
  {"accelerometer", "improvement", "RMS of |a| - g uncompensated / compensated", "ratio", Worse::kLower},
  {"accelerometer", "angle_error_rms_mrad", "RMS angle between compensated vectors of the same placement at different soaks", "mrad", Worse::kHigher},
  {"accelerometer", "angle_error_max_mrad", "largest angle between compensated vectors of the same placement at different soaks", "mrad", Worse::kHigher},
  {"gyro", "residual_rms_rad_s", "RMS over the static positions and axes of the compensated gyro minus the Earth rate taken off (gyro_validate.h)", "rad/s", Worse::kHigher},
  {"gyro", "residual_max_rad_s", "largest |position residual| over the positions and axes", "rad/s", Worse::kHigher},
  {"gyro", "floor_ratio", "residual_rms / the RMS of the positions' floors (white noise of the mean and the Earth-rate floor)", "ratio", Worse::kHigher},
  {"gyro", "improvement", "RMS of the position residuals uncompensated / compensated", "ratio", Worse::kLower},
  {"gyro", "g_improvement", "RMS of the position residuals without the g-sensitivity / with it (1 without G in the model)", "ratio", Worse::kLower},
}};
// clang-format on

/// "accelerometer.floor_ratio".
inline std::string TriadMetricName(const TriadMetricDef& m) {
  return std::string(m.group) + "." + std::string(m.key);
}

/// The row of (group, key), or nullptr.
constexpr const TriadMetricDef* FindTriadMetric(std::string_view group, std::string_view key) {
  for (const TriadMetricDef& m : kTriadMetrics)
    if (m.group == group && m.key == key) return &m;
  return nullptr;
}

/// The row of a full name "<group>.<key>", or nullptr.
constexpr const TriadMetricDef* FindTriadMetric(std::string_view name) {
  const std::size_t dot = name.find('.');
  if (dot == std::string_view::npos) return nullptr;
  return FindTriadMetric(name.substr(0, dot), name.substr(dot + 1));
}

}  // namespace thermocal::cli
