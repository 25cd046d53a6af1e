#pragma once
// Rate-table chamber runs for the gyro scale tests: soaks at given temperatures, at each a
// settling time z up, then a rates step (faces +x, +y, +z, each at ±50, ±100, ±200 deg/s), and
// the triad sensor (tests/triad_test_util.h) with gyro scale-factor errors and misalignment.
#include <fmt/core.h>

#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "triad_test_util.h"

namespace thermocal::testing {

/// The profile document: settle_min z up at each soak, then the rates step, ramps at 2 degC/min.
/// With positions the settle comes before them and again (settle_min) before the rates.
/// positions > 0: that many static orientations (1 min each, a Fibonacci lattice turned by a
/// seeded rotation, another per soak) before the rates, for the accelerometer triad and the gyro
/// offsets of `fit`.
inline std::string RateTableProfileJson(const std::vector<double>& soak_c, double dwell_s = 30.0,
                                        double settle_min = 25.0, int positions = 0) {
  const std::string axes = R"("+x", "+y", "+z")";
  std::string steps;
  double temp = soak_c.front();
  for (const double t : soak_c) {
    if (t != temp)
      steps += fmt::format(R"({{"turn": {{"up": [0, 0, 1]}}, "turn_s": 10}}, )"
                           R"({{"ramp": {}, "rate_c_per_min": 2.0}}, )",
                           t);
    temp = t;
    if (positions > 0)
      steps += fmt::format(R"({{"soak": {}}}, {{"positions": {}, "dwell_min": 1, "turn_s": 15, )"
                           R"("seed": {}}}, )",
                           settle_min, positions, static_cast<int>(t + 1000));
    steps += fmt::format(
        R"({{"soak": {}}}, {{"rates": {{"axes": [{}], "rates_dps": [50, -50, 100, -100, 200, -200],)"
        R"( "dwell_s": {}}}, "spin_s": 3, "turn_s": 10, "rest_s": 5}}, )",
        settle_min, axes, dwell_s);
  }
  steps += R"({"soak": 1})";
  return fmt::format(R"({{"format": "thermocal.profile", "version": 1, "name": "rate-table",)"
                     R"( "start_c": {}, "steps": [{}]}})",
                     soak_c.front(), steps);
}

/// The triad sensor with gyro scale-factor errors of 0.1..0.3 % drifting by 60..100 ppm/degC and
/// misalignment of 0.5..2 mrad, some drifting by ~1e-5 rad/degC.
inline chamber::SensorDescription RateTableSensor() {
  chamber::SensorDescription s = TriadSensor();
  s.channels[0]->scale_error_coefficients = {3.0e-3, 1.0e-4, 5.0e-7};
  s.channels[1]->scale_error_coefficients = {-2.0e-3, -6.0e-5};
  s.channels[2]->scale_error_coefficients = {1.0e-3, 8.0e-5, -3.0e-7};
  s.gyro_axes.reference_c = 25.0;
  s.gyro_axes.misalignment_rad = {std::vector<double>{2.0e-3, 1.0e-5},
                                  {-1.0e-3},
                                  {1.5e-3},
                                  {5.0e-4, -5.0e-6},
                                  {-8.0e-4},
                                  {1.2e-3, 4.0e-6}};
  return s;
}

}  // namespace thermocal::testing
