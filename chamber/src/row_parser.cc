#include "row_parser.h"

#include <cmath>
#include <utility>

#include <fmt/core.h>

#include "chamber/input_error.h"
#include "column_binding.h"

namespace thermocal::chamber::detail {
namespace {

constexpr double kMaxAbsTimeS = 1e12;  // ~31 700 years: any calendar time fits

}  // namespace

std::string DecodeKept(std::string_view text, TextEncoding encoding, const std::string& path,
                       std::size_t line, std::size_t column, bool* decoded_1252) {
  if (encoding == TextEncoding::kUtf8 || encoding == TextEncoding::kAuto) {
    const std::size_t bad = FirstInvalidUtf8(text);
    if (bad == std::string_view::npos) return std::string(text);
    if (encoding == TextEncoding::kUtf8)
      throw InputError(path, line, column + bad,
                       fmt::format("byte 0x{:02X} is not UTF-8 (the --encoding is utf-8; text "
                                   "written on Windows is often windows-1252 or latin-1)",
                                   static_cast<unsigned char>(text[bad])));
    *decoded_1252 = true;
    return DecodeText(text, TextEncoding::kWindows1252);
  }
  return IsAscii(text) ? std::string(text) : DecodeText(text, encoding);
}

void NoteComment(const RowLayout& layout, std::string_view line, std::size_t line_no, bool overlong,
                 const RowOutput& out) {
  ChamberLog& log = *out.log;
  ++log.report.comment_lines;
  const auto kv = Metadata(line);
  if (!kv) return;
  if (overlong) {  // only the first bytes of the line are known: do not keep half a value
    AddWarning(&log.report, line_no, 1,
               fmt::format("metadata line longer than the {} line limit: not read (key {})",
                           ByteCount(layout.options->max_line_bytes), QuoteField(kv->first)));
    return;
  }
  const auto column = static_cast<std::size_t>(kv->second.data() - line.data()) + 1;
  log.metadata[std::string(kv->first)] =
      DecodeKept(kv->second, layout.encoding, *layout.path, line_no, column, out.decoded_1252);
  log.metadata_at[std::string(kv->first)] = {line_no, column};
}

void RowParser::Fail(std::size_t line, std::size_t column, const std::string& what) const {
  throw InputError(*lay_.path, line, column, what);
}

void RowParser::Bad(std::size_t line, std::size_t column, std::string reason, bool cut_off) {
  if (cut_off) reason += " (last line has no newline: cut off?)";
  if (!lay_.skip_bad) Fail(line, column, reason);
  ReadReport& rep = out_.log->report;
  ++rep.lines_skipped;
  if (rep.skipped.size() < kMaxKept) rep.skipped.push_back({line, column, std::move(reason)});
}

std::size_t RowParser::Column1(std::string_view line, std::size_t field) {
  Split(line, lay_.delim, &spans_);
  return field < spans_.size() ? spans_[field].begin + 1 : 1;
}

void RowParser::Run(LineReader* lines, std::size_t line_base, const std::string* first,
                    bool first_only, RowCarry* carry) {
  carry_ = carry;
  bool pending = first != nullptr;  // without a header, the first content line is data
  const std::size_t max_line = lay_.options->max_line_bytes;
  const bool fast_path = lay_.options->fast_path;
  while (true) {
    std::string_view line;
    bool fast = false, overlong = false;
    if (pending) {
      line = *first;
      pending = false;
    } else {
      if (first_only) break;
      if (fast_path && lines->Complete(max_line)) {
        // Fast path: a well-formed data line, parsed in place into values_.
        const char* b = lines->here();
        const char* next =
            FastRow(b, lines->lines_end(), lay_.delim, lay_.n_fields, lay_.targets, values_.data());
        if (next && static_cast<std::size_t>(next - b) <= max_line + 1) {
          std::size_t len = static_cast<std::size_t>(next - b) - 1;  // without the '\n'
          if (len > 0 && b[len - 1] == '\r') --len;
          line = std::string_view(b, len);  // for the messages of the checks below
          lines->Consume(next);
          fast = true;
        }
      }
      if (!fast && !lines->Next(&line, max_line, &overlong)) break;
    }
    const std::size_t line_no = line_base + lines->line_no();
    const bool cut_off = !fast && !lines->has_newline();
    bool leap = false;
    if (!fast) {  // the general path: every line the fast path did not take
      if (overlong && IsComment(line)) {
        NoteComment(lay_, line, line_no, true, out_);
        continue;
      }
      if (!overlong && IsBlank(line)) {
        ++out_.log->report.blank_lines;
        continue;
      }
      if (!overlong && IsComment(line)) {
        NoteComment(lay_, line, line_no, false, out_);
        continue;
      }
      ++carry_->data_lines;
      if (overlong) {
        Bad(line_no, max_line + 1,
            fmt::format("line longer than {}, the limit for data lines (--max-line-bytes)",
                        ByteCount(max_line)),
            false);
        continue;
      }
      if (!ParseGeneral(line, line_no, cut_off, &leap)) continue;
    } else {
      ++carry_->data_lines;
    }
    if (Finite(line, line_no, cut_off)) {
      StoreRow(line, line_no, leap);
      if (out_.flush && out_.log->rows() >= out_.flush_rows) (*out_.flush)();
    }
  }
  carry_->lines = line_base + lines->line_no();
}

/// Splits and parses a line the fast path did not take; false when the line is bad (skipped or
/// thrown by Bad).
bool RowParser::ParseGeneral(std::string_view line, std::size_t line_no, bool cut_off, bool* leap) {
  Split(line, lay_.delim, &spans_);
  const std::size_t n_fields = lay_.n_fields;
  if (spans_.size() != n_fields) {
    const std::size_t col = spans_.size() > n_fields ? spans_[n_fields].begin + 1 : line.size() + 1;
    Bad(line_no, col, fmt::format("expected {} fields, found {}", n_fields, spans_.size()),
        cut_off);
    return false;
  }
  for (const Target& t : lay_.targets) {
    const Span& s = spans_[t.field];
    double raw = 0.0;
    bool field_leap = false;
    const std::string err = ParseField(line.substr(s.begin, s.end - s.begin), t, &raw, &field_leap);
    if (!err.empty()) {
      Bad(line_no, s.begin + 1, FieldLabel(t.field, t.column) + ": " + err, cut_off);
      return false;
    }
    if (t.column == Column::kTime) *leap = field_leap;
    values_[static_cast<int>(t.column)] = t.scale * raw + t.offset;
  }
  return true;
}

/// A value that overflows in the conversion to canonical units (0.1e309 g) makes the line bad.
bool RowParser::Finite(std::string_view line, std::size_t line_no, bool cut_off) {
  for (const Target& t : lay_.targets) {
    if (std::isfinite(values_[static_cast<int>(t.column)])) continue;
    Split(line, lay_.delim, &spans_);
    const Span& s = spans_[t.field];
    Bad(line_no, s.begin + 1,
        fmt::format("{}: {} {} is out of the range of a double in {}",
                    FieldLabel(t.field, t.column),
                    QuoteField(line.substr(s.begin, s.end - s.begin)), ToString(t.unit),
                    ColumnUnit(t.column)),
        cut_off);
    return false;
  }
  return true;
}

/// A parsed row (either path): the time axis (midnights, leap seconds), the checks that are
/// always errors, then the row is stored.
void RowParser::StoreRow(std::string_view line, std::size_t line_no, bool leap) {
  RowCarry& c = *carry_;
  const bool first_row = !c.any_row;
  if (lay_.time_of_day) {  // clock time of day: count the midnights (a step back of > 12 h)
    values_[0] += c.day_offset_s;
    if (!first_row && values_[0] + c.leap_offset_s < c.last_t - 43200.0) {
      c.day_offset_s += 86400.0;
      values_[0] += 86400.0;
    }
  }
  if (lay_.clock_time) {  // a leap second is the 61st second of its minute: later times move 1 s
    if (leap) {
      if (!c.in_leap_second) ++out_.log->report.leap_seconds;
      c.in_leap_second = true;
    } else if (c.in_leap_second) {
      c.in_leap_second = false;
      c.leap_offset_s += 1.0;
    }
    values_[0] += c.leap_offset_s;
  }
  const std::size_t k = c.data_lines - 1;
  const bool has_time = lay_.has_time;
  const double t_s = has_time ? values_[0] : static_cast<double>(k) / *lay_.rate_hz;
  const auto time_col = [&] { return has_time ? Column1(line, lay_.by_column[0]->field) : 1; };
  if (!(std::abs(t_s) <= kMaxAbsTimeS))
    Fail(line_no, time_col(),
         has_time
             ? fmt::format("time {:g} s is outside +-{:g} s (about 31 700 years): a wrong time "
                           "unit (--time-unit)?",
                           t_s, kMaxAbsTimeS)
             : fmt::format("time from the sample rate, {} / {} Hz = {} s, is outside "
                           "+-{:g} s: the rate is too small",
                           k, *lay_.rate_hz, t_s, kMaxAbsTimeS));
  if (!first_row && !(t_s > c.last_t))
    Fail(line_no, time_col(),
         has_time ? fmt::format("time {}: {} s after {} s on line {}",
                                t_s == c.last_t ? "repeats" : "goes backwards", t_s, c.last_t,
                                c.last_line)
                  : fmt::format("time from the sample rate does not increase: {} / {} Hz = {} s "
                                "after {} s",
                                k, *lay_.rate_hz, t_s, c.last_t));
  const ReadOptions& opt = *lay_.options;
  for (const Target& t : lay_.temperature_targets) {
    const double v = values_[static_cast<int>(t.column)];
    if (v < opt.temp_min_c || v > opt.temp_max_c)
      Fail(line_no, Column1(line, t.field),
           fmt::format("{} = {} degC is outside [{}, {}] degC (wrong column or unit?)",
                       ColumnName(t.column), v, opt.temp_min_c, opt.temp_max_c));
  }
  ChamberLog& log = *out_.log;
  const std::size_t row = c.rows++;
  if (row == 0 || line_no != c.last_line + 1) out_.row_lines->emplace_back(row, line_no);
  for (const Target& t : lay_.targets) log[t.column].push_back(values_[static_cast<int>(t.column)]);
  if (!has_time) log[Column::kTime].push_back(t_s);
  c.any_row = true;
  c.last_t = t_s;
  c.last_line = line_no;
}

}  // namespace thermocal::chamber::detail
