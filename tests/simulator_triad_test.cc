// The simulator's accelerometer triad errors (chamber/simulator.h): scale-factor errors and
// non-orthogonality against temperature in the sensor description, their parsing and round trip,
// the errors they refuse, the measurement raw = M(T) g up + b against the noise-free outputs, the
// truth block, and that explicit zeros change nothing.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Dense>

#include <cmath>
#include <string>

#include "chamber/input_error.h"
#include "chamber/simulator.h"
#include "triad_test_util.h"

namespace thermocal::chamber {
namespace {

const std::string kSensorPath =
    std::string(THERMOCAL_SOURCE_DIR) + "/data/sensors/consumer-mems.json";

nlohmann::json BaseSensor() { return ToJson(LoadSensor(kSensorPath)); }

SensorDescription Parse(const nlohmann::json& j) { return ParseSensor(j.dump(), "test-sensor"); }

std::string ParseError(const nlohmann::json& j) {
  try {
    Parse(j);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(SimulatorTriad, DescriptionsParseAndRoundTrip) {
  nlohmann::json j = BaseSensor();
  j["channels"]["accel_x_m_s2"]["scale_error_coefficients"] = {2e-3, 1e-4};
  j["accelerometer_axes"] = {{"reference_c", 20.0},
                             {"non_orthogonality_rad", {{"xy", {1e-3}}, {"yz", {-2e-3, 1e-5}}}}};
  const SensorDescription s = Parse(j);
  EXPECT_TRUE(s.HasAccelTriadErrors());
  EXPECT_EQ(s.channels[3]->scale_error_coefficients, (std::vector<double>{2e-3, 1e-4}));
  EXPECT_DOUBLE_EQ(s.channels[3]->ScaleError(35.0), 2e-3 + 1e-4 * 10.0);
  EXPECT_DOUBLE_EQ(s.accel_axes.Angles(30.0)[2], -2e-3 + 1e-5 * 10.0);
  EXPECT_EQ(s.accel_axes.xz_rad.size(), 0u);
  const SensorDescription back = Parse(ToJson(s));
  EXPECT_EQ(back.channels[3]->scale_error_coefficients, s.channels[3]->scale_error_coefficients);
  EXPECT_EQ(back.accel_axes.yz_rad, s.accel_axes.yz_rad);
  EXPECT_EQ(back.accel_axes.reference_c, 20.0);
  // Without triad errors the description's JSON has neither key (documents stay as they were).
  const nlohmann::json plain = ToJson(LoadSensor(kSensorPath));
  EXPECT_FALSE(plain.contains("accelerometer_axes"));
  EXPECT_FALSE(plain["channels"]["accel_x_m_s2"].contains("scale_error_coefficients"));
}

TEST(SimulatorTriad, RefusesTriadErrorsItCannotSimulate) {
  // Gyro scale-factor errors are simulated (the gyro scale model) and need the three gyros.
  nlohmann::json gyro = BaseSensor();
  gyro["channels"]["gyro_x_rad_s"]["scale_error_coefficients"] = {1e-3};
  gyro["channels"].erase("gyro_y_rad_s");
  EXPECT_NE(ParseError(gyro).find("gyro_y_rad_s is missing"), std::string::npos)
      << ParseError(gyro);
  nlohmann::json missing = BaseSensor();
  missing["channels"].erase("accel_y_m_s2");
  missing["accelerometer_axes"] = {{"non_orthogonality_rad", {{"xy", {1e-3}}}}};
  EXPECT_NE(ParseError(missing).find("accel_y_m_s2 is missing"), std::string::npos)
      << ParseError(missing);
  nlohmann::json typo = BaseSensor();
  typo["accelerometer_axes"] = {{"non_orthogonality_rad", {{"zx", {1e-3}}}}};
  EXPECT_NE(ParseError(typo).find("zx"), std::string::npos) << ParseError(typo);
}

// The noise-free accelerometer outputs are M(T_s) g up + b(T_s) at every sample of a dwell, M =
// diag(1 + scale error) U, and the truth's K = M^-1 is upper-triangular.
TEST(SimulatorTriad, MeasurementAppliesScaleAndAxesAndTheTruthHoldsThem) {
  const SensorDescription s = testing::TriadSensor();
  testing::MultiPositionPlan plan;
  plan.soak_c = {10.0, 50.0};
  plan.directions = {
      {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(1, 1, 1).normalized()}};
  plan.settle_min = 5.0;
  SimulationOptions so;
  so.rate_hz = 1.0;
  const Profile p = testing::MultiPositionProfile(plan);
  const SimulationResult r = Simulate(p, s, so);
  std::size_t checked = 0;
  for (std::size_t k = 0; k < r.log.time().size(); k += 7) {
    Eigen::Vector3d rate;
    const Eigen::Vector3d up = p.AttitudeAt(r.log.time()[k], &rate).Up();
    const double t = r.structure_c[k];
    Eigen::Vector3d expected = s.AccelAxesMatrix(t) * (kStandardGravity * up);
    for (int i = 0; i < 3; ++i)
      expected[i] += s.channels[3 + i]->NoiseFree(t, r.structure_rate_c_per_s[k], r.log.time()[k]) -
                     (i == 2 ? kStandardGravity : 0.0);
    for (int i = 0; i < 3; ++i)
      EXPECT_NEAR(r.noise_free[3 + i][k], expected[i], 1e-12) << k << " " << i;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  // The scale error is real: along +x at 50 degC the x reading is (1 + 2e-3 + 1e-4 * 25 +
  // 5e-7 * 25^2) g times the x axis' cosine to the frame's x, sqrt(1 - sin^2 xy - sin^2 xz).
  const Eigen::Matrix3d m = s.AccelAxesMatrix(50.0);
  const double sxy = std::sin(2e-3 + 1e-5 * 25), sxz = std::sin(-1.5e-3);
  EXPECT_NEAR(m(0, 0), (1.0 + 2e-3 + 1e-4 * 25 + 5e-7 * 625) * std::sqrt(1 - sxy * sxy - sxz * sxz),
              1e-15);
  EXPECT_NEAR(m(0, 1), (1.0 + 2e-3 + 1e-4 * 25 + 5e-7 * 625) * sxy, 1e-15);
  const Eigen::Matrix3d k = s.AccelTriadK(50.0);
  EXPECT_EQ(k(1, 0), 0.0);
  EXPECT_EQ(k(2, 0), 0.0);
  EXPECT_EQ(k(2, 1), 0.0);
  EXPECT_TRUE((k * m).isIdentity(1e-14));
  // The truth block on the grid.
  const nlohmann::json& tr = r.truth["accelerometer_triad"];
  const auto& grid = r.truth["grid_c"];
  ASSERT_EQ(tr["k_row_major"].size(), grid.size());
  const std::size_t mid = grid.size() / 2;
  const double tg = grid[mid].get<double>();
  const Eigen::Matrix3d kt = s.AccelTriadK(tg);
  EXPECT_DOUBLE_EQ(tr["k_row_major"][mid][0].get<double>(), kt(0, 0));
  EXPECT_DOUBLE_EQ(tr["k_row_major"][mid][5].get<double>(), kt(1, 2));
  EXPECT_DOUBLE_EQ(tr["offset_m_s2"][mid][2].get<double>(), s.AccelTriadOffset(tg)[2]);
  EXPECT_DOUBLE_EQ(tr["scale_error"]["y"][mid].get<double>(), s.channels[4]->ScaleError(tg));
  EXPECT_DOUBLE_EQ(tr["non_orthogonality_rad"]["xy"][mid].get<double>(),
                   s.accel_axes.Angles(tg)[0]);
}

// Zero triad errors stated explicitly take the triad path; the log is bit-identical to that of
// the description without them, and the truth differs only by its accelerometer_triad block.
TEST(SimulatorTriad, ExplicitZerosChangeNothing) {
  const SensorDescription plain = LoadSensor(kSensorPath);
  SensorDescription zeros = plain;
  for (int i = 3; i < 6; ++i) zeros.channels[i]->scale_error_coefficients = {0.0};
  zeros.accel_axes.xy_rad = {0.0};
  ASSERT_TRUE(zeros.HasAccelTriadErrors());
  ASSERT_FALSE(plain.HasAccelTriadErrors());
  testing::MultiPositionPlan plan;
  plan.soak_c = {0.0, 30.0};
  plan.directions = {testing::IcosahedronDirections()};
  plan.settle_min = 3.0;
  SimulationOptions so;
  const Profile p = testing::MultiPositionProfile(plan);
  const SimulationResult a = Simulate(p, plain, so), b = Simulate(p, zeros, so);
  for (Column c : {Column::kAccelX, Column::kAccelY, Column::kAccelZ, Column::kGyroX})
    EXPECT_EQ(a.log[c], b.log[c]) << ColumnName(c);
  EXPECT_FALSE(a.truth.contains("accelerometer_triad"));
  EXPECT_TRUE(b.truth.contains("accelerometer_triad"));
}

}  // namespace
}  // namespace thermocal::chamber
