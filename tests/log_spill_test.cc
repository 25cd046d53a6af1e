// The parse-once spill (chamber/log_spill.h; issue 14): every replay hands on ReadLog's rows, bit
// for bit, in order; the first pass sees them as StreamLog's consumer does; the spill has no name
// in its directory, holds what was parsed even when the file changes afterwards, and a directory
// it cannot be made in is one clear error naming it.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <fmt/core.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/vfs.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <limits>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "chamber/log_spill.h"
#include "chamber/reader.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

using testing::ExpectSameLog;

class Spill : public testing::ReaderTest {
 protected:
  void TearDown() override { ::unsetenv("THERMOCAL_SPILL_DIR"); }
};

/// Collects chunks into a whole log (the rows only), checking they arrive in order.
class Collect : public RowConsumer {
 public:
  void Rows(ChamberLog& chunk, std::size_t first_row) override {
    EXPECT_EQ(first_row, log.rows());
    if (replay) {
      EXPECT_TRUE(chunk.metadata.empty());  // the columns only
    }
    for (int c = 0; c < kNumColumns; ++c)
      log.columns[c].insert(log.columns[c].end(), chunk.columns[c].begin(), chunk.columns[c].end());
    ++chunks;
    sizes.push_back(chunk.rows());
  }
  bool replay = true;
  ChamberLog log;
  std::size_t chunks = 0;
  std::vector<std::size_t> sizes;  // rows per chunk
};

/// `n` rows at 100 Hz, 4 columns, values whose doubles use every mantissa bit, a gap, a comment.
std::string Log(int n) {
  std::string s = "# unit_id: SP-1\ntime_s,case_temp_c,sensor_temp_c,gyro_x_rad_s,accel_z_m_s2\n";
  for (int i = 0; i < n; ++i) {
    const double t = 0.01 * i + (i >= n / 2 ? 3.0 : 0.0);
    if (i == n / 4) s += "# station: 2\n";
    s += fmt::format("{:.2f},{:.17g},{:.17g},{:.17g},{}\n", t, 20.0 + i / 3e5, 21.0 + i / 7e5,
                     1e-3 / (i + 1.0), 9.80665);
  }
  return s;
}

/// The log at `p` read whole and spilled, in 64 KiB ranges (many chunks on any thread count).
std::pair<ChamberLog, SpilledLog> ReadBoth(const std::string& p) {
  ReadOptions o;
  o.range_bytes = 64 << 10;
  ChamberLog whole = ReadLog(p, o);
  return {std::move(whole), SpilledLog::Read(p, o)};
}

/// The log's rows with `rest`'s metadata and report.
ChamberLog With(ChamberLog rows, const ChamberLog& rest) {
  rows.metadata = rest.metadata;
  rows.metadata_at = rest.metadata_at;
  rows.report = rest.report;
  return rows;
}

TEST_F(Spill, FirstPassAndEveryReplayAreReadLogsRows) {
  const std::string p = Write("log.csv", Log(150'000));
  ReadOptions o;
  o.range_bytes = 64 << 10;  // many chunks on any thread count
  const ChamberLog whole = ReadLog(p, o);
  ASSERT_EQ(whole.report.gaps.size(), 1u);
  Collect first;
  first.replay = false;
  const SpilledLog spill = SpilledLog::Read(p, o, &first);
  EXPECT_EQ(spill.rows(), whole.rows());
  EXPECT_EQ(spill.bytes(), whole.rows() * 5 * sizeof(double));  // 5 columns present
  EXPECT_TRUE(spill.Has(Column::kAccelZ));
  EXPECT_FALSE(spill.Has(Column::kGyroY));
  ExpectSameLog(With(first.log, spill.log()), whole, "first pass");
  for (int replay = 0; replay < 2; ++replay) {
    Collect again;
    spill.Replay(again);
    // The parse's chunks (64 KiB ranges: ~1000 rows) gathered into pieces of kReplayPieceRows
    // rows or more, each less than a chunk more (the last may be shorter).
    const std::size_t largest = *std::max_element(first.sizes.begin(), first.sizes.end());
    ASSERT_GE(again.sizes.size(), 2u);
    for (std::size_t k = 0; k + 1 < again.sizes.size(); ++k) {
      EXPECT_GE(again.sizes[k], kReplayPieceRows) << k;
      EXPECT_LT(again.sizes[k], kReplayPieceRows + largest) << k;
    }
    ExpectSameLog(With(again.log, spill.log()), whole, fmt::format("replay {}", replay));
  }
}

// A replay of some columns (a pass that needs a few: the fit's motion pass reads the time and
// the motion channels) hands those columns, bit for bit, and no other; a column the log does
// not have is a bug of the caller.
TEST_F(Spill, AReplayOfSomeColumnsHandsOnThoseOnly) {
  const auto [whole, spill] = ReadBoth(Write("log.csv", Log(60'000)));
  // The first and last columns of each chunk's block, and one between.
  const std::vector<Column> only = {Column::kTime, Column::kSensorTemp, Column::kAccelZ};
  Collect some;
  spill.Replay(some, &only);
  for (int c = 0; c < kNumColumns; ++c) {
    const bool asked = std::find(only.begin(), only.end(), Column(c)) != only.end();
    if (asked) {
      EXPECT_EQ(some.log.columns[c], whole.columns[c]) << c;  // operator== on doubles: bit for bit
    } else {
      EXPECT_TRUE(some.log.columns[c].empty()) << c;
    }
  }
  const std::vector<Column> missing = {Column::kGyroY};
  Collect none;
  EXPECT_THROW(spill.Replay(none, &missing), std::invalid_argument);
}

// A replay's `ahead` stage (the fit's temperature smoothing) gets every piece, in order, on
// another thread, before the consumer gets the same piece, and at most two pieces before; what
// it throws ends the replay on the caller, after the read-ahead ended.
TEST_F(Spill, AnAheadStageGetsEachPieceBeforeTheConsumer) {
  const auto [whole, spill] = ReadBoth(Write("log.csv", Log(120'000)));
  const std::vector<Column> only = {Column::kTime, Column::kSensorTemp};

  struct Ahead : RowConsumer {
    void Rows(ChamberLog& chunk, std::size_t first_row) override {
      const std::lock_guard<std::mutex> lock(mutex);
      if (std::this_thread::get_id() != caller) ++off_caller;
      firsts.push_back(first_row);
      rows += chunk.rows();
      if (throw_at && first_row >= *throw_at) throw std::runtime_error("ahead failed");
    }
    std::thread::id caller = std::this_thread::get_id();
    std::mutex mutex;
    std::vector<std::size_t> firsts;
    std::size_t rows = 0, off_caller = 0;
    std::optional<std::size_t> throw_at;
  };
  struct Consumer : Collect {
    explicit Consumer(Ahead* a) : ahead(a) {}
    void Rows(ChamberLog& chunk, std::size_t first_row) override {
      {
        const std::lock_guard<std::mutex> lock(ahead->mutex);
        // This piece went through the stage already, and at most the next two besides (the
        // replay reads up to two pieces ahead).
        const auto seen = std::find(ahead->firsts.begin(), ahead->firsts.end(), first_row);
        EXPECT_NE(seen, ahead->firsts.end()) << first_row;
        EXPECT_LE(ahead->firsts.end() - seen, 3) << first_row;
      }
      Collect::Rows(chunk, first_row);
    }
    Ahead* ahead;
  };
  Ahead ahead;
  Consumer consumer(&ahead);
  spill.Replay(consumer, &only, &ahead);
  EXPECT_EQ(ahead.rows, whole.rows());
  EXPECT_EQ(consumer.log.columns[static_cast<int>(Column::kSensorTemp)],
            whole.columns[static_cast<int>(Column::kSensorTemp)]);
  ASSERT_GE(ahead.firsts.size(), 3u);
  EXPECT_TRUE(std::is_sorted(ahead.firsts.begin(), ahead.firsts.end()));
  EXPECT_GE(ahead.off_caller, ahead.firsts.size() - 1);  // all but the first piece: read ahead

  Ahead failing;
  failing.throw_at = whole.rows() / 2;
  Collect rest;
  EXPECT_THROW(spill.Replay(rest, &only, &failing), std::runtime_error);
  EXPECT_LT(rest.log.rows(), whole.rows());
  EXPECT_GE(rest.log.rows(), whole.rows() / 2 - 3 * kReplayPieceRows);  // the pieces before it

  // A consumer that throws ends the replay too (the read-ahead stopped, not left waiting).
  struct Failing : Collect {
    void Rows(ChamberLog& chunk, std::size_t first_row) override {
      if (first_row > 0) throw std::runtime_error("consumer failed");
      Collect::Rows(chunk, first_row);
    }
  };
  for (RowConsumer* a : {static_cast<RowConsumer*>(nullptr), static_cast<RowConsumer*>(&ahead)}) {
    Ahead fresh;
    Failing f;
    EXPECT_THROW(spill.Replay(f, &only, a ? &fresh : nullptr), std::runtime_error);
    EXPECT_EQ(f.chunks, 1u);
  }
}

// A large spill is closed on another thread when it goes (its page cache freed off the caller's
// critical path), a small one at once; either way its descriptor is closed.
TEST_F(Spill, ASpillsDescriptorIsClosedWhenItGoesLargeOnesInTheBackground) {
  auto target = [](const std::string& fd_path) {
    std::error_code ec;
    const auto t = std::filesystem::read_symlink(fd_path, ec);
    return ec ? std::string() : t.string();
  };
  for (const std::size_t mib : {std::size_t{1}, std::size_t{65}}) {
    std::string fd_path, was;
    {
      SpillFile f("a test's rows");
      const std::vector<char> block(std::size_t{1} << 20, 'x');
      for (std::size_t i = 0; i < mib; ++i) f.Append(block.data(), block.size());
      fd_path = f.ReopenPath();
      was = target(fd_path);
      ASSERT_FALSE(was.empty());
    }
    if (mib == 1) {
      EXPECT_NE(target(fd_path), was) << "a small spill is closed before its destructor returns";
      continue;
    }
    bool closed = false;  // polled, not timed: a loaded machine may take a while
    for (int i = 0; i < 600 && !closed; ++i) {
      closed = target(fd_path) != was;
      if (!closed) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    EXPECT_TRUE(closed) << "the spill's descriptor was not closed within 30 s";
  }
}

TEST_F(Spill, HoldsWhatWasParsedWhenTheFileChangesAfterwards) {
  const std::string p = Write("log.csv", Log(20'000));
  const ChamberLog whole = ReadLog(p, {});
  const SpilledLog spill = SpilledLog::Read(p, {});
  Write("log.csv", Log(10));  // the same path, other rows
  Collect again;
  spill.Replay(again);
  ExpectSameLog(With(again.log, spill.log()), whole, "after the file changed");
}

TEST_F(Spill, LeavesNoNameInItsDirectoryAndAPipeSpillsToo) {
  const std::filesystem::path dir = dir_ / "spills";
  std::filesystem::create_directory(dir);
  ::setenv("THERMOCAL_SPILL_DIR", dir.c_str(), 1);
  EXPECT_EQ(SpillDirectory(), dir.string());
  const std::string p = Write("log.csv", Log(5'000));
  const std::string fifo = (dir_ / "fifo").string();
  const ChamberLog whole = testing::ReadThroughFifo(p, fifo, {});
  std::filesystem::remove(fifo);
  const ChamberLog spilled = testing::ThroughFifo(p, fifo, [&](const std::string& f) {
    const SpilledLog spill = SpilledLog::Read(f, {});
    EXPECT_TRUE(std::filesystem::is_empty(dir)) << "the spill has a name";
    Collect again;
    spill.Replay(again);
    return With(again.log, spill.log());
  });
  ExpectSameLog(spilled, whole, "pipe");
  EXPECT_TRUE(std::filesystem::is_empty(dir));
}

TEST_F(Spill, ADirectoryItCannotBeMadeInIsOneErrorNamingIt) {
  const std::string missing = (dir_ / "no-such-dir").string();
  ::setenv("THERMOCAL_SPILL_DIR", missing.c_str(), 1);
  const std::string p = Write("log.csv", Log(100));
  try {
    SpilledLog::Read(p, {});
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(missing), std::string::npos) << what;
    EXPECT_NE(what.find("THERMOCAL_SPILL_DIR"), std::string::npos) << what;
    EXPECT_NE(what.find("--read whole"), std::string::npos) << what;  // the way without a spill
  }
}

// A stream staged into a temporary file (StagedStream): the copy is a regular file holding the
// stream's bytes, with no name in the spill directory; read under the stream's name it is the
// file's log (rows, report, SHA-256) with that name, and its errors name the stream with their
// line and column.
TEST_F(Spill, AStagedStreamIsReadAsTheFileUnderTheStreamsName) {
  const std::filesystem::path dir = dir_ / "spills";
  std::filesystem::create_directory(dir);
  ::setenv("THERMOCAL_SPILL_DIR", dir.c_str(), 1);
  const std::string p = Write("log.csv", Log(40'000));
  ReadOptions o;
  o.range_bytes = 64 << 10;  // the copy is parsed in parallel ranges, as a file is
  ChamberLog file = ReadLog(p, o);
  const std::string fifo = (dir_ / "fifo").string();
  std::vector<std::uint64_t> reports;
  const ChamberLog staged = testing::ThroughFifo(p, fifo, [&](const std::string& f) {
    const StagedStream copy(f, [&](std::uint64_t b) { reports.push_back(b); });
    EXPECT_TRUE(std::filesystem::is_regular_file(copy.path())) << copy.path();
    EXPECT_EQ(copy.bytes(), std::filesystem::file_size(p));
    EXPECT_TRUE(std::filesystem::is_empty(dir)) << "the copy has a name";
    ReadOptions named = o;
    named.name = f;
    return ReadLog(copy.path(), named);
  });
  EXPECT_TRUE(reports.empty());  // under 256 MiB: no progress line
  EXPECT_EQ(staged.report.path, fifo);
  EXPECT_EQ(staged.report.sha256, file.report.sha256);
  file.report.path = fifo;
  ExpectSameLog(staged, file, "staged");
  std::filesystem::remove(fifo);

  // A bad value far in: the error names the stream, its line and column.
  std::string bad = Log(30'000);
  const std::size_t at = bad.find("\n", bad.size() / 2) + 1;
  bad.insert(at, "12.5,x,1,2,3\n");
  const std::string q = Write("bad.csv", bad);
  const std::size_t line =
      static_cast<std::size_t>(std::count(bad.begin(), bad.begin() + at, '\n')) + 1;
  testing::ThroughFifo(q, fifo, [&](const std::string& f) {
    const StagedStream copy(f);
    ReadOptions named;
    named.name = f;
    try {
      ReadLog(copy.path(), named);
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), fifo);
      EXPECT_EQ(e.line(), line);
      EXPECT_EQ(e.column(), 6u);  // the second field
    }
    return ChamberLog{};
  });
  EXPECT_TRUE(std::filesystem::is_empty(dir));
}

// Whether `path` is on a file system held in memory (tmpfs, ramfs), whose pages stay.
bool InMemoryFileSystem(const std::string& path) {
  struct statfs fs {};
  if (::statfs(path.c_str(), &fs) != 0) return false;
  constexpr long kTmpfs = 0x01021994, kRamfs = 0x858458f6;
  return fs.f_type == kTmpfs || fs.f_type == kRamfs;
}

// The fraction of `path`'s pages in the page cache (mincore of a read-only mapping).
double Resident(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return -1.0;
  const auto size = static_cast<std::size_t>(std::filesystem::file_size(path));
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) return -1.0;
  const long page = ::sysconf(_SC_PAGESIZE);
  std::vector<unsigned char> in((size + page - 1) / page);
  const int rc = ::mincore(map, size, in.data());
  ::munmap(map, size);
  if (rc != 0) return -1.0;
  return static_cast<double>(
             std::count_if(in.begin(), in.end(), [](unsigned char c) { return c & 1; })) /
         static_cast<double>(in.size());
}

// A log at least ReadOptions::drop_cache_from_bytes long has its page cache released behind the
// parse and the SHA-256 (the spill, read again, then keeps the memory): the same rows and hash,
// and (where the file system caches the file at all) its pages gone; under the threshold they
// stay.
TEST_F(Spill, ALogOverTheThresholdLeavesItsPageCacheBehind) {
  const std::string p = Write("log.csv", Log(1'500'000));  // ~110 MB: two 64 MiB steps
  {  // written back: the kernel drops clean pages only (a chamber log is long written)
    const int fd = ::open(p.c_str(), O_RDONLY);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::fsync(fd), 0);
    ::close(fd);
  }
  const ChamberLog whole = ReadLog(p, {});  // it is cached now, if it can be
  const double cached = Resident(p);
  ASSERT_GE(cached, 0.0) << "mincore";
  ReadOptions keep;
  keep.drop_cache_from_bytes = std::numeric_limits<std::uint64_t>::max();
  ReadOptions drop;
  drop.drop_cache_from_bytes = 0;
  {
    const SpilledLog spill = SpilledLog::Read(p, keep);
    EXPECT_EQ(spill.log().report.sha256, whole.report.sha256);
  }
  const double kept = Resident(p);
  for (const ReadOptions& o : {drop, [&] {
                                 ReadOptions one = drop;  // the serial parse
                                 one.threads = 1;
                                 return one;
                               }()}) {
    ReadLog(p, keep);  // cached again
    const SpilledLog spill = SpilledLog::Read(p, o);
    EXPECT_EQ(spill.log().report.sha256, whole.report.sha256);
    Collect again;
    spill.Replay(again);
    ExpectSameLog(With(again.log, spill.log()), whole, "dropped behind");
    const double dropped = Resident(p);
    // A file system that does not cache the file, or keeps it in memory only (tmpfs: its pages
    // cannot be dropped): nothing to see.
    if (cached < 0.5 || InMemoryFileSystem(p)) continue;
    EXPECT_GT(kept, 0.9) << "the threshold not reached: the pages stay";
    EXPECT_LT(dropped, 0.1) << o.threads << " threads";
  }
}

}  // namespace
}  // namespace thermocal::chamber
