#pragma once
/// \file linear_scores.h
/// \brief (internal to thermal_models) FitOffset's cross-validation scores of linear candidates
/// for several channels at once, for the structure-lag search (structure_lag.cc).
///
/// The channels of one unit share their reduction windows: the same temperature, dT/dt, time,
/// counts, segments, CV blocks and branches; only the values differ. Everything FitOffset does
/// before the values enter (weights, observability, the candidate design, the folds, every
/// fold's X^T W X, the candidates' condition numbers and the LDLT factors of the training Grams)
/// is then the same for all of them, and is computed once here instead of once per channel; the
/// values enter only through X^T W y, y^T W y and the solves. The scores are those FitOffset
/// computes, to the bit (the same operations on the same numbers), and so is whether FitOffset
/// would refuse: the one refusal after the scores, a chosen candidate whose final QR condition
/// number exceeds max_condition_number, is checked the same way (without the final fit, its
/// covariance and summary, which the search does not use).

#include <optional>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/model_selection.h"
#include "thermal_models/offset_fit.h"

namespace thermocal::models::internal {

/// Whether ScoreLinearCandidates applies: at least one channel, all with the inputs of the first
/// (every array except value and within_var, and the range and time origin, equal), automatic
/// terms, no RBF candidate (max_rbf_count 0 or rbf_count fixed at 0) and no robust loss.
bool CanScoreTogether(const std::vector<const FitData*>& channels, const OffsetFitOptions& options);

/// Per channel, the candidates of FitOffset(*channels[c], options).summary.candidates (every
/// score and per-fold SSE the same; which one is chosen marked), or nullopt where FitOffset would
/// throw FitError (the refusal's message is not kept: the search only needs that there is no
/// score). Requires CanScoreTogether (std::invalid_argument otherwise); throws
/// std::invalid_argument as FitOffset does for invalid options or data (the lowest channel's
/// first). The per-channel part runs on up to `threads` threads (ParallelFor).
std::vector<std::optional<std::vector<SelectionCandidate>>> ScoreLinearCandidates(
    const std::vector<const FitData*>& channels, const OffsetFitOptions& options,
    unsigned threads = 1);

}  // namespace thermocal::models::internal
