#pragma once
/// \file log_spill.h
/// \brief A text log parsed once, its rows kept in binary in an unnamed temporary file and handed
/// again to any number of later passes (issue 14: a command that needs several passes over a log
/// longer than memory parses it once).
///
/// SpilledLog::Read parses the log with StreamLog (reader.h: the same parser, errors and report,
/// the SHA-256 of the bytes parsed) and writes each chunk's columns, as the doubles parsed, to a
/// file opened with O_TMPFILE in the spill directory (SpillDirectory; where O_TMPFILE is not
/// supported, a mkstemp file unlinked at once): the file has no name, so nothing is left behind
/// whatever ends the process, and its blocks are freed when the SpilledLog goes. Each chunk of the
/// parse is written as parsed, column after column; Replay hands the rows to a RowConsumer in
/// pieces of consecutive chunks of kReplayPieceRows rows or more, read back with pread (the next
/// two pieces on a second thread while the consumer has one): the same doubles, bit for bit, as
/// the parse gave, and the memory of three pieces (about 4 MiB for 10 columns).
///
/// Why not parse again: parsing is about 90 % of a streamed pass's time (from_chars on every
/// field); reading the doubles back costs a copy from the page cache. And every pass sees the
/// same rows: the provenance hash is that of the bytes parsed, however the file changes later.
///
/// The spill takes 8 bytes per row and column present (about 0.7 times a typical CSV's bytes);
/// the page cache holds it while memory allows, the disk takes the rest. A write that fails (the
/// directory full, say) is a std::runtime_error naming the directory, the size needed and
/// THERMOCAL_SPILL_DIR.

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/reader.h"

namespace thermocal::chamber {

/// Rows per piece of SpilledLog::Replay (at least; the parse's chunks gathered): few enough that
/// three pieces (the one handed on, the two read ahead) stay small beside the consumers' windows.
inline constexpr std::size_t kReplayPieceRows = std::size_t{1} << 14;

/// Where spills go: $THERMOCAL_SPILL_DIR if set and not empty, else the system's temporary
/// directory (std::filesystem::temp_directory_path: $TMPDIR, else /tmp).
std::string SpillDirectory();

/// An unnamed temporary file in SpillDirectory() (O_TMPFILE; where that is not supported, a
/// mkstemp file unlinked at once): bytes appended, read back at any offset, freed when it goes.
/// `what` names its content in the errors (std::runtime_error: the directory, the bytes written,
/// the system's reason, THERMOCAL_SPILL_DIR).
class SpillFile {
 public:
  explicit SpillFile(std::string what);
  SpillFile(SpillFile&& other) noexcept;
  SpillFile& operator=(SpillFile&& other) noexcept;
  SpillFile(const SpillFile&) = delete;
  SpillFile& operator=(const SpillFile&) = delete;
  ~SpillFile();

  void Append(const void* data, std::size_t bytes);
  void ReadAt(std::uint64_t offset, void* data, std::size_t bytes) const;
  std::uint64_t size() const { return size_; }
  /// A path that opens the file again, for as long as it lives: /proc/self/fd/N.
  std::string ReopenPath() const;

 private:
  int fd_ = -1;
  std::string dir_, what_;
  std::uint64_t size_ = 0;
};

/// A stream (a pipe, a FIFO, a terminal: standard input too, unless the shell redirected it from
/// a regular file) copied to its end into a SpillFile, so that what reads a log in several passes
/// or in parallel reads it as a regular file: open path() with ReadOptions::name set to the
/// stream's name, and the report, the messages and the SHA-256 are those of the stream's bytes.
/// The copy takes the stream's bytes on the spill directory's disk (beside the spill of its rows
/// when it is then read in streamed passes).
class StagedStream {
 public:
  /// Copies `path` (InputError naming it when it cannot be opened or read, std::runtime_error
  /// when the copy cannot be written); `progress`, when given, is called every 256 MiB copied
  /// with the bytes so far.
  explicit StagedStream(const std::string& path,
                        const std::function<void(std::uint64_t)>& progress = {});
  /// Opens the copy (regular, read-only use).
  const std::string& path() const { return path_; }
  std::uint64_t bytes() const { return file_.size(); }

 private:
  SpillFile file_;
  std::string path_;
};

class SpilledLog {
 public:
  /// Parses the text log `path` as StreamLog does (throws its InputError, UnlistedGapsError and
  /// std::invalid_argument), writing the rows to the spill; `first_pass`, when given, also
  /// receives every chunk as it is parsed (after it was written), as a StreamLog consumer does.
  /// Throws std::runtime_error when the spill cannot be created or written.
  static SpilledLog Read(const std::string& path, const ReadOptions& options,
                         RowConsumer* first_pass = nullptr);

  /// The log without rows: its metadata and final report (StreamLog's return value).
  const ChamberLog& log() const { return log_; }
  std::size_t rows() const { return log_.report.rows_read; }
  /// Whether column c is present (every chunk has the first chunk's columns).
  bool Has(Column c) const { return has_[static_cast<int>(c)]; }
  /// Bytes of the spill.
  std::uint64_t bytes() const { return file_.size(); }

  /// Hands every row, in order, to `consumer` in pieces of kReplayPieceRows rows or more (the
  /// last may be shorter): each holds the columns only (no metadata, no report: those are
  /// log()'s); with `only` given, only the columns it names (the others empty: a pass that
  /// needs a few columns reads only their bytes back). Throws std::runtime_error when the spill
  /// cannot be read back, std::invalid_argument when `only` names a column the log does not have.
  /// `ahead`, when given, is handed each piece first, in order, on the read-ahead thread right
  /// after the piece was read (so while `consumer` has an earlier one): a stage that needs only
  /// the rows and its own state runs beside the consumer. It must not change the piece; what it
  /// throws ends the replay as the consumer's errors do.
  void Replay(RowConsumer& consumer, const std::vector<Column>* only = nullptr,
              RowConsumer* ahead = nullptr) const;

 private:
  struct Chunk {
    std::uint64_t offset = 0;  ///< byte offset of its first column in the spill
    std::size_t first_row = 0, rows = 0;
  };
  class Writer;

  explicit SpilledLog(const std::string& path);
  // Replay's columns: those present, or those of `only` (std::invalid_argument for one absent).
  std::array<bool, kNumColumns> ColumnsRead(const std::vector<Column>* only) const;
  // The rows of piece `piece` (chunks [pieces_[piece - 1], pieces_[piece]) ) into *rows: the
  // columns `read` marks.
  void ReadPiece(std::size_t piece, const std::array<bool, kNumColumns>& read,
                 ChamberLog* rows) const;

  SpillFile file_;
  ChamberLog log_;
  std::array<bool, kNumColumns> has_{};
  std::vector<Chunk> chunks_;        // as parsed and written
  std::vector<std::size_t> pieces_;  // per piece of Replay, the chunk after its last
};

}  // namespace thermocal::chamber
