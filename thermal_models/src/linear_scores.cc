/// \file linear_scores.cc
/// \brief ScoreLinearCandidates (linear_scores.h): FitOffset's stages 1-4 (offset_fit.cc) for
/// channels that share their inputs, the value-free work done once.
#include "linear_scores.h"

#include <fmt/core.h>
#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include "linear_design.h"
#include "offset_stages.h"
#include "selection.h"
#include "thermal_models/parallel.h"

namespace thermocal::models::internal {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool SameNumber(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

bool SharesInputs(const FitData& a, const FitData& b) {
  return a.time_s == b.time_s && a.temp_c == b.temp_c && a.dtdt_c_per_s == b.dtdt_c_per_s &&
         a.count == b.count && a.segment == b.segment && a.block == b.block &&
         a.branch == b.branch && a.value.size() == b.value.size() &&
         SameNumber(a.temp_min_c, b.temp_min_c) && SameNumber(a.temp_max_c, b.temp_max_c) &&
         SameNumber(a.start_time_s, b.start_time_s);
}

/// One candidate as ScoreCandidates (offset_fit.cc) builds it, up to its score: the terms, why it
/// is not scored (or empty), its columns and the CV factors of its training Grams.
struct CandidateTemplate {
  SelectionCandidate candidate;
  std::vector<int> idx;
  CvFactors factors;
};

/// What does not depend on the values: the problem of the first channel (its values unused), the
/// observability, the design, the folds, the Gram matrices without values, every candidate up to
/// its score, and the final QR condition number of the terms chosen so far.
struct SharedPart {
  FitProblem problem;
  Observability obs;
  Columns columns;
  std::vector<FoldRows> folds;
  FoldGrams grams;  ///< X^T W X of every fold; b and c to be added per channel
  std::vector<CandidateTemplate> candidates;
};

// ScoreCandidates' loop without the scores: the unscorable notes and the condition numbers.
std::vector<CandidateTemplate> Candidates(const SharedPart& s) {
  std::vector<CandidateTemplate> out;
  const OffsetFitOptions& o = s.problem.options;
  for (int n : s.obs.polys)
    for (int j : s.obs.dtdts)
      for (bool dr : s.obs.drifts)
        for (int r : s.obs.rbfs) {
          CandidateTemplate t;
          t.candidate.terms = OffsetTerms{n, j, r, dr};
          t.candidate.cv_rms = kNaN;
          t.candidate.note = Unscorable(s.problem, s.obs, s.columns, t.candidate.terms);
          if (t.candidate.note.empty()) {
            t.idx = s.columns.Indices(t.candidate.terms);
            const double cond = GramCondition(Sub(s.grams.g_all, t.idx));
            if (cond <= o.max_condition_number)
              t.factors = FactorCv(s.grams, t.idx);
            else
              t.candidate.note = fmt::format("ill-conditioned (condition number {:.3g} > {:.3g})",
                                             cond, o.max_condition_number);
          }
          out.push_back(std::move(t));
        }
  return out;
}

// One channel's stages 3 and 4 on the shared part: its values' Grams, the scores and the choice.
struct ChannelScores {
  std::vector<SelectionCandidate> candidates;
  int chosen = -1;
};

ChannelScores ScoreChannel(const SharedPart& s, const FitData& data) {
  const FitProblem& p = s.problem;
  const Eigen::VectorXd y =
      Eigen::Map<const Eigen::VectorXd>(data.value.data(), static_cast<Eigen::Index>(data.size()));
  const WlsSolution s0 = SolveWls(s.columns.x.leftCols(2), y, p.w);
  const Eigen::VectorXd yc = y - s.columns.x.leftCols(2) * s0.beta;
  FoldGrams grams = s.grams;
  AddValues(s.folds, yc, &grams);
  ChannelScores out;
  out.candidates.reserve(s.candidates.size());
  for (const CandidateTemplate& t : s.candidates) {
    out.candidates.push_back(t.candidate);
    SelectionCandidate& c = out.candidates.back();
    if (c.note.empty()) c.cv_rms = CvScore(grams, t.factors, t.idx, &c.fold_sse);
  }
  out.chosen = ChooseCandidate(&out.candidates, p.options, s.obs.rbf_forced()).chosen;
  return out;
}

// FitOffset's result as candidates or nullopt (the general path, for what the shared one leaves
// to it).
std::optional<std::vector<SelectionCandidate>> CandidatesOfFitOffset(const FitData& d,
                                                                     const OffsetFitOptions& o) {
  try {
    return FitOffset(d, o).summary.candidates;
  } catch (const FitError&) {
    return std::nullopt;
  }
}

}  // namespace

bool CanScoreTogether(const std::vector<const FitData*>& channels,
                      const OffsetFitOptions& options) {
  if (channels.empty() || !options.terms.IsAutomatic() || options.loss != RobustLoss::kNone)
    return false;
  if (options.terms.rbf_count ? *options.terms.rbf_count != 0 : options.max_rbf_count != 0)
    return false;
  for (const FitData* d : channels)
    if (!SharesInputs(*channels.front(), *d)) return false;
  return true;
}

// FitOffset's order: the options, every channel's data, the observation count, then the stages.
std::vector<std::optional<std::vector<SelectionCandidate>>> ScoreLinearCandidates(
    const std::vector<const FitData*>& channels, const OffsetFitOptions& options,
    unsigned threads) {
  if (!CanScoreTogether(channels, options))
    throw std::invalid_argument("ScoreLinearCandidates: the channels cannot be scored together");
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("OffsetFitOptions: " + why);
  for (const FitData* d : channels) d->Check();
  const std::size_t nc = channels.size();
  std::vector<std::optional<std::vector<SelectionCandidate>>> out(nc);
  const FitData& first = *channels.front();
  if (first.size() < 4) return out;  // FitOffset: too few observations
  std::optional<SharedPart> shared;
  try {
    FitProblem problem = Prepare(first, options);
    shared.emplace(SharedPart{std::move(problem), {}, {}, {}, {}, {}});
  } catch (const FitError&) {
    return out;  // the temperature does not change
  }
  SharedPart& s = *shared;
  s.obs = CheckObservability(s.problem);
  s.columns = CandidateColumns(s.problem, &s.obs);  // no RBF: no Ceres, no values used
  int k = 0;
  const std::vector<int> fold = AssignFolds(first, options.cv_folds, &k);
  if (k < 2) return out;  // FitOffset: fewer than 2 CV blocks
  s.folds = SplitFolds(s.columns.x, s.problem.w, fold, k);
  s.grams = DesignGrams(s.folds, s.columns.x.cols());
  s.candidates = Candidates(s);
  std::vector<ChannelScores> scores(nc);
  ParallelFor(nc, std::max(1u, threads),
              [&](std::size_t c) { scores[c] = ScoreChannel(s, *channels[c]); });
  // FitChosen's refusal: FitFixed's condition number of the chosen terms (LinearFit: the QR of
  // the equilibrated weighted design, which the values do not enter), once per terms.
  std::map<std::string, double> conditions;
  for (std::size_t c = 0; c < nc; ++c) {
    if (scores[c].chosen < 0) {
      // No candidate scored: FitOffset refuses (FitUnscored) unless the order is fixed, when it
      // fits that order as asked; that rare case is left to FitOffset itself.
      if (options.terms.poly_order) out[c] = CandidatesOfFitOffset(*channels[c], options);
      continue;
    }
    const OffsetTerms& t = scores[c].candidates[static_cast<std::size_t>(scores[c].chosen)].terms;
    auto it = conditions.find(t.Label());
    if (it == conditions.end()) {
      OffsetModel m(t, s.problem.scale, s.problem.t0);
      it = conditions.emplace(t.Label(), LinearFit(first, s.problem.y, s.problem.w, &m)).first;
    }
    if (it->second <= options.max_condition_number) out[c] = std::move(scores[c].candidates);
  }
  return out;
}

}  // namespace thermocal::models::internal
