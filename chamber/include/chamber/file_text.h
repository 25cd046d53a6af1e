#pragma once
/// \file file_text.h
/// \brief Reading a whole input file once, with a size limit, and its SHA-256.
///
/// Every JSON input (column map, model.json, lag.json, spec, profile, sensor description) is read
/// through ReadFileText: one read of the bytes, so the SHA-256 recorded in an output's provenance
/// is the hash of exactly the bytes that were parsed. The size limit keeps a wrong argument
/// (`--spec /dev/zero`, a 2 GB log given as a model) from filling the memory: the read stops at
/// the limit and names it.

#include <cstddef>
#include <string>
#include <string_view>

namespace thermocal::chamber {

/// The default limit for JSON documents: 16 MiB. thermocal's own documents are a few kB to a few
/// hundred kB (a model.json with six channels, covariances and provenance is ~40 kB); the parsed
/// JSON takes up to ~20x the text in memory, so 16 MiB of text stays well under a GB.
inline constexpr std::size_t kMaxDocumentBytes = std::size_t{16} << 20;

struct FileText {
  std::string text;    ///< the file's bytes
  std::string sha256;  ///< lowercase hex SHA-256 of `text`
};

/// Reads all of `path` (a regular file, or a pipe / device read until its end). `what` names the
/// file in messages ("model file"). Throws InputError: cannot open (with the reason), is a
/// directory, read error, or larger than `max_bytes` (checked from the size of a regular file
/// before reading, and by reading at most max_bytes + 1 bytes of anything else).
FileText ReadFileText(const std::string& path, std::string_view what,
                      std::size_t max_bytes = kMaxDocumentBytes);

/// Lowercase hex SHA-256 of `bytes` (OpenSSL libcrypto).
std::string Sha256Hex(std::string_view bytes);

/// Lowercase hex SHA-256 of the whole file at `path`, read in 1 MiB pieces (any size). Throws
/// InputError naming the file when it cannot be opened or read.
std::string FileSha256Hex(const std::string& path);

/// The file name of `path` without its directory and its last extension ("data/a.json" -> "a").
std::string FileStem(std::string_view path);

/// "16 MiB", "64 KiB", "1000 bytes": a byte count for messages.
std::string ByteCount(std::size_t bytes);

}  // namespace thermocal::chamber
