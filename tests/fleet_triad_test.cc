// Turned (multi-position) units through `thermocal batch`: three simulated units of the bundled
// triad sensor (data/sensors/consumer-mems-triad.json) on the bundled multi-position profile at
// 0.2 Hz (6.4 h, ~4460 rows each: the 12 positions of 2 min per soak keep ~24 samples each) run
// the whole pipeline (fit with the accelerometer triad, lut, export, validate); fleet.json holds
// each unit's triad metrics. Then the out-of-family statistics over the units' model.json files
// (AssessFamily): an accelerometer channel of turned units is assessed on the triad's offset
// b(T), with no dT/dt feature and the triad's norm residual; mixed with units fitted per channel
// in one orientation (whose accelerometer offset holds gravity) the larger group is assessed and
// a note names the other.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cli_test_util.h"
#include "fleet_family.h"
#include "model_io.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using thermocal::testing::RunResult;
using thermocal::testing::RunThermocal;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

const FleetFamilyChannel* FindChannel(const FleetFamily& f, chamber::Column c) {
  for (const FleetFamilyChannel& ch : f.channels)
    if (ch.channel == c) return &ch;
  return nullptr;
}

TEST(FleetTriad, TurnedUnitsThroughBatchAndOutOfFamily) {
  TempDir dir("fleet-triad");
  const std::string sim = dir / "sim", out = dir / "out";
  const RunResult s =
      RunThermocal("-q simulate --fleet 3 --rate-hz 0.2 --seed 3 --profile " THERMOCAL_SOURCE_DIR
                   "/data/profiles/multi-position.json --sensor " THERMOCAL_SOURCE_DIR
                   "/data/sensors/consumer-mems-triad.json --out " +
                       sim,
                   dir);
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const RunResult b =
      RunThermocal("-q batch " + sim + "/manifest.csv --out " + out + " --jobs 2", dir);
  ASSERT_EQ(b.exit_code, 0) << b.out << b.err;
  const nlohmann::json fleet = nlohmann::json::parse(Slurp(out + "/fleet.json"));
  std::vector<std::optional<ModelFile>> models;
  std::vector<std::string> names;
  for (const auto& u : fleet.at("units")) {
    const std::string name = u.at("unit");
    EXPECT_EQ(u.at("verdict"), "pass") << u.dump();
    for (const char* f : {"model.json", "lut.csv", "thermocal_lut.h", "px4-tc.params",
                          "ardupilot-tcal.parm", "report/report.json", "report/report.html"})
      EXPECT_TRUE(fs::exists(out + "/" + name + "/" + f)) << name << " " << f;
    // The gyros per channel, the accelerometer as the triad (its norm error a few mm/s^2: the
    // sensor's accelerometer noise is 5e-3 m/s^2 per sample, averaged over each position).
    EXPECT_TRUE(u.at("channels").contains("gyro_x_rad_s")) << u.dump();
    EXPECT_FALSE(u.at("channels").contains("accel_x_m_s2")) << u.dump();
    ASSERT_TRUE(u.contains("accelerometer_triad")) << u.dump();
    const double norm = u.at("accelerometer_triad").at("norm_error_rms_m_s2");
    EXPECT_GT(norm, 0.0);
    EXPECT_LT(norm, 0.02);
    models.push_back(ReadModelFile(out + "/" + name + "/model.json"));
    ASSERT_TRUE(models.back()->accel_triad.has_value());
    names.push_back(name);
  }
  ASSERT_EQ(models.size(), 3u);
  EXPECT_FALSE(fleet.at("out_of_family").at("assessed"));  // 3 units: too few

  // Five turned units (the three and two of them again under other names).
  std::vector<std::optional<ModelFile>> five = models;
  five.push_back(models[0]);
  five.push_back(models[1]);
  std::vector<std::string> five_names = names;
  five_names.push_back("copy-0");
  five_names.push_back("copy-1");
  const FleetFamily fam = AssessFamily(five_names, five);
  ASSERT_TRUE(fam.assessed) << fam.note;
  const FleetFamilyChannel* ax = FindChannel(fam, chamber::Column::kAccelX);
  ASSERT_NE(ax, nullptr);
  ASSERT_EQ(ax->units.size(), 5u);
  const models::TriadModel& t0 = models[0]->accel_triad->model;
  for (std::size_t k = 0; k < ax->input.grid_c.size(); ++k)
    EXPECT_EQ(ax->input.curves[0][k],
              t0.ParameterAt(models::TriadParameter::kOffsetX, ax->input.grid_c[k]));
  EXPECT_GE(ax->input.grid_c.front(), t0.scale.t_min_c);
  EXPECT_LE(ax->input.grid_c.back(), t0.scale.t_max_c);
  EXPECT_TRUE(std::isnan(ax->input.rate[0]));
  EXPECT_EQ(ax->input.residual_rms[0], models[0]->accel_triad->residual_rms_m_s2);
  ASSERT_NE(FindChannel(fam, chamber::Column::kGyroX), nullptr);
  // A unit and its copy score alike; a unit whose curve is the fleet's own is not out of family.
  EXPECT_EQ(fam.units[0].scores, fam.units[3].scores);
  EXPECT_TRUE(fam.channel_notes.empty()) << fam.channel_notes.front();

  // Two single-orientation units (stand-ins: a turned unit's gyro_x model relabelled accel_x, the
  // triad removed) beside the five: accel_x is assessed over the five triad units, and a note
  // says the other two are not comparable.
  std::vector<std::optional<ModelFile>> mixed = five;
  std::vector<std::string> mixed_names = five_names;
  for (int i = 0; i < 2; ++i) {
    ModelFile m = *models[static_cast<std::size_t>(i)];
    m.accel_triad.reset();
    ChannelModel c = *m.Find(chamber::Column::kGyroX);
    c.channel = chamber::Column::kAccelX;
    m.channels.push_back(c);
    mixed.push_back(m);
    mixed_names.push_back("flat-" + std::to_string(i));
  }
  const FleetFamily fm = AssessFamily(mixed_names, mixed);
  const FleetFamilyChannel* mx = FindChannel(fm, chamber::Column::kAccelX);
  ASSERT_NE(mx, nullptr);
  EXPECT_EQ(mx->units, (std::vector<std::size_t>{0, 1, 2, 3, 4}));
  ASSERT_FALSE(fm.channel_notes.empty());
  EXPECT_NE(fm.channel_notes.front().find("accel_x_m_s2: 5 units calibrated by the accelerometer "
                                          "triad (offset b(T)) and 2 fitted per channel"),
            std::string::npos)
      << fm.channel_notes.front();
}

}  // namespace
}  // namespace thermocal::cli
