#include "thermal_models/triad_fit.h"

#include <fmt/core.h>

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "thermal_models/model_selection.h"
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
  if (!(one_se_factor > 0.0))
    return fail(fmt::format("one_se_factor = {} must be > 0", one_se_factor));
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

/// Folds: one per spanning soak, the training indices (all other observations) and held-out.
struct Fold {
  std::vector<std::size_t> train, test;
};

std::vector<Fold> SoakFolds(std::size_t n, const std::vector<TriadSoak>& soaks) {
  std::vector<Fold> folds;
  for (const TriadSoak& s : soaks) {
    if (!s.spans) continue;
    Fold f;
    f.test = s.observations;
    std::vector<char> held(n, 0);
    for (const std::size_t i : s.observations) held[i] = 1;
    for (std::size_t i = 0; i < n; ++i)
      if (!held[i]) f.train.push_back(i);
    folds.push_back(std::move(f));
  }
  return folds;
}

/// Scores `layout` on the folds, each fold's fit started from starts[f] (re-laid out); the fitted
/// fold models go to *fitted.
TriadCandidate ScoreLayout(std::span<const TriadObservation> obs, const std::vector<Fold>& folds,
                           const TriadLayout& layout, const std::vector<TriadModel>& starts,
                           const TriadFitOptions& o, std::vector<TriadModel>* fitted) {
  TriadCandidate c;
  c.layout = layout;
  double sum = 0.0;
  std::size_t held = 0;
  fitted->clear();
  for (std::size_t f = 0; f < folds.size(); ++f) {
    const TriadModel m = SolveTriad(obs, folds[f].train, starts[f].WithLayout(layout), o).model;
    c.fold_sse.push_back(RobustChi2(obs, folds[f].test, m, o));
    sum += c.fold_sse.back();
    held += folds[f].test.size();
    fitted->push_back(m);
  }
  c.cv_score = std::sqrt(sum / static_cast<double>(std::max<std::size_t>(held, 1)));
  return c;
}

/// Greedy forward selection of the orders (triad_fit.h, "Orders").
TriadLayout SelectLayout(std::span<const TriadObservation> obs, const std::vector<TriadSoak>& soaks,
                         const TemperatureScale& scale, const TriadFitOptions& o,
                         TriadFitSummary* summary) {
  const std::vector<Fold> folds = SoakFolds(obs.size(), soaks);
  const int cap = std::min(o.max_order, static_cast<int>(folds.size()) - 2);
  TriadLayout current = TriadLayout::Uniform(0);
  std::vector<TriadModel> models(folds.size(), TriadModel::Identity(scale, current)), trial;
  TriadCandidate best_now = ScoreLayout(obs, folds, current, models, o, &trial);
  models = trial;
  summary->candidates.push_back(best_now);
  std::size_t chosen = 0;
  while (true) {
    std::optional<TriadCandidate> best;
    std::vector<TriadModel> best_models;
    for (int p = 0; p < kNumTriadParameters; ++p) {
      if (current.order[static_cast<std::size_t>(p)] >= cap) continue;
      TriadLayout l = current;
      ++l.order[static_cast<std::size_t>(p)];
      TriadCandidate c = ScoreLayout(obs, folds, l, models, o, &trial);
      summary->candidates.push_back(c);
      if (!best || c.cv_score < best->cv_score) {
        best = c;
        best_models = trial;
      }
    }
    double mean = 0.0, se = 0.0;
    if (!best || !(best->cv_score < best_now.cv_score) ||
        !PairedFoldLogRatio(best->fold_sse, best_now.fold_sse, &mean, &se) ||
        !(mean < -o.one_se_factor * se))
      break;
    current = best->layout;
    best_now = *best;
    models = best_models;
    for (std::size_t i = 0; i < summary->candidates.size(); ++i)
      if (summary->candidates[i].layout.order == current.order) chosen = i;
  }
  summary->candidates[chosen].chosen = true;
  summary->notes.push_back(fmt::format(
      "orders chosen by leave-one-soak-out cross-validation over {} spanning soaks (orders up to "
      "{}): {}",
      folds.size(), cap, current.ToString()));
  return current;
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
  const double chi2 = RobustChi2(obs, s->observations, m, o);
  const double factor = n > kNumTriadParameters ? chi2 / (n - kNumTriadParameters) : 1.0;
  for (int p = 0; p < kNumTriadParameters; ++p) {
    s->estimate[static_cast<std::size_t>(p)] = m.coefficients[static_cast<std::size_t>(p)];
    s->sigma[static_cast<std::size_t>(p)] = has_cov ? std::sqrt(std::max(0.0, cov(p, p) * factor))
                                                    : std::numeric_limits<double>::quiet_NaN();
  }
  s->estimated = true;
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

  TriadLayout layout;
  if (options.layout) {
    layout = *options.layout;
    s.notes.push_back("orders fixed: " + layout.ToString());
  } else if (s.spanning_soaks == 2) {
    layout = TriadLayout::Uniform(1);
    s.notes.push_back(
        "two spanning soaks: nothing to hold out, every order 1 (the line two temperatures "
        "determine)");
  } else {
    layout = SelectLayout(obs, s.soaks, scale, options, &s);
  }
  for (int p = 0; p < kNumTriadParameters; ++p)
    if (layout.order[static_cast<std::size_t>(p)] > s.spanning_soaks - 1)
      throw FitError(
          FitErrorKind::kNotObservable,
          fmt::format("order {} of {} needs {} spanning soak temperatures, the run has {}",
                      layout.order[static_cast<std::size_t>(p)],
                      ToString(static_cast<TriadParameter>(p)),
                      layout.order[static_cast<std::size_t>(p)] + 1, s.spanning_soaks));

  std::vector<std::size_t> all(obs.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  const internal::TriadSolve solve =
      SolveTriad(obs, all, TriadModel::Identity(scale, layout), options);
  res.model = solve.model;
  s.ceres_iterations = solve.iterations;
  s.ceres_termination = solve.termination;
  if (!internal::TriadCovariance(obs, all, res.model, options, &res.covariance, &s.condition_number,
                                 &why))
    throw FitError(FitErrorKind::kNotObservable, why + " (" + layout.ToString() + ")");
  if (!(s.condition_number <= options.max_condition_number))
    throw FitError(
        FitErrorKind::kIllConditioned,
        fmt::format("the triad fit's condition number {:.3g} exceeds {:.3g} ({})",
                    s.condition_number, options.max_condition_number, layout.ToString()));
  for (const TriadSoak& soak : s.soaks)
    for (int i = 0; i < 3; ++i)
      if (!(res.model.K(soak.temp_c)(i, i) > 0.0))
        throw FitError(FitErrorKind::kSolverFailed,
                       fmt::format("the fitted scale factor of axis {} is not positive at {:.1f} "
                                   "degC",
                                   "xyz"[i], soak.temp_c));

  // Residuals, variance factor, scaled covariance.
  double sq = 0.0;
  std::size_t outliers = 0;
  for (const std::size_t i : all) {
    const double r = res.model.NormResidual(res.model.coefficients.data(), obs[i].temp_c,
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
  s.dof = n - static_cast<double>(layout.Size());
  s.variance_factor = s.dof > 0 ? RobustChi2(obs, all, res.model, options) / s.dof : 1.0;
  res.covariance *= s.variance_factor;

  for (TriadSoak& soak : s.soaks)
    if (soak.spans) EstimateSoak(obs, options, &soak);
  s.status = TriadFitSummary::Status::kOk;
  s.message = "ok";
  return res;
}

}  // namespace thermocal::models
