#include "thermal_models/gyro_rate_fit.h"

#include <fmt/core.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "thermal_models/internal/order_rule.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/triad_fit.h"

namespace thermocal::models {

bool GyroRateFitOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  for (const auto& [name, o] :
       {std::pair{"scale_order", scale_order}, std::pair{"offset_order", offset_order}})
    if (o && (*o < 0 || *o > 6)) return fail(fmt::format("{} = {} must be in [0, 6]", name, *o));
  if (max_order < 0 || max_order > 6)
    return fail(fmt::format("max_order = {} must be in [0, 6]", max_order));
  if (!(order_chi2_sigmas > 0.0)) return fail("order_chi2_sigmas must be > 0");
  if (!(temp_gap_c > 0.0)) return fail("temp_gap_c must be > 0");
  if (!(max_axes_condition >= 1.0)) return fail("max_axes_condition must be >= 1");
  if (!(max_condition_number >= 1.0)) return fail("max_condition_number must be >= 1");
  return true;
}

double GyroScaleModel::X(double temp_c) const { return std::clamp(scale.ToX(temp_c), -1.0, 1.0); }

Eigen::Matrix3d GyroScaleModel::S(double temp_c) const {
  const double x = X(temp_c);
  Eigen::Matrix3d s;
  for (int k = 0; k < 9; ++k)
    s(k / 3, k % 3) = ChebyshevSum(x, order + 1, coefficients[static_cast<std::size_t>(k)].data());
  return s;
}

Eigen::Vector3d GyroScaleModel::Correct(double temp_c, const Eigen::Vector3d& w) const {
  return S(temp_c).partialPivLu().solve(w);
}

GyroScaleModel GyroScaleModel::Identity(const TemperatureScale& scale, int order) {
  GyroScaleModel m;
  m.scale = scale;
  m.order = order;
  for (int k = 0; k < 9; ++k) {
    m.coefficients[static_cast<std::size_t>(k)].assign(static_cast<std::size_t>(order) + 1, 0.0);
    if (k % 4 == 0) m.coefficients[static_cast<std::size_t>(k)][0] = 1.0;
  }
  return m;
}

Eigen::Matrix3d GyroRateFitResult::SSigma(double temp_c) const {
  const int n = model.order + 1;
  Eigen::VectorXd t(n);
  ChebyshevValues(model.X(temp_c), n, t.data());
  Eigen::Matrix3d s;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const Eigen::MatrixXd c = covariance[i].block(j * n, j * n, n, n);
      s(i, j) = std::sqrt(std::max(0.0, t.dot(c * t)));
    }
  return s;
}

Eigen::Vector3d GyroRateFitResult::Offset(double temp_c) const {
  Eigen::Vector3d b;
  for (int i = 0; i < 3; ++i)
    b[i] = ChebyshevSum(model.X(temp_c), offset_order + 1, offset_coefficients[i].data());
  return b;
}

namespace {

void CheckInputs(std::span<const GyroRateObservation> obs) {
  for (const GyroRateObservation& o : obs) {
    if (!std::isfinite(o.temp_c) || !o.rate_rad_s.allFinite() || !o.true_rate_rad_s.allFinite())
      throw std::invalid_argument(fmt::format("rate step {}: non-finite input", o.id));
    if ((o.rate_se_rad_s.array() <= 0.0).any() || !o.rate_se_rad_s.allFinite())
      throw std::invalid_argument(fmt::format("rate step {}: standard errors must be > 0", o.id));
    if (o.face < 0) throw std::invalid_argument(fmt::format("rate step {}: face < 0", o.id));
  }
}

int CountTemperatures(std::span<const GyroRateObservation> obs, double gap) {
  std::vector<double> t;
  for (const auto& o : obs) t.push_back(o.temp_c);
  return internal::CountTemperatureLevels(std::move(t), gap);
}

struct Layout {
  int ns = 0, nb = 0, faces = 1;
  int Size() const { return 3 * (ns + 1) + nb + 1 + faces - 1; }
};

Eigen::VectorXd DesignRow(const GyroRateObservation& o, const Layout& l, double x) {
  Eigen::VectorXd row = Eigen::VectorXd::Zero(l.Size());
  std::vector<double> t(static_cast<std::size_t>(std::max(l.ns, l.nb)) + 1);
  ChebyshevValues(x, static_cast<int>(t.size()), t.data());
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k <= l.ns; ++k) row[j * (l.ns + 1) + k] = t[k] * o.true_rate_rad_s[j];
  const int b0 = 3 * (l.ns + 1);
  for (int k = 0; k <= l.nb; ++k) row[b0 + k] = t[k];
  if (o.face > 0) row[b0 + l.nb + o.face] = 1.0;
  return row;
}

struct OrderFit {
  Layout layout;
  std::array<Eigen::VectorXd, 3> coefficients;
  std::array<Eigen::MatrixXd, 3> covariance;
  std::array<double, 3> chi2{};
  std::array<std::vector<double>, 3> residuals;
  double condition = 0;
};

OrderFit FitOrder(std::span<const GyroRateObservation> obs, const TemperatureScale& scale,
                  const Layout& l) {
  const auto n = static_cast<Eigen::Index>(obs.size());
  const Eigen::Index p = l.Size();
  Eigen::MatrixXd design(n, p);
  for (Eigen::Index k = 0; k < n; ++k)
    design.row(k) = DesignRow(obs[k], l, std::clamp(scale.ToX(obs[k].temp_c), -1.0, 1.0));
  OrderFit out;
  out.layout = l;
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::VectorXd w(n), y(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      w[k] = 1.0 / obs[k].rate_se_rad_s[axis];
      y[k] = obs[k].rate_rad_s[axis] * w[k];
    }
    const Eigen::MatrixXd a = w.asDiagonal() * design;
    const Eigen::VectorXd norms = a.colwise().norm().transpose();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a *
                                                norms.cwiseMax(1e-300).cwiseInverse().asDiagonal());
    const auto& s = svd.singularValues();
    out.condition =
        std::max(out.condition, s(s.size() - 1) > 0.0 ? s(0) / s(s.size() - 1)
                                                      : std::numeric_limits<double>::infinity());
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
    out.coefficients[axis] = qr.solve(y);
    const Eigen::VectorXd r = y - a * out.coefficients[axis];
    out.chi2[axis] = r.squaredNorm();
    out.residuals[axis].resize(static_cast<std::size_t>(n));
    for (Eigen::Index k = 0; k < n; ++k)
      out.residuals[axis][static_cast<std::size_t>(k)] = r[k] / w[k];
    out.covariance[axis] = (a.transpose() * a).ldlt().solve(Eigen::MatrixXd::Identity(p, p));
  }
  return out;
}

// The orders (file comment): candidates by coefficient count, the first at its noise level on
// every axis.
OrderFit ChooseOrders(std::span<const GyroRateObservation> obs, const TemperatureScale& scale,
                      int faces, const GyroRateFitOptions& o, GyroRateFitResult* res) {
  const int highest = std::min(o.max_order, std::max(0, res->temperatures - 1));
  for (const auto& [name, order] :
       {std::pair{"scale", o.scale_order}, std::pair{"offset", o.offset_order}})
    if (order && *order > res->temperatures - 1)
      throw FitError(FitErrorKind::kSpanTooSmall,
                     fmt::format("gyro rate fit: {} order {} needs rate steps at {} temperatures, "
                                 "the log has {}{}",
                                 name, *order, *order + 1, res->temperatures,
                                 res->temperatures == 1 ? " (one temperature only)" : ""));
  std::vector<Layout> candidates;
  for (int ns = o.scale_order.value_or(0); ns <= o.scale_order.value_or(highest); ++ns)
    for (int nb = o.offset_order.value_or(0); nb <= o.offset_order.value_or(highest); ++nb)
      candidates.push_back({ns, nb, faces});
  std::stable_sort(candidates.begin(), candidates.end(), [](const Layout& a, const Layout& b) {
    return a.Size() != b.Size() ? a.Size() < b.Size() : a.ns < b.ns;
  });
  OrderFit chosen;
  bool any = false;
  for (const Layout& l : candidates) {
    const double dof = static_cast<double>(obs.size()) - l.Size();
    if (dof < 3.0) {
      if (!any)
        throw FitError(FitErrorKind::kBadInput,
                       fmt::format("gyro rate fit: {} rate steps for {} coefficients per axis "
                                   "(at least 3 more steps are needed)",
                                   obs.size(), l.Size()));
      break;
    }
    OrderFit f = FitOrder(obs, scale, l);
    res->orders_tried.push_back({l.ns, l.nb});
    const double limit = internal::ChiSquaredNoiseLimit(dof, o.order_chi2_sigmas);
    chosen = std::move(f);
    any = true;
    for (int a = 0; a < 3; ++a) res->dof[a] = dof;
    if (std::all_of(chosen.chi2.begin(), chosen.chi2.end(), [&](double c) { return c <= limit; }))
      return chosen;
  }
  if (!o.scale_order || !o.offset_order)
    res->notes.push_back(
        fmt::format("no orders up to {} bring chi2 to its noise level: scale "
                    "order {}, offset order {} kept",
                    highest, chosen.layout.ns, chosen.layout.nb));
  return chosen;
}

// The rates' directions must span three axes (file comment).
double AxesCondition(std::span<const GyroRateObservation> obs) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  for (const auto& o : obs)
    if (o.true_rate_rad_s.norm() > 0) {
      const Eigen::Vector3d u = o.true_rate_rad_s.normalized();
      m += u * u.transpose();
    }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(m);
  const Eigen::Vector3d ev = eig.eigenvalues();
  return ev[0] > 0 ? ev[2] / ev[0] : std::numeric_limits<double>::infinity();
}

}  // namespace

GyroRateFitResult FitGyroRates(std::span<const GyroRateObservation> obs,
                               const GyroRateFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("GyroRateFitOptions: " + why);
  CheckInputs(obs);
  if (obs.empty()) throw FitError(FitErrorKind::kBadInput, "gyro rate fit: no rate steps");
  GyroRateFitResult res;
  res.axes_condition = AxesCondition(obs);
  if (!(res.axes_condition <= options.max_axes_condition))
    throw FitError(FitErrorKind::kNotObservable,
                   fmt::format("gyro rate fit: the {} rate steps turn about fewer than 3 "
                               "independent axes (condition {:.3g} > {:.3g}): S's column along a "
                               "missing axis is not observable; turn about x, y and z",
                               obs.size(), res.axes_condition, options.max_axes_condition));
  res.temperatures = CountTemperatures(obs, options.temp_gap_c);
  for (const auto& o : obs) res.faces = std::max(res.faces, o.face + 1);
  const auto [tmin, tmax] = std::minmax_element(
      obs.begin(), obs.end(), [](const auto& a, const auto& b) { return a.temp_c < b.temp_c; });
  TemperatureScale scale{tmin->temp_c, tmax->temp_c};
  if (!(tmax->temp_c - tmin->temp_c > options.temp_gap_c)) {
    scale = {tmin->temp_c - 1.0, tmax->temp_c + 1.0};
    res.notes.push_back("all rate steps at one temperature: S and the offset are constants");
  }
  OrderFit chosen = ChooseOrders(obs, scale, res.faces, options, &res);
  if (!(chosen.condition <= options.max_condition_number))
    throw FitError(FitErrorKind::kIllConditioned,
                   fmt::format("gyro rate fit: condition number {:.3g} > {:.3g} (a face whose "
                               "steps all turn one way cannot tell its offset from the scale)",
                               chosen.condition, options.max_condition_number));
  const Layout& l = chosen.layout;
  res.model.scale = scale;
  res.model.order = l.ns;
  res.offset_order = l.nb;
  res.condition_number = chosen.condition;
  res.chi2 = chosen.chi2;
  res.residuals_rad_s = chosen.residuals;
  res.face_offsets_rad_s.assign(static_cast<std::size_t>(res.faces), Eigen::Vector3d::Zero());
  const int b0 = 3 * (l.ns + 1);
  for (int i = 0; i < 3; ++i) {
    const Eigen::VectorXd& c = chosen.coefficients[i];
    for (int j = 0; j < 3; ++j)
      res.model.coefficients[static_cast<std::size_t>(3 * i + j)].assign(
          c.data() + j * (l.ns + 1), c.data() + (j + 1) * (l.ns + 1));
    res.offset_coefficients[i].assign(c.data() + b0, c.data() + b0 + l.nb + 1);
    for (int f = 1; f < res.faces; ++f) res.face_offsets_rad_s[f][i] = c[b0 + l.nb + f];
    res.covariance[i] = chosen.covariance[i] * std::max(1.0, res.chi2[i] / res.dof[i]);
    double ss = 0;
    for (double r : res.residuals_rad_s[i]) ss += r * r;
    res.residual_rms_rad_s[i] = std::sqrt(ss / static_cast<double>(obs.size()));
  }
  return res;
}

}  // namespace thermocal::models
