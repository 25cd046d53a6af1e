#include "chamber/log_spill.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/core.h>

#include <cerrno>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <future>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include "chamber/input_error.h"
#include "thermal_models/parallel.h"

namespace thermocal::chamber {
namespace {

constexpr std::size_t kBytesPerValue = sizeof(double);
constexpr std::uint64_t kBackgroundCloseBytes = std::uint64_t{64} << 20;

// An unnamed file in `dir` for reading and writing: O_TMPFILE, else mkstemp and unlink.
int OpenUnnamed(const std::string& dir, const std::string& what) {
  int fd = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0) return fd;
  const int tmpfile_errno = errno;
  std::string name = (std::filesystem::path(dir) / "thermocal-spill-XXXXXX").string();
  fd = ::mkostemp(name.data(), O_CLOEXEC);
  if (fd < 0) {
    throw std::runtime_error(fmt::format(
        "cannot create the spill of {} in {} ({}; O_TMPFILE: {}): set THERMOCAL_SPILL_DIR to a "
        "writable directory (or read the log with --read whole, in memory)",
        what, dir, std::strerror(errno), std::strerror(tmpfile_errno)));
  }
  ::unlink(name.c_str());
  return fd;
}

}  // namespace

std::string SpillDirectory() {
  if (const char* d = std::getenv("THERMOCAL_SPILL_DIR"); d != nullptr && *d != '\0') return d;
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::temp_directory_path(ec);
  return ec ? std::string("/tmp") : p.string();
}

SpillFile::SpillFile(std::string what) : dir_(SpillDirectory()), what_(std::move(what)) {
  fd_ = OpenUnnamed(dir_, what_);
}

SpillFile::SpillFile(SpillFile&& other) noexcept { *this = std::move(other); }

SpillFile& SpillFile::operator=(SpillFile&& other) noexcept {
  if (this == &other) return *this;
  if (fd_ >= 0) ::close(fd_);
  fd_ = std::exchange(other.fd_, -1);
  dir_ = std::move(other.dir_);
  what_ = std::move(other.what_);
  size_ = std::exchange(other.size_, 0);
  return *this;
}

SpillFile::~SpillFile() {
  if (fd_ < 0) return;
  // Closing the last descriptor of an unnamed file frees its page cache and blocks: about 0.1 s
  // for the 0.7 GB spill of a day at 100 Hz, on the caller's critical path. A large spill is
  // closed on a kept thread instead (not waited for: the file has no name, nothing can see it
  // go; at the process's exit the kernel closes what is left).
  if (size_ >= kBackgroundCloseBytes) {
    const int fd = fd_;
    try {
      (void)models::RunAsync([fd] { ::close(fd); });
      return;
    } catch (...) {  // no thread and no memory for the task: close it here
    }
  }
  ::close(fd_);
}

void SpillFile::Append(const void* data, std::size_t bytes) {
  if (fd_ < 0) throw std::logic_error("SpillFile: moved from");
  const char* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::pwrite(fd_, p, bytes, static_cast<off_t>(size_));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      throw std::runtime_error(fmt::format(
          "cannot write the spill of {} in {} after {} MB ({}): set THERMOCAL_SPILL_DIR to a "
          "directory with room (or read the log with --read whole, in memory)",
          what_, dir_, size_ >> 20, n < 0 ? std::strerror(errno) : "no progress"));
    }
    p += n;
    bytes -= static_cast<std::size_t>(n);
    size_ += static_cast<std::uint64_t>(n);
  }
}

std::string SpillFile::ReopenPath() const {
  if (fd_ < 0) throw std::logic_error("SpillFile: moved from");
  return fmt::format("/proc/self/fd/{}", fd_);
}

StagedStream::StagedStream(const std::string& path,
                           const std::function<void(std::uint64_t)>& progress)
    : file_("the copy of " + path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  std::vector<char> buffer(std::size_t{1} << 20);
  std::uint64_t next_report = std::uint64_t{256} << 20;
  while (true) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw InputError(path, std::string("read error: ") + std::strerror(errno));
    if (n == 0) break;
    file_.Append(buffer.data(), static_cast<std::size_t>(n));
    if (progress && file_.size() >= next_report) {
      progress(file_.size());
      next_report += std::uint64_t{256} << 20;
    }
  }
  path_ = file_.ReopenPath();
  if (::access(path_.c_str(), R_OK) != 0)
    throw std::runtime_error(fmt::format(
        "cannot open the copy of {} again as {} ({}): /proc must be mounted to read a stream in "
        "passes; read it whole (--read whole) instead",
        path, path_, std::strerror(errno)));
}

void SpillFile::ReadAt(std::uint64_t offset, void* data, std::size_t bytes) const {
  if (fd_ < 0) throw std::logic_error("SpillFile: moved from");
  char* p = static_cast<char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::pread(fd_, p, bytes, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      throw std::runtime_error(fmt::format("cannot read back the spill of {} in {} ({})", what_,
                                           dir_, n < 0 ? std::strerror(errno) : "it is shorter"));
    }
    p += n;
    bytes -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
}

/// The parse's consumer: writes each chunk's columns to the spill, column after column (as
/// parsed: no copy), then hands the chunk on.
class SpilledLog::Writer : public RowConsumer {
 public:
  Writer(SpilledLog* spill, RowConsumer* next) : spill_(spill), next_(next) {}

  void Rows(ChamberLog& chunk, std::size_t first_row) override {
    SpilledLog& s = *spill_;
    if (s.chunks_.empty())
      for (int c = 0; c < kNumColumns; ++c) s.has_[c] = !chunk.columns[c].empty();
    const Chunk k{s.file_.size(), first_row, chunk.rows()};
    if (!s.chunks_.empty() && first_row != s.chunks_.back().first_row + s.chunks_.back().rows)
      throw std::logic_error("SpilledLog: chunks out of order");
    for (int c = 0; c < kNumColumns; ++c) {
      if (chunk.columns[c].size() != (s.has_[c] ? k.rows : 0))
        throw std::logic_error("SpilledLog: a chunk's columns differ in length or presence");
      if (s.has_[c]) s.file_.Append(chunk.columns[c].data(), k.rows * kBytesPerValue);
    }
    if (k.rows > 0) s.chunks_.push_back(k);
    if (next_) next_->Rows(chunk, first_row);
  }

 private:
  SpilledLog* spill_;
  RowConsumer* next_;
};

SpilledLog::SpilledLog(const std::string& path) : file_("the rows of " + path) {}

SpilledLog SpilledLog::Read(const std::string& path, const ReadOptions& options,
                            RowConsumer* first_pass) {
  SpilledLog s(options.name.empty() ? path : options.name);
  Writer writer(&s, first_pass);
  s.log_ = StreamLog(path, options, writer);
  // Replay's pieces: consecutive chunks of kReplayPieceRows rows or more together.
  for (std::size_t i = 0, rows = 0; i < s.chunks_.size(); ++i) {
    rows += s.chunks_[i].rows;
    if (rows >= kReplayPieceRows || i + 1 == s.chunks_.size()) {
      s.pieces_.push_back(i + 1);
      rows = 0;
    }
  }
  return s;
}

void SpilledLog::ReadPiece(std::size_t piece, const std::array<bool, kNumColumns>& read,
                           ChamberLog* rows) const {
  const std::size_t begin = piece == 0 ? 0 : pieces_[piece - 1], end = pieces_[piece];
  const std::size_t n =
      chunks_[end - 1].first_row + chunks_[end - 1].rows - chunks_[begin].first_row;
  int column = 0;  // the column's index among those present: its place in each chunk
  for (int c = 0; c < kNumColumns; ++c) {
    std::vector<double>& col = rows->columns[c];
    if (!has_[c] || !read[c]) {
      col.clear();
      column += has_[c];
      continue;
    }
    col.resize(n);
    double* to = col.data();
    for (std::size_t i = begin; i < end; ++i) {
      const Chunk& k = chunks_[i];
      file_.ReadAt(k.offset + static_cast<std::uint64_t>(column) * k.rows * kBytesPerValue, to,
                   k.rows * kBytesPerValue);
      to += k.rows;
    }
    ++column;
  }
}

namespace {

// The pieces of a replay after the first, produced in order on a kept thread (models::RunAsync),
// up to kDepth - 1 pieces ahead of the one the consumer has: a piece that takes the consumer
// longer than the next one takes to read, or the other way round, stalls neither side (with one
// piece ahead the two sides waited on each other for about a third of the fit's reduction pass).
// Piece i goes to buffer i % kDepth. When no thread can be started, Await produces each piece on
// the consumer's thread. The destructor stops the producer and waits for it (it writes into the
// buffers): an exception leaving the consumer's loop needs nothing more.
class PieceRing {
 public:
  static constexpr std::size_t kDepth = 3;

  // Pieces [1, n) by produce(i); piece 0 is the caller's, produced before.
  PieceRing(std::size_t n, std::function<void(std::size_t)> produce)
      : n_(n), produce_(std::move(produce)) {
    if (n_ < 2) return;
    const std::thread::id caller = std::this_thread::get_id();
    producer_ = models::RunAsync([this, caller] {
      if (std::this_thread::get_id() == caller)  // RunAsync could start no thread
        serial_ = true;
      else
        Produce();
    });
  }
  PieceRing(const PieceRing&) = delete;
  PieceRing& operator=(const PieceRing&) = delete;
  ~PieceRing() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    if (producer_.valid()) producer_.wait();
  }

  // Waits until piece i is ready (rethrows the error its production threw).
  void Await(std::size_t i) {
    if (serial_) {
      if (i > 0) produce_(i);
      return;
    }
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return produced_ > i || error_; });
    if (produced_ <= i) std::rethrow_exception(error_);
  }
  // Piece i was consumed: its buffer may be filled again.
  void Done(std::size_t i) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      consumed_ = i + 1;
    }
    changed_.notify_all();
  }

 private:
  void Produce() {
    for (std::size_t i = 1; i < n_; ++i) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [&] { return stop_ || i - consumed_ < kDepth; });
        if (stop_) return;
      }
      std::exception_ptr error;
      try {
        produce_(i);
      } catch (...) {
        error = std::current_exception();
      }
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (error)
          error_ = error;
        else
          produced_ = i + 1;
      }
      changed_.notify_all();
      if (error) return;
    }
  }

  const std::size_t n_;
  const std::function<void(std::size_t)> produce_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::size_t produced_ = 1, consumed_ = 0;  // pieces [0, produced_) ready, [0, consumed_) done
  bool stop_ = false;                        // the consumer is done or failed
  bool serial_ = false;                      // no thread: Await produces each piece
  std::exception_ptr error_;                 // the producer's, at piece produced_
  std::future<void> producer_;
};

}  // namespace

std::array<bool, kNumColumns> SpilledLog::ColumnsRead(const std::vector<Column>* only) const {
  std::array<bool, kNumColumns> read = has_;
  if (only) {
    read.fill(false);
    for (Column c : *only) {
      if (!Has(c))
        throw std::invalid_argument("SpilledLog::Replay: a column the log does not have");
      read[static_cast<int>(c)] = true;
    }
  }
  return read;
}

void SpilledLog::Replay(RowConsumer& consumer, const std::vector<Column>* only,
                        RowConsumer* ahead) const {
  const std::array<bool, kNumColumns> read = ColumnsRead(only);
  const std::size_t n = pieces_.size();
  if (n == 0) return;
  std::array<ChamberLog, PieceRing::kDepth> buffers;  // before the ring: it outlives its producer
  auto first_row = [this](std::size_t i) { return chunks_[i == 0 ? 0 : pieces_[i - 1]].first_row; };
  auto produce = [&](std::size_t i) {
    ChamberLog& piece = buffers[i % PieceRing::kDepth];
    ReadPiece(i, read, &piece);
    if (ahead) ahead->Rows(piece, first_row(i));
  };
  produce(0);  // here: an error of the first piece is thrown before any thread is involved
  PieceRing ring(n, produce);
  for (std::size_t i = 0; i < n; ++i) {
    ring.Await(i);
    consumer.Rows(buffers[i % PieceRing::kDepth], first_row(i));
    ring.Done(i);
  }
}

}  // namespace thermocal::chamber
