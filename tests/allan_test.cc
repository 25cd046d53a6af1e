// Overlapping Allan deviation (thermal_models/allan.h) against known truth: discrete white noise
// (AVAR = s^2 / m exactly), a discrete rate random walk (AVAR = K^2 tau0 (2 m^2 + 1) / (6 m)
// exactly, -> K^2 tau / 3), their sum, a constant under tiny noise, the pooling of segments, the
// chi-squared machinery and the input refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "gauss_test_util.h"
#include "thermal_models/allan.h"

namespace {

using thermocal::models::AllanEdf;
using thermocal::models::AllanEdfModel;
using thermocal::models::AllanOptions;
using thermocal::models::AllanResult;
using thermocal::models::AnalyseAllan;
using thermocal::models::ChiSquaredQuantile;
using thermocal::models::kBiasInstabilityFactor;

using thermocal::testing::Gauss;

/// y = mean + white (sd sigma) + a rate random walk of level K (increments K sqrt(tau0)).
std::vector<double> Series(std::size_t n, double tau0, double mean, double sigma, double k,
                           std::uint64_t seed) {
  Gauss g(seed);
  std::vector<double> y(n);
  double walk = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    y[i] = mean + walk + sigma * g();
    walk += k * std::sqrt(tau0) * g();
  }
  return y;
}

/// The exact AVAR of the discrete model at cluster size m.
double TrueAdev(double sigma, double k, double tau0, std::size_t m) {
  const double md = static_cast<double>(m);
  return std::sqrt(sigma * sigma / md + k * k * tau0 * (2.0 * md * md + 1.0) / (6.0 * md));
}

constexpr double kFs = 100.0, kTau0 = 1.0 / kFs;

TEST(AllanTest, ChiSquaredQuantilesMatchTables) {
  // nu = 2 is exponential: the quantile is -2 ln(1 - p) exactly.
  EXPECT_NEAR(ChiSquaredQuantile(2.0, 0.5), 2.0 * std::log(2.0), 1e-12);
  EXPECT_NEAR(ChiSquaredQuantile(2.0, 0.975), -2.0 * std::log(0.025), 1e-11);
  // Printed tables (Abramowitz & Stegun 26.8, 6 digits).
  EXPECT_NEAR(ChiSquaredQuantile(1.0, 0.975), 5.02389, 1e-5);
  EXPECT_NEAR(ChiSquaredQuantile(10.0, 0.025), 3.24697, 1e-5);
  EXPECT_NEAR(ChiSquaredQuantile(10.0, 0.975), 20.4832, 1e-4);
  EXPECT_NEAR(ChiSquaredQuantile(100.0, 0.95), 124.342, 1e-3);
  EXPECT_THROW(ChiSquaredQuantile(0.0, 0.5), std::invalid_argument);
  EXPECT_THROW(ChiSquaredQuantile(3.0, 1.0), std::invalid_argument);
}

TEST(AllanTest, EdfFollowsTheLimits) {
  // m = 1 under white rate noise: n - 1 terms with neighbour correlation -1/2 give 2 E[S]^2 /
  // Var S = 2 (n-1)^2 / (3 (n-1) - 1), about 2n/3.
  const std::size_t n = 30000;
  EXPECT_NEAR(AllanEdf(n, 1, AllanEdfModel::kWhiteRate) / (2.0 * n / 3.0), 1.0, 1e-3);
  // Large n/m: 1.5 n/m (white), about n/m for the conservative (rate random walk) edf.
  EXPECT_NEAR(AllanEdf(n, 100, AllanEdfModel::kWhiteRate) / (1.5 * n / 100.0), 1.0, 0.01);
  EXPECT_NEAR(AllanEdf(n, 100, AllanEdfModel::kConservative) / (n / 100.0), 1.0, 0.02);
  EXPECT_GE(AllanEdf(4, 2, AllanEdfModel::kConservative), 1.0);
}

// White noise: ADEV = sigma / sqrt(fs tau) (slope -1/2). Over 40 seeds x 13 octave points
// (520 points), 95 % bounds leave 5 % outside if the edf is right; neighbouring points share
// data, which about triples the variance of the count against a binomial (sd about 1.7 % instead
// of 1 %), so [1.5 %, 10 %] is about 2 sd below and 3 sd above, and catches bounds that are too
// narrow or too wide by 20 % in width. N's relative error is 1/sqrt(2 edf) of its best point
// (edf 43 690 at m = 1: 0.34 %), so 2 % is 6 sd.
TEST(AllanTest, WhiteNoiseHasSlopeMinusHalfAndTheRightLevel) {
  const double sigma = 0.02;                     // rad/s
  const double n_true = sigma / std::sqrt(kFs);  // rad/sqrt(s)
  std::size_t outside = 0, points = 0, n_covered = 0, n_limit_holds = 0, b_reached = 0, k_seen = 0;
  const int seeds = 40;
  for (int seed = 1; seed <= seeds; ++seed) {
    const auto y = Series(1 << 16, kTau0, 0.3, sigma, 0.0, seed);
    const AllanResult r = AnalyseAllan(y, kTau0);
    ASSERT_EQ(r.points.size(), 13u);  // m = 1 .. 4096 <= 0.1 x 65536
    for (const auto& p : r.points) {
      const double truth = TrueAdev(sigma, 0.0, kTau0, p.m);
      EXPECT_NEAR(p.tau_s, p.m * kTau0, 1e-15);
      EXPECT_LT(p.adev_lo, p.adev);
      EXPECT_GT(p.adev_hi, p.adev);
      outside += truth < p.adev_lo || truth > p.adev_hi;
      ++points;
    }
    ASSERT_TRUE(r.random_walk.observed) << r.random_walk.reason;
    EXPECT_NEAR(r.random_walk.value / n_true, 1.0, 0.02) << "seed " << seed;
    EXPECT_EQ(r.random_walk.first_point, 0u);
    EXPECT_DOUBLE_EQ(r.random_walk.tau_s, 1.0);
    n_limit_holds += r.random_walk.upper_limit >= n_true;
    n_covered += r.random_walk.lo <= n_true && n_true <= r.random_walk.hi;
    b_reached += r.bias_instability.observed;
    k_seen += r.rate_random_walk.observed;
  }
  const double frac = static_cast<double>(outside) / static_cast<double>(points);
  EXPECT_GE(frac, 0.015);
  EXPECT_LE(frac, 0.10);
  // N's bounds are those of one point: 95 % coverage, binomial sd 3.4 % over 40 seeds.
  EXPECT_GE(n_covered, 34u);
  // The upper limit is the first point's 97.5 % bound: it fails in 1 seed of 40 on average.
  EXPECT_GE(n_limit_holds, 37u);
  // A falling white curve has no minimum inside the range and no +1/2 line: a false detection
  // needs a point's 97.5 % bound on the wrong side, so a handful of seeds at most.
  EXPECT_LE(b_reached, 6u);
  EXPECT_LE(k_seen, 2u);
}

TEST(AllanTest, WhiteNoiseReasonsWhenNothingElseIsSeen) {
  const auto y = Series(1 << 16, kTau0, 0.0, 0.01, 0.0, 7);
  const AllanResult r = AnalyseAllan(y, kTau0);
  ASSERT_FALSE(r.bias_instability.observed);
  EXPECT_NE(r.bias_instability.reason.find("not reached"), std::string::npos);
  EXPECT_TRUE(std::isnan(r.bias_instability.value));
  // The upper limit holds: the true flicker level is 0.
  EXPECT_GT(r.bias_instability.upper_limit, 0.0);
  ASSERT_FALSE(r.rate_random_walk.observed);
  EXPECT_NE(r.rate_random_walk.reason.find("+0.5"), std::string::npos);
  EXPECT_GT(r.rate_random_walk.upper_limit, 0.0);
}

// Rate random walk of level K: ADEV -> K sqrt(tau/3) (slope +1/2). The white-rate edf is too
// optimistic here (the file comment), so coverage is checked with the conservative edf. K comes
// mostly from the first points of the run (m = 4, 8: edf about n/m = 65 536), where the discrete
// model's sqrt((2m^2+1)/(2m^2)) is 1.5 % and 0.4 % above the limit line (m = 2, 6 % above, has
// slope 0.37 and is left out); with the noise (0.5 %), 3 %.
TEST(AllanTest, RateRandomWalkHasSlopePlusHalfAndTheRightLevel) {
  const double k = 1e-4;  // rad/s/sqrt(s)
  AllanOptions o;
  o.edf_model = AllanEdfModel::kConservative;
  std::size_t outside = 0, points = 0;
  for (int seed = 1; seed <= 20; ++seed) {
    const auto y = Series(1 << 18, kTau0, 0.01, 0.0, k, 100 + seed);
    const AllanResult r = AnalyseAllan(y, kTau0, o);
    for (const auto& p : r.points) {
      const double truth = TrueAdev(0.0, k, kTau0, p.m);
      outside += truth < p.adev_lo || truth > p.adev_hi;
      ++points;
    }
    // Slope from m = 8 (within 0.4 % of the limit) to m = 1024, 7 octaves on (log tau range
    // 4.85): m = 1024's relative error 1/sqrt(2 x 250) = 4.5 % is 0.009 in slope, 0.05 is 5 sd
    // (the last points, edf 13 to 60 and strongly skewed for a random walk, are not used).
    const auto &p8 = r.points[3], &p1024 = r.points[10];
    ASSERT_EQ(p8.m, 8u);
    ASSERT_EQ(p1024.m, 1024u);
    const double slope = std::log(p1024.adev / p8.adev) / std::log(p1024.tau_s / p8.tau_s);
    EXPECT_NEAR(slope, 0.5, 0.05) << "seed " << seed;
    ASSERT_TRUE(r.rate_random_walk.observed) << r.rate_random_walk.reason;
    EXPECT_NEAR(r.rate_random_walk.value / k, 1.0, 0.03) << "seed " << seed;
    EXPECT_GE(r.rate_random_walk.tau_from_s, 4 * kTau0);
    EXPECT_DOUBLE_EQ(r.rate_random_walk.tau_s, 3.0);
    EXPECT_FALSE(r.random_walk.observed);
    ASSERT_FALSE(r.bias_instability.observed);
    EXPECT_NE(r.bias_instability.reason.find("rises from the shortest"), std::string::npos);
  }
  // Conservative bounds: at most the nominal 5 % outside (a random walk's points are strongly
  // correlated, so the count moves in blocks: 10 % allows for that).
  EXPECT_LE(static_cast<double>(outside) / static_cast<double>(points), 0.10);
}

// White + rate random walk crossing at tau_c = sqrt(3) N / K = 3 s: N from the short taus, K from
// the long ones, and the minimum (a flat bottom of no flicker: B read off as the IEEE rule reads
// it, sigma_min / 0.664, sigma_min^2 = 2 N^2 / tau_c) at tau_c within an octave. On the octave
// grid the lowest point is within a factor sqrt 2 of tau_c, where the curve is at most 3 % above
// its minimum; its edf is about 5000 (1 %): 6 %. K's line starts where K's term is 9x the white
// one: up to 5 % bias at the first point of the run, less on average, plus noise: 8 %.
TEST(AllanTest, WhitePlusRandomWalkReadsBoth) {
  const double sigma = 0.01, n_true = sigma / std::sqrt(kFs), tau_c = 3.0;
  const double k_true = std::sqrt(3.0) * n_true / tau_c;
  const double b_curve = std::sqrt(2.0 * n_true * n_true / tau_c) / kBiasInstabilityFactor;
  for (int seed = 1; seed <= 4; ++seed) {
    const auto y = Series(1 << 20, kTau0, -0.2, sigma, k_true, 300 + seed);
    const AllanResult r = AnalyseAllan(y, kTau0);
    ASSERT_TRUE(r.random_walk.observed) << r.random_walk.reason;
    ASSERT_TRUE(r.rate_random_walk.observed) << r.rate_random_walk.reason;
    ASSERT_TRUE(r.bias_instability.observed) << r.bias_instability.reason;
    EXPECT_NEAR(r.random_walk.value / n_true, 1.0, 0.02);
    EXPECT_LE(r.random_walk.tau_to_s, 1.0);
    EXPECT_NEAR(r.rate_random_walk.value / k_true, 1.0, 0.08);
    EXPECT_GE(r.rate_random_walk.tau_from_s, 5.0);
    EXPECT_NEAR(r.bias_instability.value / b_curve, 1.0, 0.06);
    EXPECT_GT(r.bias_instability.tau_s, tau_c / 2.0);
    EXPECT_LT(r.bias_instability.tau_s, tau_c * 2.0);
  }
}

// 9.81 m/s^2 under 1e-9 m/s^2 noise: without the mean removed, the cumulative sum reaches 6e5
// and its rounding (1e-10 per entry) would be 10 % of the m = 1 second differences (1.4e-9).
TEST(AllanTest, ConstantPlusTinyNoiseKeepsItsDigits) {
  const double sigma = 1e-9;
  const auto y = Series(1 << 16, kTau0, 9.81, sigma, 0.0, 11);
  const AllanResult r = AnalyseAllan(y, kTau0);
  for (const auto& p : r.points) {
    const double truth = TrueAdev(sigma, 0.0, kTau0, p.m);
    EXPECT_NEAR(p.adev / truth, 1.0, 4.0 / std::sqrt(2.0 * p.edf)) << "m = " << p.m;
  }
  ASSERT_TRUE(r.random_walk.observed);
  EXPECT_NEAR(r.random_walk.value / (sigma / std::sqrt(kFs)), 1.0, 0.02);
  // An exact constant: zero deviation, nothing observed, no NaN in the curve.
  const std::vector<double> flat(1000, 9.81);
  const AllanResult z = AnalyseAllan(flat, kTau0);
  for (const auto& p : z.points) EXPECT_EQ(p.adev, 0.0);
}

TEST(AllanTest, PooledHalvesEqualTheWholeUpToTheJunction) {
  const std::size_t half = 1 << 15;
  const auto y = Series(2 * half, kTau0, 0.05, 0.01, 0.0, 21);
  const std::span<const double> all(y);
  const std::span<const double> halves[] = {all.first(half), all.last(half)};
  const AllanResult whole = AnalyseAllan(all, kTau0);
  const AllanResult pooled = AnalyseAllan(halves, kTau0);
  const AllanResult a = AnalyseAllan(halves[0], kTau0), b = AnalyseAllan(halves[1], kTau0);
  ASSERT_EQ(pooled.points.size(), a.points.size());  // m up to 0.1 x the longest segment
  EXPECT_EQ(pooled.segments, 2u);
  EXPECT_EQ(pooled.samples, 2 * half);
  for (std::size_t i = 0; i < pooled.points.size(); ++i) {
    const auto &p = pooled.points[i], &w = whole.points[i], &pa = a.points[i], &pb = b.points[i];
    ASSERT_EQ(p.m, w.m);
    // The pooling identity: sums of squares and counts add.
    const double sum = pa.adev * pa.adev * pa.terms + pb.adev * pb.adev * pb.terms;
    EXPECT_NEAR(p.adev * p.adev * p.terms / sum, 1.0, 1e-12);
    EXPECT_EQ(p.terms, pa.terms + pb.terms);
    EXPECT_EQ(p.segments, 2u);
    // Against the whole: only the 2m - 1 terms straddling the junction differ, and the cluster
    // count by at most one.
    EXPECT_EQ(w.terms - p.terms, 2 * p.m - 1);
    EXPECT_LE(w.clusters - p.clusters, 1u);
    // Those terms' mean has a relative sd of about 1 (a few independent squares): the variances
    // differ by at most about 4 x their share of the terms.
    const double share = static_cast<double>(2 * p.m - 1) / static_cast<double>(w.terms);
    EXPECT_NEAR(p.adev * p.adev / (w.adev * w.adev), 1.0, 4.0 * share + 1e-12) << "m = " << p.m;
  }
}

// Soaks at different biases: pooling removes each segment's mean, so the step between soaks (a
// large "drift" to a concatenation) does not enter, and a short segment only counts where it can.
TEST(AllanTest, SegmentsAtDifferentBiasesPoolToTheWhiteTruth) {
  const double sigma = 0.005;
  std::vector<std::vector<double>> soaks;
  for (int j = 0; j < 5; ++j) soaks.push_back(Series(20000, kTau0, 0.1 * j, sigma, 0.0, 40 + j));
  soaks.push_back(Series(50, kTau0, 3.0, sigma, 0.0, 50));  // too short beyond m = 25
  std::vector<std::span<const double>> segs(soaks.begin(), soaks.end());
  const AllanResult r = AnalyseAllan(segs, kTau0);
  ASSERT_EQ(r.points.size(), 11u);  // m = 1 .. 1024 <= 0.1 x 20000
  for (const auto& p : r.points) {
    EXPECT_EQ(p.segments, p.m <= 25 ? 6u : 5u);
    const double truth = TrueAdev(sigma, 0.0, kTau0, p.m);
    EXPECT_NEAR(p.adev / truth, 1.0, 4.0 / std::sqrt(2.0 * p.edf)) << "m = " << p.m;
  }
  ASSERT_TRUE(r.random_walk.observed);
  EXPECT_NEAR(r.random_walk.value / (sigma / std::sqrt(kFs)), 1.0, 0.02);
}

TEST(AllanTest, LogSpacingAndThreadsGiveTheSameCurve) {
  const auto y = Series(1 << 16, kTau0, 0.0, 0.01, 0.0, 61);
  AllanOptions o;
  o.points_per_decade = 10;
  const AllanResult r = AnalyseAllan(y, kTau0, o);
  ASSERT_GT(r.points.size(), 30u);  // 3.8 decades
  for (std::size_t i = 1; i < r.points.size(); ++i) {
    EXPECT_GT(r.points[i].m, r.points[i - 1].m);
    if (r.points[i].m > 100) {
      EXPECT_NEAR(r.points[i].tau_s / r.points[i - 1].tau_s, std::pow(10.0, 0.1), 0.02);
    }
  }
  o.threads = 2;
  const AllanResult t = AnalyseAllan(y, kTau0, o);
  ASSERT_EQ(t.points.size(), r.points.size());
  for (std::size_t i = 0; i < r.points.size(); ++i) EXPECT_EQ(t.points[i].adev, r.points[i].adev);
}

TEST(AllanTest, RefusesBadInput) {
  const auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  std::vector<double> good(100, 1.0), bad(100, 1.0);
  bad[5] = std::numeric_limits<double>::quiet_NaN();
  const std::span<const double> segs[] = {good, bad};
  auto m = message([&] { AnalyseAllan(segs, kTau0); });
  EXPECT_NE(m.find("segment 1"), std::string::npos) << m;
  EXPECT_NE(m.find("sample 5"), std::string::npos) << m;
  EXPECT_NE(m.find("nan"), std::string::npos) << m;
  bad[5] = std::numeric_limits<double>::infinity();
  EXPECT_NE(message([&] { AnalyseAllan(bad, kTau0); }).find("inf"), std::string::npos);
  for (double t0 : {0.0, -0.01, std::numeric_limits<double>::quiet_NaN()})
    EXPECT_NE(message([&] { AnalyseAllan(good, t0); }).find("tau0_s"), std::string::npos);
  EXPECT_NE(message([&] {
              AnalyseAllan(std::span<const std::span<const double>>(), kTau0);
            }).find("no segment"),
            std::string::npos);
  const std::vector<double> one(1, 0.5), none;
  const std::span<const double> tiny[] = {one, none, one};
  m = message([&] { AnalyseAllan(tiny, kTau0); });
  EXPECT_NE(m.find("too few samples"), std::string::npos) << m;
  EXPECT_NE(m.find("has 1 sample"), std::string::npos) << m;
  AllanOptions o;
  o.max_cluster_fraction = 0.7;
  EXPECT_NE(message([&] { AnalyseAllan(good, kTau0, o); }).find("max_cluster_fraction"),
            std::string::npos);
  o = {};
  o.confidence = 1.0;
  EXPECT_NE(message([&] { AnalyseAllan(good, kTau0, o); }).find("confidence"), std::string::npos);
  // Two samples are enough for one point (m = 1, one term).
  const std::vector<double> two = {1.0, 2.0};
  const AllanResult r = AnalyseAllan(two, kTau0);
  ASSERT_EQ(r.points.size(), 1u);
  EXPECT_NEAR(r.points[0].adev, std::sqrt(0.5), 1e-15);
  EXPECT_EQ(r.points[0].terms, 1u);
  EXPECT_FALSE(r.random_walk.observed);
}

TEST(AllanTest, EdfModelNamesRoundTrip) {
  for (auto m : {AllanEdfModel::kWhiteRate, AllanEdfModel::kConservative})
    EXPECT_EQ(thermocal::models::ParseAllanEdfModel(thermocal::models::AllanEdfModelName(m)), m);
  EXPECT_FALSE(thermocal::models::ParseAllanEdfModel("white").has_value());
}

// AllanAccumulator (segments one at a time, as validate streams the soaks) gives AnalyseAllan's
// result of the same segments bit for bit: every point and read-off, octave and log-spaced,
// the longest segment last (its cluster sizes reach beyond the earlier segments').
TEST(AllanAccumulator, SegmentsOneAtATimeGiveTheWholeResultBitForBit) {
  Gauss g(5);
  std::vector<std::vector<double>> segs;
  for (std::size_t n : {1u, 50u, 20000u, 3u, 70000u}) {
    std::vector<double> y(n);
    for (double& v : y) v = 1e-3 * g() + 2.0;
    segs.push_back(std::move(y));
  }
  for (int ppd : {0, 5}) {
    AllanOptions o;
    o.points_per_decade = ppd;
    std::vector<std::span<const double>> spans(segs.begin(), segs.end());
    const AllanResult whole = AnalyseAllan(spans, kTau0, o);
    thermocal::models::AllanAccumulator acc(kTau0, o);
    for (const auto& y : segs) acc.AddSegment(y);
    const AllanResult r = acc.Finish();
    ASSERT_EQ(r.points.size(), whole.points.size());
    EXPECT_EQ(r.samples, whole.samples);
    EXPECT_EQ(r.segments, whole.segments);
    for (std::size_t i = 0; i < r.points.size(); ++i) {
      EXPECT_EQ(r.points[i].m, whole.points[i].m);
      EXPECT_EQ(r.points[i].adev, whole.points[i].adev) << i;
      EXPECT_EQ(r.points[i].edf, whole.points[i].edf) << i;
      EXPECT_EQ(r.points[i].terms, whole.points[i].terms) << i;
    }
    EXPECT_EQ(r.random_walk.value, whole.random_walk.value);
    EXPECT_EQ(r.random_walk.observed, whole.random_walk.observed);
    EXPECT_EQ(r.bias_instability.upper_limit, whole.bias_instability.upper_limit);
  }
  thermocal::models::AllanAccumulator none(kTau0);
  EXPECT_THROW(none.Finish(), std::invalid_argument);
  EXPECT_THROW(thermocal::models::AllanAccumulator(0.0), std::invalid_argument);
}

}  // namespace
