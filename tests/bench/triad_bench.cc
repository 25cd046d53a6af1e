// Speed of the accelerometer triad calibration at the scale of issue 11: a 6.5 h multi-position
// run at 10 Hz (6 soaks x 12 orientations, 2 min dwells: ~235 k rows, 72 positions). The run is
// simulated once; the benchmarks time the joint fit alone (FitTriad, with the order rule, per-soak
// estimates and covariance) and the steps from the log in memory to the model (FindPositions,
// TriadObservations, FitTriad). docs/performance.md holds the figures.
#include <benchmark/benchmark.h>

#include <memory>

#include "../triad_test_util.h"
#include "chamber/positions.h"
#include "thermal_models/triad_fit.h"

namespace {

using namespace thermocal;

const chamber::SimulationResult& Run() {
  static const std::unique_ptr<chamber::SimulationResult> run = [] {
    testing::MultiPositionPlan plan;
    plan.soak_c = {-20.0, 0.0, 20.0, 40.0, 60.0, 80.0};
    plan.directions = {testing::IcosahedronDirections()};
    plan.settle_min = 30.0;
    plan.dwell_min = 2.0;
    chamber::SimulationOptions so;
    so.rate_hz = 10.0;
    return std::make_unique<chamber::SimulationResult>(
        chamber::Simulate(testing::MultiPositionProfile(plan), testing::TriadSensor(), so));
  }();
  return *run;
}

void BM_TriadFit72(benchmark::State& state) {
  const std::vector<models::TriadObservation> obs =
      chamber::TriadObservations(chamber::FindPositions(Run().log, {}), 0.5);
  for (auto _ : state) {
    const models::TriadFitResult r = models::FitTriad(obs, {});
    benchmark::DoNotOptimize(r.model.coefficients.data());
  }
  state.counters["positions"] = static_cast<double>(obs.size());
}
BENCHMARK(BM_TriadFit72)->Unit(benchmark::kMillisecond);

void BM_PositionsAndTriadFit(benchmark::State& state) {
  const chamber::ChamberLog& log = Run().log;
  for (auto _ : state) {
    const chamber::PositionAnalysis a = chamber::FindPositions(log, {});
    const models::TriadFitResult r = models::FitTriad(chamber::TriadObservations(a, 0.5), {});
    benchmark::DoNotOptimize(r.model.coefficients.data());
  }
  state.counters["rows"] = static_cast<double>(log.time().size());
}
BENCHMARK(BM_PositionsAndTriadFit)->Unit(benchmark::kMillisecond);

}  // namespace
