#pragma once
/// \file gyro_validate.h
/// \brief `thermocal validate` for the gyros of a model with the accelerometer triad: the gyro
/// position residuals (issue 11 item 5), per static position of each validated log.
///
/// At a static position the true rate is the Earth's. Per position and axis:
/// - residual = mean compensated gyro over the position's static rows − Ω_E sin φ n (the
///   vertical Earth rate along the calibrated up direction n, taken off when the model's
///   g-sensitivity was fitted with a latitude; without one nothing is taken off: G's diagonal
///   then holds it and compensate removed it);
/// - raw_residual: the same of the uncompensated gyro (offset, G n and all);
/// - residual_without_g: the compensated one with C(n) added back (the offsets only: what a model
///   without the g-sensitivity leaves), equal to residual when the model has no G;
/// - floor = sqrt(se² + σ_E²), se the standard error of the position's mean (white noise over
///   √rows), σ_E the Earth-rate floor: the horizontal Earth rate, whose direction the
///   accelerometer cannot see (Ω_E cos φ / √3 per axis with the latitude, Ω_E / √3 without;
///   thermal_models/gyro_g_sensitivity.h).
/// Positions whose model temperature moves by more than 0.5 degC are left out and counted (as in
/// the fit). Summary over all logs: RMS and max of the residuals, RMS of the floors and the ratio,
/// the RMS of the raw and without-G residuals. Reported on stdout and in report.json
/// ("gyro_position_residuals", docs/report-format.md), judged by the spec's triad.gyro limits
/// (triad_metrics.h) and plotted in report.html (triad_report_html.h).

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "model_io.h"
#include "position_sums.h"

namespace thermocal::cli {

struct GyroPositionCheck {
  std::size_t log = 0;
  int position = 0;
  double temp_c = 0;
  std::array<double, 3> up{};  ///< calibrated up direction n
  std::array<double, 3> residual_rad_s{}, raw_residual_rad_s{}, residual_without_g_rad_s{};
  std::array<double, 3> se_rad_s{}, floor_rad_s{};
};

struct GyroValidation {
  std::vector<GyroPositionCheck> positions;
  std::size_t positions_skipped = 0;
  bool has_g = false;                  ///< the model has the g-sensitivity
  std::optional<double> latitude_deg;  ///< the model's (Earth rate taken off)
  double earth_rate_floor_rad_s = 0;
  double residual_rms_rad_s = 0, residual_max_rad_s = 0, raw_residual_rms_rad_s = 0;
  double residual_without_g_rms_rad_s = 0;
  double floor_rms_rad_s = 0, floor_ratio = 0;  ///< ratio = residual_rms / floor_rms
};

/// The positions `a` of one log appended to `out` (Summarise after the last log). `sums`: per
/// position (position_sums.h), the triad's temperature source as the model sees it and each
/// gyro's raw − compensated (the log compensated by `model`); the caller gives only logs with the
/// three gyros and accelerometer axes compensated. Needs model.accel_triad (else adds nothing);
/// std::invalid_argument when `sums` is not one per position.
void CheckGyroLog(const ModelFile& model, const chamber::PositionAnalysis& a,
                  const std::vector<PositionRowSums>& sums, std::size_t log_index,
                  GyroValidation* out);

/// Fills the summary figures from the positions.
void Summarise(GyroValidation* v);

nlohmann::json ToJson(const GyroValidation& v);
/// The line validate prints.
std::string GyroValidationText(const GyroValidation& v);

}  // namespace thermocal::cli
