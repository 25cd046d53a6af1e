#include "chamber/dataflash.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "binary_util.h"
#include "chamber/input_error.h"

namespace thermocal::chamber::dataflash {
namespace {

using binary::Load;

// A fixed-size char field without its trailing NULs.
std::string Trimmed(const std::uint8_t* p, std::size_t n) {
  std::size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  return std::string(reinterpret_cast<const char*>(p), len);
}

std::vector<std::string> SplitLabels(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

// A FMT message's payload (86 bytes) into a Format, checked against itself.
Format ParseFmt(std::span<const std::uint8_t> p, const std::string& path, std::size_t at) {
  Format f;
  f.type = p[0];
  f.length = p[1];
  f.name = Trimmed(p.data() + 2, 4);
  f.format = Trimmed(p.data() + 6, 16);
  f.labels = SplitLabels(Trimmed(p.data() + 22, 64));
  std::size_t offset = 0;
  for (char c : f.format) {
    const std::size_t n = FieldSize(c);
    if (n == 0)
      throw InputError(path, fmt::format("offset {}: FMT of '{}' has unknown format character '{}'",
                                         at, f.name, c));
    f.offsets.push_back(offset);
    offset += n;
  }
  if (offset + 3 != f.length)
    throw InputError(path, fmt::format("offset {}: FMT of '{}' (type {}) says {} bytes, its "
                                       "format '{}' makes {}",
                                       at, f.name, f.type, f.length, f.format, offset + 3));
  if (!f.format.empty() && f.labels.size() != f.format.size())
    throw InputError(path, fmt::format("offset {}: FMT of '{}' has {} format characters and {} "
                                       "labels",
                                       at, f.name, f.format.size(), f.labels.size()));
  return f;
}

// The self-description messages other than FMT: FMTU, UNIT, MULT, and PARM.
void Describe(File* file, const Format& f, std::span<const std::uint8_t> p) {
  if (f.name == "FMTU") {
    const auto type = f.Field("FmtType"), u = f.Field("UnitIds"), m = f.Field("MultIds");
    if (!type || !u || !m) return;
    // A type outside 0..255 (a corrupt FMTU) names no format: its units are not used.
    const double t = Value(f, *type, p);
    if (!(t >= 0.0 && t < static_cast<double>(file->formats.size()))) return;
    auto& target = file->formats[static_cast<std::size_t>(t)];
    if (!target) return;
    target->units = Text(f, *u, p);
    target->multipliers = Text(f, *m, p);
  } else if (f.name == "UNIT" || f.name == "MULT") {
    const auto id = f.Field("Id");
    const auto v = f.Field(f.name == "UNIT" ? "Label" : "Mult");
    if (!id || !v) return;
    const double idv = Value(f, *id, p);
    if (!(idv >= -128.0 && idv < 256.0)) return;  // not a character: names no unit
    const char c = static_cast<char>(static_cast<int>(idv));
    if (f.name == "UNIT")
      file->units[c] = Text(f, *v, p);
    else
      file->multipliers[c] = Value(f, *v, p);
  } else if (f.name == "PARM") {
    const auto name = f.Field("Name"), value = f.Field("Value");
    if (!name || !value) return;
    std::string key = Text(f, *name, p);
    const double v = Value(f, *value, p);
    const auto [it, inserted] = file->parameters.try_emplace(key, v);
    if (inserted) return;
    ++file->parameter_changes;
    std::uint64_t t_us = 0;  // a damaged TimeUS (negative, NaN, huge) is no time
    if (const auto t = f.Field("TimeUS")) {
      const double x = Value(f, *t, p);
      if (x >= 0 && x < 1.8e19) t_us = static_cast<std::uint64_t>(x);
    }
    file->changes.push_back({std::move(key), v, t_us});
  }
}

}  // namespace

bool HasMagic(std::string_view bytes) {
  return bytes.size() >= 3 && static_cast<std::uint8_t>(bytes[0]) == kHead1 &&
         static_cast<std::uint8_t>(bytes[1]) == kHead2 &&
         static_cast<std::uint8_t>(bytes[2]) == kFmtType;
}

std::size_t FieldSize(char c) {
  switch (c) {
    case 'b':
    case 'B':
    case 'M':
      return 1;
    case 'h':
    case 'H':
    case 'c':
    case 'C':
      return 2;
    case 'i':
    case 'I':
    case 'f':
    case 'e':
    case 'E':
    case 'L':
    case 'n':
      return 4;
    case 'q':
    case 'Q':
    case 'd':
      return 8;
    case 'N':
      return 16;
    case 'Z':
    case 'a':
      return 64;
    default:
      return 0;
  }
}

std::optional<std::size_t> Format::Field(std::string_view label) const {
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == label) return i;
  return std::nullopt;
}

const Format* File::Find(std::string_view name) const {
  for (const auto& f : formats)
    if (f && f->name == name) return &*f;
  return nullptr;
}

double Value(const Format& f, std::size_t index, std::span<const std::uint8_t> payload) {
  const std::uint8_t* p = payload.data() + f.offsets[index];
  switch (f.format[index]) {
    case 'b':
      return static_cast<std::int8_t>(*p);
    case 'B':
    case 'M':
      return *p;
    case 'h':
      return Load<std::int16_t>(p);
    case 'H':
      return Load<std::uint16_t>(p);
    case 'i':
      return Load<std::int32_t>(p);
    case 'I':
      return Load<std::uint32_t>(p);
    case 'q':
      return static_cast<double>(Load<std::int64_t>(p));
    case 'Q':
      return static_cast<double>(Load<std::uint64_t>(p));
    case 'f':
      return Load<float>(p);
    case 'd':
      return Load<double>(p);
    case 'c':
      return Load<std::int16_t>(p) / 100.0;
    case 'C':
      return Load<std::uint16_t>(p) / 100.0;
    case 'e':
      return Load<std::int32_t>(p) / 100.0;
    case 'E':
      return Load<std::uint32_t>(p) / 100.0;
    case 'L':
      return Load<std::int32_t>(p) * 1e-7;
    default:
      return std::numeric_limits<double>::quiet_NaN();
  }
}

std::string Text(const Format& f, std::size_t index, std::span<const std::uint8_t> payload) {
  return Trimmed(payload.data() + f.offsets[index], FieldSize(f.format[index]));
}

File Parse(std::string_view bytes_in, const std::string& path, const MessageVisitor& visitor) {
  const std::span<const std::uint8_t> b(reinterpret_cast<const std::uint8_t*>(bytes_in.data()),
                                        bytes_in.size());
  File file;
  file.file_size = b.size();
  if (!HasMagic(bytes_in))
    throw InputError(path, "offset 0: not a DataFlash log (no FMT message header A3 95 80)");
  constexpr std::size_t kFmtLength = 89;
  std::size_t pos = 0;
  while (pos < b.size()) {
    if (pos + 3 > b.size()) {  // a header cut by the end of the file
      file.truncated = true;
      file.truncated_at = pos;
      break;
    }
    const std::uint8_t type = b[pos + 2];
    const bool head = b[pos] == kHead1 && b[pos + 1] == kHead2;
    const std::optional<Format>* known = head ? &file.formats[type] : nullptr;
    if (!head || !(type == kFmtType || *known)) {
      // Not a message start: skip to the next A3 95 (counted).
      std::size_t next = pos + 1;
      while (next + 1 < b.size() && !(b[next] == kHead1 && b[next + 1] == kHead2)) ++next;
      if (next + 1 >= b.size()) next = b.size();
      file.skipped_bytes += next - pos;
      ++file.resyncs;
      pos = next;
      continue;
    }
    const std::size_t length = type == kFmtType ? kFmtLength : (*known)->length;
    if (pos + length > b.size()) {
      file.truncated = true;
      file.truncated_at = pos;
      break;
    }
    const std::span<const std::uint8_t> payload = b.subspan(pos + 3, length - 3);
    if (type == kFmtType) {
      Format f = ParseFmt(payload, path, pos);
      if (f.type == kFmtType && f.length != kFmtLength)
        throw InputError(path, fmt::format("offset {}: FMT describes itself with {} bytes, not {}",
                                           pos, f.length, kFmtLength));
      const std::uint8_t t = f.type;
      if (!file.formats[t] || file.formats[t]->format != f.format ||
          file.formats[t]->length != f.length)
        file.formats[t] = std::move(f);
      if (!file.formats[kFmtType]) {  // a log whose FMT of FMT comes later
        Format self;
        self.type = kFmtType;
        self.length = kFmtLength;
        self.name = "FMT";
        self.format = "BBnNZ";
        self.labels = {"Type", "Length", "Name", "Format", "Columns"};
        self.offsets = {0, 1, 2, 6, 22};
        file.formats[kFmtType] = std::move(self);
      }
    }
    Format& f = *file.formats[type];
    ++f.messages;
    ++file.messages;
    if (type != kFmtType) Describe(&file, f, payload);
    if (visitor) visitor(f, payload);
    pos += length;
  }
  return file;
}

}  // namespace thermocal::chamber::dataflash
