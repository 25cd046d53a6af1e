#pragma once
// Private to the chamber library: which field of a text log feeds which canonical column, for
// the reader (reader.cc): the column map's columns, then the header's canonical names; unknown and
// empty header fields reported; the time unit; the checks that the log has a temperature, a
// sensor and a time (a column or a sample rate).

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/column_map.h"
#include "chamber/log.h"
#include "chamber/text_encoding.h"
#include "fast_row.h"

namespace thermocal::chamber::detail {

/// Skipped lines, warnings and unknown header names kept in the read report (all are counted).
inline constexpr std::size_t kMaxKept = 100;

/// Counts a warning in `report` and keeps it among the first kMaxKept.
void AddWarning(ReadReport* report, std::size_t line, std::size_t column, std::string message);

/// The fields of a log as the reader found them, before the binding.
struct FieldLayout {
  std::size_t line_no = 0;  ///< the header line, or the first data line without a header
  std::size_t n_fields = 0;
  bool has_header = true;
  std::span<const std::string_view> names;  ///< header names, decoded to UTF-8 (none without one)
  std::span<const std::size_t> name_cols;   ///< 1-based column of each header field
};

/// What the binding takes from the options besides the layout.
struct BindingOptions {
  const std::string& path;                      ///< for the messages
  const ColumnMap* map = nullptr;               ///< nullptr: the header's canonical names only
  std::optional<Unit> time_unit;                ///< overrides the time column's unit
  std::optional<double> rate_hz;                ///< the sample rate given instead of a time column
  TextEncoding encoding = TextEncoding::kAuto;  ///< the header's (the map's names are decoded so)
};

/// Which field feeds which column.
struct ColumnBinding {
  std::array<std::optional<Target>, kNumColumns> by_column;
  std::vector<Target> targets;              ///< every bound column, sorted by field
  std::vector<Target> temperature_targets;  ///< the temperature columns among them
  bool has_time = false;                    ///< a time column (else the time comes from rate_hz)
  bool clock_time = false;                  ///< the time column is clock text
  bool time_of_day = false;                 ///< ... a time of day (midnights are counted)
};

/// Binds the map's columns, then the header's canonical names. Throws InputError naming the
/// file, line and column for a map that names a field the file lacks, a file with no header
/// and no map, no temperature, no sensor, or neither or both of a time column and a rate.
/// Counts (and reports) empty and unknown header fields in `report`.
ColumnBinding BindColumns(const FieldLayout& layout, const BindingOptions& options,
                          ReadReport* report);

}  // namespace thermocal::chamber::detail
