#pragma once
// A simulated chamber run written as CSV for the tests of the streamed commands
// (fit_stream_test, validate_stream_test): a gyro with spikes (motion) and an accelerometer,
// soaks and 2 degC/min ramps through -10 and 60 degC (2 h), a 90 s gap in the hot soak.
#include <fmt/core.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "profile_test_util.h"

namespace thermocal::testing {

/// The run at `rate_hz` with seed `seed`, written to dir / "sim-<rate>hz.csv"; returns the path.
/// With `resent_row` > 0, that row is followed by a copy of itself 100 us later (a sample resent:
/// "sim-<rate>hz-resent.csv").
inline std::string WriteSimulatedRun(const TempDir& dir, double rate_hz, std::uint64_t seed,
                                     std::size_t resent_row = 0) {
  chamber::SensorDescription s;
  s.name = "stream-imu";
  s.thermal.case_tau_s = 120;
  s.thermal.die_tau_s = 10;
  s.sensor_thermometer.noise_c = 0.01;
  s.sensor_thermometer.quantisation_c = 1.0 / 256;
  chamber::ChannelSpec g;
  g.reference_c = 25;
  g.offset_coefficients = {2e-3, 8e-5, 1e-6, -1e-8};
  g.rate_coefficients = {0.05};
  g.noise_sigma = 1e-3;
  g.spike_probability = 2e-5;
  g.spike_amplitude_sigma = 40;
  s.channels[0] = g;
  chamber::ChannelSpec a;
  a.reference_c = 25;
  a.offset_coefficients = {9.80665 + 0.05, 1e-3, 1e-5, -5e-8};
  a.noise_sigma = 5e-3;
  s.channels[5] = a;
  chamber::SimulationOptions so;
  so.rate_hz = rate_hz;
  so.seed = seed;
  const chamber::Profile p =
      ProfileFromSteps(25, {{10, 0}, {-10, 2.0}, {15, 0}, {60, 2.0}, {15, 0}, {25, 2.0}, {10, 0}});
  chamber::ChamberLog log = chamber::Simulate(p, s, so).log;
  // A gap of 90 s in the middle of the hot soak.
  const std::size_t n = log.rows(), cut = n * 55 / 100,
                    drop = static_cast<std::size_t>(90 * rate_hz);
  for (auto& col : log.columns)
    if (!col.empty())
      col.erase(col.begin() + static_cast<std::ptrdiff_t>(cut),
                col.begin() + static_cast<std::ptrdiff_t>(cut + drop));
  // A sample resent 100 us after it (a glitch in the time stamps: the smallest step of the log).
  if (resent_row > 0)
    for (int c = 0; c < chamber::kNumColumns; ++c) {
      auto& col = log.columns[c];
      if (col.empty()) continue;
      const double v = col[resent_row] + (c == static_cast<int>(chamber::Column::kTime) ? 1e-4 : 0);
      col.insert(col.begin() + static_cast<std::ptrdiff_t>(resent_row + 1), v);
    }
  const std::string path =
      dir / fmt::format("sim-{}hz{}.csv", rate_hz, resent_row > 0 ? "-resent" : "");
  chamber::WriteCanonicalCsvFile(path, log, {});
  return path;
}

}  // namespace thermocal::testing
