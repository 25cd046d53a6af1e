// Speed of the accelerometer triad calibration at the scale of issue 11: a 6.5 h multi-position
// run at 10 Hz (6 soaks x 12 orientations, 2 min dwells: ~235 k rows, 72 positions). The run is
// simulated once; the benchmarks time the joint fit alone (FitTriad, with the order rule, per-soak
// estimates and covariance), the steps from the log in memory to the model (FindPositions,
// TriadObservations, FitTriad), and what `thermocal fit` does after reading the log
// (cli::FitLogs with the command's defaults: positions, the triad, segmentation, motion
// rejection, reduction, the structure-lag search and the gyros' offset models with their model
// selection; and with the accelerometer alone). docs/performance.md holds the figures.
#include <benchmark/benchmark.h>

#include <memory>

#include "../triad_test_util.h"
#include "chamber/positions.h"
#include "fit_pipeline.h"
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

// FitLogs as `thermocal fit LOG` calls it (--derivative-window-s auto, every channel present).
void BM_FitLogsTriad(benchmark::State& state) {
  const chamber::ChamberLog& log = Run().log;
  cli::FitPipelineOptions o;
  o.auto_model_window = true;
  if (state.range(0) == 0)
    o.channels = {chamber::Column::kAccelX, chamber::Column::kAccelY, chamber::Column::kAccelZ};
  for (auto _ : state) {
    const cli::FitPipelineResult r = cli::FitLogs({&log}, o, "triad_bench");
    benchmark::DoNotOptimize(r.model.accel_triad->model.coefficients.data());
  }
  state.counters["rows"] = static_cast<double>(log.time().size());
}
// 0: the accelerometer (the triad) alone; 1: all six channels.
BENCHMARK(BM_FitLogsTriad)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
