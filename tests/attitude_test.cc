// Attitudes and turns of chamber profiles (chamber/profile.h) and what the simulator makes of
// them (chamber/simulator.h): parsing and errors, the attitude and body rate during a turn,
// gravity moving between the accelerometer axes, the gyro rate integrating to the turn angle, the
// truth's list of turns. (The static positions found in such logs: positions_test.cc.)
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "input_error_test_util.h"
#include "profile_test_util.h"

namespace thermocal::chamber {
namespace {

using testing::ExpectInputError;
using testing::ProfileText;

/// Noise-free channels: gyro_x with a temperature polynomial, accel_z with gravity on +z.
SensorDescription QuietSensor() {
  SensorDescription s;
  s.name = "quiet";
  ChannelSpec gx;
  gx.offset_coefficients = {1e-3, 1e-4, 2e-6};
  gx.rate_coefficients = {0.02};
  s.channels[0] = gx;
  ChannelSpec az;
  az.offset_coefficients = {kStandardGravity, 1e-3};
  s.channels[5] = az;
  return s;
}

TEST(Profile, TurnsAndAttitudes) {
  const Profile p = ParseProfile(
      ProfileText(R"({"soak": 10}, {"turn": {"up": [1, 0, 0]}, "turn_s": 20}, {"soak": 5},
                     {"turn": {"rotation_deg": [90, 0, 0]}, "turn_s": 40, "comment": "y up"},
                     {"ramp": 30, "rate_c_per_min": 1})",
                  R"("start_attitude": {"up": [0, 0, 1]}, )"),
      "t.json");
  ASSERT_EQ(p.steps.size(), 5u);
  EXPECT_EQ(p.steps[1].kind, ProfileStep::Kind::kTurn);
  EXPECT_DOUBLE_EQ(p.steps[1].duration_s, 20.0);
  EXPECT_DOUBLE_EQ(p.duration_s(), 600 + 20 + 300 + 40 + 600);
  EXPECT_TRUE(p.HasAttitudeChanges());
  // The setpoint holds through a turn.
  EXPECT_DOUBLE_EQ(p.SetpointAt(610.0), 20.0);
  EXPECT_DOUBLE_EQ(p.SetpointAt(960.0 + 300.0), 25.0);
  // "up" is the direction in sensor axes the accelerometer reads +g along; rotation_deg [90, 0,
  // 0] turns the unit +90 deg about the reference x axis: its y axis then points up.
  auto near = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return (a - b).norm() < 1e-12;
  };
  EXPECT_TRUE(near(p.AttitudeAt(0).Up(), Eigen::Vector3d(0, 0, 1)));
  EXPECT_TRUE(near(p.AttitudeAt(650).Up(), Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(near(p.AttitudeAt(1000).Up(), Eigen::Vector3d(0, 1, 0)));
  EXPECT_TRUE(near(Attitude::FromUp(Eigen::Vector3d(0, 0, -2)).Up(), Eigen::Vector3d(0, 0, -1)));
  const Eigen::Vector3d odd = Eigen::Vector3d(1, -2, 0.5).normalized();
  EXPECT_TRUE(near(Attitude::FromUp(odd).Up(), odd));
  // Mid-turn: the body rate integrates to the turn's angle (90 deg), smooth start and stop.
  Eigen::Vector3d w;
  p.AttitudeAt(600.0, &w);
  EXPECT_NEAR(w.norm(), 0.0, 1e-15);
  double angle = 0;
  const int steps = 20000;
  for (int i = 0; i < steps; ++i) {
    p.AttitudeAt(600.0 + 20.0 * (i + 0.5) / steps, &w);
    angle += w.norm() * 20.0 / steps;
  }
  EXPECT_NEAR(angle, std::numbers::pi / 2, 1e-8);
  // The peak rate is pi/2 * phi / T at mid-turn: 0.1234 rad/s for 90 deg in 20 s.
  p.AttitudeAt(610.0, &w);
  EXPECT_NEAR(w.norm(), std::numbers::pi / 2 * (std::numbers::pi / 2) / 20.0, 1e-12);

  ExpectInputError([] { ParseProfile(ProfileText(R"({"turn": {"up": [0, 1, 0]}})"), "u.json"); },
                   {"u.json:", "/steps/0", "\"turn_s\""});
  ExpectInputError(
      [] {
        ParseProfile(ProfileText(R"({"turn": {"up": [0, 1, 0], "rotation_deg": [1, 0, 0]},
                                    "turn_s": 5})"),
                     "v.json");
      },
      {"v.json:", "/steps/0/turn", "exactly one of \"up\""});
  ExpectInputError(
      [] { ParseProfile(ProfileText(R"({"turn": {"up": [0, 0, 0]}, "turn_s": 5})"), "w.json"); },
      {"w.json:", "/steps/0/turn/up", "zero vector"});
  ExpectInputError(
      [] { ParseProfile(ProfileText(R"({"turn": {"up": [0, 1]}, "turn_s": 5})"), "x.json"); },
      {"x.json:", "/steps/0/turn/up", "3 numbers"});
  ExpectInputError(
      [] { ParseProfile(ProfileText(R"({"turn": {"up": [0, 1, 0]}, "turn_s": 0})"), "y.json"); },
      {"y.json:", "/steps/0/turn_s", "out of range"});
}

// A turned unit: gravity moves between the accelerometer axes (the offsets stay), the gyros read
// the body rate of the turn, and nothing else changes; the truth lists the turns.
TEST(Simulator, TurnsMoveGravityBetweenTheAxes) {
  const Profile turned = ParseProfile(
      ProfileText(R"({"soak": 10}, {"turn": {"up": [1, 0, 0]}, "turn_s": 30}, {"soak": 10},
                     {"turn": {"up": [0, 0, -1]}, "turn_s": 30}, {"soak": 10})"),
      "turned.json");
  const Profile still =
      ParseProfile(ProfileText(R"({"soak": 10}, {"soak": 0.5}, {"soak": 10}, {"soak": 0.5},
                                  {"soak": 10})"),
                   "still.json");
  SensorDescription sensor = QuietSensor();
  ChannelSpec ax;
  ax.offset_coefficients = {0.05};
  sensor.channels[3] = ax;
  sensor.channels[4] = ax;
  ChannelSpec gy;
  gy.offset_coefficients = {1e-3};
  sensor.channels[1] = gy;
  const SimulationResult r = Simulate(turned, sensor, {});
  const SimulationResult s = Simulate(still, sensor, {});
  ASSERT_EQ(r.log.rows(), s.log.rows());
  const double g = kStandardGravity;
  auto at = [&](const SimulationResult& x, Column c, double t) {
    return x.log[c][static_cast<std::size_t>(t)];
  };
  // Before the first turn: identical to the run without turns, bit for bit.
  for (Column c : {Column::kGyroX, Column::kAccelX, Column::kAccelZ})
    EXPECT_EQ(at(r, c, 300), at(s, c, 300));
  // x up: accel_x reads its offset + g, accel_z its offset - g (gravity left z).
  EXPECT_NEAR(at(r, Column::kAccelX, 900) - at(s, Column::kAccelX, 900), g, 1e-12);
  EXPECT_NEAR(at(r, Column::kAccelZ, 900) - at(s, Column::kAccelZ, 900), -g, 1e-12);
  EXPECT_NEAR(at(r, Column::kAccelY, 900) - at(s, Column::kAccelY, 900), 0.0, 1e-12);
  EXPECT_NEAR(at(r, Column::kGyroX, 900) - at(s, Column::kGyroX, 900), 0.0, 1e-15);
  // Upside down: accel_z reads offset - 2 g relative to z up.
  EXPECT_NEAR(at(r, Column::kAccelZ, 1800) - at(s, Column::kAccelZ, 1800), -2 * g, 1e-12);
  // During the first turn (-90 deg about the sensor y axis: +x goes up) gyro_y reads the rate
  // phi pi / (2 T) sin(pi k / N) at the N + 1 = 31 samples of the T = 30 s turn; their sum times
  // 1 s is phi (pi / 2N) cot(pi / 2N) (the trapezoid rule of the angle phi = pi / 2, 9e-4 low);
  // gyro_x reads nothing of it.
  double about_y = 0, about_x = 0;
  for (std::size_t k = 600; k <= 630; ++k) {
    about_y += r.log[Column::kGyroY][k] - s.log[Column::kGyroY][k];
    about_x += r.log[Column::kGyroX][k] - s.log[Column::kGyroX][k];
  }
  const double h = std::numbers::pi / 60.0;
  EXPECT_NEAR(about_y, -std::numbers::pi / 2 * h / std::tan(h), 1e-12);
  EXPECT_NEAR(about_x, 0.0, 1e-12);
  EXPECT_NEAR(r.noise_free[5][900], s.noise_free[5][900] - g, 1e-12);
  const nlohmann::json& turns = r.truth["attitude"]["turns"];
  ASSERT_EQ(turns.size(), 2u);
  EXPECT_DOUBLE_EQ(turns[0]["start_s"].get<double>(), 600.0);
  EXPECT_DOUBLE_EQ(turns[0]["end_s"].get<double>(), 630.0);
  EXPECT_NEAR(turns[1]["up"][2].get<double>(), -1.0, 1e-12);
  EXPECT_EQ(s.truth["attitude"]["turns"].size(), 0u);
}

}  // namespace
}  // namespace thermocal::chamber
