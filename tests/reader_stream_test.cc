// The streamed read (chamber/reader.h StreamLog; issue 14 item 1): the rows handed to a consumer
// in chunks, in file order, are ReadLog's rows, and the report (counts, skipped lines, warnings,
// gaps, median dt, SHA-256) and the errors (the first in file order, file:line:column) are
// ReadLog's, serially, in byte ranges of any size on any thread count, and through a pipe. The
// memory of a streamed read does not grow with the rows (Stream.MemoryDoesNotGrowWithTheRows).
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "memory_test_util.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

using testing::ExpectSameLog;
using testing::PeakRss;

class Stream : public testing::ReaderTest {};

/// Collects the chunks into a whole log, checking that they arrive in order and bounded.
class Collect : public RowConsumer {
 public:
  void Rows(ChamberLog& chunk, std::size_t first_row) override {
    EXPECT_EQ(first_row, log.rows());
    EXPECT_GT(chunk.rows(), 0u);
    largest = std::max(largest, chunk.rows());
    ++chunks;
    for (int c = 0; c < kNumColumns; ++c) {
      if (chunk.columns[c].empty()) continue;
      EXPECT_EQ(chunk.columns[c].size(), chunk.rows()) << c;
      log.columns[c].insert(log.columns[c].end(), chunk.columns[c].begin(), chunk.columns[c].end());
    }
  }
  ChamberLog log;
  std::size_t largest = 0, chunks = 0;
};

/// StreamLog's rows (collected) with its metadata and report.
ChamberLog Streamed(const std::string& path, const ReadOptions& o, Collect* sink) {
  ChamberLog rest = StreamLog(path, o, *sink);
  for (const auto& c : rest.columns) EXPECT_TRUE(c.empty()) << "StreamLog kept rows";
  ChamberLog log = std::move(sink->log);
  log.metadata = std::move(rest.metadata);
  log.metadata_at = std::move(rest.metadata_at);
  log.report = std::move(rest.report);
  return log;
}

/// A log of `n` rows at 10 Hz with comments, blank lines, bad lines (skipped), two gaps.
std::string MixedLog(int n) {
  std::string s = "# unit_id: S-1\ntime_s,chamber_temp_c,sensor_temp_c,gyro_x_rad_s\n";
  for (int i = 0; i < n; ++i) {
    const double t = 0.1 * i + (i >= n / 3 ? 7.0 : 0.0) + (i >= 2 * n / 3 ? 30.0 : 0.0);
    if (i % 997 == 0) s += "# station: " + std::to_string(i) + "\n";
    if (i % 1301 == 0) s += "\n";
    if (i % 2003 == 5) s += "1e9x,1,2,3\n";  // bad
    s += fmt::format("{:.1f},{:.3f},{:.4f},{:.7f}\n", t, 20.0 + 1e-4 * i, 21.0 + 1e-4 * i,
                     1e-3 + 1e-9 * i);
  }
  return s;
}

ReadOptions Skip() {
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  return o;
}

TEST_F(Stream, SameLogAsReadLogSeriallyInRangesAndThroughAPipe) {
  const std::string p = Write("mixed.csv", MixedLog(200'000));
  for (std::size_t range_bytes : {std::size_t{0}, std::size_t{997}, std::size_t{1} << 20})
    for (unsigned threads : {1u, 2u, 3u}) {
      ReadOptions o = Skip();
      o.range_bytes = range_bytes;
      o.threads = threads;
      const std::string what = fmt::format("ranges of {} bytes, {} threads", range_bytes, threads);
      const ChamberLog whole = ReadLog(p, o);
      ASSERT_EQ(whole.report.gaps.size(), 2u) << what;
      Collect sink;
      ExpectSameLog(Streamed(p, o, &sink), whole, what);
      // Bounded chunks: the serial parse's, or a range's (997 bytes: a few dozen rows).
      EXPECT_LE(sink.largest, kStreamChunkRows) << what;
      EXPECT_GE(sink.chunks, 3u) << what;
    }
  // A pipe is parsed serially and hashed as it is read.
  const ReadOptions o = Skip();
  Collect sink;
  const std::string fifo = (dir_ / "fifo").string();
  const ChamberLog whole = testing::ReadThroughFifo(p, fifo, o);
  std::filesystem::remove(fifo);
  const ChamberLog streamed =
      testing::ThroughFifo(p, fifo, [&](const std::string& f) { return Streamed(f, o, &sink); });
  ExpectSameLog(streamed, whole, "pipe");
}

TEST_F(Stream, SampleLogIsTheSame) {
  const std::string p = std::string(THERMOCAL_SOURCE_DIR) + "/data/sample/standard-1hz.csv";
  for (unsigned threads : {1u, 2u}) {
    ReadOptions o;
    o.threads = threads;
    o.range_bytes = threads == 1 ? 0 : 4096;
    Collect sink;
    ExpectSameLog(Streamed(p, o, &sink), ReadLog(p, o), fmt::format("{} threads", threads));
  }
}

/// The InputError of StreamLog (fails the test when the read succeeds); *rows: rows received.
InputError StreamError(const std::string& path, const ReadOptions& o, std::size_t* rows) {
  Collect sink;
  try {
    StreamLog(path, o, sink);
  } catch (const InputError& e) {
    *rows = sink.log.rows();
    return e;
  }
  ADD_FAILURE() << "no error streaming " << path;
  return InputError("", "none");
}

TEST_F(Stream, SameErrorsAsReadLog) {
  // A time going backwards far into the log, a bad number under kError, and (under kSkip) too
  // many bad lines, which is only known at the end: the consumer has received rows by then.
  std::string back = MixedLog(150'000);
  back += "1.0,20,21,0.001\n";
  const std::string backwards = Write("back.csv", back);
  const std::string bad = Write("bad.csv", MixedLog(150'000));
  std::string many = MixedLog(150'000);
  for (int i = 0; i < 3000; ++i) many += "x,1,2,3\n";
  const std::string too_many = Write("many.csv", many);
  struct Case {
    std::string path;
    ReadOptions options;
    bool rows_before;
  };
  for (const Case& c : {Case{backwards, Skip(), true}, Case{bad, ReadOptions{}, false},
                        Case{too_many, Skip(), true}})
    for (unsigned threads : {1u, 2u}) {
      ReadOptions o = c.options;
      o.threads = threads;
      o.range_bytes = threads == 1 ? 0 : 5000;
      const InputError whole = ErrorOf(c.path, o);
      std::size_t rows = 0;
      const InputError streamed = StreamError(c.path, o, &rows);
      EXPECT_EQ(std::string(streamed.what()), whole.what()) << threads;
      EXPECT_EQ(streamed.line(), whole.line());
      EXPECT_EQ(streamed.column(), whole.column());
      if (c.rows_before) {
        EXPECT_GT(rows, 0u) << whole.what();
      }
    }
}

TEST_F(Stream, GapsAndMedianOfIrregularSteps) {
  // Steps of every size around the median (the histogram holds hundreds of distinct values), an
  // even number of steps (the median is the mean of two), gaps near the 5x limit on both sides,
  // a faster stretch late in the log (the smallest step drops: earlier candidates stay), and a
  // sample resent 100 us after the last (a glitch: not the base of the gap candidates).
  std::string s = "time_s,sensor_temp_c,gyro_x_rad_s\n";
  double t = 1e6;
  for (int i = 0; i < 40'001; ++i) {
    double dt = 0.010 + 1e-5 * ((i * 7919) % 301);
    if (i % 5000 == 17) dt = 0.0623;  // a gap (median 0.011: the 1/3 quantile; limit 0.055)
    if (i % 5000 == 18) dt = 0.0510;  // not quite
    if (i > 30'000) dt = 0.009 + 1e-6 * (i % 13);
    if (i == 40) dt = 1e-4;
    t += dt;
    s += fmt::format("{:.6f},20,0\n", t);
  }
  const std::string p = Write("steps.csv", s);
  for (unsigned threads : {1u, 2u}) {
    ReadOptions o;
    o.threads = threads;
    o.range_bytes = threads == 1 ? 0 : 20'000;
    const ChamberLog whole = ReadLog(p, o);
    EXPECT_EQ(whole.report.gaps.size(), 6u);             // i = 17, 5017, ..., 25017
    EXPECT_NEAR(whole.report.median_dt_s, 0.011, 2e-6);  // steps printed to 1 us
    Collect sink;
    ExpectSameLog(Streamed(p, o, &sink), whole, fmt::format("{} threads", threads));
    EXPECT_EQ(Streamed(p, o, &sink).report.median_dt_s, whole.report.median_dt_s);
  }
}

TEST_F(Stream, ASlowStartIsRefusedNotMislisted) {
  // 1 Hz for 100 rows, then 100 Hz: ReadLog lists the 1 Hz steps as gaps (dt > 5 x 0.01 s); a
  // streamed read cannot (it kept none of them: each was the smallest step so far), and says so,
  // naming the line of the first of them (the largest step not kept).
  std::string s = "time_s,sensor_temp_c,gyro_x_rad_s\n";
  for (int i = 0; i < 100; ++i) s += fmt::format("{},20,0\n", i);
  for (int i = 0; i < 10'000; ++i) s += fmt::format("{:.2f},20,0\n", 100 + 0.01 * i);
  const std::string p = Write("slow.csv", s);
  EXPECT_EQ(ReadLog(p, {}).report.gaps.size(), 100u);  // 99 at 1 Hz, one into the 100 Hz
  std::size_t rows = 0;
  const InputError e = StreamError(p, {}, &rows);
  ExpectHas(e,
            "the step to this row, 1 s, is a gap (more than 5 (--gap-factor) times the median "
            "period, 0.01 s) that a streamed read did not keep");
  EXPECT_EQ(e.line(), 3u);  // row 1 (the header is line 1)
}

/// Block means of two columns over 10 s: what the lag fit keeps (tiny).
class BlockMeans : public RowConsumer {
 public:
  void Rows(ChamberLog& chunk, std::size_t) override {
    const auto& t = chunk.time();
    const auto& y = chunk[Column::kSensorTemp];
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double b = std::floor(t[i] / 10.0);
      if (b != block_ && count_ > 0) {
        means.push_back(sum_ / static_cast<double>(count_));
        sum_ = 0.0;
        count_ = 0;
      }
      block_ = b;
      sum_ += y[i];
      ++count_;
    }
  }
  std::vector<double> means;

 private:
  double block_ = -1.0, sum_ = 0.0;
  std::size_t count_ = 0;
};

TEST_F(Stream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  // 2.5 M rows of 7 columns at 100 Hz (7 h, ~150 MB of CSV): as columns, 140 MB of doubles.
  constexpr std::size_t kRows = 2'500'000;
  const std::string p = (dir_ / "long.csv").string();
  testing::WriteLongLog(p, kRows, 0.01, 2, 1e-5);
  if (HasFatalFailure()) return;
  const std::size_t before = PeakRss();
  BlockMeans sink;
  ReadOptions o;
  o.threads = 2;
  const ChamberLog rest = StreamLog(p, o, sink);
  const std::size_t growth = PeakRss() - std::min(PeakRss(), before);
  EXPECT_EQ(rest.report.rows_read, kRows);
  EXPECT_EQ(sink.means.size(), kRows / 1000 - 1);  // the last block is still open
  EXPECT_EQ(rest.report.gaps.size(), 0u);
  const std::size_t columns = kRows * 7 * sizeof(double);
  // The stream's memory: a few ranges of 1 MiB per thread, the 4 MiB window, the hasher's: 16 MB
  // measured, against 133 MB of columns.
  EXPECT_LT(growth, columns / 2) << growth << " bytes of peak RSS growth";
}

}  // namespace
}  // namespace thermocal::chamber
