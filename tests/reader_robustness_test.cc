// The log reader against hostile and unusual input (issue 9, items 10-18): the window size and
// the fast path never change the result, binary files are named, Windows-1252 / Latin-1 text is
// decoded before names are matched, every converted value is finite, times stay in range and
// strictly increasing (leap seconds included), and hostile sizes (a 2 GiB sparse file, a header
// of 10 million columns, a 100 MB line, /dev/zero) fail fast with bounded memory and a short
// message. The catalogue is docs/reliability.md.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/core.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "memory_test_util.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;
using testing::ExpectSameLog;
using testing::PeakRss;
using testing::ReadThroughFifo;

// The shared reader fixture (reader_test_util.h): a directory per test, Write, ErrorOf, ExpectHas.
class Robust : public testing::ReaderTest {};

// ---------------------------------------------------------------------------------------------
// Item 18: the window size and the fast path do not change the log.

std::string MixedLog() {
  // Every kind of line the reader handles, some longer than the small windows.
  std::string s =
      "# unit_id: IMU-0042\r\n# operator: J\xFCrgen\n\n"
      "time_s,chamber_temp_c,\"sensor_temp_c\",humidity,gyro_z_rad_s,accel_z_m_s2,,note\n";
  for (int i = 0; i < 400; ++i) {
    const double t = i < 200 ? 0.5 * i : 0.5 * i + 60.0;  // one gap
    std::string note = i % 37 == 0 ? std::string(150, 'n') : "x";
    std::string line = fmt::format("{},{},{:.4f},12,{:.6g},{:.5f},,{}", t, -40.0 + 0.01 * i,
                                   -39.5 + 0.011 * i, 0.0011 + 1e-6 * i, 9.807 - 1e-5 * i, note);
    if (i % 11 == 0) line = " " + line;  // leading blank: general path
    if (i % 13 == 0) line += "\r";       // CRLF
    if (i % 17 == 0) line = fmt::format("{},-40,1e1,12,+0.001,9.8,,q", t);   // exponent, '+'
    if (i % 29 == 0) line = fmt::format("{},-40,-39,12,0.00l,9.8,,bad", t);  // bad number
    if (i % 31 == 0) s += "# metadata.between: " + std::to_string(i) + "\n";
    if (i % 41 == 0) s += "   \n";
    s += line + "\n";
  }
  s += "260,-36,-35.2,12,0.0015,9.803,,last";  // a last line without newline
  return s;
}

TEST_F(Robust, WindowSizesAndTheFastPathGiveIdenticalLogs) {
  const std::string p = Write("mixed.csv", MixedLog());
  ReadOptions ref;
  ref.on_bad_line = BadLinePolicy::kSkip;
  ref.max_bad_fraction = 0.1;
  const ChamberLog base = ReadLog(p, ref);
  ASSERT_EQ(base.rows(), 401u - 14u);  // 14 bad lines (i % 29 == 0) skipped
  EXPECT_EQ(base.report.lines_skipped, 14u);
  EXPECT_EQ(base.report.gaps.size(), 1u);
  EXPECT_EQ(base.metadata.at("operator"), "J\xC3\xBCrgen");
  EXPECT_EQ(base.metadata.at("metadata.between"), "372");
  for (std::size_t window : {std::size_t{64}, std::size_t{1024}, kDefaultWindowBytes}) {
    for (bool fast : {true, false}) {
      ReadOptions o = ref;
      o.window_bytes = window;
      o.fast_path = fast;
      ExpectSameLog(ReadLog(p, o), base, fmt::format("window {} fast {}", window, fast));
    }
  }
  // The same through a pipe (read sequentially, hashed as it is read).
  const std::string fifo = (dir_ / "fifo").string();
  ReadOptions o = ref;
  o.window_bytes = 100;
  const ChamberLog piped = ReadThroughFifo(p, fifo, o);
  ChamberLog expect = base;
  expect.report.path = fifo;
  ExpectSameLog(piped, expect, "fifo");
}

TEST_F(Robust, NoHeaderAndClockTimesAcrossWindows) {
  std::string s = "banner line\n";
  for (int i = 0; i < 300; ++i)
    s += fmt::format("2026-12-16T{:02}:{:02}:{:02}.{:03}Z;{:.3f};{:.5f}\n", 10 + i / 3600,
                     (i / 60) % 60, i % 60, (i * 7) % 1000, 20 + 0.01 * i, 1e-3 * std::sin(i));
  const std::string p = Write("nh.csv", s);
  ColumnMap map;
  ApplyColumnOverride(&map, "time_s=0:iso8601");
  ApplyColumnOverride(&map, "sensor_temp_c=1");
  ApplyColumnOverride(&map, "gyro_x_rad_s=2");
  ReadOptions ref;
  ref.column_map = map;
  ref.has_header = false;
  ref.skip_lines = 1;
  const ChamberLog base = ReadLog(p, ref);
  ASSERT_EQ(base.rows(), 300u);
  for (std::size_t window : {std::size_t{64}, std::size_t{1024}})
    for (bool fast : {true, false}) {
      ReadOptions o = ref;
      o.window_bytes = window;
      o.fast_path = fast;
      ExpectSameLog(ReadLog(p, o), base, fmt::format("window {} fast {}", window, fast));
    }
}

// ---------------------------------------------------------------------------------------------
// Item 10: empty header fields and binary files.

TEST_F(Robust, EmptyHeaderFieldIsAWarningNamingItsPosition) {
  const std::string p =
      Write("e.csv",
            "time_s,chamber_temp_c,,sensor_temp_c,gyro_x_rad_s,\n0,20,,20,0.1,\n1,20,,20,0.1,\n");
  const ChamberLog log = ReadLog(p, {});
  EXPECT_EQ(log.rows(), 2u);
  const ReadReport& r = log.report;
  EXPECT_EQ(r.empty_header_fields, 2u);
  ASSERT_EQ(r.warnings.size(), 2u);
  EXPECT_EQ(r.warnings[0].line, 1u);
  EXPECT_EQ(r.warnings[0].column, 23u);
  EXPECT_EQ(r.warnings[0].message, "header field 3 has no name: its column is not read");
  EXPECT_EQ(r.warnings[1].column, 51u);
  EXPECT_TRUE(r.unknown_columns.empty());
  EXPECT_NE(BriefReport(r).find("2 warnings"), std::string::npos) << BriefReport(r);
  EXPECT_EQ(ToJson(r).at("empty_header_fields"), 2);
}

TEST_F(Robust, BinaryFilesAreNamedNotParsed) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      // PX4 ULog and DataFlash logs go to the flight-log reader (flight_log.h), which says what
      // is wrong with these.
      {std::string("ULog\x01\x12\x35\x01", 8) + std::string(200, '\x07'), "no IMU data in the log"},
      {std::string("\xA3\x95\x80\x80\x59", 5) + std::string(100, 'A'),
       "offset 0: FMT of 'AAAA' has unknown format character"},
      {std::string("\xA3\x95\x81", 3) + std::string(100, 'A'),
       "binary file, not a text log: an ArduPilot DataFlash message header (A3 95) without the "
       "FMT message"},
      {std::string("\x1F\x8B\x08\x00", 4) + "rest", "a gzip-compressed file"},
      {std::string("time_s,sensor_temp_c\n0,\0,1\n", 25),
       "binary file, not a text log (a NUL byte at offset 23"},
      {std::string(100, '\x01') + "abc", "control characters"},
      {std::string("\xFF\xFEt\0i\0m\0e\0", 10), "UTF-16 text"},
      {std::string("t\0i\0m\0e\0_\0s\0,\0s\0e\0n\0s\0o\0r\0\n\0", 28), "UTF-16 text"},
  };
  for (const auto& [bytes, what] : cases) {
    const auto e = ErrorOf(Write("bin", bytes));
    ExpectHas(e, what);
    EXPECT_EQ(e.line(), 0u) << e.what();
  }
  ExpectHas(ErrorOf("/dev/zero"), "a NUL byte at offset 0");
}

// ---------------------------------------------------------------------------------------------
// Item 11: text that is not UTF-8.

TEST_F(Robust, Windows1252HeadersAndMetadataAreDecodedBeforeNamesAreMatched) {
  const std::string text =
      "# operator: J\xFCrgen\n"
      "time_s,sensor_temp_c,Temp \xB0"
      "C,gyro_x_rad_s,Note \x80\n"
      "0,20,21,0.001,a\n1,20.1,21.1,0.002,b\n";
  const std::string p = Write("w.csv", text);
  const ChamberLog log = ReadLog(p, {});
  EXPECT_EQ(log.report.encoding, "windows-1252");
  EXPECT_EQ(log.metadata.at("operator"), "J\xC3\xBCrgen");
  ASSERT_EQ(log.report.unknown_columns.size(), 2u);
  EXPECT_EQ(log.report.unknown_columns[0],
            "Temp \xC2\xB0"
            "C");
  EXPECT_EQ(log.report.unknown_columns[1], "Note \xE2\x82\xAC");
  EXPECT_NO_THROW((void)ToJson(log.report).dump());  // strict dump: valid UTF-8
  // A map naming the column, in UTF-8 (a JSON map, a terminal) or in the file's own bytes.
  for (const std::string& name : {std::string("Temp \xC2\xB0"
                                              "C"),
                                  std::string("Temp \xB0"
                                              "C")}) {
    ColumnMap map;
    ApplyColumnOverride(&map, "case_temp_c=" + name);
    ReadOptions o;
    o.column_map = map;
    const ChamberLog m = ReadLog(p, o);
    EXPECT_EQ(m[Column::kCaseTemp], (std::vector<double>{21, 21.1}));
    EXPECT_NO_THROW((void)ToJson(map).dump());
  }
  // Explicit encodings.
  ReadOptions utf8;
  utf8.encoding = TextEncoding::kUtf8;
  const auto e = ErrorOf(p, utf8);
  EXPECT_EQ(e.line(), 1u);
  EXPECT_EQ(e.column(), 14u);
  ExpectHas(e, "byte 0xFC is not UTF-8");
  ReadOptions latin1;
  latin1.encoding = TextEncoding::kLatin1;
  const ChamberLog l1 = ReadLog(p, latin1);
  EXPECT_EQ(l1.report.unknown_columns[1], "Note \xC2\x80");  // a C1 control in Latin-1
  EXPECT_EQ(l1.report.encoding, "latin-1");
  // UTF-8 text read as UTF-8 by auto.
  const ChamberLog u = ReadLog(
      Write("u.csv", "# op: J\xC3\xBCrgen\ntime_s,sensor_temp_c,gyro_x_rad_s\n0,1,2\n"), {});
  EXPECT_EQ(u.report.encoding, "utf-8");
  EXPECT_EQ(u.metadata.at("op"), "J\xC3\xBCrgen");
}

TEST_F(Robust, MessagesAndSkippedLinesAreValidUtf8) {
  const std::string p =
      Write("b.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n0,20,0.1\n1,20,0.\xB0\n2,20,0.1\n");
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  o.max_bad_fraction = 0.5;
  const ChamberLog log = ReadLog(p, o);
  ASSERT_EQ(log.report.skipped.size(), 1u);
  EXPECT_EQ(log.report.skipped[0].reason, "field 3 (gyro_x_rad_s): '0.\\xB0' is not a number");
  EXPECT_NO_THROW((void)ToJson(log.report).dump());
}

// ---------------------------------------------------------------------------------------------
// Item 13: values finite after conversion; time finite, in range, strictly increasing.

TEST_F(Robust, ValuesMustBeFiniteAfterConversion) {
  ColumnMap g;
  ApplyColumnOverride(&g, "accel_x_m_s2=accel:g");
  ReadOptions o;
  o.column_map = g;
  // 0.1e309 is not a double, but 1e308 is: in g it is 9.8e308 m/s^2, which is not.
  auto e = ErrorOf(Write("g.csv", "time_s,sensor_temp_c,accel\n0,20,1\n1,20,1e308\n"), o);
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 6u);
  ExpectHas(e, "field 3 (accel_x_m_s2): '1e308' g is out of the range of a double in m/s^2");
  e = ErrorOf(Write("g2.csv", "time_s,sensor_temp_c,accel\n0,20,0.1e309\n"), o);
  ExpectHas(e, "2:6: field 3 (accel_x_m_s2): '0.1e309' g is out of the range of a double in m/s^2");
  e = ErrorOf(Write("g3.csv", "time_s,sensor_temp_c,accel\n0,20,1e309\n"), o);
  ExpectHas(e, "2:6: field 3 (accel_x_m_s2): '1e309' is out of the range of a double");
  // A time of 1e305 h is 3.6e308 s: out of range of a double; 1e10 h is beyond +-1e12 s.
  ReadOptions h;
  h.time_unit = Unit::kHours;
  e = ErrorOf(Write("h.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n0,20,0\n1e305,20,0\n"), h);
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 1u);
  ExpectHas(e, "out of the range of a double in s");
  e = ErrorOf(Write("h2.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n0,20,0\n1e10,20,0\n"), h);
  ExpectHas(e, "time 3.6e+13 s is outside +-1e+12 s");
  // Nanoseconds since the epoch read as seconds.
  e = ErrorOf(Write("ns.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n1766000000000000000,20,0\n"));
  ExpectHas(e, "a wrong time unit (--time-unit)?");
}

TEST_F(Robust, SynthesisedTimeIsFiniteAndIncreasing) {
  const std::string map_path = Write("m.json", R"({"header": false, "rate_hz": 5e-324,
                          "columns": {"sensor_temp_c": 0, "gyro_x_rad_s": 1}})");
  ReadOptions o;
  o.column_map = LoadColumnMap(map_path);
  const auto e = ErrorOf(Write("r.csv", "20,0.1\n20,0.1\n"), o);
  EXPECT_EQ(e.line(), 2u);
  ExpectHas(e, "time from the sample rate, 1 / 5e-324 Hz = inf s, is outside");
  // A huge rate still gives distinct, increasing times.
  o.column_map->rate_hz = 1e300;
  const ChamberLog log = ReadLog(Write("r2.csv", "20,0.1\n20,0.1\n20,0.1\n"), o);
  EXPECT_LT(log.time()[1], log.time()[2]);
}

// ---------------------------------------------------------------------------------------------
// Item 16: leap seconds.

TEST_F(Robust, LeapSecondIsTheSixtyFirstSecondOfItsMinute) {
  const std::string iso =
      "time_s,sensor_temp_c,gyro_x_rad_s\n"
      "2016-12-31T23:59:59.5Z,20,0\n"
      "2016-12-31T23:59:60Z,20,0\n"
      "2016-12-31T23:59:60.5Z,20,0\n"
      "2017-01-01T00:00:00Z,20,0\n"
      "2017-01-01T01:00:00.5+01:00,20,0\n";
  ReadOptions o;
  o.time_unit = Unit::kIso8601;
  const ChamberLog log = ReadLog(Write("iso.csv", iso), o);
  // 2017-01-01T00:00:00Z is 1483228800 Unix seconds; the leap second is counted, so that time
  // and the ones after are 1 s later than Unix time.
  const double midnight = 1483228800.0;
  EXPECT_EQ(log.time(), (std::vector<double>{midnight - 0.5, midnight, midnight + 0.5,
                                             midnight + 1.0, midnight + 1.5}));
  EXPECT_EQ(log.report.leap_seconds, 1u);
  // With a zone: the leap second is 23:59:60 UTC.
  const ChamberLog zoned =
      ReadLog(Write("z.csv",
                    "time_s,sensor_temp_c,gyro_x_rad_s\n2017-01-01T00:59:59+01:00,20,0\n"
                    "2017-01-01T00:59:60+01:00,20,0\n2017-01-01T01:00:00+01:00,20,0\n"),
              o);
  EXPECT_EQ(zoned.time(), (std::vector<double>{midnight - 1, midnight, midnight + 1}));
  const auto e = ErrorOf(
      Write("bad.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n2016-12-31T12:00:60Z,20,0\n"), o);
  ExpectHas(e, "second 60 is a leap second only at 23:59:60 UTC");
  // Time of day, across midnight.
  ReadOptions tod;
  tod.time_unit = Unit::kTimeOfDay;
  const ChamberLog t = ReadLog(Write("tod.csv",
                                     "time_s,sensor_temp_c,gyro_x_rad_s\n"
                                     "23:59:59,20,0\n23:59:60,20,0\n00:00:00,20,0\n"
                                     "00:00:01,20,0\n"),
                               tod);
  EXPECT_EQ(t.time(), (std::vector<double>{86399, 86400, 86401, 86402}));
  // Fast and general paths agree (the fast path leaves leap seconds to the general one).
  for (bool fast : {true, false}) {
    ReadOptions f = o;
    f.fast_path = fast;
    f.window_bytes = 64;
    ExpectSameLog(ReadLog((dir_ / "iso.csv").string(), f), log, fmt::format("fast {}", fast));
  }
}

// ---------------------------------------------------------------------------------------------
// Item 17: hostile sizes. No timing asserts (speed is for benchmarks); memory is checked against
// the process's peak (in the Release pass: memory_test_util.h ExpectPeakGrowthBelow), and the
// reads are cheap by construction: each stops within the first MiB.

TEST_F(Robust, TwoGigabyteSparseFilesFailFast) {
  const std::size_t rss_before = PeakRss();
  // All NULs (truncate -s 2G): binary, from the first KiB.
  const std::string nuls = Write("nul.csv", "");
  fs::resize_file(nuls, std::uintmax_t{2} << 30);
  ExpectHas(ErrorOf(nuls), "binary file, not a text log (a NUL byte at offset 0");
  // More than a KiB of text, then 2 GiB of NULs without a newline (an SD card's unwritten
  // blocks): the line limit stops it.
  std::string text = "time_s,sensor_temp_c,gyro_x_rad_s\n";
  for (int i = 0; i < 200; ++i) text += std::to_string(i) + ",20,0\n";
  const std::string tail = Write("tail.csv", text);
  fs::resize_file(tail, std::uintmax_t{2} << 30);
  const auto e = ErrorOf(tail);
  EXPECT_EQ(e.line(), 202u);
  EXPECT_EQ(e.column(), kDefaultMaxLineBytes + 1);
  ExpectHas(e, "line longer than 64 KiB, the limit for data lines (--max-line-bytes)");
  testing::ExpectPeakGrowthBelow(rss_before, std::size_t{64} << 20);
}

TEST_F(Robust, HeaderOfTenMillionColumnsFailsAtTheHeaderLimit) {
  const std::string p = (dir_ / "wide.csv").string();
  {
    std::ofstream f(p, std::ios::binary);
    std::string chunk;
    for (int i = 0; i < 10'000'000; ++i) {
      chunk += "c";
      chunk += std::to_string(i % 1000000);
      chunk += ',';
      if (chunk.size() > (1 << 20)) {
        f << chunk;
        chunk.clear();
      }
    }
    f << chunk << "sensor_temp_c\n";
  }
  ASSERT_GT(fs::file_size(p), std::uintmax_t{75} << 20);
  const std::size_t rss_before = PeakRss();
  const auto e = ErrorOf(p);
  EXPECT_EQ(e.line(), 1u);
  ExpectHas(e, "line longer than 1 MiB, the limit for the lines up to the header");
  testing::ExpectPeakGrowthBelow(rss_before, std::size_t{64} << 20);
}

TEST_F(Robust, WideHeaderWithARaisedLimitIsReadAndListedBriefly) {
  // 200 000 columns (the full 10 million behave the same, in ~40 bytes per column: see
  // docs/reliability.md).
  std::string header, row;
  for (int i = 0; i < 200'000; ++i) {
    // Appended piecewise: "c" + std::to_string(i) trips a GCC 12 -Wrestrict false positive.
    header.append("c").append(std::to_string(i)).append(",");
    row += "1,";
  }
  const std::string p = Write("wide.csv", header + "time_s,sensor_temp_c,gyro_x_rad_s\n" + row +
                                              "0,20,0.1\n" + row + "1,20,0.1\n");
  ReadOptions o;
  o.max_header_bytes = 4 << 20;
  o.max_line_bytes = 1 << 20;
  const ChamberLog log = ReadLog(p, o);
  EXPECT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.report.unknown_column_count, 200'000u);
  EXPECT_EQ(log.report.unknown_columns.size(), 100u);
  ColumnMap map;
  ApplyColumnOverride(&map, "case_temp_c=nope");
  o.column_map = map;
  const auto e = ErrorOf(p, o);
  ExpectHas(e, "(it has 'c0', 'c1'");
  ExpectHas(e, "and 199983 more)");
  EXPECT_LT(std::string(e.what()).size(), 600u);
}

TEST_F(Robust, HundredMegabyteLineFailsAtTheLineLimitWithAShortMessage) {
  const std::string p = (dir_ / "long.csv").string();
  {
    std::ofstream f(p, std::ios::binary);
    f << "time_s,sensor_temp_c,gyro_x_rad_s\n0,20,0\n1,";
    const std::string mb(1 << 20, '7');
    for (int i = 0; i < 100; ++i) f << mb;
    f << ",0\n2,20,0\n";
  }
  const std::size_t rss_before = PeakRss();
  auto e = ErrorOf(p);
  EXPECT_EQ(e.line(), 3u);
  ExpectHas(e, "line longer than 64 KiB");
  EXPECT_LT(std::string(e.what()).size(), 300u);
  // Skipped under the skip policy (the rest of the line is read and dropped, not kept).
  ReadOptions skip;
  skip.on_bad_line = BadLinePolicy::kSkip;
  skip.max_bad_fraction = 0.5;
  const ChamberLog log = ReadLog(p, skip);
  EXPECT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.report.lines_skipped, 1u);
  EXPECT_EQ(log.report.lines_total, 4u);
  testing::ExpectPeakGrowthBelow(rss_before, std::size_t{64} << 20);
  // With the limit raised, a bad field is quoted with a few dozen bytes and its length (a 1 MB
  // field here: parsing 100 MB of digits would only take longer).
  const std::string q = Write("field.csv", "time_s,sensor_temp_c,gyro_x_rad_s\n0,20,0\n1," +
                                               std::string(1 << 20, '7') + "x,0\n");
  ReadOptions big;
  big.max_line_bytes = 2 << 20;
  e = ErrorOf(q, big);
  ExpectHas(e,
            "3:3: field 2 (sensor_temp_c): '77777777777777777777777777777777...' (1048577 bytes) "
            "is out of the range of a double");
  EXPECT_LT(std::string(e.what()).size(), 300u);
}

TEST_F(Robust, LimitsAreOptionsWithRanges) {
  ReadOptions o;
  std::string why;
  o.max_line_bytes = 10;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("max_line_bytes = 10 must be in [64, "), std::string::npos) << why;
  o = {};
  o.window_bytes = 0;
  EXPECT_FALSE(o.IsValid(&why));
  // A header just over a lowered limit.
  ReadOptions small;
  small.max_header_bytes = 64;
  const auto e = ErrorOf(Write("h.csv", "# " + std::string(70, 'x') + "\ntime_s\n"), small);
  EXPECT_EQ(e.line(), 1u);
  EXPECT_EQ(e.column(), 65u);
}

}  // namespace
}  // namespace thermocal::chamber
