#pragma once
// Private to the chamber library: the read report's median sample period and gaps (reader.h),
// from the whole time column (ReadLog) or from the rows as they stream past (StreamLog), with the
// same results.
//
// The streamed method is exact, not an estimate: every step dt = t[i] - t[i-1] is counted in a
// histogram of its distinct values (the median is the same order statistic nth_element picks
// from the whole column), and a step is kept as a gap candidate when dt > gap_factor * the
// smallest step so far. The gaps are the candidates with dt > gap_factor * median. A step not
// kept had dt <= gap_factor * (the smallest step at its time); it is not a gap unless the median
// is below that, i.e. unless the log's first rows were sampled more than gap_factor times slower
// than its median: then the gaps cannot be listed without the times, and Finish says so.
// Memory: 24 bytes per distinct dt (a clocked log has a few per binade of time: tens to
// thousands), 32 bytes per candidate (the gaps, and the slower steps before a faster rate).

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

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
  explicit TimeSteps(double gap_factor) : factor_(gap_factor) {}
  /// The times of rows [first_row, first_row + t.size()), in file order; row_lines covers them.
  void Add(std::span<const double> t, std::size_t first_row, const RowLines& row_lines);
  /// Fills report->median_dt_s and gaps; false (nothing filled) when the gaps cannot be listed
  /// exactly (see the file comment).
  bool Finish(ReadReport* report) const;

 private:
  double factor_;
  bool any_ = false;
  double last_t_ = 0.0;
  double min_dt_ = 0.0;
  double max_rejected_ = 0.0;  // the largest step not kept as a candidate
  std::uint64_t steps_ = 0;
  models::DistinctCounts counts_;
  std::vector<TimeGap> candidates_;
};

}  // namespace thermocal::chamber::detail
