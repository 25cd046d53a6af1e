#include "thermal_models/triad_fit.h"

#include <fmt/core.h>

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "thermal_models/internal/order_rule.h"
#include "triad_solve.h"

namespace thermocal::models {

double TriadSigma(const Eigen::Vector3d& noise_m_s2, const Eigen::Vector3d& direction,
                  std::size_t rows) {
  const Eigen::Vector3d u = direction.normalized();
  return std::sqrt(u.cwiseProduct(u).dot(noise_m_s2.cwiseProduct(noise_m_s2)) /
                   static_cast<double>(std::max<std::size_t>(rows, 1)));
}

bool TriadFitOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  if (!(gravity_m_s2 >= 9.7 && gravity_m_s2 <= 9.9))
    return fail(fmt::format("gravity_m_s2 = {} must be in [9.7, 9.9] m/s^2", gravity_m_s2));
  std::string w;
  if (layout && !layout->IsValid(&w)) return fail("layout: " + w);
  if (max_order < 0 || max_order > kMaxTriadOrder)
    return fail(fmt::format("max_order = {} must be in [0, {}]", max_order, kMaxTriadOrder));
  if (!(soak_gap_c > 0.0)) return fail(fmt::format("soak_gap_c = {} must be > 0", soak_gap_c));
  if (min_positions_per_soak < 9)
    return fail(fmt::format("min_positions_per_soak = {} must be >= 9 (nine parameters per soak)",
                            min_positions_per_soak));
  if (!(max_soak_condition >= 1.0))
    return fail(fmt::format("max_soak_condition = {} must be >= 1", max_soak_condition));
  if (min_soaks < 2) return fail(fmt::format("min_soaks = {} must be >= 2", min_soaks));
  if (!(max_condition_number >= 1.0))
    return fail(fmt::format("max_condition_number = {} must be >= 1", max_condition_number));
  if (!(order_chi2_sigmas > 0.0))
    return fail(fmt::format("order_chi2_sigmas = {} must be > 0", order_chi2_sigmas));
  if (!(loss_scale > 0.0)) return fail(fmt::format("loss_scale = {} must be > 0", loss_scale));
  if (max_iterations < 1)
    return fail(fmt::format("max_iterations = {} must be >= 1", max_iterations));
  return true;
}

std::string TriadFitSummary::BriefReport() const {
  if (!IsUsable()) return "triad fit failed: " + message;
  return fmt::format(
      "triad: {} positions in {} soaks ({} spanning), |a| - g RMS {:.3g} m/s^2, chi2/dof {:.3g}, "
      "condition {:.3g}, {} Ceres iterations ({})",
      observations, soaks.size(), spanning_soaks, residual_rms_m_s2, variance_factor,
      condition_number, ceres_iterations, ceres_termination);
}

double TriadFitResult::ParameterSigma(TriadParameter p, double temp_c) const {
  const int n = model.layout.Count(static_cast<int>(p));
  const int o = model.layout.Offset(static_cast<int>(p));
  Eigen::VectorXd t(n);
  ChebyshevValues(model.X(temp_c), n, t.data());
  return std::sqrt(std::max(0.0, t.dot(covariance.block(o, o, n, n) * t)));
}

double SpanningCondition(std::span<const Eigen::Vector3d> directions) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(directions.size()), kNumTriadParameters);
  for (std::size_t i = 0; i < directions.size(); ++i) {
    const Eigen::Vector3d u = directions[i].normalized();
    m.row(static_cast<Eigen::Index>(i)) << u.x() * u.x(), u.y() * u.y(), u.z() * u.z(),
        u.x() * u.y(), u.x() * u.z(), u.y() * u.z(), u.x(), u.y(), u.z();
  }
  if (directions.size() < static_cast<std::size_t>(kNumTriadParameters))
    return std::numeric_limits<double>::infinity();
  for (int k = 0; k < kNumTriadParameters; ++k) {
    const double norm = m.col(k).norm();
    if (!(norm > 1e-12)) return std::numeric_limits<double>::infinity();
    m.col(k) /= norm;
  }
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(m).singularValues();
  const double smin = s[kNumTriadParameters - 1];
  return smin > 1e-12 * s[0] ? s[0] / smin : std::numeric_limits<double>::infinity();
}

namespace {

using internal::RobustChi2;
using internal::SolveTriad;

void CheckInput(std::span<const TriadObservation> obs) {
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const TriadObservation& o = obs[i];
    if (!o.accel_m_s2.allFinite() || !std::isfinite(o.temp_c) || !(o.sigma_m_s2 > 0.0) ||
        !std::isfinite(o.sigma_m_s2))
      throw FitError(FitErrorKind::kBadInput,
                     fmt::format("triad position {} (id {}): accelerometer, temperature and sigma "
                                 "must be finite and sigma > 0 (got sigma {})",
                                 i, o.id, o.sigma_m_s2));
  }
}

/// Soaks: sorted by temperature, a gap above soak_gap_c starts a new one; each one's spanning
/// test.
std::vector<TriadSoak> GroupSoaks(std::span<const TriadObservation> obs, const TriadFitOptions& o) {
  std::vector<std::size_t> order(obs.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return obs[a].temp_c < obs[b].temp_c; });
  std::vector<TriadSoak> soaks;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k == 0 || obs[order[k]].temp_c - obs[order[k - 1]].temp_c > o.soak_gap_c)
      soaks.emplace_back();
    soaks.back().observations.push_back(order[k]);
  }
  for (TriadSoak& s : soaks) {
    std::sort(s.observations.begin(), s.observations.end());
    std::vector<Eigen::Vector3d> u;
    double sum = 0.0;
    s.temp_min_c = std::numeric_limits<double>::infinity();
    s.temp_max_c = -s.temp_min_c;
    for (const std::size_t i : s.observations) {
      u.push_back(obs[i].accel_m_s2);
      sum += obs[i].temp_c;
      s.temp_min_c = std::min(s.temp_min_c, obs[i].temp_c);
      s.temp_max_c = std::max(s.temp_max_c, obs[i].temp_c);
    }
    s.temp_c = sum / static_cast<double>(s.observations.size());
    s.condition = SpanningCondition(u);
    if (s.observations.size() < o.min_positions_per_soak)
      s.note = fmt::format("{} positions, fewer than {}", s.observations.size(),
                           o.min_positions_per_soak);
    else if (!(s.condition <= o.max_soak_condition))
      s.note = fmt::format(
          "its {} gravity directions do not span the sphere (condition {:.3g} > {:.3g}: e.g. only "
          "z up and z down, or all on one great circle)",
          s.observations.size(), s.condition, o.max_soak_condition);
    s.spans = s.note.empty();
  }
  return soaks;
}

std::string SoakList(const std::vector<TriadSoak>& soaks) {
  std::string out;
  for (const TriadSoak& s : soaks)
    out += fmt::format("{}{:.1f} degC: {}", out.empty() ? "" : "; ", s.temp_c,
                       s.spans ? "spans" : s.note);
  return out;
}

/// The refusals of triad_fit.h before any solve.
void RefuseUnobservable(std::span<const TriadObservation> obs, const std::vector<TriadSoak>& soaks,
                        const TriadFitOptions& o) {
  if (obs.size() < o.min_positions_per_soak)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("{} static positions: the triad has nine parameters per "
                               "temperature, a soak needs at least {} positions spanning the "
                               "sphere (12 or more recommended)",
                               obs.size(), o.min_positions_per_soak));
  const auto spanning =
      std::count_if(soaks.begin(), soaks.end(), [](const TriadSoak& s) { return s.spans; });
  if (spanning == 0)
    throw FitError(FitErrorKind::kNotObservable,
                   "no soak's positions span the sphere, so scale factors, non-orthogonality "
                   "and offsets are not observable from |g| (" +
                       SoakList(soaks) + ")");
  if (spanning < o.min_soaks)
    throw FitError(
        FitErrorKind::kNotObservable,
        fmt::format("only {} soak temperature{} with positions spanning the sphere ({}); a triad "
                    "against temperature needs at least {}",
                    spanning, spanning == 1 ? "" : "s", SoakList(soaks), o.min_soaks));
}

/// Weighted least-squares Chebyshev fit of order n to (x, y, sigma): its chi².
double PolynomialChi2(const std::vector<double>& x, const std::vector<double>& y,
                      const std::vector<double>& sigma, int n) {
  const auto m = static_cast<Eigen::Index>(x.size());
  Eigen::MatrixXd a(m, n + 1);
  Eigen::VectorXd b(m);
  std::vector<double> t(static_cast<std::size_t>(n + 1));
  for (Eigen::Index i = 0; i < m; ++i) {
    const auto k = static_cast<std::size_t>(i);
    ChebyshevValues(x[k], n + 1, t.data());
    for (int j = 0; j <= n; ++j) a(i, j) = t[static_cast<std::size_t>(j)] / sigma[k];
    b[i] = y[k] / sigma[k];
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(b);
  return (a * c - b).squaredNorm();
}

/// The order of every parameter from the per-soak estimates (triad_fit.h, "Orders").
TriadLayout SelectLayout(const std::vector<TriadSoak>& soaks, const TemperatureScale& scale,
                         const TriadFitOptions& o, TriadFitSummary* summary) {
  std::vector<const TriadSoak*> used;
  for (const TriadSoak& s : soaks)
    if (s.estimated) used.push_back(&s);
  const int cap = std::min(o.max_order, static_cast<int>(used.size()) - 2);
  TriadLayout layout;
  for (int p = 0; p < kNumTriadParameters; ++p) {
    std::vector<double> x, y, sigma;
    for (const TriadSoak* s : used) {
      x.push_back(scale.ToX(s->temp_c));
      y.push_back(s->estimate[static_cast<std::size_t>(p)]);
      sigma.push_back(s->sigma[static_cast<std::size_t>(p)]);
    }
    TriadOrderChoice choice;
    choice.parameter = static_cast<TriadParameter>(p);
    choice.order = cap;
    for (int n = 0; n <= cap; ++n) {
      const double dof = static_cast<double>(used.size()) - n - 1;
      choice.chi2.push_back(PolynomialChi2(x, y, sigma, n));
      choice.dof.push_back(dof);
      if (choice.chi2.back() <= internal::ChiSquaredNoiseLimit(dof, o.order_chi2_sigmas)) {
        choice.order = n;
        break;
      }
    }
    if (choice.chi2.back() > internal::ChiSquaredNoiseLimit(choice.dof.back(), o.order_chi2_sigmas))
      summary->notes.push_back(fmt::format(
          "{}: no order up to {} describes the per-soak estimates within their noise (chi2 {:.3g} "
          "for {} dof); order {} used",
          ToString(choice.parameter), cap, choice.chi2.back(), choice.dof.back(), cap));
    layout.order[static_cast<std::size_t>(p)] = choice.order;
    summary->orders.push_back(std::move(choice));
  }
  summary->notes.push_back(fmt::format(
      "orders chosen from the per-soak estimates of {} spanning soaks (orders up to {}): {}",
      used.size(), cap, layout.ToString()));
  return layout;
}

/// The per-soak estimate: nine constants from the soak's positions alone.
void EstimateSoak(std::span<const TriadObservation> obs, const TriadFitOptions& o, TriadSoak* s) {
  const TemperatureScale scale{s->temp_min_c - 1.0, s->temp_max_c + 1.0};
  const TriadModel start = TriadModel::Identity(scale, TriadLayout::Uniform(0));
  const TriadModel m = SolveTriad(obs, s->observations, start, o).model;
  Eigen::MatrixXd cov;
  double condition = 0.0;
  std::string why;
  const bool has_cov =
      internal::TriadCovariance(obs, s->observations, m, o, &cov, &condition, &why);
  double sq = 0.0;
  for (const std::size_t i : s->observations) {
    const double r =
        m.NormResidual(m.coefficients.data(), obs[i].temp_c, obs[i].accel_m_s2, o.gravity_m_s2);
    sq += r * r;
  }
  const double n = static_cast<double>(s->observations.size());
  s->residual_rms_m_s2 = std::sqrt(sq / n);
  s->chi2 = RobustChi2(obs, s->observations, m, o);
  s->dof = n - kNumTriadParameters;
  for (int p = 0; p < kNumTriadParameters; ++p) {
    s->estimate[static_cast<std::size_t>(p)] = m.coefficients[static_cast<std::size_t>(p)];
    s->sigma[static_cast<std::size_t>(p)] = has_cov ? std::sqrt(std::max(0.0, cov(p, p))) : 0.0;
  }
  s->estimated = has_cov;
}

/// Per-soak estimates of every spanning soak; their sigmas scaled by the pooled variance factor
/// (sum of chi² over sum of dof: one soak's 12 - 9 = 3 dof alone would make it noisy).
void EstimateSoaks(std::span<const TriadObservation> obs, const TriadFitOptions& o,
                   TriadFitSummary* summary) {
  double chi2 = 0.0, dof = 0.0;
  for (TriadSoak& soak : summary->soaks) {
    if (!soak.spans) continue;
    EstimateSoak(obs, o, &soak);
    if (!soak.estimated) {
      summary->notes.push_back(fmt::format(
          "soak at {:.1f} degC: no per-soak estimate (Ceres finds its covariance rank-deficient)",
          soak.temp_c));
      continue;
    }
    chi2 += soak.chi2;
    dof += soak.dof;
  }
  summary->soak_variance_factor = dof > 0.0 ? chi2 / dof : 1.0;
  for (TriadSoak& soak : summary->soaks)
    for (double& v : soak.sigma) v *= std::sqrt(summary->soak_variance_factor);
}

}  // namespace

namespace {

/// The orders: fixed, two soaks, or the rule (triad_fit.h, "Orders"); refused when an order needs
/// more spanning soaks than the run has.
TriadLayout ChooseLayout(const TemperatureScale& scale, const TriadFitOptions& options,
                         TriadFitSummary* s) {
  TriadLayout layout;
  if (options.layout) {
    layout = *options.layout;
    s->notes.push_back("orders fixed: " + layout.ToString());
  } else if (s->spanning_soaks == 2) {
    layout = TriadLayout::Uniform(1);
    s->notes.push_back(
        "two spanning soaks: every order 1 (the line two temperatures determine; no order can be "
        "tested)");
  } else {
    layout = SelectLayout(s->soaks, scale, options, s);
  }
  for (int p = 0; p < kNumTriadParameters; ++p)
    if (layout.order[static_cast<std::size_t>(p)] > s->spanning_soaks - 1)
      throw FitError(
          FitErrorKind::kNotObservable,
          fmt::format("order {} of {} needs {} spanning soak temperatures, the run has {}",
                      layout.order[static_cast<std::size_t>(p)],
                      ToString(static_cast<TriadParameter>(p)),
                      layout.order[static_cast<std::size_t>(p)] + 1, s->spanning_soaks));
  return layout;
}

/// The checks after the joint solve: covariance (rank), condition, positive scale factors.
void CheckSolution(std::span<const TriadObservation> obs, std::span<const std::size_t> all,
                   const TriadFitOptions& options, TriadFitResult* res) {
  TriadFitSummary& s = res->summary;
  std::string why;
  if (!internal::TriadCovariance(obs, all, res->model, options, &res->covariance,
                                 &s.condition_number, &why))
    throw FitError(FitErrorKind::kNotObservable, why + " (" + res->model.layout.ToString() + ")");
  if (!(s.condition_number <= options.max_condition_number))
    throw FitError(FitErrorKind::kIllConditioned,
                   fmt::format("the triad fit's condition number {:.3g} exceeds {:.3g} ({})",
                               s.condition_number, options.max_condition_number,
                               res->model.layout.ToString()));
  for (const TriadSoak& soak : s.soaks)
    for (int i = 0; i < 3; ++i)
      if (!(res->model.K(soak.temp_c)(i, i) > 0.0))
        throw FitError(FitErrorKind::kSolverFailed,
                       fmt::format("the fitted scale factor of axis {} is not positive at {:.1f} "
                                   "degC",
                                   "xyz"[i], soak.temp_c));
}

/// Residuals, chi², the variance factor and the scaled covariance.
void Summarise(std::span<const TriadObservation> obs, std::span<const std::size_t> all,
               const TriadFitOptions& options, TriadFitResult* res) {
  TriadFitSummary& s = res->summary;
  double sq = 0.0;
  std::size_t outliers = 0;
  for (const std::size_t i : all) {
    const double r = res->model.NormResidual(res->model.coefficients.data(), obs[i].temp_c,
                                             obs[i].accel_m_s2, options.gravity_m_s2);
    s.residuals_m_s2.push_back(r);
    sq += r * r;
    s.chi2 += (r / obs[i].sigma_m_s2) * (r / obs[i].sigma_m_s2);
    if (options.loss != RobustLoss::kNone && std::abs(r / obs[i].sigma_m_s2) > options.loss_scale)
      ++outliers;
  }
  const double n = static_cast<double>(obs.size());
  s.residual_rms_m_s2 = std::sqrt(sq / n);
  s.outlier_fraction = static_cast<double>(outliers) / n;
  s.dof = n - static_cast<double>(res->model.layout.Size());
  s.variance_factor = s.dof > 0 ? RobustChi2(obs, all, res->model, options) / s.dof : 1.0;
  res->covariance *= s.variance_factor;
}

}  // namespace

TriadFitResult FitTriad(std::span<const TriadObservation> obs, const TriadFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("triad fit options: " + why);
  CheckInput(obs);
  TriadFitResult res;
  TriadFitSummary& s = res.summary;
  s.observations = obs.size();
  s.soaks = GroupSoaks(obs, options);
  RefuseUnobservable(obs, s.soaks, options);
  for (TriadSoak& soak : s.soaks) {
    if (soak.spans)
      ++s.spanning_soaks;
    else
      s.notes.push_back(
          fmt::format("soak at {:.1f} degC does not span: {}", soak.temp_c, soak.note));
  }
  const auto [lo, hi] = std::minmax_element(
      obs.begin(), obs.end(),
      [](const TriadObservation& a, const TriadObservation& b) { return a.temp_c < b.temp_c; });
  const TemperatureScale scale{lo->temp_c, hi->temp_c};
  EstimateSoaks(obs, options, &s);
  const TriadLayout layout = ChooseLayout(scale, options, &s);

  std::vector<std::size_t> all(obs.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  const internal::TriadSolve solve =
      SolveTriad(obs, all, TriadModel::Identity(scale, layout), options);
  res.model = solve.model;
  s.ceres_iterations = solve.iterations;
  s.ceres_termination = solve.termination;
  CheckSolution(obs, all, options, &res);
  Summarise(obs, all, options, &res);
  s.status = TriadFitSummary::Status::kOk;
  s.message = "ok";
  return res;
}

}  // namespace thermocal::models
