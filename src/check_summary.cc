#include "check_summary.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "fit_stream.h"

namespace thermocal::cli {
namespace {

ColumnStats StatsOf(const std::vector<double>& v) {
  ColumnStats s;
  if (v.empty()) return s;
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  s.min = *lo;
  s.max = *hi;
  double sum = 0.0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  return s;
}

std::size_t Scaled(std::size_t n, std::size_t of, std::size_t to) {
  if (of == 0) return 0;
  return static_cast<std::size_t>(
      std::llround(static_cast<double>(n) * static_cast<double>(to) / static_cast<double>(of)));
}

// The positions found on the decimated rows, mapped to the original rows (check_summary.h).
void MapPositions(const FitFileRows& rows, double period_s, const chamber::PositionOptions& po,
                  chamber::PositionAnalysis* a) {
  const std::size_t dec = rows.decimated().rows(), n = rows.rows();
  if (dec == n) return;  // one row per block: the decimated log is the log
  if (a->has_accelerometer && dec < 2 * po.min_block_rows)  // FindPositions's "too few rows"
    a->note =
        fmt::format("{} rows ({} 1 s block means) are too few to find static positions", n, dec);
  a->rows = n;
  a->sample_period_s = period_s;
  a->static_rows = 0;
  for (chamber::Position& p : a->positions) {
    const std::size_t b = rows.FirstRow(p.begin_row), e = rows.FirstRow(p.end_row);
    p.start_s = rows.BlockStartS(p.begin_row);
    p.end_s = rows.BlockEndS(p.end_row - 1);
    // The static blocks' rows: all of [b, e) when every block is static, else in proportion.
    p.rows =
        p.rows == p.end_row - p.begin_row ? e - b : Scaled(p.rows, p.end_row - p.begin_row, e - b);
    p.begin_row = b;
    p.end_row = e;
    p.static_s = static_cast<double>(p.rows) * period_s;
    a->static_rows += p.rows;
  }
  a->unsettled_rows = Scaled(a->unsettled_rows, dec, n);
  a->moving_rows = n - std::min(n, a->static_rows + a->unsettled_rows);
  for (chamber::Orientation& o : a->orientations) {
    o.rows = 0;
    o.static_s = 0.0;
    for (const auto& [li, pid] : o.positions) {
      o.rows += a->positions[static_cast<std::size_t>(pid)].rows;
      o.static_s += a->positions[static_cast<std::size_t>(pid)].static_s;
    }
  }
}

}  // namespace

CheckSummary SummariseLog(const chamber::ChamberLog& log, const chamber::PositionOptions& po) {
  CheckSummary s;
  s.report = log.report;
  s.metadata = log.metadata;
  s.rows = log.rows();
  for (int i = 0; i < chamber::kNumColumns; ++i) {
    s.has[i] = log.Has(static_cast<chamber::Column>(i));
    if (s.has[i]) s.stats[i] = StatsOf(log.columns[i]);
  }
  s.time_start_s = log.time().front();
  s.time_end_s = log.time().back();
  s.sensor = SensorIdentityFromLog(log);
  s.positions = chamber::FindPositions(log, po);
  return s;
}

CheckSummary SummariseFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                   const chamber::PositionOptions& po,
                                   chamber::ChamberLog* read_log) {
  const FitFileRows rows(path, read, kFitDecimationS, SurveyKeeps::kNone);
  const LogSurvey& survey = rows.survey();
  if (read_log) *read_log = survey.log;
  CheckSummary s;
  s.streamed = true;
  s.report = survey.log.report;
  s.metadata = survey.log.metadata;
  s.rows = rows.rows();
  const double n = static_cast<double>(s.rows);
  for (int i = 0; i < chamber::kNumColumns; ++i) {
    s.has[i] = survey.has[i];
    if (!s.has[i]) continue;
    const ColumnTotals& t = rows.totals(static_cast<chamber::Column>(i));
    s.stats[i] = {t.min, t.max, t.sum / n};
  }
  s.time_start_s = survey.first_s;
  s.time_end_s = survey.last_s;
  s.sensor = SensorIdentityFromLog(survey.log);
  s.positions = FindPositionsStreamed(rows, s.report.median_dt_s, po);
  return s;
}

chamber::PositionAnalysis FindPositionsStreamed(const FitFileRows& rows, double period_s,
                                                const chamber::PositionOptions& po) {
  chamber::PositionAnalysis a = chamber::FindPositions(rows.decimated(), po);
  MapPositions(rows, period_s, po, &a);
  return a;
}

}  // namespace thermocal::cli
