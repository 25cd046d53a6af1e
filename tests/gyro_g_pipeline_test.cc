// The gyro g-sensitivity through `fit` and `compensate` (issue 11 item 3): a simulated
// multi-position run whose gyros feel G n (the simulator's gyro_g_sensitivity) fitted by FitLogs
// (G against the truth, the gyro offset models fitted on ω − G n), model.json round trips and
// files without the block still load; a held-out run (other soak temperatures, other
// orientations, other seed) compensated: the mean compensated gyro per static position within 2x
// of what the true model leaves, and far below the same fit without G; the auto / explicit
// refusals; the CLI (--gyro-g-sensitivity, --latitude-deg, G within 10 % through model.json).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <fmt/core.h>

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate.h"
#include "firmware_params.h"
#include "fit_pipeline.h"
#include "gyro_g_lut.h"
#include "gyro_g_pipeline.h"
#include "lut_output.h"
#include "model_io.h"
#include "triad_export.h"
#include "triad_test_util.h"
#include "validator.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using thermocal::testing::IcosahedronDirections;
using thermocal::testing::MultiPositionPlan;
using thermocal::testing::RandomDirections;
using thermocal::testing::Slurp;

// A consumer gyro's g-sensitivity: ~0.1 deg/s per g on the diagonal, cross terms a few times
// smaller (the values of tests/gyro_g_sensitivity_test.cc).
Eigen::Matrix3d TrueG() {
  Eigen::Matrix3d g;
  g << 1.5e-3, 2.0e-4, -3.0e-4, 1.0e-4, -1.2e-3, 2.5e-4, -2.0e-4, 3.0e-4, 8.0e-4;
  return g;
}

// The triad sensor with G. Its gyros' time drift is removed: a drift of 2e-5 rad/s per hour is a
// property of the run (compensate does not apply the fitted drift by default), over a held-out
// run of hours it would move every position by ~1e-4 rad/s in both the fitted and the true
// model's residuals and hide what G does.
chamber::SensorDescription GSensor() {
  chamber::SensorDescription s = thermocal::testing::TriadSensor();
  s.gyro_g_sensitivity = TrueG();
  for (int ch = 0; ch < 3; ++ch) s.channels[ch]->drift_per_hour = 0.0;
  return s;
}

chamber::SimulationResult SimulateRun(const MultiPositionPlan& plan,
                                      const chamber::SensorDescription& sensor, double rate_hz,
                                      std::uint64_t seed, const std::string& path) {
  chamber::SimulationOptions so;
  so.rate_hz = rate_hz;
  so.seed = seed;
  chamber::SimulationResult sim =
      chamber::Simulate(thermocal::testing::MultiPositionProfile(plan), sensor, so);
  sim.log.report.path = path;
  return sim;
}

// 5 soaks over -20..80 degC, 12 icosahedron orientations each, 1 min dwells at 5 Hz: a
// position's mean gyro has se 1e-3 / sqrt(300) = 5.8e-5 rad/s per axis; over 60 positions an
// element of G has sigma ~ 5.8e-5 / sqrt(60 / 3) = 1.3e-5 (under 1 % of the diagonal).
MultiPositionPlan FitPlan() {
  MultiPositionPlan plan;
  plan.soak_c = {-20.0, 5.0, 30.0, 55.0, 80.0};
  plan.directions = {IcosahedronDirections()};
  return plan;
}

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? 0.0 : std::sqrt(s / static_cast<double>(v.size()));
}

class GyroGPipeline : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sensor_ = std::make_unique<chamber::SensorDescription>(GSensor());
    run_ = std::make_unique<chamber::SimulationResult>(
        SimulateRun(FitPlan(), *sensor_, 5.0, 21, "multi.csv"));
    fit_ = std::make_unique<FitPipelineResult>(FitLogs({&run_->log}, {}, "test"));
    FitPipelineOptions off;
    off.gyro_g.mode = GyroGMode::kOff;
    fit_off_ = std::make_unique<FitPipelineResult>(FitLogs({&run_->log}, off, "test"));
  }
  static void TearDownTestSuite() {
    fit_off_.reset();
    fit_.reset();
    run_.reset();
    sensor_.reset();
  }
  static std::unique_ptr<chamber::SensorDescription> sensor_;
  static std::unique_ptr<chamber::SimulationResult> run_;
  static std::unique_ptr<FitPipelineResult> fit_, fit_off_;
};
std::unique_ptr<chamber::SensorDescription> GyroGPipeline::sensor_;
std::unique_ptr<chamber::SimulationResult> GyroGPipeline::run_;
std::unique_ptr<FitPipelineResult> GyroGPipeline::fit_, GyroGPipeline::fit_off_;

TEST_F(GyroGPipeline, FitRecoversGFromThePositions) {
  const ModelFile& m = fit_->model;
  ASSERT_TRUE(m.accel_triad);
  ASSERT_TRUE(m.gyro_g) << m.gyro_g_note;
  EXPECT_TRUE(m.gyro_g_note.empty());
  const GyroGRecord& g = *m.gyro_g;
  EXPECT_FALSE(g.model.quadratic);
  EXPECT_FALSE(g.latitude_deg);
  EXPECT_GE(g.observations, 55u);
  // The target is 10 %; sigma of an element ~1.3e-5 (FitPlan): 4 sigma per element too.
  EXPECT_LT((g.model.G() - TrueG()).norm(), 0.1 * TrueG().norm()) << g.model.G();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(g.model.G()(i, j), TrueG()(i, j), 4.0 * g.g_sigma(i, j) + 5e-6) << i << j;
      EXPECT_GT(g.g_sigma(i, j), 0.0);
      EXPECT_LT(g.g_sigma(i, j), 4e-5);
    }
  // The gyro channels are the zero-g offsets: at a soak, the description's offset minus G e_z
  // (the simulator states its offsets at z up), within 1e-4 rad/s (the offset models' own
  // accuracy on the static rows, ~2e-5, and the temperature the model sees vs the die's).
  for (double t : {5.0, 30.0, 55.0})
    for (int i = 0; i < 3; ++i) {
      const ChannelModel* c = m.Find(chamber::SensorChannel(i));
      ASSERT_TRUE(c);
      const double truth = sensor_->channels[i]->SteadyStateOffset(t) - TrueG()(i, 2);
      EXPECT_NEAR(c->model.SteadyState(t), truth, 1e-4) << t << " axis " << i;
    }
  EXPECT_FALSE(fit_off_->model.gyro_g);
  EXPECT_NE(fit_off_->model.gyro_g_note.find("--gyro-g-sensitivity off"), std::string::npos);
}

TEST_F(GyroGPipeline, ModelFileRoundTripsAndOlderFilesLoad) {
  const nlohmann::json j = ToJson(fit_->model);
  ASSERT_TRUE(j["triad"]["gyro_g_sensitivity"].is_object());
  EXPECT_EQ(j["triad"]["gyro_g_sensitivity"]["fit"], "linear");
  EXPECT_TRUE(j["triad"]["gyro_g_sensitivity"]["latitude_deg"].is_null());
  const ModelFile back = ModelFileFromJson(j, "model.json");
  ASSERT_TRUE(back.gyro_g);
  const GyroGRecord& a = *fit_->model.gyro_g;
  const GyroGRecord& b = *back.gyro_g;
  EXPECT_EQ(a.model.G(), b.model.G());
  EXPECT_EQ(a.g_sigma, b.g_sigma);
  EXPECT_EQ(a.model.coefficients, b.model.coefficients);
  EXPECT_EQ(a.model.offset_order, b.model.offset_order);
  EXPECT_EQ(a.positions.size(), b.positions.size());
  EXPECT_EQ(ToJson(back), j);  // everything else too
  // Without the block (the v2 files written before it): still read, no G.
  nlohmann::json old = j;
  old["triad"].erase("gyro_g_sensitivity");
  EXPECT_FALSE(ModelFileFromJson(old, "model.json").gyro_g);
  // A bad field names its path.
  nlohmann::json bad = j;
  bad["triad"]["gyro_g_sensitivity"]["g_rad_s_per_g"][1] = {1e-3, 2e-3};
  try {
    ModelFileFromJson(bad, "model.json");
    ADD_FAILURE() << "accepted a 3x2 G";
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("g_rad_s_per_g"), std::string::npos) << e.what();
  }
  bad = j;
  bad["triad"]["gyro_g_sensitivity"]["latitude_deg"] = 95.0;
  EXPECT_THROW(ModelFileFromJson(bad, "model.json"), chamber::InputError);
}

// Per static position of `log` (compensated), the mean compensated gyro vector: with no rate and
// no Earth rate in the simulator, all of it is calibration error (plus the mean's noise).
std::vector<double> PositionResiduals(const chamber::ChamberLog& log) {
  const chamber::PositionAnalysis pos = chamber::FindPositions(log, {});
  std::vector<double> out;
  for (const chamber::Position& p : pos.positions) {
    if (p.temp_max_c - p.temp_min_c > 0.5) continue;  // during a ramp: as the fit leaves out
    for (int i = 0; i < 3; ++i) out.push_back(p.gyro_mean[static_cast<std::size_t>(i)]);
  }
  return out;
}

// Held out: soaks at -10, 20, 45, 70 degC (between the fit's), 10 random orientations each,
// another seed, 10 Hz and 1 min dwells: a position mean has se 1e-3 / sqrt(600) = 4.1e-5 rad/s.
TEST_F(GyroGPipeline, HeldOutRunCompensatesToWhatTheTrueModelLeaves) {
  MultiPositionPlan plan;
  plan.soak_c = {-10.0, 20.0, 45.0, 70.0};
  plan.directions = {RandomDirections(10, 41), RandomDirections(10, 42), RandomDirections(10, 43),
                     RandomDirections(10, 44)};
  const chamber::SimulationResult held = SimulateRun(plan, *sensor_, 10.0, 78, "held.csv");
  const CompensationResult fitted = Compensate(fit_->model, held.log);
  const CompensationResult without = Compensate(fit_off_->model, held.log);
  EXPECT_EQ(fitted.rows_without_up, 0u);
  // The true model: the description's offset at the position's temperature (the sensor
  // thermometer's mean), minus G (n − e_z), n the truly corrected accelerometer direction.
  const chamber::PositionAnalysis pos = chamber::FindPositions(held.log, {});
  std::vector<double> ideal;
  for (const chamber::Position& p : pos.positions) {
    if (p.temp_max_c - p.temp_min_c > 0.5) continue;
    const Eigen::Vector3d a(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]);
    const double t = p.temp_mean_c;
    const Eigen::Vector3d n =
        (sensor_->AccelTriadK(t) * (a - sensor_->AccelTriadOffset(t))).normalized();
    const Eigen::Vector3d gn = TrueG() * (n - Eigen::Vector3d::UnitZ());
    for (int i = 0; i < 3; ++i)
      ideal.push_back(p.gyro_mean[static_cast<std::size_t>(i)] -
                      sensor_->channels[i]->SteadyStateOffset(t) - gn[i]);
  }
  ASSERT_GE(ideal.size(), 3u * 36u);
  const std::vector<double> e_fit = PositionResiduals(fitted.corrected);
  const std::vector<double> e_off = PositionResiduals(without.corrected);
  ASSERT_EQ(e_fit.size(), ideal.size());
  // The true model leaves the noise of the position means (4.1e-5 rad/s) and the offset models'
  // error at a temperature between the fit's soaks; the bound for the fitted one is 2x.
  EXPECT_LT(Rms(e_fit), 2.0 * Rms(ideal)) << Rms(e_fit) << " vs " << Rms(ideal);
  EXPECT_LT(Rms(ideal), 1.5e-4) << Rms(ideal);
  // Without G each position keeps G n: |G| ~ 2e-3 rad/s per g, RMS over random directions
  // ~ |G|_F / 3 = 7e-4 per axis, more than 5x the fitted model's.
  EXPECT_GT(Rms(e_off), 5.0 * Rms(e_fit)) << Rms(e_off) << " vs " << Rms(e_fit);
}

// validate: the held-out run's gyro position residuals against their noise floor (se of the
// position mean and the Earth-rate floor the model states), far below the uncompensated and the
// without-G residuals.
TEST_F(GyroGPipeline, ValidateReportsTheGyroPositionResiduals) {
  MultiPositionPlan plan;
  plan.soak_c = {-5.0, 35.0, 65.0};
  plan.directions = {RandomDirections(12, 51)};
  const chamber::SimulationResult held = SimulateRun(plan, *sensor_, 10.0, 56, "held.csv");
  Validator v(fit_->model, {});
  v.AddLog(held.log);
  const ValidationResult r = v.Finish(nullptr);
  ASSERT_TRUE(r.gyro);
  const GyroValidation& g = *r.gyro;
  EXPECT_TRUE(g.has_g);
  EXPECT_GE(g.positions.size(), 30u);
  EXPECT_NEAR(g.earth_rate_floor_rad_s, models::kEarthRateRadS / std::sqrt(3.0), 1e-12);
  // The floor per axis: se 4.1e-5 (10 Hz, 1 min) and the Earth-rate floor 4.2e-5 (no latitude;
  // the simulator has no Earth rate, so the ratio sits below 1 when the model is right: the
  // position means alone are ~0.7 of the floor, the fit's own error adds a little).
  EXPECT_LT(g.floor_ratio, 1.5) << g.residual_rms_rad_s << " vs " << g.floor_rms_rad_s;
  EXPECT_GT(g.residual_without_g_rms_rad_s, 5.0 * g.residual_rms_rad_s);
  EXPECT_GT(g.raw_residual_rms_rad_s, 10.0 * g.residual_rms_rad_s);
  const nlohmann::json j = ToJson(g);
  EXPECT_EQ(j["positions"].size(), g.positions.size());
  EXPECT_EQ(j["g_sensitivity_applied"], true);
  EXPECT_NE(GyroValidationText(g).find("gyro position residuals: "), std::string::npos);
  // The same check of the model without G: its residuals are the without-G ones.
  Validator v_off(fit_off_->model, {});
  v_off.AddLog(held.log);
  const ValidationResult r_off = v_off.Finish(nullptr);
  ASSERT_TRUE(r_off.gyro);
  EXPECT_FALSE(r_off.gyro->has_g);
  EXPECT_GT(r_off.gyro->floor_ratio, 5.0);
}

// lut: G as constants next to the gyro offset table (JSON: the same doubles; CSV: a metadata
// line), and the C header compiled: <p>_gyro_g_correction of calibrated accelerometer vectors
// against GyroGRecord::Correction within float rounding (values ~1e-3 rad/s: 1e-9).
TEST_F(GyroGPipeline, LutCarriesGAsConstantsAndTheCFunctionAppliesIt) {
  const ModelFile& m = fit_->model;
  models::LutOptions o;
  o.step_c = 5.0;
  const LutDocument doc =
      MakeLutDocument(m, "m.json", "sha", {Column::kGyroX, Column::kGyroY, Column::kGyroZ}, o, {});
  ASSERT_TRUE(doc.gyro_g);
  const GyroGRecord& g = *m.gyro_g;
  const nlohmann::ordered_json j = LutJson(doc);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      EXPECT_EQ(j["gyro_g_sensitivity"]["g_rad_s_per_g"][r][c].get<double>(), g.model.G()(r, c));
  EXPECT_NE(FormatLutCsv(doc).find("gyro_g_sensitivity"), std::string::npos);
  // Without a gyro channel in the table: no G.
  EXPECT_FALSE(MakeLutDocument(m, "m.json", "sha", {}, o, {}).gyro_g);
  thermocal::testing::TempDir dir("gyro-g-lut");
  std::ofstream(dir / "lut.h") << FormatLutCHeader(doc, {});
  std::ofstream(dir / "main.c")
      << "#include <stdio.h>\n#include \"lut.h\"\n"
         "int main(void) {\n"
         "  const float a[4][3] = {{0.f, 0.f, 9.8f}, {3.f, -5.f, 7.5f}, {-9.7f, 0.5f, 0.1f},\n"
         "                         {0.1f, 0.2f, 0.3f}};\n"
         "  int i;\n  for (i = 0; i < 4; ++i) {\n    float out[3];\n"
         "    thermocal_lut_gyro_g_correction(a[i], out);\n"
         "    printf(\"%.9g %.9g %.9g\\n\", out[0], out[1], out[2]);\n  }\n  return 0;\n}\n";
  const std::string cmd = "cd " + dir.path().string() +
                          " && cc -std=c99 -Wall -Wextra -pedantic -Werror -o prog main.c -lm > "
                          "cc.out 2>&1 && ./prog > values.txt";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << Slurp(dir / "cc.out");
  std::ifstream values(dir / "values.txt");
  const std::vector<Eigen::Vector3d> accel = {
      {0, 0, 9.8}, {3, -5, 7.5}, {-9.7, 0.5, 0.1}, {0.1, 0.2, 0.3}};
  for (std::size_t i = 0; i < accel.size(); ++i) {
    Eigen::Vector3d c;
    ASSERT_TRUE(values >> c[0] >> c[1] >> c[2]) << i;
    // The last vector is below 0.1 g: no up direction, no correction.
    const Eigen::Vector3d want =
        i == 3 ? Eigen::Vector3d::Zero() : g.Correction(accel[i].normalized());
    EXPECT_LT((c - want).cwiseAbs().maxCoeff(), 1e-9) << i << ": " << c.transpose();
  }
}

// export: PX4 and ArduPilot cannot hold G: said in the file and on stderr with its worst case.
TEST_F(GyroGPipeline, ExportSaysGIsNotCarried) {
  FirmwareParams params;
  AddGyroGNotCarried(*fit_->model.gyro_g, &params);
  ASSERT_EQ(params.notes.size(), 1u);
  ASSERT_EQ(params.warnings.size(), 1u);
  const double worst = fit_->model.gyro_g->WorstCaseRadS();
  // The largest |G n| over directions: G's largest singular value, ~1.6e-3 rad/s (0.09 deg/s).
  EXPECT_NEAR(worst, Eigen::JacobiSVD<Eigen::Matrix3d>(TrueG()).singularValues()(0), 1e-4);
  EXPECT_NE(params.notes[0].find(fmt::format("{:.3g} deg/s", worst * 180.0 / M_PI)),
            std::string::npos)
      << params.notes[0];
  EXPECT_NE(params.notes[0].find("NOT carried"), std::string::npos);
}

// Positions that do not span for G (one plane: the unit turned about x only): under auto the
// triad... is refused too, so a triad sensor turned through a great circle is no test of G's own
// refusal; instead a run whose triad spans is fitted with the gyros left out of the fitted
// channels, and the explicit mode is refused with the reason while auto says why in the note.
TEST_F(GyroGPipeline, AutoSaysWhyExplicitRefuses) {
  FitPipelineOptions no_gyro;
  no_gyro.channels = {Column::kAccelX, Column::kAccelY, Column::kAccelZ, Column::kGyroX};
  const FitPipelineResult r = FitLogs({&run_->log}, no_gyro, "test");
  EXPECT_FALSE(r.model.gyro_g);
  EXPECT_NE(r.model.gyro_g_note.find("needs gyro_x, gyro_y and gyro_z"), std::string::npos)
      << r.model.gyro_g_note;
  EXPECT_NE(
      ToJson(r.model)["triad"]["gyro_g_sensitivity_note"].get<std::string>().find("not fitted"),
      std::string::npos);
  no_gyro.gyro_g.mode = GyroGMode::kLinear;
  EXPECT_THROW(FitLogs({&run_->log}, no_gyro, "test"), models::FitError);
}

// One orientation (the unit never turned): auto fits no G and says nothing; linear is refused.
TEST(GyroGPipelineRefusal, OneOrientationHasNoG) {
  MultiPositionPlan plan;
  plan.soak_c = {0.0, 40.0};
  plan.directions = {{Eigen::Vector3d::UnitZ()}};
  const chamber::SimulationResult sim = SimulateRun(plan, GSensor(), 1.0, 3, "flat.csv");
  const FitPipelineResult r = FitLogs({&sim.log}, {}, "test");
  EXPECT_FALSE(r.model.accel_triad);
  EXPECT_FALSE(r.model.gyro_g);
  EXPECT_TRUE(r.model.gyro_g_note.empty());
  FitPipelineOptions o;
  o.gyro_g.mode = GyroGMode::kQuadratic;
  try {
    FitLogs({&sim.log}, o, "test");
    ADD_FAILURE() << "fitted G without the triad";
  } catch (const models::FitError& e) {
    EXPECT_NE(std::string(e.what()).find("needs the accelerometer triad"), std::string::npos)
        << e.what();
  }
}

// The quadratic form: a record with the five g² terms per axis through model.json's JSON (exact
// round trip) and the C header's constants and function (compiled), against Correction(n).
TEST(GyroGRecord, QuadraticTermsRoundTripAndReachTheCHeader) {
  GyroGRecord g;
  g.model.scale = models::TemperatureScale{-20.0, 80.0};
  g.model.offset_order = 1;
  g.model.quadratic = true;
  for (std::size_t i = 0; i < 3; ++i) {
    const double k = static_cast<double>(i) + 1.0;
    g.model.coefficients[i] = {1e-3 * k, -2e-4 * k};  // b(T)
    for (int j = 0; j < 3; ++j) g.model.coefficients[i].push_back(TrueG()(static_cast<int>(i), j));
    for (int q = 0; q < 5; ++q) g.model.coefficients[i].push_back(1e-5 * k * (q - 2));
    g.quadratic_sigma[i] = {1e-6, 2e-6, 3e-6, 4e-6, 5e-6};
  }
  g.g_sigma = 1e-5 * Eigen::Matrix3d::Ones();
  g.latitude_deg = 48.1;
  g.earth_rate_floor_rad_s =
      models::kEarthRateRadS * std::cos(48.1 * M_PI / 180.0) / std::sqrt(3.0);
  const nlohmann::json j = ToJson(g);
  EXPECT_EQ(j["fit"], "quadratic");
  const chamber::JsonSource src{"model.json", {}};
  const GyroGRecord back = GyroGRecordFromJson(chamber::JsonField(j, src));
  EXPECT_EQ(back.model.coefficients, g.model.coefficients);
  EXPECT_EQ(back.quadratic_sigma, g.quadratic_sigma);
  EXPECT_EQ(*back.latitude_deg, 48.1);
  EXPECT_EQ(ToJson(back), j);
  // "fit" must agree with the quadratic terms.
  nlohmann::json bad = j;
  bad["fit"] = "linear";
  EXPECT_THROW(GyroGRecordFromJson(chamber::JsonField(bad, src)), chamber::InputError);
  // The worst case: at least every |C(n)| of 5000 random directions (the 2000-point search may
  // miss the maximum by the curvature over its 0.08 rad spacing: < 1 %).
  double seen = 0;
  for (const Eigen::Vector3d& n : RandomDirections(5000, 3))
    seen = std::max(seen, g.Correction(n).norm());
  EXPECT_GT(g.WorstCaseRadS(), 0.99 * seen);
  EXPECT_LT(g.WorstCaseRadS(), seen + 1e-5);
  // The C header's function.
  std::string h = "#include <math.h>\n";
  AppendGyroGCHeader(MakeGyroGLut(g, 9.80665), "t", &h);
  thermocal::testing::TempDir dir("gyro-g-quadratic");
  std::ofstream(dir / "g.h") << h;
  std::ofstream(dir / "main.c")
      << "#include <stdio.h>\n#include \"g.h\"\n"
         "int main(void) {\n  const float a[2][3] = {{1.f, -2.f, 9.5f}, {-6.f, 7.f, -2.f}};\n"
         "  int i;\n  for (i = 0; i < 2; ++i) {\n    float out[3];\n"
         "    t_gyro_g_correction(a[i], out);\n"
         "    printf(\"%.9g %.9g %.9g\\n\", out[0], out[1], out[2]);\n  }\n  return 0;\n}\n";
  const std::string cmd = "cd " + dir.path().string() +
                          " && cc -std=c99 -Wall -Wextra -pedantic -Werror -o prog main.c -lm > "
                          "cc.out 2>&1 && ./prog > values.txt";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << Slurp(dir / "cc.out");
  std::ifstream values(dir / "values.txt");
  for (const Eigen::Vector3d& a : {Eigen::Vector3d(1, -2, 9.5), Eigen::Vector3d(-6, 7, -2)}) {
    Eigen::Vector3d c;
    ASSERT_TRUE(values >> c[0] >> c[1] >> c[2]);
    // Float rounding of values ~2e-3 rad/s: 1e-9.
    EXPECT_LT((c - g.Correction(a.normalized())).cwiseAbs().maxCoeff(), 1e-9) << c.transpose();
  }
}

struct GyroGCli : thermocal::testing::CliFixture {
  GyroGCli() : CliFixture("gyro-g-cli") {}
};

// The CLI on a small run (1 Hz): G within 10 % of the truth through model.json, the summary
// line, --latitude-deg recorded and checked, --gyro-g-sensitivity checked.
TEST_F(GyroGCli, FitWritesGAndCompensateAppliesIt) {
  MultiPositionPlan plan = FitPlan();
  plan.settle_min = 20.0;
  const chamber::SimulationResult sim = SimulateRun(plan, GSensor(), 1.0, 9, P("multi.csv"));
  chamber::WriteCanonicalCsvFile(P("multi.csv"), sim.log);
  std::string out, err;
  EXPECT_EQ(
      Run("fit " + P("multi.csv") + " --out " + P("m.json") + " --latitude-deg 91", &out, &err), 2);
  EXPECT_NE(err.find("--latitude-deg 91"), std::string::npos) << err;
  EXPECT_EQ(Run("fit " + P("multi.csv") + " --out " + P("m.json") + " --gyro-g-sensitivity cubic",
                &out, &err),
            2);
  ASSERT_EQ(
      Run("fit " + P("multi.csv") + " --out " + P("m.json") + " --latitude-deg 0", &out, &err), 0)
      << err;
  EXPECT_NE(out.find("gyro g-sensitivity (linear): "), std::string::npos) << out;
  EXPECT_NE(err.find("fitting the gyro g-sensitivity (linear)"), std::string::npos) << err;
  const nlohmann::json m = nlohmann::json::parse(Slurp(P("m.json")));
  const nlohmann::json& g = m["triad"]["gyro_g_sensitivity"];
  EXPECT_EQ(g["latitude_deg"], 0.0);
  Eigen::Matrix3d fitted;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) fitted(i, j) = g["g_rad_s_per_g"][i][j].get<double>();
  // 1 Hz, 1 min dwells: se 1.3e-4 per position, sigma of an element ~3e-5 (2 % of the diagonal).
  EXPECT_LT((fitted - TrueG()).norm(), 0.1 * TrueG().norm()) << fitted;
  ASSERT_EQ(
      Run("compensate " + P("m.json") + " " + P("multi.csv") + " --out " + P("c.csv"), &out, &err),
      0)
      << err;
  const chamber::ChamberLog c = chamber::ReadLog(P("c.csv"), {});
  // Every position's mean compensated gyro near zero: within 5 se of the mean (1.3e-4 per axis)
  // plus the fit's own error (~5e-5).
  for (double r : PositionResiduals(c)) EXPECT_LT(std::abs(r), 8e-4);
  EXPECT_LT(Rms(PositionResiduals(c)), 2.5e-4);
  ASSERT_EQ(Run("export " + P("m.json") + " --format px4 --out " + P("p.params"), &out, &err), 0)
      << err;
  EXPECT_NE(err.find("gyro g-sensitivity NOT carried"), std::string::npos) << err;
  EXPECT_NE(Slurp(P("p.params")).find("gyro g-sensitivity NOT carried"), std::string::npos);
}

}  // namespace
}  // namespace thermocal::cli
