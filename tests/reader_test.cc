// The chamber-log reader on canonical CSV: subsets of the columns in any order, metadata, the
// SHA-256, CRLF, quotes and BOM, delimiters, every bad-input case with its exact
// file:line:column, the skip policy and its cap, and gaps. Column maps and units:
// reader_units_test.cc; the real BMI270 captures and `thermocal check`: reader_bmi270_test.cc.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

using namespace thermocal::testing;  // ReaderTest, kTight, kHeader (reader_test_util.h)

// ---------------------------------------------------------------------------------------------
// Canonical CSV

TEST_F(ReaderTest, CanonicalSubsetAnyOrderWithMetadataAndUnknownColumns) {
  const std::string content =
      "# unit_id: IMU-0042\n"
      "#sensor:   BMI270  \n"
      "# a plain comment, no metadata\n"
      "\n"
      "gyro_z_rad_s, humidity, time_s, chamber_temp_c, accel_x_m_s2\n"
      "0.001, 45, 0.0, -40.5, 9.81\n"
      "# mid-file comment\n"
      "0.002, 46, 0.5, -40.25, 9.80\n"
      "+0.003, 47, 1.0, -40.0, 9.79\n";
  const std::string p = Write("log.csv", content);
  const ChamberLog log = ReadLog(p, ReadOptions{});
  ASSERT_EQ(log.rows(), 3u);
  EXPECT_TRUE(log.Has(Column::kChamberTemp));
  EXPECT_TRUE(log.Has(Column::kGyroZ));
  EXPECT_TRUE(log.Has(Column::kAccelX));
  EXPECT_FALSE(log.Has(Column::kGyroX));
  EXPECT_FALSE(log.Has(Column::kSensorTemp));
  EXPECT_EQ(log.time(), (std::vector<double>{0.0, 0.5, 1.0}));
  EXPECT_EQ(log[Column::kChamberTemp], (std::vector<double>{-40.5, -40.25, -40.0}));
  EXPECT_EQ(log[Column::kGyroZ], (std::vector<double>{0.001, 0.002, 0.003}));
  EXPECT_EQ(log[Column::kAccelX], (std::vector<double>{9.81, 9.80, 9.79}));
  EXPECT_EQ(log.metadata.size(), 2u);
  EXPECT_EQ(log.metadata.at("unit_id"), "IMU-0042");
  EXPECT_EQ(log.metadata.at("sensor"), "BMI270");
  const ReadReport& r = log.report;
  EXPECT_EQ(r.lines_total, 9u);
  EXPECT_EQ(r.comment_lines, 4u);
  EXPECT_EQ(r.blank_lines, 1u);
  EXPECT_EQ(r.rows_read, 3u);
  EXPECT_EQ(r.data_lines, 3u);
  EXPECT_EQ(r.lines_skipped, 0u);
  EXPECT_EQ(r.unknown_columns, (std::vector<std::string>{"humidity"}));
  EXPECT_EQ(r.delimiter, "comma");
  EXPECT_DOUBLE_EQ(r.median_dt_s, 0.5);
  EXPECT_TRUE(r.gaps.empty());
  EXPECT_FALSE(r.time_synthesised);
  EXPECT_EQ(r.sha256, Sha256Hex(content));
}

TEST_F(ReaderTest, Sha256KnownVectorsAndOptOut) {
  // FIPS 180-2 appendix B.1 test vector, and the digest of the empty string.
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  ReadOptions o;
  o.compute_hash = false;
  const ChamberLog log = ReadLog(Write("a.csv", kHeader + "0,20,0.1\n1,20,0.1\n"), o);
  EXPECT_TRUE(log.report.sha256.empty());
}

TEST_F(ReaderTest, CrlfLineEndingsReadLikeLf) {
  const std::string lf = "# unit_id: x\n" + kHeader + "0,20,0.5\n1,21,0.25\n2,22,0.125\n";
  std::string crlf;
  for (char c : lf) crlf += (c == '\n') ? std::string("\r\n") : std::string(1, c);
  const ChamberLog a = ReadLog(Write("lf.csv", lf), ReadOptions{});
  const ChamberLog b = ReadLog(Write("crlf.csv", crlf), ReadOptions{});
  EXPECT_EQ(a.columns, b.columns);
  EXPECT_EQ(b.metadata.at("unit_id"), "x");
  EXPECT_EQ(b.report.lines_total, 5u);
  EXPECT_EQ(b[Column::kSensorTemp], (std::vector<double>{20, 21, 22}));
  // An error in a CRLF file points at the same column as in the LF file.
  ExpectError("time_s,sensor_temp_c,gyro_x_rad_s\r\n0,20,0.5\r\n1,21,abc\r\n", ReadOptions{}, 3, 6,
              "'abc' is not a number");
}

TEST_F(ReaderTest, LastLineWithoutNewlineIsRead) {
  const ChamberLog log = ReadLog(Write("a.csv", kHeader + "0,20,0.5\n1,21,0.25"), ReadOptions{});
  EXPECT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.report.lines_total, 3u);
}

TEST_F(ReaderTest, QuotedFieldsAndUtf8Bom) {
  const ChamberLog log = ReadLog(
      Write("a.csv",
            "\xEF\xBB\xBF\"time_s\",\"sensor_temp_c\",\"gyro_x_rad_s\"\n\"0\",\"20\",\"1\"\n"),
      ReadOptions{});
  ASSERT_EQ(log.rows(), 1u);
  EXPECT_EQ(log[Column::kGyroX][0], 1.0);
}

// ---------------------------------------------------------------------------------------------
// Delimiters

TEST_F(ReaderTest, DelimitersExplicitAndAutoDetected) {
  struct Case {
    std::string content;
    Delimiter set;
    std::string expect_name;
  };
  const std::vector<Case> cases = {
      {"time_s,sensor_temp_c,gyro_x_rad_s\n0,20.5,0.25\n1,21.5,0.5\n", Delimiter::kComma, "comma"},
      {"time_s;sensor_temp_c;gyro_x_rad_s\n0;20.5;0.25\n1;21.5;0.5\n", Delimiter::kSemicolon,
       "semicolon"},
      {"time_s\tsensor_temp_c\tgyro_x_rad_s\n0\t20.5\t0.25\n1\t21.5\t0.5\n", Delimiter::kTab,
       "tab"},
      {"  time_s   sensor_temp_c  gyro_x_rad_s\n 0 \t 20.5   0.25 \n1 21.5\t0.5\n",
       Delimiter::kWhitespace, "whitespace"},
  };
  for (const auto& c : cases) {
    for (bool automatic : {true, false}) {
      ReadOptions o;
      if (!automatic) o.delimiter = c.set;
      const ChamberLog log = ReadLog(Write("d.csv", c.content), o);
      SCOPED_TRACE(c.expect_name + (automatic ? " auto" : " explicit"));
      EXPECT_EQ(log.report.delimiter, c.expect_name);
      EXPECT_EQ(log.time(), (std::vector<double>{0, 1}));
      EXPECT_EQ(log[Column::kSensorTemp], (std::vector<double>{20.5, 21.5}));
      EXPECT_EQ(log[Column::kGyroX], (std::vector<double>{0.25, 0.5}));
    }
  }
  // A wrong explicit delimiter leaves one field named by the whole header: no temperature column.
  ReadOptions o;
  o.delimiter = Delimiter::kSemicolon;
  ExpectError(cases[0].content, o, 1, 1, "no temperature column");
}

TEST_F(ReaderTest, DelimiterAndUnitNamesRoundTrip) {
  for (Delimiter d : {Delimiter::kAuto, Delimiter::kComma, Delimiter::kSemicolon, Delimiter::kTab,
                      Delimiter::kWhitespace})
    EXPECT_EQ(DelimiterFromString(ToString(d)), d);
  EXPECT_FALSE(DelimiterFromString("pipe").has_value());
  for (Unit u : {Unit::kSeconds, Unit::kMilliseconds, Unit::kMicroseconds, Unit::kNanoseconds,
                 Unit::kRadPerS, Unit::kDegPerS, Unit::kMPerS2, Unit::kG, Unit::kCelsius,
                 Unit::kFahrenheit, Unit::kKelvin, Unit::kCounts})
    EXPECT_EQ(UnitFromString(ToString(u)), u);
  EXPECT_TRUE(UnitFits(Column::kGyroY, Unit::kDegPerS));
  EXPECT_FALSE(UnitFits(Column::kGyroY, Unit::kG));
  EXPECT_FALSE(UnitFits(Column::kTime, Unit::kCelsius));
  EXPECT_EQ(BadLinePolicyFromString("skip"), BadLinePolicy::kSkip);
  EXPECT_FALSE(BadLinePolicyFromString("ignore").has_value());
}

// ---------------------------------------------------------------------------------------------
// Bad input: each case with its exact line and column

TEST_F(ReaderTest, MissingFile) {
  const std::string p = (dir_ / "nope.csv").string();
  try {
    ReadLog(p, ReadOptions{});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 0u);
    EXPECT_EQ(std::string(e.what()), p + ": cannot open: No such file or directory");
  }
}

TEST_F(ReaderTest, EmptyFileAndCommentsOnly) {
  const std::string p = Write("empty.csv", "");
  try {
    ReadLog(p, ReadOptions{});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), p + ": empty file");
  }
  const std::string q = Write("comments.csv", "# unit_id: 1\n\n# nothing else\n");
  try {
    ReadLog(q, ReadOptions{});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 0u);
    EXPECT_NE(std::string(e.what()).find("no header line in the file (3 lines"), std::string::npos)
        << e.what();
  }
}

TEST_F(ReaderTest, HeaderOnly) {
  ExpectError("# unit_id: 7\n" + kHeader, ReadOptions{}, 2, 1, "header only: no data rows");
  ExpectError("# unit_id: 7\n" + kHeader + "# only a comment after it\n\n", ReadOptions{}, 2, 1,
              "header only");
}

TEST_F(ReaderTest, NoTemperatureColumn) {
  ExpectError("# c\ntime_s,gyro_x_rad_s,temperature\n0,1,20\n", ReadOptions{}, 2, 1,
              "no temperature column (need sensor_temp_c, case_temp_c or chamber_temp_c)");
}

TEST_F(ReaderTest, NoSensorColumn) {
  ExpectError("time_s,case_temp_c,gyro_x\n0,20,1\n", ReadOptions{}, 1, 1, "no sensor column");
}

TEST_F(ReaderTest, DuplicateColumnNames) {
  // "gyro_x_rad_s" appears at fields 2 and 4; the second starts at character 33.
  ExpectError("time_s,gyro_x_rad_s,case_temp_c,gyro_x_rad_s\n0,1,20,1\n", ReadOptions{}, 1, 33,
              "duplicate column name 'gyro_x_rad_s' (fields 2 and 4)");
}

TEST_F(ReaderTest, UnparseableNumber) {
  ExpectError(kHeader + "0,20,0.1\n1,20.1.5,0.1\n", ReadOptions{}, 3, 3,
              "field 2 (sensor_temp_c): '20.1.5' is not a number");
  ExpectError(kHeader + "0,20,0.1\n1,,0.1\n", ReadOptions{}, 3, 3,
              "field 2 (sensor_temp_c): empty field");
  ExpectError(kHeader + "0,20,1e999\n", ReadOptions{}, 2, 6, "out of the range of a double");
}

TEST_F(ReaderTest, WrongNumberOfFields) {
  // Too few: the column is one past the end of the line.
  ExpectError(kHeader + "0,20,0.1\n1,20\n", ReadOptions{}, 3, 5, "expected 3 fields, found 2");
  // Too many: the column is where the first extra field starts.
  ExpectError(kHeader + "0,20,0.1\n1,20,0.1,7\n", ReadOptions{}, 3, 10,
              "expected 3 fields, found 4");
  // A cut-off last line says so.
  ExpectError(kHeader + "0,20,0.1\n1,2", ReadOptions{}, 3, 4,
              "expected 3 fields, found 2 (last line has no newline: cut off?)");
}

TEST_F(ReaderTest, NanAndInf) {
  ExpectError(kHeader + "0,20,0.1\n1,20,nan\n", ReadOptions{}, 3, 6,
              "field 3 (gyro_x_rad_s): 'nan' is not a finite number (NaN/Inf)");
  ExpectError(kHeader + "0,20,0.1\n1,-inf,0.1\n", ReadOptions{}, 3, 3, "'-inf' is not a finite");
  ExpectError(kHeader + "0,20,0.1\nInfinity,20,0.1\n", ReadOptions{}, 3, 1, "not a finite");
}

TEST_F(ReaderTest, TimeGoingBackwardsOrRepeating) {
  ExpectError(kHeader + "0,20,0.1\n1,20,0.1\n# c\n0.5,20,0.1\n", ReadOptions{}, 5, 1,
              "time goes backwards: 0.5 s after 1 s on line 3");
  ExpectError(kHeader + "0,20,0.1\n1,20,0.1\n 1 ,20,0.1\n", ReadOptions{}, 4, 2,
              "time repeats: 1 s after 1 s on line 3");
  // Always an error, even under the skip policy (a wrong column or a merged file, not noise).
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  ExpectError(kHeader + "0,20,0.1\n1,20,0.1\n0.5,20,0.1\n", o, 4, 1, "time goes backwards");
}

TEST_F(ReaderTest, TemperatureOutsideRange) {
  ExpectError(kHeader + "0,20,0.1\n1,200.5,0.1\n", ReadOptions{}, 3, 3,
              "sensor_temp_c = 200.5 degC is outside [-100, 200] degC");
  ExpectError(kHeader + "0,20,0.1\n1,-100.01,0.1\n", ReadOptions{}, 3, 3, "is outside");
  // The limits are options, applied after unit conversion (Kelvin in a canonical _c column).
  ReadOptions o;
  o.temp_min_c = 0;
  o.temp_max_c = 50;
  ExpectError(kHeader + "0,20,0.1\n1,293.15,0.1\n", o, 3, 3, "[0, 50] degC");
  ExpectError("time_s,chamber_temp_c,sensor_temp_c,accel_z_m_s2\n0,-40,-41,9.8\n1,-40,-101,9.8\n",
              ReadOptions{}, 3, 7, "sensor_temp_c = -101");
}

TEST_F(ReaderTest, TimeColumnRequiredUnlessRateGiven) {
  ExpectError("sensor_temp_c,gyro_x_rad_s\n20,0.1\n", ReadOptions{}, 1, 1,
              "no time column (time_s) and no sample rate (--rate-hz)");
  ReadOptions o;
  o.rate_hz = 10.0;
  ExpectError("sensor_temp_c,time_s,gyro_x_rad_s\n20,0,0.1\n", o, 1, 15,
              "has a time column and a sample rate (10 Hz)");
}

TEST_F(ReaderTest, InvalidOptionsAreRejected) {
  std::string why;
  ReadOptions o;
  EXPECT_TRUE(o.IsValid(&why));
  o.max_bad_fraction = 1.5;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("max_bad_fraction = 1.5"), std::string::npos) << why;
  o = ReadOptions{};
  o.gap_factor = 1.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("gap_factor"), std::string::npos);
  o = ReadOptions{};
  o.temp_min_c = 10;
  o.temp_max_c = 5;
  EXPECT_FALSE(o.IsValid(&why));
  o = ReadOptions{};
  o.rate_hz = -1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("rate_hz = -1"), std::string::npos);
  o = ReadOptions{};
  o.time_unit = Unit::kG;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THROW(ReadLog(Write("a.csv", kHeader + "0,20,0.1\n"), o), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Skip policy, cap, gaps

TEST_F(ReaderTest, SkipPolicyCountsAndReportsBrokenLines) {
  // 200 data lines at 1 Hz, two of them broken (1 % cap = 2 lines: allowed).
  std::string content = "time_s,sensor_temp_c,gyro_x_rad_s\n";
  for (int i = 0; i < 200; ++i) {
    if (i == 50)
      content += "50,20,x1\n";  // line 52: bad number at column 7
    else if (i == 120)
      content += "120,20\n";  // line 122: too few fields, column 7
    else
      content += std::to_string(i) + ",20," + std::to_string(0.001 * i) + "\n";
  }
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  const ChamberLog log = ReadLog(Write("s.csv", content), o);
  const ReadReport& r = log.report;
  EXPECT_EQ(log.rows(), 198u);
  EXPECT_EQ(r.data_lines, 200u);
  EXPECT_EQ(r.lines_skipped, 2u);
  ASSERT_EQ(r.skipped.size(), 2u);
  EXPECT_EQ(r.skipped[0].line, 52u);
  EXPECT_EQ(r.skipped[0].column, 7u);
  EXPECT_EQ(r.skipped[0].reason, "field 3 (gyro_x_rad_s): 'x1' is not a number");
  EXPECT_EQ(r.skipped[1].line, 122u);
  EXPECT_EQ(r.skipped[1].column, 7u);
  EXPECT_EQ(r.skipped[1].reason, "expected 3 fields, found 2");
  // A skipped line leaves a hole of 2 s at a 1 s period: below 5 x median, so not a gap.
  EXPECT_TRUE(r.gaps.empty());
  EXPECT_EQ(log.time()[50], 51.0);
  // The brief report names the count and the first one.
  EXPECT_NE(BriefReport(r).find("198 rows, 2 skipped lines (first at 52:7: field 3"),
            std::string::npos)
      << BriefReport(r);
  // The same file under the error policy stops at the first broken line.
  ExpectError(content, ReadOptions{}, 52, 7, "'x1' is not a number");
}

TEST_F(ReaderTest, SkipPolicyCapIsAnErrorNamingTheCount) {
  std::string content = kHeader;
  for (int i = 0; i < 100; ++i)
    content += std::to_string(i) + (i % 40 == 7 ? ",20,nan\n" : ",20,0\n");
  // Bad lines: i = 7, 47, 87 -> 3 of 100 data lines (lines 9, 49, 89).
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  o.max_bad_fraction = 0.02;
  ExpectError(content, o, 9, 6,
              "3 of 100 data lines are bad (3.00 %), more than the allowed 2 % "
              "(--max-bad-fraction 0.02); the first: field 3 (gyro_x_rad_s): 'nan'");
  o.max_bad_fraction = 0.03;  // exactly at the cap: allowed
  EXPECT_EQ(ReadLog(Write("ok.csv", content), o).report.lines_skipped, 3u);
  // All lines bad with a cap of 1: no rows at all is still an error.
  o.max_bad_fraction = 1.0;
  ExpectError(kHeader + "0,20,a\n1,20,b\n", o, 1, 1, "no data rows: all 2 data lines were bad");
}

TEST_F(ReaderTest, CutOffLastLineIsSkippedUnderSkipPolicy) {
  ReadOptions o;
  o.on_bad_line = BadLinePolicy::kSkip;
  o.max_bad_fraction = 0.5;
  const ChamberLog log = ReadLog(Write("c.csv", kHeader + "0,20,0.1\n1,20,0.1\n2,2"), o);
  EXPECT_EQ(log.rows(), 2u);
  ASSERT_EQ(log.report.skipped.size(), 1u);
  EXPECT_EQ(log.report.skipped[0].line, 4u);
  EXPECT_EQ(log.report.skipped[0].column, 4u);
  EXPECT_NE(log.report.skipped[0].reason.find("cut off"), std::string::npos);
}

TEST_F(ReaderTest, GapsAreRecordedNotInterpolated) {
  // 0.1 s period; a 2 s hole between t = 4.9 and t = 6.9 (20 periods); a comment inside the data
  // shifts the line numbers by one.
  std::string content = kHeader;
  std::vector<double> times;
  for (int i = 0; i < 50; ++i) times.push_back(0.1 * i);
  for (int i = 0; i < 30; ++i) times.push_back(6.9 + 0.1 * i);
  for (std::size_t i = 0; i < times.size(); ++i) {
    if (i == 10) content += "# door opened\n";
    std::ostringstream s;
    s.precision(17);
    s << times[i] << ",25,0\n";
    content += s.str();
  }
  const ChamberLog log = ReadLog(Write("g.csv", content), ReadOptions{});
  EXPECT_EQ(log.rows(), 80u);
  EXPECT_NEAR(log.report.median_dt_s, 0.1, 1e-12);
  ASSERT_EQ(log.report.gaps.size(), 1u);
  const TimeGap& g = log.report.gaps[0];
  EXPECT_EQ(g.row, 50u);
  EXPECT_EQ(g.line, 53u);  // header line 1, rows 0..9 on lines 2..11, comment 12, row 50 on 53
  EXPECT_DOUBLE_EQ(g.start_s, times[49]);
  EXPECT_DOUBLE_EQ(g.end_s, 6.9);
  EXPECT_EQ(log.time()[50], 6.9);  // nothing inserted
  // A larger factor than 20 periods hides it.
  ReadOptions o;
  o.gap_factor = 25;
  EXPECT_TRUE(ReadLog(Write("g2.csv", content), o).report.gaps.empty());
  EXPECT_NE(BriefReport(log.report).find("1 gap in time (largest 2 s)"), std::string::npos)
      << BriefReport(log.report);
}

}  // namespace
}  // namespace thermocal::chamber
