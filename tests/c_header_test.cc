// The C header of `thermocal lut --format c-header`, compiled with the system C compiler (`cc`, as
// C99 with -Wall -Wextra -pedantic -Werror) into a small program that evaluates the lookup at many
// temperatures, inside and beyond the table; its output must agree with the model within the
// interpolation and storage errors the header states, for float, int16 and int32 storage. The
// header must also compile as C++ (`c++ -std=c++11`).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "cli_test_util.h"
#include "model_io.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using models::OffsetModel;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("thermocal_c_header_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

int Shell(const std::string& cmd) { return testing::ShellExitCode(cmd); }

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Gyro x: a quintic with a Gaussian bump; accel z: gravity plus a cubic (large constant, to
// exercise the fixed-point scale); gyro y: a flat zero curve.
cli::ModelFile Model() {
  cli::ModelFile mf;
  mf.provenance.tool_version = "test";
  auto channel = [](chamber::Column c, std::vector<double> poly, bool bump) {
    models::OffsetTerms t;
    t.poly_order = static_cast<int>(poly.size()) - 1;
    t.rbf_count = bump ? 1 : 0;
    cli::ChannelModel cm;
    cm.channel = c;
    cm.model = OffsetModel(t, models::TemperatureScale{-20.0, 60.0});
    std::vector<double> p = poly;
    if (bump) {
      p.push_back(3e-3);
      p.push_back(35.0);
      p.push_back(2.0);
    }
    cm.model.set_parameters(p);
    cm.reference_temp_c = 20.0;
    return cm;
  };
  mf.channels = {channel(chamber::Column::kGyroX, {0.02, 5e-3, -2e-3, 1e-3, 4e-4, -2e-4}, true),
                 channel(chamber::Column::kGyroY, {0.0}, false),
                 channel(chamber::Column::kAccelZ, {-9.80665, 0.05, 0.01, -0.004}, false)};
  return mf;
}

struct Stated {
  double interp = 0, storage = 0;
};

// " *   gyro_x_rad_s: rad/s, -20 .. 60 degC, <interp>, <storage>[, scale ...]" lines.
std::map<std::string, Stated> StatedErrors(const std::string& header) {
  std::map<std::string, Stated> out;
  std::istringstream in(header);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(" *   ", 0) != 0) continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string name = line.substr(5, colon - 5);
    std::vector<std::string> fields;
    std::stringstream ls(line.substr(colon + 1));
    std::string f;
    while (std::getline(ls, f, ',')) fields.push_back(f);
    if (fields.size() < 4) continue;
    out[name] = {std::stod(fields[2]), std::stod(fields[3])};
  }
  return out;
}

void CheckHeader(const std::string& c_type) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", header = dir.path / "imu_lut.h";
  const cli::ModelFile mf = Model();
  cli::WriteModelFile(model.string(), mf);
  const std::string run = std::string(THERMOCAL_BINARY) + " lut " + model.string() + " --out " +
                          header.string() + " --format c-header --c-type " + c_type +
                          " --c-name imu_lut --max-interp-error gyro=2e-6 accel=1e-5 > " +
                          (dir.path / "lut.out").string() + " 2>&1";
  ASSERT_EQ(Shell(run), 0) << Slurp(dir.path / "lut.out");
  const std::string text = Slurp(header);
  EXPECT_NE(text.find("#ifndef IMU_LUT_H_"), std::string::npos);
  EXPECT_NE(text.find("#define IMU_LUT_T0_C"), std::string::npos);
  EXPECT_NE(text.find("#define IMU_LUT_STEP_C"), std::string::npos);
  EXPECT_NE(text.find("#define IMU_LUT_N"), std::string::npos);
  if (c_type != "float") {
    EXPECT_NE(text.find("#define IMU_LUT_ACCEL_Z_M_S2_SCALE"), std::string::npos);
    EXPECT_NE(text.find("static const " + c_type + "_t imu_lut_accel_z_m_s2[IMU_LUT_N]"),
              std::string::npos);
  } else {
    EXPECT_NE(text.find("static const float imu_lut_accel_z_m_s2[IMU_LUT_N]"), std::string::npos);
  }
  const std::map<std::string, Stated> stated = StatedErrors(text);
  ASSERT_EQ(stated.size(), 3u) << text.substr(0, 2000);

  // The evaluation program: temperatures from -30 to 70 degC (beyond both ends) in 0.01 degC.
  std::ofstream(dir.path / "main.c")
      << "#include <stdio.h>\n#include \"imu_lut.h\"\n"
         "int main(void) {\n"
         "  int k;\n"
         "  for (k = 0; k <= 10000; ++k) {\n"
         "    const float t = -30.0f + 0.01f * (float)k;\n"
         "    printf(\"%.9g %.9g %.9g %.9g\\n\", t,\n"
         "           imu_lut_gyro_x_rad_s_at(t), imu_lut_gyro_y_rad_s_at(t),\n"
         "           imu_lut_accel_z_m_s2_at(t));\n"
         "  }\n"
         "  return 0;\n"
         "}\n";
  std::ofstream(dir.path / "check.cc")
      << "#include \"imu_lut.h\"\n"
         "int main() { return imu_lut_accel_z_m_s2_at(20.0f) < 0.0f ? 0 : 1; }\n";
  const std::string d = dir.path.string();
  ASSERT_EQ(Shell("cd " + d +
                  " && cc -std=c99 -Wall -Wextra -pedantic -Werror -o prog main.c > cc.out 2>&1"),
            0)
      << Slurp(dir.path / "cc.out");
  ASSERT_EQ(
      Shell("cd " + d +
            " && c++ -std=c++11 -Wall -Wextra -pedantic -Werror -o checkcc check.cc > cxx.out "
            "2>&1 && ./checkcc"),
      0)
      << Slurp(dir.path / "cxx.out");
  ASSERT_EQ(Shell("cd " + d + " && ./prog > values.txt"), 0);

  const OffsetModel* models[3] = {&mf.Find(chamber::Column::kGyroX)->model,
                                  &mf.Find(chamber::Column::kGyroY)->model,
                                  &mf.Find(chamber::Column::kAccelZ)->model};
  const char* names[3] = {"gyro_x_rad_s", "gyro_y_rad_s", "accel_z_m_s2"};
  // Float arithmetic in the lookup: the position u = (T - T0) / h and the interpolated value are
  // rounded to float (relative FLT_EPSILON/2 each, about six operations): allow 4 FLT_EPSILON of
  // the largest value, plus the slope times 4 FLT_EPSILON of the largest |T| (80 degC).
  double max_abs[3] = {0, 0, 0}, max_slope[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k)
    for (int g = 0; g <= 8000; ++g) {
      const double t = -20.0 + 0.01 * g;
      max_abs[k] = std::max(max_abs[k], std::abs(models[k]->SteadyState(t)));
      if (g > 0)
        max_slope[k] =
            std::max(max_slope[k],
                     std::abs(models[k]->SteadyState(t) - models[k]->SteadyState(t - 0.01)) / 0.01);
    }
  std::istringstream values(Slurp(dir.path / "values.txt"));
  int lines = 0;
  double worst_ratio[3] = {0, 0, 0};
  double t, v[3];
  while (values >> t >> v[0] >> v[1] >> v[2]) {
    ++lines;
    for (int k = 0; k < 3; ++k) {
      const Stated& s = stated.at(names[k]);
      const double truth = models[k]->SteadyState(std::clamp(t, -20.0, 60.0));
      const double allowance = 4 * FLT_EPSILON * (max_abs[k] + 80.0 * max_slope[k]);
      const double tol = s.interp * 1.0001 + s.storage * 1.0001 + allowance;
      EXPECT_LE(std::abs(v[k] - truth), tol) << names[k] << " at " << t << " (" << c_type << ")";
      if (s.interp > 0)
        worst_ratio[k] = std::max(worst_ratio[k], std::abs(v[k] - truth) / s.interp);
    }
  }
  EXPECT_EQ(lines, 10001);
  // The stated interpolation errors are not vacuous: on the curved channels the table, sampled
  // every 0.01 degC (near every interval's worst point), comes close to them.
  EXPECT_GT(worst_ratio[0], 0.5) << c_type;
  EXPECT_GT(worst_ratio[2], 0.5) << c_type;
  EXPECT_LE(stated.at("gyro_x_rad_s").interp, 2e-6);
  EXPECT_LE(stated.at("accel_z_m_s2").interp, 1e-5);
  EXPECT_EQ(stated.at("gyro_y_rad_s").interp, 0.0);
  if (c_type == "int16") {
    // 9.8 m/s^2 in int16 needs a scale of 2^-11 (9.81 / 2^-11 = 20090 <= 32767): error <= 2^-12.
    EXPECT_LE(stated.at("accel_z_m_s2").storage, std::ldexp(1.0, -12));
    EXPECT_GT(stated.at("accel_z_m_s2").storage, 0.0);
  }
}

TEST(CHeader, FloatTableCompilesAndMatchesTheModel) { CheckHeader("float"); }
TEST(CHeader, Int16TableCompilesAndMatchesTheModel) { CheckHeader("int16"); }
TEST(CHeader, Int32TableCompilesAndMatchesTheModel) { CheckHeader("int32"); }

TEST(CHeader, RejectsABadPrefixWithoutWritingAFile) {
  TempDir dir;
  const fs::path model = dir.path / "model.json", header = dir.path / "x.h";
  cli::WriteModelFile(model.string(), Model());
  EXPECT_EQ(Shell(std::string(THERMOCAL_BINARY) + " lut " + model.string() + " --out " +
                  header.string() + " --format c-header --c-name 9bad > /dev/null 2>&1"),
            2);
  EXPECT_EQ(Shell(std::string(THERMOCAL_BINARY) + " lut " + model.string() + " --out " +
                  header.string() + " --format csv --c-type int16 > /dev/null 2>&1"),
            2);
  EXPECT_FALSE(fs::exists(header));
}

}  // namespace
}  // namespace thermocal
