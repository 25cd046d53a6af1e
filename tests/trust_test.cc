// The trust of a fitted channel (thermal_models/trust.h): a channel whose offset does not follow
// the temperature is detected at fit time, marked in model.json, shown by validate and failed by
// a spec's "trust": "good". The real case (issue 9, item 8): an LSM6DS3TR-C gyro axis heated
// 28 -> 65 degC, sigma 2.64e-3 rad/s before and 2.75e-3 after, a systematic residual 5x the
// white noise. Simulated here: a telegraph (two-level) offset and a random walk, unrelated to the
// temperature, added to two gyro axes of the bundled sensor's run.
#include "thermal_models/trust.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "fit_pipeline.h"
#include "model_io.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using chamber::Column;
using models::AssessTrust;
using models::Trust;

const std::string kSourceDir = THERMOCAL_SOURCE_DIR;

TEST(Trust, Rules) {
  // The issue's numbers: worse after than before, 5x the white noise left: both rules.
  const double w = 2.75e-3 / std::sqrt(26.0);  // rho = 5 w and sigma_after^2 = rho^2 + w^2
  const auto lsm = AssessTrust(2.64e-3, 2.75e-3, 5 * w, w);
  EXPECT_EQ(lsm.trust, Trust::kPoor);
  ASSERT_EQ(lsm.reasons.size(), 2u);
  EXPECT_NE(lsm.reasons[0].find("does not lower the scatter: sigma 0.00264 before, 0.00275 after"),
            std::string::npos)
      << lsm.reasons[0];
  EXPECT_NE(lsm.reasons[1].find("explains nothing"), std::string::npos) << lsm.reasons[1];
  EXPECT_NE(lsm.reasons[1].find("5.0 times the white noise"), std::string::npos);
  EXPECT_NEAR(lsm.residual_to_noise, 5.0, 1e-12);
  // A good, temperature-flat sensor: nothing to explain, nothing left (after a hair above
  // before, as a fit of noise gives).
  EXPECT_EQ(AssessTrust(1.0e-3, 1.0001e-3, 0.2e-3, 1.0e-3).trust, Trust::kGood);
  // ... with bias instability at the window scale, still below the per-sample noise.
  EXPECT_EQ(AssessTrust(1.02e-3, 1.01e-3, 0.6e-3, 1.0e-3).trust, Trust::kGood);
  // A strong temperature effect and a leftover misfit: explains 98 %: good.
  const auto strong = AssessTrust(10e-3, 1.8e-3, 1.5e-3, 1e-3);
  EXPECT_EQ(strong.trust, Trust::kGood);
  EXPECT_GT(strong.explained, 0.95);
  // A wander the model explains a fifth of (R^2 = 1 - 2.58^2 / (3.09^2 - 1.04^2) = 0.21): poor
  // (rule 2 alone).
  const auto wander = AssessTrust(3.09e-3, 2.77e-3, 2.58e-3, 1.04e-3);
  EXPECT_EQ(wander.trust, Trust::kPoor);
  ASSERT_EQ(wander.reasons.size(), 1u);
  EXPECT_NE(wander.reasons[0].find("explains 21 %"), std::string::npos) << wander.reasons[0];
  // Explained in good part (62 %) but 3.5x the white noise left: poor (rule 3).
  const auto large = AssessTrust(3.28e-3, 2.08e-3, 2.0e-3, 5.7e-4);
  EXPECT_EQ(large.trust, Trust::kPoor);
  ASSERT_EQ(large.reasons.size(), 1u);
  EXPECT_NE(large.reasons[0].find("3.5 times the white noise"), std::string::npos)
      << large.reasons[0];
  EXPECT_NE(large.reasons[0].find("explains 62 %"), std::string::npos) << large.reasons[0];
  // Unknown white noise (no reduction): rules 2 and 3 not assessed; rule 1 still is.
  EXPECT_EQ(AssessTrust(3e-3, 2.9e-3, 2.9e-3, NAN).trust, Trust::kGood);
  EXPECT_EQ(AssessTrust(3e-3, 3.1e-3, 3.1e-3, NAN).trust, Trust::kPoor);
  models::TrustOptions bad;
  bad.min_explained = 0;
  EXPECT_THROW(AssessTrust(1, 1, 1, 1, bad), std::invalid_argument);
  EXPECT_EQ(models::TrustFromString("poor"), Trust::kPoor);
  EXPECT_FALSE(models::TrustFromString("bad"));
}

// The bundled sensor through a short cycle (-10..+60 degC, 1 degC/min), gyro_x with a telegraph
// offset of +-2.5e-3 rad/s (mean dwell 20 min) on 5e-4 of white noise: the issue's numbers.
// (A slow random walk of the same size is NOT detected: the polynomial and drift terms follow it
// within the run, and only another run, in validate, shows that the model does not carry over.)
chamber::SimulationResult WanderingRun(std::uint64_t seed) {
  const chamber::Profile p = chamber::ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 25.0, "steps": [
        {"soak": 20}, {"ramp": -10, "rate_c_per_min": 1.0}, {"soak": 30},
        {"ramp": 60, "rate_c_per_min": 1.0}, {"soak": 30}, {"ramp": 25, "rate_c_per_min": 1.0},
        {"soak": 20}]})",
      "cycle");
  chamber::SensorDescription s =
      chamber::LoadSensor(kSourceDir + "/data/sensors/consumer-mems.json");
  s.channels[0]->noise_sigma = 5e-4;
  chamber::SimulationOptions o;
  o.seed = seed;
  chamber::SimulationResult r = chamber::Simulate(p, s, o);
  std::mt19937_64 rng(seed + 100);
  std::uniform_real_distribution<double> u(0, 1);
  double level = 2.5e-3;
  for (std::size_t k = 0; k < r.log.rows(); ++k) {
    if (u(rng) < 1.0 / 1200) level = -level;
    r.log[Column::kGyroX][k] += level;
  }
  r.log.report.path = "wandering.csv";
  return r;
}

TEST(Trust, FitMarksChannelsThatDoNotFollowTheTemperature) {
  const chamber::SimulationResult r = WanderingRun(1);
  cli::FitPipelineOptions o;
  o.auto_model_window = true;
  const cli::FitPipelineResult f = cli::FitLogs({&r.log}, o, "test");
  for (const cli::ChannelModel& c : f.model.channels) {
    const bool wanders = c.channel == Column::kGyroX;
    EXPECT_EQ(c.trust, wanders ? Trust::kPoor : Trust::kGood)
        << chamber::ColumnName(c.channel) << ": sigma " << c.sigma_before << " -> " << c.sigma_after
        << ", residual " << c.residual_rms << ", noise " << c.noise_sigma;
    EXPECT_EQ(c.trust_reasons.empty(), !wanders);
  }
  // model.json: written and read back.
  const nlohmann::json j = cli::ToJson(f.model);
  EXPECT_EQ(j["channels"]["gyro_x_rad_s"]["trust"], "poor");
  EXPECT_EQ(j["channels"]["gyro_z_rad_s"]["trust"], "good");
  EXPECT_FALSE(j["channels"]["gyro_x_rad_s"]["trust_reasons"].empty());
  const cli::ModelFile back = cli::ModelFileFromJson(j, "model.json");
  for (std::size_t i = 0; i < back.channels.size(); ++i) {
    EXPECT_EQ(back.channels[i].trust, f.model.channels[i].trust);
    EXPECT_EQ(back.channels[i].trust_reasons, f.model.channels[i].trust_reasons);
    EXPECT_EQ(back.channels[i].warnings, f.model.channels[i].warnings);
  }
  // A file written before these fields existed (no trust, trust_reasons, warnings, orientation,
  // rows_other_orientation) still loads; its trust is assessed from the stored metrics, as fit
  // assesses it.
  nlohmann::json old = j;
  old.erase("orientation");
  old["provenance"]["inputs"][0].erase("rows_other_orientation");
  for (auto& [name, c] : old["channels"].items()) {
    c.erase("trust");
    c.erase("trust_reasons");
    c.erase("warnings");
  }
  const cli::ModelFile legacy = cli::ModelFileFromJson(old, "old-model.json");
  EXPECT_FALSE(legacy.orientation);
  EXPECT_EQ(legacy.provenance.inputs[0].rows_other_orientation, 0u);
  for (std::size_t i = 0; i < legacy.channels.size(); ++i) {
    EXPECT_EQ(legacy.channels[i].trust, f.model.channels[i].trust);
    EXPECT_EQ(legacy.channels[i].trust_reasons, f.model.channels[i].trust_reasons);
    EXPECT_TRUE(legacy.channels[i].warnings.empty());
  }
  nlohmann::json wrong = j;
  wrong["channels"]["gyro_x_rad_s"]["trust"] = "excellent";
  try {
    cli::ModelFileFromJson(wrong, "m.json");
    FAIL();
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.json: /channels/gyro_x_rad_s/trust: unknown trust"),
              std::string::npos)
        << e.what();
  }
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int Thermocal(const std::string& args, const fs::path& dir, std::string* err) {
  const std::string cmd = std::string(THERMOCAL_BINARY) + " " + args + " >" +
                          (dir / "out.txt").string() + " 2>" + (dir / "err.txt").string();
  const int rc = testing::ShellExitCode(cmd);
  *err = Slurp(dir / "err.txt") + Slurp(dir / "out.txt");
  return rc;
}

// fit warns on stderr; validate shows the trust in its verdict, report.json and report.html; a
// spec's "trust": "good" fails the poor channels (exit 1) and passes the good ones.
TEST(Trust, ValidateShowsItAndASpecFailsIt) {
  const fs::path dir =
      fs::temp_directory_path() / ("thermocal_trust_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const chamber::SimulationResult r = WanderingRun(2);
  chamber::WriteCanonicalCsvFile((dir / "run.csv").string(), r.log);
  std::string err;
  ASSERT_EQ(
      Thermocal("-q fit " + (dir / "run.csv").string() + " --out " + (dir / "model.json").string(),
                dir, &err),
      0)
      << err;
  EXPECT_NE(err.find("thermocal: warning: gyro_x_rad_s: trust poor: "), std::string::npos) << err;
  EXPECT_EQ(err.find("gyro_y_rad_s: trust poor"), std::string::npos) << err;
  EXPECT_EQ(err.find("accel_x_m_s2: trust poor"), std::string::npos) << err;
  std::ofstream((dir / "spec.json").string())
      << R"({"format": "thermocal.spec", "version": 1, "defaults": {"all": {"trust": "good"}}})";
  ASSERT_EQ(Thermocal("-q validate " + (dir / "model.json").string() + " " +
                          (dir / "run.csv").string() + " --spec " + (dir / "spec.json").string() +
                          " --report " + (dir / "report").string(),
                      dir, &err),
            1)
      << err;
  EXPECT_NE(err.find("trust poor: "), std::string::npos) << err;
  EXPECT_NE(err.find("FAIL trust: the model's trust is poor"), std::string::npos) << err;
  const nlohmann::json rep = nlohmann::json::parse(Slurp(dir / "report" / "report.json"));
  const nlohmann::json& gx = rep["channels"]["gyro_x_rad_s"];
  EXPECT_EQ(gx["trust"], "poor");
  EXPECT_FALSE(gx["trust_reasons"].empty());
  EXPECT_EQ(gx["verdict"], "fail");
  ASSERT_EQ(gx["checks"].size(), 1u);
  EXPECT_EQ(gx["checks"][0]["metric"], "trust");
  EXPECT_FALSE(gx["checks"][0]["passed"].get<bool>());
  EXPECT_EQ(rep["channels"]["gyro_z_rad_s"]["trust"], "good");
  EXPECT_EQ(rep["channels"]["gyro_z_rad_s"]["verdict"], "pass");
  EXPECT_EQ(rep["overall"]["channels_failed"], 1);
  // The bins carry their counts, durations and whether they are counted.
  const nlohmann::json& bin = gx["bins"][0];
  for (const char* key : {"counted", "not_counted_reason", "significance", "significant"})
    EXPECT_TRUE(bin.contains(key)) << key;
  EXPECT_TRUE(bin["heating"].contains("duration_s"));
  EXPECT_TRUE(gx.contains("hysteresis_max_significant"));
  const std::string html = Slurp(dir / "report" / "report.html");
  EXPECT_NE(html.find("trust poor</span>"), std::string::npos);
  // Any other value than "good" is a spec error naming the path.
  std::ofstream((dir / "bad-spec.json").string())
      << R"({"format": "thermocal.spec", "version": 1, "defaults": {"gyro": {"trust": "poor"}}})";
  EXPECT_EQ(
      Thermocal("-q validate " + (dir / "model.json").string() + " " + (dir / "run.csv").string() +
                    " --spec " + (dir / "bad-spec.json").string() + " --report " +
                    (dir / "report2").string() + " --no-html",
                dir, &err),
      2);
  EXPECT_NE(err.find("/defaults/gyro/trust: expected \"good\""), std::string::npos) << err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace thermocal
