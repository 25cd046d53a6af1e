#pragma once
/// \file simulator_triad.h
/// \brief (internal to chamber) The simulator's accelerometer triad errors (chamber/simulator.h):
/// their parsing and checks, their JSON, the truth block; and the monomial evaluation all of the
/// simulator's descriptions use.

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "chamber/simulator.h"

namespace thermocal::chamber {
class JsonField;
}

namespace thermocal::chamber::internal {

/// Horner evaluation of sum_j c_j x^j.
inline double Polynomial(const std::vector<double>& c, double x) {
  double v = 0.0;
  for (auto it = c.rbegin(); it != c.rend(); ++it) v = v * x + *it;
  return v;
}

/// `"accelerometer_axes": {"reference_c", "non_orthogonality_rad": {"xy", "xz", "yz"}}`.
AccelAxesSpec ParseAccelAxes(const JsonField& f);
/// Triad errors need the three accelerometers and are refused on gyros (InputError at the field).
void CheckTriadErrors(const JsonField& top, const SensorDescription& s);
/// The description's accelerometer_axes object.
nlohmann::json AccelAxesJson(const AccelAxesSpec& a);
/// `"gyro_g_sensitivity": {"rad_s_per_g": [[Gxx, Gxy, Gxz], [...], [...]]}`; needs the three
/// gyro channels (InputError at the field).
Eigen::Matrix3d ParseGyroGSensitivity(const JsonField& f, const SensorDescription& s);
/// The description's gyro_g_sensitivity object.
nlohmann::json GyroGSensitivityJson(const Eigen::Matrix3d& g);
/// The truth's gyro_g_sensitivity block: G and the zero-g offsets on the grid.
nlohmann::json GyroGTruthJson(const SensorDescription& sensor, const std::vector<double>& grid);
/// `"gyro_axes": {"reference_c", "misalignment_rad": {"xy", "xz", "yx", "yz", "zx", "zy"}}`.
GyroAxesSpec ParseGyroAxes(const JsonField& f);
/// Gyro scale errors or misalignment need the three gyro channels (InputError at the field).
void CheckGyroScaleErrors(const JsonField& top, const SensorDescription& s);
/// The description's gyro_axes object.
nlohmann::json GyroAxesJson(const GyroAxesSpec& a);
/// The truth's gyro_scale block on the grid: δM, θ and S (row-major).
nlohmann::json GyroScaleTruthJson(const SensorDescription& sensor, const std::vector<double>& grid);
/// The truth's attitude.spins list: per spin step its times, rate and the up direction.
nlohmann::json SpinsJson(const Profile& p);

/// The truth's accelerometer_triad block on the temperature grid (docs/simulator.md).
nlohmann::json TriadTruthJson(const SensorDescription& sensor, const std::vector<double>& grid);

}  // namespace thermocal::chamber::internal
