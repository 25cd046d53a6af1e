#include "line_reader.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <fmt/core.h>

#include "chamber/input_error.h"

namespace thermocal::chamber::detail {
namespace {

using EvpCtx = std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)>;

EvpCtx NewSha256() {
  EvpCtx ctx(EVP_MD_CTX_new(), &EVP_MD_CTX_free);
  if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
  return ctx;
}

void Update(EVP_MD_CTX* ctx, const char* p, std::size_t n) {
  if (EVP_DigestUpdate(ctx, p, n) != 1)
    throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
}

std::string Final(EVP_MD_CTX* ctx) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(ctx, md, &len) != 1)
    throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s;
  for (unsigned int i = 0; i < len; ++i) {
    s.push_back(kHex[md[i] >> 4]);
    s.push_back(kHex[md[i] & 0xF]);
  }
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// ByteSource

struct ByteSource::Hash {
  EvpCtx ctx = NewSha256();
};

struct ByteSource::Drop {
  std::mutex mutex;
  std::size_t parsed = 0, hashed = 0, dropped = 0;  // guarded by mutex

  // Moves `reader` (parsed or hashed) up to `at`, then drops [dropped, min(parsed, hashed)) once
  // it is a step long (or `all`).
  void Advance(std::size_t Drop::*reader, std::size_t at, int fd, bool all) {
    const std::lock_guard<std::mutex> lock(mutex);
    this->*reader = std::max(this->*reader, at);
    const std::size_t upto = std::min(parsed, hashed);
    if (upto <= dropped || (!all && upto - dropped < kDropStepBytes)) return;
#ifdef POSIX_FADV_DONTNEED
    ::posix_fadvise(fd, static_cast<off_t>(dropped), static_cast<off_t>(upto - dropped),
                    POSIX_FADV_DONTNEED);
#endif
    dropped = upto;
  }
};

ByteSource::ByteSource(const std::string& path, const std::string& name)
    : path_(name.empty() ? path : name) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw InputError(path_, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int err = errno;
    ::close(fd_);
    throw InputError(path_, std::string("cannot stat: ") + std::strerror(err));
  }
  if (S_ISDIR(st.st_mode)) {
    ::close(fd_);
    throw InputError(path_, "is a directory, not a log file");
  }
  regular_ = S_ISREG(st.st_mode);
  if (regular_) {
    size_ = static_cast<std::size_t>(st.st_size);
#ifdef POSIX_FADV_SEQUENTIAL
    ::posix_fadvise(fd_, 0, 0, POSIX_FADV_SEQUENTIAL);
#endif
  } else {
    stream_hash_ = std::make_unique<Hash>();
  }
}

ByteSource::ByteSource(const ByteSource& file, std::size_t begin, std::size_t end)
    : path_(file.path_),
      fd_(file.fd_),
      owns_fd_(false),
      regular_(true),
      size_(std::min(end, file.size_)),
      pos_(std::min(begin, size_)) {}

ByteSource::~ByteSource() {
  if (fd_ >= 0 && owns_fd_) ::close(fd_);
}

std::size_t ByteSource::Read(char* out, std::size_t n) {
  // A regular file is read as it was when opened: up to its size then, which is also what the
  // SHA-256 covers (a log still being written gains lines the hash would not match).
  if (regular_) n = std::min(n, size_ - std::min(size_, pos_));
  if (n == 0) return 0;
  if (!owns_fd_) {  // a range view: pread, the descriptor's position is shared
    const std::size_t got = ReadAt(pos_, out, n);
    pos_ += got;
    return got;
  }
  while (true) {
    const ssize_t r = ::read(fd_, out, n);
    if (r >= 0) {
      const auto got = static_cast<std::size_t>(r);
      pos_ += got;
      if (stream_hash_) Update(stream_hash_->ctx.get(), out, got);
      if (drop_) Parsed(pos_);  // what was read is in the caller's buffer
      return got;
    }
    if (errno == EINTR) continue;
    throw InputError(path_, std::string("read error: ") + std::strerror(errno));
  }
}

std::size_t ByteSource::ReadAt(std::size_t offset, char* out, std::size_t n) const {
  while (true) {
    const ssize_t r = ::pread(fd_, out, n, static_cast<off_t>(offset));
    if (r >= 0) return static_cast<std::size_t>(r);
    if (errno == EINTR) continue;
    throw InputError(path_, std::string("read error: ") + std::strerror(errno));
  }
}

std::string ByteSource::StreamSha256() { return Final(stream_hash_->ctx.get()); }

void ByteSource::DropBehind(bool hashed_elsewhere) {
  if (!regular_ || !owns_fd_) return;
  drop_ = std::make_unique<Drop>();
  if (!hashed_elsewhere) drop_->hashed = size_;
}

void ByteSource::Parsed(std::size_t upto) const {
  if (drop_) drop_->Advance(&Drop::parsed, upto, fd_, false);
}

void ByteSource::Hashed(std::size_t upto) const {
  if (drop_) drop_->Advance(&Drop::hashed, upto, fd_, false);
}

void ByteSource::DropAll() const {
  if (!drop_) return;
  drop_->Advance(&Drop::hashed, size_, fd_, false);
  drop_->Advance(&Drop::parsed, size_, fd_, true);
}

// ---------------------------------------------------------------------------------------------
// BackgroundSha256

BackgroundSha256::BackgroundSha256(const ByteSource& file) : file_(file) {
  try {
    thread_ = std::thread([this] { Run(); });
  } catch (const std::system_error&) {  // no thread: hash here, up front
    Run();
  }
}

BackgroundSha256::~BackgroundSha256() {
  stop_.store(true, std::memory_order_relaxed);
  if (thread_.joinable()) thread_.join();
}

std::string BackgroundSha256::Get() {
  if (thread_.joinable()) thread_.join();
  if (error_) std::rethrow_exception(error_);
  return hex_;
}

void BackgroundSha256::Run() {
  try {
    EvpCtx ctx = NewSha256();
    const std::size_t size = file_.size();
    const std::size_t chunk =
        std::min<std::size_t>(std::size_t{1} << 20, std::max<std::size_t>(size, 1));
    const auto buf = std::make_unique_for_overwrite<char[]>(chunk);  // no zero fill
    std::size_t pos = 0;
    while (pos < size) {
      if (stop_.load(std::memory_order_relaxed)) return;
      const std::size_t n = file_.ReadAt(pos, buf.get(), std::min(chunk, size - pos));
      if (n == 0) break;  // the file shrank: what is left is what the parser saw too
      Update(ctx.get(), buf.get(), n);
      pos += n;
      file_.Hashed(pos);
    }
    hex_ = Final(ctx.get());
  } catch (...) {
    error_ = std::current_exception();
  }
}

// ---------------------------------------------------------------------------------------------
// LineReader

LineReader::LineReader(ByteSource* source, std::size_t window_bytes)
    : src_(source),
      window_(std::max<std::size_t>(window_bytes, 1)),
      buf_(std::make_unique_for_overwrite<char[]>(window_)),
      cap_(window_) {}

bool LineReader::Fill() {
  if (eof_) return false;
  if (begin_ > 0) {  // keep only what is not consumed yet
    std::memmove(buf_.get(), buf_.get() + begin_, end_ - begin_);
    consumed_ += begin_;
    end_ -= begin_;
    lines_end_ -= std::min(lines_end_, begin_);
    begin_ = 0;
  }
  if (end_ == cap_) {  // one line (or the look-ahead) fills the buffer: grow it
    const std::size_t cap = 2 * cap_;
    auto bigger = std::make_unique_for_overwrite<char[]>(cap);
    std::memcpy(bigger.get(), buf_.get(), end_);
    buf_ = std::move(bigger);
    cap_ = cap;
  }
  const std::size_t n = src_->Read(buf_.get() + end_, cap_ - end_);
  if (n == 0) {
    eof_ = true;
    return false;
  }
  const void* nl = ::memrchr(buf_.get() + end_, '\n', n);
  end_ += n;
  if (nl) lines_end_ = static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.get()) + 1;
  return true;
}

std::string_view LineReader::Peek(std::size_t n) {
  while (end_ - begin_ < n && Fill()) {
  }
  return {buf_.get() + begin_, std::min(n, end_ - begin_)};
}

void LineReader::Skip(std::size_t n) {
  begin_ += std::min(n, end_ - begin_);
  lines_end_ = std::max(lines_end_, begin_);
}

void LineReader::DropRestOfLine() {
  while (true) {
    const void* nl = std::memchr(buf_.get() + begin_, '\n', end_ - begin_);
    if (nl) {
      begin_ = static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.get()) + 1;
      lines_end_ = std::max(lines_end_, begin_);
      dropping_ = false;
      return;
    }
    begin_ = lines_end_ = end_;
    if (!Fill()) {
      dropping_ = false;
      return;
    }
  }
}

bool LineReader::Next(std::string_view* line, std::size_t max_bytes, bool* overlong) {
  *overlong = false;
  if (dropping_) DropRestOfLine();
  std::size_t scanned = 0;  // bytes after begin_ known to hold no '\n'
  const void* nl = nullptr;
  while (true) {
    const std::size_t have = end_ - begin_;
    nl = std::memchr(buf_.get() + begin_ + scanned, '\n', have - scanned);
    if (nl || have > max_bytes) break;
    if (!Fill()) break;  // the end of the file (Fill may still have compacted)
    scanned = have;
  }
  const char* start = buf_.get() + begin_;
  std::size_t len =
      nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - start) : end_ - begin_;
  if (!nl && len == 0) return false;  // the end of the file
  ++line_no_;
  has_newline_ = nl != nullptr;
  if (len > max_bytes) {
    *overlong = true;
    has_newline_ = true;
    if (!nl && !eof_) dropping_ = true;  // the rest of the line is still in the file
    begin_ = nl ? begin_ + len + 1 : end_;
    lines_end_ = std::max(lines_end_, begin_);
    *line = std::string_view(start, max_bytes);
    return true;
  }
  begin_ += nl ? len + 1 : len;
  lines_end_ = std::max(lines_end_, begin_);
  if (len > 0 && start[len - 1] == '\r') --len;
  *line = std::string_view(start, len);
  return true;
}

bool LineReader::Complete(std::size_t max_bytes) {
  if (dropping_) return false;
  while (true) {
    if (lines_end_ > begin_) return true;
    if (end_ - begin_ > max_bytes) return false;
    if (!Fill()) return false;
  }
}

void LineReader::Consume(const char* next) {
  begin_ = static_cast<std::size_t>(next - buf_.get());
  lines_end_ = std::max(lines_end_, begin_);
  ++line_no_;
  has_newline_ = true;
}

std::string_view LineReader::Lookahead(std::size_t max_bytes) {
  if (dropping_) DropRestOfLine();
  while (end_ - begin_ < max_bytes && Fill()) {
  }
  const std::size_t limit = std::min(end_, begin_ + max_bytes);
  const void* nl = ::memrchr(buf_.get() + begin_, '\n', limit - begin_);
  std::size_t stop =
      nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.get()) + 1 : begin_;
  if (eof_ && end_ - begin_ <= max_bytes) stop = end_;  // a last line without '\n' fits
  return {buf_.get() + begin_, stop - begin_};
}

std::optional<std::size_t> LineStart(const ByteSource& file, std::size_t begin, std::size_t pos,
                                     std::size_t max_scan) {
  const std::size_t size = file.size();
  if (pos <= begin) return begin;
  if (pos >= size) return size;
  constexpr std::size_t kBlock = std::size_t{4} << 10;
  char buf[kBlock];
  const std::size_t from = pos - 1;
  const std::size_t until = from + std::min(max_scan, size - from);
  for (std::size_t at = from; at < until;) {
    const std::size_t n = file.ReadAt(at, buf, std::min(kBlock, until - at));
    if (n == 0) return size;  // the file shrank
    if (const void* nl = std::memchr(buf, '\n', n))
      return at + static_cast<std::size_t>(static_cast<const char*>(nl) - buf) + 1;
    at += n;
  }
  if (until == size) return size;
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// Binary files

std::optional<std::string> SniffBinary(std::string_view head) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(head[i]); };
  // PX4 ULog and ArduPilot DataFlash logs never get here: ReadLog hands a file with their magic
  // bytes to the flight-log reader (flight_log.h) first.
  constexpr std::string_view kText =
      "thermocal reads text logs (CSV or other delimited text), PX4 ULog and ArduPilot DataFlash "
      "logs";
  const auto named = [&](std::string_view what, std::string_view hint) {
    return fmt::format("binary file, not a text log: {} ({}; {})", what, kText, hint);
  };
  if (head.size() >= 2 && byte(0) == 0xA3 && byte(1) == 0x95)
    return named(
        "an ArduPilot DataFlash message header (A3 95) without the FMT message a "
        "DataFlash log starts with",
        "the start of the log is damaged or cut off");
  if (head.size() >= 2 && byte(0) == 0x1F && byte(1) == 0x8B)
    return named("a gzip-compressed file", "decompress it first (gunzip)");
  if (head.substr(0, 4) == std::string_view("PK\x03\x04", 4))
    return named("a zip archive", "extract the log first");
  const bool bom16 = head.size() >= 2 &&
                     ((byte(0) == 0xFF && byte(1) == 0xFE) || (byte(0) == 0xFE && byte(1) == 0xFF));
  std::size_t nul = 0, nul_odd = 0, control = 0, first_nul = std::string_view::npos;
  for (std::size_t i = 0; i < head.size(); ++i) {
    const unsigned char c = byte(i);
    if (c == 0) {
      ++nul;
      nul_odd += i % 2;
      if (first_nul == std::string_view::npos) first_nul = i;
    } else if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r' && c != '\f' && c != '\v' &&
                c != 0x1A) ||
               c == 0x7F) {
      ++control;
    }
  }
  // UTF-16: a byte-order mark, or ASCII text with a NUL in every other byte.
  const std::size_t half = head.size() / 2;
  const std::size_t nul_even = nul - nul_odd;
  const bool ascii16 = half >= 8 && ((nul_odd * 10 >= half * 9 && nul_even * 10 <= half) ||
                                     (nul_even * 10 >= half * 9 && nul_odd * 10 <= half));
  if (bom16 || ascii16)
    return fmt::format(
        "UTF-16 text, not a text log thermocal can read (it reads UTF-8, Latin-1 or "
        "Windows-1252: convert it first, e.g. iconv -f UTF-16 -t UTF-8)");
  if (nul > 0)
    return fmt::format("binary file, not a text log (a NUL byte at offset {}; {})", first_nul,
                       kText);
  if (control * 10 > head.size())
    return fmt::format(
        "binary file, not a text log ({} of the first {} bytes are control "
        "characters; {})",
        control, head.size(), kText);
  return std::nullopt;
}

}  // namespace thermocal::chamber::detail
