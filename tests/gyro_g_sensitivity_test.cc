// The gyro's g-sensitivity against temperature (thermal_models/gyro_g_sensitivity.h, issue 11
// item 3): synthetic positions with a known G, zero-g offset, Earth rate and noise; refusals; and a
// simulated multi-position chamber run (the simulator's gyro_g_sensitivity) through FindPositions
// and the accelerometer triad fit, whose calibrated gravity directions feed the gyro fit.
#include "thermal_models/gyro_g_sensitivity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/simulator.h"
#include "gauss_test_util.h"
#include "profile_test_util.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/triad_fit.h"
#include "triad_test_util.h"

namespace thermocal::models {
namespace {

using testing::Gauss;

// A consumer MEMS gyro's g-sensitivity: 0.05..0.1 deg/s/g on the diagonal, a fifth of that off it.
Eigen::Matrix3d TrueG() {
  Eigen::Matrix3d g;
  g << 1.5e-3, 2.0e-4, -3.0e-4, 1.0e-4, -1.2e-3, 2.5e-4, -2.0e-4, 3.0e-4, 8.0e-4;
  return g;
}

// Zero-g offset: quadratic in T [rad/s].
Eigen::Vector3d TrueOffset(double t) {
  const double d = t - 25.0;
  return {2e-3 + 8e-5 * d + 1e-6 * d * d, -1e-3 + 5e-5 * d - 5e-7 * d * d, 5e-4 - 3e-5 * d};
}

// Positions: every icosahedron direction at each soak, standard error `se` per axis, the Earth's
// rate at `latitude_deg` with a random heading per position (its north direction in the sensor
// frame: perpendicular to up, random azimuth).
std::vector<GyroPositionObservation> Synthetic(const std::vector<double>& soaks, double se,
                                               double latitude_deg, std::uint64_t seed) {
  Gauss gauss(seed);
  std::mt19937_64 rng(seed + 7);
  std::uniform_real_distribution<double> azimuth(0.0, 2.0 * std::numbers::pi);
  const double lat = latitude_deg * std::numbers::pi / 180.0;
  std::vector<GyroPositionObservation> obs;
  for (double t : soaks)
    for (const Eigen::Vector3d& up : testing::IcosahedronDirections()) {
      const Eigen::Vector3d e1 = up.unitOrthogonal(), e2 = up.cross(e1);
      const double a = azimuth(rng);
      const Eigen::Vector3d north = std::cos(a) * e1 + std::sin(a) * e2;
      GyroPositionObservation o;
      o.temp_c = t;
      o.up = up;
      o.rate_se_rad_s = Eigen::Vector3d::Constant(se);
      o.rate_rad_s = TrueOffset(t) + TrueG() * up +
                     kEarthRateRadS * (std::sin(lat) * up + std::cos(lat) * north);
      for (int i = 0; i < 3; ++i) o.rate_rad_s[i] += se * gauss();
      o.id = static_cast<int>(obs.size());
      obs.push_back(o);
    }
  return obs;
}

TEST(GyroGSensitivity, RecoversGAndTheZeroGOffsetWithTheLatitude) {
  const std::vector<double> soaks = {-20.0, 5.0, 30.0, 60.0};
  GyroGSensitivityOptions o;
  o.latitude_deg = 48.0;
  int other_order = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const auto obs = Synthetic(soaks, 3e-5, 48.0, seed);
    const GyroGSensitivityResult r = FitGyroGSensitivity(obs, o);
    // The true offset is quadratic: the chi-squared rule stops at order 2 (order 1 leaves a
    // curvature of 1e-6 * 40^2 = 1.6e-3 rad/s, hundreds of sigmas) unless the noise alone puts
    // one axis's chi2 above dof + 3 sd (seed 3's y axis: chi2/dof = 1.67 at dof 42, a 1-in-300
    // event per axis): at most 2 of 20 fits.
    EXPECT_GE(r.model.offset_order, 2) << seed;
    if (r.model.offset_order != 2) ++other_order;
    const Eigen::Matrix3d dg = r.model.G() - TrueG();
    // Each element within 4 of its own standard deviations (noise 3e-5 and the horizontal Earth
    // rate's scatter, ~2.8e-5 at 48 deg, over 48 positions: sigma ~1.5e-5), and the whole matrix
    // within 10 % (the target), here about 1 %.
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) EXPECT_LE(std::abs(dg(i, j)), 4.0 * r.g_sigma(i, j)) << i << j;
    EXPECT_LT(dg.norm(), 0.1 * TrueG().norm()) << seed;
    // The offset at a soak: 12 positions of sigma 4.1e-5 -> 1.2e-5; 5e-5 is 4 sigma.
    for (double t : {-20.0, 20.0, 60.0})
      EXPECT_LT((r.model.Offset(t) - TrueOffset(t)).cwiseAbs().maxCoeff(), 5e-5) << t;
    // The residuals are at the noise floor the weights assume (se and the Earth-rate scatter):
    // chi2/dof of dof ~42 has sd 0.22; 2.0 is 4.5 sd.
    for (int a = 0; a < 3; ++a) EXPECT_LT(r.chi2[a] / r.dof[a], 2.0) << a;
  }
  EXPECT_LE(other_order, 2);
}

TEST(GyroGSensitivity, WithoutTheLatitudeTheVerticalEarthRateIsInTheDiagonal) {
  const auto obs = Synthetic({-20.0, 5.0, 30.0, 60.0}, 3e-5, 48.0, 4);
  const GyroGSensitivityResult r = FitGyroGSensitivity(obs, {});
  const double vertical = kEarthRateRadS * std::sin(48.0 * std::numbers::pi / 180.0);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(r.model.G()(i, i) - TrueG()(i, i), vertical, 4.0 * r.g_sigma(i, i)) << i;
  EXPECT_NEAR(r.earth_rate_floor_rad_s, kEarthRateRadS / std::sqrt(3.0), 1e-12);
}

TEST(GyroGSensitivity, QuadraticTermsAreRecoveredWhenAsked) {
  auto obs = Synthetic({0.0, 40.0}, 1e-5, 0.0, 5);
  // Q for the x axis: 4e-4 n_x^2 and -3e-4 n_x n_z.
  for (auto& o : obs) o.rate_rad_s[0] += 4e-4 * o.up.x() * o.up.x() - 3e-4 * o.up.x() * o.up.z();
  GyroGSensitivityOptions opt;
  opt.quadratic = true;
  opt.latitude_deg = 0.0;
  opt.offset_order = 1;
  auto r = FitGyroGSensitivity(obs, opt);
  const std::vector<double>& c = r.model.coefficients[0];
  const int q = r.model.offset_order + 1 + 3;
  // The quadratic columns' standard errors here are ~2e-5 (noise 1e-5, Earth-rate floor 4.2e-5 at
  // the equator, 24 positions): 1e-4 is about 5 sigma.
  EXPECT_NEAR(c[q + 0], 4e-4, 1e-4);
  EXPECT_NEAR(c[q + 1], 0.0, 1e-4);
  EXPECT_NEAR(c[q + 3], -3e-4, 1e-4);
  // Without the quadratic terms the same data leave chi2 far above its dof.
  opt.quadratic = false;
  r = FitGyroGSensitivity(obs, opt);
  EXPECT_GT(r.chi2[0] / r.dof[0], 3.0);
}

TEST(GyroGSensitivity, RefusesWhatItCannotSee) {
  // Only z up and z down: G's x and y columns are not observable.
  std::vector<GyroPositionObservation> flip;
  for (int k = 0; k < 20; ++k) {
    GyroPositionObservation o;
    o.temp_c = 10.0 * (k % 4);
    o.up = Eigen::Vector3d(0, 0, k % 2 ? 1.0 : -1.0);
    o.rate_se_rad_s = Eigen::Vector3d::Constant(1e-5);
    flip.push_back(o);
  }
  try {
    FitGyroGSensitivity(flip, {});
    ADD_FAILURE() << "no refusal";
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kNotObservable);
    EXPECT_NE(std::string(e.what()).find("do not span the sphere"), std::string::npos) << e.what();
  }
  // Too few positions for the coefficients.
  auto few = Synthetic({25.0}, 1e-5, 0.0, 6);
  few.resize(6);
  EXPECT_THROW(FitGyroGSensitivity(few, {}), FitError);
  // A temperature dependence asked of one temperature.
  GyroGSensitivityOptions o;
  o.offset_order = 2;
  try {
    FitGyroGSensitivity(Synthetic({25.0}, 1e-5, 0.0, 7), o);
    ADD_FAILURE() << "no refusal";
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kSpanTooSmall);
  }
  // One temperature with the automatic order: G, and a constant offset, with a note.
  const auto one = FitGyroGSensitivity(Synthetic({25.0}, 1e-5, 0.0, 8), {});
  EXPECT_EQ(one.model.offset_order, 0);
  ASSERT_FALSE(one.notes.empty());
  EXPECT_LT((one.model.G() - TrueG()).norm(), 0.1 * TrueG().norm());
  // Bad inputs are programming errors.
  auto bad = Synthetic({25.0}, 1e-5, 0.0, 9);
  bad[0].up *= 2.0;
  EXPECT_THROW(FitGyroGSensitivity(bad, {}), std::invalid_argument);
  o.latitude_deg = 91.0;
  EXPECT_THROW(FitGyroGSensitivity(Synthetic({25.0}, 1e-5, 0.0, 9), o), std::invalid_argument);
}

// The simulator's g-sensitivity, seen through the whole chain: positions found in the log, the
// accelerometer triad fitted, each position's up direction from the calibrated accelerometer.
TEST(GyroGSensitivity, SimulatedMultiPositionRun) {
  chamber::SensorDescription s = testing::TriadSensor();
  s.gyro_g_sensitivity = TrueG();
  for (int ch = 0; ch < 3; ++ch) {  // a drift or turn-on offset is not in the zero-g truth
    s.channels[ch]->drift_per_hour = 0.0;
    s.channels[ch]->turn_on_offset = 0.0;
  }
  testing::MultiPositionPlan plan;
  plan.soak_c = {-10.0, 20.0, 50.0};
  plan.directions = {testing::IcosahedronDirections()};
  chamber::SimulationOptions so;
  so.rate_hz = 5.0;
  so.seed = 21;
  const chamber::SimulationResult sim =
      chamber::Simulate(testing::MultiPositionProfile(plan), s, so);
  const chamber::PositionAnalysis pa = chamber::FindPositions(sim.log, {});
  const TriadFitResult triad = FitTriad(chamber::TriadObservations(pa, 0.5), {});
  std::vector<GyroPositionObservation> obs;
  for (const chamber::Position& p : pa.positions) {
    GyroPositionObservation o;
    o.temp_c = p.temp_mean_c;
    const Eigen::Vector3d a(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]);
    o.up = triad.model.Correct(p.temp_mean_c, a).normalized();
    o.rate_rad_s = Eigen::Vector3d(p.gyro_mean[0], p.gyro_mean[1], p.gyro_mean[2]);
    for (int i = 0; i < 3; ++i)
      o.rate_se_rad_s[i] = p.gyro_noise[i] / std::sqrt(static_cast<double>(p.rows));
    o.id = p.id;
    obs.push_back(o);
  }
  ASSERT_GE(obs.size(), 36u);
  GyroGSensitivityOptions o;
  o.latitude_deg = 0.0;  // the simulator has no Earth rate: nothing to subtract
  const GyroGSensitivityResult r = FitGyroGSensitivity(obs, o);
  // Within 10 % (the target); with 300 samples of 1e-3 rad/s noise per position the
  // standard error of a G element is ~1e-5 (under 1 % of the diagonal).
  EXPECT_LT((r.model.G() - TrueG()).norm(), 0.1 * TrueG().norm()) << r.model.G();
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(r.model.G()(i, i), TrueG()(i, i), 0.1 * std::abs(TrueG()(i, i))) << i;
  // Zero-g offsets at the soaks against the description's offsets minus G e_z (the truth).
  for (double t : plan.soak_c) {
    for (int i = 0; i < 3; ++i) {
      const double truth = s.channels[i]->SteadyStateOffset(t) - TrueG()(i, 2);
      EXPECT_NEAR(r.model.Offset(t)[i], truth, 1e-4) << t << " axis " << i;
    }
  }
}

// The description's gyro offsets are stated at +z up (like the accelerometers' gravity), so a run
// that never turns is bit-identical with and without G; the truth holds G and the zero-g offsets.
TEST(GyroGSensitivity, SimulatorStatesOffsetsInTheReferencePose) {
  const chamber::Profile p = testing::ProfileFromSteps(25, {{10, 0}, {40, 1.0}, {10, 0}});
  chamber::SensorDescription s =
      chamber::LoadSensor(THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json");
  chamber::SimulationOptions so;
  const chamber::SimulationResult plain = chamber::Simulate(p, s, so);
  s.gyro_g_sensitivity = TrueG();
  const chamber::SimulationResult with_g = chamber::Simulate(p, s, so);
  for (int ch = 0; ch < chamber::kNumSensorChannels; ++ch) {
    const chamber::Column c = chamber::SensorChannel(ch);
    EXPECT_EQ(plain.log[c], with_g.log[c]) << ch;
  }
  const auto& truth = with_g.truth.at("gyro_g_sensitivity");
  EXPECT_DOUBLE_EQ(truth.at("rad_s_per_g").at(1).at(1).get<double>(), TrueG()(1, 1));
  const double t0 = with_g.truth.at("grid_c").at(0).get<double>();
  EXPECT_NEAR(truth.at("zero_g_offset_rad_s").at(0).at(2).get<double>(),
              s.channels[2]->SteadyStateOffset(t0) - TrueG()(2, 2), 1e-15);
  // The description round-trips through its JSON.
  const chamber::SensorDescription back =
      chamber::ParseSensor(chamber::ToJson(s).dump(), "sensor.json");
  EXPECT_EQ(back.gyro_g_sensitivity, TrueG());
  EXPECT_THROW(chamber::ParseSensor(
                   [&] {
                     auto j = chamber::ToJson(s);
                     j["gyro_g_sensitivity"]["rad_s_per_g"][0] = {1e-3, 2e-3};
                     return j.dump();
                   }(),
                   "sensor.json"),
               chamber::InputError);
}

}  // namespace
}  // namespace thermocal::models
