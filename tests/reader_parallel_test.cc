// The parallel parse of the log reader (issue 14 item 2; chamber/reader.h "Parallel parse"): the
// data lines cut into byte ranges at line boundaries, parsed on threads and appended in file
// order, give exactly the serial parse's log and report, and exactly its error (the first in
// file order, with its file, line and column), whatever the range size and the thread count.
// Ranges are forced small (ReadOptions::range_bytes down to 1 byte: a boundary before every
// line) so that boundaries fall next to every kind of line: comments and metadata, blank lines,
// bad and overlong lines, CRLF, quoted fields, gaps, the last line without a newline.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/core.h>

#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

using testing::ExpectSameLog;
using testing::kHeader;
using testing::ReadThroughFifo;

class Parallel : public testing::ReaderTest {};

/// Range sizes down to one byte (every line its own range, most ranges empty), and ones that
/// cut anywhere; with one thread (the ranges in turn) and with more threads than cores.
const std::vector<std::size_t> kRangeBytes = {1, 7, 61, 500, 4096};
const std::vector<unsigned> kThreads = {1, 2, 3};

ReadOptions Serial(ReadOptions o) {
  o.threads = 1;
  o.range_bytes = 0;  // one thread and no range size: the serial parse
  return o;
}

/// Reads `path` serially, then in ranges of every size of kRangeBytes on every thread count,
/// and expects the same log each time; returns the serial log.
ChamberLog ExpectRangesMatchSerial(const std::string& path, const ReadOptions& o,
                                   const std::vector<std::size_t>& sizes = kRangeBytes) {
  const ChamberLog serial = ReadLog(path, Serial(o));
  for (std::size_t bytes : sizes)
    for (unsigned threads : kThreads) {
      ReadOptions p = o;
      p.range_bytes = bytes;
      p.threads = threads;
      ExpectSameLog(ReadLog(path, p), serial,
                    fmt::format("{}: ranges of {} bytes on {} threads", path, bytes, threads));
    }
  return serial;
}

/// Reads `path` serially and expects an InputError; then the same error (file, line, column,
/// message) from every range size and thread count.
void ExpectSameError(const std::string& path, const ReadOptions& o, std::size_t line,
                     std::size_t column, const std::string& what) {
  std::string serial;
  try {
    ReadLog(path, Serial(o));
    ADD_FAILURE() << "no error reading " << path;
    return;
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.column(), column) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    serial = e.what();
  }
  for (std::size_t bytes : kRangeBytes)
    for (unsigned threads : kThreads) {
      ReadOptions p = o;
      p.range_bytes = bytes;
      p.threads = threads;
      const std::string where = fmt::format("ranges of {} bytes on {} threads", bytes, threads);
      try {
        ReadLog(path, p);
        ADD_FAILURE() << "no error with " << where;
      } catch (const InputError& e) {
        EXPECT_EQ(e.file(), path) << where;
        EXPECT_EQ(e.line(), line) << where << ": " << e.what();
        EXPECT_EQ(e.column(), column) << where << ": " << e.what();
        EXPECT_EQ(e.what(), serial) << where;
      }
    }
}

/// A log with every kind of line among the data lines: a byte-order mark, a banner dropped by
/// skip_lines, comments and blank lines before a late header, metadata between data lines (one
/// key repeated, one in Windows-1252), CRLF lines, quoted and blank-padded fields, bad numbers,
/// wrong field counts, an overlong data line and an overlong metadata line (with
/// max_line_bytes 200), two gaps, and a cut-off last line.
std::string OddLog() {
  std::string s =
      "\xEF\xBB\xBF"
      "banner: capture started\n# unit_id: IMU-7\n\n# rig: A\n\n"
      "time_s,chamber_temp_c,sensor_temp_c,note,gyro_x_rad_s,accel_z_m_s2\n";
  for (int i = 0; i < 600; ++i) {
    const double t = i < 250 ? 0.5 * i : i < 400 ? 0.5 * i + 40.0 : 0.5 * i + 95.0;
    std::string line = fmt::format("{},{:.3f},{:.4f},n{},{:.7f},{:.5f}", t, -40.0 + 0.2 * i,
                                   -39.0 + 0.2 * i, i, 1e-3 + 1e-6 * i, 9.80665 - 1e-6 * i);
    if (i % 7 == 0) line += "\r";                                                 // CRLF
    if (i % 11 == 0) line = fmt::format("\"{}\", -40 ,-39,\"a b\",1e-3,9.8", t);  // quoted
    if (i % 23 == 0) line = fmt::format("{},-40,-39,x,0.00l,9.8", t);             // bad number
    if (i % 31 == 0) line = fmt::format("{},-40,-39,x,0.001", t);                 // too few fields
    if (i == 333) line = fmt::format("{},-40,-39,{},0.001,9.8", t, std::string(300, 'z'));
    if (i % 19 == 0) s += "# station: " + std::to_string(i) + "\n";
    if (i == 100) s += "# operator: J\xFCrgen\n";                  // Windows-1252
    if (i == 200) s += "# long: " + std::string(400, 'q') + "\n";  // overlong: a warning
    if (i % 13 == 0) s += "   \n";
    if (i % 17 == 0) s += "# a comment between rows\r\n";
    s += line + "\n";
  }
  s += "396,-35,-34,last,0.0015";  // cut off: too few fields, no newline
  return s;
}

ReadOptions OddOptions() {
  ReadOptions o;
  o.skip_lines = 1;
  o.on_bad_line = BadLinePolicy::kSkip;
  o.max_bad_fraction = 0.2;
  o.max_line_bytes = 200;
  return o;
}

TEST_F(Parallel, OddLogIsTheSameInRangesOfAnySize) {
  const std::string p = Write("odd.csv", OddLog());
  const ChamberLog log = ExpectRangesMatchSerial(p, OddOptions());
  // The serial reference itself, checked against the construction of OddLog: 600 data lines
  // and a cut-off one; bad: the bad numbers, the short lines, the overlong line and the last.
  const ReadReport& r = log.report;
  EXPECT_EQ(r.data_lines, 601u);
  std::size_t bad = 1;  // the cut-off last line
  for (int i = 0; i < 600; ++i) bad += (i % 23 == 0 || i % 31 == 0 || i == 333) ? 1 : 0;
  EXPECT_EQ(r.lines_skipped, bad);
  EXPECT_EQ(log.rows(), 601u - bad);
  EXPECT_EQ(r.gaps.size(), 2u);
  EXPECT_EQ(r.warning_count, 1u);
  EXPECT_EQ(r.encoding, "windows-1252");
  EXPECT_EQ(log.metadata.at("operator"), "J\xC3\xBCrgen");
  EXPECT_EQ(log.metadata.at("station"), "589");  // the last one wins, as serially
  EXPECT_EQ(r.leading_lines_dropped, 1u);
  EXPECT_FALSE(r.sha256.empty());
}

TEST_F(Parallel, FastAndGeneralPathsAndSmallWindowsAgreeInRanges) {
  const std::string p = Write("odd.csv", OddLog());
  ReadOptions o = OddOptions();
  o.fast_path = false;
  o.window_bytes = 64;  // lines carried across windows inside the ranges too
  const ChamberLog general = ExpectRangesMatchSerial(p, o, {1, 97, 4096});
  ExpectSameLog(general, ReadLog(p, Serial(OddOptions())), "general path vs fast path");
}

TEST_F(Parallel, BundledLogsAreTheSameInRanges) {
  const std::string src = THERMOCAL_SOURCE_DIR;
  // The 1 Hz sample run (2.7 MB, canonical, time column): parsed in ranges.
  ExpectRangesMatchSerial(src + "/data/sample/standard-1hz.csv", ReadOptions{},
                          {4096, 65536, std::size_t{1} << 20});
  // The BMI270 captures: no time column (rate from the column map), so they stay serial, and
  // a range size must not change that.
  ReadOptions o;
  o.column_map = LoadColumnMap(src + "/data/column-maps/bmi270.json");
  o.on_bad_line = BadLinePolicy::kSkip;
  for (const char* f : {"BMI_270_cold_test_.csv", "BMI_270_hot_test.csv"})
    ExpectRangesMatchSerial(src + "/data/real/bmi270/" + f, o, {61, 4096});
}

TEST_F(Parallel, DefaultRangesOnThreadsMatchOneThread) {
  // 3.5 MB: four ranges of the default size, parsed in parallel by default (threads = 0).
  std::string s = "# unit_id: big\ntime_s,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s\n";
  for (int i = 0; i < 90000; ++i) {
    s += fmt::format("{:.2f},{:.4f},{:.7f},{:.7f}\n", 0.01 * i, 20.0 + 1e-4 * i, 1e-3 + 1e-9 * i,
                     -2e-3 + 1e-9 * i);
    if (i % 20000 == 0) s += "# marker: " + std::to_string(i) + "\n";
  }
  const std::string p = Write("big.csv", s);
  ReadOptions one;
  one.threads = 1;
  const ChamberLog serial = ReadLog(p, one);
  ASSERT_EQ(serial.rows(), 90000u);
  ReadOptions dflt;  // threads 0: every core, ranges of kDefaultRangeBytes
  for (unsigned threads : {0u, 2u, 4u}) {
    dflt.threads = threads;
    ExpectSameLog(ReadLog(p, dflt), serial, fmt::format("{} threads", threads));
  }
}

TEST_F(Parallel, ErrorIsTheFirstInFileOrder) {
  // A temperature out of range on line 40 and a bad number on line 150 (in a later range): the
  // temperature is the error, with its line and column, on every range size and thread count.
  std::string s = kHeader;
  for (int i = 0; i < 200; ++i) {
    std::string line = fmt::format("{},{},0.001", i, 20 + 0.01 * i);
    if (i == 38) line = fmt::format("{},250.5,0.001", i);
    if (i == 148) line = fmt::format("{},21,0.0x1", i);
    s += line + "\n";
  }
  const std::string p = Write("two.csv", s);
  ExpectSameError(p, ReadOptions{}, 40, 4, "sensor_temp_c = 250.5 degC is outside");
  // Without the temperature, the bad number is the error (BadLinePolicy::kError).
  const std::string q = Write("one.csv", s.replace(s.find("250.5"), 5, "21.00"));
  ExpectSameError(q, ReadOptions{}, 150, 8, "field 3 (gyro_x_rad_s)");
}

TEST_F(Parallel, TimeGoingBackAtARangeBoundaryNamesBothLines) {
  // Ranges of one byte put a boundary before every line, so the step back at line 103 is
  // always between the last row of one range and the first of the next; comments between
  // them move the previous row's line away from the line before.
  std::string s = kHeader;
  for (int i = 0; i < 150; ++i) {
    if (i == 100) s += "# a comment\n\n";
    s += fmt::format("{},{},0.001\n", i == 100 ? 98.5 : i, 20);
  }
  const std::string p = Write("back.csv", s);
  ExpectSameError(p, ReadOptions{}, 104, 1, "time goes backwards: 98.5 s after 99 s on line 101");
  // A repeated time under the skip policy is still an error (a wrong column, not line noise).
  std::string r = kHeader;
  for (int i = 0; i < 150; ++i) r += fmt::format("{},20,0.001\n", i == 120 ? 119 : i);
  ReadOptions skip;
  skip.on_bad_line = BadLinePolicy::kSkip;
  ExpectSameError(Write("repeat.csv", r), skip, 122, 1, "time repeats: 119 s after 119 s");
}

TEST_F(Parallel, TooManyBadLinesAndEncodingErrorsAreTheSerialOnes) {
  std::string s = kHeader;
  for (int i = 0; i < 300; ++i) s += i % 9 == 4 ? "garbage\n" : fmt::format("{},20,0.001\n", i);
  ReadOptions skip;
  skip.on_bad_line = BadLinePolicy::kSkip;
  skip.max_bad_fraction = 0.05;  // 33 of 300 are bad (i % 9 == 4)
  ExpectSameError(Write("noisy.csv", s), skip, 6, 8, "33 of 300 data lines are bad");
  // A metadata line that is not UTF-8 under --encoding utf-8, after 200 good rows.
  std::string u = kHeader;
  for (int i = 0; i < 300; ++i) {
    if (i == 200) u += "# operator: J\xFCrgen\n";
    u += fmt::format("{},20,0.001\n", i);
  }
  ReadOptions utf8;
  utf8.encoding = TextEncoding::kUtf8;
  ExpectSameError(Write("latin.csv", u), utf8, 202, 14, "byte 0xFC is not UTF-8");
}

TEST_F(Parallel, NoHeaderAndClockTimesAreTheSame) {
  // No header (a column map by index, a time column): the first line is data, read before the
  // ranges. A clock-time log stays serial (midnights and leap seconds carry between rows).
  std::string s = "garbled first line\n";
  for (int i = 0; i < 300; ++i) s += fmt::format("{:.1f};{:.2f};{:.6f}\n", 0.1 * i, 25.0, 1e-4 * i);
  const std::string p = Write("noheader.csv", s);
  ReadOptions o;
  o.column_map =
      ParseColumnMap(nlohmann::json::parse(R"({"format": "thermocal.column-map", "version": 1,
    "delimiter": "semicolon", "header": false, "columns": {"time_s": {"index": 0},
    "sensor_temp_c": {"index": 1}, "gyro_z_rad_s": {"index": 2}}})"),
                     "map.json");
  o.on_bad_line = BadLinePolicy::kSkip;
  const ChamberLog log = ExpectRangesMatchSerial(p, o);
  EXPECT_EQ(log.rows(), 300u);
  EXPECT_EQ(log.report.lines_skipped, 1u);

  std::string c = kHeader;
  for (int i = 0; i < 200; ++i) {          // 23:59:50.0 to 00:00:09.9: midnight after 100 rows
    const int ds = (863900 + i) % 864000;  // tenths of a second since midnight
    c += fmt::format("{:02d}:{:02d}:{:02d}.{:d},20,0.001\n", ds / 36000, ds / 600 % 60,
                     ds / 10 % 60, ds % 10);
  }
  ReadOptions clock;
  clock.time_unit = Unit::kTimeOfDay;
  clock.on_bad_line = BadLinePolicy::kSkip;
  const ChamberLog clocked = ExpectRangesMatchSerial(Write("clock.csv", c), clock, {7, 500});
  ASSERT_EQ(clocked.rows(), 200u);
  // One midnight counted: 0.1 s steps throughout (to the rounding of 86 400 + 0.1 k).
  EXPECT_NEAR(clocked.time().back() - clocked.time().front(), 19.9, 1e-9);
}

TEST_F(Parallel, PipesAreReadSeriallyWithTheSameResult) {
  const std::string p = Write("odd.csv", OddLog());
  const ChamberLog base = ReadLog(p, Serial(OddOptions()));
  const std::string fifo = (dir_ / "fifo").string();
  ReadOptions o = OddOptions();
  o.range_bytes = 7;
  o.threads = 2;
  const ChamberLog piped = ReadThroughFifo(p, fifo, o);
  ChamberLog expect = base;
  expect.report.path = fifo;
  ExpectSameLog(piped, expect, "fifo");
}

TEST_F(Parallel, RangeBytesIsAnOptionWithARange) {
  ReadOptions o;
  o.range_bytes = kMaxLineLimit + 1;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("range_bytes"), std::string::npos) << why;
  o.range_bytes = 1;
  EXPECT_TRUE(o.IsValid(&why)) << why;
}

}  // namespace
}  // namespace thermocal::chamber
