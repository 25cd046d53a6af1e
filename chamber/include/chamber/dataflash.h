#pragma once
/// \file dataflash.h
/// \brief ArduPilot DataFlash (.bin) logs: the self-description (FMT, FMTU, UNIT, MULT), the
/// parameters (PARM) and every message handed to a visitor.
///
/// Implemented from ArduPilot's published log format (AP_Logger LogStructure.h's format
/// characters, the DataFlash log documentation): each message is 0xA3 0x95, a type byte, then the
/// fields of that type's FMT, packed. FMT (type 128, describing itself): uint8 type, uint8
/// length (the whole message, header included), char[4] name, char[16] format, char[64]
/// labels (comma separated). Format characters: b B h H i I q Q (integers), f d (float,
/// double), n N Z (char[4], [16], [64]), a (int16[32]), c C e E (int16/uint16/int32/uint32
/// holding value*100), L (int32 degrees*1e7), M (uint8 flight mode).
/// FMTU (TimeUS, FmtType, UnitIds, MultIds) gives each field a unit and multiplier id, UNIT
/// (TimeUS, Id, Label) and MULT (TimeUS, Id, Mult) name them. PARM (TimeUS, Name, Value[,
/// Default]) logs the parameters.
///
/// Damage: bytes that are not a message start (no 0xA3 0x95, or a type without a FMT) are
/// skipped up to the next 0xA3 0x95 and counted (`skipped_bytes`, `resyncs`); a log cut
/// mid-message (power lost, a copy cut short) is read up to the cut: `truncated`, `truncated_at`.
/// InputError (with the byte offset) for a file that does not start with a message header or
/// whose FMT messages contradict themselves (a length that does not match the format string,
/// an unknown format character).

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

namespace thermocal::chamber::dataflash {

inline constexpr std::uint8_t kHead1 = 0xA3, kHead2 = 0x95, kFmtType = 128;
/// True when `bytes` starts with a FMT message header (A3 95 80).
bool HasMagic(std::string_view bytes);

/// Bytes of one field of format character `c` (0 for an unknown character).
std::size_t FieldSize(char c);

struct Format {
  std::uint8_t type = 0;
  std::size_t length = 0;  ///< whole message, 3-byte header included
  std::string name;        ///< "IMU", "PARM", ...
  std::string format;      ///< format characters, one per field
  std::vector<std::string> labels;
  std::vector<std::size_t> offsets;  ///< of each field, from the start of the payload
  std::string units, multipliers;    ///< FMTU ids, one per field ("" when no FMTU)
  std::size_t messages = 0;          ///< messages of this type read
  /// Index of the field labelled `label`; nullopt if none.
  std::optional<std::size_t> Field(std::string_view label) const;
};

/// Everything but the messages' contents.
struct File {
  std::array<std::optional<Format>, 256> formats;
  std::map<char, std::string> units;         ///< UNIT: id -> label ("rad/s", "degC", ...)
  std::map<char, double> multipliers;        ///< MULT: id -> factor
  std::map<std::string, double> parameters;  ///< PARM: the first value of each name
  std::size_t parameter_changes = 0;         ///< later PARM messages for a name already seen
  /// Those later PARM messages in file order: name, value and TimeUS (0 when PARM has none).
  struct ParameterChange {
    std::string name;
    double value = 0.0;
    std::uint64_t timestamp_us = 0;
  };
  std::vector<ParameterChange> changes;
  std::size_t messages = 0;
  std::size_t skipped_bytes = 0, resyncs = 0;  ///< damage skipped
  bool truncated = false;
  std::size_t truncated_at = 0;  ///< offset of the cut message's header
  std::size_t file_size = 0;

  /// The format named `name`; nullptr if none.
  const Format* Find(std::string_view name) const;
};

/// The value of field `index` of a message of `format` (payload = the bytes after the 3-byte
/// header), scaled as the format character says (c, C, e, E: /100; L: 1e-7). Numeric fields only;
/// NaN for a string field.
double Value(const Format& format, std::size_t index, std::span<const std::uint8_t> payload);
/// The text of a string field (n, N, Z), trailing NULs removed.
std::string Text(const Format& format, std::size_t index, std::span<const std::uint8_t> payload);

/// Called for every message with a known format (FMT, FMTU, UNIT, MULT, PARM included).
using MessageVisitor = std::function<void(const Format&, std::span<const std::uint8_t>)>;

/// Parses `bytes` (the whole file; `path` for messages). `visitor` may be empty.
File Parse(std::string_view bytes, const std::string& path, const MessageVisitor& visitor);

}  // namespace thermocal::chamber::dataflash
