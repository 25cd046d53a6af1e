#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>

#include "lag_fit_stages.h"

// StartingPoint (lag_fit_stages.h): the lag fit's start, from given time constants or a coarse
// 1-node grid search over tau with the self-heating q solved in closed form.

namespace thermocal::models::detail {

namespace {

/// 1-node prediction with q = 0 at the block times (steady-state start), for the grid search.
std::vector<double> OneNodeResponse(const LagSeries& s, double tau_s,
                                    const LagFitOptions& options) {
  ThermalChainParams p;
  p.tau_s = {tau_s};
  ThermalChainOptions o = options.chain;
  o.sensitivities = false;
  o.gap_policy = options.gap_policy;
  const DriveSignal drive{s.time_s, s.drive_c, s.break_rows};
  const ThermalChainResult r = SimulateThermalChain(drive, p, s.time_s, o);
  return std::vector<double>(r.temp_c.col(0).data(), r.temp_c.col(0).data() + r.temp_c.rows());
}

/// The series of the grid search: at most ~2000 blocks per log (the fitted blocks if coarser).
/// (CheckAndDecimate made them: GridBlockS.)
std::vector<LagSeries> GridSeries(const LagLogs& logs, const LagFitProblem& problem) {
  std::vector<LagSeries> coarse(logs.size());
  for (std::size_t l = 0; l < logs.size(); ++l) {
    coarse[l] = !problem.grid[l].time_s.empty() ? problem.grid[l] : problem.data[l];
    if (coarse[l].time_s.size() < 2) coarse[l] = problem.data[l];
  }
  return coarse;
}

/// Sum of squares of the 1-node response with `tau` against the measured sensor over all logs,
/// with the q that minimises it (the mean residual; 0 when q is not fitted) in *q_best. Throws
/// what SimulateThermalChain throws.
double GridCost(const std::vector<LagSeries>& coarse, double tau, const LagFitOptions& options,
                double* q_best) {
  std::vector<std::vector<double>> pred(coarse.size());
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t l = 0; l < coarse.size(); ++l) {
    pred[l] = OneNodeResponse(coarse[l], tau, options);
    for (std::size_t j = 0; j < pred[l].size(); ++j) sum += coarse[l].sensor_c[j] - pred[l][j];
    count += pred[l].size();
  }
  const double q = options.fit_self_heating ? sum / static_cast<double>(count) : 0.0;
  double cost = 0.0;
  for (std::size_t l = 0; l < coarse.size(); ++l)
    for (std::size_t j = 0; j < pred[l].size(); ++j) {
      const double r = coarse[l].sensor_c[j] - pred[l][j] - q;
      cost += r * r;
    }
  *q_best = q;
  return cost;
}

/// The best of 16 log-spaced taus between ~half a block and half the longest log; for two nodes
/// (0.7, 0.3) x tau* (the chain's low-frequency delay is tau_0 + tau_1).
std::optional<LagRefusal> SearchGrid(const std::vector<LagSeries>& coarse,
                                     const LagFitProblem& problem, const LagFitOptions& options,
                                     std::vector<double>* tau0, double* q0) {
  const double g_lo = std::max(problem.tau_lo_s, std::max(options.decimate_s, 1.0) * 0.5);
  const double g_hi = std::max(g_lo * 2.0, 0.5 * problem.longest_s);
  constexpr int kGrid = 16;
  double best_cost = std::numeric_limits<double>::infinity(), best_tau = 0.0, best_q = 0.0;
  std::string grid_error;
  for (int g = 0; g < kGrid; ++g) {
    const double tau = g_lo * std::pow(g_hi / g_lo, static_cast<double>(g) / (kGrid - 1));
    double q = 0.0;
    try {
      const double c = GridCost(coarse, tau, options, &q);
      if (std::isfinite(c) && c < best_cost) {
        best_cost = c;
        best_tau = tau;
        best_q = q;
      }
    } catch (const std::exception& e) {
      grid_error = e.what();
    }
  }
  if (!(best_tau > 0.0))
    return LagRefusal{LagFitStatus::kIntegrationFailed,
                      "every starting-point integration failed: " + grid_error};
  *tau0 = problem.layout.num_nodes == 1 ? std::vector<double>{best_tau}
                                        : std::vector<double>{0.7 * best_tau, 0.3 * best_tau};
  *q0 = best_q;
  return std::nullopt;
}

}  // namespace

std::optional<LagRefusal> StartingPoint(const LagLogs& logs, const LagFitProblem& problem,
                                        const LagFitOptions& options, LagParameters* start) {
  const LagParameterLayout& layout = problem.layout;
  double q0 = 0.0;
  std::vector<double> tau0 = options.initial_tau_s;
  const std::vector<LagSeries> coarse = GridSeries(logs, problem);
  if (tau0.empty()) {
    if (auto refusal = SearchGrid(coarse, problem, options, &tau0, &q0)) return refusal;
  } else if (options.fit_self_heating) {
    // q from the 1-node response with the same low-frequency delay (tau_0 + tau_1).
    double tau_sum = 0.0;
    for (double t : tau0) tau_sum += t;
    try {
      GridCost(coarse, tau_sum, options, &q0);
    } catch (const std::exception& e) {
      return LagRefusal{LagFitStatus::kIntegrationFailed,
                        std::string("the starting-point integration failed: ") + e.what()};
    }
  }
  for (double& t : tau0) t = std::clamp(t, problem.tau_lo_s * 1.01, problem.tau_hi_s / 1.01);

  LagModel model;
  model.tau_s = tau0;
  model.self_heating_c = q0;
  start->shared = layout.PackShared(model);
  start->initial.assign(logs.size(), {});
  if (layout.initial_state_is_parameter)
    for (std::size_t l = 0; l < logs.size(); ++l) {
      // Every node at the first measured value less q, the sensor node at the measured value.
      const double y0 = problem.data[l].sensor_c.front();
      start->initial[l].assign(static_cast<std::size_t>(layout.initial_size()), y0 - q0);
      start->initial[l][layout.initial_node(layout.num_nodes - 1)] = y0;
    }
  return std::nullopt;
}

}  // namespace thermocal::models::detail
