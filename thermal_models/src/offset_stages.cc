/// \file offset_stages.cc
/// \brief FitOffset's first stages (offset_stages.h): the problem, observability, the superset
/// design and the unscorable candidates.
#include "offset_stages.h"

#include <fmt/core.h>

#include <cmath>
#include <functional>

#include "linear_design.h"
#include "offset_solve.h"

namespace thermocal::models::internal {
namespace {

/// An RBF needs a temperature span of this many minimum widths.
constexpr double kRbfSpanWidths = 4.0;

// Polynomial orders. Automatic selection scores every order up to max_poly_order that the design
// conditioning and the observation count allow (ScoreCandidates); cross-validation decides. An
// explicit order is fitted as asked (warnings, when the data hardly support it, are added after
// the fit).
void PolynomialOrders(const FitProblem& p, Observability* obs) {
  const OffsetFitOptions& o = p.options;
  if (!o.terms.poly_order) {
    for (int n = 1; n <= o.max_poly_order; ++n) obs->polys.push_back(n);
    return;
  }
  const int n = *o.terms.poly_order;
  obs->polys.push_back(n);
  if (n > 0 && p.span_c < o.min_span_c_per_order * n)
    obs->explicit_notes.push_back(
        fmt::format("the temperature span {:.2f} degC is small for polynomial order {} (the "
                    "rule of thumb is {:.2f} degC per order: {:.2f} degC)",
                    p.span_c, n, o.min_span_c_per_order, o.min_span_c_per_order * n));
}

// The independent variation of dT/dt and of time at every polynomial order.
void IndependentVariation(const FitProblem& p, Observability* obs) {
  const FitData& d = p.data;
  const int max_n = obs->max_poly();
  const Eigen::MatrixXd xp =
      internal::LinearDesign(d, OffsetModel(OffsetTerms{max_n, -1, 0, false}, p.scale, p.t0));
  obs->dtdt_rms_c_per_min.assign(static_cast<std::size_t>(max_n) + 1, 0.0);
  obs->drift_fraction.assign(static_cast<std::size_t>(max_n) + 1, 0.0);
  Eigen::VectorXd rate(static_cast<Eigen::Index>(d.size()));
  Eigen::VectorXd t(static_cast<Eigen::Index>(d.size()));
  for (std::size_t i = 0; i < d.size(); ++i) {
    rate[static_cast<Eigen::Index>(i)] = 60.0 * d.dtdt_c_per_s[i];
    t[static_cast<Eigen::Index>(i)] = d.time_s[i] - p.t0;
  }
  const double sd = internal::WeightedStd(t, p.w);
  for (int n : obs->polys) {
    const Eigen::MatrixXd xn = xp.leftCols(n + 1);
    obs->dtdt_rms_c_per_min[static_cast<std::size_t>(n)] = internal::IndependentRms(xn, rate, p.w);
    obs->drift_fraction[static_cast<std::size_t>(n)] =
        sd > 0 ? internal::IndependentRms(xn, t, p.w) / sd : 0.0;
  }
}

// The orders for which a term is not observable, as an exclusion.
void NoteLeftOut(const Observability& obs, Exclusion::Term term, const char* name,
                 const std::function<bool(int)>& ok, const std::function<std::string(int)>& msg,
                 std::vector<Exclusion>* excluded) {
  std::vector<int> bad;
  for (int n : obs.polys)
    if (!ok(n)) bad.push_back(n);
  if (bad.empty()) return;
  if (bad.size() == obs.polys.size()) {
    excluded->push_back({term, Exclusion::Reason::kNotObservable,
                         fmt::format("{} term left out: {}", name, msg(obs.polys.front()))});
    return;
  }
  excluded->push_back({term, Exclusion::Reason::kNotObservableAtSomeOrders,
                       fmt::format("{} term not scored with polynomial orders {}..{}: {}", name,
                                   bad.front(), bad.back(), msg(bad.front()))});
}

// dT/dt orders and drift: fixed, or off plus what is observable with some polynomial order.
void DtdtAndDrift(const FitProblem& p, Observability* obs) {
  const OffsetFitOptions& o = p.options;
  bool any_dtdt = false, any_drift = false;
  for (int n : obs->polys) {
    any_dtdt = any_dtdt || obs->DtdtOk(n, o);
    any_drift = any_drift || obs->DriftOk(n, o);
  }
  auto dtdt_ok = [&](int n) { return obs->DtdtOk(n, o); };
  auto drift_ok = [&](int n) { return obs->DriftOk(n, o); };
  auto dtdt_msg = [&](int n) { return obs->DtdtMessage(n, o); };
  auto drift_msg = [&](int n) { return obs->DriftMessage(n, o); };
  if (o.terms.dtdt_order) {
    obs->dtdts.push_back(*o.terms.dtdt_order);
  } else {
    obs->dtdts.push_back(-1);
    if (any_dtdt)
      for (int j = 0; j <= o.max_dtdt_order; ++j) obs->dtdts.push_back(j);
    if (o.max_dtdt_order >= 0)
      NoteLeftOut(*obs, Exclusion::Term::kDtdt, "dT/dt", dtdt_ok, dtdt_msg, &obs->excluded);
  }
  if (o.terms.drift) {
    obs->drifts.push_back(*o.terms.drift);
  } else {
    obs->drifts.push_back(false);
    if (any_drift) obs->drifts.push_back(true);
    NoteLeftOut(*obs, Exclusion::Term::kDrift, "drift", drift_ok, drift_msg, &obs->excluded);
  }
}

// RBF counts: an RBF needs a span of kRbfSpanWidths minimum widths.
void RbfCounts(const FitProblem& p, Observability* obs) {
  const OffsetFitOptions& o = p.options;
  const double need_c = kRbfSpanWidths * o.rbf_min_width_c;
  const bool span_ok = p.span_c >= need_c;
  if (o.terms.rbf_count) {
    if (*o.terms.rbf_count > 0 && !span_ok)
      obs->explicit_notes.push_back(
          fmt::format("the temperature span {:.2f} degC is small for RBF terms of width >= {:.2f} "
                      "degC (4 widths: {:.2f} degC)",
                      p.span_c, o.rbf_min_width_c, need_c));
    obs->rbfs.push_back(*o.terms.rbf_count);
    return;
  }
  obs->rbfs.push_back(0);
  if (span_ok)
    for (int r = 1; r <= o.max_rbf_count; ++r) obs->rbfs.push_back(r);
  else if (o.max_rbf_count > 0)
    obs->excluded.push_back(
        {Exclusion::Term::kRbf, Exclusion::Reason::kSpanTooSmall,
         fmt::format("RBF term left out: temperature span {:.2f} degC < {:.2f} degC", p.span_c,
                     need_c)});
}

}  // namespace

FitProblem Prepare(const FitData& data, const OffsetFitOptions& options) {
  FitProblem p{data, options, internal::ScaleOf(data), 0.0, 0.0, {}, {}};
  if (!p.scale.IsValid())
    throw FitError(FitErrorKind::kSpanTooSmall, "the temperature does not change during the run");
  p.span_c = p.scale.t_max_c - p.scale.t_min_c;
  p.t0 = internal::TimeOrigin(data);
  const std::vector<double> wv = FitWeights(data, options);
  p.w = Eigen::Map<const Eigen::VectorXd>(wv.data(), static_cast<Eigen::Index>(wv.size()));
  p.y =
      Eigen::Map<const Eigen::VectorXd>(data.value.data(), static_cast<Eigen::Index>(data.size()));
  return p;
}

Observability CheckObservability(const FitProblem& p) {
  Observability obs;
  PolynomialOrders(p, &obs);
  IndependentVariation(p, &obs);
  DtdtAndDrift(p, &obs);
  RbfCounts(p, &obs);
  return obs;
}

Columns CandidateColumns(const FitProblem& p, Observability* obs) {
  Columns c;
  const int max_n = obs->max_poly(), max_j = obs->max_dtdt(), max_r = obs->max_rbf();
  // RBF centres/widths: greedy sequence on a base model.
  if (max_r > 0) {
    OffsetTerms base;
    base.poly_order = std::min(3, max_n);
    base.dtdt_order = std::min(1, max_j);
    base.drift = false;
    std::string note;
    c.rbf_models =
        internal::RbfSequence(p.data, p.y, p.w, base, max_r, p.scale, p.t0, p.options, &note);
    if (!note.empty())
      obs->excluded.push_back({Exclusion::Term::kRbf, Exclusion::Reason::kSearchStopped, note});
  }
  const bool drift = obs->drifts.size() > 1 || obs->drifts[0];
  const OffsetModel linear(OffsetTerms{max_n, max_j, 0, drift}, p.scale, p.t0);
  const Eigen::MatrixXd x_linear = internal::LinearDesign(p.data, linear);  // poly | dtdt | drift
  c.dtdt_begin = max_n + 1;
  if (drift) c.drift_col = static_cast<int>(x_linear.cols()) - 1;
  std::vector<Eigen::MatrixXd> x_rbf;
  c.rbf_begin.assign(c.rbf_models.size() + 1, -1);
  Eigen::Index cols = x_linear.cols();
  for (std::size_t r = 0; r < c.rbf_models.size(); ++r) {
    const OffsetModel& m = c.rbf_models[r];
    std::vector<int> weights;
    for (int i = 0; i < m.terms().rbf_count; ++i) weights.push_back(m.layout().RbfWeight(i));
    c.rbf_begin[r + 1] = static_cast<int>(cols);
    x_rbf.push_back(internal::GradientColumns(p.data, m, weights));
    cols += x_rbf.back().cols();
  }
  c.x.resize(x_linear.rows(), cols);
  c.x.leftCols(x_linear.cols()) = x_linear;
  for (std::size_t r = 0; r < x_rbf.size(); ++r)
    c.x.middleCols(c.rbf_begin[r + 1], x_rbf[r].cols()) = x_rbf[r];
  return c;
}

// Why a candidate cannot be scored before its Gram matrix is looked at; empty when it can.
std::string Unscorable(const FitProblem& p, const Observability& obs, const Columns& c,
                       const OffsetTerms& t) {
  const OffsetFitOptions& o = p.options;
  if (t.rbf_count > static_cast<int>(c.rbf_models.size())) return "RBF search failed";
  if (t.has_dtdt() && !o.terms.dtdt_order && !obs.DtdtOk(t.poly_order, o))
    return fmt::format("dT/dt not observable with polynomial order {}", t.poly_order);
  if (t.drift && !o.terms.drift && !obs.DriftOk(t.poly_order, o))
    return fmt::format("drift not observable with polynomial order {}", t.poly_order);
  const std::size_t need =
      o.min_points_per_parameter * static_cast<std::size_t>(t.num_parameters());
  if (p.data.size() < need)
    return fmt::format("too few observations ({} < {})", p.data.size(), need);
  return {};
}

}  // namespace thermocal::models::internal
