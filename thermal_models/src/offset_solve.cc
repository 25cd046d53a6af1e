#include "offset_solve.h"

#include <ceres/ceres.h>
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "linear_design.h"
#include "thermal_models/internal/offset_costs.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::models::internal {
namespace {

// ----- robust losses -----------------------------------------------------------------------------

ceres::LossFunction* MakeLoss(RobustLoss loss, double a) {
  switch (loss) {
    case RobustLoss::kHuber:
      return new ceres::HuberLoss(a);
    case RobustLoss::kCauchy:
      return new ceres::CauchyLoss(a);
    case RobustLoss::kNone:
      break;
  }
  return nullptr;
}

// IRLS weight rho'(r^2) of the loss at residual r with scale a.
double RobustWeight(RobustLoss loss, double r, double a) {
  switch (loss) {
    case RobustLoss::kHuber:
      return std::abs(r) <= a ? 1.0 : a / std::abs(r);
    case RobustLoss::kCauchy:
      return 1.0 / (1.0 + (r * r) / (a * a));
    case RobustLoss::kNone:
      break;
  }
  return 1.0;
}

// Robust per-raw-sample sigma of window-mean residuals: kMadToSigma times the median |sqrt(n_i)
// r_i| (residuals about zero: the fit already removed their level).
double RobustSampleSigma(const FitData& d, const Eigen::VectorXd& r) {
  std::vector<double> a(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) a[i] = std::abs(r[i]) * std::sqrt(d.count[i]);
  return kMadToSigma * MedianInPlace(a);
}

// Starting values of one more RBF from the residual: the peak of the binned, smoothed residual.
void InitRbf(const FitData& d, const Eigen::VectorXd& w, const Eigen::VectorXd& r,
             const TemperatureScale& scale, double min_width_c, double* mu, double* sigma,
             double* amplitude) {
  const double bin = std::max(0.5, 0.5 * min_width_c);
  const int nb = std::max(1, static_cast<int>(std::ceil((scale.t_max_c - scale.t_min_c) / bin)));
  std::vector<double> sw(nb, 0.0), sr(nb, 0.0);
  for (std::size_t i = 0; i < d.size(); ++i) {
    const int b = std::clamp(static_cast<int>((d.temp_c[i] - scale.t_min_c) / bin), 0, nb - 1);
    sw[b] += w[static_cast<Eigen::Index>(i)];
    sr[b] += w[static_cast<Eigen::Index>(i)] * r[static_cast<Eigen::Index>(i)];
  }
  std::vector<double> mean(nb, 0.0);
  for (int b = 0; b < nb; ++b) {
    double a = 0, c = 0;
    for (int k = std::max(0, b - 1); k <= std::min(nb - 1, b + 1); ++k) {
      a += sr[k];
      c += sw[k];
    }
    mean[b] = c > 0 ? a / c : 0.0;
  }
  int peak = 0;
  for (int b = 1; b < nb; ++b)
    if (std::abs(mean[b]) > std::abs(mean[peak])) peak = b;
  const double half = 0.5 * std::abs(mean[peak]);
  int lo = peak, hi = peak;
  while (lo > 0 && std::abs(mean[lo - 1]) > half && mean[lo - 1] * mean[peak] > 0) --lo;
  while (hi < nb - 1 && std::abs(mean[hi + 1]) > half && mean[hi + 1] * mean[peak] > 0) ++hi;
  const double hwhm = 0.5 * (hi - lo + 1) * bin;
  *mu = scale.t_min_c + (peak + 0.5) * bin;
  *sigma = std::clamp(hwhm / 1.1774, min_width_c,
                      std::max(min_width_c, 0.25 * (scale.t_max_c - scale.t_min_c)));
  *amplitude = mean[peak];
}

}  // namespace

CeresOutcome SolveCeres(const FitData& d, const Eigen::VectorXd& w, OffsetModel* model,
                        const OffsetFitOptions& o, RobustLoss loss, double sample_sigma) {
  std::vector<double> p = model->parameters();
  const ParameterLayout& layout = model->layout();
  const OffsetTerms& terms = model->terms();
  const TemperatureScale& scale = model->scale();
  ceres::Problem problem;
  std::vector<double> loss_scale(d.size(), 0.0), sqrt_w(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) sqrt_w[i] = std::sqrt(w[static_cast<Eigen::Index>(i)]);
  // One block of every observation, or (a robust loss acts on a block's squared norm) one block
  // per observation with its own loss scale.
  if (loss == RobustLoss::kNone) {
    problem.AddResidualBlock(new OffsetResiduals(model, &d, sqrt_w.data(), 0, d.size()), nullptr,
                             p.data());
  } else {
    for (std::size_t i = 0; i < d.size(); ++i) {
      loss_scale[i] = o.loss_scale * sample_sigma / std::sqrt(d.count[i]) * sqrt_w[i];
      problem.AddResidualBlock(new OffsetResiduals(model, &d, sqrt_w.data(), i, i + 1),
                               MakeLoss(loss, loss_scale[i]), p.data());
    }
  }
  if (terms.has_rbf()) {
    const double lambda = o.rbf_weight_ridge * w.sum();
    problem.AddResidualBlock(RbfWeightPrior::Create(layout, std::sqrt(lambda)), nullptr, p.data());
    const double span = scale.t_max_c - scale.t_min_c;
    for (int i = 0; i < terms.rbf_count; ++i) {
      problem.SetParameterLowerBound(p.data(), layout.RbfCentre(i), scale.t_min_c);
      problem.SetParameterUpperBound(p.data(), layout.RbfCentre(i), scale.t_max_c);
      problem.SetParameterLowerBound(p.data(), layout.RbfWidth(i), o.rbf_min_width_c);
      problem.SetParameterUpperBound(p.data(), layout.RbfWidth(i),
                                     std::max(span, o.rbf_min_width_c * 2));
      double& mu = p[layout.RbfCentre(i)];
      double& sg = p[layout.RbfWidth(i)];
      mu = std::clamp(mu, scale.t_min_c, scale.t_max_c);
      sg = std::clamp(sg, o.rbf_min_width_c, std::max(span, o.rbf_min_width_c * 2));
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = 1e-10;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-10;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::FAILURE)
    throw FitError(
        FitErrorKind::kSolverFailed,
        fmt::format("Ceres could not fit {}: {} ({})", terms.Label(),
                    ceres::TerminationTypeToString(summary.termination_type), summary.message));
  for (double v : p)
    if (!std::isfinite(v))
      throw FitError(FitErrorKind::kSolverFailed,
                     fmt::format("Ceres returned non-finite parameters for {} ({})", terms.Label(),
                                 summary.message));
  model->set_parameters(p);
  CeresOutcome out;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.termination = ceres::TerminationTypeToString(summary.termination_type);
  out.robust_weight.assign(d.size(), 1.0);
  if (loss != RobustLoss::kNone) {
    std::size_t outliers = 0;
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double sw = std::sqrt(w[static_cast<Eigen::Index>(i)]);
      const double r =
          sw * (d.value[i] - model->Offset(d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i]));
      out.robust_weight[i] = RobustWeight(loss, r, loss_scale[i]);
      if (std::abs(r) > loss_scale[i]) ++outliers;
    }
    out.outlier_fraction = static_cast<double>(outliers) / static_cast<double>(d.size());
  }
  return out;
}

std::vector<OffsetModel> RbfSequence(const FitData& d, const Eigen::VectorXd& y,
                                     const Eigen::VectorXd& w, OffsetTerms base, int max_r,
                                     const TemperatureScale& scale, double t0,
                                     const OffsetFitOptions& o, std::string* note) {
  std::vector<OffsetModel> out;
  base.rbf_count = 0;
  OffsetModel prev(base, scale, t0);
  LinearFit(d, y, w, &prev);
  for (int r = 1; r <= max_r; ++r) {
    OffsetTerms t = base;
    t.rbf_count = r;
    OffsetModel m(t, scale, t0);
    std::vector<double> p = m.parameters();
    // copy previous parameters by name
    const ParameterLayout& pl = prev.layout();
    for (int k = 0; k < t.num_poly(); ++k) p[m.layout().Poly(k)] = prev.parameter(pl.Poly(k));
    for (int j = 0; j < t.num_dtdt(); ++j) p[m.layout().Dtdt(j)] = prev.parameter(pl.Dtdt(j));
    if (t.drift) p[m.layout().Drift()] = prev.parameter(pl.Drift());
    for (int i = 0; i + 1 < r; ++i) {
      p[m.layout().RbfWeight(i)] = prev.parameter(pl.RbfWeight(i));
      p[m.layout().RbfCentre(i)] = prev.parameter(pl.RbfCentre(i));
      p[m.layout().RbfWidth(i)] = prev.parameter(pl.RbfWidth(i));
    }
    double mu = 0, sigma = 0, amp = 0;
    InitRbf(d, w, Residuals(d, prev), scale, o.rbf_min_width_c, &mu, &sigma, &amp);
    p[m.layout().RbfWeight(r - 1)] = amp;
    p[m.layout().RbfCentre(r - 1)] = mu;
    p[m.layout().RbfWidth(r - 1)] = sigma;
    m.set_parameters(p);
    try {
      SolveCeres(d, w, &m, o, RobustLoss::kNone, 1.0);
    } catch (const FitError& e) {
      if (note) *note = fmt::format("RBF search stopped at {} RBFs: {}", r, e.what());
      break;
    }
    out.push_back(m);
    prev = m;
  }
  return out;
}

FinalFit FitFixed(const FitData& d, const Eigen::VectorXd& y, const Eigen::VectorXd& w,
                  const OffsetTerms& terms, const OffsetModel* init, const TemperatureScale& scale,
                  double t0, const OffsetFitOptions& o, double condition_limit) {
  FinalFit f{OffsetModel(terms, scale, t0), 0.0, CeresOutcome{}, false, w};
  if (terms.has_rbf()) {
    if (init) {
      f.model = *init;
    } else {
      std::string note;
      std::vector<OffsetModel> seq =
          RbfSequence(d, y, w, terms, terms.rbf_count, scale, t0, o, &note);
      if (static_cast<int>(seq.size()) < terms.rbf_count)
        throw FitError(FitErrorKind::kSolverFailed, note);
      f.model = seq.back();
    }
  }
  f.condition_number = LinearFit(d, y, w, &f.model);
  if (!(f.condition_number <= condition_limit))
    throw FitError(FitErrorKind::kIllConditioned,
                   fmt::format("the problem is ill-conditioned for {}: condition number {:.3g} "
                               "exceeds {:.3g} (terms that the data cannot tell apart)",
                               terms.Label(), f.condition_number, condition_limit));
  f.effective_weight = w;
  if (terms.has_rbf() || o.loss != RobustLoss::kNone) {
    double sample_sigma = RobustSampleSigma(d, Residuals(d, f.model));
    if (!(sample_sigma > 0)) sample_sigma = std::numeric_limits<double>::min();
    f.ceres = SolveCeres(d, w, &f.model, o, o.loss, sample_sigma);
    f.used_ceres = true;
    for (std::size_t i = 0; i < d.size(); ++i)
      f.effective_weight[static_cast<Eigen::Index>(i)] *= f.ceres.robust_weight[i];
  }
  return f;
}

}  // namespace thermocal::models::internal
