// `fit` on logs in which the unit is turned (issue 9 item 9, issue 11 item 1): refused with the
// reason (positions, orientations, angles), or with --orientation dominant fitted on the stretches
// in the dominant orientation only, said loudly (stdout, stderr, model.json), recovering the
// truth there; a z-up run is unaffected. Also what `check` and `segment` report.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "fit_pipeline.h"
#include "model_io.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::Column;

const std::string kSourceDir = THERMOCAL_SOURCE_DIR;

// The standard cycle (25 -> -40 -> 85 -> 25 degC at 1 degC/min); with `turns`, the unit is turned
// through the five other axis orientations at the cold soak (6 min each) and back to z up.
chamber::Profile CycleProfile(bool turns) {
  std::string cold = R"({"soak": 60},)";
  if (turns)
    cold = R"({"soak": 10},
      {"turn": {"up": [1, 0, 0]}, "turn_s": 20}, {"soak": 6},
      {"turn": {"up": [-1, 0, 0]}, "turn_s": 20}, {"soak": 6},
      {"turn": {"up": [0, 1, 0]}, "turn_s": 20}, {"soak": 6},
      {"turn": {"up": [0, -1, 0]}, "turn_s": 20}, {"soak": 6},
      {"turn": {"up": [0, 0, -1]}, "turn_s": 20}, {"soak": 6},
      {"turn": {"up": [0, 0, 1]}, "turn_s": 20}, {"soak": 18},)";
  return chamber::ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 25.0, "steps": [
        {"soak": 20}, {"ramp": -40, "rate_c_per_min": 1.0},)" +
          cold + R"({"ramp": 85, "rate_c_per_min": 1.0}, {"soak": 60},
        {"ramp": 25, "rate_c_per_min": 1.0}, {"soak": 20}]})",
      turns ? "turned" : "z-up");
}

struct SimRun {
  chamber::SensorDescription sensor;
  chamber::SimulationResult sim;
};

SimRun Simulate(bool turns, std::uint64_t seed) {
  SimRun r;
  r.sensor = chamber::LoadSensor(kSourceDir + "/data/sensors/consumer-mems.json");
  // Without the time drift of gyro_x: its steady-state curve is then the truth to compare with
  // (a drift is the business of offset_fit_test, orientation that of this file).
  for (auto& c : r.sensor.channels)
    if (c) c->drift_per_hour = 0.0;
  chamber::SimulationOptions o;
  o.seed = seed;
  r.sim = chamber::Simulate(CycleProfile(turns), r.sensor, o);
  r.sim.log.report.path = turns ? "turned.csv" : "z-up.csv";
  return r;
}

FitPipelineResult Fit(const chamber::ChamberLog& log, OrientationPolicy policy) {
  FitPipelineOptions o;
  o.orientation = policy;
  o.auto_model_window = true;
  return FitLogs({&log}, o, "test");
}

TEST(OrientationFit, ALogTurnedThroughSixOrientationsIsRefusedWithTheReason) {
  const SimRun r = Simulate(true, 1);
  try {
    Fit(r.sim.log, OrientationPolicy::kSingle);
    FAIL() << "no refusal";
  } catch (const chamber::InputError& e) {
    const std::string m = e.what();
    for (const char* part :
         {"turned.csv: the unit changes orientation: 7 positions in 6 orientations (+z up, +x up, "
          "-x up, +y up, -y up, -z up)",
          "the gravity direction turns by ", "deg between consecutive positions",
          "would be read as a temperature effect", "--orientation dominant",
          "dominant orientation (+z up: 2 positions"})
      EXPECT_NE(m.find(part), std::string::npos) << part << " in: " << m;
  }
}

// Fitted on the z-up stretches only: every channel's steady-state curve follows the truth (the
// description's offsets, gravity on +z included) within 4 of its own standard deviations over
// the calibrated range, as on the run that never turns.
TEST(OrientationFit, DominantFitsTheZUpStretchesAndRecoversTheTruth) {
  const SimRun r = Simulate(true, 1);
  const FitPipelineResult f = Fit(r.sim.log, OrientationPolicy::kDominant);
  ASSERT_TRUE(f.model.orientation);
  const OrientationRecord& o = *f.model.orientation;
  EXPECT_EQ(o.policy, OrientationPolicy::kDominant);
  EXPECT_EQ(o.label, "+z up");
  EXPECT_EQ(o.positions, 7u);
  EXPECT_EQ(o.orientations, 6u);
  EXPECT_EQ(o.positions_used, 2u);
  // Left out: the five 6-minute dwells and six 20 s turns (~1920 rows), and the blocks a turn
  // touches.
  EXPECT_GT(o.rows_left_out, 1900u);
  EXPECT_LT(o.rows_left_out, 2100u);
  EXPECT_NE(o.note.find("ONLY the dominant orientation was fitted"), std::string::npos);
  EXPECT_EQ(f.model.provenance.inputs.at(0).rows_other_orientation, o.rows_left_out);
  ASSERT_EQ(f.model.channels.size(), 6u);
  for (const ChannelModel& c : f.model.channels) {
    const chamber::ChannelSpec& spec = *r.sensor.channels[static_cast<std::size_t>(
        static_cast<int>(c.channel) - static_cast<int>(Column::kGyroX))];
    const auto& sc = c.model.scale();
    double worst_z = 0;
    for (double t = sc.t_min_c + 2; t <= sc.t_max_c - 2; t += 1.0)
      worst_z = std::max(worst_z, std::abs(c.model.SteadyState(t) - spec.SteadyStateOffset(t)) /
                                      c.model.SteadyStateStdDev(t));
    EXPECT_LT(worst_z, 4.0) << chamber::ColumnName(c.channel) << " " << c.model.terms().Label();
    EXPECT_EQ(c.trust, models::Trust::kGood) << chamber::ColumnName(c.channel);
  }
}

// Several logs: the orientations are grouped over all of them; a log without an accelerometer
// (orientation unknown) does not hide another log's turns.
TEST(OrientationFit, SeveralLogsAreJudgedTogether) {
  const SimRun turned = Simulate(true, 4);
  SimRun gyro_only = Simulate(false, 5);
  for (Column c : {Column::kAccelX, Column::kAccelY, Column::kAccelZ}) gyro_only.sim.log[c].clear();
  gyro_only.sim.log.report.path = "gyro-only.csv";
  FitPipelineOptions o;
  o.channels = {Column::kGyroX, Column::kGyroY, Column::kGyroZ};
  try {
    FitLogs({&gyro_only.sim.log, &turned.sim.log}, o, "test");
    FAIL() << "no refusal";
  } catch (const chamber::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("over the 2 logs 7 positions in 6 orientations"), std::string::npos) << m;
    EXPECT_NE(m.find("gyro-only.csv: no full accelerometer triad"), std::string::npos) << m;
  }
}

TEST(OrientationFit, AZUpRunIsUnaffected) {
  const SimRun r = Simulate(false, 1);
  const FitPipelineResult f = Fit(r.sim.log, OrientationPolicy::kSingle);
  ASSERT_TRUE(f.model.orientation);
  EXPECT_EQ(f.model.orientation->positions, 1u);
  EXPECT_EQ(f.model.orientation->orientations, 1u);
  EXPECT_EQ(f.model.orientation->rows_left_out, 0u);
  EXPECT_EQ(f.model.orientation->label, "+z up");
  EXPECT_EQ(f.model.provenance.inputs.at(0).rows_other_orientation, 0u);
  // The dominant policy changes nothing on it.
  const FitPipelineResult d = Fit(r.sim.log, OrientationPolicy::kDominant);
  for (std::size_t c = 0; c < f.model.channels.size(); ++c)
    EXPECT_EQ(f.model.channels[c].model.parameters(), d.model.channels[c].model.parameters());
}

using thermocal::testing::Slurp;

struct Cli : thermocal::testing::CliFixture {
  Cli() : CliFixture("orientation") {}
};

TEST_F(Cli, FitRefusesOrFitsTheDominantOrientationAndSaysSo) {
  const auto r = Simulate(true, 2);
  chamber::WriteCanonicalCsvFile(P("turned.csv"), r.sim.log);
  std::string out, err;
  EXPECT_EQ(Run("-q fit " + P("turned.csv") + " --out " + P("model.json"), &out, &err), 2) << err;
  EXPECT_NE(err.find("the unit changes orientation: 7 positions in 6 orientations"),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(P("model.json")));
  ASSERT_EQ(
      Run("-q fit " + P("turned.csv") + " --out " + P("model.json") + " --orientation dominant",
          &out, &err),
      0)
      << err;
  EXPECT_NE(out.find("*** ORIENTATION: ONLY the dominant orientation was fitted: 2 of 7 "
                     "positions (+z up"),
            std::string::npos)
      << out;
  EXPECT_NE(err.find("thermocal: warning: ONLY the dominant orientation"), std::string::npos)
      << err;
  const nlohmann::json m = nlohmann::json::parse(Slurp(P("model.json")));
  EXPECT_EQ(m["orientation"]["policy"], "dominant");
  EXPECT_EQ(m["orientation"]["label"], "+z up");
  EXPECT_GT(m["provenance"]["inputs"][0]["rows_other_orientation"].get<int>(), 1900);
  EXPECT_EQ(ReadModelFile(P("model.json")).orientation->positions_used, 2u);
  EXPECT_EQ(Run("-q fit " + P("turned.csv") + " --out " + P("m2.json") + " --orientation side",
                &out, &err),
            2);
  EXPECT_NE(err.find("--orientation: 'side': expected auto, triad, single or dominant"),
            std::string::npos);
}

TEST_F(Cli, CheckAndSegmentReportThePositions) {
  const auto r = Simulate(true, 3);
  chamber::WriteCanonicalCsvFile(P("turned.csv"), r.sim.log);
  std::string out, err;
  ASSERT_EQ(Run("check " + P("turned.csv"), &out, &err), 0) << err;
  EXPECT_NE(out.find("positions:       7 positions in 6 orientations"), std::string::npos) << out;
  EXPECT_NE(out.find("up (gravity direction)"), std::string::npos) << out;
  ASSERT_EQ(Run("check --json " + P("turned.csv"), &out, &err), 0) << err;
  const nlohmann::json c = nlohmann::json::parse(out);
  const nlohmann::json& pc = c["logs"][0]["positions"];
  EXPECT_EQ(pc["positions"].size(), 7u);
  EXPECT_EQ(pc["orientations"].size(), 6u);
  EXPECT_TRUE(pc["changes_orientation"].get<bool>());
  for (const char* key : {"begin_row", "end_row", "rows", "start_s", "end_s", "accel_mean_m_s2",
                          "accel_noise_m_s2", "gyro_mean_rad_s", "gyro_noise_rad_s",
                          "gravity_direction", "temp_mean_c", "dtdt_c_per_min", "orientation"})
    EXPECT_TRUE(pc["positions"][0].contains(key)) << key;
  ASSERT_EQ(Run("segment " + P("turned.csv"), &out, &err), 0) << err;
  EXPECT_NE(out.find("positions:       7 positions in 6 orientations"), std::string::npos) << out;
  ASSERT_EQ(Run("segment --json " + P("turned.csv"), &out, &err), 0) << err;
  const nlohmann::json s = nlohmann::json::parse(out);
  EXPECT_EQ(s["positions"]["positions"].size(), 7u);
  // A cold-soak position, 10 min into the soak: about -40 degC on the die (+1.5 self-heating),
  // still settling behind the case (tau 240 s): within 1 degC, and below 0.1 degC/min.
  EXPECT_NEAR(s["positions"]["positions"][1]["temp_mean_c"].get<double>(), -38.5, 1.0);
  EXPECT_NEAR(s["positions"]["positions"][1]["dtdt_c_per_min"].get<double>(), 0.0, 0.1);
  // A tighter angle threshold changes nothing here (the turns are 90 deg and more).
  ASSERT_EQ(Run("segment --json --position-angle-deg 2 " + P("turned.csv"), &out, &err), 0) << err;
  EXPECT_EQ(nlohmann::json::parse(out)["positions"]["positions"].size(), 7u);
}

}  // namespace
}  // namespace thermocal::cli
