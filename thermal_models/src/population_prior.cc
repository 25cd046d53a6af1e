/// \file population_prior.cc
/// \brief PriorBasis, ProjectOntoBasis and LearnChannelPrior (population_prior.h); the MAP fit is
/// in offset_map_fit.cc.
#include "thermal_models/population_prior.h"

#include <fmt/core.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

#include "thermal_models/require.h"

namespace thermocal::models {

bool PriorBasis::IsValid(std::string* why) const {
  return Require(why, "poly_order", poly_order, poly_order >= 0 && poly_order <= kMaxPolyOrder,
                 fmt::format("in 0..{}", kMaxPolyOrder)) &&
         Require(why, "dtdt_order", dtdt_order, dtdt_order >= -1 && dtdt_order <= kMaxDtdtOrder,
                 fmt::format("-1 (off) or 0..{}", kMaxDtdtOrder)) &&
         Require(why, "range", fmt::format("[{}, {}]", scale.t_min_c, scale.t_max_c),
                 std::isfinite(scale.t_min_c) && std::isfinite(scale.t_max_c) && scale.IsValid(),
                 "finite with t_min_c < t_max_c");
}

namespace {

// The dT/dt coefficient function of `m` at T on the source temperature (0 without the term).
double DtdtFunction(const OffsetModel& m, double structure_tau_s, double temp_c) {
  double d = 0;
  if (m.terms().has_dtdt())
    d = ChebyshevSum(m.scale().ToX(temp_c), m.terms().num_dtdt(),
                     m.parameters().data() + m.layout().Dtdt(0));
  if (structure_tau_s > 0) {
    const double h = 1e-4 * (m.scale().t_max_c - m.scale().t_min_c);
    const double slope = (m.SteadyState(temp_c + h) - m.SteadyState(temp_c - h)) / (2 * h);
    d -= structure_tau_s * slope;
  }
  return d;
}

}  // namespace

Eigen::VectorXd ProjectOntoBasis(const OffsetModel& model, double structure_tau_s,
                                 const PriorBasis& basis) {
  std::string why;
  if (!basis.IsValid(&why)) throw std::invalid_argument("PriorBasis: " + why);
  const TemperatureScale& own = model.scale();
  const double slack = 1e-9 * (own.t_max_c - own.t_min_c);
  if (basis.scale.t_min_c < own.t_min_c - slack || basis.scale.t_max_c > own.t_max_c + slack)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("the common range [{:.4g}, {:.4g}] degC leaves the model's "
                               "calibrated range [{:.4g}, {:.4g}] degC",
                               basis.scale.t_min_c, basis.scale.t_max_c, own.t_min_c, own.t_max_c));
  const int np = basis.poly_order + 1, nd = basis.dtdt_order + 1;
  const Eigen::Index m = kPriorProjectionPoints;
  Eigen::MatrixXd pv(m, np);
  Eigen::VectorXd b(m), d(m);
  std::vector<double> row(static_cast<std::size_t>(std::max(np, 1)));
  for (Eigen::Index i = 0; i < m; ++i) {
    const double x = -1.0 + 2.0 * static_cast<double>(i) / static_cast<double>(m - 1);
    const double t = basis.scale.FromX(x);
    ChebyshevValues(x, np, row.data());
    for (int k = 0; k < np; ++k) pv(i, k) = row[static_cast<std::size_t>(k)];
    b[i] = model.SteadyState(t);
    d[i] = DtdtFunction(model, structure_tau_s, t);
  }
  Eigen::VectorXd theta(basis.size());
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(pv);
  theta.head(np) = qr.solve(b);
  if (nd > 0) {
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qd(pv.leftCols(nd));
    theta.tail(nd) = qd.solve(d);
  }
  return theta;
}

bool ChannelPrior::IsValid(std::string* why) const {
  if (!basis.IsValid(why)) return false;
  const Eigen::Index p = basis.size();
  if (mean.size() != p || covariance.rows() != p || covariance.cols() != p) {
    if (why)
      *why = fmt::format("mean of {} and covariance of {}x{} for {} parameters", mean.size(),
                         covariance.rows(), covariance.cols(), p);
    return false;
  }
  if (!mean.allFinite() || !covariance.allFinite()) {
    if (why) *why = "non-finite mean or covariance";
    return false;
  }
  const double asym = (covariance - covariance.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-9 * covariance.cwiseAbs().maxCoeff()) {
    if (why) *why = "the covariance is not symmetric";
    return false;
  }
  if (Eigen::LLT<Eigen::MatrixXd>(covariance).info() != Eigen::Success) {
    if (why) *why = "the covariance is not positive definite";
    return false;
  }
  return true;
}

ChannelPrior LearnChannelPrior(const std::vector<Eigen::VectorXd>& thetas, const PriorBasis& basis,
                               const std::string& what) {
  std::string why;
  if (!basis.IsValid(&why)) throw std::invalid_argument("PriorBasis: " + why);
  const std::size_t n = thetas.size();
  if (n < kMinPriorUnits)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("{} units are too few to learn a population prior of {} (at "
                               "least {} are needed for a mean and a spread)",
                               n, what, kMinPriorUnits));
  const Eigen::Index p = basis.size();
  Eigen::MatrixXd x(static_cast<Eigen::Index>(n), p);
  for (std::size_t u = 0; u < n; ++u) {
    THERMOCAL_CHECK(thetas[u].size() == p, "theta of {} for {} parameters", thetas[u].size(), p);
    x.row(static_cast<Eigen::Index>(u)) = thetas[u].transpose();
  }
  ChannelPrior prior;
  prior.basis = basis;
  prior.units = n;
  prior.mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd c = x.rowwise() - prior.mean.transpose();
  const double nd = static_cast<double>(n);
  const Eigen::MatrixXd s = c.transpose() * c / (nd - 1.0);
  const ParameterLayout layout(basis.Terms());
  Eigen::VectorXd sd(p);
  for (Eigen::Index k = 0; k < p; ++k) {
    sd[k] = std::sqrt(s(k, k));
    const double scale = std::max(std::abs(prior.mean[k]), c.col(k).cwiseAbs().maxCoeff());
    if (!(sd[k] > 1e-12 * scale) || !(sd[k] > 0))
      throw FitError(FitErrorKind::kBadInput,
                     fmt::format("parameter {} of {} does not vary over the {} units (standard "
                                 "deviation {:.3g}): a prior would pin it; leave the term out "
                                 "(fleet --dtdt-order off for a dT/dt term no unit has)",
                                 layout.Name(static_cast<int>(k)), what, n, sd[k]));
  }
  // Schaefer & Strimmer target D on the standardised data.
  const Eigen::MatrixXd z = c * sd.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd r = z.transpose() * z / (nd - 1.0);
  double num = 0, den = 0;
  for (Eigen::Index i = 0; i < p; ++i)
    for (Eigen::Index j = 0; j < p; ++j) {
      if (i == j) continue;
      const Eigen::VectorXd w = z.col(i).cwiseProduct(z.col(j));
      const double wm = w.mean();
      num += nd / std::pow(nd - 1.0, 3) * (w.array() - wm).square().sum();
      den += r(i, j) * r(i, j);
    }
  prior.shrinkage = den > 0 ? std::clamp(num / den, 0.0, 1.0) : 0.0;
  // With no more units than parameters the sample correlation matrix is singular: a floor keeps
  // the shrunk one positive definite.
  if (static_cast<Eigen::Index>(n) <= p) prior.shrinkage = std::max(prior.shrinkage, 0.1);
  Eigen::MatrixXd shrunk = (1.0 - prior.shrinkage) * r;
  shrunk.diagonal().setOnes();
  prior.covariance = sd.asDiagonal() * shrunk * sd.asDiagonal();
  if (!prior.IsValid(&why))
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("the population covariance of {} is unusable: {}", what, why));
  return prior;
}

}  // namespace thermocal::models
