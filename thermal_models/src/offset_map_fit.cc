/// \file offset_map_fit.cc
/// \brief FitOffsetMap (population_prior.h): the ordinary weighted least-squares problem of the
/// prior's terms with the Gaussian prior appended as rows L^-1 (theta - mu), the per-sample
/// noise re-estimated from the residuals, the posterior covariance and the effective prior
/// weights.
#include <fmt/core.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

#include "fit_summary.h"
#include "linear_design.h"
#include "offset_solve.h"
#include "thermal_models/population_prior.h"
#include "thermal_models/require.h"

namespace thermocal::models {

bool MapFitOptions::IsValid(std::string* why) const {
  return Require(why, "range_tolerance_c", range_tolerance_c,
                 range_tolerance_c >= 0 && std::isfinite(range_tolerance_c), ">= 0") &&
         Require(why, "max_noise_iterations", max_noise_iterations, max_noise_iterations >= 1,
                 ">= 1");
}

namespace {

void CheckRange(const FitData& d, const TemperatureScale& prior, double tol_c) {
  const auto [lo_it, hi_it] = std::minmax_element(d.temp_c.begin(), d.temp_c.end());
  double lo = *lo_it, hi = *hi_it;
  if (std::isfinite(d.temp_min_c) && std::isfinite(d.temp_max_c)) {
    lo = std::min(lo, d.temp_min_c);
    hi = std::max(hi, d.temp_max_c);
  }
  if (lo < prior.t_min_c - tol_c || hi > prior.t_max_c + tol_c)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("the unit's temperatures [{:.2f}, {:.2f}] degC are not covered by "
                               "the prior's range [{:.2f}, {:.2f}] degC (tolerance {:.2g} degC): "
                               "the prior says nothing beyond its range; learn it from units "
                               "calibrated over a wider range",
                               lo, hi, prior.t_min_c, prior.t_max_c, tol_c));
}

// Starting per-sample variance: the pooled within-window variance, else the variance of y.
double InitialSampleVariance(const FitData& d) {
  double ss = 0, dof = 0;
  for (std::size_t i = 0; i < d.size(); ++i)
    if (d.count[i] > 1) {
      ss += d.count[i] * d.within_var[i];
      dof += d.count[i] - 1;
    }
  if (dof > 0 && ss > 0) return ss / dof;
  const Eigen::Map<const Eigen::VectorXd> y(d.value.data(), static_cast<Eigen::Index>(d.size()));
  const double v = (y.array() - y.mean()).square().sum() / static_cast<double>(d.size());
  return v > 0 ? v : 1.0;
}

// Posterior covariance (A^T W A)^-1 of the stacked rows, through the column-equilibrated matrix.
Eigen::MatrixXd PosteriorCovariance(const Eigen::MatrixXd& a, const Eigen::VectorXd& w) {
  Eigen::MatrixXd aw = w.cwiseSqrt().asDiagonal() * a;
  Eigen::VectorXd sc(aw.cols());
  for (Eigen::Index j = 0; j < aw.cols(); ++j) {
    const double n = aw.col(j).norm();
    sc[j] = n > 0 ? 1.0 / n : 1.0;
  }
  aw = aw * sc.asDiagonal();
  const Eigen::MatrixXd h = aw.transpose() * aw;
  const Eigen::MatrixXd hi = h.llt().solve(Eigen::MatrixXd::Identity(h.rows(), h.cols()));
  return sc.asDiagonal() * hi * sc.asDiagonal();
}

}  // namespace

MapFitResult FitOffsetMap(const FitData& data, const ChannelPrior& prior,
                          const OffsetFitOptions& options, const MapFitOptions& map) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("OffsetFitOptions: " + why);
  if (!map.IsValid(&why)) throw std::invalid_argument("MapFitOptions: " + why);
  if (!prior.IsValid(&why)) throw std::invalid_argument("ChannelPrior: " + why);
  if (options.loss != RobustLoss::kNone)
    throw std::invalid_argument("FitOffsetMap: robust losses are not combined with a prior");
  data.Check();
  if (data.size() < 2)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("{} observations are too few for a MAP fit", data.size()));
  const TemperatureScale& scale = prior.basis.scale;
  CheckRange(data, scale, map.range_tolerance_c);

  OffsetModel model(prior.basis.Terms(), scale, internal::TimeOrigin(data));
  const Eigen::MatrixXd x = internal::LinearDesign(data, model);
  const Eigen::Index m = x.rows(), p = x.cols();
  const std::vector<double> wv = FitWeights(data, options);
  const Eigen::Map<const Eigen::VectorXd> w(wv.data(), m);
  const Eigen::Map<const Eigen::VectorXd> y(data.value.data(), m);
  const Eigen::Map<const Eigen::VectorXd> n(data.count.data(), m);
  const Eigen::MatrixXd l_inv = prior.covariance.llt().matrixL().solve(
      Eigen::MatrixXd::Identity(p, p));  // L^-1, Sigma = L L^T

  Eigen::MatrixXd a(m + p, p);
  a << x, l_inv;
  Eigen::VectorXd rhs(m + p), weights(m + p);
  rhs << y, l_inv * prior.mean;

  MapFitResult out;
  double s2 = InitialSampleVariance(data);
  internal::WlsSolution sol;
  Eigen::MatrixXd post;
  for (int it = 1;; ++it) {
    const double kappa = n.sum() / (s2 * w.sum());
    weights << kappa * w, Eigen::VectorXd::Ones(p);
    sol = internal::SolveWls(a, rhs, weights);
    post = PosteriorCovariance(a, weights);
    double p_data = 0;
    out.prior_weight.assign(static_cast<std::size_t>(p), 0.0);
    for (Eigen::Index k = 0; k < p; ++k) {
      const double pi = std::clamp(post(k, k) / prior.covariance(k, k), 0.0, 1.0);
      out.prior_weight[static_cast<std::size_t>(k)] = pi;
      p_data += 1.0 - pi;
    }
    const Eigen::VectorXd r = y - x * sol.beta;
    const double dof = std::max(1.0, static_cast<double>(m) - p_data);
    const double s2_new = n.dot(r.cwiseProduct(r)) / dof;
    out.noise_iterations = it;
    if (!(s2_new > 0) || !std::isfinite(s2_new)) break;  // exact data: keep the last weights
    if (std::abs(s2_new - s2) <= 0.01 * s2) break;
    if (it >= map.max_noise_iterations)
      throw FitError(FitErrorKind::kSolverFailed,
                     fmt::format("the noise estimate of the MAP fit did not settle in {} "
                                 "iterations (last {:.4g}, before {:.4g} per sample)",
                                 it, std::sqrt(s2_new), std::sqrt(s2)));
    s2 = s2_new;
  }
  if (!sol.beta.allFinite() || !post.allFinite())
    throw FitError(FitErrorKind::kSolverFailed, "the MAP solution is not finite");
  out.sample_sigma = std::sqrt(s2);
  model.set_parameters(std::vector<double>(sol.beta.data(), sol.beta.data() + p));
  model.set_covariance(post);
  internal::FinalFit f;
  f.model = model;
  f.condition_number = sol.condition_number;
  f.effective_weight = w;
  out.fit = OffsetFitResult{f.model, internal::Summarise(data, f)};
  out.fit.summary.terms = model.terms();
  return out;
}

}  // namespace thermocal::models
