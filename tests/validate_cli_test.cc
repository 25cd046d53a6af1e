// `thermocal validate` through the binary (THERMOCAL_BINARY): exit codes (0 no spec / pass, 1 a
// limit exceeded, 2 bad input with no report directory left behind), report.json fields, one
// <svg per expected plot in report.html, several logs (repeatability), replacing a report.
//
// Data: tests/validate_test_data.h (simulated runs and the true model as model.json).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "cli_test_util.h"
#include "validate_test_data.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class ValidateCli : public ValidateSuite<2> {
 protected:
  static std::string Base() {
    return P("model.json").string() + " " + P("run0.csv").string() + " --report ";
  }
  static void WriteSpec(const std::string& name, const std::string& text) {
    std::ofstream(P(name)) << text;
  }
};

TEST_F(ValidateCli, NoSpecExitsZeroWithAFullReport) {
  std::string out;
  const fs::path rep = P("rep-nospec");
  ASSERT_EQ(RunValidate(Base() + rep.string(), &out), 0) << out;
  EXPECT_NE(out.find("overall verdict: no spec"), std::string::npos) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  EXPECT_EQ(j["format"], "thermocal.report");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["overall"]["verdict"], "no spec");
  for (const char* ch : {"gyro_x_rad_s", "accel_z_m_s2"}) {
    SCOPED_TRACE(ch);
    const json& c = j["channels"][ch];
    for (const char* key : {"hysteresis_max", "hysteresis_rms", "residual_rms", "residual_peak",
                            "sigma_before", "sigma_after"})
      EXPECT_TRUE(c[key].is_number()) << key;
    EXPECT_EQ(c["verdict"], "no spec");
    EXPECT_TRUE(c["noise_floor"].is_object());
    EXPECT_TRUE(c["noise_floor"]["hysteresis_max"].is_number());
    EXPECT_TRUE(c["noise_floor"]["residual_rms"].is_number());
    EXPECT_TRUE(c["raw"]["hysteresis_max"].is_number());
    EXPECT_TRUE(c["raw"]["residual_rms"].is_number());
    EXPECT_TRUE(c["improvement"]["hysteresis_max"].is_number());
    ASSERT_TRUE(c["bins"].is_array());
    EXPECT_GE(c["bins"].size(), 35u);
    // Raw hysteresis: 2 d r on the linear parts of the ramps (noise on a bin mean ~1e-5 against
    // 1e-3; the largest bin is on a linear part), within 10 %.
    const double raw_h = c["raw"]["hysteresis_max"];
    EXPECT_NEAR(raw_h, 2 * kD * kRate, 0.1 * 2 * kD * kRate);
    // Compensated with the true model: hysteresis far below the raw one. (The smoothed dT/dt
    // lags the true one slightly on the rounded corners, so the floor ratio is not asserted
    // here; tests/hysteresis_test.cc checks the floors on the exact residual.)
    EXPECT_GT(c["improvement"]["hysteresis_max"].get<double>(), 10.0);
    EXPECT_LT(c["sigma_after"].get<double>(), c["sigma_before"].get<double>());
  }
  // Provenance.
  EXPECT_EQ(j["provenance"]["model"]["sha256"].get<std::string>().size(), 64u);
  ASSERT_EQ(j["provenance"]["logs"].size(), 1u);
  EXPECT_EQ(j["provenance"]["logs"][0]["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(j["provenance"]["logs"][0]["lines_skipped"], 0);
  EXPECT_TRUE(j["provenance"]["spec"].is_null());
  // HTML: per channel offset/temperature, hysteresis per bin, residual/time, Allan deviation,
  // model band = 5.
  const std::string html = Slurp(rep / "report.html");
  EXPECT_EQ(Count(html, "<svg"), 10u);
  EXPECT_EQ(Count(html, "<?xml"), 0u);
  EXPECT_NE(html.find("id=\"summary\""), std::string::npos);
  // No temporary directories left beside the report.
  for (const auto& e : fs::directory_iterator(*dir_))
    EXPECT_EQ(e.path().filename().string().find(".rep-nospec."), std::string::npos) << e.path();
}

TEST_F(ValidateCli, PassingSpecExitsZero) {
  WriteSpec("pass.json", R"({"format": "thermocal.spec", "version": 1,
    "defaults": {"gyro": {"hysteresis_max": 1e-3, "improvement.hysteresis_max": {"min": 5}},
                 "accel": {"residual_rms": 1e-3}},
    "channels": {"gyro_x_rad_s": {"sigma_after": 1e-3}}})");
  std::string out;
  const fs::path rep = P("rep-pass");
  ASSERT_EQ(RunValidate(Base() + rep.string() + " --spec " + P("pass.json").string(), &out), 0)
      << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  EXPECT_EQ(j["overall"]["verdict"], "pass");
  EXPECT_EQ(j["channels"]["gyro_x_rad_s"]["verdict"], "pass");
  EXPECT_EQ(j["channels"]["gyro_x_rad_s"]["checks"].size(), 3u);
  EXPECT_EQ(j["channels"]["accel_z_m_s2"]["checks"].size(), 1u);
  EXPECT_EQ(j["provenance"]["spec"]["sha256"].get<std::string>().size(), 64u);
}

TEST_F(ValidateCli, ExceededLimitExitsOneAndStillWritesTheReport) {
  WriteSpec("fail.json", R"({"format": "thermocal.spec", "version": 1,
    "channels": {"accel_z_m_s2": {"hysteresis_max": 1e-9}}})");
  std::string out;
  const fs::path rep = P("rep-fail");
  ASSERT_EQ(RunValidate(Base() + rep.string() + " --spec " + P("fail.json").string(), &out), 1)
      << out;
  EXPECT_NE(out.find("FAIL hysteresis_max"), std::string::npos) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  EXPECT_EQ(j["overall"]["verdict"], "fail");
  EXPECT_EQ(j["channels"]["accel_z_m_s2"]["verdict"], "fail");
  EXPECT_EQ(j["channels"]["gyro_x_rad_s"]["verdict"], "no spec");
  EXPECT_FALSE(j["channels"]["accel_z_m_s2"]["checks"][0]["passed"].get<bool>());
  EXPECT_TRUE(fs::exists(rep / "report.html"));
}

TEST_F(ValidateCli, BadInputExitsTwoAndLeavesNoReport) {
  WriteSpec("bad.json", R"({"format": "thermocal.spec", "version": 1,
    "defaults": {"gyro": {"hysteresis_peak": 1}}})");
  struct Case {
    std::string args, message;
  };
  const fs::path rep = P("rep-bad");
  const std::vector<Case> cases = {
      {P("model.json").string() + " " + P("missing.csv").string() + " --report " + rep.string(),
       "missing.csv"},
      {P("model.json").string() + " " + P("run0.csv").string() + " --report " + rep.string() +
           " --spec " + P("bad.json").string(),
       "/defaults/gyro/hysteresis_peak: unknown metric"},
      {P("run0.csv").string() + " " + P("run0.csv").string() + " --report " + rep.string(),
       "run0.csv"},
      {Base() + rep.string() + " --bin-c -1", "bin-c"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    std::string out;
    EXPECT_EQ(RunValidate(c.args, &out), 2) << out;
    EXPECT_NE(out.find(c.message), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(rep));
    for (const auto& e : fs::directory_iterator(*dir_))
      EXPECT_EQ(e.path().filename().string().find(".rep-bad."), std::string::npos) << e.path();
  }
  // gnuplot failing is an error too (exit 2, nothing written).
  std::string out;
  const std::string cmd = "THERMOCAL_GNUPLOT=/bin/false " + std::string(THERMOCAL_BINARY) +
                          " -q validate " + Base() + rep.string() + " > /dev/null 2>&1";
  EXPECT_EQ(testing::ShellExitCode(cmd), 2);
  EXPECT_FALSE(fs::exists(rep));
}

TEST_F(ValidateCli, ReplacesAPreviousReportButNotOtherDirectories) {
  const fs::path rep = P("rep-again");
  std::string out;
  ASSERT_EQ(RunValidate(Base() + rep.string() + " --no-html", &out), 0) << out;
  EXPECT_FALSE(fs::exists(rep / "report.html"));
  ASSERT_EQ(RunValidate(Base() + rep.string(), &out), 0) << out;
  EXPECT_TRUE(fs::exists(rep / "report.html"));
  const fs::path other = P("not-a-report");
  fs::create_directories(other);
  std::ofstream(other / "precious.txt") << "keep me";
  EXPECT_EQ(RunValidate(Base() + other.string(), &out), 2) << out;
  EXPECT_NE(out.find("not a thermocal report directory"), std::string::npos) << out;
  EXPECT_EQ(Slurp(other / "precious.txt"), "keep me");
}

TEST_F(ValidateCli, SeveralLogsGiveRepeatability) {
  const fs::path rep = P("rep-two");
  std::string out;
  const std::string args = P("model.json").string() + " " + P("run0.csv").string() + " " +
                           P("run1.csv").string() + " --report " + rep.string();
  ASSERT_EQ(RunValidate(args, &out), 0) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  const json& r = j["channels"]["gyro_x_rad_s"]["repeatability"];
  ASSERT_TRUE(r.is_object());
  EXPECT_EQ(r["runs"], 2);
  // The second run has a turn-on offset 1e-3 higher: per-bin range 1e-3 (noise on a bin mean
  // ~2e-4/sqrt(200) = 1.4e-5, and both runs share the smoothing error of the model inputs).
  EXPECT_NEAR(r["spread_max"].get<double>(), 1e-3, 1e-4);
  EXPECT_NEAR(r["offset_spread"].get<double>(), 1e-3 / std::sqrt(2.0), 5e-5);
  EXPECT_EQ(j["channels"]["gyro_x_rad_s"]["logs"].size(), 2u);
  EXPECT_TRUE(j["repeatability"]["channels"]["gyro_x_rad_s"].is_object());
  // Per channel: 2 offset plots + 2 residual plots + hysteresis + Allan deviation (both logs in
  // one) + model + repeatability = 8.
  EXPECT_EQ(Count(Slurp(rep / "report.html"), "<svg"), 16u);
}

}  // namespace
}  // namespace thermocal
