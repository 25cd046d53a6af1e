// The population prior on a simulated population with known truth (issue 12, item 4): units of
// the bundled consumer-mems type (gyro x and y) whose coefficients are perturbed by a known
// spread are simulated on the full profile and fitted; `fleet` learns the prior from them; NEW
// units (other seeds, not in the prior) are fitted from a SHORT profile with and without the
// prior, and from the full profile without it. The steady-state curve error against each new
// unit's truth over the prior's range: with the prior it must be clearly smaller than without,
// and comparable to the full profile's. Then the CLI: fleet and fit --prior, the model through
// lut, compensate and export, and the refusals.
//
// THERMOCAL_PRIOR_STUDY=1 (scripts/bench-prior.sh) prints the table of docs/prior.md, with
// THERMOCAL_PRIOR_UNITS / THERMOCAL_PRIOR_NEW units (defaults 10 / 3).
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "fit_pipeline.h"
#include "model_io.h"
#include "prior_io.h"
#include "profile_test_util.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::Column;
using thermocal::testing::ProfileFromSteps;

constexpr double kRateHz = 0.5;
const std::vector<Column> kChannels = {Column::kGyroX, Column::kGyroY};

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

// The full profile: -20 .. 70 degC at 2 degC/min with soaks (190 min). The short one: 25 -> 5
// -> 50 degC at 2 degC/min with short soaks (62 min, a third of the full run, half of its
// temperature range).
chamber::Profile FullProfile() {
  return ProfileFromSteps(25, {{20, 0}, {-20, 2}, {30, 0}, {70, 2}, {30, 0}, {25, 2}, {20, 0}});
}
chamber::Profile ShortProfile() {
  return ProfileFromSteps(25, {{5, 0}, {5, 2}, {10, 0}, {50, 2}, {10, 0}});
}

// The population: the bundled type's gyro x/y with, per unit, c0 + N(0, 1e-3), c1 (1 + 0.2 z),
// c2 (1 + 0.05 z), c3 (1 + 0.05 z), r0 (1 + 0.1 z): units differ mostly in offset and slope and
// share the curvature of their type. No spikes, no drift.
chamber::SensorDescription Unit(const chamber::SensorDescription& type, std::uint64_t seed) {
  chamber::SensorDescription s = type;
  std::mt19937_64 rng(seed * 7919 + 17);
  std::normal_distribution<double> z;
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const Column c = chamber::SensorChannel(i);
    if (std::find(kChannels.begin(), kChannels.end(), c) == kChannels.end()) {
      s.channels[static_cast<std::size_t>(i)].reset();
      continue;
    }
    chamber::ChannelSpec& ch = *s.channels[static_cast<std::size_t>(i)];
    ch.offset_coefficients.resize(4, 0.0);
    ch.offset_coefficients[0] += 1e-3 * z(rng);
    ch.offset_coefficients[1] *= 1 + 0.2 * z(rng);
    ch.offset_coefficients[2] *= 1 + 0.05 * z(rng);
    ch.offset_coefficients[3] *= 1 + 0.05 * z(rng);
    ch.rate_coefficients[0] *= 1 + 0.1 * z(rng);
    ch.spike_probability = 0;
    ch.drift_per_hour = 0;
  }
  return s;
}

chamber::ChamberLog SimulateUnit(const chamber::Profile& p, const chamber::SensorDescription& s,
                                 std::uint64_t seed) {
  chamber::SimulationOptions o;
  o.rate_hz = kRateHz;
  o.seed = seed;
  return chamber::Simulate(p, s, o).log;
}

ModelFile Fit(const chamber::ChamberLog& log, const std::optional<PriorFile>& prior) {
  FitPipelineOptions o;
  o.temperature = TemperatureSource::kSensor;
  o.channels = kChannels;
  if (prior) {
    o.prior = prior;
    o.structure_tau_s = 0.0;
  }
  return FitLogs({&log}, o, "prior_fleet_test").model;
}

// RMS over [lo, hi] of the model's steady state (temperature clamped to its calibrated range,
// as compensate and the LUTs apply it) against the truth.
double CurveError(const ChannelModel& m, const chamber::ChannelSpec& truth, double lo, double hi) {
  double ss = 0;
  int n = 0;
  for (double t = lo; t <= hi + 1e-9; t += 0.25, ++n) {
    const double e = m.model.SteadyState(m.model.ClampTemperature(t)) - truth.SteadyStateOffset(t);
    ss += e * e;
  }
  return std::sqrt(ss / n);
}

struct NewUnitErrors {
  std::vector<double> short_prior, short_plain, full_plain;  // per unit and channel
};

class PriorFleet : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const chamber::SensorDescription type =
        chamber::LoadSensor(THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json");
    const int n_units = EnvInt("THERMOCAL_PRIOR_UNITS", 10);
    const int n_new = EnvInt("THERMOCAL_PRIOR_NEW", 3);
    dir_ = std::make_unique<thermocal::testing::TempDir>("prior-fleet");
    // The population, fitted on the full profile, each model in DIR/fleet/<unit>/model.json.
    std::vector<FleetUnit> units;
    for (int u = 0; u < n_units; ++u) {
      FleetUnit fu;
      fu.name = fmt::format("unit{:02d}", u);
      fu.model = Fit(SimulateUnit(FullProfile(), Unit(type, u + 1), u + 1), std::nullopt);
      fu.path = (*dir_ / "fleet") + "/" + fu.name + "/model.json";
      fs::create_directories(fs::path(fu.path).parent_path());
      WriteModelFile(fu.path, fu.model);
      units.push_back(std::move(fu));
    }
    FleetOptions fo;
    fo.poly_order = EnvInt("THERMOCAL_PRIOR_ORDER", 3);
    fo.dtdt_order = EnvInt("THERMOCAL_PRIOR_DTDT_ORDER", 0);
    prior_ = std::make_unique<PriorFile>(LearnPrior(units, fo));
    prior_->source_path = "prior.json";
    // New units: seeds 1001.. (not in the prior).
    errors_ = std::make_unique<NewUnitErrors>();
    const double lo = prior_->range.t_min_c, hi = prior_->range.t_max_c;
    for (int u = 0; u < n_new; ++u) {
      const std::uint64_t seed = 1001 + static_cast<std::uint64_t>(u);
      const chamber::SensorDescription truth = Unit(type, seed);
      const chamber::ChamberLog short_log = SimulateUnit(ShortProfile(), truth, seed);
      if (u == 0) chamber::WriteCanonicalCsvFile(*dir_ / "short.csv", short_log);
      const ModelFile with = Fit(short_log, *prior_);
      const ModelFile without = Fit(short_log, std::nullopt);
      const ModelFile full = Fit(SimulateUnit(FullProfile(), truth, seed + 5000), std::nullopt);
      for (Column c : kChannels) {
        const chamber::ChannelSpec& spec = *truth.channels[static_cast<std::size_t>(
            std::find(kChannels.begin(), kChannels.end(), c) - kChannels.begin())];
        errors_->short_prior.push_back(CurveError(*with.Find(c), spec, lo, hi));
        errors_->short_plain.push_back(CurveError(*without.Find(c), spec, lo, hi));
        errors_->full_plain.push_back(CurveError(*full.Find(c), spec, lo, hi));
      }
    }
  }
  static void TearDownTestSuite() {
    prior_.reset();
    errors_.reset();
    dir_.reset();
  }
  static double Rms(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x * x;
    return std::sqrt(s / static_cast<double>(v.size()));
  }
  static std::unique_ptr<thermocal::testing::TempDir> dir_;
  static std::unique_ptr<PriorFile> prior_;
  static std::unique_ptr<NewUnitErrors> errors_;
};
std::unique_ptr<thermocal::testing::TempDir> PriorFleet::dir_;
std::unique_ptr<PriorFile> PriorFleet::prior_;
std::unique_ptr<NewUnitErrors> PriorFleet::errors_;

TEST_F(PriorFleet, PriorShortensTheRunOnNewUnits) {
  const NewUnitErrors& e = *errors_;
  const double with = Rms(e.short_prior), without = Rms(e.short_plain), full = Rms(e.full_plain);
  if (std::getenv("THERMOCAL_PRIOR_STUDY")) {
    fmt::print("| run | prior | curve RMS error over [{:.1f}, {:.1f}] degC [rad/s] |\n",
               prior_->range.t_min_c, prior_->range.t_max_c);
    fmt::print("|---|---|---|\n");
    fmt::print("| short (62 min, 5..50 degC) | yes ({} units) | {:.3g} |\n", prior_->units.size(),
               with);
    fmt::print("| short (62 min, 5..50 degC) | no | {:.3g} |\n", without);
    fmt::print("| full (190 min, -20..70 degC) | no | {:.3g} |\n", full);
    for (std::size_t i = 0; i < e.short_prior.size(); ++i)
      fmt::print("  new unit {} {}: {:.3g} {:.3g} {:.3g}\n", i / 2, i % 2 ? "gyro_y" : "gyro_x",
                 e.short_prior[i], e.short_plain[i], e.full_plain[i]);
  }
  // Without the prior the short run's model is clamped at 5 and 50 degC and misses the curve
  // beyond by about a millirad/s (measured 1.2e-3 RMS); with it, the error is what the
  // population leaves unexplained beyond the run: the prior's standard deviations of the
  // Chebyshev curvature terms a2, a3 (7.6e-5 and 2.8e-5 on gyro x: the 5 % spread of c2, c3
  // plus the population fits' own noise) and the slope the short run pins only to ~1e-4
  // (measured 1.2e-4 RMS). The full profile is noise-limited (3.3e-5). Bounds with a margin for
  // other seeds: at least 4x better than without, within 6x the full profile's, and below
  // 2.5e-4 rad/s absolute (0.014 deg/s).
  EXPECT_LT(with, without / 4) << with << " " << without;
  EXPECT_LT(with, 6 * full) << with << " " << full;
  EXPECT_LT(with, 2.5e-4);
  for (std::size_t i = 0; i < e.short_prior.size(); ++i)
    EXPECT_LT(e.short_prior[i], e.short_plain[i]) << i;
}

// The CLI on the same files: fleet over the batch-like directory, fit --prior on the short log,
// the MAP model through lut, compensate and validate (export needs all three gyro axes, which
// this two-channel population does not have); the prior block in model.json.
TEST_F(PriorFleet, CliFleetFitAndDownstream) {
  const auto run = [&](const std::string& args, std::string* err = nullptr) {
    const thermocal::testing::RunResult r = thermocal::testing::RunThermocal(args, *dir_);
    if (err) *err = r.err;
    return r.exit_code;
  };
  const std::string d = dir_->path().string();
  std::string err;
  ASSERT_EQ(run("fleet " + d + "/fleet --out " + d + "/prior.json", &err), 0) << err;
  const PriorFile p = ReadPriorFile(d + "/prior.json");
  EXPECT_EQ(p.units.size(), prior_->units.size());
  EXPECT_EQ(p.units.front().name, "unit00");
  // The CLI's prior is the library's (the same models).
  for (std::size_t c = 0; c < p.channels.size(); ++c)
    for (Eigen::Index k = 0; k < p.channels[c].prior.mean.size(); ++k)
      EXPECT_NEAR(p.channels[c].prior.mean[k], prior_->channels[c].prior.mean[k],
                  1e-12 * std::abs(prior_->channels[c].prior.mean[k]) + 1e-18);
  ASSERT_EQ(
      run("fit " + d + "/short.csv --prior " + d + "/prior.json --out " + d + "/map.json", &err), 0)
      << err;
  EXPECT_NE(err.find("effective prior weight per parameter"), std::string::npos) << err;
  const ModelFile m = ReadModelFile(d + "/map.json");
  ASSERT_TRUE(m.prior.has_value());
  EXPECT_EQ(m.prior->units, p.units.size());
  ASSERT_EQ(m.prior->channels.size(), 2u);
  for (const PriorChannelRecord& c : m.prior->channels) {
    ASSERT_EQ(c.prior_weight.size(), 5u);
    // The run spans half the range: a0 comes mostly from the data, a3 mostly from the prior.
    EXPECT_LT(c.prior_weight[0], 0.2);
    EXPECT_GT(c.prior_weight[3], 0.5);
  }
  EXPECT_EQ(m.channels.front().model.scale().t_min_c, p.range.t_min_c);
  EXPECT_EQ(run("lut " + d + "/map.json --out " + d + "/lut.csv --step-c 5", &err), 0) << err;
  EXPECT_EQ(run("compensate " + d + "/map.json " + d + "/short.csv --out " + d + "/corr.csv", &err),
            0)
      << err;
  // validate (report.json only: no gnuplot needed) and export of the gyro z-less model by axis.
  EXPECT_EQ(
      run("validate " + d + "/map.json " + d + "/short.csv --no-html --report " + d + "/rep", &err),
      0)
      << err;
  EXPECT_TRUE(fs::exists(d + "/rep/report.json"));
}

TEST_F(PriorFleet, CliRefusals) {
  const auto run = [&](const std::string& args, std::string* err) {
    return thermocal::testing::RunThermocal(args, *dir_).exit_code == 2 &&
           (*err = thermocal::testing::Slurp(dir_->path() / ".run.err"), true);
  };
  const std::string d = dir_->path().string();
  std::string err;
  // Fewer than 3 units.
  ASSERT_TRUE(run("fleet " + d + "/fleet/unit00/model.json " + d +
                      "/fleet/unit01/model.json --out " + d + "/two.json",
                  &err));
  EXPECT_NE(err.find("2 units are too few"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(d + "/two.json"));
  // Mixed types: a unit with gyro x only.
  ModelFile odd = ReadModelFile(d + "/fleet/unit00/model.json");
  odd.channels.pop_back();
  fs::create_directories(d + "/odd");
  WriteModelFile(d + "/odd/model.json", odd);
  ASSERT_TRUE(run("fleet " + d + "/fleet/ " + d + "/odd/ --out " + d + "/mixed.json", &err));
  EXPECT_NE(err.find("unit \"odd\" is not the sensor type of unit \"unit00\""), std::string::npos)
      << err;
  EXPECT_NE(err.find("channels gyro_x_rad_s against gyro_x_rad_s, gyro_y_rad_s"), std::string::npos)
      << err;
  // A prior.json with a syntax error: file:line:column.
  {
    std::ofstream f(d + "/broken.json");
    f << "{\n  \"format\": \"thermocal.prior\",\n  \"version\": 1,\n  \"range_c\": [1, ]\n}\n";
  }
  ASSERT_TRUE(
      run("fit " + d + "/short.csv --prior " + d + "/broken.json --out " + d + "/x.json", &err));
  EXPECT_NE(err.find("broken.json:4:"), std::string::npos) << err;
  // A prior whose range does not cover the log (5..50 degC): refused with both ranges.
  PriorFile narrow = *prior_;
  narrow.range = {20, 70};
  for (PriorChannel& c : narrow.channels) c.prior.basis.scale = narrow.range;
  WritePriorFile(d + "/narrow.json", narrow);
  ASSERT_TRUE(
      run("fit " + d + "/short.csv --prior " + d + "/narrow.json --out " + d + "/x.json", &err));
  EXPECT_NE(err.find("not covered by the prior's range [20.00, 70.00]"), std::string::npos) << err;
  // Another sensor type: the prior's gyro device type differs from the log's.
  PriorFile other = *prior_;
  other.sensor_type.source_format = "px4-ulog";
  WritePriorFile(d + "/other.json", other);
  ASSERT_TRUE(
      run("fit " + d + "/short.csv --prior " + d + "/other.json --out " + d + "/x.json", &err));
  EXPECT_NE(err.find("not of the prior's sensor type"), std::string::npos) << err;
  // A channel the prior does not hold, and terms the prior fixes.
  ASSERT_TRUE(run("fit " + d + "/short.csv --prior " + d + "/prior.json --channels gyro_z --out " +
                      d + "/x.json",
                  &err));
  EXPECT_NE(err.find("gyro_z_rad_s"), std::string::npos) << err;
  ASSERT_TRUE(
      run("fit " + d + "/short.csv --prior " + d + "/prior.json --order 2 --out " + d + "/x.json",
          &err));
  EXPECT_NE(err.find("--prior fixes the terms"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(d + "/x.json"));
}

}  // namespace
}  // namespace thermocal::cli
