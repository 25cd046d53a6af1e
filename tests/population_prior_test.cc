// The population prior's maths (thermal_models/population_prior.h) on synthetic runs with exact
// temperatures: the MAP fit's limits (an infinitely weak prior gives the ordinary fit, an
// infinitely strong one the prior mean, the effective weights going from 0 to 1 with it), its
// refusals, the projection onto the common basis and the learning of mean and covariance against
// a known population.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <random>
#include <vector>

#include "fit_test_util.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/population_prior.h"

namespace thermocal::models {
namespace {

using testing::Generate;
using testing::Ramp;
using testing::Soak;

constexpr double kSigma = 1e-3;  // white noise per sample [U]

// A cubic curve with a dT/dt term on [-20, 70] degC.
double Curve(double t) {
  const double u = t - 25;
  return 2e-3 + 8e-5 * u + 1e-6 * u * u - 1e-8 * u * u * u;
}

FitData ShortRun(std::uint64_t seed) {
  const auto run = Generate(
      25, {Soak(10), Ramp(50, 2.0), Soak(10), Ramp(35, 1.0), Soak(5)}, 1.0,
      [](double t, double tdot, double) { return Curve(t) + 0.02 * tdot; }, kSigma, seed);
  return testing::Reduce(run, 30);
}

// A prior on [-20, 70] for poly3 + dtdt0 with mean `mean` and covariance `scale` * a fixed SPD
// matrix (a correlated one, so the test covers more than the diagonal).
ChannelPrior MakePrior(const Eigen::VectorXd& mean, double scale) {
  ChannelPrior p;
  p.basis = PriorBasis{TemperatureScale{-20, 70}, 3, 0};
  p.mean = mean;
  Eigen::VectorXd sd(5);
  sd << 1e-3, 1e-3, 5e-4, 2e-4, 5e-3;
  Eigen::MatrixXd r = Eigen::MatrixXd::Identity(5, 5);
  r(0, 2) = r(2, 0) = 0.4;
  r(1, 3) = r(3, 1) = -0.3;
  p.covariance = scale * sd.asDiagonal() * r * sd.asDiagonal();
  p.units = 10;
  return p;
}

Eigen::VectorXd SomeMean() {
  Eigen::VectorXd m(5);
  m << 3e-3, 2e-3, 1e-3, -1e-4, 0.015;
  return m;
}

TEST(MapFit, InfinitelyWeakPriorIsTheOrdinaryFit) {
  FitData d = ShortRun(1);
  const MapFitResult map = FitOffsetMap(d, MakePrior(SomeMean(), 1e16), OffsetFitOptions{});
  // The ordinary fit of the same terms on the same basis range.
  d.temp_min_c = -20;
  d.temp_max_c = 70;
  const OffsetFitResult ols = FitOffsetTerms(d, OffsetTerms{3, 0, 0, false}, OffsetFitOptions{});
  ASSERT_EQ(map.fit.model.parameters().size(), ols.model.parameters().size());
  for (std::size_t k = 0; k < ols.model.parameters().size(); ++k) {
    // The prior's rows weigh 1e-16 of the data's information here: agreement to rounding of the
    // extrapolated (poorly determined, condition ~1e3) coefficients.
    const double se = std::sqrt(ols.model.covariance()(k, k));
    EXPECT_NEAR(map.fit.model.parameter(static_cast<int>(k)),
                ols.model.parameter(static_cast<int>(k)), 1e-6 * se)
        << k;
    EXPECT_LT(map.prior_weight[k], 1e-9) << k;
  }
}

TEST(MapFit, InfinitelyStrongPriorIsThePriorMean) {
  const FitData d = ShortRun(2);
  const Eigen::VectorXd mean = SomeMean();
  const ChannelPrior prior = MakePrior(mean, 1e-16);
  const MapFitResult map = FitOffsetMap(d, prior, OffsetFitOptions{});
  for (int k = 0; k < 5; ++k) {
    // Prior standard deviations of 1e-8 times the above: the data move the estimate by a tiny
    // fraction of that.
    EXPECT_NEAR(map.fit.model.parameter(k), mean[k], std::sqrt(prior.covariance(k, k))) << k;
    EXPECT_GT(map.prior_weight[static_cast<std::size_t>(k)], 1 - 1e-6) << k;
  }
}

TEST(MapFit, EffectiveWeightGrowsWithThePriorStrength) {
  const FitData d = ShortRun(3);
  std::vector<double> last(5, -1.0);
  for (double scale : {1e6, 1e2, 1.0, 1e-2, 1e-6}) {
    const MapFitResult map = FitOffsetMap(d, MakePrior(SomeMean(), scale), OffsetFitOptions{});
    for (std::size_t k = 0; k < 5; ++k) {
      EXPECT_GE(map.prior_weight[k], 0.0);
      EXPECT_LE(map.prior_weight[k], 1.0);
      EXPECT_GT(map.prior_weight[k], last[k]) << "scale " << scale << " parameter " << k;
      last[k] = map.prior_weight[k];
    }
  }
}

TEST(MapFit, PriorRecoversTheCurveOutsideTheShortRun) {
  // Truth = the prior mean's curve; a short run over 25..50 degC; the MAP curve over the whole
  // range stays within a few noise-limited errors of the truth, the prior fixes what the run
  // does not see.
  const PriorBasis basis{TemperatureScale{-20, 70}, 3, 0};
  const FitData d = ShortRun(4);
  // theta of the truth: Curve projected, d0 = 0.02.
  OffsetModel exact(OffsetTerms{3, 0, 0, false}, basis.scale);
  {
    Eigen::MatrixXd a(50, 4);
    Eigen::VectorXd b(50);
    for (int i = 0; i < 50; ++i) {
      const double x = -1 + 2.0 * i / 49.0;
      double v[4];
      ChebyshevValues(x, 4, v);
      for (int k = 0; k < 4; ++k) a(i, k) = v[k];
      b[i] = Curve(basis.scale.FromX(x));
    }
    const Eigen::VectorXd c = a.colPivHouseholderQr().solve(b);
    exact.set_parameters({c[0], c[1], c[2], c[3], 0.02});
  }
  Eigen::VectorXd mean(5);
  for (int k = 0; k < 5; ++k) mean[k] = exact.parameter(k);
  const MapFitResult map = FitOffsetMap(d, MakePrior(mean, 0.01), OffsetFitOptions{});
  double worst = 0;
  for (double t = -20; t <= 70; t += 0.5)
    worst = std::max(worst, std::abs(map.fit.model.SteadyState(t) - Curve(t)));
  // The prior's standard deviation of the curve is ~0.1 * 1e-3; the data pull within the run's
  // range only. 3e-4 is three of them at the far end.
  EXPECT_LT(worst, 3e-4);
  EXPECT_EQ(map.fit.model.scale().t_min_c, -20);
  EXPECT_EQ(map.fit.model.scale().t_max_c, 70);
}

TEST(MapFit, RefusesDataBeyondThePriorsRange) {
  const FitData d = ShortRun(5);  // 25..50 degC
  ChannelPrior p = MakePrior(SomeMean(), 1.0);
  p.basis.scale = TemperatureScale{30, 70};
  try {
    FitOffsetMap(d, p, OffsetFitOptions{});
    FAIL() << "no refusal";
  } catch (const FitError& e) {
    EXPECT_EQ(e.kind(), FitErrorKind::kBadInput);
    EXPECT_NE(std::string(e.what()).find("not covered by the prior's range [30.00, 70.00]"),
              std::string::npos)
        << e.what();
  }
  // Within the tolerance (1 degC below 25.0 .. the run starts at 25): accepted.
  p.basis.scale = TemperatureScale{25.5, 70};
  EXPECT_NO_THROW(FitOffsetMap(d, p, OffsetFitOptions{}));
  OffsetFitOptions robust;
  robust.loss = RobustLoss::kHuber;
  EXPECT_THROW(FitOffsetMap(d, MakePrior(SomeMean(), 1.0), robust), std::invalid_argument);
}

TEST(Projection, ExactForACurveOfTheBasisOrderAndConvertsTheStructureLag) {
  // A unit fitted on [-30, 80] with poly3 + dtdt1; the common range [-20, 70].
  OffsetModel m(OffsetTerms{3, 1, 0, false}, TemperatureScale{-30, 80});
  m.set_parameters({1e-3, 2e-3, -5e-4, 1e-4, 0.02, 0.004});
  const PriorBasis basis{TemperatureScale{-20, 70}, 3, 1};
  const double tau = 40;
  const Eigen::VectorXd theta = ProjectOntoBasis(m, tau, basis);
  OffsetModel p(basis.Terms(), basis.scale);
  p.set_parameters(std::vector<double>(theta.data(), theta.data() + theta.size()));
  // The steady-state curve is a cubic: carried exactly by the common cubic basis.
  for (double t = -20; t <= 70; t += 1) EXPECT_NEAR(p.SteadyState(t), m.SteadyState(t), 1e-14) << t;
  // Without the lag the order-1 dT/dt function is carried exactly.
  const Eigen::VectorXd plain = ProjectOntoBasis(m, 0.0, basis);
  OffsetModel q(basis.Terms(), basis.scale);
  q.set_parameters(std::vector<double>(plain.data(), plain.data() + plain.size()));
  for (double t = -20; t <= 70; t += 5)
    EXPECT_NEAR(q.Offset(t, 1.0, 0) - q.SteadyState(t), m.Offset(t, 1.0, 0) - m.SteadyState(t),
                1e-14);
  // With a basis of order 2 for dT/dt the lag's -tau b'(T) (quadratic) is exact too.
  const PriorBasis b2{TemperatureScale{-20, 70}, 3, 2};
  const Eigen::VectorXd lagged = ProjectOntoBasis(m, tau, b2);
  OffsetModel r(b2.Terms(), b2.scale);
  r.set_parameters(std::vector<double>(lagged.data(), lagged.data() + lagged.size()));
  for (double t = -20; t <= 70; t += 5) {
    const double h = 1e-3;
    const double slope = (m.SteadyState(t + h) - m.SteadyState(t - h)) / (2 * h);
    const double want = (m.Offset(t, 1.0, 0) - m.SteadyState(t)) - tau * slope;
    EXPECT_NEAR(r.Offset(t, 1.0, 0) - r.SteadyState(t), want, 1e-9) << t;
  }
  // The common range must lie within the unit's.
  EXPECT_THROW(ProjectOntoBasis(m, 0, PriorBasis{TemperatureScale{-40, 70}, 3, 0}), FitError);
}

TEST(Learning, MeanAndCovarianceOfAKnownPopulation) {
  const PriorBasis basis{TemperatureScale{-20, 70}, 1, 0};  // 3 parameters
  Eigen::Vector3d mu(1e-3, 2e-3, 0.02), sd(1e-4, 3e-4, 2e-3);
  Eigen::Matrix3d r;
  r << 1, 0.6, 0, 0.6, 1, -0.5, 0, -0.5, 1;
  const Eigen::Matrix3d sigma = sd.asDiagonal() * r * sd.asDiagonal();
  const Eigen::Matrix3d l = sigma.llt().matrixL();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01;
  const int n = 4000;
  std::vector<Eigen::VectorXd> thetas;
  for (int u = 0; u < n; ++u) {
    Eigen::Vector3d z(n01(rng), n01(rng), n01(rng));
    thetas.push_back(mu + l * z);
  }
  const ChannelPrior p = LearnChannelPrior(thetas, basis);
  for (int k = 0; k < 3; ++k) {
    // 4 standard errors of a mean of 4000 draws.
    EXPECT_NEAR(p.mean[k], mu[k], 4 * sd[k] / std::sqrt(n)) << k;
    // Variance: relative standard error sqrt(2/n) = 2.2 %; 4 of them.
    EXPECT_NEAR(p.covariance(k, k) / sigma(k, k), 1.0, 4 * std::sqrt(2.0 / n)) << k;
  }
  // Many units: hardly any shrinkage, and the correlations are kept (standard error of a
  // correlation ~ (1 - r^2)/sqrt(n) = 0.01).
  EXPECT_LT(p.shrinkage, 0.02);
  EXPECT_NEAR(p.covariance(0, 1) / (sd[0] * sd[1]), 0.6, 0.05);
  EXPECT_NEAR(p.covariance(1, 2) / (sd[1] * sd[2]), -0.5, 0.05);
  EXPECT_EQ(p.units, static_cast<std::size_t>(n));

  // Few units: strong shrinkage of the off-diagonal, the result still positive definite.
  std::vector<Eigen::VectorXd> few(thetas.begin(), thetas.begin() + 4);
  const ChannelPrior q = LearnChannelPrior(few, basis);
  EXPECT_GT(q.shrinkage, 0.1);
  std::string why;
  EXPECT_TRUE(q.IsValid(&why)) << why;
}

TEST(Learning, Refusals) {
  const PriorBasis basis{TemperatureScale{-20, 70}, 1, 0};
  const std::vector<Eigen::VectorXd> two = {Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 1, 3)};
  try {
    LearnChannelPrior(two, basis, "gyro_x_rad_s");
    FAIL();
  } catch (const FitError& e) {
    EXPECT_NE(std::string(e.what()).find("2 units are too few"), std::string::npos) << e.what();
  }
  // d0 identical on every unit: refused, naming it.
  const std::vector<Eigen::VectorXd> flat = {Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 1, 3),
                                             Eigen::Vector3d(1.5, 1.2, 3)};
  try {
    LearnChannelPrior(flat, basis, "gyro_x_rad_s");
    FAIL();
  } catch (const FitError& e) {
    EXPECT_NE(std::string(e.what()).find("parameter d0 of gyro_x_rad_s does not vary"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace thermocal::models
