#pragma once
/// \file reader.h
/// \brief Reading chamber logs (canonical CSV or any delimited text layout through a column map).
///
/// The canonical format (docs/log-format.md): '#' comment lines, '# key: value' metadata lines, a
/// header of canonical column names (chamber/log.h ColumnName, any subset, any order, at least one
/// temperature and one sensor channel), then one row per sample. Unknown columns are ignored and
/// listed in ReadReport::unknown_columns. Other layouts are read through a ColumnMap.
///
/// The file is read through one reusable window (ReadOptions::window_bytes; one per thread of the
/// parallel parse, at most a range long), so the resident memory is ~ the columns, not the text;
/// pipes and devices are read the same way. The first KiB
/// is looked at first: a binary file (PX4 ULog, ArduPilot DataFlash, NUL bytes, ...) is refused
/// at once. Lines are limited in length (max_header_bytes, max_line_bytes). Header names and
/// metadata are decoded to UTF-8 (ReadOptions::encoding). Only the used columns are parsed and
/// stored (as doubles, in canonical units): plain numbers on a fast path, everything else (and
/// every message) through std::from_chars; every converted value must be finite. The SHA-256
/// (compute_hash) is computed on a second thread while the data is parsed.
///
/// Errors: every problem is a chamber::InputError "file:line:column: what is wrong" (1-based line
/// and character column). Under BadLinePolicy::kSkip, isolated broken data lines (unparseable
/// number, NaN/Inf, wrong number of fields, a cut-off last line) are skipped and counted instead;
/// if more than max_bad_fraction of the data lines are bad, reading fails naming the count.
/// Time going backwards or repeating, times beyond +-1e12 s and temperatures outside
/// [temp_min_c, temp_max_c] are always errors (they mean a wrong column or unit, not line noise).
/// A leap second (hh:mm:60 in a clock-time column) is the 61st second of its minute: every later
/// time of the log is 1 s later than its Unix time, so time stays strictly increasing.
///
/// Gaps (dt > gap_factor * median dt) are recorded in ReadReport::gaps; nothing is interpolated.
///
/// Parallel parse: the data lines of a regular file with a number time column are cut into byte
/// ranges of about range_bytes at line boundaries and parsed on up to `threads` threads, then
/// appended in file order; the ChamberLog (every column, the metadata, the report: counts, the
/// first skipped lines and warnings, gaps) is identical to the serial parse's, and an error is
/// the one the serial parse throws (the first in file order, with its file, line and column).
/// The SHA-256 still runs on its own thread over the whole file. Streams (pipes, devices,
/// /dev/stdin), clock-time columns (the midnights and leap seconds carry from row to row) and
/// times from a sample rate (the row's ordinal) are parsed serially; flight logs have their own
/// reader.

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "chamber/column_map.h"
#include "chamber/file_text.h"
#include "chamber/flight_log.h"
#include "chamber/input_error.h"
#include "chamber/log.h"

namespace thermocal::chamber {

/// What to do with a data line that cannot be parsed.
enum class BadLinePolicy { kError, kSkip };
/// "error", "skip".
std::string_view ToString(BadLinePolicy p);
std::optional<BadLinePolicy> BadLinePolicyFromString(std::string_view s);

/// Line limits (docs/log-format.md "Limits"). The lines up to the header (banner, comments, the
/// header itself) may be 1 MiB long: a header of 50 000 columns of 20 characters. A data line
/// may be 64 KiB: over 100 times a typical line (a dozen numbers), room for ~3000 numeric
/// columns. Longer lines are refused (a data line is a bad line, skippable): a file without
/// newlines (a binary file, a 100 MB garbage line) costs at most the limit in memory.
inline constexpr std::size_t kDefaultMaxHeaderBytes = std::size_t{1} << 20;
inline constexpr std::size_t kDefaultMaxLineBytes = std::size_t{64} << 10;
/// The reader's window: bytes read per system call, and the buffer's starting size.
inline constexpr std::size_t kDefaultWindowBytes = std::size_t{4} << 20;
/// The parallel parse's byte ranges (ReadOptions::range_bytes): 1 MiB, about 10 000 lines of a
/// typical log, so that a few ranges parsed ahead of the one being appended cost a few MB.
inline constexpr std::size_t kDefaultRangeBytes = std::size_t{1} << 20;
/// Allowed ranges of the limits (a limit above 4 GiB is allowed: offsets are size_t).
inline constexpr std::size_t kMinLineLimit = 64;
inline constexpr std::size_t kMaxLineLimit = std::size_t{1} << 40;
inline constexpr std::size_t kMaxWindowBytes = std::size_t{1} << 30;
/// The widest temperature range a read may accept: absolute zero to 10 000 degC.
inline constexpr double kMinTempLimitC = -273.15;
inline constexpr double kMaxTempLimitC = 1e4;

struct ReadOptions {
  /// Field delimiter. Unset: the column map's, else auto-detect.
  std::optional<Delimiter> delimiter;
  /// Lines to drop at the top of the file before anything else (e.g. a terminal banner).
  /// Unset: the column map's, else 0.
  std::optional<std::size_t> skip_lines;
  /// Whether the first non-comment line is a header. Unset: the column map's, else true.
  /// Without a header, a column map (by index) is required.
  std::optional<bool> has_header;
  /// Sample rate for files without a time column: time_s = k / rate_hz for the k-th data line
  /// (0-based, skipped lines included, so a skipped line leaves a hole of one period).
  /// Unset: the column map's, else the file must have a time column.
  std::optional<double> rate_hz;
  /// Unit of the time column. Unset: the column map's unit, else seconds.
  std::optional<Unit> time_unit;
  /// Broken data lines: error (default) or skip and count.
  BadLinePolicy on_bad_line = BadLinePolicy::kError;
  /// Under kSkip: the largest tolerated fraction of bad data lines (skipped / data lines).
  double max_bad_fraction = 0.01;
  /// A gap is recorded where dt > gap_factor * median dt.
  double gap_factor = 5.0;
  /// Accepted temperature range for every temperature column, degC (after unit conversion);
  /// within [kMinTempLimitC, kMaxTempLimitC].
  double temp_min_c = -100.0;
  double temp_max_c = 200.0;
  /// Optional column map (layout and units). Unset: canonical header names.
  std::optional<ColumnMap> column_map;
  /// Compute the SHA-256 of the file bytes into ReadReport::sha256.
  bool compute_hash = true;
  /// The IMU of a flight-controller log (PX4 ULog, ArduPilot DataFlash: chamber/flight_log.h).
  FlightLogSelection flight_log;
  /// Encoding of the header names and the metadata (chamber/text_encoding.h). Unset: the column
  /// map's, else TextEncoding::kAuto (UTF-8 where a line is valid UTF-8, else Windows-1252).
  std::optional<TextEncoding> encoding;
  /// Longest line up to and including the header, and longest data line (see the constants).
  std::size_t max_header_bytes = kDefaultMaxHeaderBytes;
  std::size_t max_line_bytes = kDefaultMaxLineBytes;
  /// Bytes read per system call (the buffer grows for longer lines, up to the limits). The
  /// result never depends on it; tests and fuzzers use small windows to exercise the carrying of
  /// lines across windows.
  std::size_t window_bytes = kDefaultWindowBytes;
  /// Parse plain numeric lines on the fast path. false: every line takes the general path (the
  /// reference; same results), for tests and fuzzers.
  bool fast_path = true;
  /// Threads parsing the data lines (0: models::DefaultThreads(), thermal_models/parallel.h). The
  /// result never depends on it (see the file comment, "Parallel parse").
  unsigned threads = 0;
  /// Bytes per range of the parallel parse; 0: kDefaultRangeBytes, used only with more than one
  /// thread. Non-zero: ranges of that size even on one thread; tests and fuzzers use small
  /// ranges so that range boundaries fall between every kind of line.
  std::size_t range_bytes = 0;
  /// A regular file of at least this many bytes has its page cache released behind the parse
  /// (and the SHA-256): a log that large, read once, would otherwise push out of memory what the
  /// later passes read (the spill of its rows: log_spill.h). Unset: a quarter of the physical
  /// memory. Never changes what is read.
  std::optional<std::uint64_t> drop_cache_from_bytes;
  /// What the report and every message call the file (ReadReport::path, InputError); empty: the
  /// path read. A stream staged into a temporary file (log_spill.h StagedStream) is read from
  /// that file under the name it was given.
  std::string name;

  /// False (with `why` naming the field, its value and the rule) when an option is out of range.
  bool IsValid(std::string* why) const;
};

/// Reads a chamber log whole: StreamLog's parse with the rows kept in one chunk. A PX4 ULog or
/// ArduPilot DataFlash file (recognised by its magic bytes, whatever its name) through
/// ReadFlightLog (flight_log.h), anything else as text. Throws InputError for every problem (see
/// the file comment), and std::invalid_argument when `options` is not IsValid.
ChamberLog ReadLog(const std::string& path, const ReadOptions& options);

/// What a streamed read (StreamLog) hands its rows to.
class RowConsumer {
 public:
  virtual ~RowConsumer() = default;
  /// The next rows, in file order: `chunk` holds the columns of rows [first_row, first_row +
  /// chunk.rows()) (the log's columns; the others empty), the metadata read so far and the report
  /// so far (counts up to these rows; not the final one). The consumer may take the columns
  /// (move or swap them out); the reader empties them afterwards.
  virtual void Rows(ChamberLog& chunk, std::size_t first_row) = 0;
};

/// StreamLog's error for a log whose gaps cannot be listed without its times (see StreamLog); a
/// caller that can keep the rows reads the log with ReadLog instead.
class UnlistedGapsError : public InputError {
 public:
  using InputError::InputError;
};

/// Rows per chunk of the serial parse of StreamLog; the parallel parse hands on each range
/// (ReadOptions::range_bytes, about 10 000 rows of a typical log).
inline constexpr std::size_t kStreamChunkRows = std::size_t{1} << 16;

/// Reads a log as ReadLog does (the same parser, rows, errors and report), handing the rows to
/// `consumer` in chunks as they are read instead of keeping them: the memory is the chunks, the
/// parse ahead of them (a few ranges per thread) and the report, not the columns. Returns the log
/// without rows: the metadata and the final report. The report's median dt and gaps are computed
/// from the steps as they pass (chamber/src/time_steps.h: exact, the same as ReadLog's); a log
/// with a gap among rows sampled much slower than its median period (its first rows, or a long
/// stretch: chamber/gap_candidates.h) cannot have its gaps listed so, and is an UnlistedGapsError
/// at that step's line (read it with ReadLog).
/// Flight logs (ULog, DataFlash) are read whole and handed on as one chunk.
///
/// Errors are ReadLog's, thrown when met (the first in file order) — but the bad-line rule
/// (max_bad_fraction) and the checks of the whole log (no rows) are applied at the end, so a
/// read can fail after the consumer received rows: a consumer must treat its output as
/// provisional and discard it when StreamLog throws (outputs go to a temporary file renamed only
/// on success: chamber/output_file.h).
ChamberLog StreamLog(const std::string& path, const ReadOptions& options, RowConsumer& consumer);

/// One line: "<path>: N rows, M skipped lines (first at L:C: reason), G gaps (largest X s)".
std::string BriefReport(const ReadReport& report);

/// The read report as JSON (path, sha256, line/row/skip counts, first skipped lines, unknown
/// columns, gaps, median dt) for the provenance block of outputs.
nlohmann::json ToJson(const ReadReport& report);

}  // namespace thermocal::chamber
