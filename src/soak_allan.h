#pragma once
/// \file soak_allan.h
/// \brief The Allan deviation of one channel's compensated residual over a log's soaks, for
/// `thermocal validate` (issue 13, item 4): the soaks cut into contiguous pieces, then
/// models::AnalyseAllan (thermal_models/allan.h) on the pieces pooled.
///
/// Pieces: each soak segment of the chamber segmentation (rows [begin, end)) is one piece, cut
/// again wherever the time step exceeds gap_factor x tau0 (a gap or dropped samples; the Allan
/// deviation needs uniform sampling within a piece) and at every non-finite residual (that row
/// is left out and counted). tau0 [s] is the median time step of the whole log. Pieces shorter
/// than min_samples are skipped and counted (one cluster of m = 1 needs 2 samples, but a piece
/// that short adds nothing to the curve beyond its shortest tau and only noise to it). When no
/// piece is left, the result is empty and `reason` says why (no soak, all too short, ...): a
/// log is never dropped silently. SoakAllanStream does this as the rows come (AnalyseSoakAllan is
/// it over the soaks of rows held whole).

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "thermal_models/allan.h"

namespace thermocal::cli {

struct SoakAllanOptions {
  std::size_t min_samples = 20;  ///< shortest piece used [samples], >= 2
  double gap_factor = 1.5;       ///< a time step above gap_factor x tau0 cuts a piece, > 1
  models::AllanOptions allan;    ///< threads = 1: validate runs channels and logs in turn
  bool IsValid(std::string* why) const;
};

/// Rows [first, second) of one soak segment.
using RowRange = std::pair<std::size_t, std::size_t>;

struct SoakAllan {
  std::optional<models::AllanResult> result;  ///< empty when no piece is usable
  std::string reason;                         ///< why `result` is empty ("" otherwise)
  double tau0_s = 0.0;                        ///< median time step of the log [s]
  std::size_t soaks = 0;                      ///< soak segments given
  std::size_t gap_cuts = 0;                   ///< cuts at time steps > gap_factor x tau0
  std::size_t non_finite = 0;                 ///< non-finite residual rows left out
  std::size_t pieces = 0;                     ///< contiguous pieces after the cuts
  std::size_t pieces_used = 0;
  std::size_t pieces_short = 0;   ///< pieces shorter than min_samples, skipped
  std::size_t samples_short = 0;  ///< their samples
  std::size_t samples_used = 0;
};

/// AnalyseSoakAllan of a log's rows as they come (validate of a streamed log, and the whole
/// path): each soak is cut into pieces as its rows pass, each piece handed to a
/// models::AllanAccumulator when it ends, so only the piece at hand is held (8 bytes per row of
/// the longest piece, not of all the soaks).
class SoakAllanStream {
 public:
  /// `tau0_s`: the log's median positive time step (NaN when there is none). Throws
  /// std::invalid_argument for invalid options.
  SoakAllanStream(const SoakAllanOptions& options, double tau0_s);
  void BeginSoak();                   ///< before the first row of a soak segment
  void Add(double time_s, double y);  ///< the next row of the soak
  void EndSoak();                     ///< after its last row
  SoakAllan Finish();                 ///< after the last soak

 private:
  void ClosePiece();
  SoakAllanOptions options_;
  SoakAllan out_;
  std::optional<models::AllanAccumulator> allan_;  // when tau0 is finite and positive
  std::vector<double> piece_;
  double last_time_s_ = 0.0;
};

/// The Allan deviation of `residual` (one value per log row, time_s the rows' times) over the
/// soak segments `soaks`. `tau0_s`, when given, is the log's median time step (when `residual`
/// and `time_s` hold only the soaks' rows, one soak after the other: validate of a streamed log).
/// Throws std::invalid_argument for invalid options or mismatched sizes.
SoakAllan AnalyseSoakAllan(std::span<const double> residual, std::span<const double> time_s,
                           std::span<const RowRange> soaks, const SoakAllanOptions& options = {},
                           std::optional<double> tau0_s = std::nullopt);

}  // namespace thermocal::cli
