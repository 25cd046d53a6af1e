// The joint triad fit (thermal_models/triad_fit.h) against known truth:
// - exact observations from a known model: the fit returns it (solver and Jacobian);
// - a simulated multi-position run (6 soaks, 12 orientations each, the simulator's noise, its
//   thermal chain and thermometer) through FindPositions: scale factors, non-orthogonality and
//   offsets against temperature against the simulator's truth, the covariance against the
//   errors, the per-soak estimates;
// - held-out positions of another run (other soak temperatures, other orientations) compensated
//   by the fitted model to within 1.5x of the true model's |a| - g;
// - the refusals: positions that do not span (z up and z down only), one temperature only, too
//   few positions, an order the soaks cannot determine.
#include "thermal_models/triad_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "chamber/positions.h"
#include "triad_test_util.h"

namespace thermocal::models {
namespace {

using testing::IcosahedronDirections;
using testing::MultiPositionPlan;
using testing::TriadSensor;

// The simulated truth as a TriadModel at one temperature: K and b of the description.
struct TruthAt {
  Eigen::Matrix3d k;
  Eigen::Vector3d b;
};
TruthAt Truth(const chamber::SensorDescription& s, double temp_c) {
  return {s.AccelTriadK(temp_c), s.AccelTriadOffset(temp_c)};
}

// Observations straight from a model: a_i = K^-1 (g u_i) + b at T_i, plus optional Gaussian
// noise of sigma along the gravity direction.
std::vector<TriadObservation> ExactObservations(const TriadModel& m,
                                                const std::vector<double>& temps, double sigma,
                                                std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<TriadObservation> obs;
  int id = 0;
  for (const double t : temps)
    for (const Eigen::Vector3d& u : IcosahedronDirections()) {
      TriadObservation o;
      const double g = kStandardGravityM_S2 + sigma * n(rng);
      o.accel_m_s2 = m.K(t).inverse() * (g * u) + m.Offset(t);
      o.temp_c = t;
      o.sigma_m_s2 = sigma > 0 ? sigma : 1e-4;
      o.id = id++;
      obs.push_back(o);
    }
  return obs;
}

TriadModel KnownModel() {
  TriadLayout l;
  l.order = {2, 2, 1, 1, 0, 1, 3, 3, 3};
  TriadModel m = TriadModel::Identity(TemperatureScale{-20.0, 80.0}, l);
  const std::vector<double> values = {
      1.002, 3e-3, -2e-4, 0.998, -2e-3, 1e-4,  1.001, 1e-3, 2e-3, 5e-4, -1.5e-3, 1e-3, -4e-4,
      0.05,  0.06, 0.01,  -2e-3, -0.08, -0.04, 0.005, 0.0,  0.03, 0.05, -0.01,   1e-3};
  m.coefficients = values;
  return m;
}

TEST(TriadFit, ExactObservationsGiveTheModelBack) {
  const TriadModel truth = KnownModel();
  ASSERT_EQ(truth.coefficients.size(), static_cast<std::size_t>(truth.layout.Size()));
  const std::vector<TriadObservation> obs =
      ExactObservations(truth, {-20.0, 0.0, 20.0, 40.0, 60.0, 80.0}, 0.0, 1);
  TriadFitOptions o;
  o.layout = truth.layout;
  o.loss = RobustLoss::kNone;
  const TriadFitResult r = FitTriad(obs, o);
  ASSERT_TRUE(r.summary.IsUsable()) << r.summary.message;
  // Noise-free: the optimum is the truth; the solver stops within its tolerances (1e-12 relative
  // cost change), far below 1e-8 in every parameter.
  for (double t : {-20.0, 5.0, 33.0, 80.0}) {
    EXPECT_LT((r.model.K(t) - truth.K(t)).cwiseAbs().maxCoeff(), 1e-8) << t;
    EXPECT_LT((r.model.Offset(t) - truth.Offset(t)).cwiseAbs().maxCoeff(), 1e-8) << t;
  }
  EXPECT_LT(r.summary.residual_rms_m_s2, 1e-9);
  EXPECT_EQ(r.summary.spanning_soaks, 6);
  EXPECT_EQ(r.summary.soaks.size(), 6u);
  EXPECT_GT(r.summary.condition_number, 1.0);
}

// Selection on noisy exact-model observations: orders the soaks support, and the recovered model
// within what the noise allows.
TEST(TriadFit, SelectionFollowsTheDataAndStaysWithinTheNoise) {
  const TriadModel truth = KnownModel();
  const double sigma = 2e-4;  // a 1-minute dwell at 10 Hz of a 5e-3 m/s^2 accelerometer
  const std::vector<TriadObservation> obs =
      ExactObservations(truth, {-20.0, 0.0, 20.0, 40.0, 60.0, 80.0}, sigma, 7);
  const TriadFitResult r = FitTriad(obs, {});
  ASSERT_TRUE(r.summary.IsUsable());
  ASSERT_EQ(r.summary.orders.size(), 9u);
  for (const TriadOrderChoice& c : r.summary.orders) {
    EXPECT_EQ(c.order, r.model.layout.order[static_cast<std::size_t>(c.parameter)]);
    EXPECT_EQ(c.chi2.size(), static_cast<std::size_t>(c.order + 1));
  }
  // The offsets' cubic (up to 0.05 m/s^2 over the range, 250 sigma) must be selected.
  EXPECT_GE(r.model.layout.order[6], 2) << r.model.layout.ToString();
  // chi2/dof of a correct model with the right sigma: 1 within its sampling spread
  // (sqrt(2/dof) ~ 0.2 for ~50 dof), generously 0.5..1.6.
  EXPECT_GT(r.summary.variance_factor, 0.5);
  EXPECT_LT(r.summary.variance_factor, 1.6);
  for (double t : {-20.0, 20.0, 80.0}) {
    for (int i = 0; i < 3; ++i) {
      // Within 5 standard deviations of the reported covariance, and that within 50 ppm.
      const double sk = r.ParameterSigma(static_cast<TriadParameter>(i), t);
      EXPECT_LT(sk, 10e-6 + 1e-6) << t;
      EXPECT_NEAR(r.model.K(t)(i, i), truth.K(t)(i, i), std::max(5 * sk, 5e-6)) << t << " " << i;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// A simulated multi-position run

class SimulatedTriad : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sensor_ = std::make_unique<chamber::SensorDescription>(TriadSensor());
    MultiPositionPlan plan;
    plan.soak_c = {-20.0, 0.0, 20.0, 40.0, 60.0, 80.0};
    plan.directions = {IcosahedronDirections()};
    chamber::SimulationOptions so;
    so.rate_hz = 10.0;
    so.seed = 11;
    const chamber::SimulationResult sim =
        chamber::Simulate(testing::MultiPositionProfile(plan), *sensor_, so);
    positions_ = std::make_unique<chamber::PositionAnalysis>(chamber::FindPositions(sim.log, {}));
    observations_ = std::make_unique<std::vector<TriadObservation>>(
        chamber::TriadObservations(*positions_, 0.5, &skipped_));
    result_ = std::make_unique<TriadFitResult>(FitTriad(*observations_, {}));
  }
  static void TearDownTestSuite() {
    result_.reset();
    observations_.reset();
    positions_.reset();
    sensor_.reset();
  }
  static std::unique_ptr<chamber::SensorDescription> sensor_;
  static std::unique_ptr<chamber::PositionAnalysis> positions_;
  static std::unique_ptr<std::vector<TriadObservation>> observations_;
  static std::unique_ptr<TriadFitResult> result_;
  static std::size_t skipped_;
};
std::unique_ptr<chamber::SensorDescription> SimulatedTriad::sensor_;
std::unique_ptr<chamber::PositionAnalysis> SimulatedTriad::positions_;
std::unique_ptr<std::vector<TriadObservation>> SimulatedTriad::observations_;
std::unique_ptr<TriadFitResult> SimulatedTriad::result_;
std::size_t SimulatedTriad::skipped_ = 0;

TEST_F(SimulatedTriad, FindsTwelvePositionsPerSoak) {
  // 12 per soak, and the first soak's settling time z up (the run starts at that soak's
  // temperature, so it is settled: a position like the others).
  EXPECT_EQ(observations_->size(), 73u) << positions_->Summary();
  // The z-up stretches (ramp and settling) move in temperature: left out.
  EXPECT_GE(skipped_, 5u);
  const TriadFitSummary& s = result_->summary;
  ASSERT_EQ(s.soaks.size(), 6u);
  for (std::size_t k = 0; k < s.soaks.size(); ++k) {
    EXPECT_TRUE(s.soaks[k].spans) << s.soaks[k].note;
    EXPECT_EQ(s.soaks[k].observations.size(), k == 0 ? 13u : 12u);
  }
  EXPECT_EQ(s.spanning_soaks, 6);
  EXPECT_FALSE(s.BriefReport().empty());
}

// The accuracy the issue asks for. Noise: 5..6e-3 m/s^2 per sample, ~550 static samples per
// dwell at 10 Hz: sigma of a position's |a| ~ 2.4e-4 m/s^2 = 25 ppm of g. A soak's 12 positions
// determine its nine parameters with ~1.5x that (the spanning matrix's conditioning), and the
// joint fit over 6 soaks averages it down: the reported sigmas of the scale factors are 9..15 ppm
// (largest at the ends of the range), so 50 ppm is 3.5..5 sigma (seed 11 gives at most 23 ppm);
// the non-orthogonality terms have sigmas of ~10 urad, 0.1 mrad is the bound (seen: at most
// 38 urad); the offsets (sigma ~1e-4 m/s^2) within 1e-3 m/s^2 (seen: at most 2.1e-4).
TEST_F(SimulatedTriad, RecoversScaleNonOrthogonalityAndOffsetsAgainstTemperature) {
  const TriadFitResult& r = *result_;
  for (const TriadSoak& soak : r.summary.soaks) {
    const double t = soak.temp_c;
    const TruthAt truth = Truth(*sensor_, t);
    const Eigen::Matrix3d k = r.model.K(t);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(k(i, i), truth.k(i, i), 50e-6) << "scale " << i << " at " << t;
      // The reported sigma is honest: the error within 5 of them.
      const double sk = r.ParameterSigma(static_cast<TriadParameter>(i), t);
      EXPECT_LT(std::abs(k(i, i) - truth.k(i, i)), 5.0 * sk + 2e-6) << i << " at " << t;
      EXPECT_NEAR(r.model.Offset(t)[i], truth.b[i], 1e-3) << "offset " << i << " at " << t;
    }
    EXPECT_NEAR(k(0, 1), truth.k(0, 1), 1e-4) << t;
    EXPECT_NEAR(k(0, 2), truth.k(0, 2), 1e-4) << t;
    EXPECT_NEAR(k(1, 2), truth.k(1, 2), 1e-4) << t;
    // The truth moves by far more than the tolerance across the range (the test can fail): a
    // constant calibration would be off by 100 ppm/degC x 50 degC.
  }
  EXPECT_GT(std::abs(Truth(*sensor_, 81.5).k(0, 0) - Truth(*sensor_, -18.5).k(0, 0)), 5e-3);
  // The variance factor: the position sigmas describe the misfit (1 within its spread, plus the
  // white-noise estimate's 5 % errors and thermometer noise).
  EXPECT_GT(r.summary.variance_factor, 0.4);
  EXPECT_LT(r.summary.variance_factor, 2.0);
  // |a| - g after the fit: the positions' noise (~2.4e-4 m/s^2).
  EXPECT_LT(r.summary.residual_rms_m_s2, 4e-4);
}

TEST_F(SimulatedTriad, PerSoakEstimatesFollowTheTruthWithinTheirSigma) {
  for (const TriadSoak& soak : result_->summary.soaks) {
    ASSERT_TRUE(soak.estimated);
    const TruthAt truth = Truth(*sensor_, soak.temp_c);
    for (int p = 0; p < 6; ++p) {
      const auto e = kTriadKEntry[static_cast<std::size_t>(p)];
      const double err = soak.estimate[static_cast<std::size_t>(p)] - truth.k(e[0], e[1]);
      // One soak alone: ~2-3x the joint sigma; within 5 of its own sigmas.
      EXPECT_LT(std::abs(err), 5.0 * soak.sigma[static_cast<std::size_t>(p)] + 2e-6)
          << ToString(static_cast<TriadParameter>(p)) << " at " << soak.temp_c;
      EXPECT_LT(soak.sigma[static_cast<std::size_t>(p)], 60e-6);
    }
  }
}

// Held-out: another run (seed, other soak temperatures inside the range, random orientations)
// compensated by the fitted model. Its |a| - g must come within 1.5x of what the true model
// achieves (the noise floor), and far below a constant (one-temperature) calibration.
TEST_F(SimulatedTriad, HeldOutPositionsCompensateToTheNoiseFloor) {
  MultiPositionPlan plan;
  plan.soak_c = {-10.0, 30.0, 70.0};
  plan.directions = {testing::RandomDirections(8, 3), testing::RandomDirections(8, 4),
                     testing::RandomDirections(8, 5)};
  chamber::SimulationOptions so;
  so.rate_hz = 10.0;
  so.seed = 99;
  const chamber::SimulationResult sim =
      chamber::Simulate(testing::MultiPositionProfile(plan), *sensor_, so);
  const std::vector<TriadObservation> held =
      chamber::TriadObservations(chamber::FindPositions(sim.log, {}), 0.5);
  ASSERT_GE(held.size(), 20u);
  // A constant calibration: the per-soak estimate of the soak nearest 25 degC.
  const TriadSoak* room = nullptr;
  for (const TriadSoak& s : result_->summary.soaks)
    if (!room || std::abs(s.temp_c - 25.0) < std::abs(room->temp_c - 25.0)) room = &s;
  TriadModel constant = TriadModel::Identity(TemperatureScale{-40, 85}, TriadLayout::Uniform(0));
  constant.coefficients.assign(room->estimate.begin(), room->estimate.end());
  double fitted = 0, ideal = 0, flat = 0;
  for (const TriadObservation& o : held) {
    const TruthAt truth = Truth(*sensor_, o.temp_c);
    const double g = kStandardGravityM_S2;
    fitted += std::pow(result_->model.Correct(o.temp_c, o.accel_m_s2).norm() - g, 2);
    ideal += std::pow((truth.k * (o.accel_m_s2 - truth.b)).norm() - g, 2);
    flat += std::pow(constant.Correct(o.temp_c, o.accel_m_s2).norm() - g, 2);
  }
  EXPECT_LT(std::sqrt(fitted), 1.5 * std::sqrt(ideal));
  EXPECT_GT(std::sqrt(flat), 5.0 * std::sqrt(fitted));
}

// ---------------------------------------------------------------------------------------------
// Refusals

TEST(TriadFit, RefusesPositionsThatDoNotSpanTheSphere) {
  const TriadModel truth = KnownModel();
  std::vector<TriadObservation> obs;
  for (double t : {-20.0, 20.0, 60.0})
    for (int k = 0; k < 12; ++k) {
      TriadObservation o;
      const Eigen::Vector3d u(0, 0, k % 2 == 0 ? 1.0 : -1.0);
      o.accel_m_s2 = truth.K(t).inverse() * (kStandardGravityM_S2 * u) + truth.Offset(t);
      o.temp_c = t + 0.01 * k;
      o.sigma_m_s2 = 2e-4;
      obs.push_back(o);
    }
  try {
    FitTriad(obs, {});
    FAIL() << "z up and z down only were fitted";
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kNotObservable);
    EXPECT_NE(std::string(e.what()).find("do not span the sphere"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no soak"), std::string::npos) << e.what();
  }
  const std::vector<Eigen::Vector3d> zz = {{0, 0, 1},  {0, 0, -1}, {0, 0, 1},
                                           {0, 0, -1}, {0, 0, 1},  {0, 0, -1},
                                           {0, 0, 1},  {0, 0, -1}, {0, 0, 1}};
  EXPECT_TRUE(std::isinf(SpanningCondition(zz)));
  // Six axis directions: the quadratic cross terms (u_x u_y, ...) are zero everywhere: no span.
  const std::vector<Eigen::Vector3d> six = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                            {0, -1, 0}, {0, 0, 1},  {0, 0, -1},
                                            {1, 0, 0},  {0, 1, 0},  {0, 0, 1}};
  EXPECT_TRUE(std::isinf(SpanningCondition(six)));
  const auto ico = IcosahedronDirections();
  EXPECT_LT(SpanningCondition(ico), 10.0);
}

TEST(TriadFit, RefusesOneTemperatureOnly) {
  const std::vector<TriadObservation> obs = ExactObservations(KnownModel(), {25.0}, 2e-4, 3);
  try {
    FitTriad(obs, {});
    FAIL() << "one temperature was fitted against temperature";
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kNotObservable);
    EXPECT_NE(std::string(e.what()).find("only 1 soak temperature"), std::string::npos) << e.what();
  }
}

// Enough temperatures, but the positions span the sphere at one of them only (the unit was
// turned through 12 orientations at 25 degC and only flipped z up / z down at the others).
TEST(TriadFit, RefusesPositionsThatSpanAtOneTemperatureOnly) {
  const TriadModel truth = KnownModel();
  std::vector<TriadObservation> obs = ExactObservations(truth, {25.0}, 2e-4, 4);
  for (double t : {-20.0, 70.0})
    for (int k = 0; k < 12; ++k) {
      TriadObservation o;
      const Eigen::Vector3d u(0, 0, k % 2 == 0 ? 1.0 : -1.0);
      o.accel_m_s2 = truth.K(t).inverse() * (kStandardGravityM_S2 * u) + truth.Offset(t);
      o.temp_c = t;
      o.sigma_m_s2 = 2e-4;
      obs.push_back(o);
    }
  try {
    FitTriad(obs, {});
    FAIL() << "a triad against temperature from one spanning soak";
  } catch (const FitError& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.kind(), FitErrorKind::kNotObservable);
    EXPECT_NE(m.find("only 1 soak temperature"), std::string::npos) << m;
    EXPECT_NE(m.find("-20.0 degC: its 12 gravity directions do not span"), std::string::npos) << m;
    EXPECT_NE(m.find("25.0 degC: spans"), std::string::npos) << m;
  }
}

TEST(TriadFit, RefusesTooFewPositionsAndUndeterminedOrders) {
  std::vector<TriadObservation> obs = ExactObservations(KnownModel(), {0.0, 40.0}, 2e-4, 3);
  const std::vector<TriadObservation> few(obs.begin(), obs.begin() + 5);
  try {
    FitTriad(few, {});
    FAIL();
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kBadInput);
    EXPECT_NE(std::string(e.what()).find("5 static positions"), std::string::npos) << e.what();
  }
  // Two spanning soaks: order 1 (the summary says why); order 2 cannot be determined.
  const TriadFitResult two = FitTriad(obs, {});
  EXPECT_EQ(two.model.layout.order, TriadLayout::Uniform(1).order);
  TriadFitOptions o;
  o.layout = TriadLayout::Uniform(2);
  EXPECT_THROW(FitTriad(obs, o), FitError);
  obs[3].sigma_m_s2 = 0.0;
  EXPECT_THROW(FitTriad(obs, {}), FitError);
  TriadFitOptions bad;
  bad.gravity_m_s2 = 1.0;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("gravity_m_s2"), std::string::npos);
}

// A disturbed position (a knock on the table: 30 sigma on |a|) is down-weighted by the Huber loss.
TEST(TriadFit, RobustLossDownweightsADisturbedPosition) {
  const TriadModel truth = KnownModel();
  std::vector<TriadObservation> obs =
      ExactObservations(truth, {-20.0, 0.0, 20.0, 40.0, 60.0, 80.0}, 2e-4, 9);
  obs[20].accel_m_s2 *= 1.0 + 30 * 2e-4 / kStandardGravityM_S2;
  TriadFitOptions o;
  o.layout = truth.layout;
  const TriadFitResult robust = FitTriad(obs, o);
  o.loss = RobustLoss::kNone;
  const TriadFitResult plain = FitTriad(obs, o);
  EXPECT_GT(robust.summary.outlier_fraction, 0.0);
  const double t = obs[20].temp_c;
  const double err_robust = std::abs(robust.model.K(t)(0, 0) - truth.K(t)(0, 0)) +
                            std::abs(robust.model.K(t)(2, 2) - truth.K(t)(2, 2));
  const double err_plain = std::abs(plain.model.K(t)(0, 0) - truth.K(t)(0, 0)) +
                           std::abs(plain.model.K(t)(2, 2) - truth.K(t)(2, 2));
  EXPECT_LT(err_robust, err_plain);
}

}  // namespace
}  // namespace thermocal::models
