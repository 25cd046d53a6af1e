#pragma once
/// \file gyro_rate_io.h
/// \brief The gyro scale factors and misalignment in model.json ("triad": {"gyro_scale": ...}):
/// what `fit --rate-table-dps` writes from a log's rate-table steps (thermal_models/
/// gyro_rate_fit.h), and what compensate reads. docs/model-format.md has the layout.
///
/// The record holds S(T) (nine Chebyshev polynomials of one order in T over the calibrated range,
/// T clamped to it; corrected gyro = S(T)⁻¹ (gyro − offset), the offset being the gyro channels'
/// offset models), the covariance of each row's coefficients, the rate table's rates and the
/// figures of the fit. S is relative to the fixture's axes (mounting misalignment included).

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "chamber/json_fields.h"
#include "thermal_models/gyro_rate_fit.h"

namespace thermocal::cli {

enum class TemperatureSource;

struct GyroScaleRecord {
  TemperatureSource temperature_source{};
  models::GyroScaleModel model;
  /// Per gyro axis i: the covariance of S_i0's, S_i1's, S_i2's coefficients (3 (order + 1)).
  std::array<Eigen::MatrixXd, 3> covariance;
  int offset_order = 0, faces = 0, temperatures = 0;
  std::vector<double> table_rates_dps;  ///< the rates given (--rate-table-dps)
  double rate_tolerance = 0;
  std::size_t steps = 0, steps_skipped = 0;
  std::array<double, 3> chi2{}, dof{}, residual_rms_rad_s{};
  double axes_condition = 0, condition_number = 0;
  std::vector<std::string> notes;

  /// Standard deviation of each S entry at T.
  Eigen::Matrix3d SSigma(double temp_c) const;
};

GyroScaleRecord MakeGyroScaleRecord(const models::GyroRateFitResult& fit, TemperatureSource source,
                                    const std::vector<double>& rates_dps, double rate_tolerance,
                                    std::size_t steps, std::size_t steps_skipped);

nlohmann::json ToJson(const GyroScaleRecord& g);
/// Throws chamber::InputError (via the field) naming file, line:column and the JSON path.
GyroScaleRecord GyroScaleRecordFromJson(const chamber::JsonField& n);

/// The largest relative error S leaves uncorrected over its range: max over T of the largest
/// singular value of S(T) − I (|S ω − ω| / |ω| at worst).
double WorstUncorrectedScaleError(const GyroScaleRecord& g);

/// The warning of a command that cannot carry S (`what`: "the PX4 parameters", "the lookup
/// tables"), with its worst-case size at the table's highest rate.
std::string GyroScaleNotCarriedWarning(const GyroScaleRecord& g, const std::string& what);

/// "gyro scale: 72 rate steps at 4 temperatures on 3 faces, order 1; S at 35.0 degC diagonal
/// 1.00312 / 0.99795 / 1.00083 (sigma 8e-06), misalignment max 2.1 mrad"
std::string GyroScaleSummaryLine(const GyroScaleRecord& g);

}  // namespace thermocal::cli
