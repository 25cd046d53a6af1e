// Gyro scale factors and misalignment against temperature from rate-table steps (issue 11 item
// 4): the profile's rates step, the simulated gyro S(T) omega, the detection of constant-rate
// steps (chamber/rate_steps.h) and the fit (thermal_models/gyro_rate_fit.h) against the
// simulator's truth, refusals, and a held-out run corrected to its noise floor.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/profile.h"
#include "chamber/rate_steps.h"
#include "chamber/simulator.h"
#include "rate_table_test_util.h"
#include "thermal_models/gyro_rate_fit.h"
#include "thermal_models/offset_fit.h"

namespace thermocal {
namespace {

using chamber::ParseProfile;
using chamber::Profile;
using chamber::ProfileStep;
constexpr double kDeg = std::numbers::pi / 180.0;

std::string ProfileError(const std::string& steps) {
  try {
    ParseProfile(
        R"({"format": "thermocal.profile", "version": 1, "start_c": 25, "steps": [)" + steps + "]}",
        "p.json");
  } catch (const chamber::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(RateTableProfile, RatesStepExpandsIntoTurnsSpinsAndRests) {
  const Profile p = ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 25, "steps": [{"soak": 1},
          {"rates": [{"axis": "+z", "rate_dps": 90, "dwell_s": 20},
                     {"axis": "+z", "rate_dps": -90, "dwell_s": 20},
                     {"axis": "-x", "rate_dps": 45, "dwell_s": 10}],
           "spin_s": 2, "turn_s": 5, "rest_s": 3}]})",
      "p.json");
  // soak; (z up already) spin, rest, spin, rest; turn to -x, spin, rest.
  ASSERT_EQ(p.steps.size(), 8u);
  EXPECT_EQ(p.steps[1].kind, ProfileStep::Kind::kSpin);
  EXPECT_DOUBLE_EQ(p.steps[1].duration_s, 24.0);
  EXPECT_EQ(p.steps[5].kind, ProfileStep::Kind::kTurn);
  EXPECT_NEAR((p.steps[5].attitude.Up() - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0, 1e-12);
  // Mid-spin: the body rate is the table rate along the up axis, the up direction unchanged.
  Eigen::Vector3d w;
  const chamber::Attitude a = p.AttitudeAt(60.0 + 12.0, &w);
  EXPECT_NEAR((w - Eigen::Vector3d(0, 0, 90 * kDeg)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((a.Up() - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  const double t_x = 60.0 + 2 * 27.0 + 5.0 + 7.0;  // in the -x spin's constant part
  p.AttitudeAt(t_x, &w);
  EXPECT_NEAR((w - Eigen::Vector3d(-45 * kDeg, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((p.AttitudeAt(t_x).Up() - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0, 1e-9);
  // The spin's angle is the integral of its rate (central differences over the whole spin) and
  // a spin turns by rate x (ramp + dwell).
  const ProfileStep& s = p.steps[1];
  for (double tau = 0.05; tau < s.duration_s; tau += 0.5) {
    double a0, a1, r;
    s.SpinAngle(tau - 1e-4, &a0, nullptr);
    s.SpinAngle(tau + 1e-4, &a1, nullptr);
    s.SpinAngle(tau, nullptr, &r);
    EXPECT_NEAR((a1 - a0) / 2e-4, r, 1e-6) << tau;
  }
  double total;
  s.SpinAngle(s.duration_s, &total, nullptr);
  EXPECT_NEAR(total, 90 * kDeg * 22.0, 1e-12);
  // The compact form is every axis with every rate; the profile round-trips through its JSON.
  const Profile c = ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 25, "steps": [
          {"rates": {"axes": ["+x", "+y"], "rates_dps": [10, -10], "dwell_s": 5},
           "spin_s": 1, "turn_s": 2}]})",
      "c.json");
  ASSERT_EQ(c.steps.size(), 6u);  // turn, spin, spin, turn, spin, spin
  EXPECT_DOUBLE_EQ(c.steps[2].spin_rate_dps, -10.0);
  const Profile back = ParseProfile(ToJson(c).dump(), "back");
  ASSERT_EQ(back.steps.size(), c.steps.size());
  EXPECT_DOUBLE_EQ(back.steps[4].duration_s, c.steps[4].duration_s);
  EXPECT_DOUBLE_EQ(back.steps[4].spin_ramp_s, c.steps[4].spin_ramp_s);
}

TEST(RateTableProfile, BadRateStepsAreRefusedAtTheirField) {
  EXPECT_NE(ProfileError(R"({"rates": [{"axis": "x", "rate_dps": 10, "dwell_s": 5}],)"
                         R"( "spin_s": 1, "turn_s": 1})")
                .find("sensor axis"),
            std::string::npos);
  EXPECT_NE(ProfileError(R"({"rates": [{"axis": "+x", "rate_dps": 0, "dwell_s": 5}],)"
                         R"( "spin_s": 1, "turn_s": 1})")
                .find("non-zero rate"),
            std::string::npos);
  EXPECT_NE(ProfileError(R"({"rates": [], "spin_s": 1, "turn_s": 1})").find("at least one"),
            std::string::npos);
  EXPECT_NE(ProfileError(R"({"spin_dps": 10, "dwell_s": 5})").find("spin_s"), std::string::npos);
  EXPECT_NE(ProfileError(R"({"rates": [{"axis": "+x", "rate_dps": 1, "dwel_s": 5}],)"
                         R"( "spin_s": 1, "turn_s": 1})")
                .find("dwel_s"),
            std::string::npos);
}

// One simulated run of the rate-table profile, shared by the tests below.
struct RateRun {
  chamber::SimulationResult sim;
  chamber::RateStepAnalysis steps;
};

RateRun Simulate(const std::vector<double>& soaks, std::uint64_t seed) {
  const chamber::SensorDescription sensor = testing::RateTableSensor();
  const Profile profile = ParseProfile(testing::RateTableProfileJson(soaks), "rate-table");
  chamber::SimulationOptions o;
  o.rate_hz = 10.0;
  o.seed = seed;
  RateRun r;
  r.sim = chamber::Simulate(profile, sensor, o);
  r.steps = chamber::FindRateSteps(r.sim.log, chamber::RateStepOptions{});
  chamber::AssignCommandedRates({50, 100, 200}, 0.02, "run", &r.steps);
  return r;
}

const RateRun& Fitted() {
  static const RateRun r = Simulate({-10.0, 20.0, 50.0, 80.0}, 3);
  return r;
}

TEST(RateTableSimulator, GyroReadsScaledRateAndTheTruthHoldsS) {
  const RateRun& r = Fitted();
  const chamber::SensorDescription sensor = testing::RateTableSensor();
  const nlohmann::json& spins = r.sim.truth["attitude"]["spins"];
  ASSERT_EQ(spins.size(), 4u * 18u);
  const nlohmann::json& gs = r.sim.truth["gyro_scale"];
  ASSERT_TRUE(gs.contains("s_row_major"));
  // The truth's S on the grid is the description's.
  const double g0 = r.sim.truth["grid_c"][10].get<double>();
  const Eigen::Matrix3d s0 = sensor.GyroScaleMatrix(g0);
  for (int k = 0; k < 9; ++k)
    EXPECT_DOUBLE_EQ(gs["s_row_major"][10][k].get<double>(), s0(k / 3, k % 3));
  // Noise-free gyro in a spin's constant part: offset + S(T_s) omega; the accelerometers see
  // gravity along the mounted axis (up unchanged).
  const nlohmann::json& spin = spins[3];  // +x, -100 deg/s
  const double t =
      0.5 * (spin["constant_from_s"].get<double>() + spin["constant_to_s"].get<double>());
  const auto k = static_cast<std::size_t>(std::lround(t * 10.0));
  const Eigen::Vector3d up(spin["up"][0].get<double>(), spin["up"][1].get<double>(),
                           spin["up"][2].get<double>());
  const Eigen::Vector3d w = spin["rate_dps"].get<double>() * kDeg * up;
  const Eigen::Vector3d sw = sensor.GyroScaleMatrix(r.sim.structure_c[k]) * w;
  for (int i = 0; i < 3; ++i) {
    const double offset = sensor.channels[i]->NoiseFree(
        r.sim.structure_c[k], r.sim.structure_rate_c_per_s[k], r.sim.log.time()[k]);
    EXPECT_NEAR(r.sim.noise_free[i][k], offset + sw[i], 1e-12) << i;
  }
  EXPECT_NEAR(r.sim.noise_free[3][k] / chamber::kStandardGravity, 1.0, 0.01);
}

TEST(RateSteps, FindsEverySpinAndNoStaticPositionInIt) {
  const RateRun& r = Fitted();
  const nlohmann::json& spins = r.sim.truth["attitude"]["spins"];
  ASSERT_EQ(r.steps.steps.size(), spins.size()) << r.steps.Summary();
  EXPECT_EQ(r.steps.off_axis_steps, 0u);
  EXPECT_EQ(r.steps.rows,
            r.steps.step_rows + r.steps.trimmed_rows + r.steps.short_rows + r.steps.other_rows);
  for (std::size_t i = 0; i < spins.size(); ++i) {
    const chamber::RateStep& s = r.steps.steps[i];
    // Inside the constant part (no spin-up or spin-down row), about the mounted axis.
    EXPECT_GE(s.start_s, spins[i]["constant_from_s"].get<double>() - 1e-9) << i;
    EXPECT_LE(s.end_s, spins[i]["constant_to_s"].get<double>() + 1e-9) << i;
    const double rate = spins[i]["rate_dps"].get<double>();
    Eigen::Vector3d up;
    for (int a = 0; a < 3; ++a) up[a] = spins[i]["up"][a].get<double>();
    EXPECT_NEAR(up[s.axis] * (rate > 0 ? 1 : -1), s.sign, 1e-9) << i;
    EXPECT_NEAR(s.commanded_rad_s, std::abs(rate) * kDeg, 1e-12) << i;
    // At least 20 s of the 30 s dwell survive the blocks and the trimming.
    EXPECT_GE(s.end_s - s.start_s, 20.0) << i;
  }
  // No spin row is a static row: a position's static rows leave out every step inside its span
  // (a position is the static blocks of one direction: the settle and a face's rests).
  const chamber::PositionAnalysis pa =
      chamber::FindPositions(r.sim.log, chamber::PositionOptions{});
  ASSERT_FALSE(pa.positions.empty());
  for (const chamber::Position& p : pa.positions) {
    std::size_t inside = 0;
    for (const chamber::RateStep& s : r.steps.steps)
      if (s.begin_row >= p.begin_row && s.end_row <= p.end_row) inside += s.rows;
    EXPECT_LE(p.rows + inside, p.end_row - p.begin_row) << p.id;
  }
}

TEST(RateSteps, CommandedRatesAreMatchedOrRefusedWithTheReason) {
  chamber::RateStepAnalysis a = Fitted().steps;
  try {
    chamber::AssignCommandedRates({50, 100, 150}, 0.02, "log.csv", &a);
    FAIL() << "200 deg/s matched to 150";
  } catch (const chamber::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("log.csv"), std::string::npos) << m;
    EXPECT_NE(m.find("not within 2 % of any listed rate-table rate (nearest 150"),
              std::string::npos)
        << m;
  }
  EXPECT_THROW(chamber::AssignCommandedRates({}, 0.02, "log.csv", &a), chamber::InputError);
  EXPECT_THROW(chamber::AssignCommandedRates({-5}, 0.02, "log.csv", &a), chamber::InputError);
}

std::vector<models::GyroRateObservation> Observations(const RateRun& r) {
  std::size_t skipped = 0;
  auto obs = chamber::GyroRateObservations(r.steps, 0.5, 10.0, &skipped);
  EXPECT_EQ(skipped, 0u);
  return obs;
}

// S within 50 ppm on the diagonal and 0.1 mrad off it at every soak, against the truth at the
// step temperatures. Why these hold: a step's standard error is ~1e-3 rad/s / sqrt(250 rows) =
// 6e-5 rad/s; S's column along one axis comes from 6 steps at |omega| = 0.87, 1.75, 3.49 rad/s
// (sum omega^2 = 32 rad^2/s^2): sigma ~ 6e-5 / sqrt(32) = 1.1e-5 per soak, and the polynomial
// pools the soaks; the die thermometer at the end of a 25 min settle is within ~0.03 degC of the
// structure (S changes by 3 ppm). Seen: <= ~15 ppm, <= ~20 urad.
TEST(GyroRateFit, RecoversScaleAndMisalignmentAgainstTemperature) {
  const RateRun& r = Fitted();
  const auto obs = Observations(r);
  ASSERT_EQ(obs.size(), 72u);
  const models::GyroRateFitResult fit = models::FitGyroRates(obs, models::GyroRateFitOptions{});
  EXPECT_EQ(fit.faces, 3);
  EXPECT_EQ(fit.temperatures, 4);
  EXPECT_GE(fit.model.order, 1);  // the scale errors drift by ~100 ppm/degC
  const chamber::SensorDescription sensor = testing::RateTableSensor();
  double worst_scale = 0, worst_mis = 0;
  for (const auto& o : obs) {
    const Eigen::Matrix3d d = fit.model.S(o.temp_c) - sensor.GyroScaleMatrix(o.temp_c);
    const Eigen::Matrix3d sigma = fit.SSigma(o.temp_c);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        (i == j ? worst_scale : worst_mis) =
            std::max(i == j ? worst_scale : worst_mis, std::abs(d(i, j)));
        EXPECT_LT(std::abs(d(i, j)), 5.0 * sigma(i, j) + 2e-6) << i << j << " at " << o.temp_c;
      }
  }
  EXPECT_LT(worst_scale, 50e-6);
  EXPECT_LT(worst_mis, 1e-4);
  // chi2 at its noise level: the model is the simulator's.
  for (int a = 0; a < 3; ++a) EXPECT_LT(fit.chi2[a] / fit.dof[a], 2.0) << a;
}

// A held-out run at other soak temperatures and another seed: S(T)^-1 of each opposite-sign
// pair's half difference (omega(+r) - omega(-r)) / 2 recovers the table's rate r e_axis: the pair
// cancels the offset (b(T), G n, whatever the face adds), so this isolates S. The floor is the
// pair's standard error (|se+|^2 + |se-|^2)^(1/2) / 2; the model's own error (~1e-5 of r, i.e.
// up to 3.5e-5 rad/s at 200 deg/s) adds in quadrature, hence 1.5x. Uncorrected, S - I leaves
// ~3e-3 of r (1e-2 rad/s at 200 deg/s).
TEST(GyroRateFit, HeldOutRunCorrectsToTheNoiseFloor) {
  const models::GyroRateFitResult fit =
      models::FitGyroRates(Observations(Fitted()), models::GyroRateFitOptions{});
  const RateRun held = Simulate({5.0, 35.0, 65.0}, 11);
  const auto obs = Observations(held);
  ASSERT_EQ(obs.size(), 54u);
  double ss_corrected = 0, ss_raw = 0, ss_floor = 0;
  int pairs = 0;
  for (std::size_t k = 0; k + 1 < obs.size(); ++k) {
    const auto &p = obs[k], &m = obs[k + 1];
    if (p.face != m.face || (p.true_rate_rad_s + m.true_rate_rad_s).norm() > 1e-12) continue;
    const Eigen::Vector3d half = 0.5 * (p.rate_rad_s - m.rate_rad_s);
    const Eigen::Vector3d truth = p.true_rate_rad_s;
    const double t = 0.5 * (p.temp_c + m.temp_c);
    ss_corrected += (fit.model.Correct(t, half) - truth).squaredNorm();
    ss_raw += (half - truth).squaredNorm();
    ss_floor += 0.25 * (p.rate_se_rad_s.squaredNorm() + m.rate_se_rad_s.squaredNorm());
    ++pairs;
    ++k;
  }
  ASSERT_EQ(pairs, 27);
  const double rms_corrected = std::sqrt(ss_corrected / pairs), rms_raw = std::sqrt(ss_raw / pairs),
               floor = std::sqrt(ss_floor / pairs);
  EXPECT_LT(rms_corrected, 1.5 * floor) << rms_corrected << " floor " << floor;
  EXPECT_LT(rms_corrected * 50.0, rms_raw) << rms_corrected << " raw " << rms_raw;
}

TEST(GyroRateFit, RefusesWhatItCannotObserve) {
  const auto obs = Observations(Fitted());
  // Only x and y turned: S's z column is unknown.
  std::vector<models::GyroRateObservation> xy;
  for (const auto& o : obs)
    if (o.true_rate_rad_s.z() == 0.0) xy.push_back(o);
  try {
    models::FitGyroRates(xy, models::GyroRateFitOptions{});
    FAIL();
  } catch (const models::FitError& e) {
    EXPECT_EQ(e.kind(), models::FitErrorKind::kNotObservable);
    EXPECT_NE(std::string(e.what()).find("fewer than 3 independent axes"), std::string::npos);
  }
  // One temperature only: order 0 is fitted (with a note), order 1 is refused.
  std::vector<models::GyroRateObservation> one;
  for (const auto& o : obs)
    if (std::abs(o.temp_c - obs.front().temp_c) < 2.0) one.push_back(o);
  const models::GyroRateFitResult constant =
      models::FitGyroRates(one, models::GyroRateFitOptions{});
  EXPECT_EQ(constant.model.order, 0);
  ASSERT_FALSE(constant.notes.empty());
  models::GyroRateFitOptions first;
  first.scale_order = 1;
  try {
    models::FitGyroRates(one, first);
    FAIL();
  } catch (const models::FitError& e) {
    EXPECT_EQ(e.kind(), models::FitErrorKind::kSpanTooSmall);
    EXPECT_NE(std::string(e.what()).find("one temperature only"), std::string::npos);
  }
  // A face turned at one rate one way only: its constant and S's column along its axis are one
  // signal (the other faces keep all their steps).
  std::vector<models::GyroRateObservation> one_way;
  for (const auto& o : obs)
    if (o.true_rate_rad_s.x() == 0.0 || std::abs(o.true_rate_rad_s.x() - 100 * kDeg) < 1e-9)
      one_way.push_back(o);
  try {
    models::FitGyroRates(one_way, models::GyroRateFitOptions{});
    FAIL();
  } catch (const models::FitError& e) {
    EXPECT_EQ(e.kind(), models::FitErrorKind::kIllConditioned) << e.what();
  }
  // Non-positive standard errors are invalid input.
  std::vector<models::GyroRateObservation> bad = one;
  bad[0].rate_se_rad_s.x() = 0.0;
  EXPECT_THROW(models::FitGyroRates(bad, models::GyroRateFitOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace thermocal
