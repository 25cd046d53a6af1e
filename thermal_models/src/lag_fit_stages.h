#pragma once
// Private to thermal_models: the stages of FitLag (lag_fit.cc), each in the file of its concept:
// CheckAndDecimate and the refusals after the fit in lag_fit.cc, StartingPoint in
// lag_fit_start.cc, SolveCoarseToFine and RecordSolve in lag_fit_solve.cc, JacobianAtSolution,
// CovarianceAtSolution and SortTwoNodes in lag_covariance.cc. A stage that refuses the fit
// returns the LagRefusal (status and reason); FitLag returns the result as filled up to there.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "thermal_models/internal/lag_cost.h"
#include "thermal_models/lag_fit.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::models::detail {

/// Why a stage refuses the fit.
struct LagRefusal {
  LagFitStatus status = LagFitStatus::kNotObservable;
  std::string message;
};

/// The data of the fit after CheckAndDecimate: the decimated logs and the bounds on tau.
struct LagFitProblem {
  explicit LagFitProblem(const LagParameterLayout& l) : layout(l) {}

  LagParameterLayout layout;
  std::vector<LagSeries> data;          ///< each log decimated to options.decimate_s
  std::vector<DecimatedSeries> blocks;  ///< the same with its rows and stretches (prediction)
  std::vector<LagSeries> grid;          ///< the grid search's blocks (GridSeries); empty: `data`
  std::vector<LagSeries> coarse;        ///< the coarse stage's (SolveCoarseToFine)
  std::size_t num_blocks = 0;           ///< samples fitted, summed over the logs (m)
  double longest_s = 0.0;               ///< duration of the longest log
  double tau_lo_s = 0.0;                ///< options.min_tau_s
  double tau_hi_s = 0.0;                ///< options.max_tau_factor x longest_s
};

/// The parameter blocks Ceres works on (LagParameterLayout): the shared block and, with
/// LagInitialState::kFitted, one initial block per log (else empty blocks).
struct LagParameters {
  std::vector<double> shared;
  std::vector<std::vector<double>> initial;
};

/// The final solve on the requested blocks; its costs stay alive for the evaluation at the
/// solution.
struct LagSolve {
  std::vector<std::unique_ptr<LagCostFunction>> costs;  ///< one per log
  ceres::Solver::Summary summary;
  long coarse_evaluations = 0;  ///< chain integrations of the coarse stage (0 if none)
  double coarse_time_s = 0.0;   ///< wall time of the coarse stage
};

/// Residuals and Jacobian at the solution over all logs; columns in the stacked layout order
/// (internal parametrisation, ln tau).
struct LagJacobian {
  Eigen::MatrixXd J;
  Eigen::VectorXd r;
};

/// The logs of the fit.
using LagLogs = std::vector<const LagRows*>;

/// Decimates every log (one visit of its rows: the fitted blocks, the grid search's and the
/// coarse stage's), fills result->logs' sizes, durations and drive spans, and refuses a log too
/// short, too few samples for the parameters, or a drive that never changes.
std::optional<LagRefusal> CheckAndDecimate(const LagLogs& logs, const LagFitOptions& options,
                                           LagFitResult* result, LagFitProblem* problem);

/// The starting parameters: given taus (q from the 1-node response with their sum) or a 1-node
/// grid search over tau with q in closed form, clamped inside the bounds. Refuses when the
/// starting-point integrations fail.
std::optional<LagRefusal> StartingPoint(const LagLogs& logs, const LagFitProblem& problem,
                                        const LagFitOptions& options, LagParameters* start);

/// On a long log a first solve on 6x longer blocks (kept only if it converged to finite values),
/// then the solve on the requested blocks from there. `params` holds the solution.
LagSolve SolveCoarseToFine(const LagLogs& logs, const LagFitProblem& problem,
                           const LagFitOptions& options, LagParameters* params);

/// The solver's figures into `summary`; refuses a solve that did not converge or failed.
std::optional<LagRefusal> RecordSolve(const LagSolve& solve, LagFitSummary* summary);

/// Evaluates every cost at the solution: residuals and Jacobian, the integrator statistics,
/// each log's block RMS and fitted initial state. Refuses a failed integration.
std::optional<LagRefusal> JacobianAtSolution(const LagFitProblem& problem,
                                             const LagParameters& params, const LagSolve& solve,
                                             LagFitResult* result, LagJacobian* jacobian);

/// The model, names and values in natural units, residual sigma, condition number and the
/// covariance over the free parameters (q is fixed when not fitted), mapped to natural units.
/// Refuses a rank-deficient Jacobian (values set, covariance not).
std::optional<LagRefusal> CovarianceAtSolution(const LagFitProblem& problem,
                                               const LagFitOptions& options,
                                               const LagParameters& params,
                                               const LagJacobian& jacobian, LagFitResult* result);

/// Two nodes with the steady-state start: the order is not observable; the largest tau first
/// (values, standard errors and covariance permuted with it).
void SortTwoNodes(const LagFitProblem& problem, LagFitResult* result);

}  // namespace thermocal::models::detail
