// End to end through the simulator and the thermocal binary: fit a simulated run, compare the
// steady-state curve with the truth, compensate a second run with another profile (noise floor,
// heating and cooling agree, far less hysteresis than a cubic in T), clamping marks, refusals and
// bad model files (exit 2, no output). Also the model.json round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate.h"
#include "model_inputs.h"
#include "model_io.h"
#include "profile_test_util.h"
#include "sim_hysteresis.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::Column;

constexpr double kGyroSigma = 1e-3;
constexpr double kRateHz = 0.5;

chamber::SensorDescription Sensor() {
  chamber::SensorDescription s;
  s.name = "test-imu";
  s.thermal.chamber_air_tau_s = 30;
  s.thermal.case_tau_s = 120;
  s.thermal.die_tau_s = 10;
  s.thermal.structure_tau_s = 30;  // the element lags the die thermometer: a dT/dt effect
  s.sensor_thermometer.noise_c = 0.01;
  chamber::ChannelSpec g;
  g.reference_c = 25;
  g.offset_coefficients = {2e-3, 8e-5, 1e-6, -1e-8};
  g.rate_coefficients = {0.05};
  g.noise_sigma = kGyroSigma;
  s.channels[0] = g;
  chamber::ChannelSpec a;
  a.reference_c = 25;
  a.offset_coefficients = {9.80665 + 0.05, 1e-3, 1e-5, -5e-8};
  a.rate_coefficients = {0.2};
  a.noise_sigma = 5e-3;
  s.channels[5] = a;
  return s;
}

chamber::Profile MakeProfile(double start, const std::vector<std::pair<double, double>>& steps) {
  return thermocal::testing::ProfileFromSteps(start, steps);
}

chamber::SimulationResult Simulate(const chamber::Profile& p, std::uint64_t seed) {
  chamber::SimulationOptions o;
  o.rate_hz = kRateHz;
  o.seed = seed;
  return chamber::Simulate(p, Sensor(), o);
}

struct Cli : thermocal::testing::CliFixture {
  Cli() : CliFixture("fit-cli") {}
};

const chamber::Profile& ProfileA() {
  static const chamber::Profile p =
      MakeProfile(25, {{20, 0}, {-20, 1.0}, {30, 0}, {70, 2.0}, {30, 0}, {25, 1.0}, {20, 0}});
  return p;
}
const chamber::Profile& ProfileB() {
  static const chamber::Profile p =
      MakeProfile(20, {{15, 0}, {60, 1.5}, {20, 0}, {-10, 0.5}, {20, 0}, {30, 3.0}, {15, 0}});
  return p;
}

using test_support::HysteresisStat;

TEST_F(Cli, FitAndCompensateRoundTrip) {
  const auto a = Simulate(ProfileA(), 1);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  std::string err;
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("model.json"), nullptr, &err), 0) << err;
  const ModelFile m = ReadModelFile(P("model.json"));
  ASSERT_EQ(m.channels.size(), 2u);
  const ChannelModel* g = m.Find(Column::kGyroX);
  ASSERT_NE(g, nullptr);
  EXPECT_EQ(g->temperature_source, TemperatureSource::kSensor);
  EXPECT_GE(g->model.terms().dtdt_order, 0) << g->model.terms().Label();
  EXPECT_EQ(m.provenance.inputs.size(), 1u);
  EXPECT_EQ(m.provenance.inputs[0].sha256.size(), 64u);
  EXPECT_FALSE(g->candidates.empty());

  // Steady-state curve against the truth over the calibrated range: every point within 3.5
  // standard deviations of the model's own uncertainty (its 95 % band / 1.96), and within 2 % of
  // the curve's span. (The white noise of a 4-hour run at 0.5 Hz, the die thermometer's noise and
  // the lag of the structure behind the die set that uncertainty.)
  const chamber::SensorDescription sensor = Sensor();
  const chamber::ChannelSpec& spec = *sensor.channels[0];
  double lo = 1e9, hi = -1e9, worst = 0, worst_z = 0;
  const double t_lo = g->model.scale().t_min_c + 2, t_hi = g->model.scale().t_max_c - 2;
  for (double t = t_lo; t <= t_hi; t += 0.5) {
    lo = std::min(lo, spec.SteadyStateOffset(t));
    hi = std::max(hi, spec.SteadyStateOffset(t));
  }
  for (double t = t_lo; t <= t_hi; t += 0.5) {
    const double e = std::abs(g->model.SteadyState(t) - spec.SteadyStateOffset(t));
    worst = std::max(worst, e);
    worst_z = std::max(worst_z, e / g->model.SteadyStateStdDev(t));
  }
  EXPECT_LT(worst_z, 3.5);
  EXPECT_LT(worst, 0.02 * (hi - lo)) << "span " << hi - lo;

  // A second run, other ramp rates and range: compensate through the CLI.
  const auto b = Simulate(ProfileB(), 2);
  chamber::WriteCanonicalCsvFile(P("b.csv"), b.log);
  ASSERT_EQ(Run("compensate " + P("model.json") + " " + P("b.csv") + " --out " + P("b_corr.csv"),
                nullptr, &err),
            0)
      << err;
  const chamber::ChamberLog corr = chamber::ReadLog(P("b_corr.csv"), chamber::ReadOptions{});
  ASSERT_EQ(corr.rows(), b.log.rows());
  std::vector<double> resid = corr[Column::kGyroX];
  double ss = 0;
  for (double v : resid) ss += v * v;
  // Residual at the noise floor: RMS within 10 % of the white noise (turn-on offset is 0 here).
  EXPECT_LT(std::sqrt(ss / resid.size()), 1.1 * kGyroSigma);
  const HysteresisStat h = test_support::SimHysteresis(resid, b, kGyroSigma);

  // The flight stacks' cubic in T on the same data.
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("cubic.json") +
                    " --order 3 --dtdt-order off --rbf off --drift off",
                nullptr, &err),
            0)
      << err;
  ASSERT_EQ(Run("compensate " + P("cubic.json") + " " + P("b.csv") + " --out " + P("b_cubic.csv"),
                nullptr, &err),
            0)
      << err;
  const chamber::ChamberLog cub = chamber::ReadLog(P("b_cubic.csv"), chamber::ReadOptions{});
  const HysteresisStat hc = test_support::SimHysteresis(cub[Column::kGyroX], b, kGyroSigma);
  // The cubic leaves the dT/dt hysteresis (2 d r = 2 * 0.05 * up to 0.05 degC/s): far above the
  // noise. The fitted model brings it down to the noise level of the statistic.
  EXPECT_GT(hc.max, 3 * hc.noise) << "cubic " << hc.max << " noise " << hc.noise;
  EXPECT_LT(h.max, h.noise) << "hysteresis " << h.max << " vs cubic " << hc.max;
  EXPECT_LT(h.max, 0.2 * hc.max);
  // Library path == CLI path.
  const CompensationResult lib = Compensate(m, b.log);
  for (std::size_t i = 0; i < resid.size(); i += 97)
    EXPECT_NEAR(lib.corrected[Column::kGyroX][i], resid[i],
                1e-9 * std::max(1.0, std::abs(resid[i])));
}

// A unit whose sensing structure lags its die thermometer by 5 minutes: the lag is found by the
// fit (one tau for the unit, within 20 % of the simulator's), stored in model.json, and
// compensate applies it: on a run with another profile the residual is at the noise floor and
// heating and cooling agree, where the model without the lag leaves a clear hysteresis.
TEST_F(Cli, LongStructureLagIsFittedStoredAndCompensated) {
  chamber::SensorDescription s = Sensor();
  s.thermal.structure_tau_s = 300;
  chamber::SimulationOptions so;
  so.rate_hz = 2.0;  // a denser log than the other tests: the lag is told apart by its transients
  so.seed = 7;
  const auto a = chamber::Simulate(ProfileA(), s, so);
  so.seed = 8;
  const auto b = chamber::Simulate(ProfileB(), s, so);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  chamber::WriteCanonicalCsvFile(P("b.csv"), b.log);
  std::string err;
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("lag.json"), nullptr, &err), 0) << err;
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("nolag.json") + " --structure-lag-s off",
                nullptr, &err),
            0)
      << err;
  const ModelFile m = ReadModelFile(P("lag.json"));
  const ChannelModel* g = m.Find(Column::kGyroX);
  ASSERT_NE(g, nullptr);
  EXPECT_NEAR(g->structure_tau_s, 300, 60) << g->structure_lag_note;
  EXPECT_GE(g->structure_lag_trials.size(), 10u);
  EXPECT_EQ(ReadModelFile(P("nolag.json")).Find(Column::kGyroX)->structure_tau_s, 0.0);
  for (const char* model : {"lag", "nolag"})
    ASSERT_EQ(Run(std::string("compensate ") + P(std::string(model) + ".json") + " " + P("b.csv") +
                      " --out " + P(std::string(model) + "_b.csv"),
                  nullptr, &err),
              0)
        << err;
  const auto with = chamber::ReadLog(P("lag_b.csv"), chamber::ReadOptions{});
  const auto without = chamber::ReadLog(P("nolag_b.csv"), chamber::ReadOptions{});
  double ss = 0;
  for (double v : with[Column::kGyroX]) ss += v * v;
  EXPECT_LT(std::sqrt(ss / with.rows()), 1.1 * kGyroSigma);
  const HysteresisStat h = test_support::SimHysteresis(with[Column::kGyroX], b, kGyroSigma);
  const HysteresisStat h0 = test_support::SimHysteresis(without[Column::kGyroX], b, kGyroSigma);
  EXPECT_LT(h.max, h.noise) << "with the lag " << h.max << ", without " << h0.max;
  EXPECT_GT(h0.max, 2 * h.max) << "with the lag " << h.max << ", without " << h0.max;
}

TEST_F(Cli, CompensateClampsOutsideTheCalibratedRangeAndMarksTheRows) {
  const auto a = Simulate(MakeProfile(25, {{10, 0}, {50, 2.0}, {10, 0}, {0, 2.0}, {10, 0}}), 3);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  std::string err;
  ASSERT_EQ(
      Run("fit " + P("a.csv") + " --out " + P("m.json") + " --channels gyro_x", nullptr, &err), 0)
      << err;
  const ModelFile m = ReadModelFile(P("m.json"));
  ASSERT_EQ(m.channels.size(), 1u);
  const auto b = Simulate(MakeProfile(25, {{10, 0}, {70, 2.0}, {10, 0}}), 4);
  const CompensationResult r = Compensate(m, b.log);
  ASSERT_GT(r.rows_clamped, 100u);
  const auto& mm = m.channels[0].model;
  const ModelInputs in = ComputeModelInputs(b.log, Column::kSensorTemp, m.derivative_window_s, 1);
  for (std::size_t i = 0; i < b.log.rows(); ++i) {
    const bool outside = in.temp_c[i] > mm.scale().t_max_c || in.temp_c[i] < mm.scale().t_min_c;
    ASSERT_EQ(r.clamped[i] != 0, outside) << i;
    if (outside) {
      const double expect =
          mm.Offset(std::clamp(in.temp_c[i], mm.scale().t_min_c, mm.scale().t_max_c),
                    in.dtdt_c_per_s[i], mm.time_origin_s());
      // offset = raw - corrected, to the rounding of raw (|raw| ~ 1e-2 rad/s: ulp ~ 2e-18).
      ASSERT_NEAR(b.log[Column::kGyroX][i] - r.corrected[Column::kGyroX][i], expect, 1e-15);
    }
  }
  // The CSV carries the marks in the extra column.
  chamber::WriteCanonicalCsvFile(P("b.csv"), b.log);
  ASSERT_EQ(
      Run("compensate " + P("m.json") + " " + P("b.csv") + " --out " + P("c.csv"), nullptr, &err),
      0)
      << err;
  std::ifstream in2(P("c.csv"));
  std::string line;
  while (std::getline(in2, line) && line.rfind("#", 0) == 0) {
  }
  ASSERT_NE(line.find(kClampedColumn), std::string::npos) << line;
  std::size_t marked = 0, rows = 0;
  while (std::getline(in2, line)) {
    ++rows;
    marked += line.substr(line.rfind(',') + 1) == "1";
  }
  EXPECT_EQ(rows, b.log.rows());
  EXPECT_EQ(marked, r.rows_clamped);
}

TEST_F(Cli, BadModelFilesExitTwoAndWriteNothing) {
  const auto a = Simulate(MakeProfile(25, {{10, 0}, {50, 2.0}, {10, 0}}), 5);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"{ \"format\": \"thermocal.model\", ", "not valid JSON"},
      {"{\"format\": \"thermocal.report\", \"version\": 1}",
       "/format: this is a \"thermocal.report\" document, not a \"thermocal.model\" one"},
      {"{\"format\": \"thermocal.model\", \"version\": 7}", "unsupported version 7"},
      {"[1, 2]", "expected a JSON object"},
  };
  for (const auto& [text, msg] : bad) {
    std::ofstream(P("bad.json")) << text;
    std::string err;
    EXPECT_EQ(Run("compensate " + P("bad.json") + " " + P("a.csv") + " --out " + P("out.csv"),
                  nullptr, &err),
              2);
    EXPECT_NE(err.find(msg), std::string::npos) << err;
    EXPECT_NE(err.find("bad.json"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(P("out.csv")));
  }
  // A field of the wrong type names its JSON path.
  std::string err;
  ASSERT_EQ(Run("fit " + P("a.csv") + " --out " + P("m.json") +
                    " --channels gyro_x --order 2 --dtdt-order off --rbf off --drift off",
                nullptr, &err),
            0)
      << err;
  std::ifstream in(P("m.json"));
  nlohmann::json j = nlohmann::json::parse(in);
  j["channels"]["gyro_x_rad_s"]["terms"]["poly_order"] = "three";
  std::ofstream(P("typed.json")) << j.dump();
  EXPECT_EQ(Run("compensate " + P("typed.json") + " " + P("a.csv") + " --out " + P("out.csv"),
                nullptr, &err),
            2);
  EXPECT_NE(err.find("/channels/gyro_x_rad_s/terms/poly_order: expected an integer"),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(P("out.csv")));
  EXPECT_EQ(Run("compensate " + P("missing.json") + " " + P("a.csv") + " --out " + P("out.csv"),
                nullptr, &err),
            2);
  EXPECT_FALSE(fs::exists(P("out.csv")));
}

TEST_F(Cli, FitRefusalsExitTwoWithTheReason) {
  // One ramp at one rate: only the start transient of the simulated chain varies the rate, so a
  // dT/dt term of order 1 is hardly determined. Asked for, it is fitted as the user's decision
  // (an exactly constant rate, a singular design, is refused: offset_fit_test), with a warning
  // where the data do not determine it (accel_z: d1 within 2 standard errors of 0).
  const auto a = Simulate(MakeProfile(-20, {{70, 1.0}}), 6);
  chamber::WriteCanonicalCsvFile(P("a.csv"), a.log);
  std::string err;
  EXPECT_EQ(Run("fit " + P("a.csv") + " --out " + P("m.json") + " --dtdt-order 1", nullptr, &err),
            0);
  EXPECT_NE(err.find("thermocal: warning: accel_z_m_s2: the highest dT/dt coefficient d1 = "),
            std::string::npos)
      << err;
  EXPECT_NE(err.find("thermocal: warning: accel_z_m_s2: fitted as requested: condition number"),
            std::string::npos)
      << err;
  ASSERT_TRUE(fs::exists(P("m.json")));
  EXPECT_GE(ReadModelFile(P("m.json")).Find(Column::kAccelZ)->warnings.size(), 2u);
  fs::remove(P("m.json"));
  EXPECT_EQ(Run("fit " + P("a.csv") + " --out " + P("m.json") + " --order 11", nullptr, &err), 2);
  EXPECT_FALSE(fs::exists(P("m.json")));
  EXPECT_EQ(Run("fit " + P("a.csv") + " --out " + P("m.json") + " --loss bogus", nullptr, &err), 2);
  EXPECT_NE(err.find("--loss: 'bogus': expected none, huber or cauchy"), std::string::npos) << err;
}

TEST(ModelIo, JsonRoundTripKeepsEverything) {
  ModelFile m;
  m.provenance = {"0.1.0",
                  "thermocal fit a.csv --out m.json",
                  "2026-12-13T00:00:00Z",
                  {{"a.csv", std::string(64, 'a'), 100, 2, 95, 3}}};
  ChannelModel c;
  c.channel = Column::kAccelY;
  c.temperature_source = TemperatureSource::kCase;
  c.model = models::OffsetModel(models::OffsetTerms{3, 1, 1, true},
                                models::TemperatureScale{-10, 60}, 123.0);
  std::vector<double> p(c.model.layout().size());
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = 0.1 * (i + 1);
  c.model.set_parameters(p);
  c.model.set_covariance(Eigen::MatrixXd::Identity(p.size(), p.size()) * 1e-6);
  c.reference_temp_c = 25;
  c.segments = {{0, 1, models::Branch::kHeating, 50, 1e-4}};
  c.candidates = {{models::OffsetTerms{3, 1, 1, true}, 2e-4, true, ""},
                  {models::OffsetTerms{2, -1, 0, false}, std::nan(""), false, "ill-conditioned"}};
  c.excluded = {"drift term left out: ..."};
  c.structure_tau_s = 287.5;
  c.structure_lag_note = "structure lag 287.5 s kept (...)";
  c.structure_lag_trials = {{0.0, 3e-4, "poly3+dtdt0"}, {287.5, 2e-4, "poly3+dtdt0"}};
  m.channels.push_back(c);
  const ModelFile back = ModelFileFromJson(ToJson(m), "mem");
  ASSERT_EQ(back.channels.size(), 1u);
  const ChannelModel& b = back.channels[0];
  EXPECT_EQ(b.channel, Column::kAccelY);
  EXPECT_EQ(b.temperature_source, TemperatureSource::kCase);
  EXPECT_EQ(b.model.terms(), c.model.terms());
  EXPECT_EQ(b.model.parameters(), c.model.parameters());
  EXPECT_EQ(b.model.covariance(), c.model.covariance());
  EXPECT_EQ(b.model.time_origin_s(), 123.0);
  EXPECT_TRUE(std::isnan(b.candidates[1].cv_rms));
  EXPECT_EQ(b.candidates[1].note, "ill-conditioned");
  EXPECT_EQ(b.segments[0].kind, models::Branch::kHeating);
  EXPECT_EQ(b.structure_tau_s, 287.5);
  EXPECT_EQ(b.structure_lag_note, c.structure_lag_note);
  ASSERT_EQ(b.structure_lag_trials.size(), 2u);
  EXPECT_EQ(b.structure_lag_trials[1].tau_s, 287.5);
  EXPECT_EQ(b.structure_lag_trials[1].terms, "poly3+dtdt0");
  EXPECT_EQ(back.provenance.inputs[0].rows_rejected_motion, 3u);
  EXPECT_EQ(ToJson(back).dump(), ToJson(m).dump());
  // A lag source needs the lag block.
  nlohmann::json j = ToJson(m);
  j["channels"]["accel_y_m_s2"]["temperature_source"] = "lag";
  try {
    ModelFileFromJson(j, "mem");
    FAIL();
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("needs the top-level \"lag\" block"), std::string::npos)
        << e.what();
  }
  // The embedded lag block is a whole lag document, read and checked with the model.
  LagDocument lag;
  lag.model.tau_s = {100.0};
  lag.names = {"tau_0_s", "self_heating_c"};
  lag.values = {100.0, 0.0};
  lag.std_errors = {1.0, 0.01};
  lag.covariance = {{1.0, 0.0}, {0.0, 1e-4}};
  j["lag"] = {{"path", "lag.json"}, {"sha256", ""}, {"model", {{"format", "thermocal.lag"}}}};
  EXPECT_THROW(ModelFileFromJson(j, "mem"), chamber::InputError);
  j["lag"]["model"] = ToJson(lag);
  EXPECT_EQ(ModelFileFromJson(j, "mem").lag->model.model.tau_s, std::vector<double>{100.0});
}

}  // namespace
}  // namespace thermocal::cli
