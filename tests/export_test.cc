// `thermocal export --format px4|ardupilot`: the files written by the command are parsed here and
// evaluated with the flight stacks' formulas, written below from their documented form
// (PX4 TemperatureCompensation, ArduPilot AP_InertialSensor_tempcal.cpp; see docs/exports.md), in
// double precision and independently of thermal_models/firmware_export.h. They must agree with the
// model within the approximation error the file reports, exactly (to float32 rounding) for a
// model that is itself a cubic. Models are built with known parameters (no fit) over 0..60 degC,
// whose midpoint (30) differs from ArduPilot's fixed 35 degC reference.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "cli_test_util.h"
#include "model_io.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using chamber::Column;
using models::OffsetModel;

constexpr double kLo = 0.0, kHi = 60.0, kMid = 30.0, kHalf = 30.0;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("thermocal_export_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int RunThermocal(const std::string& args, const fs::path& dir) {
  const std::string cmd = std::string(THERMOCAL_BINARY) + " export " + args + " > " +
                          (dir / "stdout.txt").string() + " 2> " + (dir / "stderr.txt").string();
  return testing::ShellExitCode(cmd);
}

// Monomials about the midpoint, m0 + m1 u + m2 u^2 + m3 u^3 with u = T - 30, as Chebyshev
// coefficients over [0, 60]: x = u / h, x^2 = (T0 + T2) / 2, x^3 = (3 T1 + T3) / 4.
std::vector<double> CubicToChebyshev(const std::array<double, 4>& m) {
  const double h = kHalf;
  return {m[0] + m[2] * h * h / 2, m[1] * h + 3 * m[3] * h * h * h / 4, m[2] * h * h / 2,
          m[3] * h * h * h / 4};
}

// Per channel (gyro x, y, z, accel x, y, z) the cubic about 30 degC.
const std::array<std::array<double, 4>, 6> kCubics = {{
    {0.01, 2e-4, -3e-6, 5e-8},
    {-0.005, -1e-4, 2e-6, 1e-8},
    {0.002, 5e-5, 1e-6, -2e-8},
    {0.05, 1e-3, -2e-5, 1e-7},
    {-0.03, -5e-4, 1e-5, 2e-7},
    {-9.80665, 2e-3, 1e-5, -1e-7},
}};

// The cubic, or (rich) the cubic plus a quintic term and a Gaussian bump a cubic cannot follow.
cli::ModelFile Model(bool rich, const std::vector<int>& channels = {0, 1, 2, 3, 4, 5}) {
  cli::ModelFile mf;
  mf.provenance.tool_version = "test";
  for (int i : channels) {
    models::OffsetTerms t;
    t.poly_order = rich ? 5 : 3;
    t.rbf_count = rich ? 1 : 0;
    cli::ChannelModel cm;
    cm.channel = chamber::SensorChannel(i);
    cm.model = OffsetModel(t, models::TemperatureScale{kLo, kHi});
    std::vector<double> p = CubicToChebyshev(kCubics[i]);
    if (rich) {
      const double scale = std::abs(kCubics[i][1]) * kHalf;  // the linear part's size
      p.push_back(0.02 * scale);
      p.push_back(-0.01 * scale);
      p.push_back(0.05 * scale);  // weight
      p.push_back(42.0);          // centre [degC]
      p.push_back(3.0);           // width [degC]
    }
    cm.model.set_parameters(p);
    cm.reference_temp_c = kMid;
    mf.channels.push_back(cm);
  }
  return mf;
}

// Worst-case errors the file reports: "# <channel>: worst-case |firmware - model| <V> <unit> ...".
std::map<std::string, double> ReportedErrors(const std::string& text) {
  std::map<std::string, double> out;
  static constexpr std::string_view kMarker = ": worst-case |firmware - model| ";
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.starts_with("# ")) continue;
    const auto at = line.find(kMarker);
    if (at == std::string::npos) continue;
    const std::string channel = line.substr(2, at - 2);
    const bool word = !channel.empty() && std::all_of(channel.begin(), channel.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
    if (!word) continue;
    out[channel] = std::stod(line.substr(at + kMarker.size()));
  }
  return out;
}

struct Px4Param {
  double value = 0;
  int type = 0;
};

// QGroundControl parameter file: '#' comments, rows "1<TAB>1<TAB>NAME<TAB>VALUE<TAB>TYPE".
std::map<std::string, Px4Param> ParsePx4(const std::string& text) {
  std::map<std::string, Px4Param> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, '\t')) f.push_back(cell);
    EXPECT_EQ(f.size(), 5u) << line;
    if (f.size() != 5) continue;
    EXPECT_EQ(f[0], "1");
    EXPECT_EQ(f[1], "1");
    EXPECT_EQ(out.count(f[2]), 0u) << "duplicate " << f[2];
    std::size_t used = 0;
    Px4Param p;
    p.value = std::stod(f[3], &used);
    EXPECT_EQ(used, f[3].size()) << line;
    p.type = std::stoi(f[4]);
    out[f[2]] = p;
  }
  return out;
}

// ArduPilot .parm: '#' comments, rows "NAME,VALUE".
std::map<std::string, double> ParseParm(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    EXPECT_NE(comma, std::string::npos) << line;
    if (comma == std::string::npos) continue;
    const std::string name = line.substr(0, comma);
    const bool valid =
        !name.empty() && name.size() <= 16 && std::all_of(name.begin(), name.end(), [](char c) {
          return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
        });
    EXPECT_TRUE(valid) << name;
    std::size_t used = 0;
    out[name] = std::stod(line.substr(comma + 1), &used);
    EXPECT_EQ(used, line.size() - comma - 1) << line;
  }
  return out;
}

// PX4 TemperatureCompensation::_apply_corrections_3d: the offset it subtracts.
double Px4Offset(const std::map<std::string, Px4Param>& p, const std::string& pre, int axis,
                 double temp) {
  const double tmin = p.at(pre + "TMIN").value, tmax = p.at(pre + "TMAX").value;
  const double tref = p.at(pre + "TREF").value;
  const double dt = std::clamp(temp, tmin, tmax) - tref;
  auto x = [&](int k) {
    return p.at(pre + "X" + std::to_string(k) + "_" + std::to_string(axis)).value;
  };
  return x(0) + x(1) * dt + x(2) * dt * dt + x(3) * dt * dt * dt;
}

// AP_InertialSensor_TCal: p(T) = (c1 + (c2 + c3 t) t) t 1e-6, t = clamp(T, TMIN, TMAX) - 35.
double ArduPilotP(const std::map<std::string, double>& p, const std::string& pre,
                  const std::string& sensor, const std::string& axis, double temp) {
  const double t = std::clamp(temp, p.at(pre + "TMIN"), p.at(pre + "TMAX")) - 35.0;
  auto c = [&](int k) { return p.at(pre + sensor + std::to_string(k) + "_" + axis); };
  return (c(1) + (c(2) + c(3) * t) * t) * t * 1e-6;
}

const char* kNames[6] = {"gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s",
                         "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"};

// The firmware evaluates in float32: each of the ~6 operations rounds by FLT_EPSILON/2 of the
// running value, bounded by the sum of the absolute terms. The library's reported error is
// computed in float, the test here in double: allow 4 FLT_EPSILON of that sum.
double FloatAllowance(const std::array<double, 4>& x, double dt) {
  double s = 0, p = 1;
  for (int k = 0; k < 4; ++k, p *= std::abs(dt)) s += std::abs(x[k]) * p;
  return 4 * FLT_EPSILON * s;
}

void CheckPx4(bool rich) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "tc.params";
  const cli::ModelFile mf = Model(rich);
  cli::WriteModelFile(model.string(), mf);
  ASSERT_EQ(RunThermocal(model.string() + " --format px4 --out " + out.string() +
                             " --instance 1 --device-id 1310988 --accel-device-id 1310996",
                         dir.path),
            0)
      << Slurp(dir.path / "stderr.txt");
  const std::string text = Slurp(out);
  const auto p = ParsePx4(text);
  // Names and types as PX4 defines them: 2 x (ID, TMIN, TMAX, TREF, 12 coefficients) + 2 enables.
  EXPECT_EQ(p.size(), 34u);
  std::set<std::string> px4_names;
  for (const char* s : {"G", "A"}) {
    px4_names.insert(fmt::format("TC_{}_ENABLE", s));
    for (const char* f : {"ID", "TMIN", "TMAX", "TREF"})
      px4_names.insert(fmt::format("TC_{}1_{}", s, f));
    for (int k = 0; k < 4; ++k)
      for (int a = 0; a < 3; ++a) px4_names.insert(fmt::format("TC_{}1_X{}_{}", s, k, a));
  }
  for (const auto& [name, v] : p) {
    EXPECT_TRUE(px4_names.contains(name)) << name;
    const bool is_int = name.ends_with("_ID") || name.ends_with("_ENABLE");
    EXPECT_EQ(v.type, is_int ? 6 : 9) << name;
  }
  EXPECT_EQ(p.at("TC_G1_ID").value, 1310988);
  EXPECT_EQ(p.at("TC_A1_ID").value, 1310996);
  EXPECT_EQ(p.at("TC_G_ENABLE").value, 1);
  EXPECT_EQ(p.at("TC_A_ENABLE").value, 1);
  EXPECT_EQ(p.at("TC_G1_TMIN").value, kLo);
  EXPECT_EQ(p.at("TC_G1_TMAX").value, kHi);
  EXPECT_EQ(p.at("TC_G1_TREF").value, kMid);  // midpoint of the range
  const auto reported = ReportedErrors(text);
  ASSERT_EQ(reported.size(), 6u) << text;

  for (int c = 0; c < 6; ++c) {
    const bool accel = c >= 3;
    const int axis = c % 3;
    const std::string pre = accel ? "TC_A1_" : "TC_G1_";
    const OffsetModel& m = mf.Find(chamber::SensorChannel(c))->model;
    const double err = reported.at(kNames[c]);
    std::array<double, 4> x;
    for (int k = 0; k < 4; ++k)
      x[k] = p.at(pre + "X" + std::to_string(k) + "_" + std::to_string(axis)).value;
    // PX4 convention: accelerometer X0 = 0 (the accelerometer calibration supplies the constant).
    if (accel) {
      EXPECT_EQ(x[0], 0.0) << kNames[c];
    }
    if (!rich) {
      // Exact to float32 rounding (relative 2^-24 per coefficient).
      for (int k = accel ? 1 : 0; k < 4; ++k)
        EXPECT_NEAR(x[k], kCubics[c][k], 1.2e-7 * std::abs(kCubics[c][k]))
            << kNames[c] << " X" << k;
      EXPECT_LE(err, 1e-6 * std::abs(kCubics[c][1]) * kHalf) << kNames[c];
    }
    const double ref = m.SteadyState(kMid);
    for (double t = -20.0; t <= 80.0; t += 0.05) {
      const double fw = Px4Offset(p, pre, axis, t);
      const double truth = m.SteadyState(m.ClampTemperature(t));
      const double allowance = FloatAllowance(x, std::clamp(t, kLo, kHi) - kMid);
      if (accel) {
        // Shape only: |fw(T) - (b(T) - b(TREF))| <= 2 err (fw(TREF) = 0, see docs/exports.md).
        EXPECT_LE(std::abs(fw - (truth - ref)), 2 * err * 1.0001 + allowance)
            << kNames[c] << " " << t;
      } else {
        EXPECT_LE(std::abs(fw - truth), err * 1.0001 + allowance) << kNames[c] << " " << t;
      }
    }
  }
}

TEST(ExportPx4, PureCubicIsExact) { CheckPx4(false); }
TEST(ExportPx4, RichModelWithinTheReportedError) { CheckPx4(true); }

void CheckArduPilot(bool rich) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "tcal.parm";
  const cli::ModelFile mf = Model(rich);
  cli::WriteModelFile(model.string(), mf);
  ASSERT_EQ(
      RunThermocal(model.string() + " --format ardupilot --out " + out.string() + " --instance 2",
                   dir.path),
      0)
      << Slurp(dir.path / "stderr.txt");
  const std::string text = Slurp(out);
  const auto p = ParseParm(text);
  EXPECT_EQ(p.size(), 21u);  // ENABLE, TMIN, TMAX, ACC1..3 and GYR1..3 x X/Y/Z
  std::set<std::string> ap_names{"INS_TCAL2_ENABLE", "INS_TCAL2_TMIN", "INS_TCAL2_TMAX"};
  for (const char* s : {"ACC", "GYR"})
    for (int k = 1; k <= 3; ++k)
      for (const char* a : {"X", "Y", "Z"})
        ap_names.insert(fmt::format("INS_TCAL2_{}{}_{}", s, k, a));
  for (const auto& [name, v] : p) EXPECT_TRUE(ap_names.contains(name)) << name;
  EXPECT_EQ(p.at("INS_TCAL2_ENABLE"), 1);
  EXPECT_EQ(p.at("INS_TCAL2_TMIN"), kLo);
  EXPECT_EQ(p.at("INS_TCAL2_TMAX"), kHi);
  const auto reported = ReportedErrors(text);
  ASSERT_EQ(reported.size(), 6u) << text;
  const char* axes[3] = {"X", "Y", "Z"};

  for (int c = 0; c < 6; ++c) {
    const bool accel = c >= 3;
    const std::string sensor = accel ? "ACC" : "GYR", axis = axes[c % 3];
    const OffsetModel& m = mf.Find(chamber::SensorChannel(c))->model;
    const double err = reported.at(kNames[c]);
    const std::string pre = "INS_TCAL2_";
    if (!rich) {
      // The same cubic re-expanded about 35 degC (not the midpoint 30): m'_k = sum_j C(j,k) m_j
      // 5^(j-k).
      const auto& mc = kCubics[c];
      const double shifted[4] = {0, mc[1] + 2 * mc[2] * 5 + 3 * mc[3] * 25, mc[2] + 3 * mc[3] * 5,
                                 mc[3]};
      for (int k = 1; k <= 3; ++k) {
        const double stored = p.at(pre + sensor + std::to_string(k) + "_" + axis);
        EXPECT_NEAR(stored * 1e-6, shifted[k], 1.2e-7 * std::abs(shifted[k]) + 1e-18)
            << kNames[c] << " c" << k;
      }
      EXPECT_LE(err, 1e-6 * std::abs(kCubics[c][1]) * kHalf) << kNames[c];
    }
    std::array<double, 4> coeff = {0, 0, 0, 0};
    for (int k = 1; k <= 3; ++k)
      coeff[k] = p.at(pre + sensor + std::to_string(k) + "_" + axis) * 1e-6;
    // corrected = raw - p(T) + p(T_cal): the firmware removes p(T) - p(T_cal), the model says
    // b(T) - b(T_cal); they differ by e(T) - e(T_cal) for the shape error e: <= 2 err.
    for (double tcal : {5.0, 20.0, 35.0, 55.0, 70.0}) {
      for (double t = -20.0; t <= 80.0; t += 0.1) {
        const double fw =
            ArduPilotP(p, pre, sensor, axis, t) - ArduPilotP(p, pre, sensor, axis, tcal);
        const double truth =
            m.SteadyState(m.ClampTemperature(t)) - m.SteadyState(m.ClampTemperature(tcal));
        const double allowance = FloatAllowance(coeff, 35.0) * 2;
        EXPECT_LE(std::abs(fw - truth), 2 * err * 1.0001 + allowance)
            << kNames[c] << " T " << t << " Tcal " << tcal;
      }
    }
  }
}

TEST(ExportArduPilot, PureCubicIsExactAbout35C) { CheckArduPilot(false); }
TEST(ExportArduPilot, RichModelWithinTheReportedError) { CheckArduPilot(true); }

TEST(ExportArduPilot, ClampsToTheCalibratedRange) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "tcal.parm";
  cli::WriteModelFile(model.string(), Model(false));
  ASSERT_EQ(RunThermocal(model.string() + " --format ardupilot --out " + out.string(), dir.path),
            0);
  const auto p = ParseParm(Slurp(out));
  ASSERT_TRUE(p.count("INS_TCAL1_ENABLE"));  // default instance 1
  // Beyond TMAX (60) the correction is constant; below TMIN (0) too; inside it is not.
  EXPECT_EQ(ArduPilotP(p, "INS_TCAL1_", "GYR", "X", 61.0),
            ArduPilotP(p, "INS_TCAL1_", "GYR", "X", 90.0));
  EXPECT_EQ(ArduPilotP(p, "INS_TCAL1_", "ACC", "Z", -1.0),
            ArduPilotP(p, "INS_TCAL1_", "ACC", "Z", -40.0));
  EXPECT_NE(ArduPilotP(p, "INS_TCAL1_", "GYR", "X", 50.0),
            ArduPilotP(p, "INS_TCAL1_", "GYR", "X", 59.0));
  // p(35) = 0: the polynomial has no constant term about the 35 degC reference.
  EXPECT_EQ(ArduPilotP(p, "INS_TCAL1_", "GYR", "Y", 35.0), 0.0);
}

TEST(Export, WarnsAboveTheThreshold) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "tc.params";
  cli::WriteModelFile(model.string(), Model(true));
  ASSERT_EQ(RunThermocal(model.string() + " --format px4 --out " + out.string() +
                             " --device-id 7 --warn-error gyro=1e-15 accel_z_m_s2=1e-15 accel=1",
                         dir.path),
            0);
  const std::string err = Slurp(dir.path / "stderr.txt");
  EXPECT_NE(err.find("warning: gyro_x_rad_s"), std::string::npos) << err;
  EXPECT_NE(err.find("warning: accel_z_m_s2"), std::string::npos) << err;
  EXPECT_EQ(err.find("warning: accel_x_m_s2"), std::string::npos) << err;
  // A cubic model under the default threshold (1 % of the span): no warning at all.
  cli::WriteModelFile(model.string(), Model(false));
  ASSERT_EQ(RunThermocal(model.string() + " --format px4 --out " + out.string() + " --device-id 7",
                         dir.path),
            0);
  EXPECT_EQ(Slurp(dir.path / "stderr.txt").find("warning"), std::string::npos)
      << Slurp(dir.path / "stderr.txt");
}

TEST(Export, OnlyCompleteSensorsAreExported) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", out = dir.path / "tc.params";
  cli::WriteModelFile(model.string(), Model(false, {0, 1, 2}));
  ASSERT_EQ(RunThermocal(model.string() + " --format px4 --out " + out.string() + " --device-id 7",
                         dir.path),
            0);
  const auto p = ParsePx4(Slurp(out));
  EXPECT_EQ(p.size(), 17u);
  EXPECT_TRUE(p.count("TC_G_ENABLE"));
  EXPECT_FALSE(p.count("TC_A_ENABLE"));
  // ArduPilot: the accelerometer keeps zero coefficients.
  ASSERT_EQ(RunThermocal(model.string() + " --format ardupilot --out " + out.string(), dir.path),
            0);
  const auto a = ParseParm(Slurp(out));
  EXPECT_EQ(a.at("INS_TCAL1_ACC1_X"), 0.0);
  EXPECT_NE(a.at("INS_TCAL1_GYR1_X"), 0.0);
}

TEST(Export, BadInputExitsTwoAndWritesNothing) {
  TempDir dir;
  const fs::path out = dir.path / "out.params";
  const fs::path partial = dir.path / "partial.json", full = dir.path / "full.json";
  cli::WriteModelFile(partial.string(), Model(false, {0, 1, 3, 4, 5}));  // gyro z missing
  cli::WriteModelFile(full.string(), Model(false));
  std::ofstream(dir.path / "garbage.json") << "not json";
  const std::string o = " --out " + out.string();
  EXPECT_EQ(RunThermocal(partial.string() + " --format px4" + o, dir.path), 2);
  EXPECT_NE(Slurp(dir.path / "stderr.txt").find("gyro_z_rad_s"), std::string::npos);
  EXPECT_EQ(RunThermocal(partial.string() + " --format ardupilot" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal(partial.string() + " --format px4 --sensors gyro" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal((dir.path / "garbage.json").string() + " --format px4" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal((dir.path / "none.json").string() + " --format px4" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal(full.string() + " --format px4 --instance 4" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal(full.string() + " --format ardupilot --instance 0" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal(full.string() + " --format betaflight" + o, dir.path), 2);
  EXPECT_EQ(RunThermocal(full.string() + " --format px4 --warn-error gyro=abc" + o, dir.path), 2);
  EXPECT_FALSE(fs::exists(out));
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir.path)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 5u);  // partial, full, garbage, stdout, stderr: no temporary left behind
}

}  // namespace
}  // namespace thermocal
