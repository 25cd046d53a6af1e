// The chamber-log reader on the real BMI270 serial captures (the bundled copies and the shared
// originals), and `thermocal check` on the command line: a broken file, the BMI270 capture as
// JSON and as text.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "reader_test_util.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

using namespace thermocal::testing;  // ReaderTest, kTight, kHeader (reader_test_util.h)

// ---------------------------------------------------------------------------------------------
// The real BMI270 serial captures

struct Bmi270Expect {
  std::string file;
  std::size_t lines, rows, skipped;
  std::vector<std::pair<std::size_t, std::size_t>> where;  // line, column of each skipped line
  double temp_min, temp_max;
};

// Counted by hand (awk -F, '{print NF}' and a look at every line that is not 7 numbers):
//   cold: line 1 banner; line 9 "…,-0.3-0.31,…" (field 6 at character 35); line 3258 "1" without
//         newline (too few fields, column 2).
//   hot:  line 1 banner; line 2 has 6 fields (ends at character 30); line 13 has 8 fields (the
//         8th starts at character 52); line 6537 "4" without newline.
const std::vector<Bmi270Expect> kBmi270 = {
    {"BMI_270_cold_test_.csv", 3258, 3255, 2, {{9, 35}, {3258, 2}}, 12.982422, 13.296875},
    {"BMI_270_hot_test.csv", 6537, 6533, 3, {{2, 31}, {13, 52}, {6537, 2}}, 47.224609, 49.361328},
};

void CheckBmi270(const std::string& dir, const ColumnMap& map) {
  for (const auto& e : kBmi270) {
    SCOPED_TRACE(e.file);
    ReadOptions o;
    o.column_map = map;
    o.on_bad_line = BadLinePolicy::kSkip;
    const ChamberLog log = ReadLog(dir + "/" + e.file, o);
    const ReadReport& r = log.report;
    EXPECT_EQ(r.lines_total, e.lines);
    EXPECT_EQ(r.leading_lines_dropped, 1u);
    EXPECT_EQ(log.rows(), e.rows);
    EXPECT_EQ(r.lines_skipped, e.skipped);
    ASSERT_EQ(r.skipped.size(), e.where.size());
    for (std::size_t i = 0; i < e.where.size(); ++i) {
      EXPECT_EQ(r.skipped[i].line, e.where[i].first);
      EXPECT_EQ(r.skipped[i].column, e.where[i].second);
    }
    EXPECT_NE(r.skipped.back().reason.find("cut off"), std::string::npos);
    EXPECT_TRUE(r.time_synthesised);
    EXPECT_TRUE(r.gaps.empty());
    EXPECT_NEAR(r.median_dt_s, 0.02, 1e-12);  // k/50 differences, rounding ~1e-14
    // Time counts data lines at 50 Hz: the last kept row is the (lines - 2)-th data line minus the
    // cut-off last one.
    EXPECT_NEAR(log.time().back(), static_cast<double>(e.lines - 3) / 50.0, 1e-9);
    const auto [lo, hi] =
        std::minmax_element(log[Column::kSensorTemp].begin(), log[Column::kSensorTemp].end());
    EXPECT_EQ(*lo, e.temp_min);
    EXPECT_EQ(*hi, e.temp_max);
    for (int c = 0; c < kNumSensorChannels; ++c) EXPECT_EQ(log[SensorChannel(c)].size(), e.rows);
    // Units: the first cold row is 13.255859,0.075,0.018,-0.241,-0.12,-1.34,-0.18.
    if (e.file == "BMI_270_cold_test_.csv") {
      EXPECT_EQ(log[Column::kSensorTemp][0], 13.255859);
      EXPECT_NEAR(log[Column::kAccelX][0], 0.075 * 9.80665, kTight);
      EXPECT_NEAR(log[Column::kAccelZ][0], -0.241 * 9.80665, kTight);
      EXPECT_NEAR(log[Column::kGyroY][0], -1.34 * std::numbers::pi / 180.0, kTight);
    }
    // Under the default error policy the first broken line stops the read.
    o.on_bad_line = BadLinePolicy::kError;
    try {
      ReadLog(dir + "/" + e.file, o);
      ADD_FAILURE() << "no error";
    } catch (const InputError& err) {
      EXPECT_EQ(err.line(), e.where[0].first);
      EXPECT_EQ(err.column(), e.where[0].second);
    }
  }
}

TEST(ReaderRealData, Bmi270BundledCopies) {
  const std::string src = THERMOCAL_SOURCE_DIR;
  const ColumnMap map = LoadColumnMap(src + "/data/column-maps/bmi270.json");
  EXPECT_EQ(map.rate_hz, 50.0);
  EXPECT_EQ(map.skip_lines, 1u);
  EXPECT_EQ(map.has_header, false);
  CheckBmi270(src + "/data/real/bmi270", map);
}

TEST(ReaderRealData, Bmi270SharedOriginals) {
  const std::string src = THERMOCAL_SOURCE_DIR;
  const std::string shared = src + "/../shared/real-data/bmi270";
  if (!fs::exists(shared + "/BMI_270_hot_test.csv"))
    GTEST_SKIP() << shared << " is absent (only present in the development environment)";
  const ColumnMap map = LoadColumnMap(src + "/data/column-maps/bmi270.json");
  CheckBmi270(shared, map);
  // The bundled copies are byte-identical.
  for (const auto& e : kBmi270) {
    ReadOptions o;
    o.column_map = map;
    o.on_bad_line = BadLinePolicy::kSkip;
    EXPECT_EQ(ReadLog(shared + "/" + e.file, o).report.sha256,
              ReadLog(src + "/data/real/bmi270/" + e.file, o).report.sha256);
  }
}

// ---------------------------------------------------------------------------------------------
// The command line: thermocal check

std::vector<std::string> Listing(const fs::path& d) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(d)) v.push_back(e.path().filename().string());
  std::sort(v.begin(), v.end());
  return v;
}

TEST_F(ReaderTest, CliCheckBrokenFileExits2WithOneMessageAndWritesNothing) {
  const fs::path work = dir_ / "work";
  fs::create_directories(work);
  const TempDir capture("reader-capture");  // stdout and stderr, outside the listed directory
  const std::string bad = (work / "broken.csv").string();
  {
    std::ofstream f(bad);
    f << kHeader << "0,20,0.1\n1,20,0.1\n2,20,oops\n";
  }
  const auto before = Listing(work);
  const RunResult r = RunThermocal("check '" + bad + "'", capture);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err,
            "thermocal: error: " + bad + ":4:6: field 3 (gyro_x_rad_s): 'oops' is not a number\n");
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(Listing(work), before);
  // A missing file: one message, exit 2.
  const RunResult m = RunThermocal("check '" + (work / "missing.csv").string() + "'", capture);
  EXPECT_EQ(m.exit_code, 2);
  EXPECT_EQ(std::count(m.err.begin(), m.err.end(), '\n'), 1) << m.err;
  EXPECT_NE(m.err.find("missing.csv: cannot open"), std::string::npos) << m.err;
  EXPECT_EQ(Listing(work), before);
}

TEST_F(ReaderTest, CliCheckReadsTheBmi270CaptureAndPrintsJson) {
  const std::string src = THERMOCAL_SOURCE_DIR;
  const RunResult r = RunThermocal("check --json --column-map '" + src +
                                       "/data/column-maps/bmi270.json' --on-bad-line skip '" + src +
                                       "/data/real/bmi270/BMI_270_hot_test.csv'",
                                   tmp_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("format"), "thermocal.check");
  EXPECT_EQ(j.at("version"), 1);
  ASSERT_EQ(j.at("logs").size(), 1u);
  const auto& log = j.at("logs")[0];
  EXPECT_EQ(log.at("rows"), 6533);
  EXPECT_EQ(log.at("read_report").at("lines_skipped"), 3);
  EXPECT_NEAR(log.at("sample_rate_hz").get<double>(), 50.0, 1e-9);  // 1 / median of k/50 steps
  EXPECT_DOUBLE_EQ(log.at("columns").at("sensor_temp_c").at("max").get<double>(), 49.361328);
  // The skipped-line summary goes to stderr, one line.
  EXPECT_NE(r.err.find("6533 rows, 3 skipped lines (first at 2:31"), std::string::npos) << r.err;
  // Text output with overrides on the command line instead of the map file.
  const RunResult t = RunThermocal(
      "check --no-header --skip-lines 1 --rate-hz 50 --on-bad-line skip --map sensor_temp_c=0 "
      "--map gyro_z_rad_s=6:deg/s '" +
          src + "/data/real/bmi270/BMI_270_cold_test_.csv'",
      tmp_);
  ASSERT_EQ(t.exit_code, 0) << t.err;
  // Only the mapped fields are parsed: the garbled gyro_y field of line 9 is not read, so only
  // the cut-off last line is skipped.
  EXPECT_NE(t.out.find("rows:            3256"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("skipped lines:   1\n    3258:2: expected 7 fields"), std::string::npos)
      << t.out;
}

}  // namespace
}  // namespace thermocal::chamber
