#include <fmt/core.h>

#include <cmath>
#include <stdexcept>

#include "lag_fit_stages.h"

// SolveCoarseToFine and RecordSolve (lag_fit_stages.h): the Ceres solves of the lag fit, one
// residual block per log over the LagParameterLayout blocks, and what their summaries say.

namespace thermocal::models::detail {

namespace {

/// Ceres Levenberg-Marquardt, dense QR, silent, one thread (LagCostFunction is not thread-safe).
ceres::Solver::Options LagSolverOptions(const LagFitOptions& options, double function_tolerance) {
  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = 1e-14;
  // No projected line search on the bounded problem: Plus() already projects every step onto
  // the bounds, and near the optimum (where the integrator's error, not the model, decides the
  // cost to ~1e-4 relative) each rejected step would cost Jacobian evaluations (CVODES with
  // sensitivities) for nothing: 83 -> 40 chain integrations on a 20 h log
  // (tests/bench/lag_bench.cc).
  solver_options.max_num_line_search_step_size_iterations = 0;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  std::string why;
  if (!solver_options.IsValid(&why))
    throw std::logic_error("lag fit: Ceres options invalid: " + why);
  return solver_options;
}

/// One Ceres solve over `series` from *params (updated in place): ln tau bounded to
/// [ln tau_lo, ln tau_hi], q held by a SubsetManifold when it is not fitted.
void SolveOnce(const std::vector<LagSeries>& series, const LagFitProblem& problem,
               const LagFitOptions& options, double function_tolerance, LagParameters* params,
               std::vector<std::unique_ptr<LagCostFunction>>* costs,
               ceres::Solver::Summary* ceres_summary) {
  const LagParameterLayout& layout = problem.layout;
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  double* shared = params->shared.data();
  costs->clear();
  for (std::size_t l = 0; l < series.size(); ++l) {
    costs->push_back(std::make_unique<LagCostFunction>(
        series[l], layout.num_nodes, options.initial_state, options.gap_policy, options.chain));
    if (layout.initial_state_is_parameter)
      ceres_problem.AddResidualBlock(costs->back().get(), nullptr, shared,
                                     params->initial[l].data());
    else
      ceres_problem.AddResidualBlock(costs->back().get(), nullptr, shared);
  }
  for (int i = 0; i < layout.num_nodes; ++i) {
    ceres_problem.SetParameterLowerBound(shared, layout.log_tau(i), std::log(problem.tau_lo_s));
    ceres_problem.SetParameterUpperBound(shared, layout.log_tau(i), std::log(problem.tau_hi_s));
  }
  if (!options.fit_self_heating)
    ceres_problem.SetManifold(
        shared, new ceres::SubsetManifold(layout.shared_size(), {layout.self_heating()}));
  ceres::Solve(LagSolverOptions(options, function_tolerance), &ceres_problem, ceres_summary);
}

}  // namespace

LagSolve SolveCoarseToFine(const LagLogs& logs, const LagFitProblem& problem,
                           const LagFitOptions& options, LagParameters* params) {
  // Coarse to fine: on a long log most iterations run on 6x longer blocks (6x cheaper); the fit on
  // the requested blocks then starts next to its optimum. A coarse stage that fails is ignored
  // (the fine stage starts from the grid point instead).
  LagSolve solve;
  std::vector<LagSeries> coarse(logs.size());  // 6 x max(decimate_s, 1 s): CheckAndDecimate
  bool worthwhile = true;
  for (std::size_t l = 0; l < logs.size() && worthwhile; ++l) {
    coarse[l] = problem.coarse[l];
    worthwhile = coarse[l].time_s.size() >= 300 &&
                 coarse[l].time_s.size() * 3 < problem.data[l].time_s.size();
  }
  if (worthwhile) {
    const LagParameters start = *params;
    std::vector<std::unique_ptr<LagCostFunction>> coarse_costs;
    ceres::Solver::Summary coarse_summary;
    SolveOnce(coarse, problem, options, 1e-6, params, &coarse_costs, &coarse_summary);
    for (const auto& c : coarse_costs) solve.coarse_evaluations += c->evaluations();
    solve.coarse_time_s = coarse_summary.total_time_in_seconds;
    bool finite = true;
    for (double v : params->shared) finite = finite && std::isfinite(v);
    if (coarse_summary.termination_type != ceres::CONVERGENCE || !finite) *params = start;
  }
  SolveOnce(problem.data, problem, options, options.function_tolerance, params, &solve.costs,
            &solve.summary);
  return solve;
}

std::optional<LagRefusal> RecordSolve(const LagSolve& solve, LagFitSummary* summary) {
  const ceres::Solver::Summary& ceres_summary = solve.summary;
  summary->ceres_termination = ceres::TerminationTypeToString(ceres_summary.termination_type);
  summary->ceres_message = ceres_summary.message;
  summary->iterations = static_cast<int>(ceres_summary.iterations.size());
  summary->initial_cost = ceres_summary.initial_cost;
  summary->final_cost = ceres_summary.final_cost;
  summary->solve_time_s = ceres_summary.total_time_in_seconds + solve.coarse_time_s;
  summary->cost_evaluations = solve.coarse_evaluations;
  for (const auto& c : solve.costs) summary->cost_evaluations += c->evaluations();
  std::string integration_error;
  for (const auto& c : solve.costs)
    if (!c->last_error().empty()) integration_error = c->last_error();

  if (ceres_summary.termination_type == ceres::NO_CONVERGENCE)
    return LagRefusal{LagFitStatus::kNoConvergence,
                      fmt::format("Ceres did not converge in {} iterations: {}",
                                  summary->iterations, ceres_summary.message)};
  if (ceres_summary.termination_type != ceres::CONVERGENCE || !ceres_summary.IsSolutionUsable()) {
    if (!integration_error.empty())
      return LagRefusal{LagFitStatus::kIntegrationFailed,
                        "the thermal chain integration failed: " + integration_error};
    return LagRefusal{LagFitStatus::kNoConvergence, "Ceres failed: " + ceres_summary.message};
  }
  return std::nullopt;
}

}  // namespace thermocal::models::detail
