#include "chamber/reader.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <new>
#include <stdexcept>
#include <utility>
#include <vector>

#include <fmt/core.h>

#include "chamber/input_error.h"
#include "chamber/text_encoding.h"
#include "column_binding.h"
#include "fast_row.h"
#include "line_reader.h"
#include "log_text.h"

// The reader is one class (LogParser) in steps: open and sniff, the lines up to the header, the
// layout, the column targets, the data lines, the report. The byte/line layer is line_reader.*,
// the fast path fast_row.h, splitting and parsing fields log_text.*, which field feeds which
// column column_binding.*, the options' checks and the report read_report.cc.

namespace thermocal::chamber {
namespace {

using detail::AddWarning;
using detail::AdviseHugePages;
using detail::BindColumns;
using detail::ColumnBinding;
using detail::Detect;
using detail::FastRow;
using detail::FieldLabel;
using detail::IsAscii;
using detail::IsBlank;
using detail::IsComment;
using detail::kMaxKept;
using detail::Metadata;
using detail::ParseField;
using detail::Span;
using detail::Split;
using detail::Target;
using detail::TextLines;

constexpr std::size_t kProbeLines = 100;  // lines looked at for the layout and the reserve
constexpr std::size_t kProbeBytes = std::size_t{4} << 20;  // ... within this much text
constexpr std::size_t kSniffBytes = 1024;                  // bytes looked at for binary files
constexpr double kMaxAbsTimeS = 1e12;                      // ~31 700 years: any calendar time fits
constexpr std::size_t kMaxReservedRows = std::size_t{1} << 25;  // 33 M rows: a day at 380 Hz

/// One read of one log (see ReadLog). Each step is a method; they share the state below.
class LogParser {
 public:
  LogParser(const std::string& path, const ReadOptions& options);
  ChamberLog Run();

 private:
  void Open();
  std::string Preamble();
  void Header(const std::string& line);
  void FieldsWithoutHeader(const std::string& first);
  void MapColumns();
  void Reserve();
  void DataLines(const std::string& first);
  bool ParseGeneral(std::string_view line, std::size_t line_no, bool cut_off, bool* leap);
  void StoreRow(std::string_view line, std::size_t line_no, bool leap);
  void Finish();

  [[noreturn]] void Fail(std::size_t line, std::size_t column, const std::string& what) const {
    throw InputError(path_, line, column, what);
  }
  void Bad(std::size_t line, std::size_t column, std::string reason, bool cut_off);
  void Warn(std::size_t line, std::size_t column, std::string message);
  /// Text the reader keeps (header names, metadata), decoded to UTF-8 (TextEncoding).
  std::string Decode(std::string_view text, std::size_t line, std::size_t column);
  void NoteComment(std::string_view line, std::size_t line_no, bool overlong);
  std::size_t Column1(std::string_view line, std::size_t field);

  const std::string& path_;
  const ReadOptions& opt_;
  const ColumnMap* map_;
  Delimiter delim_ = Delimiter::kAuto;
  std::size_t skip_lines_ = 0;
  bool has_header_ = true;
  std::optional<double> rate_hz_;
  TextEncoding encoding_ = TextEncoding::kAuto;
  bool skip_bad_ = false;

  ChamberLog log_;
  ReadReport& rep_;
  detail::ByteSource src_;
  detail::LineReader lines_;
  std::optional<detail::BackgroundSha256> sha_;
  bool decoded_1252_ = false;  // auto: some line was not UTF-8

  std::size_t first_line_no_ = 0;
  std::size_t n_fields_ = 0;
  std::string header_;                   // the header line, decoded to UTF-8
  std::vector<std::string_view> names_;  // header names (into header_)
  std::vector<std::size_t> name_cols_;   // 1-based column of each header field
  std::array<std::optional<Target>, kNumColumns> by_column_;
  std::vector<Target> targets_;  // sorted by field
  std::vector<Target> temperature_targets_;
  bool has_time_ = false;
  bool clock_time_ = false;
  bool time_of_day_ = false;

  std::vector<Span> spans_;
  std::array<double, kNumColumns> values_{};
  std::vector<std::pair<std::size_t, std::size_t>> row_line_;  // (row, line) where lines jump
  std::size_t last_row_line_ = 0;
  std::size_t data_ordinal_ = 0;
  double last_t_ = 0.0;
  std::size_t last_t_line_ = 0;
  double day_offset_s_ = 0.0;   // time of day: midnights passed
  double leap_offset_s_ = 0.0;  // leap seconds passed
  bool in_leap_second_ = false;
};

LogParser::LogParser(const std::string& path, const ReadOptions& options)
    : path_(path),
      opt_(options),
      map_(options.column_map ? &*options.column_map : nullptr),
      rep_(log_.report),
      src_(path),
      lines_(&src_, options.window_bytes) {
  delim_ = opt_.delimiter              ? *opt_.delimiter
           : (map_ && map_->delimiter) ? *map_->delimiter
                                       : Delimiter::kAuto;
  skip_lines_ = opt_.skip_lines              ? *opt_.skip_lines
                : (map_ && map_->skip_lines) ? *map_->skip_lines
                                             : 0;
  has_header_ = opt_.has_header              ? *opt_.has_header
                : (map_ && map_->has_header) ? *map_->has_header
                                             : true;
  rate_hz_ = opt_.rate_hz ? opt_.rate_hz : map_ ? map_->rate_hz : std::nullopt;
  encoding_ = opt_.encoding              ? *opt_.encoding
              : (map_ && map_->encoding) ? *map_->encoding
                                         : TextEncoding::kAuto;
  skip_bad_ = opt_.on_bad_line == BadLinePolicy::kSkip;
  rep_.path = ValidUtf8(path);
}

ChamberLog LogParser::Run() {
  Open();
  std::string first = Preamble();
  if (has_header_)
    Header(first);
  else
    FieldsWithoutHeader(first);
  MapColumns();
  Reserve();
  DataLines(has_header_ ? std::string() : first);
  Finish();
  return std::move(log_);
}

void LogParser::Open() {
  const std::string_view head = lines_.Peek(kSniffBytes);
  if (head.empty()) throw InputError(path_, "empty file");
  if (auto binary = detail::SniffBinary(head)) throw InputError(path_, *binary);
  // The SHA-256 of the file bytes runs on a second thread while this one parses (streams are
  // hashed as they are read).
  if (opt_.compute_hash && src_.regular()) sha_.emplace(src_);
  if (head.substr(0, 3) == "\xEF\xBB\xBF") lines_.Skip(3);  // UTF-8 byte-order mark
}

/// The lines dropped by skip_lines, then comments and blank lines, up to the first content line
/// (the header, or the first data line); returns it.
std::string LogParser::Preamble() {
  std::string_view line;
  bool overlong = false;
  const auto next = [&] {
    if (!lines_.Next(&line, opt_.max_header_bytes, &overlong)) return false;
    if (overlong)
      Fail(lines_.line_no(), opt_.max_header_bytes + 1,
           fmt::format("line longer than {}, the limit for the lines up to the header "
                       "(--max-header-bytes; is this a log?)",
                       ByteCount(opt_.max_header_bytes)));
    return true;
  };
  while (rep_.leading_lines_dropped < skip_lines_ && next()) ++rep_.leading_lines_dropped;
  while (next()) {
    if (IsBlank(line)) {
      ++rep_.blank_lines;
    } else if (IsComment(line)) {
      NoteComment(line, lines_.line_no(), false);
    } else {
      if (delim_ == Delimiter::kAuto) delim_ = Detect(line);
      rep_.delimiter = std::string(ToString(delim_));
      first_line_no_ = lines_.line_no();
      return std::string(line);
    }
  }
  rep_.lines_total = lines_.line_no();
  throw InputError(path_,
                   fmt::format("no {} in the file ({} lines: {} dropped by skip_lines, {} "
                               "comment, {} blank)",
                               has_header_ ? "header line" : "data line", lines_.line_no(),
                               rep_.leading_lines_dropped, rep_.comment_lines, rep_.blank_lines));
}

void LogParser::Header(const std::string& line) {
  // Columns from the line as read; names from the line decoded to UTF-8 (delimiters are ASCII,
  // so both split into the same fields).
  Split(line, delim_, &spans_);
  n_fields_ = spans_.size();
  name_cols_.reserve(n_fields_);
  for (const Span& s : spans_) name_cols_.push_back(s.begin + 1);
  header_ = Decode(line, first_line_no_, 1);
  Split(header_, delim_, &spans_);
  names_.reserve(n_fields_);
  for (const Span& s : spans_)
    names_.push_back(std::string_view(header_).substr(s.begin, s.end - s.begin));
  // Duplicates: sort the field indices by name (8 bytes per field, also for millions of fields).
  std::vector<std::size_t> order(n_fields_);
  for (std::size_t i = 0; i < n_fields_; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return names_[a] < names_[b]; });
  for (std::size_t k = 1; k < order.size(); ++k) {
    const std::size_t a = order[k - 1], b = order[k];
    if (!names_[b].empty() && names_[a] == names_[b])
      Fail(first_line_no_, name_cols_[std::max(a, b)],
           fmt::format("duplicate column name {} (fields {} and {})", QuoteField(names_[b]),
                       std::min(a, b) + 1, std::max(a, b) + 1));
  }
}

void LogParser::FieldsWithoutHeader(const std::string& first) {
  // No header: the expected field count is the most common one among the first data lines (the
  // first line of a serial capture is often garbled).
  std::map<std::size_t, std::size_t> counts;
  Split(first, delim_, &spans_);
  ++counts[spans_.size()];
  TextLines probe(lines_.Lookahead(kProbeBytes));
  std::string_view pl;
  for (std::size_t probed = 1; probed < kProbeLines && probe.Next(&pl);) {
    if (IsBlank(pl) || IsComment(pl)) continue;
    Split(pl, delim_, &spans_);
    ++counts[spans_.size()];
    ++probed;
  }
  std::size_t best = 0;
  for (const auto& [n, k] : counts)
    if (k > best) {
      best = k;
      n_fields_ = n;
    }
}

std::string LogParser::Decode(std::string_view text, std::size_t line, std::size_t column) {
  if (encoding_ == TextEncoding::kUtf8 || encoding_ == TextEncoding::kAuto) {
    const std::size_t bad = FirstInvalidUtf8(text);
    if (bad == std::string_view::npos) return std::string(text);
    if (encoding_ == TextEncoding::kUtf8)
      Fail(line, column + bad,
           fmt::format("byte 0x{:02X} is not UTF-8 (the --encoding is utf-8; text written on "
                       "Windows is often windows-1252 or latin-1)",
                       static_cast<unsigned char>(text[bad])));
    decoded_1252_ = true;
    return DecodeText(text, TextEncoding::kWindows1252);
  }
  return IsAscii(text) ? std::string(text) : DecodeText(text, encoding_);
}

void LogParser::NoteComment(std::string_view line, std::size_t line_no, bool overlong) {
  ++rep_.comment_lines;
  const auto kv = Metadata(line);
  if (!kv) return;
  if (overlong) {  // only the first bytes of the line are known: do not keep half a value
    Warn(line_no, 1,
         fmt::format("metadata line longer than the {} line limit: not read (key {})",
                     ByteCount(opt_.max_line_bytes), QuoteField(kv->first)));
    return;
  }
  const auto column = static_cast<std::size_t>(kv->second.data() - line.data()) + 1;
  log_.metadata[std::string(kv->first)] = Decode(kv->second, line_no, column);
  log_.metadata_at[std::string(kv->first)] = {line_no, column};
}

void LogParser::Warn(std::size_t line, std::size_t column, std::string message) {
  AddWarning(&rep_, line, column, std::move(message));
}

void LogParser::Bad(std::size_t line, std::size_t column, std::string reason, bool cut_off) {
  if (cut_off) reason += " (last line has no newline: cut off?)";
  if (!skip_bad_) Fail(line, column, reason);
  ++rep_.lines_skipped;
  if (rep_.skipped.size() < kMaxKept) rep_.skipped.push_back({line, column, std::move(reason)});
}

std::size_t LogParser::Column1(std::string_view line, std::size_t field) {
  Split(line, delim_, &spans_);
  return field < spans_.size() ? spans_[field].begin + 1 : 1;
}

/// Which field feeds which canonical column (column_binding.h).
void LogParser::MapColumns() {
  ColumnBinding b =
      BindColumns(detail::FieldLayout{first_line_no_, n_fields_, has_header_, names_, name_cols_},
                  detail::BindingOptions{path_, map_, opt_.time_unit, rate_hz_, encoding_}, &rep_);
  by_column_ = b.by_column;
  targets_ = std::move(b.targets);
  temperature_targets_ = std::move(b.temperature_targets);
  has_time_ = b.has_time;
  clock_time_ = b.clock_time;
  time_of_day_ = b.time_of_day;
}

/// Reserves the columns from the average length of the next lines (a slight over-estimate is
/// fine; the vectors then never reallocate on regular files).
void LogParser::Reserve() {
  if (!src_.regular()) return;  // a stream's length is not known
  TextLines probe(lines_.Lookahead(kProbeBytes));
  std::string_view pl;
  std::size_t probed = 0;
  while (probed < kProbeLines && probe.Next(&pl)) ++probed;
  const double approx_len =
      probed > 0 ? std::max(1.0, static_cast<double>(probe.pos()) / static_cast<double>(probed))
                 : 1.0;
  const std::size_t left = src_.size() - std::min(src_.size(), lines_.offset());
  // At most kMaxReservedRows: a sparse file of NULs after a few short lines would otherwise
  // reserve (untouched, but virtual) memory for billions of rows; beyond, the vectors grow.
  const auto approx_rows = std::min<std::size_t>(
      kMaxReservedRows,
      static_cast<std::size_t>(1.02 * static_cast<double>(left) / approx_len) + 16);
  try {
    for (const auto& t : targets_) log_[t.column].reserve(approx_rows + 1);
    if (!has_time_) log_[Column::kTime].reserve(approx_rows + 1);
  } catch (const std::bad_alloc&) {  // only a hint: grow as needed
  }
  for (const auto& c : log_.columns) AdviseHugePages(c.data(), c.capacity() * sizeof(double));
}

void LogParser::DataLines(const std::string& first) {
  bool pending = !has_header_;  // without a header, the first content line is data
  const std::size_t max_line = opt_.max_line_bytes;
  while (true) {
    std::string_view line;
    bool fast = false, overlong = false;
    if (pending) {
      line = first;
      pending = false;
    } else {
      if (opt_.fast_path && lines_.Complete(max_line)) {
        // Fast path: a well-formed data line, parsed in place into values_.
        const char* b = lines_.here();
        const char* next =
            FastRow(b, lines_.lines_end(), delim_, n_fields_, targets_, values_.data());
        if (next && static_cast<std::size_t>(next - b) <= max_line + 1) {
          std::size_t len = static_cast<std::size_t>(next - b) - 1;  // without the '\n'
          if (len > 0 && b[len - 1] == '\r') --len;
          line = std::string_view(b, len);  // for the messages of the checks below
          lines_.Consume(next);
          fast = true;
        }
      }
      if (!fast && !lines_.Next(&line, max_line, &overlong)) break;
    }
    const std::size_t line_no = lines_.line_no();
    const bool cut_off = !fast && !lines_.has_newline();
    bool leap = false;
    if (!fast) {  // the general path: every line the fast path did not take
      if (overlong && IsComment(line)) {
        NoteComment(line, line_no, true);
        continue;
      }
      if (!overlong && IsBlank(line)) {
        ++rep_.blank_lines;
        continue;
      }
      if (!overlong && IsComment(line)) {
        NoteComment(line, line_no, false);
        continue;
      }
      ++data_ordinal_;
      if (overlong) {
        Bad(line_no, max_line + 1,
            fmt::format("line longer than {}, the limit for data lines (--max-line-bytes)",
                        ByteCount(max_line)),
            false);
        continue;
      }
      if (!ParseGeneral(line, line_no, cut_off, &leap)) continue;
    } else {
      ++data_ordinal_;
    }
    // A value that overflows in the conversion to canonical units (0.1e309 g).
    bool finite = true;
    for (const Target& t : targets_) {
      if (std::isfinite(values_[static_cast<int>(t.column)])) continue;
      Split(line, delim_, &spans_);
      const Span& s = spans_[t.field];
      Bad(line_no, s.begin + 1,
          fmt::format("{}: {} {} is out of the range of a double in {}",
                      FieldLabel(t.field, t.column),
                      QuoteField(line.substr(s.begin, s.end - s.begin)), ToString(t.unit),
                      ColumnUnit(t.column)),
          cut_off);
      finite = false;
      break;
    }
    if (finite) StoreRow(line, line_no, leap);
  }
}

/// Splits and parses a line the fast path did not take; false when the line is bad (skipped or
/// thrown by Bad).
bool LogParser::ParseGeneral(std::string_view line, std::size_t line_no, bool cut_off, bool* leap) {
  Split(line, delim_, &spans_);
  if (spans_.size() != n_fields_) {
    const std::size_t col =
        spans_.size() > n_fields_ ? spans_[n_fields_].begin + 1 : line.size() + 1;
    Bad(line_no, col, fmt::format("expected {} fields, found {}", n_fields_, spans_.size()),
        cut_off);
    return false;
  }
  for (const Target& t : targets_) {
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

/// A parsed row (either path): the time axis (midnights, leap seconds), the checks that are
/// always errors, then the row is stored.
void LogParser::StoreRow(std::string_view line, std::size_t line_no, bool leap) {
  const bool first_row = log_[Column::kTime].empty();
  if (time_of_day_) {  // clock time of day: count the midnights (a step back of > 12 h)
    values_[0] += day_offset_s_;
    if (!first_row && values_[0] + leap_offset_s_ < last_t_ - 43200.0) {
      day_offset_s_ += 86400.0;
      values_[0] += 86400.0;
    }
  }
  if (clock_time_) {  // a leap second is the 61st second of its minute: later times move by 1 s
    if (leap) {
      if (!in_leap_second_) ++rep_.leap_seconds;
      in_leap_second_ = true;
    } else if (in_leap_second_) {
      in_leap_second_ = false;
      leap_offset_s_ += 1.0;
    }
    values_[0] += leap_offset_s_;
  }
  const std::size_t k = data_ordinal_ - 1;
  const double t_s = has_time_ ? values_[0] : static_cast<double>(k) / *rate_hz_;
  const auto time_col = [&] { return has_time_ ? Column1(line, by_column_[0]->field) : 1; };
  if (!(std::abs(t_s) <= kMaxAbsTimeS))
    Fail(line_no, time_col(),
         has_time_
             ? fmt::format("time {:g} s is outside +-{:g} s (about 31 700 years): a wrong time "
                           "unit (--time-unit)?",
                           t_s, kMaxAbsTimeS)
             : fmt::format("time from the sample rate, {} / {} Hz = {} s, is outside "
                           "+-{:g} s: the rate is too small",
                           k, *rate_hz_, t_s, kMaxAbsTimeS));
  if (!first_row && !(t_s > last_t_))
    Fail(line_no, time_col(),
         has_time_ ? fmt::format("time {}: {} s after {} s on line {}",
                                 t_s == last_t_ ? "repeats" : "goes backwards", t_s, last_t_,
                                 last_t_line_)
                   : fmt::format("time from the sample rate does not increase: {} / {} Hz = {} s "
                                 "after {} s",
                                 k, *rate_hz_, t_s, last_t_));
  for (const Target& t : temperature_targets_) {
    const double v = values_[static_cast<int>(t.column)];
    if (v < opt_.temp_min_c || v > opt_.temp_max_c)
      Fail(line_no, Column1(line, t.field),
           fmt::format("{} = {} degC is outside [{}, {}] degC (wrong column or unit?)",
                       ColumnName(t.column), v, opt_.temp_min_c, opt_.temp_max_c));
  }
  const std::size_t row = log_[Column::kTime].size();
  if (row == 0 || line_no != last_row_line_ + 1) row_line_.emplace_back(row, line_no);
  last_row_line_ = line_no;
  for (const Target& t : targets_) log_[t.column].push_back(values_[static_cast<int>(t.column)]);
  if (!has_time_) log_[Column::kTime].push_back(t_s);
  last_t_ = t_s;
  last_t_line_ = line_no;
}

void LogParser::Finish() {
  rep_.lines_total = lines_.line_no();
  rep_.rows_read = log_[Column::kTime].size();
  rep_.data_lines = data_ordinal_;
  rep_.encoding = encoding_ == TextEncoding::kAuto ? (decoded_1252_ ? "windows-1252" : "utf-8")
                                                   : std::string(ToString(encoding_));
  // The cap is inclusive; the tolerance absorbs the rounding of fraction * count (0.03 * 100).
  if (rep_.lines_skipped > 0 &&
      static_cast<double>(rep_.lines_skipped) >
          opt_.max_bad_fraction * static_cast<double>(rep_.data_lines) + 1e-9) {
    const SkippedLine& first = rep_.skipped.front();
    Fail(first.line, first.column,
         fmt::format(
             "{} of {} data lines are bad ({:.2f} %), more than the allowed {} % "
             "(--max-bad-fraction {}); the first: {}",
             rep_.lines_skipped, rep_.data_lines,
             100.0 * static_cast<double>(rep_.lines_skipped) / static_cast<double>(rep_.data_lines),
             100.0 * opt_.max_bad_fraction, opt_.max_bad_fraction, first.reason));
  }
  if (rep_.rows_read == 0) {
    if (rep_.lines_skipped > 0)
      Fail(first_line_no_, 1,
           fmt::format("no data rows: all {} data lines were bad", rep_.lines_skipped));
    Fail(first_line_no_, 1, "header only: no data rows after the header");
  }
  // Median period and gaps.
  const std::vector<double>& t = log_[Column::kTime];
  if (t.size() >= 2) {
    std::vector<double> dt(t.size() - 1);
    for (std::size_t i = 1; i < t.size(); ++i) dt[i - 1] = t[i] - t[i - 1];
    const auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
    std::nth_element(dt.begin(), mid, dt.end());
    double median = *mid;
    if (dt.size() % 2 == 0) median = 0.5 * (median + *std::max_element(dt.begin(), mid));
    rep_.median_dt_s = median;
    const double limit = opt_.gap_factor * median;
    auto line_of = [&](std::size_t row) {
      auto it = std::upper_bound(row_line_.begin(), row_line_.end(), row,
                                 [](std::size_t r, const auto& p) { return r < p.first; });
      --it;  // row_line_[0] is row 0
      return it->second + (row - it->first);
    };
    for (std::size_t i = 1; i < t.size(); ++i)
      if (t[i] - t[i - 1] > limit) rep_.gaps.push_back({t[i - 1], t[i], i, line_of(i)});
  }
  if (sha_)
    rep_.sha256 = sha_->Get();  // waits for the hasher
  else if (opt_.compute_hash && !src_.regular())
    rep_.sha256 = src_.StreamSha256();
}

}  // namespace

ChamberLog ReadLog(const std::string& path, const ReadOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("ReadOptions: " + why);
  // PX4 ULog and ArduPilot DataFlash files are recognised by their magic bytes, whatever their
  // name, before the text reader's check that names binary files it cannot read.
  if (DetectFlightLogFile(path)) return ReadFlightLog(path, options);
  return LogParser(path, options).Run();
}

}  // namespace thermocal::chamber
