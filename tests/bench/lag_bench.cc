// Speed of the thermal lag fit (thermal_models/lag_fit.h): a 19.7-hour chamber log at 1 Hz (70 801
// rows; the fit only sees the 10 s block averages, so the row rate matters only for the O(n)
// decimation), fitted with 1 node from the case and 2 nodes from the chamber; plus the parts: one
// CVODES integration with forward sensitivities over the decimated drive, and the prediction at
// every row.
#include <benchmark/benchmark.h>
#include <fmt/core.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "thermal_models/lag_fit.h"

namespace {

using thermocal::chamber::Column;
namespace models = thermocal::models;

/// Three -40..+85 degC cycles at 1 degC/min with 1 h soaks: about 20 h.
const thermocal::chamber::SimulationResult& Run24h() {
  static const thermocal::chamber::SimulationResult sim = [] {
    const auto profile = thermocal::chamber::ParseProfile(
        R"({"format": "thermocal.profile", "version": 1, "name": "24h", "start_c": 25,
          "steps": [{"soak": 30},
            {"ramp": 85, "rate_c_per_min": 1}, {"soak": 60}, {"ramp": -40, "rate_c_per_min": 1},
            {"soak": 60}, {"ramp": 85, "rate_c_per_min": 1}, {"soak": 60},
            {"ramp": -40, "rate_c_per_min": 1}, {"soak": 60}, {"ramp": 85, "rate_c_per_min": 1},
            {"soak": 60}, {"ramp": -40, "rate_c_per_min": 1}, {"soak": 60},
            {"ramp": 25, "rate_c_per_min": 1}, {"soak": 40}]})",
        "24h");
    const auto sensor = thermocal::chamber::ParseSensor(
        R"({"format": "thermocal.sensor", "version": 1, "name": "bench",
          "thermal": {"chamber_air_tau_s": 120, "case_tau_s": 420, "die_tau_s": 90,
                      "self_heating_c": 1.5},
          "thermometers": {"sensor": {"noise_c": 0.02}, "case": {"noise_c": 0.02},
                           "chamber": {"noise_c": 0.05}},
          "channels": {"gyro_x_rad_s": {"offset_coefficients": [0.001], "noise_sigma": 1e-4}}})",
        "bench");
    thermocal::chamber::SimulationOptions options;
    options.rate_hz = 1.0;
    return thermocal::chamber::Simulate(profile, sensor, options);
  }();
  return sim;
}

models::LagSeries Series(Column drive) {
  const auto& log = Run24h().log;
  models::LagSeries s;
  s.time_s = log.time();
  s.drive_c = log[drive];
  s.sensor_c = log[Column::kSensorTemp];
  return s;
}

void BM_FitLag24h(benchmark::State& state) {
  const int nodes = static_cast<int>(state.range(0));
  const models::LagSeries s = Series(nodes == 1 ? Column::kCaseTemp : Column::kChamberTemp);
  models::LagFitOptions options;
  options.num_nodes = nodes;
  for (auto _ : state) {
    const models::LagFitResult fit = models::FitLag({s}, options);
    if (!fit.summary.IsUsable()) throw std::runtime_error(fit.summary.BriefReport());
    benchmark::DoNotOptimize(fit.model.tau_s.data());
    state.counters["iterations"] = fit.summary.iterations;
    state.counters["integrations"] = static_cast<double>(fit.summary.cost_evaluations);
    // CVODES steps of the last integration (with sensitivities, at the solution) per block.
    state.counters["steps"] = static_cast<double>(fit.summary.chain.steps);
    state.counters["steps_per_block"] =
        static_cast<double>(fit.summary.chain.steps) / static_cast<double>(fit.logs[0].blocks);
  }
  state.counters["hours"] = (s.time_s.back() - s.time_s.front()) / 3600.0;
}
BENCHMARK(BM_FitLag24h)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

/// One integration over the 10 s blocks of the chamber drive (7081 knots), 2 nodes.
/// Args: sensitivities (0/1); -log10 of the tolerances (0 = the fit's); stepping (0 = the fit's,
/// 1 = stop time at every drive sample, 2 = stop and reinitialise at every sample, 3 = stop times
/// only at breaks and the end); sensitivity corrector (0 = the fit's, 1 = staggered,
/// 2 = simultaneous); sensitivity error control (0 = the fit's, 1 = on, 2 = off).
void BM_SensitivityIntegration24h(benchmark::State& state) {
  const models::LagSeries d = models::Decimate(Series(Column::kChamberTemp), 10.0).series;
  models::ThermalChainParams params;
  params.tau_s = {400.0, 100.0};
  params.self_heating_c = 1.0;
  params.self_heating_node = 1;
  models::ThermalChainOptions options = models::LagFitOptions{}.chain;
  options.sensitivities = state.range(0) != 0;
  if (state.range(1) > 0) options.rel_tol = options.abs_tol_c = std::pow(10.0, -state.range(1));
  switch (state.range(2)) {
    case 1:
      options.stop_at_drive_samples = true;
      options.reinit_at_drive_samples = false;
      break;
    case 2:
      options.stop_at_drive_samples = options.reinit_at_drive_samples = true;
      break;
    case 3:
      options.stop_at_drive_samples = options.reinit_at_drive_samples = false;
      break;
    default:
      break;
  }
  if (state.range(3) == 1) options.sensitivity_method = models::SensitivityMethod::kStaggered;
  if (state.range(3) == 2) options.sensitivity_method = models::SensitivityMethod::kSimultaneous;
  if (state.range(4) != 0) options.sensitivity_error_control = state.range(4) == 1;
  const bool stops = options.stop_at_drive_samples || options.reinit_at_drive_samples;
  state.SetLabel(
      fmt::format("tol {:g}, {}{}", options.rel_tol,
                  options.reinit_at_drive_samples ? "reinit" : (stops ? "stop times" : "no stops"),
                  options.sensitivities
                      ? fmt::format(", {}, errcon {}", models::ToString(options.sensitivity_method),
                                    options.sensitivity_error_control ? "on" : "off")
                      : std::string()));
  const models::DriveSignal drive{d.time_s, d.drive_c, d.break_rows};
  for (auto _ : state) {
    const auto r = models::SimulateThermalChain(drive, params, d.time_s, options);
    benchmark::DoNotOptimize(r.temp_c.data());
    state.counters["steps"] = static_cast<double>(r.summary.steps);
  }
  state.counters["knots"] = static_cast<double>(d.time_s.size());
}
BENCHMARK(BM_SensitivityIntegration24h)
    ->Args({0, 0, 0, 0, 0})  // the fit's residual-only integration
    ->Args({1, 0, 0, 0, 0})  // the fit's integration with the Jacobian
    ->Args({0, 0, 1, 0, 0})  // before: stop times at every sample
    ->Args({1, 0, 1, 1, 1})  // before: stop times, staggered, error control on
    ->Args({1, 0, 2, 1, 1})  // reinit at every sample
    ->Args({1, 0, 3, 1, 1})  // no stops, staggered, error control on
    ->Args({1, 0, 3, 2, 1})  // no stops, simultaneous, error control on
    ->Args({1, 0, 3, 1, 2})  // no stops, staggered, error control off
    ->Args({1, 0, 3, 2, 2})  // no stops, simultaneous, error control off
    ->Args({1, 0, 1, 2, 2})  // stop times, simultaneous, error control off
    ->Args({1, 8, 0, 0, 0})
    ->Unit(benchmark::kMillisecond);

void BM_PredictLag24hRows(benchmark::State& state) {
  models::LagSeries s = Series(Column::kCaseTemp);
  s.sensor_c.clear();
  const models::LagModel model{{90.0}, 1.5, 10.0, models::GapPolicy::kInterpolate};
  for (auto _ : state) {
    const std::vector<double> p = models::PredictLag(model, s, models::LagFitOptions{}.chain);
    benchmark::DoNotOptimize(p.data());
  }
  state.counters["rows"] = static_cast<double>(s.time_s.size());
}
BENCHMARK(BM_PredictLag24hRows)->Unit(benchmark::kMillisecond);

}  // namespace
