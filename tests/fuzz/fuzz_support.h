#pragma once
// Shared by the libFuzzer targets (tests/fuzz/*_fuzz.cc, built by scripts/fuzz.sh): the oracle
// check, the input file for the log reader, the checks on an accepted log and on a document that
// is written back and read again. A failed oracle prints what failed and aborts, which libFuzzer
// reports as a crash with the input saved. Only chamber::InputError may leave the parsers: the
// targets catch that and nothing else, so any other exception ends in std::terminate (a crash).

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"

namespace thermocal::fuzz {

#define FUZZ_CHECK(cond, ...)                                                               \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      std::fprintf(stderr, "fuzz oracle failed at %s:%d: %s\n", __FILE__, __LINE__, #cond); \
      std::fprintf(stderr, "%s\n", fmt::format(__VA_ARGS__).c_str());                       \
      std::abort();                                                                         \
    }                                                                                       \
  } while (0)

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// FNV-1a of the input: chooses read options, so that one input always gets the same ones.
inline std::uint64_t Hash(std::string_view s) {
  std::uint64_t h = 1469598103934665603ull;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h;
}

/// The file the reader targets write their input to: one per process, in memory when possible.
inline const std::string& InputPath(const char* name) {
  static const std::string path = [&] {
    const char* dir = std::getenv("THERMOCAL_FUZZ_TMP");
    std::string d = dir ? dir : (::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp");
    return d + "/thermocal-fuzz-" + std::to_string(::getpid()) + "-" + name;
  }();
  return path;
}

inline void WriteInput(const std::string& path, std::string_view bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  FUZZ_CHECK(f.good(), "cannot write {}", path);
}

/// Serialises with the strict serialiser: throws (a crash) if an invalid UTF-8 string reached a
/// document, which ValidUtf8 at the entry points must prevent.
inline std::string StrictDump(const nlohmann::json& j) { return j.dump(); }

/// Reader options chosen by the input's hash: skip policy, time unit, encoding, line limits, a
/// sample rate.
inline chamber::ReadOptions OptionsFor(std::uint64_t h) {
  chamber::ReadOptions o;
  if (h & 1) {
    o.on_bad_line = chamber::BadLinePolicy::kSkip;
    o.max_bad_fraction = 1.0;
  }
  switch ((h >> 1) & 7) {
    case 1:
      o.time_unit = chamber::Unit::kIso8601;
      break;
    case 2:
      o.time_unit = chamber::Unit::kTimeOfDay;
      break;
    case 3:
      o.time_unit = chamber::Unit::kMilliseconds;
      break;
    case 4:
      o.time_unit = chamber::Unit::kHours;
      break;
    default:
      break;
  }
  const chamber::TextEncoding encodings[] = {
      chamber::TextEncoding::kAuto, chamber::TextEncoding::kUtf8, chamber::TextEncoding::kLatin1,
      chamber::TextEncoding::kWindows1252};
  o.encoding = encodings[(h >> 4) & 3];
  if ((h >> 6) & 1) o.max_line_bytes = chamber::kMinLineLimit;
  if ((h >> 7) & 1) o.max_header_bytes = chamber::kMinLineLimit;
  if (((h >> 8) & 7) == 0) o.rate_hz = 50.0;
  if (((h >> 11) & 7) == 0) o.has_header = false;
  o.compute_hash = ((h >> 14) & 3) == 0;
  return o;
}

/// An accepted log: what the reader promises (docs/log-format.md).
inline void CheckLog(const chamber::ChamberLog& log, const chamber::ReadOptions& o) {
  using chamber::Column;
  const std::size_t n = log.rows();
  FUZZ_CHECK(n > 0, "an accepted log with no rows");
  FUZZ_CHECK(log.report.rows_read == n, "rows_read {} != rows {}", log.report.rows_read, n);
  FUZZ_CHECK(log.report.data_lines == n + log.report.lines_skipped, "line accounting");
  bool temp = false, sensor = false;
  for (int c = 0; c < chamber::kNumColumns; ++c) {
    const auto col = static_cast<Column>(c);
    if (!log.Has(col)) continue;
    FUZZ_CHECK(log[col].size() == n, "column {} has {} rows, time {}", c, log[col].size(), n);
    temp |= chamber::IsTemperature(col);
    sensor |= chamber::IsSensorChannel(col);
    for (double v : log[col]) {
      FUZZ_CHECK(std::isfinite(v), "column {}: non-finite value {}", c, v);
      if (chamber::IsTemperature(col))
        FUZZ_CHECK(v >= o.temp_min_c && v <= o.temp_max_c, "temperature {} out of range", v);
    }
  }
  FUZZ_CHECK(temp && sensor, "a log without a temperature or a sensor column");
  const auto& t = log.time();
  for (std::size_t i = 0; i < n; ++i) {
    FUZZ_CHECK(std::abs(t[i]) <= 1e12, "time {} beyond +-1e12 s", t[i]);
    if (i > 0)
      FUZZ_CHECK(t[i] > t[i - 1], "time not increasing at row {}: {} then {}", i, t[i - 1], t[i]);
  }
  for (const auto& [k, v] : log.metadata)
    FUZZ_CHECK(chamber::IsValidUtf8(k) && chamber::IsValidUtf8(v), "metadata not UTF-8");
  (void)StrictDump(chamber::ToJson(log.report));
  (void)StrictDump(nlohmann::json(log.metadata));
}

struct ReadOutcome {
  std::optional<chamber::ChamberLog> log;
  std::string error;
};

inline ReadOutcome Read(const std::string& path, const chamber::ReadOptions& o) {
  ReadOutcome r;
  try {
    r.log = chamber::ReadLog(path, o);
  } catch (const chamber::InputError& e) {
    r.error = e.what();
    FUZZ_CHECK(chamber::IsValidUtf8(e.what()), "a message that is not UTF-8: {}",
               chamber::ValidUtf8(e.what()));
  }
  return r;
}

/// Reads `path` twice: serially on the fast path with one window size, and on the general path
/// with a 61-byte window in 37-byte ranges on 2 threads (the parallel parse, chamber/reader.h).
/// Both must agree exactly (the same error, or bit-identical logs and reports).
inline void CheckReads(const std::string& path, const chamber::ReadOptions& o) {
  chamber::ReadOptions fast = o, slow = o;
  fast.window_bytes = 4096;
  fast.fast_path = true;
  fast.threads = 1;
  fast.range_bytes = 0;
  slow.window_bytes = 61;
  slow.fast_path = false;
  slow.threads = 2;
  slow.range_bytes = 37;
  const ReadOutcome a = Read(path, fast), b = Read(path, slow);
  FUZZ_CHECK(a.log.has_value() == b.log.has_value(), "fast: '{}' / general: '{}'", a.error,
             b.error);
  if (!a.log) {
    FUZZ_CHECK(a.error == b.error, "different errors:\n  fast:    {}\n  general: {}", a.error,
               b.error);
    return;
  }
  CheckLog(*a.log, o);
  for (int c = 0; c < chamber::kNumColumns; ++c) {
    const auto& x = a.log->columns[c];
    const auto& y = b.log->columns[c];
    FUZZ_CHECK(x.size() == y.size(), "column {} sizes differ", c);
    for (std::size_t i = 0; i < x.size(); ++i)
      FUZZ_CHECK(std::memcmp(&x[i], &y[i], sizeof(double)) == 0,
                 "column {} row {}: fast {} general {}", c, i, x[i], y[i]);
  }
  FUZZ_CHECK(a.log->metadata == b.log->metadata, "metadata differ");
  FUZZ_CHECK(
      StrictDump(chamber::ToJson(a.log->report)) == StrictDump(chamber::ToJson(b.log->report)),
      "reports differ");
}

/// A JSON input document: parsed with positions. nullopt when it is not JSON (an InputError).
inline std::optional<chamber::JsonDocument> ParseDocument(std::string_view text, const char* name) {
  try {
    return chamber::JsonDocument::Parse(std::string(text), name);
  } catch (const chamber::InputError&) {
    return std::nullopt;
  }
}

/// A document written back must read again, without an error.
template <class Read>
auto ReadBack(const std::string& text, const char* name, Read read) {
  try {
    const chamber::JsonDocument doc = chamber::JsonDocument::Parse(text, name);
    return read(doc.Root());
  } catch (const chamber::InputError& e) {
    FUZZ_CHECK(false, "a document written back does not read: {}\n{}", e.what(), text);
    throw;
  }
}

}  // namespace thermocal::fuzz
