/// \file offset_fit.cc
/// \brief FitOffset as a list of named stages (offset_fit.h): CheckObservability ->
/// CandidateColumns -> ScoreCandidates -> ChooseCandidate -> FitChosen, and FitOffsetTerms.
/// Stages 1 and 2 (the problem, observability, the superset design) are in offset_stages.cc, which
/// the structure lag's multi-channel scores (linear_scores.cc) share.
/// The concepts the stages use live in their own files: fit_data.cc, reduction.cc, motion.cc,
/// linear_design.cc (design from the model's gradient, WLS, weights), offset_solve.cc (Ceres,
/// RBF sequence, FitFixed), covariance.cc, model_selection.cc (CV Gram scores and the choice
/// rule), fit_summary.cc (metrics and warnings).
#include "thermal_models/offset_fit.h"

#include <fmt/core.h>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "covariance.h"
#include "fit_summary.h"
#include "linear_design.h"
#include "offset_solve.h"
#include "offset_stages.h"
#include "selection.h"
#include "thermal_models/require.h"

namespace thermocal::models {

// ----- enums and options ---------------------------------------------------------------------

std::string_view ToString(RobustLoss l) {
  switch (l) {
    case RobustLoss::kNone:
      return "none";
    case RobustLoss::kHuber:
      return "huber";
    case RobustLoss::kCauchy:
      return "cauchy";
  }
  return "none";
}
std::string_view ToString(Weighting w) { return w == Weighting::kTime ? "time" : "temperature"; }
std::optional<RobustLoss> RobustLossFromString(std::string_view s) {
  for (RobustLoss l : {RobustLoss::kNone, RobustLoss::kHuber, RobustLoss::kCauchy})
    if (ToString(l) == s) return l;
  return std::nullopt;
}
std::optional<Weighting> WeightingFromString(std::string_view s) {
  for (Weighting w : {Weighting::kTemperature, Weighting::kTime})
    if (ToString(w) == s) return w;
  return std::nullopt;
}
std::string_view ToString(FitErrorKind k) {
  switch (k) {
    case FitErrorKind::kBadInput:
      return "bad input";
    case FitErrorKind::kSpanTooSmall:
      return "temperature span too small";
    case FitErrorKind::kNotObservable:
      return "not observable";
    case FitErrorKind::kIllConditioned:
      return "ill-conditioned";
    case FitErrorKind::kSolverFailed:
      return "solver failed";
  }
  return "error";
}

bool OffsetFitOptions::IsValid(std::string* why) const {
  const int poly = terms.poly_order.value_or(0), dtdt = terms.dtdt_order.value_or(-1),
            rbf = terms.rbf_count.value_or(0);
  const std::string poly_range = fmt::format("in 0..{}", kMaxPolyOrder),
                    dtdt_range = fmt::format("-1 (off) or 0..{}", kMaxDtdtOrder),
                    rbf_range = fmt::format("in 0..{}", kMaxRbfCount);
  return Require(why, "terms.poly_order", poly, poly >= 0 && poly <= kMaxPolyOrder, poly_range) &&
         Require(why, "terms.dtdt_order", dtdt, dtdt >= -1 && dtdt <= kMaxDtdtOrder, dtdt_range) &&
         Require(why, "terms.rbf_count", rbf, rbf >= 0 && rbf <= kMaxRbfCount, rbf_range) &&
         Require(why, "max_poly_order", max_poly_order,
                 max_poly_order >= 1 && max_poly_order <= kMaxPolyOrder,
                 fmt::format("in 1..{}", kMaxPolyOrder)) &&
         Require(why, "max_dtdt_order", max_dtdt_order,
                 max_dtdt_order >= -1 && max_dtdt_order <= kMaxDtdtOrder, dtdt_range) &&
         Require(why, "max_rbf_count", max_rbf_count,
                 max_rbf_count >= 0 && max_rbf_count <= kMaxRbfCount, rbf_range) &&
         Require(why, "loss_scale", loss_scale, loss_scale > 0, "> 0") &&
         Require(why, "weight_bin_c", weight_bin_c,  // bins become an integer index
                 weight_bin_c >= 1e-3 && weight_bin_c <= 1e3, "in [0.001, 1000]") &&
         Require(why, "min_span_c_per_order", min_span_c_per_order, min_span_c_per_order >= 0,
                 ">= 0") &&
         Require(why, "min_dtdt_variation_c_per_min", min_dtdt_variation_c_per_min,
                 min_dtdt_variation_c_per_min >= 0, ">= 0") &&
         Require(why, "min_drift_independence", min_drift_independence,
                 min_drift_independence >= 0 && min_drift_independence < 1, "in [0, 1)") &&
         Require(why, "max_condition_number", max_condition_number, max_condition_number > 1,
                 "> 1") &&
         Require(why, "singular_condition_number", singular_condition_number,
                 singular_condition_number > 1, "> 1") &&
         Require(why, "min_points_per_parameter", min_points_per_parameter,
                 min_points_per_parameter >= 1, ">= 1") &&
         Require(why, "cv_folds", cv_folds, cv_folds >= 2, ">= 2") &&
         Require(why, "selection_tolerance", selection_tolerance, selection_tolerance >= 0,
                 ">= 0") &&
         Require(why, "one_se_factor", one_se_factor, one_se_factor >= 0, ">= 0") &&
         Require(why, "rbf_min_cv_gain", rbf_min_cv_gain,
                 rbf_min_cv_gain >= 0 && rbf_min_cv_gain < 1, "in [0, 1)") &&
         Require(why, "rbf_significance_se", rbf_significance_se, rbf_significance_se > 0, "> 0") &&
         Require(why, "rbf_min_width_c", rbf_min_width_c, rbf_min_width_c > 0, "> 0") &&
         Require(why, "rbf_weight_ridge", rbf_weight_ridge, rbf_weight_ridge >= 0, ">= 0") &&
         Require(why, "max_iterations", max_iterations, max_iterations >= 1, ">= 1");
}

std::string OffsetFitSummary::BriefReport() const {
  std::string s =
      fmt::format("{}: {}, sigma {:.4g} -> {:.4g} (noise {:.4g}), residual RMS {:.4g}, cond {:.3g}",
                  IsUsable() ? "ok" : "failed", terms.Label(), sigma_before, sigma_after,
                  noise_sigma, residual_rms, condition_number);
  if (used_ceres)
    s += fmt::format(", Ceres {} in {} iterations", ceres_termination, ceres_iterations);
  return s;
}

// ----- the stages -------------------------------------------------------------------------------

namespace {

using internal::Columns;
using internal::FinalFit;
using internal::FitProblem;
using internal::Observability;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// What cannot be computed at all: as many parameters as observations leave no degree of freedom
// for the noise (the covariance would be 0 / 0).
void RequireMoreObservationsThanParameters(const FitData& d, const OffsetTerms& terms) {
  const std::size_t p = static_cast<std::size_t>(terms.num_parameters());
  if (d.size() <= p)
    throw FitError(FitErrorKind::kBadInput,
                   fmt::format("{} observations are too few for {}: its {} parameters need at "
                               "least {} (one more than the parameters, for the noise estimate)",
                               d.size(), terms.Label(), p, p + 1));
}

void Finish(const FitData& d, FinalFit* f) {
  const Eigen::VectorXd r = internal::Residuals(d, f->model);
  f->model.set_covariance(internal::SandwichCovariance(d, f->model, f->effective_weight, r));
}

// ----- stage 3: cross-validation scores

std::vector<SelectionCandidate> ScoreCandidates(const FitProblem& p, const Observability& obs,
                                                const Columns& c) {
  // Remove the full-data fit on P0, P1 (in every candidate: scores unchanged) against
  // cancellation.
  const internal::WlsSolution s0 = internal::SolveWls(c.x.leftCols(2), p.y, p.w);
  const Eigen::VectorXd yc = p.y - c.x.leftCols(2) * s0.beta;
  int folds = 0;
  const std::vector<int> fold = internal::AssignFolds(p.data, p.options.cv_folds, &folds);
  if (folds < 2)
    throw FitError(FitErrorKind::kBadInput,
                   "automatic model selection needs at least 2 cross-validation blocks; the run is "
                   "too short (fix the terms with --order/--dtdt-order/--rbf/--drift)");
  const internal::FoldGrams grams = internal::BuildGrams(c.x, yc, p.w, fold, folds);
  std::vector<SelectionCandidate> cands;
  for (int n : obs.polys)
    for (int j : obs.dtdts)
      for (bool dr : obs.drifts)
        for (int r : obs.rbfs) {
          SelectionCandidate cand;
          cand.terms = OffsetTerms{n, j, r, dr};
          cand.cv_rms = kNaN;
          cand.note = internal::Unscorable(p, obs, c, cand.terms);
          if (cand.note.empty()) {
            const std::vector<int> idx = c.Indices(cand.terms);
            const double cond = internal::GramCondition(internal::Sub(grams.g_all, idx));
            if (cond <= p.options.max_condition_number)
              cand.cv_rms = internal::CvScore(grams, idx, &cand.fold_sse);
            else
              cand.note = fmt::format("ill-conditioned (condition number {:.3g} > {:.3g})", cond,
                                      p.options.max_condition_number);
          }
          cands.push_back(std::move(cand));
        }
  return cands;
}

// ----- stage 5: the final fit

// The terms the user fixed: fitted as asked. Refused only when they cannot be computed: fewer
// observations than parameters + 1, or a design whose condition number exceeds
// singular_condition_number (kNotObservable with the observability notes when a term failed its
// check, else kIllConditioned).
OffsetFitResult FitExplicit(const FitProblem& p, const OffsetTerms& t, Observability* obs,
                            std::vector<SelectionCandidate> candidates) {
  obs->NoteFixedTerms(t.poly_order, p.options);
  RequireMoreObservationsThanParameters(p.data, t);
  FinalFit f;
  try {
    f = internal::FitFixed(p.data, p.y, p.w, t, nullptr, p.scale, p.t0, p.options,
                           p.options.singular_condition_number);
  } catch (const FitError& e) {
    if (e.kind() != FitErrorKind::kIllConditioned || obs->explicit_notes.empty()) throw;
    std::string all;
    for (const std::string& n : obs->explicit_notes) all += (all.empty() ? "" : "; ") + n;
    throw FitError(FitErrorKind::kNotObservable, fmt::format("{} ({})", all, e.what()));
  }
  Finish(p.data, &f);
  OffsetFitResult r{f.model, internal::Summarise(p.data, f)};
  r.summary.warnings = internal::ExplicitWarnings(p.data, r, p.options, obs->explicit_notes);
  r.summary.candidates = std::move(candidates);
  r.summary.excluded = std::move(obs->excluded);
  return r;
}

// No candidate could be scored. With an order the user fixed, it is fitted as asked with the
// optional terms off (too few observations per parameter for any of them, say); else a refusal.
OffsetFitResult FitUnscored(const FitProblem& p, std::vector<SelectionCandidate> candidates,
                            Observability* obs) {
  const TermChoice& fixed = p.options.terms;
  if (!fixed.poly_order)
    throw FitError(FitErrorKind::kIllConditioned,
                   "no candidate model could be scored: " +
                       (candidates.empty() ? std::string("none") : candidates.front().note));
  const OffsetTerms t{*fixed.poly_order, fixed.dtdt_order.value_or(-1), fixed.rbf_count.value_or(0),
                      fixed.drift.value_or(false)};
  return FitExplicit(p, t, obs, std::move(candidates));
}

// Why the chosen model has no RBF although RBF candidates were scored.
void NoteRbfNotSelected(const FitProblem& p, const Observability& obs,
                        const internal::Choice& choice, const OffsetTerms& chosen,
                        std::vector<Exclusion>* excluded) {
  if (!choice.have_best_without_rbf || obs.rbf_forced() || chosen.rbf_count != 0 ||
      obs.max_rbf() == 0)
    return;
  excluded->push_back(
      {Exclusion::Term::kRbf, Exclusion::Reason::kNotSelected,
       choice.rbf_eligible
           ? std::string("RBF term not selected: a model without it is as good (paired test)")
           : fmt::format("RBF term not selected: it did not lower the cross-validation "
                         "score by {:.0f} % or by {:.0f} paired standard errors",
                         100.0 * p.options.rbf_min_cv_gain, p.options.rbf_significance_se)});
}

// The chosen terms, fitted on all the data (RBF centres/widths from the greedy sequence).
OffsetFitResult FitChosen(const FitProblem& p, const OffsetTerms& terms, const Columns& c,
                          std::vector<SelectionCandidate> candidates, Observability* obs) {
  const OffsetModel* init = nullptr;
  OffsetModel init_model;
  if (terms.has_rbf()) {
    const OffsetModel& src = c.rbf_models[terms.rbf_count - 1];
    init_model = OffsetModel(terms, p.scale, p.t0);
    std::vector<double> q = init_model.parameters();
    for (int i = 0; i < terms.rbf_count; ++i) {
      q[init_model.layout().RbfCentre(i)] = src.parameter(src.layout().RbfCentre(i));
      q[init_model.layout().RbfWidth(i)] = src.parameter(src.layout().RbfWidth(i));
    }
    init_model.set_parameters(q);
    init = &init_model;
  }
  FinalFit f = internal::FitFixed(p.data, p.y, p.w, terms, init, p.scale, p.t0, p.options,
                                  p.options.max_condition_number);
  Finish(p.data, &f);
  OffsetFitResult r{f.model, internal::Summarise(p.data, f)};
  obs->NoteFixedTerms(terms.poly_order, p.options);
  r.summary.warnings =
      internal::ExplicitWarnings(p.data, r, p.options, std::move(obs->explicit_notes));
  r.summary.candidates = std::move(candidates);
  r.summary.excluded = std::move(obs->excluded);
  return r;
}

}  // namespace

// ----- entry points -----------------------------------------------------------------------------

OffsetFitResult FitOffsetTerms(const FitData& data, const OffsetTerms& terms,
                               const OffsetFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("OffsetFitOptions: " + why);
  if (!terms.IsValid(&why)) throw std::invalid_argument("OffsetTerms: " + why);
  data.Check();
  RequireMoreObservationsThanParameters(data, terms);
  const FitProblem p = internal::Prepare(data, options);
  FinalFit f = internal::FitFixed(data, p.y, p.w, terms, nullptr, p.scale, p.t0, options,
                                  options.singular_condition_number);
  Finish(data, &f);
  return OffsetFitResult{f.model, internal::Summarise(data, f)};
}

OffsetFitResult FitOffset(const FitData& data, const OffsetFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("OffsetFitOptions: " + why);
  data.Check();
  if (data.size() < 4)
    throw FitError(
        FitErrorKind::kBadInput,
        fmt::format("{} observations are too few to fit a temperature model", data.size()));
  const FitProblem problem = internal::Prepare(data, options);

  // 1. Which terms can be scored at which polynomial order (and which the user fixed).
  Observability obs = internal::CheckObservability(problem);
  const TermChoice& fixed = options.terms;
  if (!fixed.IsAutomatic())
    return FitExplicit(
        problem, OffsetTerms{*fixed.poly_order, *fixed.dtdt_order, *fixed.rbf_count, *fixed.drift},
        &obs, {});

  // 2. One design with every candidate's columns (RBF centres/widths by a greedy sequence).
  const Columns columns = internal::CandidateColumns(problem, &obs);

  // 3. Cross-validation scores of every candidate that can be scored.
  std::vector<SelectionCandidate> candidates = ScoreCandidates(problem, obs, columns);

  // 4. The simplest candidate as good as the best.
  const internal::Choice choice = internal::ChooseCandidate(&candidates, options, obs.rbf_forced());
  if (choice.chosen < 0) return FitUnscored(problem, std::move(candidates), &obs);
  const OffsetTerms terms = candidates[static_cast<std::size_t>(choice.chosen)].terms;
  NoteRbfNotSelected(problem, obs, choice, terms, &obs.excluded);

  // 5. The chosen terms on all the data, with the covariance, the summary and the warnings.
  return FitChosen(problem, terms, columns, std::move(candidates), &obs);
}

}  // namespace thermocal::models
