// The profile's "positions" step (chamber/profile.h): a list of attitudes or N directions spread
// over the sphere (optionally turned by a seeded random rotation), each reached by a turn and held
// for a dwell; the expansion into turn and soak steps, its spread, the seeded rotation, the
// refusals, and a simulated multi-position soak in which chamber/positions.h finds every position
// with the accelerometer reading g along the planned up direction.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"

namespace thermocal::chamber {
namespace {

Profile Parse(const std::string& steps) {
  return ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 20.0, "steps": [)" + steps + "]}",
      "p.json");
}

// The message of the InputError that parsing `steps` throws ("" when it does not throw).
std::string Refusal(const std::string& steps) {
  try {
    Parse(steps);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::vector<Eigen::Vector3d> Ups(const Profile& p) {
  std::vector<Eigen::Vector3d> ups;
  for (const ProfileStep& s : p.steps)
    if (s.kind == ProfileStep::Kind::kTurn) ups.push_back(s.attitude.Up());
  return ups;
}

double MinAngleDeg(const std::vector<Eigen::Vector3d>& ups) {
  double worst = 180.0;
  for (std::size_t i = 0; i < ups.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      worst = std::min(
          worst, std::acos(std::clamp(ups[i].dot(ups[j]), -1.0, 1.0)) * 180 / std::numbers::pi);
  return worst;
}

TEST(ProfilePositions, SpreadOverTheSphereAndExpandedIntoTurnsAndDwells) {
  const Profile p =
      Parse(R"({"soak": 30}, {"positions": 12, "dwell_min": 4, "turn_s": 10}, {"ramp": 40,
               "rate_c_per_min": 1})");
  ASSERT_EQ(p.steps.size(), 1u + 24u + 1u);
  for (std::size_t k = 0; k < 12; ++k) {
    EXPECT_EQ(p.steps[1 + 2 * k].kind, ProfileStep::Kind::kTurn);
    EXPECT_DOUBLE_EQ(p.steps[1 + 2 * k].duration_s, 10.0);
    EXPECT_EQ(p.steps[2 + 2 * k].kind, ProfileStep::Kind::kSoak);
    EXPECT_DOUBLE_EQ(p.steps[2 + 2 * k].duration_s, 240.0);
    EXPECT_DOUBLE_EQ(p.steps[2 + 2 * k].to_c, 20.0);  // the setpoint holds
  }
  EXPECT_DOUBLE_EQ(p.duration_s(), 1800 + 12 * 250 + 1200);
  const std::vector<Eigen::Vector3d> ups = Ups(p);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& u : ups) {
    EXPECT_NEAR(u.norm(), 1.0, 1e-12);
    sum += u;
  }
  // Evenly spread: the mean direction is near zero (a Fibonacci lattice's z values are symmetric
  // and its longitudes step by the golden angle), and no two positions are close. 12 points on
  // the sphere can be at most 63.4 deg apart (the icosahedron); the lattice reaches > 50 deg.
  EXPECT_LT(sum.norm() / 12.0, 0.05);
  EXPECT_GT(MinAngleDeg(ups), 50.0);

  // A seed turns the whole set: the same angles between the positions, other directions.
  const Profile q = Parse(R"({"positions": 12, "dwell_min": 4, "turn_s": 10, "seed": 7})");
  const std::vector<Eigen::Vector3d> turned = Ups(q);
  ASSERT_EQ(turned.size(), 12u);
  double moved = 0;
  for (std::size_t i = 0; i < 12; ++i) {
    moved = std::max(moved, (turned[i] - ups[i]).norm());
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_NEAR(turned[i].dot(turned[j]), ups[i].dot(ups[j]), 1e-12);
  }
  EXPECT_GT(moved, 0.1);
  // Deterministic: the same seed, the same directions.
  const std::vector<Eigen::Vector3d> again =
      Ups(Parse(R"({"positions": 12, "dwell_min": 4, "turn_s": 10, "seed": 7})"));
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(again[i], turned[i]);
}

TEST(ProfilePositions, ListedAttitudesAndRefusals) {
  const Profile p = Parse(
      R"({"positions": [{"up": [1, 0, 0]}, {"up": [0, 0, -1]}, {"rotation_deg": [90, 0, 0]}],
          "dwell_min": 2, "turn_s": 5, "comment": "three"})");
  const std::vector<Eigen::Vector3d> ups = Ups(p);
  ASSERT_EQ(ups.size(), 3u);
  EXPECT_LT((ups[0] - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_LT((ups[1] - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  EXPECT_LT((ups[2] - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);

  auto refused = [](const std::string& steps, const std::string& where, const std::string& what) {
    const std::string m = Refusal(steps);
    EXPECT_NE(m.find("p.json:"), std::string::npos) << m;
    EXPECT_NE(m.find(where), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  };
  refused(R"({"positions": 0, "dwell_min": 2, "turn_s": 5})", "/steps/0/positions", "");
  refused(R"({"positions": [], "dwell_min": 2, "turn_s": 5})", "/steps/0/positions",
          "at least one attitude");
  refused(R"({"positions": 6, "dwell_min": 0, "turn_s": 5})", "/steps/0/dwell_min", "> 0 minutes");
  refused(R"({"positions": 6, "dwell_min": 2})", "/steps/0", "turn_s");
  refused(R"({"positions": [{"up": [0, 0, 1]}], "dwell_min": 2, "turn_s": 5, "seed": 3})",
          "/steps/0/seed", "not to a list");
  refused(R"({"positions": 6, "dwell_min": 2, "turn_s": 5, "soak": 3})", "/steps/0",
          "exactly one of");
  refused(R"({"positions": 6, "dwell_min": 2, "turn_s": 5, "dwell": 3})", "/steps/0", "dwell");
}

// A soak of 8 spread positions simulated with a noise-free accelerometer: FindPositions finds all
// eight, each reading |g| along its planned up direction (offsets zero, scale exact).
TEST(ProfilePositions, SimulatedPositionsAreFoundWhereThePlanPutsThem) {
  const Profile p =
      Parse(R"({"soak": 10}, {"positions": 8, "dwell_min": 3, "turn_s": 20, "seed": 11})");
  SensorDescription s;
  s.name = "quiet-triad";
  for (int c = 3; c < 6; ++c) {
    ChannelSpec a;
    a.offset_coefficients = {c == 5 ? kStandardGravity : 0.0};  // the z-up reading at rest
    s.channels[c] = a;
  }
  for (int c = 0; c < 3; ++c) {
    ChannelSpec g;
    g.offset_coefficients = {0.0};
    s.channels[c] = g;
  }
  SimulationOptions o;
  o.rate_hz = 2.0;
  const SimulationResult sim = Simulate(p, s, o);
  const PositionAnalysis a = FindPositions(sim.log, PositionOptions{});
  const std::vector<Eigen::Vector3d> ups = Ups(p);
  // The first position is the 10 min z-up soak, then the eight.
  ASSERT_EQ(a.positions.size(), 9u) << a.Summary();
  for (std::size_t k = 0; k < 8; ++k) {
    const Position& pos = a.positions[k + 1];
    const Eigen::Vector3d d(pos.gravity_direction[0], pos.gravity_direction[1],
                            pos.gravity_direction[2]);
    EXPECT_LT((d - ups[k]).norm(), 1e-6) << "position " << k;
    EXPECT_NEAR(pos.accel_norm_m_s2, kStandardGravity, 1e-6);
  }
}

}  // namespace
}  // namespace thermocal::chamber
