// `thermocal validate` through the binary (THERMOCAL_BINARY), issue 13 items 4 and 5: the Allan
// deviation of the compensated residual on the soaks in report.json (white noise of known sigma:
// the random walk N = sigma sqrt(tau0) inside its bounds, slope -1/2; a log without soaks: null
// with the reason) and in report.html (its plot and table), and the size of report.html on a
// 24 h run (min/max decimation of what is drawn, plot_decimation.h).
//
// Data: tests/validate_test_data.h (simulated 1 Hz runs of gyro_x and accel_z with white noise
// sigma = 2e-4 per sample, and the true model as model.json).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "validate_test_data.h"

namespace thermocal {
namespace {

using nlohmann::json;

constexpr double kSigma = 2e-4;  // the simulated channels' white noise per sample (Sensor())
constexpr double kTau0 = 1.0;    // 1 Hz

class ValidateAllan : public ValidateSuite<1> {
 protected:
  /// Simulates `profile` (1 Hz, the sensor of validate_test_data.h) into dir/name.
  static void SimulateRun(const std::string& profile, const std::string& name, unsigned seed) {
    chamber::SimulationOptions o;
    o.rate_hz = 1.0;
    o.seed = seed;
    const auto sim = chamber::Simulate(chamber::ParseProfile(profile, name), Sensor(0.0), o);
    chamber::WriteCanonicalCsvFile(P(name).string(), sim.log);
  }

  /// Runs `thermocal validate model.json LOG --report DIR`; returns the exit code.
  static int RunValidate(const fs::path& log, const fs::path& report, std::string* out) {
    return ValidateSuite::RunValidate(
        P("model.json").string() + " " + log.string() + " --report " + report.string(), out);
  }
};

TEST_F(ValidateAllan, WhiteNoiseOnTheSoaksGivesItsRandomWalkAndTheMinusHalfSlope) {
  std::string out;
  const fs::path rep = P("rep-white");
  ASSERT_EQ(RunValidate(P("run0.csv"), rep, &out), 0) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  for (const char* ch : {"gyro_x_rad_s", "accel_z_m_s2"}) {
    SCOPED_TRACE(ch);
    const json& log = j["channels"][ch]["logs"][0];
    const json& in = log["allan_input"];
    // The profile's 30 min soaks (the last, 20 min one, ends the log still settling after the
    // ramp: chamber air tau 600 s), each one contiguous piece at 1 Hz.
    EXPECT_GE(in["soaks"].get<int>(), 3) << in.dump();
    EXPECT_EQ(in["gap_cuts"], 0);
    EXPECT_EQ(in["pieces_short"], 0);
    EXPECT_TRUE(in["reason"].is_null());
    const json& a = log["allan"];
    ASSERT_TRUE(a.is_object()) << in.dump();
    EXPECT_EQ(a["method"], "overlapping");
    EXPECT_DOUBLE_EQ(a["tau0_s"].get<double>(), kTau0);
    EXPECT_EQ(a["segments"], in["soaks"]);
    EXPECT_EQ(a["samples"], in["samples_used"]);
    const std::size_t n = a["tau_s"].size();
    ASSERT_GE(n, 6u);
    for (const char* key : {"adev", "adev_lo", "adev_hi", "clusters", "edf"})
      EXPECT_EQ(a[key].size(), n) << key;
    // White noise of sigma per sample at tau0: sigma(tau) = sigma sqrt(tau0 / tau), so the
    // random walk (the -1/2 line at tau = 1 s) is N = sigma sqrt(tau0). Its 95 % bounds (from
    // about 6000 soak samples: about +-2.2 %, one standard error ~1.1 %) must hold the truth, and
    // 5 % is over 4 standard errors; the residual adds next to nothing on the soaks (the model is
    // the simulator's truth, dT/dt ~ 0 there).
    const double truth = kSigma * std::sqrt(kTau0);
    const json& rw = a["random_walk"];
    ASSERT_TRUE(rw["observed"].get<bool>()) << rw.dump();
    EXPECT_LE(rw["lo"].get<double>(), truth) << rw.dump();
    EXPECT_GE(rw["hi"].get<double>(), truth) << rw.dump();
    EXPECT_NEAR(rw["value"].get<double>(), truth, 0.05 * truth) << rw.dump();
    EXPECT_EQ(a["units"]["random_walk"],
              std::string(ch).starts_with("gyro") ? "rad/s*sqrt(s)" : "m/s^2*sqrt(s)");
    // Slope from tau = 1 s to 32 s: the point at 32 s has edf ~ 1.5 x 6000 / 32 ~ 280, a
    // relative error ~ 1/sqrt(2 x 280) = 4 %, i.e. 0.012 on the slope over ln 32; 0.05 is 4x.
    std::size_t k32 = 0;
    while (k32 + 1 < n && a["tau_s"][k32].get<double>() < 32.0) ++k32;
    ASSERT_DOUBLE_EQ(a["tau_s"][k32].get<double>(), 32.0);
    const double slope = std::log(a["adev"][k32].get<double>() / a["adev"][0].get<double>()) /
                         std::log(a["tau_s"][k32].get<double>() / a["tau_s"][0].get<double>());
    EXPECT_NEAR(slope, -0.5, 0.05);
    EXPECT_NEAR(a["adev"][0].get<double>(), kSigma, 0.05 * kSigma);
    // White noise has no bias instability within the soaks: B not reached, with the reason.
    EXPECT_FALSE(a["bias_instability"]["observed"].get<bool>());
    EXPECT_FALSE(a["bias_instability"]["reason"].get<std::string>().empty());
    EXPECT_TRUE(a["bias_instability"]["value"].is_null());  // NaN -> null
  }
  const std::string html = Slurp(rep / "report.html");
  EXPECT_EQ(Count(html, "Allan deviation of the compensated residual on the soaks</figcaption>"),
            2u);
  EXPECT_EQ(Count(html, "<table class=\"allan\""), 2u);
}

TEST_F(ValidateAllan, ALogWithoutSoaksGetsNullWithTheReason) {
  // Ramps only, turning at once: no stretch below the soak rate lasts min_soak_s (300 s).
  SimulateRun(R"({"format": "thermocal.profile", "version": 1, "name": "ramps", "start_c": 25.0,
                  "steps": [{"ramp": 65, "rate_c_per_min": 1.0}, {"ramp": -15, "rate_c_per_min": 1.0},
                            {"ramp": 25, "rate_c_per_min": 1.0}]})",
              "ramps.csv", 7);
  std::string out;
  const fs::path rep = P("rep-ramps");
  ASSERT_EQ(RunValidate(P("ramps.csv"), rep, &out), 0) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  for (const char* ch : {"gyro_x_rad_s", "accel_z_m_s2"}) {
    SCOPED_TRACE(ch);
    const json& log = j["channels"][ch]["logs"][0];
    ASSERT_TRUE(log.contains("allan"));
    EXPECT_TRUE(log["allan"].is_null()) << log["allan_input"].dump();
    EXPECT_EQ(log["allan_input"]["soaks"], 0) << log["allan_input"].dump();
    EXPECT_NE(log["allan_input"]["reason"].get<std::string>().find("no soak"), std::string::npos);
  }
  const std::string html = Slurp(rep / "report.html");
  EXPECT_EQ(Count(html, "no Allan deviation: no soak segment"), 2u);
  EXPECT_EQ(Count(html, "Allan deviation of the compensated residual on the soaks</figcaption>"),
            0u);
}

TEST_F(ValidateAllan, ReportOfA24HourRunStaysSmall) {
  // 4 cycles -15 .. 65 degC with 1 h soaks and a last soak: 24 h at 1 Hz, 86 401 rows.
  std::string steps;
  for (int c = 0; c < 4; ++c)
    steps += R"({"soak": 60}, {"ramp": 65, "rate_c_per_min": 1.0}, {"soak": 60},
                {"ramp": -15, "rate_c_per_min": 1.0}, {"soak": 60},
                {"ramp": 25, "rate_c_per_min": 1.0}, )";
  SimulateRun(R"({"format": "thermocal.profile", "version": 1, "name": "day", "start_c": 25.0,
                  "steps": [)" +
                  steps + R"({"soak": 80}]})",
              "day.csv", 11);
  std::string out;
  const fs::path rep = P("rep-day");
  ASSERT_EQ(RunValidate(P("day.csv"), rep, &out), 0) << out;
  const json j = json::parse(Slurp(rep / "report.json"));
  EXPECT_EQ(j["provenance"]["logs"][0]["rows"], 86401);  // 0 .. 86 400 s
  // report.json keeps every bin and number; report.html draws at most 2 points per column and
  // branch. With 2 channels it must stay under 2 MB / 3 so that the 6 channels of an IMU stay
  // under 2 MB too (the plots of a channel do not grow with the run's length).
  const auto html_size = fs::file_size(rep / "report.html");
  EXPECT_LT(html_size, 2'000'000u / 3) << html_size << " bytes";
  EXPECT_EQ(Count(Slurp(rep / "report.html"), "<svg"), 10u);  // 2 x (offset, hysteresis,
                                                              // residual, Allan, model)
  // The 24 soaks-worth of white noise: N still within its bounds.
  const json& rw = j["channels"]["gyro_x_rad_s"]["logs"][0]["allan"]["random_walk"];
  EXPECT_LE(rw["lo"].get<double>(), kSigma) << rw.dump();
  EXPECT_GE(rw["hi"].get<double>(), kSigma) << rw.dump();
}

}  // namespace
}  // namespace thermocal
