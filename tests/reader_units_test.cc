// The chamber-log reader's column maps and units: every unit conversion, navigation-grade units,
// time units, ISO 8601 and time-of-day clocks, maps combined with the header's canonical names,
// map-file errors and maps checked against the file, files without a header.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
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
// Column maps and units

TEST_F(ReaderTest, ColumnMapEveryUnitConversion) {
  const std::string map_json = R"({
    "format": "thermocal.column-map", "version": 1,
    "columns": {
      "time_s": {"name": "t", "unit": "ms"},
      "chamber_temp_c": {"name": "air", "unit": "F"},
      "case_temp_c": {"name": "case", "unit": "K"},
      "sensor_temp_c": {"name": "raw_t", "unit": "counts", "scale": 0.0625, "offset": -40},
      "gyro_x_rad_s": {"name": "gx", "unit": "deg/s"},
      "gyro_y_rad_s": {"name": "gy", "unit": "rad/s"},
      "accel_z_m_s2": {"name": "az", "unit": "g"},
      "accel_y_m_s2": {"name": "ay", "unit": "m/s2"}
    }})";
  const ColumnMap map = LoadColumnMap(Write("m.json", map_json));
  ReadOptions o;
  o.column_map = map;
  const std::string content =
      "t,air,case,raw_t,gx,gy,az,ay,extra\n"
      "0,32,273.15,640,180,0.5,1,9.8,x\n"
      "1500,-40,233.15,1000,-90,0.25,-0.5,1.5,y\n";
  const ChamberLog log = ReadLog(Write("m.csv", content), o);
  ASSERT_EQ(log.rows(), 2u);
  EXPECT_NEAR(log.time()[1], 1.5, kTight);
  EXPECT_NEAR(log[Column::kChamberTemp][0], 0.0, kTight);
  EXPECT_NEAR(log[Column::kChamberTemp][1], -40.0, kTight);  // -40 F = -40 C
  EXPECT_NEAR(log[Column::kCaseTemp][0], 0.0, kTight);
  EXPECT_NEAR(log[Column::kCaseTemp][1], -40.0, kTight);
  EXPECT_NEAR(log[Column::kSensorTemp][0], 0.0, kTight);   // 640 * 0.0625 - 40
  EXPECT_NEAR(log[Column::kSensorTemp][1], 22.5, kTight);  // 1000 * 0.0625 - 40
  EXPECT_NEAR(log[Column::kGyroX][0], std::numbers::pi, kTight);
  EXPECT_NEAR(log[Column::kGyroX][1], -std::numbers::pi / 2, kTight);
  EXPECT_EQ(log[Column::kGyroY], (std::vector<double>{0.5, 0.25}));
  EXPECT_NEAR(log[Column::kAccelZ][0], 9.80665, kTight);
  EXPECT_NEAR(log[Column::kAccelZ][1], -0.5 * 9.80665, kTight);
  EXPECT_EQ(log[Column::kAccelY], (std::vector<double>{9.8, 1.5}));
  EXPECT_EQ(log.report.unknown_columns, (std::vector<std::string>{"extra"}));
  // Round trip of the map through JSON.
  const ColumnMap back = ParseColumnMap(ToJson(map), "roundtrip");
  for (int i = 0; i < kNumColumns; ++i) {
    ASSERT_EQ(back.columns[i].has_value(), map.columns[i].has_value());
    if (!map.columns[i]) continue;
    EXPECT_EQ(back.columns[i]->name, map.columns[i]->name);
    EXPECT_EQ(back.columns[i]->unit, map.columns[i]->unit);
    EXPECT_EQ(back.columns[i]->scale, map.columns[i]->scale);
    EXPECT_EQ(back.columns[i]->offset, map.columns[i]->offset);
  }
}

// The units of navigation-grade test logs: elapsed time in minutes or hours, gyro bias in
// deg/h, accelerometer bias in mg or ug.
TEST_F(ReaderTest, NavigationGradeUnits) {
  for (const auto& [unit, factor] :
       std::vector<std::pair<std::string, double>>{{"min", 60.0}, {"h", 3600.0}, {"hr", 3600.0}}) {
    ColumnMap map;
    ApplyColumnOverride(&map, "time_s=0:" + unit);
    ApplyColumnOverride(&map, "sensor_temp_c=1");
    ApplyColumnOverride(&map, "gyro_x_rad_s=2:deg/h");
    ApplyColumnOverride(&map, "gyro_y_rad_s=3:dph");
    ApplyColumnOverride(&map, "accel_x_m_s2=4:mg");
    ApplyColumnOverride(&map, "accel_y_m_s2=5:ug");
    ReadOptions o;
    o.column_map = map;
    o.has_header = false;
    const ChamberLog log = ReadLog(Write("n.csv", "0,20,0,0,0,0\n1.5,20,3600,-36,2,-500\n"), o);
    ASSERT_EQ(log.rows(), 2u);
    EXPECT_NEAR(log.time()[1], 1.5 * factor, kTight * factor) << unit;
    EXPECT_NEAR(log[Column::kGyroX][1], std::numbers::pi / 180.0, kTight);  // 3600 deg/h = 1 deg/s
    EXPECT_NEAR(log[Column::kGyroY][1], -0.01 * std::numbers::pi / 180.0, kTight);
    EXPECT_NEAR(log[Column::kAccelX][1], 2e-3 * 9.80665, kTight);
    EXPECT_NEAR(log[Column::kAccelY][1], -500e-6 * 9.80665, kTight);
  }
  // deg/h is a gyro unit only.
  ColumnMap bad;
  EXPECT_THROW(ApplyColumnOverride(&bad, "accel_x_m_s2=0:deg/h"), std::exception);
}

TEST_F(ReaderTest, TimeUnitsMicroAndNanoSecondsAndOption) {
  for (const auto& [unit, factor] :
       std::vector<std::pair<std::string, double>>{{"us", 1e-6}, {"ns", 1e-9}, {"s", 1.0}}) {
    ColumnMap map;
    ApplyColumnOverride(&map, "time_s=0:" + unit);
    ApplyColumnOverride(&map, "sensor_temp_c=1");
    ApplyColumnOverride(&map, "gyro_z_rad_s=2");
    ReadOptions o;
    o.column_map = map;
    o.has_header = false;
    const ChamberLog log = ReadLog(Write("t.csv", "1000000,20,0\n3000000,20,0\n"), o);
    EXPECT_NEAR(log.time()[1], 3e6 * factor, kTight * 3e6 * factor) << unit;
  }
  // --time-unit on a canonical file.
  ReadOptions o;
  o.time_unit = Unit::kMilliseconds;
  const ChamberLog log = ReadLog(Write("c.csv", kHeader + "0,20,0\n250,20,0\n"), o);
  EXPECT_NEAR(log.time()[1], 0.25, kTight);
}

// Clock-time columns. Expected values worked out by hand: 2026-12-16 is day 20 803 since
// 1970-01-01 (56 years with 14 leap days to 2026-01-01 = 20 454 days, + 349 days into 2026),
// i.e. 1 797 379 200 s at midnight UTC.
TEST_F(ReaderTest, Iso8601TimestampsToUnixSeconds) {
  constexpr double kMidnight = 1797379200.0;
  ColumnMap map;
  ApplyColumnOverride(&map, "time_s=stamp:iso8601");
  ApplyColumnOverride(&map, "sensor_temp_c=temp");
  ApplyColumnOverride(&map, "gyro_x_rad_s=gx");
  ReadOptions o;
  o.column_map = map;
  const ChamberLog log = ReadLog(Write("iso.csv",
                                       "stamp,temp,gx\n"
                                       "2026-12-16T04:31:47Z,20,0.1\n"
                                       "2026-12-16 04:31:47.25,20,0.1\n"
                                       "2026-12-16T05:31:48.5+01:00,20,0.1\n"
                                       "2026-12-16T04:31:49-0000,20,0.1\n"
                                       "2026-12-16T04:32,20,0.1\n"
                                       "2026-12-17,20,0.1\n"),
                                 o);
  ASSERT_EQ(log.rows(), 6u);
  const double t0 = kMidnight + 4 * 3600 + 31 * 60 + 47;
  const double expect[] = {
      t0, t0 + 0.25, t0 + 1.5, t0 + 2, kMidnight + 4 * 3600 + 32 * 60, kMidnight + 86400};
  for (std::size_t i = 0; i < 6; ++i) EXPECT_NEAR(log.time()[i], expect[i], 1e-6) << i;
  EXPECT_EQ(log.report.lines_skipped, 0u);
  // Leap years: 2024-02-29 exists, 2025-02-29 does not.
  ExpectError("stamp,temp,gx\n2024-02-29T00:00:00Z,20,0.1\n2025-02-29T00:00:00Z,20,0.1\n", o, 3, 1,
              "field 1 (time_s): '2025-02-29T00:00:00Z' is not an ISO 8601 date-time "
              "(2025-02-29 is not a date)");
  ExpectError("stamp,temp,gx\n2026-12-16T25:00:00Z,20,0.1\n", o, 2, 1, "is not a time of day");
  ExpectError("stamp,temp,gx\n2026-12-16T04:00:00Q,20,0.1\n", o, 2, 1,
              "unexpected characters after the date-time");
  ExpectError("stamp,temp,gx\n1797379200,20,0.1\n", o, 2, 1, "expected YYYY-MM-DD");
  // --time-unit on a canonical file, and the fast path (every line well formed) = general path.
  ReadOptions c;
  c.time_unit = Unit::kIso8601;
  const ChamberLog fast = ReadLog(
      Write("c.csv", kHeader + "2026-12-16T00:00:00.125Z,20,0\n2026-12-16T00:00:01Z,20,0\n"), c);
  EXPECT_NEAR(fast.time()[0], kMidnight + 0.125, 1e-6);
  EXPECT_NEAR(fast.time()[1], kMidnight + 1.0, 1e-6);
}

TEST_F(ReaderTest, TimeOfDayCountsMidnights) {
  ReadOptions o;
  o.time_unit = Unit::kTimeOfDay;
  const ChamberLog log = ReadLog(
      Write("tod.csv", kHeader + "23:59:58.5,20,0\n23:59:59.75,20,0\n00:00:01,20,0\n12:00:00,20,0\n"
                                 "23:59:59,20,0\n00:00:00.5,20,0\n"),
      o);
  ASSERT_EQ(log.rows(), 6u);
  const double base = 86399.0;  // 23:59:59
  const double expect[] = {base - 0.5,        base + 0.75,    86401.0,
                           86400.0 + 43200.0, 86400.0 + base, 2 * 86400.0 + 0.5};
  for (std::size_t i = 0; i < 6; ++i) EXPECT_NEAR(log.time()[i], expect[i], 1e-9) << i;
  // A step back of less than 12 h is time going backwards, not a new day.
  ExpectError(kHeader + "10:00:00,20,0\n09:00:00,20,0\n", o, 3, 1, "time goes backwards");
  ExpectError(kHeader + "10:00,20,0\n", o, 2, 1,
              "field 1 (time_s): '10:00' is not a time of day hh:mm:ss (expected hh:mm:ss)");
}

TEST_F(ReaderTest, ColumnMapOverridesAndHeaderCanonicalNamesCombine) {
  // The map renames one column; the canonical names in the header are used as well.
  ColumnMap map;
  ApplyColumnOverride(&map, "sensor_temp_c=Temp [F]:F");
  ReadOptions o;
  o.column_map = map;
  const ChamberLog log =
      ReadLog(Write("o.csv", "time_s,Temp [F],gyro_x_rad_s\n0,212,0.1\n1,50,0.1\n"), o);
  EXPECT_NEAR(log[Column::kSensorTemp][0], 100.0, kTight);
  EXPECT_NEAR(log[Column::kSensorTemp][1], 10.0, kTight);
  EXPECT_EQ(log[Column::kGyroX], (std::vector<double>{0.1, 0.1}));
  EXPECT_TRUE(log.report.unknown_columns.empty());

  ColumnMap m2;
  ApplyColumnOverride(&m2, "case_temp_c=3:counts:0.5:-10");
  EXPECT_EQ(m2.columns[static_cast<int>(Column::kCaseTemp)]->index, 3u);
  EXPECT_EQ(m2.columns[static_cast<int>(Column::kCaseTemp)]->scale, 0.5);
  EXPECT_EQ(m2.columns[static_cast<int>(Column::kCaseTemp)]->offset, -10.0);
  for (const char* bad :
       {"gyro_x_rad_s", "gyro_q=1", "gyro_x_rad_s=1:g", "sensor_temp_c=1:counts",
        "gyro_x_rad_s=1:deg/s:1:2", "case_temp_c=1:counts:x:0", "sensor_temp_c=3"}) {
    EXPECT_THROW(ApplyColumnOverride(&m2, bad), InputError) << bad;  // last: same source as case
  }
}

TEST_F(ReaderTest, ColumnMapFileErrors) {
  auto expect_map_error = [&](const std::string& json, const std::string& what) {
    const std::string p = Write("bad.json", json);
    try {
      LoadColumnMap(p);
      ADD_FAILURE() << "no error for " << json;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(p + ":", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect_map_error(
      R"({"columns": {"gyro_x_rad_s": 1, "sensor_temp_c": 0}, "colums": 1})",
      "bad.json:1:64: /colums: unknown key \"colums\" (expected format, version, comment");
  expect_map_error(R"({"columns": {"gyro_x_deg_s": 1}})",
                   "bad.json:1:30: /columns/gyro_x_deg_s: 'gyro_x_deg_s' is not a canonical");
  expect_map_error(R"({"columns": {"gyro_x_rad_s": {"index": 1, "unit": "g"}}})",
                   "bad.json:1:51: /columns/gyro_x_rad_s/unit: 'g' is not a unit for gyro_x_rad_s "
                   "(use rad/s, deg/s, deg/h)");
  expect_map_error(R"({"columns": {"case_temp_c": {"index": 1, "unit": "counts"}}})",
                   "bad.json:1:29: /columns/case_temp_c: unit 'counts' needs a \"scale\"");
  expect_map_error(R"({"columns": {"case_temp_c": {"index": 1, "name": "x"}}})", "not both");
  expect_map_error(R"({"columns": {"case_temp_c": {"index": -1}}})",
                   "bad.json:1:39: /columns/case_temp_c/index: expected a 0-based index (an "
                   "integer >= 0), got -1");
  expect_map_error(R"({"columns": {"case_temp_c": 1, "gyro_x_rad_s": 1}})",
                   "case_temp_c and gyro_x_rad_s are both mapped to index 1");
  expect_map_error(R"({"format": "other", "columns": {"case_temp_c": 1}})",
                   "bad.json:1:12: /format: expected \"thermocal.column-map\", got \"other\"");
  expect_map_error(R"({"columns": {}})", "names no column");
  expect_map_error(R"({"rate_hz": 0, "columns": {"case_temp_c": 1}})",
                   "bad.json:1:13: /rate_hz: must be > 0, got 0");
  expect_map_error(R"({"rate_hz": 5, "columns": {"time_s": 0, "case_temp_c": 1}})",
                   "rate_hz and a time_s column");
  // Invalid JSON: position as line:column.
  const std::string p = Write("broken.json", "{\n  \"columns\": {\n    \"case_temp_c\": 1,,\n}");
  try {
    LoadColumnMap(p);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 3u) << e.what();
    EXPECT_EQ(e.column(), 22u) << e.what();
    EXPECT_NE(std::string(e.what()).find("not valid JSON (a column map): parse error"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(LoadColumnMap((dir_ / "missing.json").string()), InputError);
}

TEST_F(ReaderTest, ColumnMapAgainstTheFile) {
  ColumnMap by_name;
  ApplyColumnOverride(&by_name, "sensor_temp_c=temp");
  ApplyColumnOverride(&by_name, "gyro_x_rad_s=gx");
  ReadOptions o;
  o.column_map = by_name;
  ExpectError("time_s,tmp,gx\n0,20,0\n", o, 1, 1,
              "column map: sensor_temp_c is column 'temp' but the header has no such column (it "
              "has 'time_s', 'tmp', 'gx')");
  o.has_header = false;
  ExpectError("0,20,0\n", o, 1, 1, "given by header name 'temp' but the file has no header");
  ColumnMap by_index;
  ApplyColumnOverride(&by_index, "sensor_temp_c=0");
  ApplyColumnOverride(&by_index, "gyro_x_rad_s=5");
  o.column_map = by_index;
  o.rate_hz = 1;
  ExpectError("# banner-less\n20,0\n20,0\n", o, 2, 1,
              "gyro_x_rad_s is index 5 but the file has 2 fields");
  // No header and no map: nothing says what the fields are.
  ReadOptions bare;
  bare.has_header = false;
  ExpectError("0,20,0\n", bare, 1, 1, "no header and no column map");
}

TEST_F(ReaderTest, NoHeaderWithRateAndSkipLines) {
  ColumnMap map;
  ApplyColumnOverride(&map, "case_temp_c=1");
  ApplyColumnOverride(&map, "accel_z_m_s2=0:g");
  map.rate_hz = 4.0;
  map.skip_lines = 2;
  map.has_header = false;
  map.delimiter = Delimiter::kComma;
  ReadOptions o;
  o.column_map = map;
  const std::string content = "BANNER 1, with comma\n=== banner 2 ===\n1, 30\n1.5, 30.5\n2, 31\n";
  const ChamberLog log = ReadLog(Write("n.csv", content), o);
  ASSERT_EQ(log.rows(), 3u);
  EXPECT_TRUE(log.report.time_synthesised);
  EXPECT_EQ(log.report.leading_lines_dropped, 2u);
  EXPECT_EQ(log.time(), (std::vector<double>{0.0, 0.25, 0.5}));
  EXPECT_EQ(log[Column::kCaseTemp], (std::vector<double>{30, 30.5, 31}));
  EXPECT_NEAR(log[Column::kAccelZ][1], 1.5 * 9.80665, kTight);
  EXPECT_DOUBLE_EQ(log.report.median_dt_s, 0.25);
  // An explicit option beats the map: skip only one line, so the second banner is data (and bad).
  o.skip_lines = 1;
  ExpectError(content, o, 2, 17, "expected 2 fields, found 1");
  // And the rate from the options beats the map's.
  o.skip_lines.reset();
  o.rate_hz = 2.0;
  EXPECT_EQ(ReadLog(Write("n2.csv", content), o).time()[2], 1.0);
}

}  // namespace
}  // namespace thermocal::chamber
