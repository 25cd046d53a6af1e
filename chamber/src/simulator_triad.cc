// The simulator's accelerometer triad errors (chamber/simulator.h, docs/simulator.md): scale
// errors and non-orthogonality against temperature, M(T) = diag(1 + dM) U, the true calibration
// K = M^-1 and offsets b, their parsing, JSON and truth block.
#include "simulator_triad.h"

#include <fmt/core.h>

#include <Eigen/Dense>

#include <array>
#include <cmath>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"

namespace thermocal::chamber {

using internal::Polynomial;
using nlohmann::json;

double ChannelSpec::ScaleError(double temp_c) const {
  return Polynomial(scale_error_coefficients, temp_c - reference_c);
}

Eigen::Vector3d AccelAxesSpec::Angles(double temp_c) const {
  const double d = temp_c - reference_c;
  return {Polynomial(xy_rad, d), Polynomial(xz_rad, d), Polynomial(yz_rad, d)};
}

bool SensorDescription::HasAccelTriadErrors() const {
  if (!accel_axes.empty()) return true;
  for (int ch = 3; ch < kNumSensorChannels; ++ch)
    if (channels[ch] && !channels[ch]->scale_error_coefficients.empty()) return true;
  return false;
}

Eigen::Matrix3d SensorDescription::AccelAxesMatrix(double temp_c) const {
  const Eigen::Vector3d th = accel_axes.Angles(temp_c);
  const double sxy = std::sin(th[0]), sxz = std::sin(th[1]);
  if (!(1.0 - sxy * sxy - sxz * sxz > 0.0) || !th.allFinite())
    throw InputError(source, fmt::format("accelerometer_axes: the non-orthogonality at {:.4g} degC "
                                         "(xy {:.4g}, xz {:.4g} rad) leaves no x axis",
                                         temp_c, th[0], th[1]));
  Eigen::Matrix3d u;
  u << std::sqrt(1.0 - sxy * sxy - sxz * sxz), sxy, sxz,  //
      0.0, std::cos(th[2]), std::sin(th[2]),              //
      0.0, 0.0, 1.0;
  for (int i = 0; i < 3; ++i)
    if (channels[3 + i]) u.row(i) *= 1.0 + channels[3 + i]->ScaleError(temp_c);
  return u;
}

Eigen::Matrix3d SensorDescription::AccelTriadK(double temp_c) const {
  return AccelAxesMatrix(temp_c).inverse();
}

Eigen::Vector3d SensorDescription::AccelTriadOffset(double temp_c) const {
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i)
    if (channels[3 + i]) b[i] = channels[3 + i]->SteadyStateOffset(temp_c);
  b[2] -= kStandardGravity;
  return b;
}

namespace internal {

// "accelerometer_axes": {"reference_c", "non_orthogonality_rad": {"xy", "xz", "yz"}}
AccelAxesSpec ParseAccelAxes(const JsonField& f) {
  f.OnlyKeys({"reference_c", "non_orthogonality_rad", "comment"});
  AccelAxesSpec a;
  if (const auto v = f.Find("reference_c")) a.reference_c = v->NumberIn(-100.0, 200.0);
  const JsonField n = f["non_orthogonality_rad"];
  n.OnlyKeys({"xy", "xz", "yz", "comment"});
  if (const auto v = n.Find("xy")) a.xy_rad = v->Numbers();
  if (const auto v = n.Find("xz")) a.xz_rad = v->Numbers();
  if (const auto v = n.Find("yz")) a.yz_rad = v->Numbers();
  return a;
}

// Triad errors need the three accelerometers (raw = M g Up + b mixes them), and the axes must
// stay axes (|sin θ_xy|² + |sin θ_xz|² < 1 over the simulated range is checked where the range is
// known: Simulate). Gyro scale-factor errors are the gyro scale model's (simulator_gyro.cc).
void CheckTriadErrors(const JsonField& top, const SensorDescription& s) {
  const JsonField channels = top["channels"];
  if (!s.HasAccelTriadErrors()) return;
  for (int ch = 3; ch < kNumSensorChannels; ++ch)
    if (!s.channels[ch])
      channels.Fail(fmt::format(
          "accelerometer scale-factor errors or non-orthogonality need all three accelerometer "
          "channels; {} is missing",
          ColumnName(SensorChannel(ch))));
}

json AccelAxesJson(const AccelAxesSpec& a) {
  return {{"reference_c", a.reference_c},
          {"non_orthogonality_rad", {{"xy", a.xy_rad}, {"xz", a.xz_rad}, {"yz", a.yz_rad}}}};
}

/// The triad truth on the grid: scale errors, angles, and the calibration K = M^-1 (row-major)
/// and b (gravity removed) that undo them.
json TriadTruthJson(const SensorDescription& sensor, const std::vector<double>& grid) {
  std::array<std::vector<double>, 3> se, th;
  std::vector<std::array<double, 9>> k_rows;
  std::vector<std::array<double, 3>> offsets;
  for (const double g : grid) {
    const Eigen::Vector3d a = sensor.accel_axes.Angles(g);
    for (int i = 0; i < 3; ++i) {
      se[i].push_back(sensor.channels[3 + i]->ScaleError(g));
      th[i].push_back(a[i]);
    }
    const Eigen::Matrix3d k = sensor.AccelTriadK(g);
    k_rows.push_back(
        {k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1), k(1, 2), k(2, 0), k(2, 1), k(2, 2)});
    const Eigen::Vector3d b = sensor.AccelTriadOffset(g);
    offsets.push_back({b[0], b[1], b[2]});
  }
  return {{"model", "raw = M (g up) + b, M = diag(1 + scale_error) U; calibration K = M^-1"},
          {"axes", AccelAxesJson(sensor.accel_axes)},
          {"scale_error", {{"x", se[0]}, {"y", se[1]}, {"z", se[2]}}},
          {"non_orthogonality_rad", {{"xy", th[0]}, {"xz", th[1]}, {"yz", th[2]}}},
          {"k_row_major", k_rows},
          {"offset_m_s2", offsets}};
}

Eigen::Matrix3d ParseGyroGSensitivity(const JsonField& f, const SensorDescription& s) {
  f.OnlyKeys({"rad_s_per_g", "comment"});
  const JsonField rows = f["rad_s_per_g"];
  if (!rows.IsArray() || rows.Size() != 3) rows.Fail("expected 3 rows of 3 numbers [rad/s per g]");
  Eigen::Matrix3d g;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::vector<double> r = rows.At(i).Numbers();
    if (r.size() != 3) rows.At(i).Fail("expected 3 numbers [rad/s per g]");
    for (std::size_t j = 0; j < 3; ++j) {
      if (!(std::abs(r[j]) < 1.0)) rows.At(i).At(j).Fail("|G| must be < 1 rad/s per g");
      g(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = r[j];
    }
  }
  for (int ch = 0; ch < 3; ++ch)
    if (!s.channels[ch])
      f.Fail(fmt::format("gyro g-sensitivity needs all three gyro channels; {} is missing",
                         ColumnName(SensorChannel(ch))));
  return g;
}

json GyroGSensitivityJson(const Eigen::Matrix3d& g) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({g(i, 0), g(i, 1), g(i, 2)});
  return {{"rad_s_per_g", rows}};
}

json GyroGTruthJson(const SensorDescription& sensor, const std::vector<double>& grid) {
  const Eigen::Matrix3d& g = sensor.gyro_g_sensitivity;
  std::vector<std::array<double, 3>> zero_g;
  for (const double t : grid) {
    std::array<double, 3> b{};
    for (int i = 0; i < 3; ++i) b[i] = sensor.channels[i]->SteadyStateOffset(t) - g(i, 2);
    zero_g.push_back(b);
  }
  json out = GyroGSensitivityJson(g);
  out["model"] = "gyro = zero_g_offset(T) + G up + body rate; up the unit specific force";
  out["zero_g_offset_rad_s"] = zero_g;
  return out;
}

}  // namespace internal
}  // namespace thermocal::chamber
