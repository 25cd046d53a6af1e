#include <cmath>
#include <string>

#include <fmt/core.h>

#include "chamber/reader.h"
#include "chamber/text_encoding.h"

// ReadLog's options and report: option checks, the one-line summary and the JSON form.

namespace thermocal::chamber {

std::string_view ToString(BadLinePolicy p) { return p == BadLinePolicy::kSkip ? "skip" : "error"; }

std::optional<BadLinePolicy> BadLinePolicyFromString(std::string_view s) {
  if (s == "error") return BadLinePolicy::kError;
  if (s == "skip") return BadLinePolicy::kSkip;
  return std::nullopt;
}

bool ReadOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string m) {
    if (why) *why = std::move(m);
    return false;
  };
  if (!(max_bad_fraction >= 0.0 && max_bad_fraction <= 1.0))
    return fail(fmt::format("max_bad_fraction = {} must be in [0, 1]", max_bad_fraction));
  if (!(gap_factor > 1.0) || !std::isfinite(gap_factor))
    return fail(fmt::format("gap_factor = {} must be a finite number > 1", gap_factor));
  // Absolute zero to 10 000 degC: wider than any chamber, and every later step (bins, grids)
  // can rely on temperatures of that size.
  if (!(temp_min_c >= kMinTempLimitC && temp_max_c <= kMaxTempLimitC && temp_min_c < temp_max_c))
    return fail(
        fmt::format("temp_min_c = {} and temp_max_c = {} must lie in [{}, {}] with min < max",
                    temp_min_c, temp_max_c, kMinTempLimitC, kMaxTempLimitC));
  if (rate_hz && (!(*rate_hz > 0.0) || !std::isfinite(*rate_hz)))
    return fail(fmt::format("rate_hz = {} must be a finite number > 0", *rate_hz));
  if (time_unit && !UnitFits(Column::kTime, *time_unit))
    return fail(
        fmt::format("time_unit = {} is not a time unit (s, ms, us, ns, iso8601, time-of-day)",
                    ToString(*time_unit)));
  const auto in = [](std::size_t v, std::size_t lo, std::size_t hi) { return v >= lo && v <= hi; };
  if (!in(max_header_bytes, kMinLineLimit, kMaxLineLimit))
    return fail(fmt::format("max_header_bytes = {} must be in [{}, {}]", max_header_bytes,
                            kMinLineLimit, kMaxLineLimit));
  if (!in(max_line_bytes, kMinLineLimit, kMaxLineLimit))
    return fail(fmt::format("max_line_bytes = {} must be in [{}, {}]", max_line_bytes,
                            kMinLineLimit, kMaxLineLimit));
  if (!in(window_bytes, 1, kMaxWindowBytes))
    return fail(fmt::format("window_bytes = {} must be in [1, {}]", window_bytes, kMaxWindowBytes));
  if (range_bytes > kMaxLineLimit)
    return fail(fmt::format("range_bytes = {} must be at most {} (0: the default)", range_bytes,
                            kMaxLineLimit));
  return true;
}

std::string BriefReport(const ReadReport& r) {
  std::string s = fmt::format("{}: {} rows", r.path, r.rows_read);
  if (r.lines_skipped > 0) {
    s += fmt::format(", {} skipped line{}", r.lines_skipped, r.lines_skipped == 1 ? "" : "s");
    if (!r.skipped.empty())
      s += fmt::format(" (first at {}:{}: {})", r.skipped.front().line, r.skipped.front().column,
                       r.skipped.front().reason);
  } else {
    s += ", no skipped lines";
  }
  if (!r.gaps.empty()) {
    double largest = 0.0;
    for (const auto& g : r.gaps) largest = std::max(largest, g.end_s - g.start_s);
    s += fmt::format(", {} gap{} in time (largest {:.6g} s)", r.gaps.size(),
                     r.gaps.size() == 1 ? "" : "s", largest);
  }
  if (r.warning_count > 0)
    s += fmt::format(", {} warning{}", r.warning_count, r.warning_count == 1 ? "" : "s");
  if (r.flight_log) s += "; " + BriefFlightLogReport(*r.flight_log);
  return s;
}

nlohmann::json ToJson(const ReadReport& r) {
  nlohmann::json j;
  j["path"] = ValidUtf8(r.path);
  j["sha256"] = r.sha256;
  j["lines_total"] = r.lines_total;
  j["comment_lines"] = r.comment_lines;
  j["blank_lines"] = r.blank_lines;
  j["leading_lines_dropped"] = r.leading_lines_dropped;
  j["data_lines"] = r.data_lines;
  j["rows_read"] = r.rows_read;
  j["lines_skipped"] = r.lines_skipped;
  nlohmann::json sk = nlohmann::json::array();
  for (const auto& s : r.skipped)
    sk.push_back({{"line", s.line}, {"column", s.column}, {"reason", ValidUtf8(s.reason)}});
  j["skipped"] = sk;
  nlohmann::json unknown = nlohmann::json::array();
  for (const auto& u : r.unknown_columns) unknown.push_back(ValidUtf8(u));
  j["unknown_columns"] = unknown;
  j["unknown_column_count"] = r.unknown_column_count;
  j["empty_header_fields"] = r.empty_header_fields;
  nlohmann::json warnings = nlohmann::json::array();
  for (const auto& w : r.warnings)
    warnings.push_back({{"line", w.line}, {"column", w.column}, {"message", ValidUtf8(w.message)}});
  j["warnings"] = warnings;
  j["warning_count"] = r.warning_count;
  nlohmann::json gaps = nlohmann::json::array();
  for (const auto& g : r.gaps)
    gaps.push_back({{"start_s", g.start_s}, {"end_s", g.end_s}, {"row", g.row}, {"line", g.line}});
  j["gaps"] = gaps;
  j["median_dt_s"] = r.median_dt_s;
  j["time_synthesised"] = r.time_synthesised;
  j["leap_seconds"] = r.leap_seconds;
  j["delimiter"] = r.delimiter;
  if (r.flight_log) j["flight_log"] = ToJson(*r.flight_log);
  j["encoding"] = r.encoding;
  return j;
}

}  // namespace thermocal::chamber
