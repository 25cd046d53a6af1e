// Hysteresis, systematic residual, noise floors, repeatability (thermal_models/hysteresis.h).
// The spec / verdict logic of `thermocal validate` is tested in tests/spec_test.cc.
//
// Simulated runs (chamber/simulator.h) with a known dT/dt coefficient d and ramp rate r: the die
// thermometer IS the sensing structure (all time constants 0), so the raw offset at temperature T
// is b(T) + d * dT/dt: +d r on heating, -d r on cooling, and the raw hysteresis per bin is 2 |d| r.
#include "thermal_models/hysteresis.h"

#include <fmt/core.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/segmentation.h"
#include "chamber/simulator.h"

namespace thermocal {
namespace {

using chamber::Column;
using models::Branch;

constexpr double kRateCPerMin = 1.0;
constexpr double kD = 0.03;      // dT/dt coefficient [rad/s per degC/s]
constexpr double kSigma = 2e-4;  // white noise per sample [rad/s]
constexpr double kRateHz = 2.0;

chamber::Profile TestProfile() {
  const std::string text = R"({"format": "thermocal.profile", "version": 1, "name": "hyst",
    "start_c": 25.0,
    "steps": [{"soak": 20}, {"ramp": 65, "rate_c_per_min": 1.0}, {"soak": 20},
              {"ramp": -15, "rate_c_per_min": 1.0}, {"soak": 20},
              {"ramp": 25, "rate_c_per_min": 1.0}, {"soak": 10}]})";
  return chamber::ParseProfile(text, "test-profile");
}

chamber::SensorDescription TestSensor(double turn_on) {
  chamber::SensorDescription s;
  s.name = "hysteresis-test";
  s.sensor_thermometer.present = true;
  s.sensor_thermometer.noise_c = 0.005;
  s.case_thermometer.present = false;
  s.chamber_thermometer.present = false;
  chamber::ChannelSpec c;
  c.reference_c = 25.0;
  c.offset_coefficients = {0.01, 2e-4, -3e-6};
  c.rate_coefficients = {kD};
  c.noise_sigma = kSigma;
  c.turn_on_offset = turn_on;
  s.channels[0] = c;
  return s;
}

struct SimRun {
  chamber::SimulationResult sim;
  std::vector<Branch> branch;
};

SimRun Simulate(std::uint64_t seed, double turn_on = 0.0) {
  chamber::SimulationOptions o;
  o.rate_hz = kRateHz;
  o.seed = seed;
  SimRun run;
  run.sim = chamber::Simulate(TestProfile(), TestSensor(turn_on), o);
  const chamber::Segmentation seg = chamber::SegmentLog(run.sim.log, {});
  run.branch.assign(run.sim.log.rows(), Branch::kSoak);
  for (const auto& s : seg.segments)
    for (std::size_t r = s.begin_row; r < s.end_row; ++r) run.branch[r] = s.kind;
  return run;
}

/// The residual after subtracting the true model (noise-free output; the turn-on offset kept when
/// keep_turn_on, as a model fitted on another run would leave it).
std::vector<double> TrueResidual(const SimRun& run, bool keep_turn_on = false,
                                 double turn_on = 0.0) {
  const auto& y = run.sim.log[Column::kGyroX];
  const auto& truth = run.sim.noise_free[0];
  std::vector<double> r(y.size());
  for (std::size_t i = 0; i < y.size(); ++i)
    r[i] = y[i] - truth[i] + (keep_turn_on ? turn_on : 0.0);
  return r;
}

TEST(Hysteresis, RawHysteresisIsTwiceDTimesRate) {
  const SimRun run = Simulate(11);
  const auto& y = run.sim.log[Column::kGyroX];
  const auto& temp = run.sim.log[Column::kSensorTemp];
  const auto a = models::AnalyseHysteresis(y, temp, run.branch, run.sim.log.time(), {});
  const double expected = 2.0 * kD * kRateCPerMin / 60.0;  // 1e-3 rad/s
  // The bin means carry noise sigma sqrt(2/240) ~ 1.8e-5 (1.8 % of 2 d r); the largest of ~40
  // bins lies ~2.5 of those above: within the 10 % the issue asks for, with room.
  ASSERT_GE(a.hysteresis_bins, 35u);
  EXPECT_NEAR(a.metrics.hysteresis_rms, expected, 0.10 * expected);
  EXPECT_NEAR(a.metrics.hysteresis_max, expected, 0.10 * expected);
  // Every bin with both branches, edge bins included.
  for (const auto& b : a.bins)
    if (b.has_hysteresis) {
      EXPECT_NEAR(b.hysteresis, expected, 0.10 * expected) << "bin " << b.centre_c;
    }
  // The raw signal is far above its noise floor.
  EXPECT_GT(a.metrics.hysteresis_max / a.floor.hysteresis_max, 10.0);
  EXPECT_GT(a.heating_samples, 0u);
  EXPECT_GT(a.cooling_samples, 0u);
  EXPECT_GT(a.soak_samples, 0u);
}

TEST(Hysteresis, TrueModelLeavesEveryMetricAtItsNoiseFloor) {
  const SimRun run = Simulate(12);
  const std::vector<double> r = TrueResidual(run);
  const auto a = models::AnalyseHysteresis(r, run.sim.log[Column::kSensorTemp], run.branch,
                                           run.sim.log.time(), {});
  ASSERT_GE(a.hysteresis_bins, 35u);
  // Noise estimate from ~8000 soak first differences: MAD sigma has relative sd ~1.2/sqrt(n)
  // ~ 1.3 %; 5 % is ~4 sd.
  EXPECT_NEAR(a.floor.noise_sigma, kSigma, 0.05 * kSigma);
  EXPECT_EQ(a.floor.noise_method, "soak first differences (MAD)");
  // rms^2 / floor^2 ~ chi^2_B / B with B ~ 40: sd sqrt(2/40) = 0.22 on the square, ~0.11 on the
  // ratio; [0.6, 1.5] is beyond 3.5 sd. The maxima (of ~40 half-normals) have sd ~0.2 of their
  // mean: [0.5, 2.0].
  const double rh = a.metrics.hysteresis_rms / a.floor.hysteresis_rms;
  const double mh = a.metrics.hysteresis_max / a.floor.hysteresis_max;
  const double rr = a.metrics.residual_rms / a.floor.residual_rms;
  const double pr = a.metrics.residual_peak / a.floor.residual_peak;
  EXPECT_GT(rh, 0.6);
  EXPECT_LT(rh, 1.5);
  EXPECT_GT(mh, 0.5);
  EXPECT_LT(mh, 2.0);
  EXPECT_GT(rr, 0.6);
  EXPECT_LT(rr, 1.5);
  EXPECT_GT(pr, 0.5);
  EXPECT_LT(pr, 2.0);
  // sigma after: the residual is white noise, its sd equals the noise sigma (to the estimate's 5
  // %).
  EXPECT_NEAR(a.metrics.sigma / a.floor.sigma, 1.0, 0.05);
  // Per bin: every hysteresis is below 4.5 of its own sd (p ~ 7e-6 per bin for a half-normal).
  for (const auto& b : a.bins)
    if (b.has_hysteresis) {
      const double s_b = b.hysteresis_floor / std::sqrt(2.0 / std::numbers::pi);
      EXPECT_LT(b.hysteresis, 4.5 * s_b) << "bin " << b.centre_c;
    }
}

TEST(Hysteresis, NoiseFloorFormulasMatchMonteCarlo) {
  // B bins with unequal branch counts, pure white noise of known sigma (given, so that the
  // formulas are tested, not the estimator).
  constexpr int kBins = 15, kTrials = 400;
  constexpr double sigma = 1.0;
  std::vector<double> temp, base_branch_f;
  std::vector<Branch> branch;
  for (int b = 0; b < kBins; ++b) {
    const int nh = 8 + 2 * b, nc = 12 + 3 * (kBins - b), ns = 20 + b;
    const double t = 2.0 * b + 1.0;  // bin centres of the default 2 degC grid
    for (int i = 0; i < nh; ++i) temp.push_back(t), branch.push_back(Branch::kHeating);
    for (int i = 0; i < nc; ++i) temp.push_back(t), branch.push_back(Branch::kCooling);
    for (int i = 0; i < ns; ++i) temp.push_back(t), branch.push_back(Branch::kSoak);
  }
  // Every bin counted (the formulas hold for any counts; the thin-bin rule is tested below).
  models::HysteresisOptions all_bins;
  all_bins.min_branch_samples = 1;
  all_bins.min_branch_duration_s = 0.0;
  std::vector<double> time(temp.size());
  for (std::size_t i = 0; i < time.size(); ++i) time[i] = static_cast<double>(i);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01;
  std::vector<double> x(temp.size());
  double sum_max = 0, sum_max2 = 0, sum_rms2 = 0, sum_rms2_2 = 0, sum_rr2 = 0, sum_rr2_2 = 0;
  double sum_peak = 0, sum_peak2 = 0, sum_b0 = 0, sum_b0_2 = 0;
  int above_p95 = 0;
  models::HysteresisAnalysis first;
  for (int k = 0; k < kTrials; ++k) {
    for (double& v : x) v = sigma * n01(rng);
    const auto a = models::AnalyseHysteresis(x, temp, branch, time, all_bins, sigma);
    if (k == 0) first = a;
    const auto& m = a.metrics;
    sum_max += m.hysteresis_max, sum_max2 += m.hysteresis_max * m.hysteresis_max;
    const double rms2 = m.hysteresis_rms * m.hysteresis_rms;
    sum_rms2 += rms2, sum_rms2_2 += rms2 * rms2;
    const double rr2 = m.residual_rms * m.residual_rms;
    sum_rr2 += rr2, sum_rr2_2 += rr2 * rr2;
    sum_peak += m.residual_peak, sum_peak2 += m.residual_peak * m.residual_peak;
    sum_b0 += a.bins[0].hysteresis, sum_b0_2 += a.bins[0].hysteresis * a.bins[0].hysteresis;
    if (m.hysteresis_max > a.floor.hysteresis_max_p95) ++above_p95;
  }
  ASSERT_EQ(first.hysteresis_bins, static_cast<std::size_t>(kBins));
  const double n = kTrials;
  auto se = [&](double s, double s2) { return std::sqrt((s2 / n - (s / n) * (s / n)) / n); };
  const auto& f = first.floor;
  // Means within 4 standard errors of the Monte Carlo mean (a false alarm ~6e-5 per check).
  EXPECT_NEAR(sum_max / n, f.hysteresis_max, 4 * se(sum_max, sum_max2));
  EXPECT_NEAR(sum_rms2 / n, f.hysteresis_rms * f.hysteresis_rms, 4 * se(sum_rms2, sum_rms2_2));
  EXPECT_NEAR(sum_rr2 / n, f.residual_rms * f.residual_rms, 4 * se(sum_rr2, sum_rr2_2));
  EXPECT_NEAR(sum_b0 / n, first.bins[0].hysteresis_floor, 4 * se(sum_b0, sum_b0_2));
  // residual_peak: independence approximation of weakly correlated deviations (-1/(B-1)); allow
  // 3 % on top of the sampling error.
  EXPECT_NEAR(sum_peak / n, f.residual_peak, 4 * se(sum_peak, sum_peak2) + 0.03 * f.residual_peak);
  // 95 % point: binomial(400, 0.05) -> 20 +- 4.4; 4 sd either side.
  EXPECT_GE(above_p95, 3);
  EXPECT_LE(above_p95, 38);
}

// The issue's case: a held-out 10 Hz run, 2 degC bins crossed at 1 degC/min (1200 samples per
// branch and bin), a real hysteresis H = 6e-4 (heating +H/2, cooling -H/2) in the bins of
// 30..40 degC, none elsewhere, and one bin (at the top of the range, 60..62 degC) that the
// heating branch grazes for 15 samples (1.5 s) against 631 cooling samples, whose heating mean
// sits 1.78e-3 away (a ramp corner). That bin must be listed as thin with its counts and
// durations, and not decide hysteresis_max; the real hysteresis must be found and significant.
TEST(Hysteresis, ThinBinsAreListedButDoNotDecideTheMaximum) {
  constexpr double kRate = 10.0, kNoise = 3e-3, kH = 6e-4, kThin = 1.78e-3;
  std::mt19937_64 rng(21);
  std::normal_distribution<double> n01;
  std::vector<double> x, temp, time;
  std::vector<Branch> branch;
  auto add = [&](double t_c, Branch b, double mean, int n) {
    for (int i = 0; i < n; ++i) {
      time.push_back(static_cast<double>(time.size()) / kRate);
      temp.push_back(t_c);
      branch.push_back(b);
      x.push_back(mean + kNoise * n01(rng));
    }
  };
  for (int k = 0; k < 30; ++k) {  // bins 0..60 degC
    const double t_c = 2.0 * k + 1.0;
    const double h = (t_c > 30 && t_c < 40) ? kH / 2 : 0.0;
    add(t_c, Branch::kHeating, h, 1200);
    add(t_c, Branch::kCooling, -h, 1200);
  }
  add(61.0, Branch::kHeating, kThin, 15);
  add(61.0, Branch::kCooling, 0.0, 631);
  add(61.0, Branch::kSoak, 0.0, 3000);

  const auto a = models::AnalyseHysteresis(x, temp, branch, time, {});
  ASSERT_NEAR(a.sample_period_s, 0.1, 1e-12);
  const models::HysteresisBin* thin = nullptr;
  for (const auto& b : a.bins)
    if (b.index == 30) thin = &b;
  ASSERT_NE(thin, nullptr);
  EXPECT_FALSE(thin->has_hysteresis);
  EXPECT_TRUE(thin->has_both_branches);
  EXPECT_EQ(thin->heating.count, 15u);
  EXPECT_NEAR(thin->heating.duration_s, 1.5, 1e-9);
  EXPECT_EQ(thin->cooling.count, 631u);
  EXPECT_NEAR(thin->cooling.duration_s, 63.1, 1e-9);
  EXPECT_NE(thin->not_counted_reason.find("heating: 15 samples, 1.5 s"), std::string::npos)
      << thin->not_counted_reason;
  EXPECT_EQ(thin->not_counted_reason.find("cooling"), std::string::npos);
  EXPECT_EQ(a.thin_bins, 1u);
  EXPECT_EQ(a.hysteresis_bins, 30u);
  // The thin bin's difference is large (~kThin) but it is not the maximum: the counted bins
  // decide. Their bin means carry sd kNoise sqrt(2/1200) = 1.2e-4, so H = 6e-4 is ~4.9 sd and the
  // largest of the five bins with it lies within 4.5 sd of H.
  EXPECT_GT(thin->hysteresis, 1e-3);
  const double s_b = kNoise * std::sqrt(2.0 / 1200);
  EXPECT_NEAR(a.metrics.hysteresis_max, kH, 4.5 * s_b);
  EXPECT_GT(a.metrics.hysteresis_max_temp_c, 30.0);
  EXPECT_LT(a.metrics.hysteresis_max_temp_c, 40.0);
  // Significance: the threshold for 30 bins (95 % point of the max of 30 half-normals ~3.1),
  // the real hysteresis (z ~4.9) exceeds it, and no bin without hysteresis is called significant
  // (the family-wise level: 5 % of runs would have one).
  EXPECT_NEAR(a.significance_threshold, 3.14, 0.05);
  EXPECT_GE(a.significant_bins, 1u);
  for (const auto& b : a.bins)
    if (b.significant) {
      EXPECT_GT(b.centre_c, 30.0);
      EXPECT_LT(b.centre_c, 40.0);
    }
  EXPECT_NEAR(a.metrics.hysteresis_max_significant, a.metrics.hysteresis_max, 1e-15);
  EXPECT_NEAR(a.floor.noise_sigma, kNoise, 0.05 * kNoise);

  // The old rule (5 samples, no duration) let the thin bin decide: the issue's 1.78e-3.
  models::HysteresisOptions old;
  old.min_branch_samples = 5;
  old.min_branch_duration_s = 0.0;
  const auto o = models::AnalyseHysteresis(x, temp, branch, time, old);
  EXPECT_NEAR(o.metrics.hysteresis_max_temp_c, 61.0, 1e-9);
  EXPECT_GT(o.metrics.hysteresis_max, 1e-3);
}

// Under pure white noise the significance-aware maximum is 0 (no bin significant) in 95 % of runs
// (the family-wise level): over 400 runs of 25 bins with unequal counts, binomial(400, 0.05) =
// 20 +- 4.4 runs with a detection; 4 sd either side.
TEST(Hysteresis, SignificantMaximumIsZeroOnWhiteNoiseAtTheStatedRate) {
  std::vector<double> temp, time;
  std::vector<Branch> branch;
  for (int b = 0; b < 25; ++b)
    for (int i = 0; i < 100 + 10 * b; ++i) {
      for (Branch br : {Branch::kHeating, Branch::kCooling}) {
        time.push_back(static_cast<double>(time.size()));
        temp.push_back(2.0 * b + 1.0);
        branch.push_back(br);
      }
    }
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01;
  std::vector<double> x(temp.size());
  int detections = 0;
  for (int k = 0; k < 400; ++k) {
    for (double& v : x) v = n01(rng);
    const auto a = models::AnalyseHysteresis(x, temp, branch, time, {}, 1.0);
    ASSERT_EQ(a.hysteresis_bins, 25u);
    if (a.metrics.hysteresis_max_significant > 0) {
      ++detections;
      EXPECT_GE(a.significant_bins, 1u);
    } else {
      EXPECT_EQ(a.significant_bins, 0u);
      EXPECT_TRUE(std::isnan(a.metrics.hysteresis_max_significant_temp_c));
    }
    EXPECT_GT(a.metrics.hysteresis_max, 0.0);  // the plain maximum is always there
  }
  EXPECT_GE(detections, 3);
  EXPECT_LE(detections, 38);
}

TEST(Hysteresis, ExpectedMaxOfHalfNormals) {
  // One bin: the half-normal mean sqrt(2/pi) s (the formula in the brief).
  const std::vector<double> one = {0.7};
  EXPECT_NEAR(models::ExpectedMaxAbsNormal(one), std::sqrt(2.0 / std::numbers::pi) * 0.7, 1e-9);
  // Two iid half-normals: E[max] = E|X1| + E|X2| - E[min], and
  // E[min] = int_0^inf erfc(x / (s sqrt 2))^2 dx = s sqrt(2/pi) (2 - sqrt 2).
  const std::vector<double> two = {1.0, 1.0};
  const double emin = std::sqrt(2.0 / std::numbers::pi) * (2.0 - std::numbers::sqrt2);
  EXPECT_NEAR(models::ExpectedMaxAbsNormal(two), 2.0 * std::sqrt(2.0 / std::numbers::pi) - emin,
              1e-9);
  // 95 % point of one half-normal: 1.959964 s.
  EXPECT_NEAR(models::QuantileMaxAbsNormal(one, 0.95), 1.959963985 * 0.7, 1e-8);
  EXPECT_EQ(models::ExpectedMaxAbsNormal(std::vector<double>{}), 0.0);
}

TEST(Hysteresis, WhiteNoiseEstimateIgnoresSlowSignalAndSpikes) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01;
  const std::size_t n = 20000;
  std::vector<double> x(n);
  std::vector<Branch> br(n, Branch::kSoak);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = 0.5 * n01(rng) + 3.0 * std::sin(2e-4 * static_cast<double>(i));
    if (i % 1000 == 17) x[i] += 25.0;  // 0.1 % spikes of 50 sigma
  }
  std::size_t pairs = 0;
  bool soak = false;
  const double s = models::EstimateWhiteNoise(x, br, &pairs, &soak);
  // n = 20000 differences: MAD sd ~ 1.2/sqrt(n) ~ 0.9 %; 4 % bound.
  EXPECT_NEAR(s, 0.5, 0.02);
  EXPECT_TRUE(soak);
  EXPECT_EQ(pairs, n - 1);
}

TEST(Hysteresis, RejectsBadInput) {
  const std::vector<double> a = {1, 2, 3}, t = {1, 2};
  const std::vector<Branch> b = {Branch::kSoak, Branch::kSoak, Branch::kSoak};
  const std::vector<double> time = {0, 1, 2};
  EXPECT_THROW(models::AnalyseHysteresis(a, t, b, time, {}), std::invalid_argument);
  models::HysteresisOptions o;
  o.bin_width_c = 0.0;
  const std::vector<double> t3 = {1, 2, 3};
  EXPECT_THROW(models::AnalyseHysteresis(a, t3, b, time, o), std::invalid_argument);
  const std::vector<double> bad = {1, NAN, 3};
  EXPECT_THROW(models::AnalyseHysteresis(bad, t3, b, time, {}), std::invalid_argument);
  const std::vector<double> backwards = {0, 2, 1};
  EXPECT_THROW(models::AnalyseHysteresis(a, t3, b, backwards, {}), std::invalid_argument);
  models::HysteresisOptions level;
  level.significance_level = 1.0;
  EXPECT_THROW(models::AnalyseHysteresis(a, t3, b, time, level), std::invalid_argument);
  // No cooling at all: hysteresis not measurable (NaN), residual still defined.
  const auto r = models::AnalyseHysteresis(a, t3, b, time, {});
  EXPECT_TRUE(std::isnan(r.metrics.hysteresis_max));
  EXPECT_EQ(r.hysteresis_bins, 0u);
}

TEST(Hysteresis, RepeatabilityMeasuresTurnOnShift) {
  constexpr double kShift = 1e-3;
  std::vector<SimRun> runs;
  std::vector<models::HysteresisAnalysis> an;
  for (int k = 0; k < 3; ++k) {
    runs.push_back(Simulate(100 + k, k * kShift));
    // A model fitted on run 0 (turn-on 0) leaves each run's turn-on offset in the residual.
    const std::vector<double> r = TrueResidual(runs.back(), true, k * kShift);
    an.push_back(models::AnalyseHysteresis(r, runs.back().sim.log[Column::kSensorTemp],
                                           runs.back().branch, runs.back().sim.log.time(), {}));
  }
  const std::vector<const models::HysteresisAnalysis*> ptr = {&an[0], &an[1], &an[2]};
  const auto rep = models::AnalyseRepeatability(ptr);
  ASSERT_GE(rep.bins.size(), 35u);
  ASSERT_EQ(rep.run_offsets.size(), 3u);
  // Bin means carry noise ~sigma/sqrt(N_b) ~ 2e-4/sqrt(500) ~ 9e-6 (1 % of the shift): the
  // per-bin sd of {0, D, 2D} is D, the range 2D, the offsets k D, within 3 %.
  EXPECT_NEAR(rep.spread_rms, kShift, 0.03 * kShift);
  EXPECT_NEAR(rep.spread_max, 2 * kShift, 0.03 * 2 * kShift);
  EXPECT_NEAR(rep.offset_spread, kShift, 0.03 * kShift);
  EXPECT_NEAR(rep.run_offsets[1] - rep.run_offsets[0], kShift, 0.03 * kShift);
  EXPECT_NEAR(rep.run_offsets[2] - rep.run_offsets[0], 2 * kShift, 0.03 * kShift);
  // Without a shift the spread is at its floor (mean of ~40 chi^2_2/2: ratio sd ~0.08).
  const std::vector<double> r0 = TrueResidual(runs[0]);
  const std::vector<double> r1 = TrueResidual(runs[1]);
  const auto a0 = models::AnalyseHysteresis(r0, runs[0].sim.log[Column::kSensorTemp],
                                            runs[0].branch, runs[0].sim.log.time(), {});
  const auto a1 = models::AnalyseHysteresis(r1, runs[1].sim.log[Column::kSensorTemp],
                                            runs[1].branch, runs[1].sim.log.time(), {});
  const std::vector<const models::HysteresisAnalysis*> p2 = {&a0, &a1};
  const auto rep0 = models::AnalyseRepeatability(p2);
  EXPECT_GT(rep0.spread_rms / rep0.spread_rms_floor, 0.6);
  EXPECT_LT(rep0.spread_rms / rep0.spread_rms_floor, 1.5);
  // One run: nothing to compare.
  const std::vector<const models::HysteresisAnalysis*> p1 = {&a0};
  EXPECT_TRUE(std::isnan(models::AnalyseRepeatability(p1).spread_rms));
}

// HysteresisAccumulator fed in pieces of any size (a streamed log) gives AnalyseHysteresis'
// result bit for bit; with its noise differences thinned (StridedSample) the noise sigma stays
// within 3 standard errors of the thinned MAD sigma against the full one's (1.17 sqrt(1/n' - 1/n)
// relative for Gaussian differences, n' of the n kept).
TEST(HysteresisAccumulator, PiecesGiveTheWholeAnalysisBitForBit) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n01(0.0, 1.0);
  const std::size_t n = 30000;
  std::vector<double> x(n), temp(n), time(n);
  std::vector<Branch> branch(n);
  for (std::size_t i = 0; i < n; ++i) {
    time[i] = 0.1 * static_cast<double>(i);
    const double phase = static_cast<double>(i % 10000) / 10000.0;
    branch[i] = phase < 0.4 ? Branch::kHeating : phase < 0.8 ? Branch::kCooling : Branch::kSoak;
    temp[i] = branch[i] == Branch::kHeating   ? 10 + 100 * phase
              : branch[i] == Branch::kCooling ? 50 - 100 * (phase - 0.4)
                                              : 50.0;
    x[i] = 1e-3 * n01(rng) + (branch[i] == Branch::kHeating ? 2e-4 : 0.0);
  }
  const auto whole = models::AnalyseHysteresis(x, temp, branch, time, {});
  models::HysteresisAccumulator acc({});
  for (std::size_t b = 0, len = 1; b < n; b += len, len = len * 3 % 4999 + 1) {
    const std::size_t e = std::min(n, b + len);
    acc.Add(std::span(x).subspan(b, e - b), std::span(temp).subspan(b, e - b),
            std::span(branch).subspan(b, e - b), std::span(time).subspan(b, e - b));
  }
  const auto a = acc.Finish();
  ASSERT_GT(whole.hysteresis_bins, 10u);
  ASSERT_TRUE(std::isfinite(whole.metrics.hysteresis_max));
  EXPECT_EQ(a.floor.noise_sigma, whole.floor.noise_sigma);
  EXPECT_EQ(a.floor.noise_pairs, whole.floor.noise_pairs);
  EXPECT_EQ(a.sample_period_s, whole.sample_period_s);
  EXPECT_EQ(a.metrics.hysteresis_max, whole.metrics.hysteresis_max);
  EXPECT_EQ(a.metrics.hysteresis_max_significant, whole.metrics.hysteresis_max_significant);
  EXPECT_EQ(a.metrics.residual_rms, whole.metrics.residual_rms);
  EXPECT_EQ(a.metrics.sigma, whole.metrics.sigma);
  EXPECT_EQ(a.floor.hysteresis_max, whole.floor.hysteresis_max);
  ASSERT_EQ(a.bins.size(), whole.bins.size());
  for (std::size_t k = 0; k < a.bins.size(); ++k) {
    EXPECT_EQ(a.bins[k].all.mean, whole.bins[k].all.mean) << k;
    EXPECT_EQ(a.bins[k].heating.sigma, whole.bins[k].heating.sigma) << k;
    EXPECT_EQ(a.bins[k].mean_temp_c, whole.bins[k].mean_temp_c) << k;
  }
  // The noise from a thinned sample of the differences, the period given.
  models::HysteresisSampling thin;
  thin.cap = 1024;
  thin.measure_period = false;
  models::HysteresisAccumulator t({}, thin);
  t.Add(x, temp, branch, time);
  EXPECT_THROW(models::HysteresisAccumulator({}, thin).Finish(), std::invalid_argument);
  const auto b = t.Finish(std::nullopt, 0.1);
  EXPECT_EQ(b.floor.noise_pairs, whole.floor.noise_pairs);  // counted, not all held
  const double kept = 1024 / 2, all = static_cast<double>(whole.floor.noise_pairs);
  EXPECT_NEAR(b.floor.noise_sigma, whole.floor.noise_sigma,
              3 * 1.17 * std::sqrt(1 / kept - 1 / all) * whole.floor.noise_sigma);
  EXPECT_EQ(b.metrics.hysteresis_max, whole.metrics.hysteresis_max);
  // Time going back across two pieces names the sample in the whole stream.
  models::HysteresisAccumulator back({});
  back.Add(std::span(x).first(5), std::span(temp).first(5), std::span(branch).first(5),
           std::span(time).first(5));
  try {
    back.Add(std::span(x).first(3), std::span(temp).first(3), std::span(branch).first(3),
             std::span(time).first(3));
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("time decreases at sample 5"), std::string::npos)
        << e.what();
  }
}

// AddPair (validate's compensated residual and raw signal of the same rows) is a.Add then b.Add:
// the same analyses bit for bit, with its pieces of any size, whatever the accumulators'
// sampling; bad rows give Add's error (the first accumulator's first), and accumulators that do
// not share their bins or rows go through Add.
TEST(HysteresisAccumulator, AddPairIsTwoAddsBitForBit) {
  std::mt19937_64 rng(21);
  std::normal_distribution<double> n01(0.0, 1.0);
  const std::size_t n = 20000;
  std::vector<double> x(n), y(n), temp(n), time(n);
  std::vector<Branch> branch(n);
  for (std::size_t i = 0; i < n; ++i) {
    time[i] = 0.5 * static_cast<double>(i);  // 33 rows (16 s) per bin and ramp, 4 cycles
    const double phase = static_cast<double>(i % 5000) / 5000.0;
    branch[i] = phase < 0.4 ? Branch::kHeating : phase < 0.8 ? Branch::kCooling : Branch::kSoak;
    temp[i] = branch[i] == Branch::kHeating   ? -20 + 150 * phase
              : branch[i] == Branch::kCooling ? 40 - 150 * (phase - 0.4)
                                              : -20.0;
    x[i] = 1e-3 * n01(rng);
    y[i] = 3e-3 * temp[i] + x[i] + (branch[i] == Branch::kHeating ? 1e-3 : 0.0);
  }
  const models::HysteresisSampling noise{std::size_t{1} << 20, true, false},
      given{std::size_t{1} << 20, false, false};
  auto cut = [](const std::vector<double>& v, std::size_t b, std::size_t e) {
    return std::span(v).subspan(b, e - b);
  };
  models::HysteresisAccumulator a1({}, noise), b1({}, given), a2({}, noise), b2({}, given);
  for (std::size_t b = 0, len = 1; b < n; b += len, len = len * 7 % 3001 + 1) {
    const std::size_t e = std::min(n, b + len);
    a1.Add(cut(x, b, e), cut(temp, b, e), std::span(branch).subspan(b, e - b), cut(time, b, e));
    b1.Add(cut(y, b, e), cut(temp, b, e), std::span(branch).subspan(b, e - b), cut(time, b, e));
    models::HysteresisAccumulator::AddPair(a2, cut(x, b, e), b2, cut(y, b, e), cut(temp, b, e),
                                           std::span(branch).subspan(b, e - b), cut(time, b, e));
  }
  EXPECT_EQ(a2.samples(), n);
  EXPECT_EQ(b2.samples(), n);
  const auto ra1 = a1.Finish(std::nullopt, 0.5), ra2 = a2.Finish(std::nullopt, 0.5);
  const auto rb1 = b1.Finish(ra1.floor.noise_sigma, 0.5),
             rb2 = b2.Finish(ra2.floor.noise_sigma, 0.5);
  for (const auto* p : {&ra1, &rb1}) {
    const auto& one = *p;
    const auto& two = p == &ra1 ? ra2 : rb2;
    ASSERT_GT(one.hysteresis_bins, 10u);
    EXPECT_EQ(two.floor.noise_sigma, one.floor.noise_sigma);
    EXPECT_EQ(two.heating_samples, one.heating_samples);
    EXPECT_EQ(two.soak_samples, one.soak_samples);
    EXPECT_EQ(two.metrics.hysteresis_max, one.metrics.hysteresis_max);
    EXPECT_EQ(two.metrics.hysteresis_rms, one.metrics.hysteresis_rms);
    EXPECT_EQ(two.metrics.residual_rms, one.metrics.residual_rms);
    EXPECT_EQ(two.metrics.sigma, one.metrics.sigma);
    ASSERT_EQ(two.bins.size(), one.bins.size());
    for (std::size_t k = 0; k < one.bins.size(); ++k) {
      EXPECT_EQ(two.bins[k].all.mean, one.bins[k].all.mean) << k;
      EXPECT_EQ(two.bins[k].cooling.sigma, one.bins[k].cooling.sigma) << k;
      EXPECT_EQ(two.bins[k].mean_temp_c, one.bins[k].mean_temp_c) << k;
    }
  }
  EXPECT_NE(ra1.metrics.residual_rms, rb1.metrics.residual_rms);  // two different signals
  // Add's errors: a non-finite raw value (the second accumulator's), time going back.
  auto message = [&](std::vector<double> xa, std::vector<double> yb, std::vector<double> t) {
    models::HysteresisAccumulator a({}), b({});
    try {
      models::HysteresisAccumulator::AddPair(a, xa, b, yb, temp, branch, t);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  std::vector<double> bad_y = y, bad_x = x, back = time;
  bad_y[700] = std::numeric_limits<double>::quiet_NaN();
  bad_x[900] = std::numeric_limits<double>::infinity();
  back[300] = back[299] - 1;
  EXPECT_NE(message(x, bad_y, time).find("non-finite value at sample 700"), std::string::npos);
  EXPECT_NE(message(bad_x, bad_y, time).find("non-finite value at sample 900"), std::string::npos);
  EXPECT_NE(message(x, y, back).find("time decreases at sample 300"), std::string::npos);
  // Other bins: each accumulator bins its rows its own way.
  models::HysteresisOptions wide;
  wide.bin_width_c = 5.0;
  models::HysteresisAccumulator a3({}), b3(wide), b4(wide);
  models::HysteresisAccumulator::AddPair(a3, x, b3, y, temp, branch, time);
  b4.Add(y, temp, branch, time);
  const auto r3 = b3.Finish(), r4 = b4.Finish();
  EXPECT_EQ(r3.bins.size(), r4.bins.size());
  EXPECT_EQ(r3.metrics.hysteresis_max, r4.metrics.hysteresis_max);
  EXPECT_EQ(a3.samples(), n);
}

// StridedSample keeps every value up to its cap, then every 2nd, 4th, ... evenly; CountedMedian
// is MedianInPlace's element n/2 of the values.
TEST(RobustStats, StridedSampleAndCountedMedian) {
  models::StridedSample s(8);
  for (int i = 0; i < 8; ++i) s.Add(i);
  EXPECT_EQ(s.stride(), 1u);
  EXPECT_EQ(s.values(), (std::vector<double>{0, 1, 2, 3, 4, 5, 6, 7}));
  for (int i = 8; i < 20; ++i) s.Add(i);
  EXPECT_EQ(s.seen(), 20u);
  EXPECT_EQ(s.stride(), 4u);
  EXPECT_EQ(s.values(), (std::vector<double>{0, 4, 8, 12, 16}));
  models::CountedMedian m;
  EXPECT_TRUE(std::isnan(m.Median()));
  std::vector<double> v;
  std::mt19937_64 rng(3);
  for (int i = 0; i < 1001; ++i) {
    const double x = 0.01 * static_cast<double>(rng() % 7);
    m.Add(x);
    v.push_back(x);
  }
  EXPECT_EQ(m.Median(), models::MedianInPlace(v));
  m.Add(5.0);  // even count: the upper middle
  v.push_back(5.0);
  EXPECT_EQ(m.Median(), models::MedianInPlace(v));
}

// DistinctCounts counts every value under ==, whatever its cache holds: the steps of times printed
// in decimal (many neighbouring doubles, more than the cache's slots, so slots are taken over),
// 0.0 and -0.0 together; At is the order statistic of every value added.
TEST(RobustStats, DistinctCountsAreTheCountsOfEveryValue) {
  models::DistinctCounts d;
  std::map<double, std::uint64_t> expected;
  std::vector<double> all;
  double last = 0.0;
  for (int i = 1; i <= 200'000; ++i) {
    const double t = std::stod(fmt::format("{:.2f}", 0.01 * i));
    const double dt = t - last;
    last = t;
    d.Add(dt);
    ++expected[dt];
    all.push_back(dt);
  }
  for (const double z : {0.0, -0.0, 0.0}) {
    d.Add(z);
    ++expected[z];
    all.push_back(z);
  }
  EXPECT_GT(expected.size(), 16u);  // more distinct values than slots
  const auto sorted = d.Sorted();
  EXPECT_EQ(sorted,
            (std::vector<std::pair<double, std::uint64_t>>(expected.begin(), expected.end())));
  EXPECT_EQ(d.count(), all.size());
  std::sort(all.begin(), all.end());
  for (const std::size_t pos : {std::size_t{0}, std::size_t{2}, all.size() / 2, all.size() - 1})
    EXPECT_EQ(models::DistinctCounts::At(sorted, pos), all[pos]) << pos;
}

}  // namespace
}  // namespace thermocal
