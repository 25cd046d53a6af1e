#include "chamber/reader.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <new>
#include <stdexcept>
#include <utility>
#include <vector>

#include <fmt/core.h>

#include "chamber/input_error.h"
#include "chamber/text_encoding.h"
#include "column_binding.h"
#include "line_reader.h"
#include "log_text.h"
#include "row_parser.h"
#include "thermal_models/parallel.h"
#include "time_steps.h"

// The reader is one class (LogParser) in steps: open and sniff, the lines up to the header, the
// layout, the column targets, the data lines, the report. The byte/line layer is line_reader.*,
// the data lines (serially or in byte ranges on threads) row_parser.* and row_ranges.cc, the fast
// path fast_row.h, splitting and parsing fields log_text.*, which field feeds which column
// column_binding.*, the options' checks and the report read_report.cc.

namespace thermocal::chamber {
namespace {

using detail::AdviseHugePages;
using detail::BindColumns;
using detail::ColumnBinding;
using detail::DecodeKept;
using detail::Detect;
using detail::IsBlank;
using detail::IsComment;
using detail::RowCarry;
using detail::RowLayout;
using detail::RowLines;
using detail::RowOutput;
using detail::RowParser;
using detail::Span;
using detail::Split;
using detail::TextLines;

constexpr std::size_t kProbeLines = 100;  // lines looked at for the layout and the reserve
constexpr std::size_t kProbeBytes = std::size_t{4} << 20;       // ... within this much text
constexpr std::size_t kSniffBytes = 1024;                       // bytes looked at for binary files
constexpr std::size_t kMaxReservedRows = std::size_t{1} << 25;  // 33 M rows: a day at 380 Hz

/// One read of one log (see ReadLog and StreamLog). Each step is a method; they share the state
/// below. With a consumer the rows are handed on in chunks (Flush), else kept in log_.
class LogParser {
 public:
  LogParser(const std::string& path, const ReadOptions& options, RowConsumer* consumer);
  ChamberLog Run();

 private:
  void Open();
  std::string Preamble();
  void Header(const std::string& line);
  void FieldsWithoutHeader(const std::string& first);
  void MapColumns();
  void Reserve();
  void DataLines(const std::string* first);
  void Flush();
  void Finish();

  [[noreturn]] void Fail(std::size_t line, std::size_t column, const std::string& what) const {
    throw InputError(path_, line, column, what);
  }
  RowOutput Output() {
    return RowOutput{&log_, &row_lines_, &decoded_1252_, consumer_ ? &flush_ : nullptr,
                     kStreamChunkRows};
  }

  const std::string path_;  // the name (ReadOptions::name, else the path read)
  const ReadOptions& opt_;
  const ColumnMap* map_;
  std::size_t skip_lines_ = 0;
  bool has_header_ = true;
  RowLayout layout_;  // delimiter, encoding, fields and targets: fixed once the header is read

  ChamberLog log_;
  ReadReport& rep_;
  detail::ByteSource src_;
  detail::LineReader lines_;
  std::optional<detail::BackgroundSha256> sha_;
  bool decoded_1252_ = false;  // auto: some line was not UTF-8

  std::size_t first_line_no_ = 0;
  std::string header_;                   // the header line, decoded to UTF-8
  std::vector<std::string_view> names_;  // header names (into header_)
  std::vector<std::size_t> name_cols_;   // 1-based column of each header field
  std::vector<Span> spans_;
  double approx_line_bytes_ = 0.0;  // from the first data lines (Reserve); 0 for streams
  RowLines row_lines_;
  RowCarry carry_;
  RowConsumer* consumer_;  // null: keep the rows
  std::function<void()> flush_ = [this] { Flush(); };
  detail::TimeSteps steps_;
};

LogParser::LogParser(const std::string& path, const ReadOptions& options, RowConsumer* consumer)
    : path_(options.name.empty() ? path : options.name),
      opt_(options),
      map_(options.column_map ? &*options.column_map : nullptr),
      rep_(log_.report),
      src_(path, path_),
      lines_(&src_, options.window_bytes),
      consumer_(consumer),
      steps_(options.gap_factor) {
  layout_.path = &path_;
  layout_.options = &opt_;
  layout_.delim = opt_.delimiter              ? *opt_.delimiter
                  : (map_ && map_->delimiter) ? *map_->delimiter
                                              : Delimiter::kAuto;
  skip_lines_ = opt_.skip_lines              ? *opt_.skip_lines
                : (map_ && map_->skip_lines) ? *map_->skip_lines
                                             : 0;
  has_header_ = opt_.has_header              ? *opt_.has_header
                : (map_ && map_->has_header) ? *map_->has_header
                                             : true;
  layout_.rate_hz = opt_.rate_hz ? opt_.rate_hz : map_ ? map_->rate_hz : std::nullopt;
  layout_.encoding = opt_.encoding              ? *opt_.encoding
                     : (map_ && map_->encoding) ? *map_->encoding
                                                : TextEncoding::kAuto;
  layout_.skip_bad = opt_.on_bad_line == BadLinePolicy::kSkip;
  rep_.path = ValidUtf8(path_);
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
  DataLines(has_header_ ? nullptr : &first);
  if (consumer_) Flush();
  Finish();
  return std::move(log_);
}

// ReadOptions::drop_cache_from_bytes, by default a quarter of the physical memory.
std::uint64_t DropCacheFrom(const ReadOptions& o) {
  if (o.drop_cache_from_bytes) return *o.drop_cache_from_bytes;
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return std::numeric_limits<std::uint64_t>::max();
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page) / 4;
}

void LogParser::Open() {
  const std::string_view head = lines_.Peek(kSniffBytes);
  if (head.empty()) throw InputError(path_, "empty file");
  if (auto binary = detail::SniffBinary(head)) throw InputError(path_, *binary);
  // The SHA-256 of the file bytes runs on a second thread while this one parses (streams are
  // hashed as they are read).
  const bool hash_on_thread = opt_.compute_hash && src_.regular();
  if (src_.regular() && src_.size() >= DropCacheFrom(opt_)) src_.DropBehind(hash_on_thread);
  if (hash_on_thread) sha_.emplace(src_);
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
      NoteComment(layout_, line, lines_.line_no(), false, Output());
    } else {
      Delimiter& delim = layout_.delim;
      if (delim == Delimiter::kAuto) delim = Detect(line);
      rep_.delimiter = std::string(ToString(delim));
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
  const Delimiter delim = layout_.delim;
  Split(line, delim, &spans_);
  const std::size_t n_fields = layout_.n_fields = spans_.size();
  name_cols_.reserve(n_fields);
  for (const Span& s : spans_) name_cols_.push_back(s.begin + 1);
  header_ = DecodeKept(line, layout_.encoding, path_, first_line_no_, 1, &decoded_1252_);
  Split(header_, delim, &spans_);
  names_.reserve(n_fields);
  for (const Span& s : spans_)
    names_.push_back(std::string_view(header_).substr(s.begin, s.end - s.begin));
  // Duplicates: sort the field indices by name (8 bytes per field, also for millions of fields).
  std::vector<std::size_t> order(n_fields);
  for (std::size_t i = 0; i < n_fields; ++i) order[i] = i;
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
  Split(first, layout_.delim, &spans_);
  ++counts[spans_.size()];
  TextLines probe(lines_.Lookahead(kProbeBytes));
  std::string_view pl;
  for (std::size_t probed = 1; probed < kProbeLines && probe.Next(&pl);) {
    if (IsBlank(pl) || IsComment(pl)) continue;
    Split(pl, layout_.delim, &spans_);
    ++counts[spans_.size()];
    ++probed;
  }
  std::size_t best = 0;
  for (const auto& [n, k] : counts)
    if (k > best) {
      best = k;
      layout_.n_fields = n;
    }
}

/// Which field feeds which canonical column (column_binding.h).
void LogParser::MapColumns() {
  ColumnBinding b = BindColumns(
      detail::FieldLayout{first_line_no_, layout_.n_fields, has_header_, names_, name_cols_},
      detail::BindingOptions{path_, map_, opt_.time_unit, layout_.rate_hz, layout_.encoding},
      &rep_);
  layout_.by_column = b.by_column;
  layout_.targets = std::move(b.targets);
  layout_.temperature_targets = std::move(b.temperature_targets);
  layout_.has_time = b.has_time;
  layout_.clock_time = b.clock_time;
  layout_.time_of_day = b.time_of_day;
}

/// Reserves the columns from the average length of the next lines (a slight over-estimate is
/// fine; the vectors then never reallocate on regular files).
void LogParser::Reserve() {
  if (!src_.regular()) return;  // a stream's length is not known
  TextLines probe(lines_.Lookahead(kProbeBytes));
  std::string_view pl;
  std::size_t probed = 0;
  while (probed < kProbeLines && probe.Next(&pl)) ++probed;
  const double approx_len = approx_line_bytes_ =
      probed > 0 ? std::max(1.0, static_cast<double>(probe.pos()) / static_cast<double>(probed))
                 : 1.0;
  if (consumer_) {  // streaming: a chunk of the serial parse (the parallel one hands on ranges)
    const std::size_t rows = std::min<std::size_t>(
        kStreamChunkRows + 1,
        static_cast<std::size_t>(static_cast<double>(src_.size()) / approx_len) + 16);
    for (const auto& t : layout_.targets) log_[t.column].reserve(rows);
    if (!layout_.has_time) log_[Column::kTime].reserve(rows);
    return;
  }
  const std::size_t left = src_.size() - std::min(src_.size(), lines_.offset());
  // At most kMaxReservedRows: a sparse file of NULs after a few short lines would otherwise
  // reserve (untouched, but virtual) memory for billions of rows; beyond, the vectors grow.
  const auto approx_rows = std::min<std::size_t>(
      kMaxReservedRows,
      static_cast<std::size_t>(1.02 * static_cast<double>(left) / approx_len) + 16);
  try {
    for (const auto& t : layout_.targets) log_[t.column].reserve(approx_rows + 1);
    if (!layout_.has_time) log_[Column::kTime].reserve(approx_rows + 1);
  } catch (const std::bad_alloc&) {  // only a hint: grow as needed
  }
  for (const auto& c : log_.columns) AdviseHugePages(c.data(), c.capacity() * sizeof(double));
}

/// The data lines: in byte ranges on threads (row_parser.h ParseRowRanges) for a regular file
/// with a number time column, when there is more than one range and more than one thread (or a
/// range size is given: ReadOptions::range_bytes); else serially. Both give the same log.
void LogParser::DataLines(const std::string* first) {
  const std::size_t begin = lines_.offset();
  const std::size_t left = src_.size() - std::min(src_.size(), begin);
  const std::size_t range_bytes = opt_.range_bytes > 0 ? opt_.range_bytes : kDefaultRangeBytes;
  const std::size_t n_ranges = left == 0 ? 0 : (left - 1) / range_bytes + 1;
  const bool ranges = src_.regular() && layout_.has_time && !layout_.clock_time && n_ranges >= 2 &&
                      (opt_.range_bytes > 0 || models::ParallelWorkers(n_ranges, opt_.threads) > 1);
  RowParser rows(layout_, Output());
  if (!ranges) {
    rows.Run(&lines_, 0, first, false, &carry_);
    return;
  }
  if (first) rows.Run(&lines_, 0, first, true, &carry_);
  carry_.lines = lines_.line_no();
  ParseRowRanges(src_, begin, layout_,
                 detail::RangeOptions{range_bytes, opt_.threads, approx_line_bytes_}, Output(),
                 &carry_);
}

/// Hands the rows read since the last flush to the consumer (after the report's time steps have
/// seen them), then empties the columns; keeps only the last row_lines_ pair (it may cover later
/// rows).
void LogParser::Flush() {
  const std::size_t n = log_.rows();
  if (n == 0) return;
  const std::size_t first_row = carry_.rows - n;
  steps_.Add(log_.time(), first_row, row_lines_);
  consumer_->Rows(log_, first_row);
  for (auto& c : log_.columns) c.clear();
  if (row_lines_.size() > 1) row_lines_.erase(row_lines_.begin(), row_lines_.end() - 1);
}

void LogParser::Finish() {
  rep_.lines_total = carry_.lines;
  rep_.rows_read = carry_.rows;
  rep_.data_lines = carry_.data_lines;
  const TextEncoding encoding = layout_.encoding;
  rep_.encoding = encoding == TextEncoding::kAuto ? (decoded_1252_ ? "windows-1252" : "utf-8")
                                                  : std::string(ToString(encoding));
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
  // Median period and gaps: from the time column, or from the steps seen by Flush.
  if (!consumer_) {
    detail::GapsFromTimes(log_[Column::kTime], row_lines_, opt_.gap_factor, &rep_);
  } else if (TimeGap missed; !steps_.Finish(&rep_, &missed)) {
    throw UnlistedGapsError(
        path_, missed.line, 1,
        fmt::format("the step to this row, {:g} s, is a gap (more than {} (--gap-factor) times "
                    "the median period, {:g} s) that a streamed read did not keep, as the rows "
                    "before it are sampled much slower than the median (the log's start, or a "
                    "long stretch); read the log whole",
                    missed.end_s - missed.start_s, opt_.gap_factor, rep_.median_dt_s));
  }
  if (sha_)
    rep_.sha256 = sha_->Get();  // waits for the hasher
  else if (opt_.compute_hash && !src_.regular())
    rep_.sha256 = src_.StreamSha256();
  src_.DropAll();
}

}  // namespace

ChamberLog ReadLog(const std::string& path, const ReadOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("ReadOptions: " + why);
  // PX4 ULog and ArduPilot DataFlash files are recognised by their magic bytes, whatever their
  // name, before the text reader's check that names binary files it cannot read.
  if (DetectFlightLogFile(path)) return ReadFlightLog(path, options);
  return LogParser(path, options, nullptr).Run();
}

ChamberLog StreamLog(const std::string& path, const ReadOptions& options, RowConsumer& consumer) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("ReadOptions: " + why);
  if (DetectFlightLogFile(path)) {  // read whole (flight logs are small), handed on as one chunk
    ChamberLog log = ReadFlightLog(path, options);
    consumer.Rows(log, 0);
    for (auto& c : log.columns) std::vector<double>().swap(c);
    return log;
  }
  return LogParser(path, options, &consumer).Run();
}

}  // namespace thermocal::chamber
