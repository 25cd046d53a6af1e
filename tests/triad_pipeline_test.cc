// The accelerometer triad through `fit` and `compensate` (issue 11 item 5): a simulated
// multi-position run with known triad errors fitted by FitLogs (the triad record against the
// simulator's truth, no per-channel accelerometer offsets, the orientation record), model.json
// round trips (version 2) and version 1 files still load; a held-out run (other soak
// temperatures, other orientations, other seed) compensated by Compensate to the noise floor,
// far below a constant-in-temperature multi-position calibration; the refusals; the CLI
// (--gravity-m-s2, exit codes).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate.h"
#include "fit_pipeline.h"
#include "lut_output.h"
#include "model_io.h"
#include "triad_export.h"
#include "triad_test_util.h"
#include "validator.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using models::TriadParameter;
using thermocal::testing::IcosahedronDirections;
using thermocal::testing::MultiPositionPlan;
using thermocal::testing::RandomDirections;
using thermocal::testing::Slurp;

constexpr double kG = models::kStandardGravityM_S2;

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

// The fit run: 5 soaks over -20..80 degC, 12 icosahedron orientations each, 1 min dwells at
// 10 Hz (the mean of a dwell has sigma 5e-3 / sqrt(600) = 0.2 mm/s^2 per axis).
MultiPositionPlan FitPlan() {
  MultiPositionPlan plan;
  plan.soak_c = {-20.0, 5.0, 30.0, 55.0, 80.0};
  plan.directions = {IcosahedronDirections()};
  return plan;
}

FitPipelineOptions AccelOnly() {
  FitPipelineOptions o;
  o.channels = {Column::kAccelX, Column::kAccelY, Column::kAccelZ};
  return o;
}

class TriadPipeline : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sensor_ = std::make_unique<chamber::SensorDescription>(thermocal::testing::TriadSensor());
    run_ = std::make_unique<chamber::SimulationResult>(
        SimulateRun(FitPlan(), *sensor_, 10.0, 21, "multi.csv"));
    fit_ = std::make_unique<FitPipelineResult>(FitLogs({&run_->log}, AccelOnly(), "test"));
  }
  static void TearDownTestSuite() {
    fit_.reset();
    run_.reset();
    sensor_.reset();
  }
  static std::unique_ptr<chamber::SensorDescription> sensor_;
  static std::unique_ptr<chamber::SimulationResult> run_;
  static std::unique_ptr<FitPipelineResult> fit_;
};
std::unique_ptr<chamber::SensorDescription> TriadPipeline::sensor_;
std::unique_ptr<chamber::SimulationResult> TriadPipeline::run_;
std::unique_ptr<FitPipelineResult> TriadPipeline::fit_;

TEST_F(TriadPipeline, FitWritesTheTriadAndNoAccelerometerOffsets) {
  const ModelFile& m = fit_->model;
  ASSERT_TRUE(m.accel_triad);
  EXPECT_TRUE(m.channels.empty());  // accelerometer only: the triad is its model
  ASSERT_TRUE(m.orientation);
  EXPECT_EQ(m.orientation->policy, OrientationPolicy::kTriad);
  EXPECT_EQ(m.orientation->positions_used, m.orientation->positions);
  const TriadRecord& t = *m.accel_triad;
  EXPECT_EQ(t.spanning_soaks, 5);
  EXPECT_EQ(t.soaks.size(), 5u);
  EXPECT_EQ(t.gravity_m_s2, kG);
  EXPECT_EQ(t.temperature_source, TemperatureSource::kSensor);
  // 60 dwells, and the first soak's z-up settling (no ramp before it); the z-up stretches
  // holding the ramps move by more than 0.5 degC and are skipped.
  EXPECT_EQ(t.observations, 61u);
  EXPECT_EQ(t.positions.size(), 61u);
  EXPECT_EQ(t.positions_skipped, 4u);
  // Residuals at the noise floor (0.2 mm/s^2 per position): the RMS within 0.6..1.4 of it
  // (60 positions, 60 - ~20 dof: chi-square spread ~ 0.1).
  EXPECT_GT(t.residual_rms_m_s2, 0.6 * t.NoiseFloorM_S2());
  EXPECT_LT(t.residual_rms_m_s2, 1.4 * t.NoiseFloorM_S2());
  // Against the truth at each soak (the soak's mean sensor temperature): every parameter within
  // 5 of its reported sigma plus what the description's own nonlinearity within the chosen
  // orders allows (1e-5 in K, i.e. 10 ppm, 0.2 mm/s^2 in b); and the 50 ppm / 0.1 mrad.
  for (const TriadSoakRecord& s : t.soaks) {
    const Eigen::Matrix3d k_true = sensor_->AccelTriadK(s.temp_c);
    const Eigen::Vector3d b_true = sensor_->AccelTriadOffset(s.temp_c);
    const Eigen::Matrix3d k = t.model.K(s.temp_c);
    for (int p = 0; p < 6; ++p) {
      const auto [r, c] = models::kTriadKEntry[static_cast<std::size_t>(p)];
      const double sigma = t.ParameterSigma(static_cast<TriadParameter>(p), s.temp_c);
      EXPECT_NEAR(k(r, c), k_true(r, c), 5 * sigma + 1e-5) << s.temp_c << " K" << r << c;
      EXPECT_NEAR(k(r, c), k_true(r, c), p < 3 ? 50e-6 : 0.1e-3) << s.temp_c << " K" << r << c;
    }
    for (int i = 0; i < 3; ++i) {
      const double sigma = t.ParameterSigma(static_cast<TriadParameter>(6 + i), s.temp_c);
      EXPECT_NEAR(t.model.Offset(s.temp_c)[i], b_true[i], 5 * sigma + 2e-4) << s.temp_c << " " << i;
    }
  }
}

TEST_F(TriadPipeline, ModelFileRoundTripsAndOldFilesLoad) {
  const ModelFile& m = fit_->model;
  const nlohmann::json j = ToJson(m);
  EXPECT_EQ(j["version"], 2);
  ASSERT_TRUE(j["triad"].is_object());
  EXPECT_EQ(j["triad"]["accelerometer"]["parameters"]["scale_x"]["order"],
            m.accel_triad->model.layout.order[0]);
  // Through text, as a file is read.
  const ModelFile back = ModelFileFromJson(nlohmann::json::parse(j.dump()), "m.json");
  ASSERT_TRUE(back.accel_triad);
  const TriadRecord& a = *m.accel_triad;
  const TriadRecord& b = *back.accel_triad;
  EXPECT_EQ(b.model.layout.order, a.model.layout.order);
  EXPECT_EQ(b.model.coefficients, a.model.coefficients);
  EXPECT_EQ(b.model.scale.t_min_c, a.model.scale.t_min_c);
  EXPECT_EQ(b.model.scale.t_max_c, a.model.scale.t_max_c);
  EXPECT_TRUE(b.covariance.isApprox(a.covariance));
  EXPECT_EQ(b.soaks.size(), a.soaks.size());
  EXPECT_EQ(b.positions.size(), a.positions.size());
  EXPECT_EQ(b.soaks[2].estimate, a.soaks[2].estimate);
  EXPECT_EQ(back.orientation->policy, OrientationPolicy::kTriad);
  // A version 1 file (the stored golden sample model, offsets only) still loads, without triad.
  const ModelFile old =
      ReadModelFile(std::string(THERMOCAL_SOURCE_DIR) + "/tests/golden/v1/model.json");
  EXPECT_FALSE(old.accel_triad);
  EXPECT_EQ(old.channels.size(), 6u);
  // A version this thermocal does not know is refused.
  nlohmann::json v3 = j;
  v3["version"] = 3;
  EXPECT_THROW(ModelFileFromJson(v3, "m.json"), chamber::InputError);
  // A triad beside an accelerometer offset model is refused (which would be applied?).
  nlohmann::json both = nlohmann::json::parse(
      Slurp(std::string(THERMOCAL_SOURCE_DIR) + "/tests/golden/v1/model.json"));
  both["version"] = 2;
  both["triad"] = j["triad"];
  try {
    ModelFileFromJson(both, "m.json");
    FAIL() << "no refusal";
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("beside the triad"), std::string::npos) << e.what();
  }
}

// The LUT carries the nine parameters per node: the JSON and CSV values are the model's at the
// node temperatures (exactly: the same doubles, printed with round-trip precision), and the C
// header's float arrays, compiled and evaluated at the nodes, within float rounding (K entries
// to 2 float epsilons of 1, offsets to 1e-7 m/s^2 relative); its accel_correct gives K (raw - b).
TEST_F(TriadPipeline, LutCarriesTheTriadAtTheNodes) {
  const ModelFile& m = fit_->model;
  models::LutOptions o;
  o.step_c = 5.0;
  const LutDocument doc = MakeLutDocument(m, "m.json", "sha", {}, o, {});
  ASSERT_TRUE(doc.triad);
  const TriadRecord& t = *m.accel_triad;
  const nlohmann::ordered_json j = LutJson(doc);
  const auto& block = j["accelerometer_triad"]["parameters"];
  ASSERT_EQ(doc.table.temp_c.size(), static_cast<std::size_t>(doc.table.n));
  EXPECT_EQ(doc.table.t0_c, t.model.scale.t_min_c);
  EXPECT_NEAR(doc.table.to_c(), t.model.scale.t_max_c, 1e-9);
  for (int q = 0; q < models::kNumTriadParameters; ++q) {
    const auto p = static_cast<TriadParameter>(q);
    const auto& v = block[std::string(models::ToString(p))]["values"];
    ASSERT_EQ(v.size(), doc.table.temp_c.size());
    for (std::size_t i = 0; i < v.size(); ++i)
      EXPECT_EQ(v[i].get<double>(), t.model.ParameterAt(p, doc.table.temp_c[i])) << q << " " << i;
  }
  // CSV: the header names the columns, row i holds the values at node i.
  std::istringstream csv(FormatLutCsv(doc));
  std::string line;
  std::vector<std::string> rows;
  while (std::getline(csv, line))
    if (!line.empty() && line[0] != '#') rows.push_back(line);
  ASSERT_EQ(rows.size(), doc.table.temp_c.size() + 1);
  EXPECT_EQ(rows[0],
            "temp_c,accel_scale_x,accel_scale_y,accel_scale_z,accel_non_orth_xy,accel_non_orth_xz,"
            "accel_non_orth_yz,accel_offset_x,accel_offset_y,accel_offset_z");
  for (std::size_t i = 0; i < doc.table.temp_c.size(); ++i) {
    std::istringstream r(rows[i + 1]);
    std::string cell;
    std::getline(r, cell, ',');
    for (int q = 0; q < models::kNumTriadParameters; ++q) {
      std::getline(r, cell, ',');
      EXPECT_EQ(std::stod(cell),
                t.model.ParameterAt(static_cast<TriadParameter>(q), doc.table.temp_c[i]));
    }
  }
  // The C header, compiled: accel_correct at every node of a raw vector, against the model.
  thermocal::testing::TempDir dir("triad-lut");
  std::ofstream(dir / "lut.h") << FormatLutCHeader(doc, {});
  std::ofstream(dir / "main.c")
      << "#include <stdio.h>\n#include \"lut.h\"\n"
         "int main(void) {\n  int i;\n  const float raw[3] = {3.0f, -5.0f, 7.5f};\n"
         "  for (i = 0; i < THERMOCAL_LUT_N; ++i) {\n"
         "    const float t = (float)THERMOCAL_LUT_T0_C + (float)i * (float)THERMOCAL_LUT_STEP_C;\n"
         "    float out[3];\n    thermocal_lut_accel_correct(t, raw, out);\n"
         "    printf(\"%.9g %.9g %.9g\\n\", out[0], out[1], out[2]);\n  }\n  return 0;\n}\n";
  const std::string cmd = "cd " + dir.path().string() +
                          " && cc -std=c99 -Wall -Wextra -pedantic -Werror -o prog main.c > cc.out "
                          "2>&1 && ./prog > values.txt";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << Slurp(dir / "cc.out");
  std::ifstream values(dir / "values.txt");
  const Eigen::Vector3d raw(3.0, -5.0, 7.5);
  for (std::size_t i = 0; i < doc.table.temp_c.size(); ++i) {
    Eigen::Vector3d c;
    ASSERT_TRUE(values >> c[0] >> c[1] >> c[2]) << i;
    // Node temperature recomputed in float (within 1e-5 degC: a K slope of 1e-4/degC moves the
    // result by 1e-8 relative), six float operations on values of ~10: 1e-5 m/s^2.
    const Eigen::Vector3d want = t.model.Correct(doc.table.temp_c[i], raw);
    EXPECT_LT((c - want).cwiseAbs().maxCoeff(), 1e-5) << i;
  }
}

// export: the triad's b(T) exported as the accelerometer's thermal polynomial (the offsets
// within the exporter's own cubic error of b), the scale factors at the reference temperature
// as the constants each stack holds, and what cannot be carried stated with its size.
TEST_F(TriadPipeline, ExportWritesWhatEachStackHolds) {
  const ModelFile mf = WithTriadOffsets(fit_->model);
  const TriadRecord& t = *fit_->model.accel_triad;
  ASSERT_EQ(mf.channels.size(), 3u);
  for (int a = 0; a < 3; ++a)
    for (double temp : {-10.0, 30.0, 75.0})
      EXPECT_NEAR(mf.channels[static_cast<std::size_t>(a)].model.SteadyState(temp),
                  t.model.Offset(temp)[a], 1e-12);
  const std::vector<FirmwareSensor> sensors = SelectFirmwareSensors(mf, {}, "m.json");
  for (const FirmwareFormat format : {FirmwareFormat::kPx4, FirmwareFormat::kArduPilot}) {
    FirmwareParamsOptions o;
    o.format = format;
    o.instance = format == FirmwareFormat::kPx4 ? 0 : 2;
    FirmwareParams params = MakeFirmwareParams(sensors, o);
    AddTriadScaleParams(t, o, &params);
    const bool px4 = format == FirmwareFormat::kPx4;
    const double tref = px4 ? std::stod(params.values.at("TC_A0_TREF")) : 35.0;
    const std::string xs = px4 ? "CAL_ACC0_XSCALE" : "INS_ACC2SCAL_X";
    const std::string zo = px4 ? "CAL_ACC0_ZOFF" : "INS_ACC2OFFS_Z";
    // float32 text: 1e-7 relative.
    EXPECT_NEAR(std::stod(params.values.at(xs)), t.model.K(tref)(0, 0), 1e-7);
    EXPECT_NEAR(std::stod(params.values.at(zo)), t.model.Offset(tref)[2], 1e-7);
    if (!px4) {
      EXPECT_EQ(params.values.at("INS_ACC2_CALTEMP"), "35");
    }
    bool said = false;
    for (const std::string& n : params.notes)
      said = said || n.find("NOT carried") != std::string::npos;
    EXPECT_TRUE(said);
  }
  // The constant diagonal misses ~100 ppm/degC over +-50 degC (0.5 % of g: ~0.05 m/s^2) and
  // 2 mrad of non-orthogonality (0.02 m/s^2): at least 0.03 m/s^2, at most 0.15.
  const double e = ConstantScaleError(t, t.reference_temp_c);
  EXPECT_GT(e, 0.03);
  EXPECT_LT(e, 0.15);
}

// |mean of the compensated rows| - g per held-out position (the positions found on the raw log).
std::vector<double> NormErrors(const CompensationResult& c, const chamber::PositionAnalysis& pos,
                               const std::vector<models::TriadObservation>& obs) {
  std::vector<double> e;
  for (const models::TriadObservation& o : obs) {
    const chamber::Position& p = pos.positions[static_cast<std::size_t>(o.id)];
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (std::size_t r = p.begin_row; r < p.end_row; ++r)
      m += Eigen::Vector3d(c.corrected[Column::kAccelX][r], c.corrected[Column::kAccelY][r],
                           c.corrected[Column::kAccelZ][r]);
    e.push_back((m / static_cast<double>(p.end_row - p.begin_row)).norm() - kG);
  }
  return e;
}

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

// Held out: other soak temperatures (-10, 20, 45, 70), other orientations (random per soak),
// another seed. Fitted model vs the true model vs a constant-in-temperature triad (the same
// fit with every order 0: a multi-position calibration that ignores temperature) vs nothing.
TEST_F(TriadPipeline, HeldOutRunCompensatesToTheNoiseFloor) {
  MultiPositionPlan plan;
  plan.soak_c = {-10.0, 20.0, 45.0, 70.0};
  plan.directions = {RandomDirections(10, 31), RandomDirections(10, 32), RandomDirections(10, 33),
                     RandomDirections(10, 34)};
  const chamber::SimulationResult held = SimulateRun(plan, *sensor_, 10.0, 77, "held.csv");
  const chamber::PositionAnalysis pos = chamber::FindPositions(held.log, {});
  const std::vector<models::TriadObservation> obs = chamber::TriadObservations(pos, 0.5);
  ASSERT_GE(obs.size(), 36u);
  const CompensationResult fitted = Compensate(fit_->model, held.log);
  EXPECT_EQ(fitted.compensated.size(), 3u);  // the three accelerometer axes, by the triad
  FitPipelineOptions flat_options = AccelOnly();
  flat_options.triad.fit.layout = models::TriadLayout::Uniform(0);
  const CompensationResult flat =
      Compensate(FitLogs({&run_->log}, flat_options, "test").model, held.log);
  std::vector<double> ideal, raw;
  for (const models::TriadObservation& o : obs) {
    ideal.push_back(
        (sensor_->AccelTriadK(o.temp_c) * (o.accel_m_s2 - sensor_->AccelTriadOffset(o.temp_c)))
            .norm() -
        kG);
    raw.push_back(o.accel_m_s2.norm() - kG);
  }
  const double e_fit = Rms(NormErrors(fitted, pos, obs));
  const double e_flat = Rms(NormErrors(flat, pos, obs));
  // The true model leaves the noise of the position means (0.2 mm/s^2 at 10 Hz, 1 min): the
  // fitted model may add its own estimation error, the bound is 1.5x.
  EXPECT_LT(e_fit, 1.5 * Rms(ideal)) << e_fit << " vs " << Rms(ideal);
  // Scale errors of ~100 ppm/degC over +-45 degC and offset drifts of ~1 mm/s^2/degC: a
  // constant calibration is off by several mm/s^2, the raw norm by tens.
  EXPECT_GT(e_flat, 4.0 * e_fit) << e_flat << " vs " << e_fit;
  EXPECT_GT(Rms(raw), 20.0 * e_fit) << Rms(raw) << " vs " << e_fit;
}

// validate: a held-out run that repeats the 12 icosahedron placements at three other soaks
// (-5, 35, 65 degC): per position |a| - g at the noise floor of the position means, and the
// angle between the same placement at different soaks at its noise floor, where the raw
// (offset-free) vectors turn by what the scale drift and non-orthogonality do.
TEST_F(TriadPipeline, ValidateReportsNormAndAngleErrorsAgainstTheirFloors) {
  MultiPositionPlan plan;
  plan.soak_c = {-5.0, 35.0, 65.0};
  plan.directions = {IcosahedronDirections()};
  const chamber::SimulationResult held = SimulateRun(plan, *sensor_, 10.0, 55, "held.csv");
  Validator v(fit_->model, {});
  v.AddLog(held.log);
  const ValidationResult r = v.Finish(nullptr);
  ASSERT_TRUE(r.triad);
  const TriadValidation& t = *r.triad;
  EXPECT_GE(t.positions.size(), 36u);
  // 36 positions: the RMS of a unit-variance quantity within 0.7..1.3 when the model is right;
  // the fit's own error adds up to ~0.3 of the floor (the 1.5x of the issue).
  EXPECT_LT(t.floor_ratio, 1.5);
  EXPECT_GT(t.floor_ratio, 0.5);
  EXPECT_GT(t.raw_norm_error_rms_m_s2, 50.0 * t.norm_error_rms_m_s2);
  // 12 placements x 3 soak pairs.
  EXPECT_EQ(t.pairs.size(), 36u);
  EXPECT_EQ(t.pairs_other_placement, 0u);
  EXPECT_LT(t.angle_error_rms_mrad, 2.0 * t.angle_floor_rms_mrad + 0.02);
  double raw = 0;
  for (const TriadPairCheck& p : t.pairs) raw += p.raw_angle_mrad * p.raw_angle_mrad;
  EXPECT_GT(std::sqrt(raw / 36.0), 3.0 * t.angle_error_rms_mrad);
  const nlohmann::json j = ToJson(t);
  EXPECT_EQ(j["positions"].size(), t.positions.size());
  EXPECT_NE(TriadValidationText(t).find("angles between 36 same-orientation pairs"),
            std::string::npos);
}

// Refusals: positions on one great circle (z up / z down and x up / x down: no y) at every soak
// do not span; the turned-unit message carries the triad's reason (kAuto) and the FitError
// stays a FitError when the triad was asked for (kTriad).
TEST(TriadPipelineRefusal, PositionsThatDoNotSpanAreRefusedWithTheReason) {
  MultiPositionPlan plan;
  plan.soak_c = {0.0, 40.0};
  std::vector<Eigen::Vector3d> circle;
  for (int k = 0; k < 10; ++k) circle.emplace_back(std::cos(0.6 * k), 0.0, std::sin(0.6 * k));
  plan.directions = {circle};
  const chamber::SimulationResult sim =
      SimulateRun(plan, thermocal::testing::TriadSensor(), 1.0, 5, "circle.csv");
  try {
    FitLogs({&sim.log}, AccelOnly(), "test");
    FAIL() << "no refusal";
  } catch (const chamber::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("circle.csv: the unit changes orientation"), std::string::npos) << m;
    EXPECT_NE(m.find("was tried and refused: no soak's positions span the sphere"),
              std::string::npos)
        << m;
  }
  FitPipelineOptions o = AccelOnly();
  o.orientation = OrientationPolicy::kTriad;
  EXPECT_THROW(FitLogs({&sim.log}, o, "test"), models::FitError);
  // dominant still fits the offsets of the orientation with the most static rows (z up).
  o.orientation = OrientationPolicy::kDominant;
  const FitPipelineResult d = FitLogs({&sim.log}, o, "test");
  EXPECT_FALSE(d.model.accel_triad);
  EXPECT_EQ(d.model.channels.size(), 3u);
}

struct TriadCli : thermocal::testing::CliFixture {
  TriadCli() : CliFixture("triad-cli") {}
};

// The CLI end to end on a small run (1 Hz): the triad in model.json, the gyros' offsets beside
// it, --gravity-m-s2 recorded and checked, compensate's accelerometer norm near g.
TEST_F(TriadCli, FitWritesTheTriadAndCompensateAppliesIt) {
  MultiPositionPlan plan;
  plan.soak_c = {-20.0, 5.0, 30.0, 55.0, 80.0};
  plan.directions = {IcosahedronDirections()};
  plan.settle_min = 20.0;
  const chamber::SimulationResult sim =
      SimulateRun(plan, thermocal::testing::TriadSensor(), 1.0, 8, P("multi.csv"));
  chamber::WriteCanonicalCsvFile(P("multi.csv"), sim.log);
  std::string out, err;
  EXPECT_EQ(
      Run("fit " + P("multi.csv") + " --out " + P("m.json") + " --gravity-m-s2 9.95", &out, &err),
      2);
  EXPECT_NE(err.find("--gravity-m-s2 9.95: local gravity must be in 9.7 .. 9.9"), std::string::npos)
      << err;
  ASSERT_EQ(
      Run("fit " + P("multi.csv") + " --out " + P("m.json") + " --gravity-m-s2 9.8060", &out, &err),
      0)
      << err;
  EXPECT_NE(out.find("accelerometer triad: 61 positions in 5 soaks (5 spanning)"),
            std::string::npos)
      << out;
  EXPECT_NE(err.find("fitting the accelerometer triad"), std::string::npos) << err;
  const nlohmann::json m = nlohmann::json::parse(Slurp(P("m.json")));
  EXPECT_EQ(m["version"], 2);
  EXPECT_EQ(m["triad"]["accelerometer"]["gravity_m_s2"], 9.806);
  EXPECT_EQ(m["orientation"]["policy"], "triad");
  EXPECT_TRUE(m["channels"].contains("gyro_x_rad_s"));
  EXPECT_FALSE(m["channels"].contains("accel_x_m_s2"));
  ASSERT_EQ(
      Run("compensate " + P("m.json") + " " + P("multi.csv") + " --out " + P("c.csv"), &out, &err),
      0)
      << err;
  EXPECT_NE(out.find("accel_z_m_s2: sigma"), std::string::npos) << out;
  const chamber::ChamberLog c = chamber::ReadLog(P("c.csv"), {});
  const ModelFile model = ReadModelFile(P("m.json"));
  // Every held static row's |a| near the local gravity the model was fitted with: the positions'
  // means within 4 mm/s^2 (1 Hz, 1 min: the mean's sigma is 0.65 mm/s^2; the fit's own error
  // adds about as much: 4 mm/s^2 is > 4 sigma of both), whereas the raw norms are off by tens of
  // mm/s^2.
  const chamber::PositionAnalysis pos = chamber::FindPositions(c, {});
  const std::vector<models::TriadObservation> obs = chamber::TriadObservations(pos, 0.5);
  ASSERT_GE(obs.size(), 60u);
  for (const models::TriadObservation& o : obs)
    EXPECT_NEAR(o.accel_m_s2.norm(), 9.806, 4e-3) << o.temp_c;
  EXPECT_TRUE(model.accel_triad);
}

}  // namespace
}  // namespace thermocal::cli
