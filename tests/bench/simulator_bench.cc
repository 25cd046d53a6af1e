// Speed of the simulator pieces: the thermal chain (thermal_models/thermal_chain.h) over a 24-hour
// drive sampled at 1 Hz (86 400 kinks, with and without reinitialisation at every sample, with and
// without forward sensitivities), a full simulation of the standard profile at 10 Hz, and the
// canonical CSV writer (chamber/writer.h) on one million rows.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "thermal_models/thermal_chain.h"

namespace {

namespace models = thermocal::models;
namespace chamber = thermocal::chamber;

/// A smooth 24 h drive at 1 Hz: slow sine cycles between -40 and +85 degC.
const models::DriveSignal& Drive24h() {
  static const models::DriveSignal d = [] {
    models::DriveSignal s;
    for (int k = 0; k <= 86400; ++k) {
      s.time_s.push_back(k);
      s.temp_c.push_back(22.5 + 62.5 * std::sin(2.0 * 3.14159265358979 * k / 28800.0));
    }
    return s;
  }();
  return d;
}

void BM_ThermalChain24h(benchmark::State& state) {
  const models::DriveSignal& drive = Drive24h();
  models::ThermalChainParams params;
  params.tau_s = {240.0, 30.0};
  params.self_heating_c = 1.0;
  models::ThermalChainOptions o;
  o.reinit_at_drive_samples = state.range(0) != 0;
  o.sensitivities = state.range(1) != 0;
  for (auto _ : state) {
    const models::ThermalChainResult r =
        models::SimulateThermalChain(drive, params, drive.time_s, o);
    benchmark::DoNotOptimize(r.temp_c.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(drive.time_s.size()));
}
BENCHMARK(BM_ThermalChain24h)
    ->ArgNames({"reinit", "sens"})
    ->Args({1, 0})
    ->Args({0, 0})
    ->Args({1, 1})
    ->Args({0, 1})
    ->Unit(benchmark::kMillisecond);

/// The bundled data (THERMOCAL_SOURCE_DIR is defined by tests/CMakeLists.txt).
std::string DataFile(const char* relative) {
  return (std::filesystem::path(THERMOCAL_SOURCE_DIR) / "data" / relative).string();
}

void BM_SimulateStandard10Hz(benchmark::State& state) {
  const chamber::Profile profile = chamber::LoadProfile(DataFile("profiles/standard.json"));
  const chamber::SensorDescription sensor =
      chamber::LoadSensor(DataFile("sensors/consumer-mems.json"));
  chamber::SimulationOptions o;
  o.rate_hz = 10.0;
  std::size_t rows = 0;
  for (auto _ : state) {
    const chamber::SimulationResult r = chamber::Simulate(profile, sensor, o);
    rows = r.log.rows();
    benchmark::DoNotOptimize(r.log.columns.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(rows));
}
BENCHMARK(BM_SimulateStandard10Hz)->Unit(benchmark::kMillisecond);

void BM_WriteCsv1M(benchmark::State& state) {
  chamber::ChamberLog log;
  const std::size_t n = 1000000;
  for (int c = 0; c < chamber::kNumColumns; ++c) log.columns[c].resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    log.columns[0][k] = 0.01 * static_cast<double>(k);
    for (int c = 1; c < chamber::kNumColumns; ++c)
      log.columns[c][k] = std::sin(1e-3 * static_cast<double>(k) + c) * (c < 4 ? 50.0 : 1e-2);
  }
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::ostringstream out;
    chamber::WriteCanonicalCsv(out, log);
    bytes = out.str().size();
    benchmark::DoNotOptimize(bytes);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(n));
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(bytes));
}
BENCHMARK(BM_WriteCsv1M)->Unit(benchmark::kMillisecond);

}  // namespace
