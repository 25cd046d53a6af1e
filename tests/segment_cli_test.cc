// `thermocal segment` end to end: a small canonical CSV written here (a known piecewise-linear
// temperature with a little noise), run through the binary; the JSON segments must match the
// profile, --out must write the same document atomically, and bad input must give exit code 2
// and leave no file behind.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct CliResult {
  int code = -1;
  std::string out, err;
};

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class SegmentCli : public testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("thermocal_segment_cli_" + std::to_string(::getpid()) + "_" +
                                     testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CliResult Thermocal(const std::string& args) const {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string cmd = std::string("\"") + THERMOCAL_BINARY + "\" " + args + " >\"" +
                            out.string() + "\" 2>\"" + err.string() + "\"";
    const int status = std::system(cmd.c_str());
    CliResult r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = Slurp(out);
    r.err = Slurp(err);
    return r;
  }

  // 20 min soak at 20 degC, +1 degC/min for 30 min to 50, 20 min soak, -2 degC/min for 20 min
  // to 10, 20 min soak; 1 Hz, white noise 0.02 degC (seeded).
  fs::path WriteLog() const {
    const fs::path p = dir_ / "run.csv";
    std::ofstream f(p);
    f << "# unit_id: cli-test-7\n";
    f << "time_s,sensor_temp_c,gyro_x_rad_s\n";
    std::mt19937_64 rng(42);
    std::normal_distribution<double> noise(0.0, 0.02);
    f.precision(10);
    for (int i = 0; i <= 6600; ++i) {
      const double t = i;
      double temp = 20;
      if (t > 1200) temp = 20 + std::min(t - 1200, 1800.0) / 60.0;
      if (t > 4200) temp = 50 - 2 * std::min(t - 4200, 1200.0) / 60.0;
      f << t << ',' << temp + noise(rng) << ',' << 0.001 << '\n';
    }
    return p;
  }

  fs::path dir_;
};

TEST_F(SegmentCli, JsonSegmentsMatchTheProfile) {
  const fs::path log = WriteLog();
  const CliResult r = Thermocal("-q segment \"" + log.string() + "\" --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("format"), "thermocal.segments");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("temperature"), "sensor_temp_c");
  EXPECT_EQ(j.at("input").at("metadata").at("unit_id"), "cli-test-7");
  EXPECT_EQ(j.at("input").at("rows"), 6601);
  const auto& segs = j.at("segments");
  ASSERT_EQ(segs.size(), 5u) << r.out;
  const char* kinds[] = {"soak", "heating", "soak", "cooling", "soak"};
  const double starts[] = {0, 1200, 3000, 4200, 5400};
  const double rates[] = {0, 1, 0, -2, 0};
  std::size_t rows = 0;
  for (std::size_t i = 0; i < 5; ++i) {
    const auto& s = segs[i];
    EXPECT_EQ(s.at("kind"), kinds[i]) << i;
    // No lag: the broken-line knot finds a sharp corner to a sample or two; the noise (0.02 degC)
    // moves it by well under a second. 2 s tolerance.
    EXPECT_NEAR(s.at("start_s").get<double>(), starts[i], 2.0) << i;
    // Rates: boundary error 2 s over 1200-1800 s ramps and plateau values within ~0.01 degC.
    EXPECT_NEAR(s.at("mean_rate_c_per_min").get<double>(), rates[i], 0.01) << i;
    EXPECT_EQ(s.at("begin_row").get<std::size_t>(), rows) << i;
    rows += s.at("samples").get<std::size_t>();
  }
  EXPECT_EQ(rows, 6601u);
  const auto& sum = j.at("summary");
  EXPECT_NEAR(sum.at("temp_min_c").get<double>(), 10, 0.2);
  EXPECT_NEAR(sum.at("temp_max_c").get<double>(), 50, 0.2);
  EXPECT_NEAR(sum.at("heating_coverage_c").get<double>(), 30, 0.1);
  EXPECT_NEAR(sum.at("cooling_coverage_c").get<double>(), 40, 0.1);
  EXPECT_EQ(sum.at("gaps"), 0);
  EXPECT_EQ(sum.at("lines_skipped"), 0);
}

TEST_F(SegmentCli, OutWritesTheSameDocumentAndTableGoesToStdout) {
  const fs::path log = WriteLog(), out = dir_ / "segments.json";
  const CliResult r =
      Thermocal("-q segment \"" + log.string() + "\" --out \"" + out.string() + "\"");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_TRUE(fs::exists(out));
  const nlohmann::json j = nlohmann::json::parse(Slurp(out));
  EXPECT_EQ(j.at("format"), "thermocal.segments");
  EXPECT_EQ(j.at("segments").size(), 5u);
  // the table: one line per segment plus the summary
  EXPECT_NE(r.out.find("heating"), std::string::npos);
  EXPECT_NE(r.out.find("cooling"), std::string::npos);
  EXPECT_NE(r.out.find("summary:"), std::string::npos);
  EXPECT_NE(r.out.find("skipped lines:"), std::string::npos);
  // no temporary left beside the output
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  // options change the result: a soak threshold above both ramp rates makes it all one soak
  const CliResult all = Thermocal("-q segment \"" + log.string() +
                                  "\" --json --soak-rate-c-per-min 5 --min-ramp-c 100");
  ASSERT_EQ(all.code, 0) << all.err;
  EXPECT_EQ(nlohmann::json::parse(all.out).at("segments").size(), 1u);
}

TEST_F(SegmentCli, BadInputExitsWithCode2AndWritesNothing) {
  const fs::path out = dir_ / "segments.json";
  CliResult r = Thermocal("-q segment \"" + (dir_ / "missing.csv").string() + "\" --out \"" +
                          out.string() + "\"");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("missing.csv"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  const fs::path log = WriteLog();
  r = Thermocal("-q segment \"" + log.string() + "\" --window-s -5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("window-s"), std::string::npos) << r.err;
  r = Thermocal("-q segment \"" + log.string() + "\" --temperature case --out \"" + out.string() +
                "\"");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("case_temp_c"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
