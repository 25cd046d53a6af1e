// Out-of-family statistics (thermal_models/fleet_outliers.h) on inputs with known answers: robust
// z by hand, the features of curves built from known levels, slopes and a bump, the dT/dt rule,
// and the threshold's false-positive rate checked by an independent Monte Carlo.
#include "thermal_models/fleet_outliers.h"

#include "thermal_models/robust_stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(FleetOutliers, RobustZByHand) {
  // Median (element n/2 of the sorted values) 3. Qn: n = 5, h = 3, k = 3: the pairwise
  // distances sorted are 1, 1, 1, 2, 2, 3, 96, ...: the third is 1, times 2.2219 and c_5 = 0.844.
  double median = 0, scale = 0;
  const std::vector<double> z = RobustZ({1, 2, 3, 4, 100}, 0.0, false, &median, &scale);
  const double qn = 2.2219 * 0.844;
  EXPECT_EQ(median, 3.0);
  EXPECT_DOUBLE_EQ(scale, qn);
  EXPECT_DOUBLE_EQ(z[4], 97 / qn);
  EXPECT_DOUBLE_EQ(z[0], -2 / qn);
  // The floor, one-sidedness and NaN values (left out of median and scale, scored NaN).
  const std::vector<double> f = RobustZ({1, 2, 3, 4, 100, kNaN}, 10.0, true);
  EXPECT_DOUBLE_EQ(f[4], 9.7);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_TRUE(std::isnan(f[5]));
}

TEST(FleetOutliers, ThresholdFollowsTheTable) {
  EXPECT_TRUE(std::isinf(OutlierThreshold(4)));
  EXPECT_DOUBLE_EQ(OutlierThreshold(10), 7.85);
  EXPECT_DOUBLE_EQ(OutlierThreshold(8), 10.49);
  EXPECT_DOUBLE_EQ(OutlierThreshold(12), 6.56);
  EXPECT_DOUBLE_EQ(OutlierThreshold(19), 5.24);
  EXPECT_DOUBLE_EQ(OutlierThreshold(1000), kMinOutlierZ);
  EXPECT_DOUBLE_EQ(OutlierThreshold(38), kMinOutlierZ);  // the table is below 5 from n = 22
}

// Qn (Rousseeuw and Croux) by hand, its consistency for Gaussian values and its breakdown.
TEST(FleetOutliers, QnSigmaByHandAndForGaussianValues) {
  EXPECT_TRUE(std::isnan(QnSigma(std::vector<double>{1.0})));
  // n = 4, h = 3, k = 3: distances {1, 2, 4, 1, 3, 2} sorted 1, 1, 2, ...: 2 x 2.2219 x 0.512.
  EXPECT_DOUBLE_EQ(QnSigma(std::vector<double>{0.0, 1.0, 2.0, 4.0}), 2 * 2.2219 * 0.512);
  // 200 standard normal values: Qn's standard error is about 0.6 / sqrt(200) ~ 0.043 of sigma
  // (efficiency 82 %): within 0.15 of 1 at 3.5 standard errors. Half of them replaced by 1e6
  // minus one: Qn still of the Gaussian half's order (it breaks down only beyond half).
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  std::vector<double> v(200);
  for (double& x : v) x = normal(rng);
  EXPECT_NEAR(QnSigma(v), 1.0, 0.15);
  for (std::size_t i = 0; i < 99; ++i) v[i] = 1e6;
  EXPECT_LT(QnSigma(v), 5.0);
}

// The false-alarm level: the tabulated decades exactly, log-linear between, the floor 5, and a
// refusal outside [1e-5, 1e-3].
TEST(FleetOutliers, ThresholdAtOtherFalseAlarmLevels) {
  EXPECT_DOUBLE_EQ(OutlierThreshold(8, 1e-3), 5.92);
  EXPECT_DOUBLE_EQ(OutlierThreshold(8, 1e-5), 18.55);
  EXPECT_DOUBLE_EQ(OutlierThreshold(12, 1e-5), 9.37);
  EXPECT_DOUBLE_EQ(OutlierThreshold(12, 1e-3), kMinOutlierZ);  // q = 4.48, the floor
  const double w = -3.0 - std::log10(3e-4);                    // 0.52 of the way to 1e-4
  EXPECT_NEAR(OutlierThreshold(8, 3e-4), (1 - w) * 5.92 + w * 10.49, 1e-12);
  EXPECT_THROW(OutlierThreshold(8, 2e-3), std::invalid_argument);
  EXPECT_THROW(OutlierThreshold(8, 1e-6), std::invalid_argument);
  FleetChannelInput in;
  in.grid_c = {0, 1, 2};
  in.false_alarm = 0.01;
  std::string why;
  EXPECT_FALSE(in.IsValid(&why));
  EXPECT_NE(why.find("false_alarm"), std::string::npos) << why;
}

// The 1e-3 column's claim with another generator and seed: a unit of a Gaussian fleet of 8
// exceeds OutlierThreshold(8, 1e-3) = 5.92 with probability 1e-3. 3.2e6 scores: 3200 expected
// (Poisson sd 57; the table is good to ~3 %): [2850, 3550].
TEST(FleetOutliers, FalseAlarmRateAtOneInAThousand) {
  std::mt19937 rng(20261218);
  std::normal_distribution<double> normal;
  const double t = OutlierThreshold(8, 1e-3);
  std::size_t over = 0;
  std::vector<double> v(8);
  for (int trial = 0; trial < 400000; ++trial) {
    for (double& x : v) x = normal(rng);
    for (double z : RobustZ(v, 0.0, false)) over += std::abs(z) > t;
  }
  EXPECT_GE(over, 2850u);
  EXPECT_LE(over, 3550u);
}

// The table's claim, checked with another generator and seed than the one that made it: a unit
// of a Gaussian fleet of 10 exceeds OutlierThreshold(10) with probability 1e-4. 4e6 scores give
// 400 expected exceedances (Poisson sd 20; and the table is good to ~3 %): [300, 520].
TEST(FleetOutliers, ThresholdsFalsePositiveRateIsAsStated) {
  std::mt19937 rng(20261217);
  std::normal_distribution<double> normal;
  const double t = OutlierThreshold(10);
  std::size_t over = 0, scores = 0;
  std::vector<double> v(10);
  for (int trial = 0; trial < 400000; ++trial) {
    for (double& x : v) x = normal(rng);
    for (double z : RobustZ(v, 0.0, false)) over += std::abs(z) > t;
    scores += v.size();
  }
  EXPECT_EQ(scores, 4000000u);
  EXPECT_GE(over, 300u);
  EXPECT_LE(over, 520u);
}

// Ten units: curves level_u + 0.01 x(T) with known levels (the median curve is then the median
// level's), one with a Gaussian bump. Level is exactly the level difference, slope 0, shape 0 but
// for the bumped unit, which alone is flagged (on shape) and leaves the 95 % envelope at the bump.
TEST(FleetOutliers, CurveFeaturesOfKnownCurves) {
  FleetChannelInput in;
  for (int k = 0; k <= 40; ++k) in.grid_c.push_back(-10 + 1.5 * k);  // -10 .. 50
  const std::vector<double> levels = {0.0, 0.1, -0.1, 0.05, -0.05, 0.2, -0.2, 0.15, -0.15, 0.02};
  for (std::size_t u = 0; u < levels.size(); ++u) {
    std::vector<double> c;
    for (double t : in.grid_c) {
      double y = levels[u] + 0.01 * (t - 20) / 30;
      if (u == 3) y += 2.0 * std::exp(-0.5 * std::pow((t - 20) / 4, 2));
      c.push_back(y);
    }
    in.curves.push_back(c);
    in.curve_sigma.push_back(0.01);
    in.rate.push_back(0.5 + 0.01 * static_cast<double>(u));
    in.rate_sigma.push_back(0.01);
    in.residual_rms.push_back(1.0);
  }
  const FleetChannelResult r = AnalyseFleetChannel(in);
  ASSERT_EQ(r.features.size(), 5u);
  const FleetFeature &level = r.features[0], &slope = r.features[1], &shape = r.features[2];
  EXPECT_EQ(level.name, "level");
  // The median level (upper median of the 10) is 0.02: unit 0's deviation is -0.02.
  EXPECT_NEAR(level.value[0], -0.02, 1e-12);
  EXPECT_NEAR(level.value[5], 0.18, 1e-12);
  for (std::size_t u = 0; u < levels.size(); ++u) {
    if (u == 3) continue;
    EXPECT_NEAR(slope.value[u], 0.0, 1e-12) << u;
    EXPECT_NEAR(shape.value[u], 0.0, 1e-12) << u;
    for (const FleetFeature& f : r.features) EXPECT_FALSE(f.Flags(u)) << f.name << " " << u;
  }
  EXPECT_TRUE(shape.Flags(3));
  // The bump's RMS about a line over the 60 degC grid is ~0.6 (2 sqrt(4 sqrt(pi) / 60) = 0.69
  // before the line takes its share); the others' shapes are 0, so the scale is the floor 0.01.
  EXPECT_NEAR(shape.value[3], 0.6, 0.05);
  EXPECT_DOUBLE_EQ(shape.scale, 0.01);
  EXPECT_GT(shape.z[3], 50.0);
  EXPECT_NEAR(in.grid_c[r.outside95_at[3]], 20.0, 0.75);
  EXPECT_GT(r.outside95[3], 1.5);
  EXPECT_EQ(r.outside95[0], 0.0);
}

// dT/dt: units without the term (NaN) are not scored. With most units having it, the centre is
// their median; with fewer than half, 0 (and with fewer than 5 the floor is the scale).
TEST(FleetOutliers, RateScoredOnUnitsWithTheTerm) {
  FleetChannelInput in;
  in.grid_c = {0, 10, 20};
  const std::size_t n = 10;
  for (std::size_t u = 0; u < n; ++u) {
    in.curves.push_back({0, 0, 0});
    in.curve_sigma.push_back(0);
    in.residual_rms.push_back(1);
    in.rate_sigma.push_back(0.01);
  }
  in.rate = {0.10, 0.11, 0.09, 0.105, 0.095, 0.10, 0.6, kNaN, kNaN, kNaN};
  FleetChannelResult r = AnalyseFleetChannel(in);
  const FleetFeature& rate = r.features[3];
  EXPECT_EQ(rate.name, "rate");
  EXPECT_EQ(rate.scored, 7u);
  EXPECT_DOUBLE_EQ(rate.median, 0.10);
  EXPECT_TRUE(rate.Flags(6));
  EXPECT_TRUE(std::isnan(rate.z[7]));
  for (std::size_t u = 0; u < 6; ++u) EXPECT_FALSE(rate.Flags(u)) << u;
  // Three of ten with the term: scored against 0 on the floor 0.01 (no fleet spread is measured,
  // so it holds no typical error) with each unit's own standard error 0.01 in quadrature.
  in.rate = {0.03, kNaN, 0.5, kNaN, kNaN, kNaN, -0.02, kNaN, kNaN, kNaN};
  r = AnalyseFleetChannel(in);
  EXPECT_EQ(r.features[3].median, 0.0);
  EXPECT_DOUBLE_EQ(r.features[3].scale, 0.01);
  EXPECT_DOUBLE_EQ(r.features[3].z[2], 0.5 / std::hypot(0.01, 0.01));
  EXPECT_TRUE(r.features[3].Flags(2));
  EXPECT_FALSE(r.features[3].Flags(0));
}

// Every unit scored (rate probes): the fleet's spread holds the typical standard error 0.01; a
// unit's own error replaces it. Unit 8's rate is poorly measured (0.2): its offset 0.5 is not
// held against it; unit 9's is as well measured as the others' and is flagged.
TEST(FleetOutliers, RateUnitsOwnErrorReplacesTheTypicalOne) {
  FleetChannelInput in;
  in.grid_c = {0, 10, 20};
  const std::vector<double> rate = {0.10, 0.13, 0.07, 0.115, 0.085, 0.10, 0.12, 0.08, 0.6, 0.6};
  for (std::size_t u = 0; u < rate.size(); ++u) {
    in.curves.push_back({0, 0, 0});
    in.curve_sigma.push_back(0);
    in.residual_rms.push_back(1);
    in.rate.push_back(rate[u]);
    in.rate_sigma.push_back(u == 8 ? 0.2 : 0.01);
  }
  const FleetFeature r = AnalyseFleetChannel(in).features[3];
  const double s = r.scale;
  ASSERT_GT(s, 0.01);  // the good units' spread, above the floor (the median error 0.01)
  EXPECT_DOUBLE_EQ(r.z[9], (0.6 - r.median) / s);
  EXPECT_DOUBLE_EQ(r.z[8], (0.6 - r.median) / std::sqrt(s * s - 0.01 * 0.01 + 0.2 * 0.2));
  EXPECT_TRUE(r.Flags(9));
  EXPECT_FALSE(r.Flags(8));
}

TEST(FleetOutliers, RefusesInconsistentInput) {
  FleetChannelInput in;
  in.grid_c = {0, 1};
  std::string why;
  EXPECT_FALSE(in.IsValid(&why));
  in.grid_c = {0, 1, 2};
  in.curves = {{0, 0, 0}};
  EXPECT_FALSE(in.IsValid(&why));
  EXPECT_THROW(AnalyseFleetChannel(in), std::invalid_argument);
}

}  // namespace
}  // namespace thermocal::models
