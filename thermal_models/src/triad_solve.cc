#include "triad_solve.h"

#include <ceres/ceres.h>
#include <ceres/covariance.h>
#include <fmt/core.h>

#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <memory>

namespace thermocal::models::internal {
namespace {

/// Whitened norm residual of one position: (|K(T)(a - b(T))| - g) / sigma, analytic Jacobian
/// (TriadModel::NormResidual) on the one parameter block of all coefficients.
class TriadNormCost final : public ceres::CostFunction {
 public:
  TriadNormCost(const TriadModel* model, const TriadObservation& obs, double gravity_m_s2)
      : model_(model), obs_(obs), gravity_m_s2_(gravity_m_s2) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(model->layout.Size());
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    double* grad = jacobians != nullptr ? jacobians[0] : nullptr;
    const double r =
        model_->NormResidual(parameters[0], obs_.temp_c, obs_.accel_m_s2, gravity_m_s2_, grad);
    residuals[0] = r / obs_.sigma_m_s2;
    if (grad != nullptr)
      for (int k = 0; k < model_->layout.Size(); ++k) grad[k] /= obs_.sigma_m_s2;
    return std::isfinite(residuals[0]);
  }

 private:
  const TriadModel* model_;  // layout and scale only; the coefficients come from Ceres
  const TriadObservation obs_;
  const double gravity_m_s2_;
};

ceres::LossFunction* MakeLoss(const TriadFitOptions& o) {
  switch (o.loss) {
    case RobustLoss::kHuber:
      return new ceres::HuberLoss(o.loss_scale);
    case RobustLoss::kCauchy:
      return new ceres::CauchyLoss(o.loss_scale);
    case RobustLoss::kNone:
      break;
  }
  return nullptr;
}

/// The problem over observations[subset], parameter block `c`.
std::unique_ptr<ceres::Problem> BuildProblem(std::span<const TriadObservation> obs,
                                             std::span<const std::size_t> subset,
                                             const TriadModel& shape, const TriadFitOptions& o,
                                             double* c) {
  auto problem = std::make_unique<ceres::Problem>();
  for (const std::size_t i : subset)
    problem->AddResidualBlock(new TriadNormCost(&shape, obs[i], o.gravity_m_s2), MakeLoss(o), c);
  return problem;
}

}  // namespace

TriadSolve SolveTriad(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                      const TriadModel& start, const TriadFitOptions& options) {
  TriadSolve out;
  out.model = start;
  std::vector<double>& c = out.model.coefficients;
  const auto problem = BuildProblem(obs, subset, start, options, c.data());
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem.get(), &summary);
  out.iterations = static_cast<int>(summary.iterations.size());
  out.termination = ceres::TerminationTypeToString(summary.termination_type);
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::FAILURE)
    throw FitError(FitErrorKind::kSolverFailed,
                   fmt::format("Ceres could not fit the triad ({}): {} ({})",
                               start.layout.ToString(), out.termination, summary.message));
  for (const double v : c)
    if (!std::isfinite(v))
      throw FitError(FitErrorKind::kSolverFailed,
                     fmt::format("Ceres returned non-finite triad coefficients ({}; {})",
                                 start.layout.ToString(), summary.message));
  return out;
}

double RobustChi2(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                  const TriadModel& model, const TriadFitOptions& options) {
  const std::unique_ptr<ceres::LossFunction> loss(MakeLoss(options));
  double sum = 0.0;
  for (const std::size_t i : subset) {
    const double r = model.NormResidual(model.coefficients.data(), obs[i].temp_c, obs[i].accel_m_s2,
                                        options.gravity_m_s2) /
                     obs[i].sigma_m_s2;
    double rho[3] = {r * r, 1.0, 0.0};
    if (loss) loss->Evaluate(r * r, rho);
    sum += rho[0];
  }
  return sum;
}

bool TriadCovariance(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                     const TriadModel& model, const TriadFitOptions& options,
                     Eigen::MatrixXd* covariance, double* condition, std::string* why) {
  std::vector<double> c = model.coefficients;
  const auto problem = BuildProblem(obs, subset, model, options, c.data());
  const int n = model.layout.Size();
  // Condition of the column-equilibrated Jacobian (loss included, as Ceres' covariance has it).
  ceres::CRSMatrix crs;
  double cost = 0.0;
  if (!problem->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, &crs)) {
    if (why) *why = "the triad's Jacobian could not be evaluated";
    return false;
  }
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[static_cast<std::size_t>(r)];
         k < crs.rows[static_cast<std::size_t>(r) + 1]; ++k)
      j(r, crs.cols[static_cast<std::size_t>(k)]) = crs.values[static_cast<std::size_t>(k)];
  for (int k = 0; k < n; ++k) {
    const double norm = j.col(k).norm();
    if (norm > 0.0) j.col(k) /= norm;
  }
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(j).singularValues();
  *condition = s.size() > 0 && s[s.size() - 1] > 0.0 ? s[0] / s[s.size() - 1]
                                                     : std::numeric_limits<double>::infinity();
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {{c.data(), c.data()}};
  if (!cov.Compute(blocks, problem.get())) {
    if (why) *why = "Ceres finds the triad's covariance rank-deficient";
    return false;
  }
  covariance->resize(n, n);
  if (!cov.GetCovarianceBlock(c.data(), c.data(), covariance->data())) {
    if (why) *why = "Ceres could not return the triad's covariance";
    return false;
  }
  // Ceres writes row-major; the matrix is symmetric, so the layout does not matter.
  return true;
}

}  // namespace thermocal::models::internal
