#pragma once
/// \file writer.h
/// \brief The canonical CSV writer (the format of docs/log-format.md).
///
/// Output: `# key: value` metadata lines (log.metadata, sorted by key; newlines in values become
/// spaces), then a header row of the canonical names of the columns present, in canonical order,
/// followed by any extra columns, then one row per sample. Time is written in fixed point with 6
/// decimals (µs resolution); every other value with `value_digits` significant digits (shortest
/// round-trip form when that is shorter), formatted with std::to_chars.
/// Files are written through OutputFile: no partial output on error.

#include <iosfwd>
#include <string>
#include <vector>

#include "chamber/log.h"

namespace thermocal::chamber {

/// An additional, non-canonical column (e.g. compensate's clamp marks). Readers ignore unknown
/// columns and list them in verbose output.
struct ExtraColumn {
  std::string name;            ///< header name; must not be a canonical name, no ',' or newline
  std::vector<double> values;  ///< one per row
};

struct CsvWriteOptions {
  int value_digits = 9;   ///< significant digits for values, 1..17
  int time_decimals = 6;  ///< decimals of time_s, 0..9
  std::vector<ExtraColumn> extra_columns;
  bool IsValid(std::string* why) const;
};

/// Writes `log` as canonical CSV to `out`. Throws std::invalid_argument for a log without a time
/// column, columns of mismatched length, bad extra columns or non-finite values (naming the row
/// and column).
void WriteCanonicalCsv(std::ostream& out, const ChamberLog& log,
                       const CsvWriteOptions& options = {});
/// The same CSV written in pieces of rows (a streamed pass: compensate): the bytes of
/// WriteCanonicalCsv of the whole log. The metadata and header are written first.
class CanonicalCsvWriter {
 public:
  /// The metadata of `layout` and the header: its columns (its rows are not written), then the
  /// names of options.extra_columns (their values are not used). Throws as WriteCanonicalCsv.
  CanonicalCsvWriter(std::ostream& out, const ChamberLog& layout, const CsvWriteOptions& options);
  /// The next rows: `log` with the layout's columns, `extra` the extra columns' values for them
  /// (in the options' order). Throws std::invalid_argument as WriteCanonicalCsv (rows counted
  /// from the first one written).
  void Write(const ChamberLog& log, const std::vector<ExtraColumn>& extra);
  /// Writes what is buffered to the stream (after the last rows).
  void Flush();

 private:
  std::ostream& out_;
  int value_digits_, time_decimals_;
  std::size_t extras_;
  std::vector<Column> cols_;
  std::string buf_;
  std::size_t rows_written_ = 0;
};

/// Writes atomically to `path` (OutputFile); InputError if the file cannot be written.
void WriteCanonicalCsvFile(const std::string& path, const ChamberLog& log,
                           const CsvWriteOptions& options = {});

}  // namespace thermocal::chamber
