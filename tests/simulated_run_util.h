#pragma once
// Simulated chamber runs written as CSV for the tests of the streamed commands
// (fit_stream_test, validate_stream_test): a gyro with spikes (motion) and an accelerometer,
// soaks and 2 degC/min ramps through -10 and 60 degC (2 h), a 90 s gap in the hot soak; and a
// turned unit's multi-position run.
#include <fmt/core.h>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "profile_test_util.h"

namespace thermocal::testing {

/// Removes the rows r with drop[r] from every column of `log` (gaps cut into a run).
inline void DropRows(chamber::ChamberLog* log, const std::vector<bool>& drop) {
  for (auto& col : log->columns) {
    if (col.empty()) continue;
    std::vector<double> kept;
    kept.reserve(col.size());
    for (std::size_t r = 0; r < col.size(); ++r)
      if (!drop[r]) kept.push_back(col[r]);
    col = std::move(kept);
  }
}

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

/// A multi-position run (data/profiles/multi-position.json `times` times over: at 1 Hz and three
/// times, 66 k rows, five replay pieces) simulated by the CLI with the triad sensor
/// (data/sensors/consumer-mems-triad.json) at `hz` and `seed`, written to dir /
/// "multi-position-<hz>hz.csv"; returns the path ("" when the profile cannot be written).
inline std::string WriteMultiPositionRun(const TempDir& dir, double hz, int seed, int times = 3) {
  const std::string source = THERMOCAL_SOURCE_DIR;
  nlohmann::json profile =
      nlohmann::json::parse(Slurp(source + "/data/profiles/multi-position.json"));
  const nlohmann::json steps = profile.at("steps");
  for (int k = 1; k < times; ++k)
    for (const nlohmann::json& step : steps) profile["steps"].push_back(step);
  const std::string profile_path = dir / fmt::format("multi-position-x{}.json", times);
  std::FILE* f = std::fopen(profile_path.c_str(), "w");
  if (!f) return "";
  std::fputs(profile.dump().c_str(), f);
  std::fclose(f);
  const std::string path = dir / fmt::format("multi-position-{}hz.csv", hz);
  const RunResult r = RunThermocal(
      fmt::format("-q simulate --profile {} --sensor {}/data/sensors/consumer-mems-triad.json "
                  "--rate-hz {} --seed {} --out {}",
                  profile_path, source, hz, seed, path),
      dir);
  if (r.exit_code != 0) return "";
  return path;
}

}  // namespace thermocal::testing
