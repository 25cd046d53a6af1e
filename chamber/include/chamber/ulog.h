#pragma once
/// \file ulog.h
/// \brief PX4 ULog files: the format parsed into formats, subscriptions, parameters and strings,
/// with the data messages handed to a visitor.
///
/// Implemented from the published ULog file format (docs.px4.io, "ULog File Format"): a 16-byte
/// header (magic "ULog" 0x01 0x12 0x35, version byte, uint64 start timestamp in µs), then
/// messages, each a 3-byte header (uint16 msg_size counting the bytes after the header, uint8
/// msg_type) and msg_size bytes. Little endian throughout.
///
///   Definitions section: 'B' flag bits (compat/incompat flags, appended-data offsets; first
///   message when present), 'F' formats ("name:type field;type field;..." with arrays type[n]
///   and nested formats as types), 'I' info ("type key" and a value), 'M' multi-info (continued
///   values joined), 'P' parameters (int32_t or float), 'Q' default parameters.
///   Data section (from the first 'A'): 'A' subscriptions (multi_id, msg_id, format name),
///   'R' unsubscriptions, 'D' data (msg_id then the fields, packed as the format lists them, no
///   implicit alignment; trailing `_padding` fields may be left out of the message), 'L' logged
///   and 'C' tagged strings, 'S' sync, 'O' dropouts, 'P' parameter changes, 'I'/'M' infos.
///
/// Appended data (incompat flag bit 0 with nonzero offsets): the data section ends at the first
/// appended offset (a message cut there is counted in `cut_messages`) and continues at each
/// offset. Unknown message types are skipped by their size and counted (the spec asks readers to
/// ignore them); any other incompatible flag bit is refused.
///
/// Errors (InputError naming the file and the byte offset, "offset N"): not a ULog, a version
/// other than 1, unknown incompatible flags, a message whose content contradicts the format
/// (an 'F' that does not parse, a 'D' shorter than its format without trailing padding, a 'D'
/// for an unknown msg_id, appended offsets out of order). A file cut mid-message is read up to
/// the cut: `truncated` with `truncated_at` says where (a flight controller losing power leaves
/// such files; the caller reports it).

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace thermocal::chamber::ulog {

/// The 16-byte file magic's first 7 bytes.
inline constexpr std::array<unsigned char, 7> kMagic = {0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35};
/// True when `bytes` starts with the ULog magic.
bool HasMagic(std::string_view bytes);

enum class FieldType : std::uint8_t {
  kInt8,
  kUInt8,
  kInt16,
  kUInt16,
  kInt32,
  kUInt32,
  kInt64,
  kUInt64,
  kFloat,
  kDouble,
  kBool,
  kChar,
  kNested,  ///< another format, by name
};
/// Bytes of a scalar of a basic type (0 for kNested).
std::size_t ScalarSize(FieldType t);

struct Field {
  std::string type_name;  ///< "float", "uint8_t", ... or a nested format's name
  FieldType type = FieldType::kUInt8;
  bool is_array = false;       ///< type[n]
  std::size_t array_size = 0;  ///< n of type[n] (may be 0: an info's empty char[0])
  std::string name;
  std::size_t offset = 0;  ///< bytes from the start of the fields (after a D's msg_id)
  std::size_t size = 0;    ///< bytes, the whole array
  bool IsPadding() const { return name.starts_with("_padding"); }
};

struct Format {
  std::string name;
  std::vector<Field> fields;
  std::size_t size = 0;             ///< bytes of all fields
  std::size_t size_no_padding = 0;  ///< bytes up to the end of the last non-padding field
};

/// One 'A' message: a logged instance of a format.
struct Subscription {
  std::uint16_t msg_id = 0;
  std::uint8_t multi_id = 0;  ///< instance of a multi-instance topic (sensor_gyro 0, 1, 2, ...)
  std::string message_name;   ///< the format's name
  const Format* format = nullptr;
  std::size_t data_messages = 0;  ///< 'D' messages read for it
  bool removed = false;           ///< an 'R' ended it
  std::size_t index = 0;          ///< position in File::subscriptions
};

/// A 'P' (or 'Q') parameter: int32_t or float.
struct Parameter {
  std::string name;
  bool is_float = false;
  double value = 0.0;
  std::uint8_t default_types = 0;  ///< 'Q' only: bit 0 system default, bit 1 airframe default
};

/// A 'P' message in the data section: a parameter changed while logging. ULog's 'P' carries no
/// time; `timestamp_us` is that of the data message read last before it (0 when none was).
struct ParameterChange {
  Parameter parameter;
  std::uint64_t timestamp_us = 0;
};

/// An 'L' or 'C' string.
struct LoggedString {
  std::uint8_t level = 0;  ///< '0'..'7' (syslog levels, as ASCII digits)
  std::optional<std::uint16_t> tag;
  std::uint64_t timestamp_us = 0;
  std::string text;
};

/// Everything in a ULog file except the data messages' contents.
/// Move-only: subscriptions point into `formats`.
struct File {
  File() = default;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  File(File&&) = default;
  File& operator=(File&&) = default;

  std::uint8_t version = 0;
  std::uint64_t start_timestamp_us = 0;
  std::array<std::uint8_t, 8> compat_flags{}, incompat_flags{};
  std::array<std::uint64_t, 3> appended_offsets{};
  std::map<std::string, Format, std::less<>> formats;
  std::map<std::string, std::string> info;        ///< key -> value as text (numbers formatted)
  std::map<std::string, std::string> multi_info;  ///< key -> values, continued ones joined
  std::map<std::string, Parameter> parameters;    ///< the values at the start of the log
  std::size_t parameter_changes = 0;              ///< 'P' messages in the data section
  std::vector<ParameterChange> changes;           ///< those messages, in file order
  std::vector<Parameter> default_parameters;      ///< 'Q' messages
  std::vector<Subscription> subscriptions;        ///< in file order
  std::vector<LoggedString> strings;              ///< 'L' and 'C', in file order
  std::size_t data_messages = 0, sync_messages = 0, dropouts = 0, removed = 0;
  std::uint64_t dropout_ms = 0;      ///< total duration of the dropouts
  std::size_t unknown_messages = 0;  ///< messages of unknown types, skipped by their size
  std::size_t cut_messages = 0;      ///< messages cut by an appended-data offset
  bool truncated = false;            ///< the file ends inside a message
  std::size_t truncated_at = 0;      ///< offset of that message's header
  std::size_t file_size = 0;

  /// The subscription of `name` with `multi_id`; nullptr if none.
  const Subscription* Find(std::string_view name, std::uint8_t multi_id) const;
};

/// Reads the value of one scalar field (or one array element) of a data message.
struct FieldReader {
  FieldType type = FieldType::kUInt8;
  std::size_t offset = 0;
  /// The value as a double. `fields` must hold offset + ScalarSize(type) bytes.
  double Read(std::span<const std::uint8_t> fields) const;
  std::uint64_t ReadUInt64(std::span<const std::uint8_t> fields) const;
};

/// The reader of `path` in `format`: "x", "nested.field", "array[2]" (combinations too).
/// nullopt when there is no such basic-typed field.
std::optional<FieldReader> FindField(const File& file, const Format& format, std::string_view path);

/// Called for each 'D' message: its subscription and its fields (the bytes after msg_id, padded
/// with zeros to the format's size when trailing padding was left out).
using DataVisitor = std::function<void(const Subscription&, std::span<const std::uint8_t>)>;

/// Parses `bytes` (the whole file; `path` for messages). `visitor` may be empty.
File Parse(std::string_view bytes, const std::string& path, const DataVisitor& visitor);

}  // namespace thermocal::chamber::ulog
