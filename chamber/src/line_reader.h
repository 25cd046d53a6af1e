#pragma once
// Private to the chamber library: the byte and line layer of the log reader (reader.cc).
//
// ByteSource reads a file: regular files with pread (so the SHA-256 can be computed on a second
// thread from the same descriptor), anything else (pipes, devices, /dev/stdin) with read, hashed
// as it is read. A range view of a regular file (the parallel parse, row_parser.h) reads one
// byte range of it with pread, sharing the descriptor; LineStart finds the line boundaries the
// ranges are cut at. LineReader cuts the bytes into lines through one buffer of `window` bytes,
// carrying a started line over to the next read; a line longer than the window grows the
// buffer, up to the line limit the caller gives (a longer line is returned cut, marked overlong,
// and the rest of it is read and dropped: memory stays bounded whatever the file holds). The
// buffer is never zero-filled. Offsets are size_t throughout.
//
// SniffBinary looks at the first KiB: a PX4 ULog, an ArduPilot DataFlash log, gzip, UTF-16, NUL
// bytes or mostly control characters make it "binary file, not a text log".

#include <atomic>
#include <cstddef>
#include <exception>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

namespace thermocal::chamber::detail {

/// The bytes of a file, read in order (and, for regular files, also at any offset).
class ByteSource {
 public:
  /// Opens `path`; InputError (naming `name`, or `path` when empty) when it cannot be opened or
  /// is a directory, and for a read error.
  explicit ByteSource(const std::string& path, const std::string& name = {});
  /// A view of the bytes [begin, end) of the regular file `file` (which must outlive it): Read
  /// returns them in order (pread, so views can be read on several threads at once).
  ByteSource(const ByteSource& file, std::size_t begin, std::size_t end);
  ~ByteSource();
  ByteSource(const ByteSource&) = delete;
  ByteSource& operator=(const ByteSource&) = delete;

  /// Reads up to n bytes at the current position into out; 0 at the end.
  std::size_t Read(char* out, std::size_t n);
  /// Regular file: size from fstat (the file may still change while it is read).
  bool regular() const { return regular_; }
  std::size_t size() const { return size_; }
  /// pread at `offset` (regular files only; thread-safe).
  std::size_t ReadAt(std::size_t offset, char* out, std::size_t n) const;
  const std::string& path() const { return path_; }
  /// Hex SHA-256 of what Read returned so far (streams only: regular files hash on a thread).
  std::string StreamSha256();

  /// Releasing the page cache behind the reads (regular files; the parse of a log larger than a
  /// fraction of memory: ReadOptions::drop_cache_from_bytes): once the parse (Parsed) and the
  /// SHA-256 thread (Hashed, or at once when there is none) are both past a byte, its cached pages
  /// are dropped (POSIX_FADV_DONTNEED), in steps of kDropStepBytes, so that the log read once does
  /// not evict what the later passes read (the spill: log_spill.h). Only a cache: dropping a page
  /// never changes what is read. Thread-safe.
  void DropBehind(bool hashed_elsewhere);
  void Parsed(std::size_t upto) const;
  void Hashed(std::size_t upto) const;
  /// After the parse and the hash: the rest.
  void DropAll() const;

 private:
  std::string path_;
  int fd_ = -1;
  bool owns_fd_ = true;  ///< false for a range view
  bool regular_ = false;
  std::size_t size_ = 0;
  std::size_t pos_ = 0;
  struct Hash;
  std::unique_ptr<Hash> stream_hash_;
  struct Drop;
  std::unique_ptr<Drop> drop_;  // set by DropBehind
};

/// DropBehind's step: pages are released once this many bytes behind both readers are pending.
inline constexpr std::size_t kDropStepBytes = std::size_t{64} << 20;

/// SHA-256 of a regular file computed on a second thread with pread while the caller parses.
/// The destructor stops and joins the thread.
class BackgroundSha256 {
 public:
  explicit BackgroundSha256(const ByteSource& file);
  ~BackgroundSha256();
  BackgroundSha256(const BackgroundSha256&) = delete;
  BackgroundSha256& operator=(const BackgroundSha256&) = delete;
  /// Waits for the thread; lowercase hex.
  std::string Get();

 private:
  void Run();
  const ByteSource& file_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::string hex_;
  std::exception_ptr error_;
};

/// Lines of a ByteSource through one reusable buffer.
class LineReader {
 public:
  LineReader(ByteSource* source, std::size_t window_bytes);

  /// At least min(n, file size) bytes from the current position, without consuming them.
  std::string_view Peek(std::size_t n);
  /// Drops n bytes (n <= what Peek returned), e.g. a byte-order mark. Not a line.
  void Skip(std::size_t n);

  /// The next line without its '\n' (and a '\r' before it); false at the end of the file. A line
  /// longer than `max_bytes` comes back as its first max_bytes bytes with *overlong set; the rest
  /// of it is dropped. The view is valid until the next call.
  bool Next(std::string_view* line, std::size_t max_bytes, bool* overlong);

  /// For parsing lines in place: true when complete lines (ending in '\n') are in the buffer at
  /// here() .. lines_end() (reading more when needed); false when the next line is not complete
  /// (end of the file, a last line without '\n', or a line longer than max_bytes): use Next.
  bool Complete(std::size_t max_bytes);
  const char* here() const { return buf_.get() + begin_; }
  const char* lines_end() const { return buf_.get() + lines_end_; }
  /// A line parsed in place ends just before `next` (which is past its '\n').
  void Consume(const char* next);

  /// The following lines, not consumed: the complete lines that end within `max_bytes` bytes
  /// (and, at the end of the file, a last line without '\n' within them). The same text whatever
  /// the window size. Valid until the next call.
  std::string_view Lookahead(std::size_t max_bytes);

  /// 1-based number of the last line returned or consumed.
  std::size_t line_no() const { return line_no_; }
  /// Whether the last line returned by Next ended with '\n'.
  bool has_newline() const { return has_newline_; }
  /// File offset of here().
  std::size_t offset() const { return consumed_ + begin_; }

 private:
  /// Reads more (compacting, growing the buffer when full); false at the end of the file.
  bool Fill();
  /// Drops bytes up to and including the next '\n' (the rest of an overlong line).
  void DropRestOfLine();
  void FindLinesEnd();

  ByteSource* src_;
  std::size_t window_;
  std::unique_ptr<char[]> buf_;
  std::size_t cap_ = 0;
  std::size_t begin_ = 0;      ///< next unread byte
  std::size_t end_ = 0;        ///< end of the bytes in the buffer
  std::size_t lines_end_ = 0;  ///< just past the last '\n' in [begin_, end_), or begin_
  std::size_t consumed_ = 0;   ///< file offset of buf_[0]
  bool eof_ = false;
  bool dropping_ = false;  ///< the rest of an overlong line is still to be dropped
  std::size_t line_no_ = 0;
  bool has_newline_ = true;
};

/// The offset of the first line that starts at or after `pos` in the regular file `file`, where
/// lines are counted from `begin` (the first line starts there): `begin` for pos <= begin, the
/// file size for pos >= it, else the byte after the first '\n' at or after pos - 1, when there is
/// one within `max_scan` bytes from pos - 1 (the file size when the file ends before). nullopt
/// when the scan finds no '\n' in `max_scan` bytes: a line longer than that (an error for a data
/// line, an overlong comment, or a tail of NULs) covers pos. Deterministic, so two cuts at the
/// same nominal offset agree on the boundary. Reads in blocks of 4 KiB, at most max_scan bytes.
std::optional<std::size_t> LineStart(const ByteSource& file, std::size_t begin, std::size_t pos,
                                     std::size_t max_scan);

/// "binary file, not a text log (...)" when the first bytes (`head`, up to 1 KiB) are not text;
/// nullopt for text. Names the format when it is recognised.
std::optional<std::string> SniffBinary(std::string_view head);

}  // namespace thermocal::chamber::detail
