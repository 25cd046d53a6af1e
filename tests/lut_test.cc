// Lookup tables of the steady-state offset (thermal_models/lut.h) and `thermocal lut` (CSV, JSON).
// Models are built here with known parameters (no fit): a quadratic, whose linear-interpolation
// error is known in closed form (|b''| h^2 / 8 at every interval midpoint), a cubic with dT/dt and
// drift terms (which a table must leave out), and a quintic with a narrow RBF bump.
#include "thermal_models/lut.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <nlohmann/json.hpp>

#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_util.h"
#include "model_io.h"

namespace thermocal::models {
namespace {

namespace fs = std::filesystem;

// A model of `terms` over [lo, hi] with Chebyshev coefficients `poly` (the rest of the polynomial
// zero) and the given extra parameters.
OffsetModel MakeModel(double lo, double hi, const std::vector<double>& poly, int rbf = 0,
                      bool dtdt = false, bool drift = false) {
  OffsetTerms t;
  t.poly_order = static_cast<int>(poly.size()) - 1;
  t.dtdt_order = dtdt ? 1 : -1;
  t.rbf_count = rbf;
  t.drift = drift;
  OffsetModel m(t, TemperatureScale{lo, hi}, 1000.0);
  std::vector<double> p(m.layout().size(), 0.0);
  for (std::size_t k = 0; k < poly.size(); ++k) p[m.layout().Poly(static_cast<int>(k))] = poly[k];
  if (dtdt) {
    p[m.layout().Dtdt(0)] = 0.5;
    p[m.layout().Dtdt(1)] = -0.2;
  }
  for (int i = 0; i < rbf; ++i) {
    p[m.layout().RbfWeight(i)] = 2e-3;
    p[m.layout().RbfCentre(i)] = lo + 0.6 * (hi - lo);
    p[m.layout().RbfWidth(i)] = 1.5;
  }
  if (drift) p[m.layout().Drift()] = 1e-6;
  m.set_parameters(p);
  return m;
}

// b(T) = k (T - mid)^2 over [lo, hi]: in x = (T - mid)/h, k h^2 x^2 = k h^2 (T0 + T2) / 2.
OffsetModel Quadratic(double lo, double hi, double k) {
  const double h = 0.5 * (hi - lo);
  return MakeModel(lo, hi, {0.5 * k * h * h, 0.0, 0.5 * k * h * h});
}

OffsetModel Smooth() { return MakeModel(10, 50, {0.01, 3e-3, -1e-3, 4e-4}, 0, true, true); }
OffsetModel Bumpy() { return MakeModel(10, 50, {0.01, 3e-3, -1e-3, 4e-4, 2e-4, -1e-4}, 1); }

// Interpolation error of a sampled table, checked independently of the library's checker: 400
// points per interval through LutInterpolate.
double DenseError(const OffsetModel& m, const LutTable& t, int k) {
  double worst = 0.0;
  const std::vector<double>& v = t.channels[k].offset;
  for (int i = 0; i + 1 < t.n; ++i)
    for (int j = 0; j <= 400; ++j) {
      const double temp = t.temp_c[i] + (t.temp_c[i + 1] - t.temp_c[i]) * j / 400.0;
      worst = std::max(worst, std::abs(LutInterpolate(v, t.t0_c, t.step_c, temp) -
                                       m.SteadyState(m.ClampTemperature(temp))));
    }
  return worst;
}

TEST(Lut, FixedStepSamplesTheSteadyStateCurve) {
  const OffsetModel m = Smooth();
  LutOptions o;
  o.step_c = 0.5;
  const LutTable t = SampleLut({{"gyro_x_rad_s", &m, 0.0}}, o);
  ASSERT_EQ(t.n, 81);
  EXPECT_DOUBLE_EQ(t.t0_c, 10.0);
  EXPECT_DOUBLE_EQ(t.to_c(), 50.0);
  EXPECT_FALSE(t.automatic_step);
  for (int i = 0; i < t.n; ++i) {
    EXPECT_NEAR(t.temp_c[i], 10.0 + 0.5 * i, 1e-12);
    // Steady state: dT/dt = 0 and the drift at t0, i.e. the polynomial alone (exact).
    const double x = (t.temp_c[i] - 30.0) / 20.0;
    const double poly = 0.01 + 3e-3 * x - 1e-3 * (2 * x * x - 1) + 4e-4 * (4 * x * x * x - 3 * x);
    EXPECT_NEAR(t.channels[0].offset[i], poly, 1e-15);
    EXPECT_EQ(t.channels[0].offset[i], m.SteadyState(t.temp_c[i]));
    EXPECT_FALSE(t.clamped[i]);
  }
  // The reported error is the table's own (dense check agrees to the sampling resolution, 0.1 %).
  EXPECT_NEAR(t.channels[0].interp_error, DenseError(m, t, 0), 2e-3 * DenseError(m, t, 0));
}

TEST(Lut, StepIsReducedToDivideTheRange) {
  const OffsetModel m = Smooth();
  LutOptions o;
  o.step_c = 0.3;  // 40 / 0.3 = 133.3 -> 134 intervals of 0.2985 degC
  const LutTable t = SampleLut({{"gyro_x_rad_s", &m, 0.0}}, o);
  EXPECT_EQ(t.n, 135);
  EXPECT_NEAR(t.step_c, 40.0 / 134.0, 1e-14);
  EXPECT_EQ(t.temp_c.back(), 50.0);
  EXPECT_DOUBLE_EQ(t.requested_step_c, 0.3);
}

TEST(Lut, AutomaticStepMatchesTheClosedFormOnAQuadratic) {
  // b = k (T - mid)^2: every interval's error is k h^2 / 4 at its midpoint (sampled exactly, the
  // check points include the midpoint), so the coarsest grid has N = ceil(L sqrt(k / (4 E))).
  const double k = 1e-5, length = 40.0;
  const OffsetModel m = Quadratic(10, 50, k);
  for (double bound : {3e-6, 2e-7, 5e-4}) {
    LutOptions o;
    const LutTable t = SampleLut({{"gyro_x_rad_s", &m, bound}}, o);
    const int expected = static_cast<int>(std::ceil(length * std::sqrt(k / (4 * bound))));
    EXPECT_EQ(t.n - 1, expected) << "bound " << bound;
    const double h = length / (t.n - 1);
    // The error is a difference of values of size up to k (L/2)^2 = 4e-3: rounding allows a few
    // ulps of that, 16 * 2^-52 * 4e-3 = 1.4e-17 (relative to the error itself up to 1e-10).
    EXPECT_NEAR(t.channels[0].interp_error, k * h * h / 4,
                16 * DBL_EPSILON * k * length * length / 4);
    EXPECT_LE(t.channels[0].interp_error, bound);
  }
}

TEST(Lut, AutomaticStepMeetsItsBoundAndIsTheCoarsest) {
  const OffsetModel smooth = Smooth(), bumpy = Bumpy();
  for (const OffsetModel* m : {&smooth, &bumpy}) {
    for (double bound : {1e-4, 1e-5, 1e-6, 1e-7}) {
      LutOptions o;
      const LutTable t = SampleLut({{"c", m, bound}}, o);
      ASSERT_TRUE(t.automatic_step);
      const int intervals = t.n - 1;
      // Meets the bound: the dense check (400 points per interval) may exceed the 31-point check
      // only by the sampling resolution near a peak, (1/64)^2 * 4 = 0.1 %; allow 1 %.
      EXPECT_LE(DenseError(*m, t, 0), 1.01 * bound) << "bound " << bound;
      EXPECT_LE(t.channels[0].interp_error, bound);
      // Coarsest: one interval fewer (the next coarser step of the grid) breaks the bound, even at
      // the sampled check points, hence also on the dense check.
      if (intervals > 1) {
        EXPECT_GT(LutInterpolationError(*m, 10, 50, intervals - 1, 401), bound)
            << "bound " << bound;
      }
    }
  }
  // The narrow bump needs a finer table than the smooth curve for the same bound.
  LutOptions o;
  EXPECT_GT(SampleLut({{"c", &bumpy, 1e-6}}, o).n, 2 * SampleLut({{"c", &smooth, 1e-6}}, o).n);
}

TEST(Lut, SeveralChannelsShareTheGridOfTheStrictest) {
  const OffsetModel smooth = Smooth(), bumpy = Bumpy();
  LutOptions o;
  const LutTable both = SampleLut({{"a", &smooth, 1e-5}, {"b", &bumpy, 1e-6}}, o);
  const LutTable alone = SampleLut({{"b", &bumpy, 1e-6}}, o);
  EXPECT_GE(both.n, alone.n);
  EXPECT_LE(both.channels[0].interp_error, 1e-5);
  EXPECT_LE(both.channels[1].interp_error, 1e-6);
}

TEST(Lut, RefusesPointsOutsideTheCalibratedRange) {
  const OffsetModel m = Smooth();
  LutOptions o;
  o.step_c = 1.0;
  o.from_c = 5.0;
  try {
    SampleLut({{"gyro_x_rad_s", &m, 0.0}}, o);
    FAIL() << "expected LutError";
  } catch (const LutError& e) {
    EXPECT_NE(std::string(e.what()).find("never extrapolated"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gyro_x_rad_s"), std::string::npos) << e.what();
  }
  o.from_c = 10.0;
  o.to_c = 50.5;
  EXPECT_THROW(SampleLut({{"g", &m, 0.0}}, o), LutError);
  o.to_c = 10.0;  // empty
  EXPECT_THROW(SampleLut({{"g", &m, 0.0}}, o), LutError);
  // Automatic step without a positive bound.
  LutOptions a;
  EXPECT_THROW(SampleLut({{"g", &m, 0.0}}, a), LutError);
  // No common range.
  const OffsetModel other = MakeModel(60, 80, {1.0});
  EXPECT_THROW(SampleLut({{"g", &m, 1e-3}, {"h", &other, 1e-3}}, a), LutError);
}

TEST(Lut, ClampingMarksRowsAndHoldsTheEndValue) {
  const OffsetModel m = Smooth();
  const OffsetModel narrow = MakeModel(20, 40, {0.5, 0.1});
  LutOptions o;
  o.step_c = 1.0;
  o.from_c = 0.0;
  o.to_c = 60.0;
  o.allow_clamp = true;
  const LutTable t = SampleLut({{"a", &m, 0.0}, {"b", &narrow, 0.0}}, o);
  ASSERT_EQ(t.n, 61);
  for (int i = 0; i < t.n; ++i) {
    const double temp = t.temp_c[i];
    EXPECT_EQ(t.channels[0].clamped[i], temp < 10 || temp > 50) << temp;
    EXPECT_EQ(t.channels[1].clamped[i], temp < 20 || temp > 40) << temp;
    EXPECT_EQ(t.clamped[i], temp < 20 || temp > 40) << temp;
    EXPECT_EQ(t.channels[0].offset[i], m.SteadyState(std::clamp(temp, 10.0, 50.0)));
    EXPECT_EQ(t.channels[1].offset[i], narrow.SteadyState(std::clamp(temp, 20.0, 40.0)));
  }
  EXPECT_TRUE(t.any_clamped());
  // Default range with different channel ranges: their intersection, nothing clamped.
  LutOptions d;
  d.step_c = 1.0;
  const LutTable i = SampleLut({{"a", &m, 0.0}, {"b", &narrow, 0.0}}, d);
  EXPECT_EQ(i.t0_c, 20.0);
  EXPECT_EQ(i.to_c(), 40.0);
  EXPECT_FALSE(i.any_clamped());
}

TEST(Lut, BandColumnsAreTheSteadyStateBand) {
  OffsetModel m = Bumpy();
  const int n = m.layout().size();
  Eigen::MatrixXd c = Eigen::MatrixXd::Identity(n, n) * 1e-10;
  c(0, 1) = c(1, 0) = 3e-11;
  m.set_covariance(c);
  LutOptions o;
  o.step_c = 2.0;
  o.band = true;
  const LutTable t = SampleLut({{"a", &m, 0.0}}, o);
  ASSERT_EQ(t.channels[0].lo95.size(), static_cast<std::size_t>(t.n));
  for (int i = 0; i < t.n; ++i) {
    const OffsetModel::Band b = m.SteadyStateBand95(t.temp_c[i]);
    EXPECT_EQ(t.channels[0].lo95[i], b.lower);
    EXPECT_EQ(t.channels[0].hi95[i], b.upper);
    // 1.96 sigma, and sigma >= the a0 contribution sqrt(1e-10) (T_0 = 1 everywhere).
    EXPECT_GE(b.upper - b.lower, 2 * 1.95 * 1e-5);
  }
  const OffsetModel plain = Smooth();
  EXPECT_THROW(SampleLut({{"p", &plain, 0.0}}, o), LutError);
}

TEST(FixedPoint, ScaleIsThePowerOfTwoThatFits) {
  for (FixedPointType type : {FixedPointType::kInt16, FixedPointType::kInt32}) {
    const double qmax = static_cast<double>(FixedPointMax(type));
    for (double max_abs : {9.80665, 1e-3, 0.0123, 3e-7, 32767.0}) {
      const double s = FixedPointScale(max_abs, type);
      int e = 0;
      EXPECT_EQ(std::frexp(s, &e), 0.5) << "power of two";
      EXPECT_LE(max_abs / s, qmax);
      EXPECT_GT(max_abs / s, qmax / 2) << "smallest such power";
      const FixedPointArray q = Quantise({max_abs, -max_abs, 0.3 * max_abs}, s, type);
      EXPECT_LE(q.max_error, s / 2);
      EXPECT_LE(std::abs(q.codes[0]), FixedPointMax(type));
      EXPECT_EQ(q.codes[1], -q.codes[0]);
    }
  }
  EXPECT_EQ(FixedPointScale(0.0, FixedPointType::kInt16), 1.0);
  EXPECT_THROW(Quantise({1.0}, 1e-6, FixedPointType::kInt16), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------
// The command

struct TempDir {
  fs::path path;
  TempDir() {
    path =
        fs::temp_directory_path() /
        ("thermocal_lut_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

int RunThermocal(const std::string& args, const fs::path& dir) {
  const std::string cmd = std::string(THERMOCAL_BINARY) + " " + args + " > " +
                          (dir / "stdout.txt").string() + " 2> " + (dir / "stderr.txt").string();
  return testing::ShellExitCode(cmd);
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

cli::ModelFile TwoChannelModel() {
  cli::ModelFile mf;
  mf.provenance.tool_version = "test";
  cli::ChannelModel g;
  g.channel = chamber::Column::kGyroX;
  g.model = Bumpy();
  const int n = g.model.layout().size();
  g.model.set_covariance(Eigen::MatrixXd::Identity(n, n) * 1e-10);
  g.reference_temp_c = 30;
  cli::ChannelModel a;
  a.channel = chamber::Column::kAccelZ;
  a.model = MakeModel(10, 50, {-9.8, 0.02, 0.003, -0.001});
  a.model.set_covariance(Eigen::MatrixXd::Identity(4, 4) * 1e-8);
  a.reference_temp_c = 30;
  mf.channels = {g, a};
  return mf;
}

TEST(LutCommand, CsvHasCanonicalColumnsMetadataAndModelValues) {
  TempDir dir;
  const cli::ModelFile mf = TwoChannelModel();
  const fs::path model = dir.path / "model.json", out = dir.path / "lut.csv";
  cli::WriteModelFile(model.string(), mf);
  ASSERT_EQ(RunThermocal("lut " + model.string() + " --out " + out.string() +
                             " --format csv --band --max-interp-error gyro=1e-6 accel=1e-5",
                         dir.path),
            0)
      << Slurp(dir.path / "stderr.txt");
  std::istringstream in(Slurp(out));
  std::string line, header;
  std::vector<std::vector<double>> rows;
  bool saw_sha = false, saw_range = false;
  while (std::getline(in, line)) {
    if (line.rfind("#", 0) == 0) {
      saw_sha |= line.rfind("# model_sha256: ", 0) == 0 && line.size() == 16 + 64;
      saw_range |= line.find("calibrated_range_c=10..50") != std::string::npos;
      continue;
    }
    if (header.empty()) {
      header = line;
      continue;
    }
    std::vector<double> r;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) r.push_back(std::stod(cell));
    rows.push_back(r);
  }
  EXPECT_TRUE(saw_sha);
  EXPECT_TRUE(saw_range);
  EXPECT_EQ(
      header,
      "temp_c,gyro_x_rad_s,accel_z_m_s2,gyro_x_rad_s_lo95,gyro_x_rad_s_hi95,accel_z_m_s2_lo95,"
      "accel_z_m_s2_hi95");
  ASSERT_GT(rows.size(), 10u);
  const cli::ModelFile back = cli::ReadModelFile(model.string());
  const OffsetModel& g = back.Find(chamber::Column::kGyroX)->model;
  const OffsetModel& a = back.Find(chamber::Column::kAccelZ)->model;
  std::vector<double> gv;
  for (const auto& r : rows) {
    ASSERT_EQ(r.size(), 7u);
    // Values are written with round-trip precision, temperatures with 12 digits: the model at the
    // printed temperature agrees to |b'| * 5e-11 degC, far below 1e-12.
    EXPECT_NEAR(r[1], g.SteadyState(r[0]), 1e-12);
    EXPECT_NEAR(r[2], a.SteadyState(r[0]), 1e-12);
    EXPECT_NEAR(r[3], g.SteadyStateBand95(r[0]).lower, 1e-12);
    EXPECT_NEAR(r[6], a.SteadyStateBand95(r[0]).upper, 1e-12);
    gv.push_back(r[1]);
  }
  EXPECT_EQ(rows.front()[0], 10.0);
  EXPECT_EQ(rows.back()[0], 50.0);
  // The automatic step met the gyro bound on the written table.
  LutTable t;
  t.t0_c = 10;
  t.n = static_cast<int>(rows.size());
  t.step_c = 40.0 / (t.n - 1);
  for (const auto& r : rows) t.temp_c.push_back(r[0]);
  t.channels.push_back({});
  t.channels[0].offset = gv;
  EXPECT_LE(DenseError(g, t, 0), 1.01e-6);
}

TEST(LutCommand, JsonHasFormatTagAndClampMarks) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "lut.json";
  cli::WriteModelFile(model.string(), TwoChannelModel());
  ASSERT_EQ(
      RunThermocal(
          "lut " + model.string() + " --out " + out.string() +
              " --format json --step-c 1 --from-c 5 --to-c 55 --clamp --channels gyro_x_rad_s",
          dir.path),
      0)
      << Slurp(dir.path / "stderr.txt");
  const nlohmann::json j = nlohmann::json::parse(Slurp(out));
  EXPECT_EQ(j["format"], "thermocal.lut");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["grid"]["n"], 51);
  ASSERT_EQ(j["channel_order"].size(), 1u);
  EXPECT_EQ(j["channel_order"][0], "gyro_x_rad_s");
  const auto& temps = j["temp_c"];
  const auto& clamped = j["clamped"];
  const auto& off = j["channels"]["gyro_x_rad_s"]["offset"];
  const OffsetModel g = Bumpy();
  for (std::size_t i = 0; i < temps.size(); ++i) {
    const double t = temps[i];
    EXPECT_EQ(clamped[i].get<bool>(), t < 10 || t > 50) << t;
    EXPECT_NEAR(off[i].get<double>(), g.SteadyState(std::clamp(t, 10.0, 50.0)), 1e-15);
  }
}

TEST(LutCommand, BadRequestsExitTwoAndWriteNothing) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "lut.csv";
  cli::WriteModelFile(model.string(), TwoChannelModel());
  const std::string base = model.string() + " --out " + out.string();
  // Outside the calibrated range without --clamp.
  EXPECT_EQ(RunThermocal("lut " + base + " --from-c 0 --step-c 1", dir.path), 2);
  EXPECT_NE(Slurp(dir.path / "stderr.txt").find("--clamp"), std::string::npos);
  // A channel the model does not have.
  EXPECT_EQ(RunThermocal("lut " + base + " --channels gyro_y_rad_s", dir.path), 2);
  // Band without covariance is covered in the library test; a broken model file:
  std::ofstream(dir.path / "bad.json") << "{\"format\": \"thermocal.model\", \"version\": 1";
  EXPECT_EQ(
      RunThermocal("lut " + (dir.path / "bad.json").string() + " --out " + out.string(), dir.path),
      2);
  EXPECT_EQ(RunThermocal("lut " + (dir.path / "missing.json").string() + " --out " + out.string(),
                         dir.path),
            2);
  EXPECT_EQ(RunThermocal("lut " + base + " --max-interp-error gyro=-1", dir.path), 2);
  EXPECT_EQ(RunThermocal("lut " + base + " --format xml", dir.path), 2);
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(dir.path))
    EXPECT_EQ(e.path().filename().string().find("lut.csv"), std::string::npos) << e.path();
}

}  // namespace
}  // namespace thermocal::models
