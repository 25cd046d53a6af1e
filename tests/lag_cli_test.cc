// The thermal lag model at work through the CLI (issue 4): `thermocal lag` on a simulated run,
// `fit --temperature lag --lag lag.json`, and `compensate` / `validate` of a held-out run that has
// only a case temperature. Acceptance: tau within 5 % of the truth; the case-only calibration
// leaves at most twice the hysteresis that the die-thermometer calibration leaves (or the noise
// level of the statistic, whichever is larger); refusals with exit code 2 and nothing written.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/profile.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "sim_hysteresis.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using chamber::Column;
using nlohmann::json;

const std::string kSource = THERMOCAL_SOURCE_DIR;
constexpr double kRateHz = 0.5;

chamber::SimulationResult Simulate(const std::string& profile, std::uint64_t seed) {
  const chamber::Profile p = chamber::LoadProfile(kSource + "/data/profiles/" + profile);
  const chamber::SensorDescription s =
      chamber::LoadSensor(kSource + "/data/sensors/consumer-mems.json");
  chamber::SimulationOptions o;
  o.rate_hz = kRateHz;
  o.seed = seed;
  return chamber::Simulate(p, s, o);
}

using testing::Slurp;

struct LagCli : testing::CliFixture {
  LagCli() : CliFixture("lag-cli", /*quiet=*/true) {}
};

using test_support::HysteresisStat;

TEST_F(LagCli, CalibratesFromTheCaseTemperatureAlone) {
  const chamber::SimulationResult a = Simulate("standard.json", 11);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  std::string err;

  // 1. The lag from the case to the die: tau = the die's time constant, q = the self-heating.
  ASSERT_EQ(
      Run("lag " + P("a.csv") + " --drive case --nodes 1 --out " + P("lag.json"), nullptr, &err), 0)
      << err;
  const json lag = json::parse(Slurp(P("lag.json")));
  EXPECT_EQ(lag.at("format"), "thermocal.lag");
  const json truth = a.truth.at("thermal");
  const double die_tau = truth.at("die_tau_s").get<double>();
  const double q = truth.at("self_heating_c").get<double>();
  const double tau = lag.at("model").at("tau_s").at(0).get<double>();
  EXPECT_NEAR(tau, die_tau, 0.05 * die_tau) << lag.dump(1);
  EXPECT_NEAR(lag.at("model").at("self_heating_c").get<double>(), q, 0.05);

  // 2. Offsets fitted on the die thermometer, and on the lag-predicted temperature.
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("die.json"), nullptr, &err), 0) << err;
  ASSERT_EQ(Run("fit --temperature lag --lag " + P("lag.json") + " " + P("a.csv") + " --out " +
                    P("case.json"),
                nullptr, &err),
            0)
      << err;
  const json cm = json::parse(Slurp(P("case.json")));
  EXPECT_EQ(cm.at("channels").at("gyro_x_rad_s").at("temperature_source"), "lag");
  ASSERT_TRUE(cm.contains("lag"));

  // 3. A held-out run with other ramp rates; the case-only copy has no die thermometer.
  const chamber::SimulationResult b = Simulate("mixed-rates.json", 12);
  chamber::WriteCanonicalCsvFile(P("b.csv"), b.log);
  chamber::ChamberLog b_case = b.log;
  b_case[Column::kSensorTemp].clear();
  ASSERT_FALSE(b_case.Has(Column::kSensorTemp));
  chamber::WriteCanonicalCsvFile(P("b_case.csv"), b_case);
  ASSERT_EQ(Run("compensate " + P("die.json") + " " + P("b.csv") + " --out " + P("b_die.csv"),
                nullptr, &err),
            0)
      << err;
  ASSERT_EQ(Run("compensate " + P("case.json") + " " + P("b_case.csv") + " --out " + P("b_lag.csv"),
                nullptr, &err),
            0)
      << err;
  const chamber::ChamberLog die = chamber::ReadLog(P("b_die.csv"), chamber::ReadOptions{});
  const chamber::ChamberLog viacase = chamber::ReadLog(P("b_lag.csv"), chamber::ReadOptions{});
  ASSERT_EQ(viacase.rows(), b.log.rows());
  EXPECT_FALSE(viacase.Has(Column::kSensorTemp));
  for (Column c : {Column::kGyroX, Column::kGyroY, Column::kGyroZ}) {
    const double sigma = a.truth.at("channels")
                             .at(std::string(chamber::ColumnName(c)))
                             .at("parameters")
                             .at("noise_sigma");
    const HysteresisStat hd = test_support::SimHysteresis(die[c], b, sigma);
    const HysteresisStat hl = test_support::SimHysteresis(viacase[c], b, sigma);
    EXPECT_LE(hl.max, 2 * std::max(hd.max, hd.noise))
        << chamber::ColumnName(c) << ": case-only " << hl.max << ", die " << hd.max << ", noise "
        << hd.noise;
  }

  // 4. validate takes the same path: the case-only log gets a full report.
  ASSERT_EQ(Run("validate " + P("case.json") + " " + P("b_case.csv") + " --no-html --report " +
                    P("report"),
                nullptr, &err),
            0)
      << err;
  const json rep = json::parse(Slurp(P("report/report.json")));
  EXPECT_TRUE(rep.at("channels").contains("gyro_x_rad_s"));
}

TEST_F(LagCli, RefusalsExitTwoAndWriteNothing) {
  const chamber::SimulationResult a = Simulate("standard.json", 13);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  std::string err;
  // --temperature lag without a lag model.
  EXPECT_EQ(Run("fit --temperature lag " + P("a.csv") + " --out " + P("m.json"), nullptr, &err), 2);
  EXPECT_NE(err.find("--lag"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(P("m.json")));

  // A constant drive: tau is not observable.
  chamber::ChamberLog flat = a.log;
  for (double& v : flat[Column::kCaseTemp]) v = 25.0;
  chamber::WriteCanonicalCsvFile(P("flat.csv"), flat);
  EXPECT_EQ(Run("lag " + P("flat.csv") + " --drive case --out " + P("lag.json"), nullptr, &err), 2);
  EXPECT_FALSE(fs::exists(P("lag.json"))) << err;
  EXPECT_FALSE(err.empty());

  // A model on the lag temperature applied to a log without the drive column.
  ASSERT_EQ(Run("lag " + P("a.csv") + " --drive case --out " + P("lag.json"), nullptr, &err), 0)
      << err;
  ASSERT_EQ(
      Run("fit --lag " + P("lag.json") + " " + P("a.csv") + " --out " + P("m.json"), nullptr, &err),
      0)
      << err;
  chamber::ChamberLog no_case = a.log;
  no_case[Column::kCaseTemp].clear();
  chamber::WriteCanonicalCsvFile(P("no_case.csv"), no_case);
  EXPECT_EQ(Run("compensate " + P("m.json") + " " + P("no_case.csv") + " --out " + P("c.csv"),
                nullptr, &err),
            2);
  EXPECT_NE(err.find("case_temp_c"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(P("c.csv")));
  // A lag.json that is not one.
  { std::ofstream(P("bad.json")) << R"({"format": "thermocal.model", "version": 1})"; }
  EXPECT_EQ(Run("fit --lag " + P("bad.json") + " " + P("a.csv") + " --out " + P("m2.json"), nullptr,
                &err),
            2);
  EXPECT_NE(err.find("bad.json"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(P("m2.json")));
}

}  // namespace
}  // namespace thermocal
