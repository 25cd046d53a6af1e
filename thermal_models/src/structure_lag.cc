#include "thermal_models/structure_lag.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "linear_scores.h"
#include "thermal_models/parallel.h"

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool Fail(std::string* why, std::string msg) {
  if (why) *why = std::move(msg);
  return false;
}

// The best-scoring linear candidate of a selection on `d`: its CV score and per-fold SSE.
struct Score {
  double cv_rms = kNaN;
  std::vector<double> fold_sse;
  std::string terms;
};

// `search`: the options of the tau search, without the dT/dt term unless the user fixed it. A lag
// is to first order a dT/dt coefficient (b(T - tau Tdot) ~ b(T) - tau b'(T) Tdot), so with the
// term free the score is nearly flat in tau and the lag poorly located; without it the lag
// explains what it can and the decision (with every term free) tells whether it helps.
OffsetFitOptions ScoreOptions(const OffsetFitOptions& fit, bool search) {
  OffsetFitOptions o = fit;
  if (search && !o.terms.dtdt_order) o.terms.dtdt_order = 0;
  o.max_rbf_count = 0;  // the search is over linear candidates; RBFs in the final fit only
  if (o.terms.rbf_count && *o.terms.rbf_count > 0) o.terms.rbf_count.reset();
  return o;
}

// The best-scoring candidate of a selection (none: NaN).
Score BestOf(const std::vector<SelectionCandidate>& candidates) {
  Score s;
  for (const auto& c : candidates)
    if (std::isfinite(c.cv_rms) && !(c.cv_rms >= s.cv_rms)) {
      s.cv_rms = c.cv_rms;
      s.fold_sse = c.fold_sse;
      s.terms = c.terms.Label();
    }
  return s;
}

// The score of one channel by its own FitOffset (a refusal: NaN).
Score ScoreOf(const FitData& d, const OffsetFitOptions& o) {
  try {
    return BestOf(FitOffset(d, o).summary.candidates);
  } catch (const FitError&) {
    return Score{};  // not scorable at this tau: NaN
  }
}

// The non-empty observation ranges [lo, hi) of the records starting at `records` (0 implied).
std::vector<std::pair<std::size_t, std::size_t>> RecordRanges(
    const std::vector<std::size_t>& records, std::size_t n) {
  std::vector<std::size_t> b = records;
  if (b.empty() || b.front() != 0) b.insert(b.begin(), 0);
  b.push_back(n);
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t r = 0; r + 1 < b.size(); ++r) {
    const std::size_t lo = b[r], hi = std::min(b[r + 1], n);
    if (hi > lo) out.emplace_back(lo, hi);
  }
  return out;
}

}  // namespace

StructureLagFilter::StructureLagFilter(double tau_s, double initial_rate_c_per_s)
    : tau_s_(tau_s), initial_rate_(initial_rate_c_per_s) {
  if (!(tau_s > 0) || !std::isfinite(tau_s))
    throw std::invalid_argument(fmt::format("StructureLagResponse: tau_s = {} must be > 0", tau_s));
  if (!std::isfinite(initial_rate_c_per_s))
    throw std::invalid_argument("StructureLagResponse: the initial rate is not finite");
}

void StructureLagFilter::Run(std::span<const double> time_s, std::span<const double> temp_c,
                             std::span<double> structure_c,
                             std::span<double> structure_rate_c_per_s) {
  const std::size_t n = time_s.size();
  if (temp_c.size() != n || structure_c.size() != n || structure_rate_c_per_s.size() != n)
    throw std::invalid_argument("StructureLagResponse: arrays of different lengths");
  const double tau_s = tau_s_;
  for (std::size_t k = 0; k < n; ++k, ++row_) {
    if (row_ == 0) {
      ts_ = temp_c[0] - tau_s * initial_rate_;
    } else {
      const double dt = time_s[k] - last_time_;
      if (!(dt >= 0) || !std::isfinite(temp_c[k]))
        throw std::invalid_argument(
            fmt::format("StructureLagResponse: time decreases or value not finite at {}", row_));
      if (dt > 0) {
        if (dt != last_dt_) {  // regular sampling: one exp per record
          decay_ = std::exp(-dt / tau_s);
          last_dt_ = dt;
        }
        const double slope = (temp_c[k] - last_temp_) / dt;
        ts_ = temp_c[k] - tau_s * slope + (ts_ - last_temp_ + tau_s * slope) * decay_;
      }
    }
    last_time_ = time_s[k];
    last_temp_ = temp_c[k];
    structure_c[k] = ts_;
    structure_rate_c_per_s[k] = (temp_c[k] - ts_) / tau_s;
  }
}

void StructureLagResponse(std::span<const double> time_s, std::span<const double> temp_c,
                          double initial_rate_c_per_s, double tau_s, std::span<double> structure_c,
                          std::span<double> structure_rate_c_per_s) {
  const std::size_t n = time_s.size();
  if (temp_c.size() != n || structure_c.size() != n || structure_rate_c_per_s.size() != n)
    throw std::invalid_argument("StructureLagResponse: arrays of different lengths");
  StructureLagFilter f(tau_s, initial_rate_c_per_s);
  f.Run(time_s, temp_c, structure_c, structure_rate_c_per_s);
}

bool StructureLagOptions::IsValid(std::string* why) const {
  if (!(min_tau_s > 0) || !std::isfinite(min_tau_s))
    return Fail(why, fmt::format("min_tau_s = {} must be > 0", min_tau_s));
  if (!(max_tau_s > min_tau_s) || !std::isfinite(max_tau_s))
    return Fail(why, fmt::format("max_tau_s = {} must be > min_tau_s", max_tau_s));
  if (grid_points < 2) return Fail(why, fmt::format("grid_points = {} must be >= 2", grid_points));
  if (refine_iterations < 0)
    return Fail(why, fmt::format("refine_iterations = {} must be >= 0", refine_iterations));
  if (!(one_se_factor >= 0))
    return Fail(why, fmt::format("one_se_factor = {} must be >= 0", one_se_factor));
  if (!(min_cv_gain > 0 && min_cv_gain < 1))
    return Fail(why, fmt::format("min_cv_gain = {} must be in (0, 1)", min_cv_gain));
  return true;
}

FitData WithStructureLag(const FitData& data, const std::vector<std::size_t>& records,
                         double tau_s) {
  FitData out = data;
  if (tau_s == 0.0) return out;
  for (const auto& [lo, hi] : RecordRanges(records, data.size())) {
    const auto len = hi - lo;
    StructureLagResponse(std::span(data.time_s).subspan(lo, len),
                         std::span(data.temp_c).subspan(lo, len), data.dtdt_c_per_s[lo], tau_s,
                         std::span(out.temp_c).subspan(lo, len),
                         std::span(out.dtdt_c_per_s).subspan(lo, len));
  }
  return out;
}

namespace {

// Scores of every channel at one tau (the lagged temperature is the same for all channels: they
// share the reduction windows), on up to `threads` threads; search scores are recorded as trials.
class ChannelScorer {
 public:
  ChannelScorer(const std::vector<const FitData*>& channels,
                const std::vector<std::size_t>& records, const OffsetFitOptions& fit,
                unsigned threads, std::vector<StructureLagFit>* out)
      : channels_(channels), records_(records), fit_(fit), threads_(threads), out_(out) {}

  // The channels share their inputs (as ReduceRows gives them), so their value-free work is done
  // once (internal::ScoreLinearCandidates: the same scores as each channel's FitOffset);
  // channels that do not are scored one by one.
  std::vector<Score> ScoreAll(double tau, bool search) const {
    const std::size_t nc = channels_.size();
    const OffsetFitOptions o = ScoreOptions(fit_, search);
    std::vector<FitData> lagged;
    std::vector<const FitData*> data = channels_;
    if (tau != 0.0) {
      lagged.reserve(nc);
      for (std::size_t c = 0; c < nc; ++c) {
        lagged.push_back(WithStructureLag(*channels_[c], records_, tau));
        data[c] = &lagged.back();
      }
    }
    std::vector<Score> sc(nc);
    if (internal::CanScoreTogether(data, o)) {
      const auto cands = internal::ScoreLinearCandidates(data, o, std::max(1u, threads_));
      for (std::size_t c = 0; c < nc; ++c)
        if (cands[c]) sc[c] = BestOf(*cands[c]);
    } else {
      // a worker's exception reaches the caller
      ParallelFor(nc, std::max(1u, threads_), [&](std::size_t c) { sc[c] = ScoreOf(*data[c], o); });
    }
    if (search)
      for (std::size_t c = 0; c < nc; ++c)
        (*out_)[c].trials.push_back({tau, sc[c].cv_rms, sc[c].terms});
    return sc;
  }

 private:
  const std::vector<const FitData*>& channels_;
  const std::vector<std::size_t>& records_;
  const OffsetFitOptions& fit_;
  unsigned threads_;
  std::vector<StructureLagFit>* out_;
};

// The search objective: sum over the usable channels of ln(search score at tau / without a lag);
// every tau evaluated is kept in `taus`, in order.
struct TauObjective {
  const ChannelScorer& scorer;
  const std::vector<std::size_t>& usable;
  const std::vector<Score>& none_search;
  std::vector<double> taus;

  double operator()(double tau) {
    std::vector<Score> sc = scorer.ScoreAll(tau, true);
    double j = 0;
    for (std::size_t c : usable)
      j += std::isfinite(sc[c].cv_rms) && sc[c].cv_rms > 0
               ? std::log(sc[c].cv_rms / none_search[c].cv_rms)
               : std::numeric_limits<double>::infinity();
    taus.push_back(tau);
    return j;
  }
};

// The objective on a grid in ln tau over [min_tau_s, max_tau], then a golden-section search in
// ln tau between the best grid point's neighbours: the objective values in evaluation order (so
// index i belongs to objective->taus[i]).
std::vector<double> GridThenGoldenSection(TauObjective* objective, double max_tau,
                                          const StructureLagOptions& options) {
  const double l0 = std::log(options.min_tau_s), l1 = std::log(max_tau);
  const int g = options.grid_points;
  std::vector<double> grid_j;
  for (int i = 0; i < g; ++i)
    grid_j.push_back((*objective)(std::exp(l0 + (l1 - l0) * i / (g - 1))));
  const int bi = static_cast<int>(std::min_element(grid_j.begin(), grid_j.end()) - grid_j.begin());
  double a = l0 + (l1 - l0) * std::max(0, bi - 1) / (g - 1);
  double b = l0 + (l1 - l0) * std::min(g - 1, bi + 1) / (g - 1);
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
  double f1 = (*objective)(std::exp(x1)), f2 = (*objective)(std::exp(x2));
  std::vector<double> js = grid_j;
  js.push_back(f1);
  js.push_back(f2);
  for (int it = 0; it < options.refine_iterations; ++it) {
    if (f1 <= f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - phi * (b - a);
      f1 = (*objective)(std::exp(x1));
      js.push_back(f1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + phi * (b - a);
      f2 = (*objective)(std::exp(x2));
      js.push_back(f2);
    }
  }
  return js;
}

// Whether the lag is kept for the unit: the pooled paired fold test over the usable channels, or
// the geometric mean of their score ratios; `pooled` describes both for the reasons.
struct LagDecision {
  bool kept = false;
  std::string pooled;
};

LagDecision Decide(const std::vector<Score>& at, const std::vector<Score>& none,
                   const std::vector<std::size_t>& usable, const StructureLagOptions& options) {
  // Pooled paired test: the per-fold log ratios of every channel.
  std::vector<double> pooled_a, pooled_b;
  for (std::size_t c : usable) {
    pooled_a.insert(pooled_a.end(), at[c].fold_sse.begin(), at[c].fold_sse.end());
    pooled_b.insert(pooled_b.end(), none[c].fold_sse.begin(), none[c].fold_sse.end());
  }
  double mean = 0, se = 0;
  const bool paired = PairedFoldLogRatio(pooled_a, pooled_b, &mean, &se);
  // Geometric mean over the channels of the score ratio.
  double log_ratio = 0;
  for (std::size_t c : usable)
    log_ratio += std::isfinite(at[c].cv_rms) && at[c].cv_rms > 0
                     ? std::log(at[c].cv_rms / none[c].cv_rms)
                     : std::numeric_limits<double>::infinity();
  const double ratio = std::exp(log_ratio / static_cast<double>(usable.size()));
  LagDecision d;
  d.kept = (paired && mean < -options.one_se_factor * se) || ratio <= 1.0 - options.min_cv_gain;
  d.pooled =
      fmt::format("{} channel{}: score x {:.3f}, paired log ratio {:.3f} +- {:.3f}", usable.size(),
                  usable.size() == 1 ? "" : "s", ratio, paired ? mean : kNaN, paired ? se : kNaN);
  return d;
}

// Each channel's outcome: kept at `tau` when the unit keeps the lag and it does not raise this
// channel's score, with the reason either way.
void RecordDecision(double tau, const LagDecision& decision, const std::vector<Score>& at,
                    const std::vector<Score>& none, std::vector<StructureLagFit>* out) {
  for (std::size_t c = 0; c < out->size(); ++c) {
    StructureLagFit& o = (*out)[c];
    const double gain = std::isfinite(at[c].cv_rms) && std::isfinite(none[c].cv_rms)
                            ? 1.0 - at[c].cv_rms / none[c].cv_rms
                            : kNaN;
    if (!decision.kept) {
      o.reason = fmt::format(
          "structure lag left out: the best lag ({:.1f} s) is not clearly better ({}); this "
          "channel's score {:+.1f} %",
          tau, decision.pooled, -100.0 * gain);
    } else if (!(gain >= 0)) {
      o.reason = fmt::format(
          "structure lag left out for this channel: the unit's lag ({:.1f} s; {}) would raise its "
          "cross-validation score by {:.1f} %",
          tau, decision.pooled, -100.0 * gain);
    } else {
      o.kept = true;
      o.tau_s = tau;
      o.reason = fmt::format(
          "structure lag {:.1f} s kept ({}): cross-validation score {:.3g} -> {:.3g} ({:.1f} % "
          "lower)",
          tau, decision.pooled, none[c].cv_rms, at[c].cv_rms, 100.0 * gain);
    }
  }
}

// The longest record of `d`: it bounds the lag that can be told apart from a slow drift.
double LongestRecordS(const FitData& d, const std::vector<std::size_t>& records) {
  double longest = 0;
  for (const auto& [lo, hi] : RecordRanges(records, d.size()))
    longest = std::max(longest, d.time_s[hi - 1] - d.time_s[lo]);
  return longest;
}

}  // namespace

// Baseline scores without a lag -> tau search (grid, golden section) -> the decision with every
// term free -> each channel's outcome. Any refusal leaves the lag out of every channel, with why.
std::vector<StructureLagFit> FitStructureLag(const std::vector<const FitData*>& channels,
                                             const std::vector<std::size_t>& records,
                                             const OffsetFitOptions& fit,
                                             const StructureLagOptions& options, unsigned threads) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("StructureLagOptions: " + why);
  const std::size_t nc = channels.size();
  std::vector<StructureLagFit> out(nc);
  if (nc == 0) return out;
  auto leave_all = [&](const std::string& reason) {
    for (auto& o : out) o.reason = reason;
    return out;
  };
  if (!fit.terms.IsAutomatic())
    return leave_all(
        "structure lag left out: every term is fixed, so there is no cross-validation to choose "
        "it (fix it with --structure-lag-s)");
  const double longest = LongestRecordS(*channels[0], records);
  const double max_tau = std::min(options.max_tau_s, 0.25 * longest);

  const ChannelScorer scorer(channels, records, fit, threads, &out);
  const std::vector<Score> none_search = scorer.ScoreAll(0.0, true);
  const std::vector<Score> none = scorer.ScoreAll(0.0, false);
  std::vector<std::size_t> usable;  // channels scored without a lag
  for (std::size_t c = 0; c < nc; ++c)
    if (std::isfinite(none[c].cv_rms) && none[c].cv_rms > 0 &&
        std::isfinite(none_search[c].cv_rms) && none_search[c].cv_rms > 0)
      usable.push_back(c);
  if (usable.empty())
    return leave_all("structure lag left out: no model without it could be scored");
  if (!(max_tau > options.min_tau_s))
    return leave_all(fmt::format(
        "structure lag left out: the longest record ({:.0f} s) is too short for a lag of at least "
        "{:.0f} s",
        longest, options.min_tau_s));

  TauObjective objective{scorer, usable, none_search, {}};
  const std::vector<double> js = GridThenGoldenSection(&objective, max_tau, options);
  const std::size_t best =
      static_cast<std::size_t>(std::min_element(js.begin(), js.end()) - js.begin());
  if (!std::isfinite(js[best])) return leave_all("structure lag left out: no lag could be scored");
  const double tau = objective.taus[best];
  // The decision, with every term free: the best model at tau against the best without a lag.
  const std::vector<Score> at = scorer.ScoreAll(tau, false);
  RecordDecision(tau, Decide(at, none, usable, options), at, none, &out);
  return out;
}

}  // namespace thermocal::models
