// SmoothDerivative: local polynomial regression over a centred window. Checked against signals
// whose derivative is known exactly (polynomials, piecewise-linear stretches across gaps), a
// quantised staircase with a derived error bound, and white noise with the variance predicted by
// least squares.
#include "chamber/derivative.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace thermocal::chamber {
namespace {

// Irregular sampling: steps uniform in [0.2, 1.8] s, starting at a Unix-epoch-like time so that
// cancellation in the running sums would show.
std::vector<double> IrregularTimes(std::size_t n, double t0, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> step(0.2, 1.8);
  std::vector<double> t(n);
  t[0] = t0;
  for (std::size_t i = 1; i < n; ++i) t[i] = t[i - 1] + step(rng);
  return t;
}

double Stddev(const std::vector<double>& v, std::size_t lo, std::size_t hi) {
  double m = 0;
  for (std::size_t i = lo; i < hi; ++i) m += v[i];
  m /= static_cast<double>(hi - lo);
  double s = 0;
  for (std::size_t i = lo; i < hi; ++i) s += (v[i] - m) * (v[i] - m);
  return std::sqrt(s / static_cast<double>(hi - lo - 1));
}

// Exactness tolerances: the filters reproduce polynomials of their order exactly; what is left is
// rounding in sums of ~10^3 terms of order 1 (times scaled by w/2), i.e. ~1e-13 relative. 1e-9
// leaves a wide margin while still catching any real bias (a wrong moment gives O(1e-3) errors).
constexpr double kExactRel = 1e-9;

TEST(SmoothDerivative, Order1IsExactForLinearSignalsWithIrregularSamplingAndEdges) {
  const double t0 = 1.7e9;  // epoch seconds
  const std::vector<double> t = IrregularTimes(5000, t0, 1);
  const double a = 23.5, b = 0.0125;  // degC, degC/s
  std::vector<double> y(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) y[i] = a + b * (t[i] - t0);
  DerivativeOptions o;
  o.window_s = 120.0;
  const SmoothedSignal s = SmoothDerivative(t, y, o);
  ASSERT_EQ(s.value.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    ASSERT_NEAR(s.derivative[i], b, kExactRel * b) << "row " << i;
    ASSERT_NEAR(s.value[i], y[i], kExactRel * std::abs(y[i]) + 1e-9) << "row " << i;
  }
}

TEST(SmoothDerivative, Order2IsExactForQuadraticsIncludingOneSidedEdgeWindows) {
  const std::vector<double> t = IrregularTimes(4000, 3.0e5, 2);
  const double tm = t[t.size() / 2];
  // y = a + b (t - tm) + c (t - tm)^2, dy/dt = b + 2 c (t - tm)
  const double a = -12.0, b = 0.02, c = -4e-6;
  std::vector<double> y(t.size());
  for (std::size_t i = 0; i < t.size(); ++i)
    y[i] = a + b * (t[i] - tm) + c * (t[i] - tm) * (t[i] - tm);
  DerivativeOptions o;
  o.window_s = 200.0;
  o.poly_order = 2;
  const SmoothedSignal s = SmoothDerivative(t, y, o);
  double max_abs_d = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    max_abs_d = std::max(max_abs_d, std::abs(b + 2 * c * (t[i] - tm)));
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double d = b + 2 * c * (t[i] - tm);
    ASSERT_NEAR(s.derivative[i], d, kExactRel * max_abs_d) << "row " << i;
    ASSERT_NEAR(s.value[i], y[i], kExactRel * 100.0) << "row " << i;
  }
  // The order-1 filter is biased on the same quadratic at the one-sided edges (the test above
  // would catch an order-2 filter silently running as order 1): at the first row the one-sided
  // linear fit over [0, w/2] has slope b + 2c * (w/4 + offset) approximately, far from exact.
  o.poly_order = 1;
  const SmoothedSignal s1 = SmoothDerivative(t, y, o);
  EXPECT_GT(std::abs(s1.derivative[0] - (b + 2 * c * (t[0] - tm))), 1e3 * kExactRel * max_abs_d);
}

TEST(SmoothDerivative, WindowsNeverCrossBreakRows) {
  // Three stretches with different slopes and jumps at the breaks: every derivative is exact
  // only if no window reaches into a neighbouring stretch.
  const std::vector<double> t = IrregularTimes(3000, 0.0, 3);
  const std::vector<std::size_t> breaks = {1000, 2200};
  const double slopes[3] = {0.01, -0.03, 0.0};
  const double offsets[3] = {20.0, 65.0, -5.0};
  std::vector<double> y(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    const int k = i < breaks[0] ? 0 : (i < breaks[1] ? 1 : 2);
    y[i] = offsets[k] + slopes[k] * t[i];
  }
  for (int order : {1, 2}) {
    DerivativeOptions o;
    o.window_s = 300.0;
    o.poly_order = order;
    o.break_rows = {2200, 1000, 1000, 0, 99999};  // unsorted, duplicated and out of range: ignored
    const SmoothedSignal s = SmoothDerivative(t, y, o);
    for (std::size_t i = 0; i < t.size(); ++i) {
      const int k = i < breaks[0] ? 0 : (i < breaks[1] ? 1 : 2);
      ASSERT_NEAR(s.derivative[i], slopes[k], 1e-9) << "order " << order << " row " << i;
      ASSERT_NEAR(s.value[i], y[i], 1e-8) << "order " << order << " row " << i;
    }
    // Without the breaks the windows near them do cross and are visibly wrong.
    o.break_rows.clear();
    const SmoothedSignal bad = SmoothDerivative(t, y, o);
    EXPECT_GT(std::abs(bad.derivative[breaks[0]] - slopes[1]), 1e-3);
  }
}

TEST(SmoothDerivative, IsolatedSampleAndTwoSampleStretches) {
  const std::vector<double> t = {0, 1, 2, 10, 20, 21};
  const std::vector<double> y = {5, 6, 7, 42, 1, 3};
  DerivativeOptions o;
  o.window_s = 100.0;
  o.poly_order = 2;
  o.break_rows = {3, 4};
  const SmoothedSignal s = SmoothDerivative(t, y, o);
  EXPECT_NEAR(s.derivative[0], 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.value[3], 42.0);  // alone in its stretch: raw value, zero derivative
  EXPECT_DOUBLE_EQ(s.derivative[3], 0.0);
  EXPECT_NEAR(s.derivative[4], 2.0, 1e-12);  // two samples: order 2 falls back to the line
  EXPECT_NEAR(s.value[5], 3.0, 1e-12);
}

TEST(SmoothDerivative, QuantisedStaircaseSlopeWithinDerivedBound) {
  // A ramp r read by a thermometer that rounds to q: y = T + e(t), e a sawtooth of amplitude q/2
  // and period P = q/r. For a centred window of half-width h the slope error is
  //   db = sum(u e) / sum(u^2).
  // Continuous version: with E(u) = integral of e from -h, |E| <= qP/8 (the integral of a
  // zero-mean sawtooth over any interval), so by parts |int u e du| <= h|E(h)| + int|E| <= 3hqP/8,
  // and int u^2 du = 2h^3/3, giving |db| <= 9 q P / (16 h^2), i.e. relative to r
  //   |db| / r <= (9/4) / N^2,   N = r w / q (steps per window).
  // Sampling at dt adds at most one misplaced sample (size q, lever <= h) per step: relative
  // error <= N q h / (sum u^2 * r) = 6 dt / w. Total bound: 2.25 / N^2 + 6 dt / w.
  const double q = 1.0, r = 1.0 / 60.0, dt = 1.0;  // 1 degC steps, 1 degC/min, 1 Hz
  std::vector<double> t, y;
  for (double ti = 0; ti < 20000; ti += dt) {
    t.push_back(ti);
    y.push_back(q * std::round((-40.3 + r * ti) / q));
  }
  for (double w : {300.0, 600.0, 1200.0}) {
    DerivativeOptions o;
    o.window_s = w;
    const SmoothedSignal s = SmoothDerivative(t, y, o);
    const double steps = r * w / q;
    const double bound = 2.25 / (steps * steps) + 6 * dt / w;
    double worst = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t[i] < w || t[i] > t.back() - w) continue;  // full windows only
      worst = std::max(worst, std::abs(s.derivative[i] - r) / r);
    }
    EXPECT_LE(worst, bound) << "window " << w;
    // The bound is not vacuous: the error is of the predicted order (more than a tenth of it).
    EXPECT_GE(worst, 0.1 * 2.25 / (steps * steps)) << "window " << w;
  }
}

TEST(SmoothDerivative, WhiteNoiseReductionMatchesLeastSquaresPrediction) {
  // Uniform 1 Hz sampling and w = 100 s: each full window holds the M = 101 samples u = -50..50.
  // Least squares on white noise sigma gives
  //   sd(slope) = sigma / sqrt(sum u^2), sum u^2 = K(K+1)(2K+1)/3 with K = 50, both orders
  //   (the quadratic term is orthogonal to u on a symmetric window);
  //   sd(value) = sigma / sqrt(M) for order 1 and sigma * sqrt(3(3M^2 - 7) / (4M(M^2 - 4))) for
  //   order 2 (the Savitzky-Golay centre weight).
  // Neighbouring estimates share samples, so the n = 200000 rows hold about n/M = 2000 independent
  // estimates; the sample sd then has a relative standard error of about 1/sqrt(2 * 2000) = 1.6%.
  // Tolerance 6% = ~4 standard errors.
  const double sigma = 0.1;
  const std::size_t n = 200000;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i);
    y[i] = 30.0 + noise(rng);
  }
  const double K = 50, M = 2 * K + 1;
  const double sum_u2 = K * (K + 1) * (2 * K + 1) / 3;
  const double sd_slope = sigma / std::sqrt(sum_u2);
  const double sd_value[2] = {sigma / std::sqrt(M),
                              sigma * std::sqrt(3 * (3 * M * M - 7) / (4 * M * (M * M - 4)))};
  for (int order : {1, 2}) {
    DerivativeOptions o;
    o.window_s = 2 * K;
    o.poly_order = order;
    const SmoothedSignal s = SmoothDerivative(t, y, o);
    const std::size_t lo = 100, hi = n - 100;
    EXPECT_NEAR(Stddev(s.derivative, lo, hi) / sd_slope, 1.0, 0.06) << "order " << order;
    EXPECT_NEAR(Stddev(s.value, lo, hi) / sd_value[order - 1], 1.0, 0.06) << "order " << order;
  }
}

TEST(SmoothDerivative, BreakRowsFromLogGaps) {
  ChamberLog log;
  log[Column::kTime] = {0, 1, 2, 50, 51, 52, 100};
  log.report.gaps = {{2, 50, 3, 10}, {52, 100, 6, 14}, {52, 100, 6, 14}};
  EXPECT_EQ(BreakRows(log), (std::vector<std::size_t>{3, 6}));
}

TEST(SmoothDerivative, RejectsBadInput) {
  const std::vector<double> t = {0, 1, 2}, y = {1, 2, 3};
  DerivativeOptions o;
  std::string why;
  o.window_s = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("window_s"), std::string::npos);
  EXPECT_THROW(SmoothDerivative(t, y, o), std::invalid_argument);
  o.window_s = 10;
  o.poly_order = 3;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("poly_order"), std::string::npos);
  o.poly_order = 1;
  EXPECT_TRUE(o.IsValid(&why));
  EXPECT_THROW(SmoothDerivative(t, std::vector<double>{1, 2}, o), std::invalid_argument);
  EXPECT_THROW(SmoothDerivative(std::vector<double>{0, 2, 1}, y, o), std::invalid_argument);
  EXPECT_THROW(SmoothDerivative(t, std::vector<double>{1, NAN, 3}, o), std::invalid_argument);
  EXPECT_TRUE(SmoothDerivative({}, {}, o).value.empty());
}

// ChooseDerivativeWindow: a ramp of 1 degC/min at 1 Hz through thermometers of known step and
// noise; the expected windows follow from the two criteria (>= 10 steps per window, dT/dt noise
// sigma sqrt(12 / w) / w <= 1 % of the rate).
TEST(ChooseDerivativeWindow, FollowsTheThermometersStepAndNoise) {
  constexpr double kRate = 1.0 / 60.0;
  auto ramp = [&](double step, double noise, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01;
    std::vector<double> t, y;
    for (int i = 0; i < 3600; ++i) {
      t.push_back(i);
      double v = 20 + kRate * i + noise * n01(rng);
      if (step > 0) v = step * std::round(v / step);
      y.push_back(v);
    }
    return std::make_pair(t, y);
  };
  struct Case {
    double step, noise, expect;
  };
  // 1/512 degC die thermometer with 0.01 degC noise: 0.01 sqrt(12/60)/60 = 7e-5 < 1.7e-4 -> 60 s.
  // 0.1 degC steps: 10 steps in 60 s -> 60 s. 0.25 degC: 8 steps in 120 s, 12 in 180 s -> 180 s.
  // Whole degrees: 5 steps in 300 s, none qualifies -> the longest (300 s).
  // 0.2 degC noise: the noise criterion needs w^1.5 >= 0.2 sqrt(12) / 1.7e-4 ~ 4200 -> 300 s.
  for (const Case& c : {Case{1.0 / 512, 0.01, 60}, Case{0.1, 0.0, 60}, Case{0.25, 0.0, 180},
                        Case{1.0, 0.0, 300}, Case{0.0, 0.2, 300}}) {
    const auto [t, y] = ramp(c.step, c.noise, 7);
    const WindowChoice w = ChooseDerivativeWindow(t, y, kRate);
    EXPECT_EQ(w.window_s, c.expect)
        << "step " << c.step << " noise " << c.noise << ": " << w.reason;
    if (c.step > 0.01) {
      EXPECT_NEAR(w.quantisation_c, c.step, 1e-9);
    }
    EXPECT_NEAR(w.rate_hz, 1.0, 1e-12);
  }
  {
    const auto [t, y] = ramp(0, 0.05, 8);
    EXPECT_NEAR(ChooseDerivativeWindow(t, y, kRate).noise_c, 0.05, 0.005);  // 3600 samples: ~2 %
  }
  const auto [t, y] = ramp(1.0, 0, 9);
  EXPECT_NE(ChooseDerivativeWindow(t, y, kRate).reason.find("no window"), std::string::npos);
  EXPECT_EQ(ChooseDerivativeWindow(t, y, 0.0).window_s, 300.0);  // no ramp: the longest
}

}  // namespace
}  // namespace thermocal::chamber
