#include "thermal_models/gyro_g_sensitivity.h"

#include <fmt/core.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "thermal_models/internal/order_rule.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/triad_fit.h"

namespace thermocal::models {

bool GyroGSensitivityOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (offset_order && (*offset_order < 0 || *offset_order > 6))
    return fail(fmt::format("offset_order = {} must be in [0, 6]", *offset_order));
  if (max_order < 0 || max_order > 6)
    return fail(fmt::format("max_order = {} must be in [0, 6]", max_order));
  if (latitude_deg && !(std::abs(*latitude_deg) <= 90.0))
    return fail(fmt::format("latitude_deg = {} must be in [-90, 90]", *latitude_deg));
  if (!(order_chi2_sigmas > 0.0)) return fail("order_chi2_sigmas must be > 0");
  if (!(temp_gap_c > 0.0)) return fail("temp_gap_c must be > 0");
  if (!(max_spanning_condition >= 1.0)) return fail("max_spanning_condition must be >= 1");
  if (!(max_condition_number >= 1.0)) return fail("max_condition_number must be >= 1");
  return true;
}

Eigen::VectorXd GyroGSensitivityModel::DesignRow(double temp_c, const Eigen::Vector3d& n) const {
  Eigen::VectorXd row(NumCoefficients());
  ChebyshevValues(scale.ToX(temp_c), offset_order + 1, row.data());
  const int g = offset_order + 1;
  row.segment<3>(g) = n;
  if (quadratic)
    row.segment<5>(g + 3) << n.x() * n.x(), n.y() * n.y(), n.x() * n.y(), n.x() * n.z(),
        n.y() * n.z();
  return row;
}

Eigen::Vector3d GyroGSensitivityModel::Offset(double temp_c) const {
  Eigen::Vector3d b;
  for (int i = 0; i < 3; ++i)
    b[i] = ChebyshevSum(scale.ToX(temp_c), offset_order + 1, coefficients[i].data());
  return b;
}

Eigen::Matrix3d GyroGSensitivityModel::G() const {
  Eigen::Matrix3d g;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) g(i, j) = coefficients[i][offset_order + 1 + j];
  return g;
}

Eigen::Vector3d GyroGSensitivityModel::Predict(double temp_c, const Eigen::Vector3d& up) const {
  const Eigen::VectorXd row = DesignRow(temp_c, up);
  Eigen::Vector3d w;
  for (int i = 0; i < 3; ++i)
    w[i] = row.dot(Eigen::Map<const Eigen::VectorXd>(coefficients[i].data(), row.size()));
  return w;
}

namespace {

void CheckInputs(std::span<const GyroPositionObservation> obs) {
  for (const GyroPositionObservation& o : obs) {
    if (!std::isfinite(o.temp_c) || !o.rate_rad_s.allFinite() || !o.up.allFinite())
      throw std::invalid_argument(fmt::format("position {}: non-finite input", o.id));
    if ((o.rate_se_rad_s.array() <= 0.0).any() || !o.rate_se_rad_s.allFinite())
      throw std::invalid_argument(fmt::format("position {}: standard errors must be > 0", o.id));
    if (std::abs(o.up.norm() - 1.0) > 1e-6)
      throw std::invalid_argument(fmt::format("position {}: up is not a unit vector", o.id));
  }
}

int CountTemperatures(std::span<const GyroPositionObservation> obs, double gap) {
  std::vector<double> t;
  for (const auto& o : obs) t.push_back(o.temp_c);
  return internal::CountTemperatureLevels(std::move(t), gap);
}

// One order's fit of all three axes: coefficients, covariances, chi².
struct OrderFit {
  GyroGSensitivityModel model;
  std::array<Eigen::MatrixXd, 3> covariance;
  std::array<double, 3> chi2{};
  std::array<std::vector<double>, 3> residuals;
  double condition = 0;
};

OrderFit FitOrder(std::span<const GyroPositionObservation> obs,
                  const std::vector<Eigen::Vector3d>& rates, double floor_rad_s,
                  GyroGSensitivityModel model) {
  const Eigen::Index n = static_cast<Eigen::Index>(obs.size()), p = model.NumCoefficients();
  Eigen::MatrixXd design(n, p);
  for (Eigen::Index k = 0; k < n; ++k)
    design.row(k) = model.DesignRow(obs[k].temp_c, obs[k].up).transpose();
  OrderFit out;
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::VectorXd w(n), y(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      const double se = obs[k].rate_se_rad_s[axis];
      w[k] = 1.0 / std::sqrt(se * se + floor_rad_s * floor_rad_s);
      y[k] = rates[k][axis] * w[k];
    }
    const Eigen::MatrixXd a = w.asDiagonal() * design;
    // Condition of the column-equilibrated whitened design (the same for every axis up to the
    // weights; the worst is kept).
    const Eigen::VectorXd norms = a.colwise().norm().transpose();
    const Eigen::MatrixXd eq = a * norms.cwiseInverse().asDiagonal();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(eq);
    const auto& s = svd.singularValues();
    const double cond =
        s(s.size() - 1) > 0.0 ? s(0) / s(s.size() - 1) : std::numeric_limits<double>::infinity();
    out.condition = std::max(out.condition, cond);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
    const Eigen::VectorXd c = qr.solve(y);
    const Eigen::VectorXd r = y - a * c;
    out.chi2[axis] = r.squaredNorm();
    out.residuals[axis].resize(static_cast<std::size_t>(n));
    for (Eigen::Index k = 0; k < n; ++k) out.residuals[axis][k] = r[k] / w[k];
    model.coefficients[axis].assign(c.data(), c.data() + c.size());
    out.covariance[axis] = (a.transpose() * a).ldlt().solve(Eigen::MatrixXd::Identity(p, p));
  }
  out.model = std::move(model);
  return out;
}

// The offset's order: the lowest whose chi2 is at its noise level on every axis (the file
// comment); the orders tried are recorded in res->order_chi2, the chosen one's dof in res->dof.
OrderFit ChooseOrder(std::span<const GyroPositionObservation> obs,
                     const std::vector<Eigen::Vector3d>& rates,
                     const GyroGSensitivityOptions& options, const GyroGSensitivityModel& base,
                     GyroGSensitivityResult* out) {
  GyroGSensitivityResult& res = *out;
  const int highest =
      options.offset_order.value_or(std::min(options.max_order, std::max(0, res.temperatures - 1)));
  if (options.offset_order && *options.offset_order > res.temperatures - 1)
    throw FitError(FitErrorKind::kSpanTooSmall,
                   fmt::format("gyro g-sensitivity: offset order {} needs positions at {} "
                               "temperatures, the log has {}",
                               *options.offset_order, *options.offset_order + 1, res.temperatures));
  const int lowest = options.offset_order.value_or(0);
  OrderFit chosen;
  bool found = false;
  for (int order = lowest; order <= highest; ++order) {
    GyroGSensitivityModel m = base;
    m.offset_order = order;
    const double dof = static_cast<double>(obs.size()) - m.NumCoefficients();
    if (dof < 3.0) {
      if (order == lowest)
        throw FitError(FitErrorKind::kBadInput,
                       fmt::format("gyro g-sensitivity: {} positions for {} coefficients per "
                                   "axis (at least 3 more positions are needed)",
                                   obs.size(), m.NumCoefficients()));
      break;
    }
    OrderFit f = FitOrder(obs, rates, res.earth_rate_floor_rad_s, m);
    res.order_chi2.push_back({f.chi2[0], f.chi2[1], f.chi2[2]});
    const double limit = internal::ChiSquaredNoiseLimit(dof, options.order_chi2_sigmas);
    chosen = std::move(f);
    for (int a = 0; a < 3; ++a) res.dof[a] = dof;
    if (std::all_of(chosen.chi2.begin(), chosen.chi2.end(), [&](double c) { return c <= limit; })) {
      found = true;
      break;
    }
  }
  if (!found && !options.offset_order)
    res.notes.push_back(
        fmt::format("no offset order up to {} brings chi2 to its noise level: "
                    "order {} kept",
                    highest, chosen.model.offset_order));
  return chosen;
}

}  // namespace

GyroGSensitivityResult FitGyroGSensitivity(std::span<const GyroPositionObservation> obs,
                                           const GyroGSensitivityOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("GyroGSensitivityOptions: " + why);
  CheckInputs(obs);
  if (obs.empty()) throw FitError(FitErrorKind::kBadInput, "gyro g-sensitivity: no positions");
  GyroGSensitivityResult res;
  std::vector<Eigen::Vector3d> up;
  for (const auto& o : obs) up.push_back(o.up);
  res.spanning_condition = SpanningCondition(up);
  if (!(res.spanning_condition <= options.max_spanning_condition))
    throw FitError(FitErrorKind::kNotObservable,
                   fmt::format("gyro g-sensitivity: the {} positions' up directions do not span "
                               "the sphere (condition {:.3g} > {:.3g}): G's columns need each "
                               "axis up or tilted towards it, not only z up and z down",
                               obs.size(), res.spanning_condition, options.max_spanning_condition));
  // The vertical Earth rate is along n: subtracted when the latitude is known (file comment).
  std::vector<Eigen::Vector3d> rates;
  const double lat = options.latitude_deg.value_or(0.0) * std::numbers::pi / 180.0;
  for (const auto& o : obs)
    rates.push_back(options.latitude_deg
                        ? Eigen::Vector3d(o.rate_rad_s - kEarthRateRadS * std::sin(lat) * o.up)
                        : o.rate_rad_s);
  res.earth_rate_floor_rad_s =
      kEarthRateRadS * (options.latitude_deg ? std::cos(lat) : 1.0) / std::sqrt(3.0);
  res.temperatures = CountTemperatures(obs, options.temp_gap_c);

  GyroGSensitivityModel base;
  base.quadratic = options.quadratic;
  const auto [tmin, tmax] = std::minmax_element(
      obs.begin(), obs.end(), [](const auto& a, const auto& b) { return a.temp_c < b.temp_c; });
  base.scale = {tmin->temp_c, tmax->temp_c};
  if (!(tmax->temp_c - tmin->temp_c > options.temp_gap_c)) {
    base.scale = {tmin->temp_c - 1.0, tmax->temp_c + 1.0};
    res.notes.push_back("all positions at one temperature: the offset is a constant");
  }
  OrderFit chosen = ChooseOrder(obs, rates, options, base, &res);
  if (!(chosen.condition <= options.max_condition_number))
    throw FitError(FitErrorKind::kIllConditioned,
                   fmt::format("gyro g-sensitivity: condition number {:.3g} > {:.3g}",
                               chosen.condition, options.max_condition_number));
  res.model = chosen.model;
  res.condition_number = chosen.condition;
  res.chi2 = chosen.chi2;
  res.residuals_rad_s = chosen.residuals;
  const int g0 = res.model.offset_order + 1;
  for (int a = 0; a < 3; ++a) {
    res.covariance[a] = chosen.covariance[a] * std::max(1.0, res.chi2[a] / res.dof[a]);
    for (int j = 0; j < 3; ++j) res.g_sigma(a, j) = std::sqrt(res.covariance[a](g0 + j, g0 + j));
    double ss = 0;
    for (double r : res.residuals_rad_s[a]) ss += r * r;
    res.residual_rms_rad_s[a] = std::sqrt(ss / static_cast<double>(obs.size()));
  }
  return res;
}

}  // namespace thermocal::models
