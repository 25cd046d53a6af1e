#pragma once
// Multi-position chamber runs for the triad tests and benchmark: soaks at given temperatures, at
// each a settling time z up, then the unit turned through a list of orientations (dwell each),
// and the bundled consumer MEMS sensor with accelerometer scale-factor errors and
// non-orthogonality against temperature (the simulator's triad errors, chamber/simulator.h).
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"

namespace thermocal::testing {

/// The 12 vertices of an icosahedron: directions spread evenly over the sphere.
inline std::vector<Eigen::Vector3d> IcosahedronDirections() {
  const double phi = 0.5 * (1.0 + std::sqrt(5.0));
  std::vector<Eigen::Vector3d> d;
  for (double a : {-1.0, 1.0})
    for (double b : {-phi, phi}) {
      d.emplace_back(0.0, a, b);
      d.emplace_back(a, b, 0.0);
      d.emplace_back(b, 0.0, a);
    }
  for (Eigen::Vector3d& v : d) v.normalize();
  return d;
}

/// `count` directions uniform on the sphere (seeded).
inline std::vector<Eigen::Vector3d> RandomDirections(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector3d> d;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d v(n(rng), n(rng), n(rng));
    d.push_back(v.normalized());
  }
  return d;
}

struct MultiPositionPlan {
  std::vector<double> soak_c;                            ///< soak setpoints
  std::vector<std::vector<Eigen::Vector3d>> directions;  ///< per soak (or one list for all)
  double ramp_c_per_min = 2.0;
  double settle_min = 25.0;  ///< z up at each soak before the positions (the chain settles)
  double dwell_min = 1.0;    ///< per position
  double turn_s = 15.0;
};

inline chamber::Profile MultiPositionProfile(const MultiPositionPlan& plan) {
  chamber::Profile p;
  p.name = "multi-position";
  p.source = "multi-position";
  p.start_c = plan.soak_c.front();
  double temp = p.start_c;
  auto add = [&](chamber::ProfileStep s) { p.steps.push_back(s); };
  for (std::size_t k = 0; k < plan.soak_c.size(); ++k) {
    if (plan.soak_c[k] != temp) {
      chamber::ProfileStep r;
      r.kind = chamber::ProfileStep::Kind::kRamp;
      r.to_c = plan.soak_c[k];
      r.rate_c_per_min = plan.ramp_c_per_min;
      r.duration_s = 60.0 * std::abs(plan.soak_c[k] - temp) / plan.ramp_c_per_min;
      add(r);
      temp = plan.soak_c[k];
    }
    chamber::ProfileStep settle;
    settle.kind = chamber::ProfileStep::Kind::kSoak;
    settle.duration_s = 60.0 * plan.settle_min;
    settle.to_c = temp;
    add(settle);
    const auto& dirs = plan.directions[plan.directions.size() == 1 ? 0 : k];
    for (const Eigen::Vector3d& u : dirs) {
      chamber::ProfileStep turn;
      turn.kind = chamber::ProfileStep::Kind::kTurn;
      turn.duration_s = plan.turn_s;
      turn.to_c = temp;
      turn.attitude = chamber::Attitude::FromUp(u);
      add(turn);
      chamber::ProfileStep dwell = settle;
      dwell.duration_s = 60.0 * plan.dwell_min;
      add(dwell);
    }
    if (k + 1 == plan.soak_c.size()) break;
    chamber::ProfileStep back;  // z up for the ramp
    back.kind = chamber::ProfileStep::Kind::kTurn;
    back.duration_s = plan.turn_s;
    back.to_c = temp;
    back.attitude = chamber::Attitude::FromUp(Eigen::Vector3d::UnitZ());
    add(back);
  }
  return p;
}

/// The consumer MEMS sensor with triad errors of a MEMS accelerometer: scale-factor errors of
/// 0.1..0.2 % at 25 degC drifting by 60..100 ppm/degC (with curvature), non-orthogonality of
/// 1..2 mrad drifting by ~1e-5 rad/degC. Its accel_z bump is removed: the offsets are then cubic
/// in T, which the fit's orders can follow exactly (a bump is a separate test of the offset
/// models).
inline chamber::SensorDescription TriadSensor() {
  chamber::SensorDescription s =
      chamber::LoadSensor(std::string(THERMOCAL_SOURCE_DIR) + "/data/sensors/consumer-mems.json");
  s.channels[3]->scale_error_coefficients = {2.0e-3, 1.0e-4, 5.0e-7};
  s.channels[4]->scale_error_coefficients = {-1.5e-3, -8.0e-5, 3.0e-7};
  s.channels[5]->scale_error_coefficients = {1.0e-3, 6.0e-5};
  s.channels[5]->bumps.clear();
  s.accel_axes.reference_c = 25.0;
  s.accel_axes.xy_rad = {2.0e-3, 1.0e-5};
  s.accel_axes.xz_rad = {-1.5e-3};
  s.accel_axes.yz_rad = {1.0e-3, -8.0e-6};
  return s;
}

}  // namespace thermocal::testing
