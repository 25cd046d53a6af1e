#include "chamber/writer.h"

#include <fmt/core.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <ostream>
#include <stdexcept>

#include "chamber/output_file.h"
#include "chamber/text_encoding.h"

namespace thermocal::chamber {

bool CsvWriteOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string msg) {
    if (why) *why = std::move(msg);
    return false;
  };
  if (value_digits < 1 || value_digits > 17)
    return fail(fmt::format("value_digits = {} outside [1, 17]", value_digits));
  if (time_decimals < 0 || time_decimals > 9)
    return fail(fmt::format("time_decimals = {} outside [0, 9]", time_decimals));
  for (const ExtraColumn& e : extra_columns) {
    if (e.name.empty()) return fail("extra column with an empty name");
    if (e.name.find_first_of(",\n\r#") != std::string::npos)
      return fail(fmt::format("extra column name \"{}\" contains ',', '#' or a newline", e.name));
    if (ColumnFromName(e.name))
      return fail(fmt::format("extra column \"{}\" is a canonical name", e.name));
  }
  return true;
}

namespace {

/// One line of valid UTF-8 (the metadata of a log read from any file, or set in code): line
/// breaks become spaces, invalid bytes \xHH (ValidUtf8).
std::string OneLine(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return ValidUtf8(s);
}

/// Appends `v` in general format with `digits` significant digits.
void AppendValue(std::string& buf, double v, int digits) {
  char tmp[64];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::general, digits);
  buf.append(tmp, r.ptr);
}

/// Appends `t` in fixed format with `decimals` decimals, trailing zeros (and a bare '.') removed.
void AppendTime(std::string& buf, double t, int decimals) {
  char tmp[64];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, t, std::chars_format::fixed, decimals);
  char* end = r.ptr;
  if (decimals > 0) {
    while (end[-1] == '0') --end;
    if (end[-1] == '.') --end;
  }
  // "-0" after rounding a tiny negative time: write "0".
  if (end - tmp == 2 && tmp[0] == '-' && tmp[1] == '0') {
    buf.push_back('0');
    return;
  }
  buf.append(tmp, end);
}

}  // namespace

CanonicalCsvWriter::CanonicalCsvWriter(std::ostream& out, const ChamberLog& layout,
                                       const CsvWriteOptions& options)
    : out_(out),
      value_digits_(options.value_digits),
      time_decimals_(options.time_decimals),
      extras_(options.extra_columns.size()) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("csv writer: " + why);
  if (!layout.Has(Column::kTime))
    throw std::invalid_argument("csv writer: the log has no time column");
  for (int c = 0; c < kNumColumns; ++c)
    if (layout.Has(static_cast<Column>(c))) cols_.push_back(static_cast<Column>(c));
  buf_.reserve(1 << 20);
  for (const auto& [key, value] : layout.metadata) {
    buf_ += "# ";
    buf_ += OneLine(key);
    buf_ += ": ";
    buf_ += OneLine(value);
    buf_ += '\n';
  }
  for (std::size_t i = 0; i < cols_.size(); ++i) {
    if (i > 0) buf_ += ',';
    buf_ += ColumnName(cols_[i]);
  }
  for (const ExtraColumn& e : options.extra_columns) {
    buf_ += ',';
    buf_ += e.name;
  }
  buf_ += '\n';
}

void CanonicalCsvWriter::Write(const ChamberLog& log, const std::vector<ExtraColumn>& extra) {
  const std::size_t rows = log.rows();
  for (Column col : cols_)
    if (log[col].size() != rows)
      throw std::invalid_argument(fmt::format("csv writer: column {} has {} rows, time has {}",
                                              ColumnName(col), log[col].size(), rows));
  for (int c = 0; c < kNumColumns; ++c)
    if (log.Has(static_cast<Column>(c)) &&
        std::find(cols_.begin(), cols_.end(), static_cast<Column>(c)) == cols_.end())
      throw std::invalid_argument(fmt::format("csv writer: column {} is not in the header",
                                              ColumnName(static_cast<Column>(c))));
  if (extra.size() != extras_)
    throw std::invalid_argument("csv writer: extra columns differ from the header's");
  for (const ExtraColumn& e : extra)
    if (e.values.size() != rows)
      throw std::invalid_argument(fmt::format(
          "csv writer: extra column {} has {} rows, time has {}", e.name, e.values.size(), rows));
  for (std::size_t r = 0; r < rows; ++r) {
    const std::size_t line = rows_written_ + r + 1;
    for (std::size_t i = 0; i < cols_.size(); ++i) {
      const double v = log[cols_[i]][r];
      if (!std::isfinite(v))
        throw std::invalid_argument(fmt::format("csv writer: row {} column {} is not finite ({})",
                                                line, ColumnName(cols_[i]), v));
      if (i > 0) buf_ += ',';
      if (cols_[i] == Column::kTime)
        AppendTime(buf_, v, time_decimals_);
      else
        AppendValue(buf_, v, value_digits_);
    }
    for (const ExtraColumn& e : extra) {
      const double v = e.values[r];
      if (!std::isfinite(v))
        throw std::invalid_argument(
            fmt::format("csv writer: row {} column {} is not finite ({})", line, e.name, v));
      buf_ += ',';
      AppendValue(buf_, v, value_digits_);
    }
    buf_ += '\n';
    if (buf_.size() > (1u << 20) - 4096) Flush();
  }
  rows_written_ += rows;
}

void CanonicalCsvWriter::Flush() {
  out_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
  buf_.clear();
}

void WriteCanonicalCsv(std::ostream& out, const ChamberLog& log, const CsvWriteOptions& options) {
  CanonicalCsvWriter writer(out, log, options);
  writer.Write(log, options.extra_columns);
  writer.Flush();
}

void WriteCanonicalCsvFile(const std::string& path, const ChamberLog& log,
                           const CsvWriteOptions& options) {
  OutputFile file(path);
  WriteCanonicalCsv(file.stream(), log, options);
  file.Commit();
}

}  // namespace thermocal::chamber
