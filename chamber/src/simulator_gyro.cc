// The simulator's gyro scale factors and misalignment (chamber/simulator.h, docs/simulator.md):
// S(T) = diag(1 + dM) U, their parsing, JSON and truth block, and the truth's list of rate-table
// spins.
#include <fmt/core.h>

#include <Eigen/Dense>

#include <array>
#include <cmath>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "simulator_triad.h"

namespace thermocal::chamber {

using internal::Polynomial;
using nlohmann::json;

Eigen::Matrix3d GyroAxesSpec::Angles(double temp_c) const {
  Eigen::Matrix3d th = Eigen::Matrix3d::Zero();
  for (std::size_t k = 0; k < kGyroAxisPairs.size(); ++k)
    th(kGyroAxisPairs[k][0], kGyroAxisPairs[k][1]) =
        Polynomial(misalignment_rad[k], temp_c - reference_c);
  return th;
}

bool SensorDescription::HasGyroScaleErrors() const {
  if (!gyro_axes.empty()) return true;
  for (int ch = 0; ch < 3; ++ch)
    if (channels[ch] && !channels[ch]->scale_error_coefficients.empty()) return true;
  return false;
}

Eigen::Matrix3d SensorDescription::GyroScaleMatrix(double temp_c) const {
  Eigen::Matrix3d u = Eigen::Matrix3d::Identity() + gyro_axes.Angles(temp_c);
  for (int i = 0; i < 3; ++i) {
    const double n = u.row(i).norm();
    if (!(n > 0.0) || !std::isfinite(n))
      throw InputError(source, fmt::format("gyro_axes: the misalignment at {:.4g} degC is not "
                                           "finite",
                                           temp_c));
    u.row(i) *= (channels[i] ? 1.0 + channels[i]->ScaleError(temp_c) : 1.0) / n;
  }
  return u;
}

namespace internal {

GyroAxesSpec ParseGyroAxes(const JsonField& f) {
  f.OnlyKeys({"reference_c", "misalignment_rad", "comment"});
  GyroAxesSpec a;
  if (const auto v = f.Find("reference_c")) a.reference_c = v->NumberIn(-100.0, 200.0);
  const JsonField m = f["misalignment_rad"];
  m.OnlyKeys({"xy", "xz", "yx", "yz", "zx", "zy", "comment"});
  for (std::size_t k = 0; k < kGyroAxisPairNames.size(); ++k)
    if (const auto v = m.Find(kGyroAxisPairNames[k])) {
      a.misalignment_rad[k] = v->Numbers();
      for (std::size_t j = 0; j < a.misalignment_rad[k].size(); ++j)
        if (!(std::abs(a.misalignment_rad[k][j]) < 0.5))
          v->At(j).Fail("|misalignment coefficient| must be < 0.5 rad");
    }
  return a;
}

void CheckGyroScaleErrors(const JsonField& top, const SensorDescription& s) {
  if (!s.HasGyroScaleErrors()) return;
  for (int ch = 0; ch < 3; ++ch)
    if (!s.channels[ch])
      top["channels"].Fail(fmt::format(
          "gyro scale-factor errors or misalignment need all three gyro channels; {} is missing",
          ColumnName(SensorChannel(ch))));
}

json GyroAxesJson(const GyroAxesSpec& a) {
  json m = json::object();
  for (std::size_t k = 0; k < kGyroAxisPairNames.size(); ++k)
    m[kGyroAxisPairNames[k]] = a.misalignment_rad[k];
  return {{"reference_c", a.reference_c}, {"misalignment_rad", m}};
}

json GyroScaleTruthJson(const SensorDescription& sensor, const std::vector<double>& grid) {
  std::array<std::vector<double>, 3> se;
  std::array<std::vector<double>, 6> th;
  std::vector<std::array<double, 9>> s_rows;
  for (const double g : grid) {
    for (int i = 0; i < 3; ++i) se[i].push_back(sensor.channels[i]->ScaleError(g));
    const Eigen::Matrix3d a = sensor.gyro_axes.Angles(g);
    for (std::size_t k = 0; k < kGyroAxisPairs.size(); ++k)
      th[k].push_back(a(kGyroAxisPairs[k][0], kGyroAxisPairs[k][1]));
    const Eigen::Matrix3d s = sensor.GyroScaleMatrix(g);
    s_rows.push_back(
        {s(0, 0), s(0, 1), s(0, 2), s(1, 0), s(1, 1), s(1, 2), s(2, 0), s(2, 1), s(2, 2)});
  }
  json mis = json::object();
  for (std::size_t k = 0; k < kGyroAxisPairNames.size(); ++k) mis[kGyroAxisPairNames[k]] = th[k];
  return {{"model",
           "gyro = S omega + b, S = diag(1 + scale_error) U, U's rows the sensitive axes "
           "(e_i + sum_j theta_ij e_j) / |...|"},
          {"axes", GyroAxesJson(sensor.gyro_axes)},
          {"scale_error", {{"x", se[0]}, {"y", se[1]}, {"z", se[2]}}},
          {"misalignment_rad", mis},
          {"s_row_major", s_rows}};
}

json SpinsJson(const Profile& p) {
  json spins = json::array();
  double t = 0.0;
  for (std::size_t i = 0; i < p.steps.size(); ++i) {
    const ProfileStep& s = p.steps[i];
    if (s.kind == ProfileStep::Kind::kSpin) {
      const Eigen::Vector3d up = p.AttitudeAt(t).Up();
      spins.push_back({{"step", i + 1},
                       {"start_s", t},
                       {"constant_from_s", t + s.spin_ramp_s},
                       {"constant_to_s", t + s.duration_s - s.spin_ramp_s},
                       {"end_s", t + s.duration_s},
                       {"rate_dps", s.spin_rate_dps},
                       {"up", {up.x(), up.y(), up.z()}}});
    }
    t += s.duration_s;
  }
  return spins;
}

}  // namespace internal
}  // namespace thermocal::chamber
