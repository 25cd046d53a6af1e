#include "thermal_models/lag_fit.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <utility>

#include "lag_fit_stages.h"
#include "lag_internal.h"
#include "thermal_models/lag_rows.h"

// FitLag (lag_fit.h) as its list of stages, and the stages about the data and the refusals after
// the fit: CheckAndDecimate, RefuseUnobservedTau, PredictionRms. The other stages are in
// lag_fit_start.cc, lag_fit_solve.cc and lag_covariance.cc (lag_fit_stages.h); the cost is
// lag_cost.cc, the parameter layout lag_parameter_layout.cc.

namespace thermocal::models {

namespace detail {

/// The log's blocks in one visit of its rows: the fitted ones (decimate_s), the grid search's (at
/// most ~2000 per log: only when coarser than the fitted ones) and the coarse stage's (6x
/// longer, at least 6 s).
void DecimateLog(const LagRows& log, const LagFitOptions& options, std::size_t l,
                 LagFitProblem* problem) {
  const double h = options.decimate_s;
  const double grid_s = std::max(h, (log.last_time_s() - log.first_time_s()) / 2000.0);
  Decimator fine(h, log.break_rows(), true), coarse(6.0 * std::max(h, 1.0), log.break_rows(), true);
  std::optional<Decimator> grid;
  if (grid_s > h) grid.emplace(grid_s, log.break_rows(), true);
  log.Visit([&](const LagChunk& c) {
    fine.Add(c);
    coarse.Add(c);
    if (grid) grid->Add(c);
  });
  problem->blocks[l] = fine.Finish();
  problem->data[l] = problem->blocks[l].series;
  problem->coarse[l] = coarse.Finish().series;
  if (grid) problem->grid[l] = grid->Finish().series;
}

std::optional<LagRefusal> CheckAndDecimate(const LagLogs& logs, const LagFitOptions& options,
                                           LagFitResult* result, LagFitProblem* problem) {
  const std::size_t num_logs = logs.size();
  problem->data.resize(num_logs);
  problem->blocks.resize(num_logs);
  problem->grid.resize(num_logs);
  problem->coarse.resize(num_logs);
  double drive_min = std::numeric_limits<double>::infinity(), drive_max = -drive_min;
  for (std::size_t l = 0; l < num_logs; ++l) {
    DecimateLog(*logs[l], options, l, problem);
    LagLogFit& lf = result->logs[l];
    lf.rows = logs[l]->rows();
    lf.blocks = problem->data[l].time_s.size();
    lf.duration_s = logs[l]->last_time_s() - logs[l]->first_time_s();
    const auto [lo, hi] =
        std::minmax_element(problem->data[l].drive_c.begin(), problem->data[l].drive_c.end());
    lf.drive_span_c = *hi - *lo;
    drive_min = std::min(drive_min, *lo);
    drive_max = std::max(drive_max, *hi);
    problem->longest_s = std::max(problem->longest_s, lf.duration_s);
    problem->num_blocks += lf.blocks;
    if (lf.blocks < 3)
      return LagRefusal{LagFitStatus::kNotObservable,
                        fmt::format("log {} has only {} samples after decimation to {} s blocks "
                                    "(need >= 3): too short to observe a lag",
                                    l + 1, lf.blocks, options.decimate_s)};
  }
  const auto num_params = static_cast<std::size_t>(problem->layout.size());
  if (problem->num_blocks <= num_params + 2)
    return LagRefusal{LagFitStatus::kNotObservable,
                      fmt::format("{} samples after decimation for {} parameters: too few",
                                  problem->num_blocks, num_params)};
  const double span = drive_max - drive_min;
  if (span < options.min_drive_span_c)
    return LagRefusal{
        LagFitStatus::kNotObservable,
        fmt::format("the drive temperature spans only {:.3g} degC (< {:.3g} degC): it "
                    "never changes enough, so no time constant is observable (tau "
                    "unobservable); record a run with temperature steps or ramps",
                    span, options.min_drive_span_c)};
  problem->tau_lo_s = options.min_tau_s;
  problem->tau_hi_s = options.max_tau_factor * problem->longest_s;
  return std::nullopt;
}

namespace {

/// Refuses a tau that ran to its bound or whose relative standard error is too large.
std::optional<LagRefusal> RefuseUnobservedTau(const LagFitProblem& problem,
                                              const LagFitOptions& options,
                                              const LagFitResult& result) {
  const LagParameterLayout& layout = problem.layout;
  const int n = layout.num_nodes;
  const double tau_lo = problem.tau_lo_s, tau_hi = problem.tau_hi_s;
  for (int i = 0; i < n; ++i) {
    const double tau = result.model.tau_s[i];
    const double se = result.std_errors(layout.log_tau(i));
    const double rel = se / tau;
    if (std::log(tau) <= std::log(tau_lo) + 1e-6 || std::log(tau) >= std::log(tau_hi) - 1e-6)
      return LagRefusal{
          LagFitStatus::kNotObservable,
          fmt::format("tau_{}_s = {:.4g} s ran to its bound [{:.3g}, {:.3g}] s: the data "
                      "do not determine it{}",
                      i, tau, tau_lo, tau_hi,
                      n == 2 ? " (try --nodes 1)" : " (too little excitation)")};
    if (!(rel <= options.max_relative_std_error))
      return LagRefusal{
          LagFitStatus::kNotObservable,
          fmt::format("tau_{}_s = {:.4g} s +- {:.3g} s (relative standard error {:.3g} > "
                      "{:.3g}): too little excitation to observe it{}",
                      i, tau, se, rel, options.max_relative_std_error,
                      n == 2 ? " (or the data support only one node: try --nodes 1)" : "")};
  }
  return std::nullopt;
}

/// The prediction (PredictLag-style) over every raw row: each log's row RMS and the RMS over all.
/// (A second visit of each log's rows.)
std::optional<LagRefusal> PredictionRms(const LagLogs& logs, const LagFitProblem& problem,
                                        const LagFitOptions& options, LagFitResult* result) {
  double ss_rows = 0.0;
  std::size_t rows_total = 0;
  try {
    for (std::size_t l = 0; l < logs.size(); ++l) {
      double ss = 0.0;
      std::size_t n = 0;
      PredictRows(result->model, *logs[l], &problem.blocks[l], result->logs[l].initial_c,
                  options.chain, nullptr, [&](const LagChunk& c, std::span<const double> pred) {
                    for (std::size_t k = 0; k < pred.size(); ++k) {
                      const double e = pred[k] - c.sensor_c[k];
                      ss += e * e;
                    }
                    n += pred.size();
                  });
      result->logs[l].row_rms_c = std::sqrt(ss / static_cast<double>(n));
      ss_rows += ss;
      rows_total += n;
    }
  } catch (const std::exception& e) {
    return LagRefusal{LagFitStatus::kIntegrationFailed,
                      std::string("the prediction at the solution failed: ") + e.what()};
  }
  result->prediction_rms_c = std::sqrt(ss_rows / static_cast<double>(rows_total));
  return std::nullopt;
}

/// A usable fit, with a note when the shortest tau is below twice the decimation block.
void MarkConverged(const LagFitOptions& options, LagFitResult* result) {
  LagFitSummary& summary = result->summary;
  summary.status = LagFitStatus::kConverged;
  const double tau_min = *std::min_element(result->model.tau_s.begin(), result->model.tau_s.end());
  if (options.decimate_s > 0.0 && tau_min < 2.0 * options.decimate_s)
    summary.message = fmt::format(
        "shortest tau {:.3g} s is below twice the decimation block "
        "({} s): refit with a smaller decimation to confirm it",
        tau_min, options.decimate_s);
}

void CheckInputs(const LagLogs& logs, const LagFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("lag fit options: " + why);
  if (logs.empty()) throw std::invalid_argument("lag fit: no logs");
  for (std::size_t l = 0; l < logs.size(); ++l) {
    if (logs[l]->series() && !logs[l]->series()->IsValid(&why, true))
      throw std::invalid_argument(fmt::format("lag fit: log {}: {}", l + 1, why));
    if (logs[l]->rows() < 2)
      throw std::invalid_argument(
          fmt::format("lag fit: log {}: {} rows, need >= 2", l + 1, logs[l]->rows()));
    if (options.decimate_s == 0.0 && !logs[l]->series())
      throw std::invalid_argument(
          fmt::format("lag fit: log {}: a fit without decimation needs the rows", l + 1));
  }
}

LagFitResult Refuse(LagFitResult result, LagRefusal refusal) {
  result.summary.status = refusal.status;
  result.summary.message = std::move(refusal.message);
  return result;
}

}  // namespace
}  // namespace detail

// Start -> coarse-to-fine solve -> Jacobian and covariance at the solution -> refusals ->
// prediction over the raw rows. Each refusal returns the result as filled up to that stage.
LagFitResult FitLag(const std::vector<LagSeries>& logs, const LagFitOptions& options) {
  std::vector<SeriesRows> rows;
  rows.reserve(logs.size());
  for (const LagSeries& s : logs) rows.emplace_back(s);
  detail::LagLogs ptrs;
  for (const SeriesRows& r : rows) ptrs.push_back(&r);
  return FitLag(ptrs, options);
}

LagFitResult FitLag(const std::vector<const LagRows*>& logs, const LagFitOptions& options) {
  using namespace detail;
  CheckInputs(logs, options);
  LagFitResult result;
  result.initial_state = options.initial_state;
  result.model.decimate_s = options.decimate_s;
  result.model.gap_policy = options.gap_policy;
  result.logs.resize(logs.size());
  LagFitProblem problem(LagParameterLayout(options.num_nodes, options.initial_state, logs.size()));

  if (auto r = CheckAndDecimate(logs, options, &result, &problem))
    return Refuse(std::move(result), std::move(*r));
  LagParameters params;
  if (auto r = StartingPoint(logs, problem, options, &params))
    return Refuse(std::move(result), std::move(*r));
  const LagSolve solve = SolveCoarseToFine(logs, problem, options, &params);
  if (auto r = RecordSolve(solve, &result.summary)) return Refuse(std::move(result), std::move(*r));
  LagJacobian jacobian;
  if (auto r = JacobianAtSolution(problem, params, solve, &result, &jacobian))
    return Refuse(std::move(result), std::move(*r));
  if (auto r = CovarianceAtSolution(problem, options, params, jacobian, &result))
    return Refuse(std::move(result), std::move(*r));
  SortTwoNodes(problem, &result);
  if (auto r = RefuseUnobservedTau(problem, options, result))
    return Refuse(std::move(result), std::move(*r));
  if (auto r = PredictionRms(logs, problem, options, &result))
    return Refuse(std::move(result), std::move(*r));
  MarkConverged(options, &result);
  return result;
}

}  // namespace thermocal::models
