// The simulator's fleet mode (chamber/fleet_simulator.h): the drawn population has the documented
// spread per coefficient, the defects are where the fleet says, the draw is reproducible, and
// `thermocal simulate --fleet` writes every unit's log and truth and a manifest batch can read.
#include "chamber/fleet_simulator.h"

#include <gtest/gtest.h>

#include <fmt/core.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "batch_manifest.h"
#include "chamber/input_error.h"
#include "cli_test_util.h"
#include "profile_test_util.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

SensorDescription Type() {
  return LoadSensor(THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json");
}

Profile Short() {
  return thermocal::testing::ProfileFromSteps(25, {{10, 0}, {-10, 1.0}, {15, 0}, {50, 1.0}});
}

double SampleSd(const std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

// 4000 units: the sample standard deviation of each coefficient, relative to the documented
// spread times the coefficient, is 1 within 4 standard errors (the SD of a sample SD of n
// Gaussian values is sigma / sqrt(2 (n - 1)): 1.1 % here, so 4.5 %).
TEST(FleetSimulator, CoefficientsVaryByTheDocumentedSpread) {
  const SensorDescription type = Type();
  FleetOptions o;
  o.units = 4000;
  o.seed = 3;
  const std::vector<FleetUnit> fleet = DrawFleet(type, Short(), o);
  const double tol = 4.0 / std::sqrt(2.0 * (4000 - 1));
  const auto& gx = *type.channels[0];  // gyro_x: c = [2e-3, 8e-5, 1e-6, -1e-8], r = [0.02, 1e-4]
  const auto& az = *type.channels[5];  // accel_z: c_0 = g + 0.03
  auto sd = [&](int ch, auto get) {
    std::vector<double> v;
    for (const FleetUnit& u : fleet)
      v.push_back(get(*u.sensor.channels[static_cast<std::size_t>(ch)]));
    return SampleSd(v);
  };
  EXPECT_NEAR(sd(0, [](const ChannelSpec& c) { return c.offset_coefficients[0]; }) /
                  (o.spread.offset * gx.offset_coefficients[0]),
              1.0, tol);
  EXPECT_NEAR(sd(0, [](const ChannelSpec& c) { return c.offset_coefficients[1]; }) /
                  (o.spread.slope * gx.offset_coefficients[1]),
              1.0, tol);
  EXPECT_NEAR(sd(0, [](const ChannelSpec& c) { return c.offset_coefficients[3]; }) /
                  (o.spread.curvature * std::abs(gx.offset_coefficients[3])),
              1.0, tol);
  EXPECT_NEAR(sd(0, [](const ChannelSpec& c) { return c.rate_coefficients[0]; }) /
                  (o.spread.rate * gx.rate_coefficients[0]),
              1.0, tol);
  EXPECT_NEAR(sd(0, [](const ChannelSpec& c) { return c.turn_on_offset; }) /
                  (o.spread.turn_on * gx.turn_on_offset),
              1.0, tol);
  // accel_z's c_0 varies by 30 % of its offset without gravity (0.03 m/s^2), not of 9.84.
  EXPECT_NEAR(sd(5, [](const ChannelSpec& c) { return c.offset_coefficients[0]; }) /
                  (o.spread.offset * (az.offset_coefficients[0] - kStandardGravity)),
              1.0, tol);
  // gyro_z's c_3 is 0 in the type and stays 0; the thermal chain is the type's.
  for (const FleetUnit& u : fleet) {
    ASSERT_EQ(u.sensor.channels[2]->offset_coefficients[3], 0.0);
    ASSERT_EQ(u.sensor.thermal.structure_tau_s, type.thermal.structure_tau_s);
    ASSERT_EQ(u.defect, DefectKind::kNone);
  }
  // CurveSpread at T_ref is the c_0 and turn-on spreads in quadrature.
  EXPECT_DOUBLE_EQ(CurveSpread(gx, Column::kGyroX, o.spread, 25.0),
                   std::hypot(0.3 * 2e-3, 0.5 * 3e-4));
}

TEST(FleetSimulator, DefectsArePlantedAsTheTruthSays) {
  const SensorDescription type = Type();
  FleetOptions o;
  o.units = 12;
  o.defects = 3;
  o.seed = 11;
  const std::vector<FleetUnit> fleet = DrawFleet(type, Short(), o);
  std::set<std::string> kinds;
  std::size_t defective = 0;
  for (const FleetUnit& u : fleet) {
    EXPECT_EQ(u.name, fmt::format("unit-{:02}", u.index + 1));
    if (u.defect == DefectKind::kNone) {
      EXPECT_TRUE(u.defect_json.is_null());
      continue;
    }
    ++defective;
    // The description with its defect (bumps, offset_steps) parses back to itself.
    EXPECT_EQ(ToJson(ParseSensor(ToJson(u.sensor).dump(), "unit.json")), ToJson(u.sensor));
    kinds.insert(std::string(ToString(u.defect)));
    ASSERT_TRUE(u.defect_channel.has_value());
    EXPECT_EQ(u.defect_json.at("channel"), ColumnName(*u.defect_channel));
    const ChannelSpec& c =
        *u.sensor.channels[static_cast<std::size_t>(static_cast<int>(*u.defect_channel) - 4)];
    const ChannelSpec& t =
        *type.channels[static_cast<std::size_t>(static_cast<int>(*u.defect_channel) - 4)];
    if (u.defect == DefectKind::kBump) {
      // The planted bump is the last one; 10 curve spreads at its centre, in the middle half of
      // the profile's range [-10, 50].
      const GaussianBump& b = c.bumps.back();
      EXPECT_NEAR(std::abs(b.amplitude),
                  10.0 * CurveSpread(t, *u.defect_channel, o.spread, b.centre_c), 1e-15);
      EXPECT_GE(b.centre_c, 5.0);
      EXPECT_LE(b.centre_c, 35.0);
    } else if (u.defect == DefectKind::kStep) {
      ASSERT_EQ(c.steps.size(), 1u);
      // The offset jumps by the height at T_0 (the polynomial moves by ~1e-13 over 2e-9 degC).
      const double t0 = c.steps[0].temperature_c, h = c.steps[0].height;
      EXPECT_GE(t0, 5.0);
      EXPECT_LE(t0, 35.0);
      EXPECT_NEAR(c.TemperatureOffset(t0 + 1e-9) - c.TemperatureOffset(t0 - 1e-9), h, 1e-9);
    } else {
      ASSERT_FALSE(c.rate_coefficients.empty());
      EXPECT_EQ(u.defect_json.at("rate_factor"), 5.0);
    }
  }
  EXPECT_EQ(defective, 3u);
  EXPECT_EQ(kinds, (std::set<std::string>{"bump", "rate", "step"}));
  // Reproducible: the same seed draws the same fleet, another seed another.
  const std::vector<FleetUnit> again = DrawFleet(type, Short(), o);
  o.seed = 12;
  const std::vector<FleetUnit> other = DrawFleet(type, Short(), o);
  for (std::size_t i = 0; i < fleet.size(); ++i) {
    EXPECT_EQ(ToJson(fleet[i].sensor), ToJson(again[i].sensor));
    EXPECT_EQ(fleet[i].seed, again[i].seed);
    EXPECT_NE(ToJson(fleet[i].sensor), ToJson(other[i].sensor));
  }
}

TEST(FleetSimulator, RefusesBadOptions) {
  FleetOptions o;
  o.units = 3;
  o.defects = 4;
  EXPECT_THROW(DrawFleet(Type(), Short(), o), std::invalid_argument);
  o.defects = 0;
  o.spread.slope = -1;
  EXPECT_THROW(DrawFleet(Type(), Short(), o), std::invalid_argument);
}

TEST(FleetSimulatorCli, WritesLogsTruthsAndAManifest) {
  thermocal::testing::TempDir dir("fleet-sim");
  std::ofstream(dir / "p.json") << R"({"format": "thermocal.profile", "version": 1, "start_c": 25,
    "steps": [{"soak": 5}, {"ramp": 45, "rate_c_per_min": 2}, {"soak": 5}]})";
  const auto r = thermocal::testing::RunThermocal(
      "simulate --fleet 6 --defects 2 --seed 4 --rate-hz 0.5 --profile " + (dir / "p.json") +
          " --sensor " THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json --out " +
          (dir / "fleet"),
      dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const thermocal::cli::Manifest m = thermocal::cli::ReadManifest(dir / "fleet/manifest.csv");
  ASSERT_EQ(m.units.size(), 6u);
  const nlohmann::json summary =
      nlohmann::json::parse(thermocal::testing::Slurp(dir / "fleet/fleet-truth.json"));
  EXPECT_EQ(summary.at("format"), "thermocal.fleet-truth");
  std::size_t defects = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_TRUE(fs::exists(m.units[i].logs.at(0))) << m.units[i].logs.at(0);
    const nlohmann::json truth = nlohmann::json::parse(
        thermocal::testing::Slurp(dir / ("fleet/" + m.units[i].name + ".truth.json")));
    EXPECT_EQ(truth.at("fleet").at("unit"), m.units[i].name);
    EXPECT_EQ(truth.at("fleet").at("defect"), summary.at("units").at(i).at("defect"));
    defects += !truth.at("fleet").at("defect").is_null();
  }
  EXPECT_EQ(defects, 2u);
  // --truth and --defects without --fleet are refused.
  EXPECT_EQ(thermocal::testing::RunThermocal("simulate --defects 1 --profile " + (dir / "p.json") +
                                                 " --sensor " THERMOCAL_SOURCE_DIR
                                                 "/data/sensors/consumer-mems.json --out " +
                                                 (dir / "x.csv"),
                                             dir)
                .exit_code,
            2);
}

}  // namespace
}  // namespace thermocal::chamber
