// Chamber profiles (chamber/profile.h), the simulator (chamber/simulator.h), the canonical CSV
// writer (chamber/writer.h) and `thermocal simulate`.
#include "chamber/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>

#include <sys/wait.h>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/reader.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "input_error_test_util.h"
#include "profile_test_util.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

const std::string kSourceDir = THERMOCAL_SOURCE_DIR;

using testing::ExpectInputError;
using testing::ProfileText;

// --------------------------------------------------------------------------------------------
// Profiles

TEST(Profile, ParsesStepsAndEvaluatesTheSetpoint) {
  const Profile p =
      ParseProfile(ProfileText(R"({"soak": 10}, {"ramp": -10, "rate_c_per_min": 2}, {"soak": 5},
                     {"ramp": 40, "rate_c_per_min": -0.5})"),
                   "p.json");
  ASSERT_EQ(p.steps.size(), 4u);
  EXPECT_EQ(p.name, "p");                                 // file stem when there is no "name"
  EXPECT_DOUBLE_EQ(p.steps[1].duration_s, 15.0 * 60.0);   // 30 degC at 2 degC/min
  EXPECT_DOUBLE_EQ(p.steps[3].duration_s, 100.0 * 60.0);  // 50 degC at 0.5 degC/min (sign ignored)
  EXPECT_DOUBLE_EQ(p.duration_s(), (10 + 15 + 5 + 100) * 60.0);
  EXPECT_DOUBLE_EQ(p.SetpointAt(0.0), 20.0);
  EXPECT_DOUBLE_EQ(p.SetpointAt(599.0), 20.0);
  EXPECT_DOUBLE_EQ(p.SetpointAt(600.0 + 300.0), 10.0);  // 5 min into the ramp: -10 degC
  EXPECT_DOUBLE_EQ(p.SetpointAt(25 * 60.0 + 100.0), -10.0);
  EXPECT_DOUBLE_EQ(p.SetpointAt(30 * 60.0 + 1200.0), 0.0);  // 20 min at 0.5 degC/min: +10
  EXPECT_DOUBLE_EQ(p.SetpointAt(1e9), 40.0);
  std::vector<double> t, c;
  p.Knots(&t, &c);
  EXPECT_EQ(t, (std::vector<double>{0, 600, 1500, 1800, 7800}));
  EXPECT_EQ(c, (std::vector<double>{20, 20, -10, -10, 40}));
}

TEST(Profile, BadProfilesNameTheFileThePathAndThePosition) {
  ExpectInputError(
      [] { ParseProfile("{\"format\": \"thermocal.profile\",\n \"version\": 1,,}", "a.json"); },
      {"a.json:2:", "invalid JSON"});
  ExpectInputError(
      [] { ParseProfile(R"({"format": "thermocal.sensor", "version": 1})", "b.json"); },
      {"b.json:1:12: /format: this is a \"thermocal.sensor\" document, not a \"thermocal.profile\" "
       "one"});
  ExpectInputError(
      [] { ParseProfile(R"({"format": "thermocal.profile", "version": 2})", "c.json"); },
      {"c.json:1:44: /version: unsupported version 2"});
  ExpectInputError([] { ParseProfile(ProfileText(""), "d.json"); },
                   {"d.json:1:73: /steps: must be a non-empty array"});
  ExpectInputError([] { ParseProfile(ProfileText(R"({"soak": 10}, {"ramp": 5})"), "e.json"); },
                   {"e.json:1:88: /steps/1: missing \"rate_c_per_min\""});
  ExpectInputError(
      [] {
        ParseProfile(ProfileText(R"({"soak": 10, "ramp": 3, "rate_c_per_min": 1})"), "f.json");
      },
      {"f.json:1:74: /steps/0: needs exactly one"});
  ExpectInputError([] { ParseProfile(ProfileText(R"({"soak": 0})"), "g.json"); },
                   {"g.json:1:83: /steps/0/soak: a soak must last > 0 minutes"});
  ExpectInputError(
      [] {
        ParseProfile(ProfileText(R"({"soak": 1}, {"ramp": 30, "rate_c_per_mn": 1})"), "h.json");
      },
      {"h.json:1:117: /steps/1/rate_c_per_mn: unknown key \"rate_c_per_mn\""});
  ExpectInputError(
      [] { ParseProfile(ProfileText(R"({"ramp": 20, "rate_c_per_min": 1})"), "i.json"); },
      {"i.json:1:83: /steps/0/ramp: a ramp to 20 degC", "use a soak"});
  ExpectInputError(
      [] { ParseProfile(ProfileText(R"({"ramp": 500, "rate_c_per_min": 1})"), "j.json"); },
      {"j.json:1:83: /steps/0/ramp: 500 is out of range [-100, 200]"});
  ExpectInputError([] { ParseProfile(ProfileText(R"({"soak": "ten"})"), "k.json"); },
                   {"k.json:1:83: /steps/0/soak: expected a number, got \"ten\""});
  ExpectInputError([] { LoadProfile("/nonexistent/profile.json"); },
                   {"/nonexistent/profile.json: cannot open the profile: No such file"});
}

TEST(Profile, BundledProfiles) {
  const Profile standard = LoadProfile(kSourceDir + "/data/profiles/standard.json");
  std::vector<double> t, c;
  standard.Knots(&t, &c);
  EXPECT_DOUBLE_EQ(*std::min_element(c.begin(), c.end()), -40.0);
  EXPECT_DOUBLE_EQ(*std::max_element(c.begin(), c.end()), 85.0);
  bool heats_full = false, cools = false;
  for (std::size_t i = 0; i < standard.steps.size(); ++i) {
    const ProfileStep& s = standard.steps[i];
    if (s.kind != ProfileStep::Kind::kRamp) continue;
    EXPECT_DOUBLE_EQ(s.rate_c_per_min, 1.0);
    heats_full = heats_full || (c[i] == -40.0 && s.to_c == 85.0);
    cools = cools || s.to_c < c[i];
  }
  EXPECT_TRUE(heats_full);
  EXPECT_TRUE(cools);
  const Profile mixed = LoadProfile(kSourceDir + "/data/profiles/mixed-rates.json");
  EXPECT_GT(mixed.duration_s(), 3600.0);
}

// --------------------------------------------------------------------------------------------
// Sensor descriptions

std::string SensorText(const std::string& channels, const std::string& thermal = "") {
  return R"({"format": "thermocal.sensor", "version": 1, "name": "t",
    "thermal": {)" +
         (thermal.empty()
              ? R"("case_tau_s": 120, "die_tau_s": 30, "structure_tau_s": 20, "self_heating_c": 1.0)"
              : thermal) +
         R"(},
    "thermometers": {"sensor": {"noise_c": 0.0, "quantisation_c": 0.0}},
    "channels": {)" +
         channels + "}}";
}

TEST(Sensor, BundledConsumerMemsLoads) {
  const SensorDescription s = LoadSensor(kSourceDir + "/data/sensors/consumer-mems.json");
  EXPECT_EQ(s.name, "consumer-mems");
  for (const auto& ch : s.channels) ASSERT_TRUE(ch.has_value());
  EXPECT_DOUBLE_EQ(s.sensor_thermometer.quantisation_c, 1.0 / 512.0);
  // accel_z carries gravity in its constant.
  EXPECT_NEAR(s.channels[5]->offset_coefficients[0], 9.80665, 0.1);
  EXPECT_GT(s.thermal.case_tau_s, 60.0);
}

TEST(Sensor, BadDescriptionsNameTheFileThePathAndThePosition) {
  ExpectInputError([] { ParseSensor(SensorText(R"("gyro_w_rad_s": {})"), "s.json"); },
                   {"s.json:", "/channels/gyro_w_rad_s: not a sensor channel"});
  ExpectInputError(
      [] { ParseSensor(SensorText(R"("gyro_x_rad_s": {"noise_sigma": -1})"), "s.json"); },
      {"s.json:", "/channels/gyro_x_rad_s/noise_sigma: -1 is out of range [0, "});
  ExpectInputError(
      [] {
        ParseSensor(
            SensorText(R"("gyro_x_rad_s": {"spikes": {"probability": 2, "amplitude_sigma": 3}})"),
            "s.json");
      },
      {"s.json:", "/channels/gyro_x_rad_s/spikes/probability: 2 is out of range [0, 1]"});
  ExpectInputError(
      [] {
        ParseSensor(
            SensorText(
                R"("accel_x_m_s2": {"bumps": [{"amplitude": 1, "centre_c": 0, "sigma_c": 0}]})"),
            "s.json");
      },
      {"s.json:", "/channels/accel_x_m_s2/bumps/0/sigma_c: must be > 0"});
  ExpectInputError(
      [] { ParseSensor(SensorText(R"("gyro_x_rad_s": {})", R"("case_tau_s": -5)"), "s.json"); },
      {"s.json:", "/thermal/case_tau_s: -5 is out of range [0, 1000000]"});
  ExpectInputError([] { ParseSensor(SensorText(""), "s.json"); },
                   {"s.json:", "/channels: must be a non-empty object"});
  ExpectInputError(
      [] { ParseSensor(SensorText(R"("gyro_x_rad_s": {"ofset_coefficients": [1]})"), "s.json"); },
      {"s.json:", "/channels/gyro_x_rad_s/ofset_coefficients: unknown key \"ofset_coefficients\""});
  ExpectInputError([] { LoadSensor("/nonexistent/sensor.json"); },
                   {"/nonexistent/sensor.json: cannot open the sensor description"});
}

// --------------------------------------------------------------------------------------------
// Simulation

Profile ShortProfile() {
  // 20 degC soak, ramp to 70 at 1 degC/min, long soak: 10 + 50 + 60 min.
  return ParseProfile(
      ProfileText(R"({"soak": 10}, {"ramp": 70, "rate_c_per_min": 1}, {"soak": 60})",
                  R"("name": "short", )"),
      "short.json");
}

SensorDescription QuietSensor() {
  // Noise-free thermometers and channels, for exact physics checks.
  return ParseSensor(SensorText(R"("gyro_x_rad_s": {"offset_coefficients": [1e-3, 1e-4, 2e-6],
                                     "rate_coefficients": [0.02, 1e-4],
                                     "bumps": [{"amplitude": 5e-4, "centre_c": 35, "sigma_c": 4}],
                                     "turn_on_offset": 2e-4},
                    "accel_z_m_s2": {"offset_coefficients": [9.80665, 1e-3]})"),
                     "quiet.json");
}

TEST(Simulator, ThermometersAndOffsetsFollowTheChain) {
  const Profile profile = ShortProfile();
  const SensorDescription sensor = QuietSensor();
  SimulationOptions o;
  o.rate_hz = 1.0;
  o.chain.rel_tol = 1e-10;
  o.chain.abs_tol_c = 1e-10;
  const SimulationResult r = Simulate(profile, sensor, o);
  const std::size_t n = r.log.rows();
  ASSERT_EQ(n, static_cast<std::size_t>(profile.duration_s()) + 1);
  EXPECT_FALSE(r.log.Has(Column::kGyroY));
  EXPECT_TRUE(r.log.Has(Column::kCaseTemp));
  // Late in the ramp (t = 3000 s, 40 min in), every lag has settled: the die trails the setpoint
  // by r (tau_case + tau_die) and sits q above it; the structure trails the die by r tau_s.
  // Transients left: exp(-2400/120) ~ 2e-9 of a 2.5 degC lag; integrator error ~1e-8 degC.
  const double rate = 1.0 / 60.0, q = 1.0;
  const std::size_t k = 3000;
  EXPECT_NEAR(r.setpoint_c[k], 60.0, 1e-12);
  EXPECT_NEAR(r.chamber_air_c[k], r.setpoint_c[k], 1e-12);  // no chamber-air node: follows
  EXPECT_NEAR(r.die_c[k], 60.0 - rate * (120.0 + 30.0) + q, 1e-5);
  EXPECT_NEAR(r.structure_c[k], r.die_c[k] - rate * 20.0, 1e-5);
  EXPECT_NEAR(r.structure_rate_c_per_s[k], rate, 1e-7);
  EXPECT_DOUBLE_EQ(r.log[Column::kSensorTemp][k], r.die_c[k]);  // noise-free thermometer
  // At the end of the 60 min soak everything is at setpoint + q (case: setpoint).
  const ChannelSpec& gx = *sensor.channels[0];
  EXPECT_NEAR(r.case_c[n - 1], 70.0, 1e-6);
  EXPECT_NEAR(r.structure_c[n - 1], 71.0, 1e-6);
  // The channel is the model of the STRUCTURE temperature and its rate.
  for (std::size_t i : {std::size_t{0}, std::size_t{1500}, k, n - 1})
    EXPECT_DOUBLE_EQ(r.log[Column::kGyroX][i],
                     gx.NoiseFree(r.structure_c[i], r.structure_rate_c_per_s[i], r.log.time()[i]));
  EXPECT_NEAR(r.log[Column::kGyroX][n - 1], gx.SteadyStateOffset(71.0), 1e-9);
  // During the ramp the offset differs from the steady-state curve at the die reading: the lag
  // and the dT/dt term (0.02 * rate = 3.3e-4 rad/s alone) — the effect calibration must model.
  EXPECT_GT(
      std::abs(r.log[Column::kGyroX][k] - gx.SteadyStateOffset(r.log[Column::kSensorTemp][k])),
      3e-4);
}

TEST(Simulator, TruthCurveIsTheModel) {
  const SensorDescription sensor = QuietSensor();
  const SimulationResult r = Simulate(ShortProfile(), sensor, {});
  const nlohmann::json& t = r.truth;
  EXPECT_EQ(t["format"], "thermocal.truth");
  EXPECT_EQ(t["version"], 1);
  const auto grid = t["grid_c"].get<std::vector<double>>();
  ASSERT_GT(grid.size(), 10u);
  EXPECT_DOUBLE_EQ(grid[1] - grid[0], 0.5);
  // The grid spans the structure temperatures of the run (20 + q .. 70 + q).
  EXPECT_LE(grid.front(), 21.0 + 1e-9);
  EXPECT_GE(grid.back(), 71.0 - 1e-6);
  const auto off = t["channels"]["gyro_x_rad_s"]["steady_state_offset"].get<std::vector<double>>();
  const auto rate =
      t["channels"]["gyro_x_rad_s"]["rate_coefficient_per_c_per_s"].get<std::vector<double>>();
  ASSERT_EQ(off.size(), grid.size());
  const ChannelSpec& gx = *sensor.channels[0];
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const double x = grid[i] - 25.0;
    const double poly = 1e-3 + 1e-4 * x + 2e-6 * x * x;
    const double bump = 5e-4 * std::exp(-0.5 * std::pow((grid[i] - 35.0) / 4.0, 2));
    EXPECT_NEAR(off[i], poly + bump + 2e-4, 1e-15);  // written independently of ChannelSpec
    EXPECT_DOUBLE_EQ(off[i], gx.SteadyStateOffset(grid[i]));
    EXPECT_NEAR(rate[i], 0.02 + 1e-4 * x, 1e-15);
  }
  EXPECT_DOUBLE_EQ(t["thermal"]["self_heating_c"].get<double>(), 1.0);
  EXPECT_EQ(t["thermal"]["nodes"].size(), 3u);
}

SensorDescription NoisySensor(double spike_probability) {
  return ParseSensor(
      R"({"format": "thermocal.sensor", "version": 1,
          "thermal": {"case_tau_s": 100, "die_tau_s": 20},
          "thermometers": {"sensor": {"noise_c": 0.05, "quantisation_c": 0.125},
                           "case": {"present": false}, "chamber": {"noise_c": 0.1}},
          "channels": {"gyro_z_rad_s": {"offset_coefficients": [0.001, 1e-4], "noise_sigma": 2e-3,
                                        "spikes": {"probability": )" +
          std::to_string(spike_probability) + R"(, "amplitude_sigma": 20}},
                       "accel_x_m_s2": {"offset_coefficients": [0.1], "noise_sigma": 5e-3}}})",
      "noisy.json");
}

TEST(Simulator, DeterministicPerSeed) {
  SimulationOptions o;
  o.rate_hz = 2.0;
  o.seed = 42;
  const SimulationResult a = Simulate(ShortProfile(), NoisySensor(1e-3), o);
  const SimulationResult b = Simulate(ShortProfile(), NoisySensor(1e-3), o);
  for (int c = 0; c < kNumColumns; ++c) EXPECT_EQ(a.log.columns[c], b.log.columns[c]) << c;
  EXPECT_EQ(a.truth, b.truth);
  o.seed = 43;
  const SimulationResult d = Simulate(ShortProfile(), NoisySensor(1e-3), o);
  EXPECT_NE(a.log[Column::kGyroZ], d.log[Column::kGyroZ]);
  EXPECT_EQ(a.noise_free[2], d.noise_free[2]);  // only the noise changes with the seed
  // Spikes come from their own stream: switching them off leaves the accel noise unchanged.
  o.seed = 42;
  const SimulationResult e = Simulate(ShortProfile(), NoisySensor(0.0), o);
  EXPECT_EQ(a.log[Column::kAccelX], e.log[Column::kAccelX]);
  EXPECT_FALSE(e.log.Has(Column::kCaseTemp));  // "present": false
}

TEST(Simulator, NoiseStatisticsMatchSigma) {
  SimulationOptions o;
  o.rate_hz = 10.0;  // 72001 samples
  o.seed = 7;
  const SimulationResult r = Simulate(ShortProfile(), NoisySensor(0.0), o);
  const std::size_t n = r.log.rows();
  for (auto [col, ch, sigma] :
       {std::tuple{Column::kGyroZ, 2, 2e-3}, std::tuple{Column::kAccelX, 3, 5e-3}}) {
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const double e = r.log[col][k] - r.noise_free[ch][k];
      sum += e;
      sum2 += e * e;
    }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    // Standard errors: mean sigma/sqrt(n), sd sigma/sqrt(2n); 5 standard errors (a false alarm
    // has probability < 1e-6 for a fixed seed, and the seed is fixed anyway).
    EXPECT_LT(std::abs(mean), 5.0 * sigma / std::sqrt(double(n))) << ColumnName(col);
    EXPECT_LT(std::abs(sd - sigma), 5.0 * sigma / std::sqrt(2.0 * n)) << ColumnName(col);
  }
  // Spikes: binomial count n p within 5 sqrt(n p), each exactly 20 sigma.
  const SimulationResult s = Simulate(ShortProfile(), NoisySensor(2e-3), o);
  const double expected = n * 2e-3;
  EXPECT_LT(std::abs(static_cast<double>(s.spikes[2]) - expected), 5.0 * std::sqrt(expected));
  std::size_t big = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (std::abs(s.log[Column::kGyroZ][k] - s.noise_free[2][k]) > 12.0 * 2e-3) ++big;
  EXPECT_EQ(big, s.spikes[2]);  // a spike of 20 sigma on top of < 8 sigma of noise
}

TEST(Simulator, QuantisationStepHonoured) {
  SimulationOptions o;
  o.rate_hz = 1.0;
  const SimulationResult r = Simulate(ShortProfile(), NoisySensor(0.0), o);
  const auto& s = r.log[Column::kSensorTemp];
  double sum2 = 0.0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    const double steps = s[k] / 0.125;
    ASSERT_EQ(steps, std::round(steps)) << k;  // exact multiples of 1/8 degC
    const double e = s[k] - r.die_c[k];
    sum2 += e * e;
  }
  // Noise 0.05 then quantisation 0.125: variance 0.05^2 + 0.125^2/12 (Sheppard) = 0.0038;
  // the empirical RMS over 7201 samples agrees within 10 % (standard error ~1 %).
  const double rms = std::sqrt(sum2 / s.size());
  EXPECT_NEAR(rms, std::sqrt(0.05 * 0.05 + 0.125 * 0.125 / 12.0), 0.1 * rms);
  // Without noise the error is bounded by half a step.
  SensorDescription d = NoisySensor(0.0);
  d.sensor_thermometer.noise_c = 0.0;
  const SimulationResult q = Simulate(ShortProfile(), d, o);
  for (std::size_t k = 0; k < q.log.rows(); ++k)
    ASSERT_LE(std::abs(q.log[Column::kSensorTemp][k] - q.die_c[k]), 0.0625 + 1e-12);
}

TEST(Simulator, InvalidOptionsAreRejected) {
  SimulationOptions o;
  o.rate_hz = 0.0;
  EXPECT_THROW(Simulate(ShortProfile(), QuietSensor(), o), std::invalid_argument);
  o.rate_hz = 1.0;
  o.truth_grid_step_c = -1.0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("truth_grid_step_c"), std::string::npos);
}

// --------------------------------------------------------------------------------------------
// Writer

fs::path TempDir() {
  const fs::path d =
      fs::temp_directory_path() /
      ("thermocal_sim_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
       "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(Writer, RoundTripsThroughTheReader) {
  SimulationOptions o;
  o.rate_hz = 3.0;  // times k/3: not representable, written to the microsecond
  const SimulationResult r = Simulate(ShortProfile(), NoisySensor(1e-3), o);
  const fs::path dir = TempDir();
  const std::string path = (dir / "log.csv").string();
  CsvWriteOptions w;
  w.extra_columns.push_back({"clamped", std::vector<double>(r.log.rows(), 1.0)});
  WriteCanonicalCsvFile(path, r.log, w);
  const ChamberLog back = ReadLog(path, ReadOptions{});
  ASSERT_EQ(back.rows(), r.log.rows());
  EXPECT_EQ(back.metadata.at("sensor"), "noisy");
  EXPECT_EQ(back.metadata.at("seed"), "1");
  EXPECT_EQ(back.report.unknown_columns, std::vector<std::string>{"clamped"});
  for (int c = 0; c < kNumColumns; ++c) {
    const Column col = static_cast<Column>(c);
    ASSERT_EQ(back.Has(col), r.log.Has(col)) << ColumnName(col);
    if (!back.Has(col)) continue;
    for (std::size_t k = 0; k < back.rows(); ++k) {
      const double a = r.log[col][k], b = back[col][k];
      // time: 6 decimals -> 0.5 us; values: 9 significant digits -> 5e-9 relative.
      const double tol = col == Column::kTime ? 5e-7 : 5e-9 * std::abs(a) + 1e-300;
      ASSERT_LE(std::abs(a - b), tol) << ColumnName(col) << " row " << k;
    }
  }
  std::ifstream in(path);
  std::string first, header;
  std::getline(in, first);
  EXPECT_EQ(first.rfind("# ", 0), 0u);
  while (std::getline(in, header) && header[0] == '#') {
  }
  EXPECT_EQ(header, "time_s,chamber_temp_c,sensor_temp_c,gyro_z_rad_s,accel_x_m_s2,clamped");
  fs::remove_all(dir);
}

TEST(Writer, FormatsAndRefusesBadData) {
  ChamberLog log;
  log[Column::kTime] = {0.0, 0.5, 1.0000004, 12345.123456789};
  log[Column::kSensorTemp] = {25.0, 25.001953125, -40.0, 1.0 / 3.0};
  log.metadata["note"] = "two\nlines";
  std::ostringstream out;
  WriteCanonicalCsv(out, log);
  EXPECT_EQ(out.str(),
            "# note: two lines\ntime_s,sensor_temp_c\n0,25\n0.5,25.0019531\n1,-40\n"
            "12345.123457,0.333333333\n");
  log[Column::kSensorTemp][2] = std::nan("");
  EXPECT_THROW(WriteCanonicalCsv(out, log), std::invalid_argument);
  // Nothing is left behind when writing fails.
  const fs::path dir = TempDir();
  const std::string path = (dir / "bad.csv").string();
  EXPECT_THROW(WriteCanonicalCsvFile(path, log), std::invalid_argument);
  EXPECT_TRUE(fs::is_empty(dir));
  CsvWriteOptions w;
  w.extra_columns.push_back({"time_s", {1, 2, 3, 4}});
  std::string why;
  EXPECT_FALSE(w.IsValid(&why));
  EXPECT_NE(why.find("canonical"), std::string::npos);
  fs::remove_all(dir);
}

// --------------------------------------------------------------------------------------------
// The command line

int RunThermocal(const std::string& args) {
  const std::string cmd = std::string(THERMOCAL_BINARY) + " " + args + " 2>/dev/null";
  return testing::ShellExitCode(cmd);
}

TEST(SimulateCommand, WritesLogAndTruthAndFailsCleanly) {
  const fs::path dir = TempDir();
  const std::string log = (dir / "log.csv").string(), truth = (dir / "truth.json").string();
  const std::string common = " --sensor " + kSourceDir +
                             "/data/sensors/consumer-mems.json --rate-hz 0.2 --seed 5 --out " +
                             log + " --truth " + truth;
  ASSERT_EQ(
      RunThermocal("simulate --profile " + kSourceDir + "/data/profiles/mixed-rates.json" + common),
      0);
  const ChamberLog back = ReadLog(log, ReadOptions{});
  EXPECT_GT(back.rows(), 1000u);
  EXPECT_EQ(back.metadata.at("seed"), "5");
  std::ifstream tin(truth);
  const nlohmann::json t = nlohmann::json::parse(tin);
  EXPECT_EQ(t["format"], "thermocal.truth");
  EXPECT_EQ(t["channels"].size(), 6u);
  fs::remove(log);
  fs::remove(truth);
  // A bad profile: exit 2 and no output.
  const std::string bad = (dir / "bad.json").string();
  std::ofstream(bad) << ProfileText(R"({"soak": -1})");
  EXPECT_EQ(RunThermocal("simulate --profile " + bad + common), 2);
  EXPECT_FALSE(fs::exists(log));
  EXPECT_FALSE(fs::exists(truth));
  EXPECT_EQ(RunThermocal("simulate --help"), 0);
  fs::remove_all(dir);
}

TEST(SimulateCommand, BundledSampleIsReproducible) {
  // data/README.md gives the command that regenerates data/sample/; check that it still does.
  const fs::path dir = TempDir();
  const std::string log = (dir / "standard-1hz.csv").string();
  ASSERT_EQ(
      RunThermocal("simulate --profile " + kSourceDir + "/data/profiles/standard.json --sensor " +
                   kSourceDir + "/data/sensors/consumer-mems.json --rate-hz 1 --seed 1 --out " +
                   log + " --truth " + (dir / "truth.json").string()),
      0);
  const ChamberLog fresh = ReadLog(log, ReadOptions{});
  const ChamberLog bundled = ReadLog(kSourceDir + "/data/sample/standard-1hz.csv", ReadOptions{});
  ASSERT_EQ(fresh.rows(), bundled.rows());
  // Same platform, same numbers; 1e-8 relative leaves room for a last-digit libm difference.
  for (int c = 0; c < kNumColumns; ++c) {
    ASSERT_EQ(fresh.columns[c].size(), bundled.columns[c].size()) << c;
    for (std::size_t k = 0; k < fresh.columns[c].size(); ++k)
      ASSERT_NEAR(fresh.columns[c][k], bundled.columns[c][k],
                  1e-8 * std::max(1.0, std::abs(bundled.columns[c][k])))
          << ColumnName(static_cast<Column>(c)) << " row " << k;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace thermocal::chamber
