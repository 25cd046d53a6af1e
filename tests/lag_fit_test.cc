// The thermal lag fit (thermal_models/lag_fit.h): the prediction against the analytic ramp
// response, recovery of tau and self-heating from simulated chamber runs (1 and 2 nodes, irregular
// sampling and gaps), the sensitivity Jacobian of the Ceres cost against central differences,
// decimation invariance, refusals and integration failures.
#include "thermal_models/lag_fit.h"

#include <fmt/core.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "jacobian_check.h"
#include "thermal_models/internal/lag_cost.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::models {
namespace {

using chamber::Column;
using thermocal::testing::JacobianMatchesCentralDifferences;
using thermocal::testing::JacobianTolerance;

// Truth of the simulated unit (chamber air -> case -> die): the die thermometer is the sensor
// temperature. From the case the die is ONE node (tau = die); from the chamber air it is TWO
// (case, die).
constexpr double kAirTauS = 120.0, kCaseTauS = 420.0, kDieTauS = 90.0, kSelfHeatingC = 1.5;

std::string SensorJson(double sensor_noise_c, double quantisation_c) {
  return R"({"format": "thermocal.sensor", "version": 1, "name": "lag-test",
    "thermal": {"chamber_air_tau_s": )" +
         std::to_string(kAirTauS) + R"(, "case_tau_s": )" + std::to_string(kCaseTauS) +
         R"(, "die_tau_s": )" + std::to_string(kDieTauS) + R"(, "self_heating_c": )" +
         std::to_string(kSelfHeatingC) + R"(},
    "thermometers": {"sensor": {"noise_c": )" +
         std::to_string(sensor_noise_c) + R"(, "quantisation_c": )" +
         std::to_string(quantisation_c) + R"(},
                     "case": {"noise_c": 0.02}, "chamber": {"noise_c": 0.05}},
    "channels": {"gyro_x_rad_s": {"offset_coefficients": [0.001, 1e-5], "noise_sigma": 1e-4}}})";
}

// Calibration profile: -40 -> +85 degC at 1 degC/min with soaks (about 6.7 h).
constexpr const char* kProfileA = R"({"format": "thermocal.profile", "version": 1, "name": "a",
  "start_c": 25, "steps": [{"soak": 30}, {"ramp": 85, "rate_c_per_min": 1.0}, {"soak": 60},
  {"ramp": -40, "rate_c_per_min": 1.0}, {"soak": 60}, {"ramp": 25, "rate_c_per_min": 1.0}]})";
// Held-out profile: other range, 2 degC/min ramps and a step-like fast ramp.
constexpr const char* kProfileB = R"({"format": "thermocal.profile", "version": 1, "name": "b",
  "start_c": 10, "steps": [{"soak": 20}, {"ramp": 60, "rate_c_per_min": 2.0}, {"soak": 40},
  {"ramp": -20, "rate_c_per_min": 0.5}, {"soak": 30}, {"ramp": 40, "rate_c_per_min": 3.0},
  {"soak": 30}]})";

chamber::SimulationResult Simulate(const char* profile_json, std::uint64_t seed,
                                   double sensor_noise_c = 0.02, double quantisation_c = 0.0,
                                   double rate_hz = 1.0) {
  const chamber::Profile profile = chamber::ParseProfile(profile_json, "profile");
  const chamber::SensorDescription sensor =
      chamber::ParseSensor(SensorJson(sensor_noise_c, quantisation_c), "sensor");
  chamber::SimulationOptions options;
  options.rate_hz = rate_hz;
  options.seed = seed;
  return chamber::Simulate(profile, sensor, options);
}

LagSeries Series(const chamber::ChamberLog& log, Column drive) {
  LagSeries s;
  s.time_s = log.time();
  s.drive_c = log[drive];
  s.sensor_c = log[Column::kSensorTemp];
  return s;
}

double Rms(const std::vector<double>& a, const std::vector<double>& b) {
  double ss = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) ss += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(ss / static_cast<double>(a.size()));
}

// Acceptance of the issue: tau within 5 % of the truth on held-out runs; the predicted sensor
// temperature within 0.1 degC RMS on a run with another profile. The thermometer noise (0.02 degC
// per 1 Hz sample) alone would allow far tighter bounds (the fitted standard errors are ~0.1 %),
// so the 5 % bound also covers the drive noise (errors in variables) and the decimation.
constexpr double kTauRelTol = 0.05;
constexpr double kPredictionRmsTolC = 0.1;

// ---------------------------------------------------------------------------------------------

TEST(LagPrediction, OneNodeRampMatchesAnalyticResponse) {
  // T(t) = T0 + q + r (t - tau (1 - exp(-t/tau))) from the steady state T0 + q.
  const double t0_c = -20.0, r = 1.0 / 60.0, tau = 150.0, q = 0.8;
  LagSeries drive;
  for (double t = 0.0; t <= 3600.0; t += 1.0) {
    drive.time_s.push_back(t);
    drive.drive_c.push_back(t0_c + r * t);
  }
  ThermalChainOptions tight;
  tight.rel_tol = 1e-11;
  tight.abs_tol_c = 1e-11;
  auto analytic = [&](double t) { return t0_c + q + r * (t - tau * (1.0 - std::exp(-t / tau))); };

  LagModel model{{tau}, q, 0.0, GapPolicy::kInterpolate};
  const std::vector<double> exact = PredictLag(model, drive, tight);
  double worst = 0.0;
  for (std::size_t j = 0; j < exact.size(); ++j)
    worst = std::max(worst, std::abs(exact[j] - analytic(drive.time_s[j])));
  EXPECT_LT(worst, 1e-6);  // CVODE at 1e-11 tolerances: the issue's 1e-6 degC

  // Through 10 s blocks: a linear drive is reproduced exactly by its block means, so only the
  // linear interpolation of the prediction between knots is left: below h^2 max|T''| / 8 with
  // T'' = r/tau exp(-t/tau) <= r/tau.
  model.decimate_s = 10.0;
  const std::vector<double> decimated = PredictLag(model, drive, tight);
  const double bound = 10.0 * 10.0 * r / tau / 8.0;
  worst = 0.0;
  for (std::size_t j = 0; j < decimated.size(); ++j)
    worst = std::max(worst, std::abs(decimated[j] - analytic(drive.time_s[j])));
  EXPECT_LT(worst, bound);
  EXPECT_GT(worst, 0.0);
}

TEST(LagFit, RecoversOneNodeFromCaseAndPredictsAnotherProfile) {
  const chamber::SimulationResult a = Simulate(kProfileA, 11);
  LagFitOptions options;
  const LagFitResult fit = FitLag({Series(a.log, Column::kCaseTemp)}, options);
  ASSERT_TRUE(fit.summary.IsUsable()) << fit.summary.BriefReport();
  ASSERT_EQ(fit.model.num_nodes(), 1);
  EXPECT_NEAR(fit.model.tau_s[0], kDieTauS, kTauRelTol * kDieTauS);
  // q: the mean of ~24000 samples of 0.02 degC noise on both thermometers: ~2e-4 degC; 0.01 degC.
  EXPECT_NEAR(fit.model.self_heating_c, kSelfHeatingC, 0.01);
  // Standard errors: positive and consistent with the actual error (3 sigma + the drive-noise
  // bias allowance of 1 %).
  EXPECT_GT(fit.std_errors(0), 0.0);
  EXPECT_LT(std::abs(fit.model.tau_s[0] - kDieTauS), 3.0 * fit.std_errors(0) + 0.01 * kDieTauS);
  // In-sample prediction RMS is the thermometer noise (0.02 degC) and a little drive noise.
  EXPECT_LT(fit.prediction_rms_c, 0.03);
  EXPECT_EQ(fit.covariance.rows(), 2);

  // Held-out run, another profile and seed: predicted sensor temperature within 0.1 degC RMS of
  // the noise-free die temperature (and of the measured one: noise 0.02 degC).
  const chamber::SimulationResult b = Simulate(kProfileB, 12);
  LagSeries drive_b = Series(b.log, Column::kCaseTemp);
  drive_b.sensor_c.clear();
  const std::vector<double> pred = PredictLag(fit.model, drive_b);
  EXPECT_LT(Rms(pred, b.die_c), kPredictionRmsTolC);
  EXPECT_LT(Rms(pred, b.log[Column::kSensorTemp]), kPredictionRmsTolC);
  // ... while the case temperature itself is far off (the lag matters).
  EXPECT_GT(Rms(b.log[Column::kCaseTemp], b.die_c), 10.0 * Rms(pred, b.die_c));
}

TEST(LagFit, RecoversTwoNodesFromChamber) {
  const chamber::SimulationResult a = Simulate(kProfileA, 21);
  LagFitOptions options;
  options.num_nodes = 2;
  const LagFitResult fit = FitLag({Series(a.log, Column::kChamberTemp)}, options);
  ASSERT_TRUE(fit.summary.IsUsable()) << fit.summary.BriefReport();
  ASSERT_EQ(fit.model.num_nodes(), 2);
  // The order is unobservable: reported largest first, i.e. (case, die).
  EXPECT_NEAR(fit.model.tau_s[0], kCaseTauS, kTauRelTol * kCaseTauS);
  EXPECT_NEAR(fit.model.tau_s[1], kDieTauS, kTauRelTol * kDieTauS);
  EXPECT_NEAR(fit.model.self_heating_c, kSelfHeatingC, 0.02);

  const chamber::SimulationResult b = Simulate(kProfileB, 22);
  LagSeries drive_b = Series(b.log, Column::kChamberTemp);
  const std::vector<double> pred = PredictLag(fit.model, drive_b);
  EXPECT_LT(Rms(pred, b.die_c), kPredictionRmsTolC);
}

TEST(LagFit, IrregularSamplingAndGaps) {
  const chamber::SimulationResult a = Simulate(kProfileA, 31);
  const LagSeries full = Series(a.log, Column::kCaseTemp);
  // Keep a random 40 % of the rows (irregular spacing), and cut two gaps of 15 min: one inside
  // the first ramp (the drive is linear there, so interpolating across it is right) and one in
  // the cold soak.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  LagSeries s;
  auto in_gap = [](double t) {
    return (t > 3600.0 && t < 4500.0) || (t > 4.0 * 3600.0 + 600.0 && t < 4.0 * 3600.0 + 1500.0);
  };
  for (std::size_t j = 0; j < full.time_s.size(); ++j) {
    const double t = full.time_s[j];
    if (in_gap(t) || (j > 0 && u(rng) > 0.4)) continue;
    if (!s.time_s.empty() && t - s.time_s.back() > 600.0) s.break_rows.push_back(s.time_s.size());
    s.time_s.push_back(t);
    s.drive_c.push_back(full.drive_c[j]);
    s.sensor_c.push_back(full.sensor_c[j]);
  }
  ASSERT_EQ(s.break_rows.size(), 2u);
  const LagFitResult fit = FitLag({s}, LagFitOptions{});
  ASSERT_TRUE(fit.summary.IsUsable()) << fit.summary.BriefReport();
  EXPECT_NEAR(fit.model.tau_s[0], kDieTauS, kTauRelTol * kDieTauS);
  EXPECT_NEAR(fit.model.self_heating_c, kSelfHeatingC, 0.02);
  // The prediction on the gappy rows stays at the noise level (no jump across the gaps).
  LagSeries drive = s;
  const std::vector<double> pred = PredictLag(fit.model, drive);
  std::vector<double> truth;
  std::size_t k = 0;
  for (double t : s.time_s) {
    while (a.log.time()[k] < t) ++k;
    truth.push_back(a.die_c[k]);
  }
  EXPECT_LT(Rms(pred, truth), kPredictionRmsTolC);
}

TEST(LagFit, QuantisedSensorThermometerAndFittedInitialState) {
  // A 1 degC thermometer (the case the lag model exists for) and a run that does NOT start at
  // steady state: the first 20 min of the log are dropped mid-ramp, so the initial state is fitted.
  const chamber::SimulationResult a = Simulate(kProfileA, 41, 0.05, 1.0);
  LagSeries s = Series(a.log, Column::kCaseTemp);
  const std::size_t cut = 30 * 60 + 20 * 60;  // 20 min into the first ramp (1 Hz rows)
  s.time_s.erase(s.time_s.begin(), s.time_s.begin() + cut);
  s.drive_c.erase(s.drive_c.begin(), s.drive_c.begin() + cut);
  s.sensor_c.erase(s.sensor_c.begin(), s.sensor_c.begin() + cut);
  LagFitOptions options;
  options.initial_state = LagInitialState::kFitted;
  const LagFitResult fit = FitLag({s}, options);
  ASSERT_TRUE(fit.summary.IsUsable()) << fit.summary.BriefReport();
  EXPECT_NEAR(fit.model.tau_s[0], kDieTauS, kTauRelTol * kDieTauS);
  // Quantisation error (uniform, 1/sqrt(12) degC per sample, dithered by the 0.05 degC noise
  // and by the ramps) averages out over the run: q within 0.05 degC.
  EXPECT_NEAR(fit.model.self_heating_c, kSelfHeatingC, 0.05);
  ASSERT_EQ(fit.logs[0].initial_c.size(), 1u);
  EXPECT_NEAR(fit.logs[0].initial_c[0], a.die_c[cut], 0.1);
  EXPECT_EQ(fit.names.back(), "log1_initial_0_c");
  // The result is in the layout's stacked order, sized as the layout says.
  const LagParameterLayout layout(1, LagInitialState::kFitted, 1);
  ASSERT_EQ(fit.values.size(), layout.size());
  ASSERT_EQ(fit.covariance.rows(), layout.size());
  for (int k = 0; k < layout.size(); ++k) EXPECT_EQ(fit.names[k], layout.Name(k));
  EXPECT_EQ(fit.values(layout.log_tau(0)), fit.model.tau_s[0]);
  EXPECT_EQ(fit.values(layout.self_heating()), fit.model.self_heating_c);
  EXPECT_EQ(fit.values(layout.initial(0, 0)), fit.logs[0].initial_c[0]);
}

TEST(LagFit, DecimationDoesNotChangeTheResult) {
  // A 2.8 h run (25 -> 70 -> 25 degC at 1 degC/min with soaks) at 1 Hz, fitted on every row and
  // on 10 s (the default, 0.1 Hz) and 30 s blocks.
  constexpr const char* kShort = R"({"format": "thermocal.profile", "version": 1, "name": "short",
    "start_c": 25, "steps": [{"soak": 20}, {"ramp": 70, "rate_c_per_min": 1.0}, {"soak": 30},
    {"ramp": 25, "rate_c_per_min": 1.0}, {"soak": 20}]})";
  const chamber::SimulationResult a = Simulate(kShort, 51);
  const LagSeries s = Series(a.log, Column::kCaseTemp);
  std::vector<double> taus, qs;
  for (double block_s : {0.0, 10.0, 30.0}) {
    LagFitOptions options;
    options.decimate_s = block_s;
    const LagFitResult fit = FitLag({s}, options);
    ASSERT_TRUE(fit.summary.IsUsable()) << block_s << ": " << fit.summary.BriefReport();
    taus.push_back(fit.model.tau_s[0]);
    qs.push_back(fit.model.self_heating_c);
  }
  // Block averaging commutes with the linear chain; what is left (piecewise-linear drive between
  // block means, the noise of the drive averaged differently) moves tau by far less than its 5 %
  // acceptance: 0.5 % between rates (the standard error of tau here is ~0.3 %), q by less than
  // 0.005 degC.
  for (std::size_t i = 1; i < taus.size(); ++i) {
    EXPECT_NEAR(taus[i], taus[0], 0.005 * taus[0]) << "block " << i;
    EXPECT_NEAR(qs[i], qs[0], 0.005) << "block " << i;
  }
  EXPECT_NEAR(taus[1], kDieTauS, kTauRelTol * kDieTauS);
}

TEST(LagFit, FastIntegratorOptionsGiveTheSameFit) {
  // The fit's default integration (no stop times at the samples, no sensitivity error control)
  // against stop times at every sample with sensitivity error control: the same tau and q to far
  // below their standard errors (what is left is the integrator's error, ~1e-4 degC).
  const chamber::SimulationResult a = Simulate(kProfileA, 11);
  const LagSeries s = Series(a.log, Column::kCaseTemp);
  LagFitOptions fast;
  LagFitOptions stops;
  stops.chain.stop_at_drive_samples = true;
  stops.chain.sensitivity_error_control = true;
  const LagFitResult f = FitLag({s}, fast);
  const LagFitResult g = FitLag({s}, stops);
  ASSERT_TRUE(f.summary.IsUsable()) << f.summary.BriefReport();
  ASSERT_TRUE(g.summary.IsUsable()) << g.summary.BriefReport();
  EXPECT_NEAR(f.model.tau_s[0], g.model.tau_s[0], 0.1 * g.std_errors(0));
  EXPECT_NEAR(f.model.self_heating_c, g.model.self_heating_c, 0.1 * g.std_errors(1));
  EXPECT_LT(f.summary.chain.steps, g.summary.chain.steps);
}

/// The residuals of `cost` at `blocks` (its parameter blocks), and its Jacobian `jac` (one m x
/// size matrix per block) when not null.
Eigen::VectorXd CostResiduals(const LagCostFunction& cost,
                              const std::vector<std::vector<double>>& blocks,
                              std::vector<Eigen::MatrixXd>* jac = nullptr) {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Index m = cost.num_residuals();
  std::vector<const double*> params;
  for (const auto& b : blocks) params.push_back(b.data());
  std::vector<RowMajor> row_major;  // Ceres' layout of a block's Jacobian
  std::vector<double*> jac_ptrs;
  for (const auto& b : blocks) row_major.emplace_back(m, static_cast<Eigen::Index>(b.size()));
  for (auto& j : row_major) jac_ptrs.push_back(j.data());
  Eigen::VectorXd r(m);
  EXPECT_TRUE(cost.Evaluate(params.data(), r.data(), jac != nullptr ? jac_ptrs.data() : nullptr))
      << cost.last_error();
  if (jac != nullptr) jac->assign(row_major.begin(), row_major.end());
  return r;
}

/// The cost's sensitivity Jacobian, block by block, against central differences of its residuals
/// (tests/jacobian_check.h).
void ExpectJacobianMatchesCentralDifferences(const LagCostFunction& cost,
                                             const std::vector<std::vector<double>>& blocks) {
  const LagParameterLayout& layout = cost.layout();
  ASSERT_EQ(static_cast<int>(blocks.size()), layout.num_blocks());
  std::vector<Eigen::MatrixXd> jac;
  CostResiduals(cost, blocks, &jac);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      std::vector<std::vector<double>> moved = blocks;
      moved[b].assign(x.data(), x.data() + x.size());
      return CostResiduals(cost, moved);
    };
    const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(
        blocks[b].data(), static_cast<Eigen::Index>(blocks[b].size()));
    // Step 1e-3 (in ln tau, degC): the integrator's global error (~1e-8 degC over a run with
    // stop times at every knot) divided by the step gives ~1e-5 of difference noise; the
    // truncation error h^2/6 |r'''| ~ 1e-7 relative. A wrong Jacobian (a missing tau factor, a
    // wrong node) is off by O(1). One tolerance for every scalar of both blocks: the residuals
    // are linear in q and in the initial state (no truncation error), but their columns carry the
    // same integration noise as the ln tau columns (measured: worst differences 0.7e-5 to 4e-5 on
    // every column of the three cases below, 5x under 2e-4 x max(1, column scale)).
    const JacobianTolerance tol{
        .step = 1e-3, .rel = 2e-4, .abs = 0.0, .scale_floor = 1.0, .step_relative = false};
    const auto name = [&](int k) {
      const int stacked = b == LagParameterLayout::kSharedBlock ? k : layout.initial(0, k);
      return fmt::format("block {} ({})", b, layout.Name(stacked));
    };
    EXPECT_TRUE(JacobianMatchesCentralDifferences(jac[b], f, x0, {tol}, name));
    for (Eigen::Index k = 0; k < jac[b].cols(); ++k)
      EXPECT_GT(jac[b].col(k).cwiseAbs().maxCoeff(), 1e-3)
          << name(static_cast<int>(k)) << ": derivative vanishes";
  }
}

TEST(LagCost, SensitivityJacobianMatchesCentralDifferences) {
  const chamber::SimulationResult a = Simulate(kProfileB, 61);
  const LagSeries s = Decimate(Series(a.log, Column::kChamberTemp), 30.0).series;
  ThermalChainOptions tight;
  tight.rel_tol = 1e-11;
  tight.abs_tol_c = 1e-11;
  tight.reinit_at_drive_samples = false;
  {
    LagCostFunction cost(s, 1, LagInitialState::kSteadyState, GapPolicy::kInterpolate, tight);
    ExpectJacobianMatchesCentralDifferences(cost, {{std::log(200.0), 0.7}});
  }
  {
    LagCostFunction cost(s, 2, LagInitialState::kSteadyState, GapPolicy::kInterpolate, tight);
    ExpectJacobianMatchesCentralDifferences(cost, {{std::log(300.0), std::log(60.0), 1.2}});
  }
  {
    LagCostFunction cost(s, 2, LagInitialState::kFitted, GapPolicy::kHold, tight);
    ExpectJacobianMatchesCentralDifferences(cost,
                                            {{std::log(300.0), std::log(60.0), 1.2}, {12.0, 9.0}});
  }
}

TEST(LagParameterLayout, PackUnpackRoundTripsAndMatchesTheCostBlocks) {
  const chamber::SimulationResult a = Simulate(kProfileB, 71);
  const LagSeries s = Decimate(Series(a.log, Column::kCaseTemp), 60.0).series;
  for (int n : {1, 2})
    for (LagInitialState state : {LagInitialState::kSteadyState, LagInitialState::kFitted}) {
      SCOPED_TRACE(fmt::format("{} nodes, {}", n, ToString(state)));
      LagModel model;
      model.tau_s = n == 1 ? std::vector<double>{250.0} : std::vector<double>{420.0, 90.0};
      model.self_heating_c = 1.5;
      const std::size_t num_logs = 3;
      const LagParameterLayout layout(n, state, num_logs);

      // pack -> unpack: the same model (tau through ln and exp: a few rounding units).
      const std::vector<double> shared = layout.PackShared(model);
      ASSERT_EQ(static_cast<int>(shared.size()), layout.shared_size());
      EXPECT_DOUBLE_EQ(shared[layout.log_tau(0)], std::log(model.tau_s[0]));
      LagModel back;
      back.decimate_s = 7.0;
      layout.UnpackShared(shared.data(), &back);
      ASSERT_EQ(back.num_nodes(), n);
      for (int i = 0; i < n; ++i)
        EXPECT_NEAR(back.tau_s[i], model.tau_s[i], 1e-12 * model.tau_s[i]);
      EXPECT_EQ(back.self_heating_c, model.self_heating_c);
      EXPECT_EQ(back.decimate_s, 7.0);  // only tau and q come from the block

      // The chain the cost integrates: the model's own chain parameters.
      const std::vector<double> initial_c =
          n == 1 ? std::vector<double>{31.0} : std::vector<double>{29.0, 31.0};
      const bool fitted = state == LagInitialState::kFitted;
      const double* blocks[2] = {shared.data(), fitted ? initial_c.data() : nullptr};
      const ThermalChainParams chain = layout.ChainParams(blocks);
      const ThermalChainParams expected =
          model.ChainParams(fitted ? initial_c : std::vector<double>{});
      ASSERT_EQ(chain.tau_s.size(), expected.tau_s.size());
      for (int i = 0; i < n; ++i)
        EXPECT_NEAR(chain.tau_s[i], expected.tau_s[i], 1e-12 * expected.tau_s[i]);
      EXPECT_EQ(chain.self_heating_c, expected.self_heating_c);
      EXPECT_EQ(chain.self_heating_node, expected.self_heating_node);
      EXPECT_EQ(chain.initial_c, expected.initial_c);

      // Block sizes are the cost's.
      const LagCostFunction cost(s, n, state, GapPolicy::kInterpolate, LagFitOptions{}.chain);
      ASSERT_EQ(static_cast<int>(cost.parameter_block_sizes().size()), layout.num_blocks());
      EXPECT_EQ(cost.parameter_block_sizes()[LagParameterLayout::kSharedBlock],
                layout.shared_size());
      if (fitted) {
        EXPECT_EQ(cost.parameter_block_sizes()[LagParameterLayout::kInitialBlock],
                  layout.initial_size());
      }

      // Stacked: every index once, in Stack's order, named as FitLag names them.
      std::vector<std::vector<double>> initial(num_logs);
      for (std::size_t l = 0; l < num_logs; ++l)
        for (int i = 0; i < layout.initial_size(); ++i) initial[l].push_back(100.0 * l + i);
      const Eigen::VectorXd stacked = layout.Stack(shared, initial);
      ASSERT_EQ(stacked.size(), layout.size());
      EXPECT_EQ(layout.size(), n + 1 + (fitted ? n * static_cast<int>(num_logs) : 0));
      std::vector<int> seen(static_cast<std::size_t>(layout.size()), 0);
      for (int i = 0; i < n; ++i) {
        EXPECT_EQ(stacked(layout.log_tau(i)), shared[layout.log_tau(i)]);
        EXPECT_EQ(layout.Name(layout.log_tau(i)), fmt::format("tau_{}_s", i));
        ++seen[layout.log_tau(i)];
      }
      EXPECT_EQ(stacked(layout.self_heating()), model.self_heating_c);
      EXPECT_EQ(layout.Name(layout.self_heating()), "self_heating_c");
      ++seen[layout.self_heating()];
      if (fitted) {
        for (std::size_t l = 0; l < num_logs; ++l)
          for (int i = 0; i < n; ++i) {
            EXPECT_EQ(stacked(layout.initial(l, i)), initial[l][layout.initial_node(i)]);
            EXPECT_EQ(layout.Name(layout.initial(l, i)),
                      fmt::format("log{}_initial_{}_c", l + 1, i));
            ++seen[layout.initial(l, i)];
          }
      }
      EXPECT_EQ(seen, std::vector<int>(seen.size(), 1));
    }
}

TEST(LagFit, RefusesWhenTheDriveNeverChanges) {
  constexpr const char* kSoak = R"({"format": "thermocal.profile", "version": 1, "name": "soak",
    "start_c": 25, "steps": [{"soak": 120}]})";
  const chamber::SimulationResult a = Simulate(kSoak, 71);
  const LagFitResult fit = FitLag({Series(a.log, Column::kCaseTemp)}, LagFitOptions{});
  EXPECT_FALSE(fit.summary.IsUsable());
  EXPECT_EQ(fit.summary.status, LagFitStatus::kNotObservable);
  EXPECT_NE(fit.summary.message.find("never changes"), std::string::npos) << fit.summary.message;
  EXPECT_NE(fit.summary.message.find("tau unobservable"), std::string::npos);
}

TEST(LagFit, RefusesTooLittleExcitation) {
  // A drive that only ever ramps at one rate, seen after the start-up transient has died out,
  // with the initial state fitted: the sensor is D(t) - r tau + q, so only q - r tau is observable
  // and tau is not (its sensitivity is -r times that of q, up to the noise).
  constexpr const char* kRamp = R"({"format": "thermocal.profile", "version": 1, "name": "ramp",
    "start_c": -20, "steps": [{"ramp": 60, "rate_c_per_min": 0.25}]})";
  const chamber::SimulationResult a = Simulate(kRamp, 72);
  LagSeries s = Series(a.log, Column::kCaseTemp);
  // The noise-free case temperature as the drive: a noisy drive would make tau weakly observable
  // through the smoothing of its noise (a small tau passes more of the drive's noise into the
  // prediction), which is not the excitation this test is about.
  s.drive_c = a.case_c;
  const std::size_t cut = 3600;  // 1 h: the transient (slowest tau 420 s) is down to 2e-4
  s.time_s.erase(s.time_s.begin(), s.time_s.begin() + cut);
  s.drive_c.erase(s.drive_c.begin(), s.drive_c.begin() + cut);
  s.sensor_c.erase(s.sensor_c.begin(), s.sensor_c.begin() + cut);
  LagFitOptions options;
  options.initial_state = LagInitialState::kFitted;
  const LagFitResult fit = FitLag({s}, options);
  EXPECT_EQ(fit.summary.status, LagFitStatus::kNotObservable) << fit.summary.BriefReport();
  EXPECT_FALSE(fit.summary.IsUsable());
  EXPECT_NE(fit.summary.message.find("tau_0_s"), std::string::npos) << fit.summary.message;
}

TEST(LagFit, FailedIntegrationIsATypedErrorNotANaN) {
  const chamber::SimulationResult a = Simulate(kProfileA, 81);
  LagSeries s = Series(a.log, Column::kCaseTemp);
  LagFitOptions options;
  options.chain.max_steps = 1;  // CVODE cannot cross a 600 s interval in one step from rest
  options.decimate_s = 600.0;
  const LagFitResult fit = FitLag({s}, options);
  EXPECT_EQ(fit.summary.status, LagFitStatus::kIntegrationFailed) << fit.summary.BriefReport();
  EXPECT_NE(fit.summary.message.find("CV_TOO_MUCH_WORK"), std::string::npos) << fit.summary.message;

  LagModel model{{90.0}, 0.0, 600.0, GapPolicy::kInterpolate};
  s.sensor_c.clear();
  EXPECT_THROW(PredictLag(model, s, options.chain), SundialsError);
}

TEST(LagFit, RejectsInvalidOptionsAndSeries) {
  LagFitOptions options;
  options.num_nodes = 3;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("num_nodes"), std::string::npos);
  LagSeries bad;
  bad.time_s = {0.0, 1.0, 1.0};
  bad.drive_c = {1.0, 2.0, 3.0};
  bad.sensor_c = {1.0, 2.0, 3.0};
  EXPECT_THROW(FitLag({bad}, LagFitOptions{}), std::invalid_argument);
}

TEST(LagDecimate, BlockMeansNeverCrossBreaks) {
  LagSeries s;
  for (int j = 0; j < 30; ++j) {
    s.time_s.push_back(j < 15 ? j : j + 100.0);
    s.drive_c.push_back(j);
    s.sensor_c.push_back(2.0 * j);
  }
  s.break_rows = {15};
  const DecimatedSeries d = Decimate(s, 10.0);
  // Stretch 1: t = 0..14 -> blocks [0,10), [10,15); stretch 2: t = 115..129 -> [115,125),
  // [125,130).
  ASSERT_EQ(d.series.time_s.size(), 4u);
  EXPECT_EQ(d.series.break_rows, std::vector<std::size_t>{2});
  EXPECT_DOUBLE_EQ(d.series.time_s[0], 4.5);
  EXPECT_DOUBLE_EQ(d.series.drive_c[1], 12.0);
  EXPECT_DOUBLE_EQ(d.series.time_s[2], 119.5);
  EXPECT_DOUBLE_EQ(d.series.sensor_c[3], 2.0 * 27.0);
  EXPECT_EQ(d.first_row, (std::vector<std::size_t>{0, 10, 15, 25, 30}));
}

// LagPrediction (lag_rows.h): the chain run once on the block means, the rows interpolated pass
// after pass in chunks, is PredictLag's prediction bit for bit, whatever the chunks (cut at, next
// to and away from the breaks), for one and two nodes, two block lengths, both gap policies, and a
// pass run twice; rows out of order are refused.
TEST(LagPrediction, ChunkedPassesAreThePredictionBitForBit) {
  const chamber::SimulationResult a = Simulate(kProfileB, 77);
  LagSeries s;
  for (std::size_t j = 0; j < a.log.rows(); j += (j % 7 == 0 ? 2 : 1)) {  // irregular steps
    const double t = a.log.time()[j];
    if (t > 3000.0 && t < 3900.0) continue;  // a 15 min gap
    if (!s.time_s.empty() && t - s.time_s.back() > 600.0) s.break_rows.push_back(s.time_s.size());
    s.time_s.push_back(t);
    s.drive_c.push_back(a.log[Column::kCaseTemp][j]);
  }
  ASSERT_EQ(s.break_rows.size(), 1u);
  const std::size_t n = s.time_s.size(), brk = s.break_rows[0];
  struct Case {
    LagModel model;
    std::vector<double> initial_c;  // empty: the steady state (PredictLag's)
  };
  const std::vector<Case> cases = {
      {{{kDieTauS}, kSelfHeatingC, 10.0, GapPolicy::kInterpolate}, {}},
      {{{kCaseTauS, kDieTauS}, 0.4, 7.0, GapPolicy::kHold}, {}},
      {{{kDieTauS}, kSelfHeatingC, 2.0, GapPolicy::kInterpolate}, {}},
  };
  for (const Case& c : cases) {
    const std::vector<double> whole = PredictLag(c.model, s);
    ASSERT_EQ(whole.size(), n);
    // The blocks from a Decimator fed in chunks (cut next to the break).
    Decimator d(c.model.decimate_s, s.break_rows, false);
    for (std::size_t a0 = 0; a0 < n;) {
      const std::size_t len = std::min(n - a0, a0 < brk && brk - a0 < 5 ? brk - a0 : 333);
      d.Add(LagChunk{std::span(s.time_s).subspan(a0, len), std::span(s.drive_c).subspan(a0, len),
                     {}, a0});
      a0 += len;
    }
    const LagPrediction p(c.model, d.Finish(), s.break_rows, c.initial_c);
    for (const std::size_t chunk : {std::size_t{1}, std::size_t{7}, brk, n}) {
      for (int pass = 0; pass < 2; ++pass) {
        LagPrediction::Cursor at = p.Begin();
        std::vector<double> got(n);
        for (std::size_t a0 = 0; a0 < n; a0 += chunk) {
          const std::size_t len = std::min(chunk, n - a0);
          at.Predict(std::span(s.time_s).subspan(a0, len), a0, std::span(got).subspan(a0, len));
        }
        for (std::size_t j = 0; j < n; ++j)
          ASSERT_EQ(got[j], whole[j]) << "row " << j << ", chunks of " << chunk;
      }
    }
    LagPrediction::Cursor at = p.Begin();
    std::vector<double> out(3);
    EXPECT_THROW(at.Predict(std::span(s.time_s).subspan(5, 3), 5, out), std::logic_error);
  }
  // Without decimation the chain runs at every row: not from blocks.
  const LagModel every_row{{kDieTauS}, 0.0, 0.0, GapPolicy::kInterpolate};
  EXPECT_THROW(LagPrediction(every_row, Decimate(s, 0.0), s.break_rows), std::invalid_argument);
}

}  // namespace
}  // namespace thermocal::models
