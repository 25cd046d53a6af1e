// The parse-once spill (chamber/log_spill.h; issue 14): every replay hands on ReadLog's rows, bit
// for bit, in order; the first pass sees them as StreamLog's consumer does; the spill has no name
// in its directory, holds what was parsed even when the file changes afterwards, and a directory
// it cannot be made in is one clear error naming it.
#include <gtest/gtest.h>

#include <fmt/core.h>
#include <stdlib.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <string>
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

}  // namespace
}  // namespace thermocal::chamber
