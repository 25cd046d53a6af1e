#include "chamber/ulog.h"

#include <fmt/core.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "binary_util.h"
#include "chamber/input_error.h"

namespace thermocal::chamber::ulog {
namespace {

using binary::Load;

// A basic type by its ULog name; nullopt for a nested format's name.
std::optional<FieldType> BasicType(std::string_view t) {
  static constexpr std::pair<std::string_view, FieldType> kTypes[] = {
      {"int8_t", FieldType::kInt8},   {"uint8_t", FieldType::kUInt8},
      {"int16_t", FieldType::kInt16}, {"uint16_t", FieldType::kUInt16},
      {"int32_t", FieldType::kInt32}, {"uint32_t", FieldType::kUInt32},
      {"int64_t", FieldType::kInt64}, {"uint64_t", FieldType::kUInt64},
      {"float", FieldType::kFloat},   {"double", FieldType::kDouble},
      {"bool", FieldType::kBool},     {"char", FieldType::kChar}};
  for (const auto& [name, type] : kTypes)
    if (name == t) return type;
  return std::nullopt;
}

struct Where {
  const std::string& path;
  std::size_t offset;
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(path, fmt::format("offset {}: {}", offset, what));
  }
};

// "type name" or "type[n] name" into a Field (offset and size set by Resolve).
Field ParseField(std::string_view text, const Where& at) {
  const std::size_t space = text.find(' ');
  if (space == std::string_view::npos || space == 0 || space + 1 >= text.size())
    at.Fail(fmt::format("format field '{}' is not 'type name'", text));
  Field f;
  std::string_view type = text.substr(0, space);
  f.name = std::string(text.substr(space + 1));
  if (const std::size_t br = type.find('['); br != std::string_view::npos) {
    if (type.back() != ']') at.Fail(fmt::format("format field type '{}' has no closing ]", type));
    const std::string_view n = type.substr(br + 1, type.size() - br - 2);
    std::size_t count = 0;
    for (char c : n) {
      if (c < '0' || c > '9' || count > 100000)
        at.Fail(fmt::format("format field type '{}': bad array size", type));
      count = count * 10 + static_cast<std::size_t>(c - '0');
    }
    f.array_size = count;  // 0 happens: an info's empty char[0] value
    f.is_array = true;
    type = type.substr(0, br);
  }
  f.type_name = std::string(type);
  f.type = BasicType(type).value_or(FieldType::kNested);
  return f;
}

// "name:type field;type field;..." into a Format (unresolved).
Format ParseFormat(std::string_view text, const Where& at) {
  const std::size_t colon = text.find(':');
  if (colon == std::string_view::npos || colon == 0)
    at.Fail("format message without 'name:' (" + std::string(text.substr(0, 40)) + ")");
  Format f;
  f.name = std::string(text.substr(0, colon));
  std::string_view rest = text.substr(colon + 1);
  while (!rest.empty()) {
    const std::size_t semi = rest.find(';');
    const std::string_view item = rest.substr(0, semi);
    if (!item.empty()) f.fields.push_back(ParseField(item, at));
    if (semi == std::string_view::npos) break;
    rest.remove_prefix(semi + 1);
  }
  if (f.fields.empty()) at.Fail("format '" + f.name + "' has no fields");
  return f;
}

// Offsets and sizes of `f`'s fields, nested formats resolved first. Cycles and unknown types are
// errors.
void Resolve(File* file, Format* f, int depth, const Where& at) {
  if (f->size > 0) return;
  if (depth > 16) at.Fail("format '" + f->name + "' nests too deep (a cycle?)");
  std::size_t offset = 0, end_no_padding = 0;
  for (Field& field : f->fields) {
    std::size_t elem = ScalarSize(field.type);
    if (field.type == FieldType::kNested) {
      const auto it = file->formats.find(field.type_name);
      if (it == file->formats.end())
        at.Fail(fmt::format("format '{}': field '{}' has unknown type '{}'", f->name, field.name,
                            field.type_name));
      Resolve(file, &it->second, depth + 1, at);
      elem = it->second.size;
    }
    field.offset = offset;
    field.size = elem * (field.is_array ? field.array_size : 1);
    offset += field.size;
    if (!field.IsPadding()) end_no_padding = offset;
  }
  f->size = offset;
  f->size_no_padding = end_no_padding;
}

// A value of `type` (basic, maybe an array) as text: strings as they are, numbers joined by ','.
std::string ValueText(const Field& type, std::span<const std::uint8_t> v) {
  if (type.type == FieldType::kChar)
    return std::string(reinterpret_cast<const char*>(v.data()), v.size());
  const std::size_t n = ScalarSize(type.type);
  if (n == 0) return {};
  std::string s;
  for (std::size_t i = 0; i + n <= v.size(); i += n) {
    const FieldReader r{type.type, i};
    if (!s.empty()) s += ',';
    if (type.type == FieldType::kUInt64 || type.type == FieldType::kInt64)
      s += type.type == FieldType::kUInt64 ? fmt::format("{}", r.ReadUInt64(v))
                                           : fmt::format("{}", Load<std::int64_t>(v.data() + i));
    else
      s += fmt::format("{}", r.Read(v));
  }
  return s;
}

// "type name" key and value bytes of an I/M/P/Q message.
struct KeyValue {
  Field type;  // type_name, type, array_size; name = the key
  std::span<const std::uint8_t> value;
};
KeyValue SplitKeyValue(std::span<const std::uint8_t> body, std::size_t key_at, const Where& at) {
  if (body.size() < key_at + 1) at.Fail("key-value message too short");
  const std::size_t key_len = body[key_at];
  if (body.size() < key_at + 1 + key_len) at.Fail("key length beyond the message");
  const std::string_view key(reinterpret_cast<const char*>(body.data() + key_at + 1), key_len);
  KeyValue kv{ParseField(key, at), body.subspan(key_at + 1 + key_len)};
  if (kv.type.type == FieldType::kNested)
    at.Fail(fmt::format("key '{}' has a type that is not a basic type", key));
  return kv;
}

Parameter MakeParameter(const KeyValue& kv, const Where& at) {
  Parameter p;
  p.name = kv.type.name;
  p.is_float = kv.type.type == FieldType::kFloat || kv.type.type == FieldType::kDouble;
  const std::size_t n = ScalarSize(kv.type.type);
  if (kv.type.is_array || kv.value.size() < n)
    at.Fail(fmt::format("parameter '{}' of type {} has {} value bytes", p.name, kv.type.type_name,
                        kv.value.size()));
  p.value = FieldReader{kv.type.type, 0}.Read(kv.value);
  return p;
}

// The state of one parse: the file being built and the msg_id lookup.
class Parser {
 public:
  Parser(std::string_view bytes, const std::string& path, const DataVisitor& visitor)
      : bytes_(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()),
        path_(path),
        visitor_(visitor),
        by_id_(65536, -1) {}

  File Run();

 private:
  void Message(char type, std::span<const std::uint8_t> body, std::size_t at);
  void Flags(std::span<const std::uint8_t> body, const Where& at);
  void Subscribe(std::span<const std::uint8_t> body, const Where& at);
  void Data(std::span<const std::uint8_t> body, const Where& at);
  void Strings(char type, std::span<const std::uint8_t> body, const Where& at);

  std::span<const std::uint8_t> bytes_;
  const std::string& path_;
  const DataVisitor& visitor_;
  File file_;
  std::vector<int> by_id_;                 // msg_id -> index into file_.subscriptions, -1 = none
  std::vector<std::size_t> section_ends_;  // appended-data offsets, then the file size
  bool in_data_ = false;
  std::uint64_t last_timestamp_us_ = 0;  // of the last data message (its first field)
  std::vector<std::uint8_t> scratch_;    // a D message padded to its format's size
};

File Parser::Run() {
  file_.file_size = bytes_.size();
  if (bytes_.size() < 16 || !HasMagic({reinterpret_cast<const char*>(bytes_.data()), 7}))
    throw InputError(path_,
                     bytes_.size() < 16 &&
                             HasMagic({reinterpret_cast<const char*>(bytes_.data()), bytes_.size()})
                         ? "offset 0: file shorter than the 16-byte ULog header"
                         : "offset 0: not a ULog file (no ULog magic)");
  file_.version = bytes_[7];
  if (file_.version > 1)
    throw InputError(
        path_, fmt::format("offset 7: ULog version {} (this reader knows 0 and 1)", file_.version));
  file_.start_timestamp_us = Load<std::uint64_t>(bytes_.data() + 8);
  section_ends_ = {bytes_.size()};
  std::size_t pos = 16, section = 0;
  while (true) {
    const std::size_t end = section_ends_[section];
    const bool last = section + 1 == section_ends_.size();
    const bool whole_header = pos + 3 <= end;
    const std::size_t size = whole_header ? Load<std::uint16_t>(bytes_.data() + pos) : 0;
    if (pos >= end || !whole_header || pos + 3 + size > end) {
      if (pos < end) {  // a message runs past the end of its section
        if (last) {
          file_.truncated = true;
          file_.truncated_at = pos;
          break;
        }
        ++file_.cut_messages;
      }
      if (last) break;
      pos = end;
      ++section;
      continue;
    }
    Message(static_cast<char>(bytes_[pos + 2]), bytes_.subspan(pos + 3, size), pos);
    pos += 3 + size;
  }
  return std::move(file_);
}

void Parser::Message(char type, std::span<const std::uint8_t> body, std::size_t at_offset) {
  const Where at{path_, at_offset};
  auto text = [&](std::span<const std::uint8_t> b) {
    return std::string_view(reinterpret_cast<const char*>(b.data()), b.size());
  };
  switch (type) {
    case 'B':
      if (at_offset == 16)
        Flags(body, at);
      else
        ++file_.unknown_messages;  // a flag-bits message is only meaningful first
      return;
    case 'F': {
      Format f = ParseFormat(text(body), at);
      std::string name = f.name;
      file_.formats.insert_or_assign(std::move(name), std::move(f));
      return;
    }
    case 'I': {
      const KeyValue kv = SplitKeyValue(body, 0, at);
      file_.info[kv.type.name] = ValueText(kv.type, kv.value);
      return;
    }
    case 'M': {
      if (body.empty()) at.Fail("multi-info message without content");
      const KeyValue kv = SplitKeyValue(body, 1, at);
      std::string& v = file_.multi_info[kv.type.name];
      if (body[0] == 0) v.clear();
      v += ValueText(kv.type, kv.value);
      return;
    }
    case 'P': {
      Parameter p = MakeParameter(SplitKeyValue(body, 0, at), at);
      if (in_data_) {
        ++file_.parameter_changes;
        file_.parameters.try_emplace(p.name, p);
        file_.changes.push_back({p, last_timestamp_us_});
      } else {
        file_.parameters[p.name] = p;
      }
      return;
    }
    case 'Q': {
      if (body.empty()) at.Fail("default-parameter message without content");
      Parameter p = MakeParameter(SplitKeyValue(body, 1, at), at);
      p.default_types = body[0];
      file_.default_parameters.push_back(std::move(p));
      return;
    }
    case 'A':
      Subscribe(body, at);
      return;
    case 'R': {
      if (body.size() < 2) at.Fail("remove message shorter than its msg_id");
      const std::uint16_t id = Load<std::uint16_t>(body.data());
      if (by_id_[id] >= 0) file_.subscriptions[static_cast<std::size_t>(by_id_[id])].removed = true;
      by_id_[id] = -1;
      ++file_.removed;
      return;
    }
    case 'D':
      Data(body, at);
      return;
    case 'L':
    case 'C':
      Strings(type, body, at);
      return;
    case 'S':
      ++file_.sync_messages;
      return;
    case 'O':
      if (body.size() < 2) at.Fail("dropout message shorter than its duration");
      ++file_.dropouts;
      file_.dropout_ms += Load<std::uint16_t>(body.data());
      return;
    default:
      ++file_.unknown_messages;
      return;
  }
}

void Parser::Flags(std::span<const std::uint8_t> body, const Where& at) {
  if (body.size() < 40)
    at.Fail(fmt::format("flag-bits message of {} bytes (40 expected)", body.size()));
  std::copy_n(body.data(), 8, file_.compat_flags.begin());
  std::copy_n(body.data() + 8, 8, file_.incompat_flags.begin());
  for (int i = 0; i < 3; ++i)
    file_.appended_offsets[i] = Load<std::uint64_t>(body.data() + 16 + 8 * i);
  for (int byte = 0; byte < 8; ++byte) {
    const std::uint8_t unknown =
        byte == 0 ? file_.incompat_flags[0] & 0xFE : file_.incompat_flags[byte];
    if (unknown != 0)
      at.Fail(
          fmt::format("incompatible flag bit {} is set: a ULog feature this reader does not know",
                      byte * 8 + std::countr_zero(unknown)));
  }
  if ((file_.incompat_flags[0] & 1) == 0) return;  // no appended data
  std::vector<std::size_t> ends;
  std::size_t previous = at.offset + 3 + body.size();
  for (std::uint64_t off : file_.appended_offsets) {
    if (off == 0) break;
    if (off < previous || off > bytes_.size())
      at.Fail(fmt::format("appended-data offset {} is out of order or beyond the file ({} bytes)",
                          off, bytes_.size()));
    ends.push_back(static_cast<std::size_t>(off));
    previous = static_cast<std::size_t>(off);
  }
  ends.push_back(bytes_.size());
  section_ends_ = std::move(ends);
}

void Parser::Subscribe(std::span<const std::uint8_t> body, const Where& at) {
  if (body.size() < 4) at.Fail("subscription message too short");
  in_data_ = true;
  Subscription s;
  s.multi_id = body[0];
  s.msg_id = Load<std::uint16_t>(body.data() + 1);
  s.message_name.assign(reinterpret_cast<const char*>(body.data() + 3), body.size() - 3);
  const auto it = file_.formats.find(s.message_name);
  if (it == file_.formats.end())
    at.Fail("subscription to '" + s.message_name + "', which has no format message");
  Resolve(&file_, &it->second, 0, at);
  s.format = &it->second;
  s.index = file_.subscriptions.size();
  by_id_[s.msg_id] = static_cast<int>(file_.subscriptions.size());
  file_.subscriptions.push_back(std::move(s));
}

void Parser::Data(std::span<const std::uint8_t> body, const Where& at) {
  if (body.size() < 2) at.Fail("data message shorter than its msg_id");
  const std::uint16_t id = Load<std::uint16_t>(body.data());
  const int index = by_id_[id];
  if (index < 0) at.Fail(fmt::format("data message for msg_id {}, which has no subscription", id));
  Subscription& sub = file_.subscriptions[static_cast<std::size_t>(index)];
  std::span<const std::uint8_t> fields = body.subspan(2);
  const Format& f = *sub.format;
  if (fields.size() != f.size) {
    if (fields.size() < f.size_no_padding || fields.size() > f.size)
      at.Fail(
          fmt::format("data message of {} field bytes for '{}', whose format has {} ({} "
                      "without trailing padding)",
                      fields.size(), f.name, f.size, f.size_no_padding));
    scratch_.assign(f.size, 0);
    std::copy(fields.begin(), fields.end(), scratch_.begin());
    fields = scratch_;
  }
  ++sub.data_messages;
  ++file_.data_messages;
  // Every ULog format starts with `uint64_t timestamp` (the format's documented rule); a
  // foreign one that does not only mistimes the parameter changes that follow it.
  if (fields.size() >= 8) last_timestamp_us_ = Load<std::uint64_t>(fields.data());
  if (visitor_) visitor_(sub, fields);
}

void Parser::Strings(char type, std::span<const std::uint8_t> body, const Where& at) {
  const std::size_t head = type == 'L' ? 9 : 11;
  if (body.size() < head) at.Fail(fmt::format("logged-string message of {} bytes", body.size()));
  LoggedString s;
  s.level = body[0];
  if (type == 'C') s.tag = Load<std::uint16_t>(body.data() + 1);
  s.timestamp_us = Load<std::uint64_t>(body.data() + head - 8);
  s.text.assign(reinterpret_cast<const char*>(body.data() + head), body.size() - head);
  file_.strings.push_back(std::move(s));
}

}  // namespace

bool HasMagic(std::string_view bytes) {
  const std::size_t n = std::min(bytes.size(), kMagic.size());
  if (n == 0) return false;
  return std::memcmp(bytes.data(), kMagic.data(), n) == 0;
}

std::size_t ScalarSize(FieldType t) {
  switch (t) {
    case FieldType::kInt8:
    case FieldType::kUInt8:
    case FieldType::kBool:
    case FieldType::kChar:
      return 1;
    case FieldType::kInt16:
    case FieldType::kUInt16:
      return 2;
    case FieldType::kInt32:
    case FieldType::kUInt32:
    case FieldType::kFloat:
      return 4;
    case FieldType::kInt64:
    case FieldType::kUInt64:
    case FieldType::kDouble:
      return 8;
    case FieldType::kNested:
      return 0;
  }
  return 0;
}

const Subscription* File::Find(std::string_view name, std::uint8_t multi_id) const {
  for (const Subscription& s : subscriptions)
    if (s.message_name == name && s.multi_id == multi_id) return &s;
  return nullptr;
}

double FieldReader::Read(std::span<const std::uint8_t> fields) const {
  const std::uint8_t* p = fields.data() + offset;
  switch (type) {
    case FieldType::kInt8:
      return static_cast<std::int8_t>(*p);
    case FieldType::kUInt8:
    case FieldType::kBool:
    case FieldType::kChar:
      return *p;
    case FieldType::kInt16:
      return Load<std::int16_t>(p);
    case FieldType::kUInt16:
      return Load<std::uint16_t>(p);
    case FieldType::kInt32:
      return Load<std::int32_t>(p);
    case FieldType::kUInt32:
      return Load<std::uint32_t>(p);
    case FieldType::kInt64:
      return static_cast<double>(Load<std::int64_t>(p));
    case FieldType::kUInt64:
      return static_cast<double>(Load<std::uint64_t>(p));
    case FieldType::kFloat:
      return Load<float>(p);
    case FieldType::kDouble:
      return Load<double>(p);
    case FieldType::kNested:
      return 0.0;
  }
  return 0.0;
}

std::uint64_t FieldReader::ReadUInt64(std::span<const std::uint8_t> fields) const {
  const std::uint8_t* p = fields.data() + offset;
  switch (type) {
    case FieldType::kUInt64:
    case FieldType::kInt64:
      return Load<std::uint64_t>(p);
    case FieldType::kUInt32:
      return Load<std::uint32_t>(p);
    case FieldType::kInt32:
      return static_cast<std::uint64_t>(Load<std::int32_t>(p));
    default: {
      // Another type (a float, a char...): only a finite value in range converts; else 0.
      const double v = Read(fields);
      return std::isfinite(v) && v >= 0.0 && v < 18446744073709551616.0
                 ? static_cast<std::uint64_t>(v)
                 : 0;
    }
  }
}

std::optional<FieldReader> FindField(const File& file, const Format& format,
                                     std::string_view path) {
  const Format* f = &format;
  std::size_t base = 0;
  while (true) {
    const std::size_t dot = path.find('.');
    std::string_view part = path.substr(0, dot);
    std::size_t index = 0;
    bool indexed = false;
    if (const std::size_t br = part.find('['); br != std::string_view::npos && part.back() == ']') {
      indexed = true;
      for (char c : part.substr(br + 1, part.size() - br - 2)) {
        if (c < '0' || c > '9') return std::nullopt;
        index = index * 10 + static_cast<std::size_t>(c - '0');
      }
      part = part.substr(0, br);
    }
    const auto it = std::find_if(f->fields.begin(), f->fields.end(),
                                 [&](const Field& x) { return x.name == part; });
    if (it == f->fields.end()) return std::nullopt;
    if (indexed ? !it->is_array || index >= it->array_size : it->is_array) return std::nullopt;
    if (it->type == FieldType::kNested) {
      const auto nested = file.formats.find(it->type_name);
      if (nested == file.formats.end() || dot == std::string_view::npos) return std::nullopt;
      base += it->offset + index * nested->second.size;
      f = &nested->second;
      path.remove_prefix(dot + 1);
      continue;
    }
    if (dot != std::string_view::npos) return std::nullopt;
    return FieldReader{it->type, base + it->offset + index * ScalarSize(it->type)};
  }
}

File Parse(std::string_view bytes, const std::string& path, const DataVisitor& visitor) {
  return Parser(bytes, path, visitor).Run();
}

}  // namespace thermocal::chamber::ulog
