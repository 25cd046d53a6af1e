#include "batch_manifest.h"

#include <fmt/core.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <map>

#include "chamber/file_text.h"
#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

using chamber::InputError;

struct Cell {
  std::string text;
  std::size_t column = 1;  // 1-based character position where the cell starts
};

// One CSV row: cells split on ',', trimmed of spaces, "..." quoting with "" for a quote.
std::vector<Cell> SplitRow(const std::string& line, const std::string& path, std::size_t no) {
  std::vector<Cell> cells;
  std::size_t i = 0;
  while (true) {
    while (i < line.size() && line[i] == ' ') ++i;
    Cell c;
    c.column = i + 1;
    if (i < line.size() && line[i] == '"') {
      ++i;
      while (true) {
        if (i >= line.size()) throw InputError(path, no, c.column, "unterminated quoted cell");
        if (line[i] == '"' && i + 1 < line.size() && line[i + 1] == '"') {
          c.text += '"';
          i += 2;
        } else if (line[i] == '"') {
          ++i;
          break;
        } else {
          c.text += line[i++];
        }
      }
      while (i < line.size() && line[i] == ' ') ++i;
      if (i < line.size() && line[i] != ',')
        throw InputError(path, no, i + 1, "text after a quoted cell (expected ',')");
    } else {
      const std::size_t end = std::min(line.find(',', i), line.size());
      c.text = line.substr(i, end - i);
      while (!c.text.empty() && c.text.back() == ' ') c.text.pop_back();
      i = end;
    }
    cells.push_back(std::move(c));
    if (i >= line.size()) break;
    ++i;  // the comma
  }
  return cells;
}

bool ValidUnitName(const std::string& n) {
  if (n.empty() || n.size() > 100 || n[0] == '.') return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
           c == '_' || c == '-';
  });
}

enum class Col { kUnit, kLog, kColumnMap, kImu, kSpec };
const std::map<std::string, Col> kColumns = {{"unit", Col::kUnit},
                                             {"log", Col::kLog},
                                             {"column_map", Col::kColumnMap},
                                             {"imu", Col::kImu},
                                             {"spec", Col::kSpec}};

std::map<Col, std::size_t> ReadHeader(const std::vector<Cell>& cells, const std::string& path,
                                      std::size_t no) {
  std::map<Col, std::size_t> index;
  for (std::size_t k = 0; k < cells.size(); ++k) {
    const auto it = kColumns.find(cells[k].text);
    if (it == kColumns.end())
      throw InputError(path, no, cells[k].column,
                       fmt::format("unknown column '{}' (known: unit, log, column_map, imu, spec)",
                                   cells[k].text));
    if (!index.emplace(it->second, k).second)
      throw InputError(path, no, cells[k].column,
                       fmt::format("column '{}' given twice", cells[k].text));
  }
  for (const char* need : {"unit", "log"})
    if (!index.count(kColumns.at(need)))
      throw InputError(path, no, 1, fmt::format("the header has no '{}' column", need));
  return index;
}

// The rows of one unit must agree on an optional column.
template <typename T>
void Agree(T* have, const T& value, bool first, const char* column, const ManifestUnit& u,
           const std::string& path, std::size_t no, std::size_t col) {
  if (first) {
    *have = value;
  } else if (*have != value) {
    throw InputError(path, no, col,
                     fmt::format("unit '{}': its {} differs from that of its row on line {}",
                                 u.name, column, u.line));
  }
}

}  // namespace

Manifest ParseManifest(const std::string& text, const std::string& path) {
  Manifest m;
  m.path = path;
  const std::filesystem::path base = std::filesystem::path(path).parent_path();
  auto resolve = [&](const std::string& p) {
    return std::filesystem::path(p).is_absolute() || base.empty() ? p : (base / p).string();
  };
  std::map<Col, std::size_t> index;
  std::map<std::string, std::size_t> by_name;
  std::size_t no = 0, start = 0;
  bool header = false;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    start = end + 1;
    ++no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(' ') == std::string::npos || line[0] == '#') continue;
    const std::vector<Cell> cells = SplitRow(line, path, no);
    if (!header) {
      index = ReadHeader(cells, path, no);
      header = true;
      continue;
    }
    if (cells.size() != index.size())
      throw InputError(path, no, 1,
                       fmt::format("{} cells, the header has {}", cells.size(), index.size()));
    auto cell = [&](Col c) -> const Cell* {
      const auto it = index.find(c);
      return it == index.end() ? nullptr : &cells[it->second];
    };
    const Cell& unit = *cell(Col::kUnit);
    if (!ValidUnitName(unit.text))
      throw InputError(path, no, unit.column,
                       fmt::format("unit '{}': a unit name is 1-100 letters, digits, '.', '_' or "
                                   "'-', not starting with '.' (it names the unit's directory)",
                                   unit.text));
    const Cell& log = *cell(Col::kLog);
    if (log.text.empty()) throw InputError(path, no, log.column, "empty log path");
    const auto [it, fresh] = by_name.try_emplace(unit.text, m.units.size());
    if (fresh) {
      m.units.emplace_back();
      m.units.back().name = unit.text;
      m.units.back().line = no;
    }
    ManifestUnit& u = m.units[it->second];
    u.logs.push_back(resolve(log.text));
    if (const Cell* c = cell(Col::kColumnMap))
      Agree(&u.column_map, c->text.empty() ? "" : resolve(c->text), fresh, "column_map", u, path,
            no, c->column);
    if (const Cell* c = cell(Col::kSpec))
      Agree(&u.spec, c->text.empty() ? "" : resolve(c->text), fresh, "spec", u, path, no,
            c->column);
    if (const Cell* c = cell(Col::kImu)) {
      std::optional<int> imu;
      if (!c->text.empty()) {
        int v = -1;
        const auto [p, ec] = std::from_chars(c->text.data(), c->text.data() + c->text.size(), v);
        if (ec != std::errc() || p != c->text.data() + c->text.size() || v < 0 || v > 255)
          throw InputError(path, no, c->column,
                           fmt::format("imu '{}': an IMU instance is 0..255", c->text));
        imu = v;
      }
      Agree(&u.imu, imu, fresh, "imu", u, path, no, c->column);
    }
  }
  if (!header) throw InputError(path, "no header row (expected e.g. 'unit,log')");
  if (m.units.empty()) throw InputError(path, "no units (the manifest has a header only)");
  return m;
}

Manifest ReadManifest(const std::string& path) {
  const chamber::FileText f = chamber::ReadFileText(path, "manifest");
  return ParseManifest(f.text, path);
}

}  // namespace thermocal::cli
