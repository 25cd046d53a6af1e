#include "time_steps.h"

#include <algorithm>
#include <iterator>
#include <utility>

namespace thermocal::chamber::detail {

std::size_t LineOfRow(const RowLines& row_lines, std::size_t row) {
  auto it = std::upper_bound(row_lines.begin(), row_lines.end(), row,
                             [](std::size_t r, const auto& p) { return r < p.first; });
  --it;  // the first pair is the first row's (or one at or before `row`)
  return it->second + (row - it->first);
}

void GapsFromTimes(const std::vector<double>& t, const RowLines& row_lines, double gap_factor,
                   ReadReport* report) {
  if (t.size() < 2) return;
  std::vector<double> dt(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) dt[i - 1] = t[i] - t[i - 1];
  const auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  double median = *mid;
  if (dt.size() % 2 == 0) median = 0.5 * (median + *std::max_element(dt.begin(), mid));
  report->median_dt_s = median;
  const double limit = gap_factor * median;
  for (std::size_t i = 1; i < t.size(); ++i)
    if (t[i] - t[i - 1] > limit)
      report->gaps.push_back({t[i - 1], t[i], i, LineOfRow(row_lines, i)});
}

void TimeSteps::Add(std::span<const double> t, std::size_t first_row, const RowLines& row_lines) {
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double now = t[k];
    if (!any_) {
      any_ = true;
      last_t_ = now;
      continue;
    }
    const double dt = now - last_t_;
    counts_.Add(dt);
    ++steps_;
    if (candidates_.Add(dt)) {
      kept_.push_back({last_t_, now, first_row + k, LineOfRow(row_lines, first_row + k)});
    } else if (candidates_.max_rejected_step() == steps_) {
      max_rejected_ = {last_t_, now, first_row + k, LineOfRow(row_lines, first_row + k)};
    }
    last_t_ = now;
  }
}

bool TimeSteps::Finish(ReadReport* report, TimeGap* missed) const {
  if (steps_ == 0) return true;
  const std::vector<std::pair<double, std::uint64_t>> sorted = counts_.Sorted();
  // The values at sorted positions n/2 and n/2 - 1 (0-based) of the n steps.
  const auto at = [&](std::uint64_t pos) { return models::DistinctCounts::At(sorted, pos); };
  double median = at(steps_ / 2);
  if (steps_ % 2 == 0) median = 0.5 * (median + at(steps_ / 2 - 1));
  const double limit = factor_ * median;
  report->median_dt_s = median;
  if (candidates_.max_rejected() > limit) {
    if (missed) *missed = max_rejected_;
    return false;
  }
  for (const TimeGap& g : kept_)
    if (g.end_s - g.start_s > limit) report->gaps.push_back(g);
  return true;
}

}  // namespace thermocal::chamber::detail
