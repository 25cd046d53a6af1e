#pragma once
// Private to the chamber library: the read report's median sample period and gaps (reader.h),
// from the whole time column (ReadLog) or from the rows as they stream past (StreamLog), with the
// same results.
//
// The streamed method is exact, not an estimate: every step dt = t[i] - t[i-1] is counted in a
// histogram of its distinct values (the median is the same order statistic nth_element picks
// from the whole column), and a step is kept when chamber::GapCandidates (chamber/gap_candidates.h)
// says it may be a gap: dt > gap_factor * a base (the smallest step for the first 4096 steps,
// then half the median of the 4096 before). The gaps are the kept steps with dt > gap_factor *
// median. A step not kept is not a gap unless it exceeds that limit: Finish checks the largest
// of them and, when it does (the log's first rows, or a long stretch, sampled much slower than
// its median), says the gaps cannot be listed without the times, naming that step.
// Memory: 24 bytes per distinct dt (a clocked log has a few per binade of time: tens to
// thousands), 32 bytes per kept step (the gaps, and the few steps above gap_factor * the base
// that are not), GapCandidates's 4 KiB.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "chamber/gap_candidates.h"
#include "chamber/log.h"
#include "row_parser.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::chamber::detail {

/// The line of row `row`: line + (row - first) of the last (first, line) pair with first <= row.
std::size_t LineOfRow(const RowLines& row_lines, std::size_t row);

/// Median dt and gaps (dt > gap_factor * median) of a whole time column, into `report`.
void GapsFromTimes(const std::vector<double>& t, const RowLines& row_lines, double gap_factor,
                   ReadReport* report);

/// The same from the rows in chunks (see the file comment).
class TimeSteps {
 public:
  explicit TimeSteps(double gap_factor) : factor_(gap_factor), candidates_(gap_factor) {}
  /// The times of rows [first_row, first_row + t.size()), in file order; row_lines covers them.
  void Add(std::span<const double> t, std::size_t first_row, const RowLines& row_lines);
  /// Fills report->median_dt_s and gaps; false (the median filled, no gaps) when the gaps cannot
  /// be listed exactly (see the file comment): then *missed, when given, is the step that is a
  /// gap but was not kept (the largest such).
  bool Finish(ReadReport* report, TimeGap* missed = nullptr) const;

 private:
  double factor_;
  bool any_ = false;
  double last_t_ = 0.0;
  std::uint64_t steps_ = 0;
  models::DistinctCounts counts_;
  GapCandidates candidates_;
  TimeGap max_rejected_;       // the largest step not kept (candidates_.max_rejected())
  std::vector<TimeGap> kept_;  // the candidates
};

}  // namespace thermocal::chamber::detail
