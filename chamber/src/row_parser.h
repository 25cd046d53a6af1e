#pragma once
// Private to the chamber library: the data lines of a text log (reader.cc), serially or in
// parallel byte ranges.
//
// RowParser parses data lines (and the comment and blank lines among them) into a ChamberLog:
// the fast path (fast_row.h), the general path with its messages, the checks on every row (time
// increasing, temperatures in range) and the skip policy. What one line needs from the lines
// before it is a RowCarry (line and data-line counts, the previous row's time and line, the
// clock-time offsets); a stretch of lines parsed from the carry of the lines before it gives
// exactly what the serial parse of the whole file gives for those lines.
//
// ParseRowRanges is the parallel parse (see its comment): the file is cut into byte ranges at
// line boundaries (LineStart), each range is parsed on a worker thread as if it began the data
// (a zero carry: line numbers, rows and data lines counted from 0, no previous row) into its own
// small ChamberLog, and the coordinating thread appends the ranges to the log in file order,
// offsetting their line and row numbers by what came before. A range whose parse threw, or whose
// first time does not come after the previous range's last, is parsed again on the coordinator
// from the true carry, into the log itself: that parse is the serial one, so the error it throws
// (or the rows it keeps) are the serial parse's, and since every earlier range has been appended
// by then, the error is the first in file order. Only the time column carries state between rows
// when it is a number column; the reader keeps clock-time columns (midnights, leap seconds) and
// times from a sample rate (the data-line ordinal) on the serial parse.

#include <array>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "chamber/column_map.h"
#include "chamber/log.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "fast_row.h"
#include "line_reader.h"
#include "log_text.h"

namespace thermocal::chamber::detail {

/// (row, line) pairs where the line number of the rows jumps (comments, blank or skipped lines
/// between them): the line of row r is line + (r - row) of the last pair with row <= r.
using RowLines = std::vector<std::pair<std::size_t, std::size_t>>;

/// Decodes text the reader keeps (header names, metadata) to UTF-8 (chamber/text_encoding.h).
/// Under kAuto a line that is not UTF-8 is decoded as Windows-1252 and *decoded_1252 is set;
/// under kUtf8 such a line is an InputError at (line, column + the bad byte).
std::string DecodeKept(std::string_view text, TextEncoding encoding, const std::string& path,
                       std::size_t line, std::size_t column, bool* decoded_1252);

/// The layout of the data lines, fixed once the header is read; shared (read-only) by every
/// range.
struct RowLayout {
  const std::string* path = nullptr;  ///< for the messages
  const ReadOptions* options = nullptr;
  Delimiter delim = Delimiter::kComma;
  std::size_t n_fields = 0;
  bool skip_bad = false;  ///< BadLinePolicy::kSkip
  TextEncoding encoding = TextEncoding::kAuto;
  std::array<std::optional<Target>, kNumColumns> by_column;
  std::vector<Target> targets;  ///< sorted by field
  std::vector<Target> temperature_targets;
  bool has_time = false;
  bool clock_time = false;
  bool time_of_day = false;
  std::optional<double> rate_hz;
};

/// What the lines before a stretch of data lines leave to it.
struct RowCarry {
  std::size_t lines = 0;       ///< lines before (the number of the last line read)
  std::size_t data_lines = 0;  ///< data lines before (kept or skipped)
  std::size_t rows = 0;        ///< rows kept before
  bool any_row = false;        ///< a row was kept before
  double last_t = 0.0;         ///< the last kept row's time, s
  std::size_t last_line = 0;   ///< ... and its line
  double day_offset_s = 0.0;   ///< time of day: midnights passed
  double leap_offset_s = 0.0;  ///< leap seconds passed
  bool in_leap_second = false;
};

/// Where a RowParser puts what it reads.
struct RowOutput {
  ChamberLog* log = nullptr;  ///< columns, metadata, report counters
  RowLines* row_lines = nullptr;
  bool* decoded_1252 = nullptr;
  /// Streaming (reader.h StreamLog): called when the log's columns hold flush_rows rows (serial
  /// parse) and after each appended range; it hands them on and empties them. Null: the rows
  /// stay in the log.
  const std::function<void()>* flush = nullptr;
  std::size_t flush_rows = 0;
};

/// Counts a comment line in `out` and keeps its metadata ('# key: value', decoded with
/// DecodeKept); an overlong metadata line is warned about, not read.
void NoteComment(const RowLayout& layout, std::string_view line, std::size_t line_no, bool overlong,
                 const RowOutput& out);

/// Parses data lines into a RowOutput (see the file comment).
class RowParser {
 public:
  RowParser(const RowLayout& layout, const RowOutput& out) : lay_(layout), out_(out) {}

  /// Parses the lines of `lines` to its end; line numbers are line_base + lines->line_no().
  /// `first` (may be null): a content line already read from `lines` (the first line of a log
  /// without a header), parsed first as a data line; with first_only, nothing else is. Throws
  /// InputError for the first error (see reader.h), from the carry's state.
  void Run(LineReader* lines, std::size_t line_base, const std::string* first, bool first_only,
           RowCarry* carry);

 private:
  bool ParseGeneral(std::string_view line, std::size_t line_no, bool cut_off, bool* leap);
  bool Finite(std::string_view line, std::size_t line_no, bool cut_off);
  void StoreRow(std::string_view line, std::size_t line_no, bool leap);
  void Bad(std::size_t line, std::size_t column, std::string reason, bool cut_off);
  std::size_t Column1(std::string_view line, std::size_t field);
  [[noreturn]] void Fail(std::size_t line, std::size_t column, const std::string& what) const;

  const RowLayout& lay_;
  RowOutput out_;
  RowCarry* carry_ = nullptr;
  std::vector<Span> spans_;
  std::array<double, kNumColumns> values_{};
};

/// How ParseRowRanges cuts and runs.
struct RangeOptions {
  std::size_t range_bytes = 0;     ///< nominal bytes per range (> 0)
  unsigned threads = 0;            ///< worker threads (0: models::DefaultThreads())
  double approx_line_bytes = 0.0;  ///< for reserving each range's columns (<= 0: no reserve)
};

/// Parses the data lines from offset `begin` (the start of a line, after the lines already read,
/// carry->lines of them) to the end of the regular file `file` in ranges of about
/// options.range_bytes, on up to options.threads threads, appending to `out` and advancing
/// `carry` exactly as RowParser::Run over the same lines would (see the file comment). The
/// layout must have a number time column (not clock text, not a sample rate). At most 4 ranges
/// per thread are parsed ahead of the one being appended, so the memory beyond the log is a few
/// ranges' worth.
void ParseRowRanges(const ByteSource& file, std::size_t begin, const RowLayout& layout,
                    const RangeOptions& options, const RowOutput& out, RowCarry* carry);

}  // namespace thermocal::chamber::detail
