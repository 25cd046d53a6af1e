// The accelerometer triad model (thermal_models/triad_model.h): the parameter layout, identity and
// re-layout, the corrected vector for a known K and b, the analytic Jacobian of the norm residual
// against central differences and against ceres::Jet autodiff of the templated Correct().
#include "thermal_models/triad_model.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <random>

#include "jacobian_check.h"

namespace thermocal::models {
namespace {

TriadLayout MixedLayout() {
  TriadLayout l;
  l.order = {2, 1, 3, 0, 1, 2, 3, 0, 2};
  return l;
}

// A model with non-trivial coefficients of the sizes a real triad has: scale factors near 1 with
// 1e-3 variation, non-orthogonality ~1e-3, offsets ~0.1 m/s^2.
TriadModel RandomModel(const TriadLayout& layout, std::uint64_t seed) {
  TriadModel m = TriadModel::Identity(TemperatureScale{-40.0, 85.0}, layout);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const double size = p < 6 ? 1e-3 : 0.1;
    for (int k = 0; k < layout.Count(p); ++k)
      m.coefficients[static_cast<std::size_t>(layout.Offset(p) + k)] += size * n(rng);
  }
  return m;
}

TEST(TriadModel, LayoutIsTheParametersOneAfterTheOther) {
  const TriadLayout l = MixedLayout();
  EXPECT_EQ(l.Offset(0), 0);
  EXPECT_EQ(l.Offset(1), 3);
  EXPECT_EQ(l.Offset(2), 5);
  EXPECT_EQ(l.Offset(3), 9);
  EXPECT_EQ(l.Size(), 3 + 2 + 4 + 1 + 2 + 3 + 4 + 1 + 3);
  std::string why;
  EXPECT_TRUE(l.IsValid(&why));
  TriadLayout bad = l;
  bad.order[4] = kMaxTriadOrder + 1;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("non_orth_xz"), std::string::npos) << why;
  EXPECT_EQ(ToString(TriadParameter::kOffsetZ), "offset_z");
}

TEST(TriadModel, IdentityLeavesTheVectorAloneAtEveryTemperature) {
  const TriadModel m = TriadModel::Identity(TemperatureScale{-10.0, 50.0}, MixedLayout());
  const Eigen::Vector3d a(1.5, -2.0, 9.3);
  for (double t : {-30.0, -10.0, 12.0, 50.0, 70.0}) {
    EXPECT_TRUE(m.Correct(t, a).isApprox(a, 1e-15));
    EXPECT_TRUE(m.K(t).isIdentity(1e-15));
    EXPECT_NEAR(m.NormResidual(m.coefficients.data(), t, a, 9.8), a.norm() - 9.8, 1e-14);
  }
}

TEST(TriadModel, CorrectsWithUpperTriangularKAfterRemovingTheOffsets) {
  const TriadModel m = RandomModel(MixedLayout(), 3);
  for (double t : {-40.0, 0.0, 85.0}) {
    const Eigen::Matrix3d k = m.K(t);
    EXPECT_EQ(k(1, 0), 0.0);
    EXPECT_EQ(k(2, 0), 0.0);
    EXPECT_EQ(k(2, 1), 0.0);
    const Eigen::Vector3d a(0.3, -4.0, 8.0);
    EXPECT_TRUE(m.Correct(t, a).isApprox(k * (a - m.Offset(t)), 1e-14));
    // Parameter values are the Chebyshev sums at x(T).
    const int o = m.layout.Offset(2);
    const double x = m.scale.ToX(t);
    EXPECT_NEAR(k(2, 2), ChebyshevSum(x, m.layout.Count(2), m.coefficients.data() + o), 1e-15);
  }
  // Outside the range the model holds its end values (T clamped).
  EXPECT_TRUE(m.K(120.0).isApprox(m.K(85.0), 0.0));
  EXPECT_TRUE(m.Offset(-60.0).isApprox(m.Offset(-40.0), 0.0));
}

TEST(TriadModel, WithLayoutKeepsTheCommonCoefficients) {
  const TriadModel m = RandomModel(TriadLayout::Uniform(1), 5);
  const TriadModel grown = m.WithLayout(TriadLayout::Uniform(3));
  for (double t : {-40.0, 10.0, 85.0}) {
    EXPECT_TRUE(grown.K(t).isApprox(m.K(t), 1e-15));
    EXPECT_TRUE(grown.Offset(t).isApprox(m.Offset(t), 1e-15));
  }
  EXPECT_EQ(grown.WithLayout(TriadLayout::Uniform(1)).coefficients, m.coefficients);
}

// The analytic gradient of r = |K(T)(a - b(T))| - g against central differences. r is smooth
// with second derivatives O(|a|) ~ 10 in the coefficients (Chebyshev values <= 1): with h = 1e-6
// the truncation error is ~ h^2 |f'''| ~ 1e-11 and the rounding ~ 1e-16 * 10 / h ~ 1e-9, so
// 1e-8 relative to the column's scale (>= 1) is a strict bound that a wrong term (any error is
// O(1) in a column) cannot meet.
TEST(TriadModel, NormResidualJacobianMatchesCentralDifferences) {
  const TriadLayout layout = MixedLayout();
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const TriadModel m = RandomModel(layout, seed);
    const Eigen::VectorXd c0 =
        Eigen::Map<const Eigen::VectorXd>(m.coefficients.data(), layout.Size());
    const std::vector<double> temps = {-40.0, -12.5, 3.0, 40.0, 85.0};
    const std::vector<Eigen::Vector3d> accels = {
        {0.1, 0.2, 9.8}, {-9.7, 0.3, 0.5}, {5.6, -5.6, 5.6}, {0.0, 9.9, -0.2}, {3.0, 4.0, -8.0}};
    auto f = [&](const Eigen::VectorXd& c) {
      Eigen::VectorXd r(static_cast<Eigen::Index>(temps.size()));
      for (std::size_t i = 0; i < temps.size(); ++i)
        r[static_cast<Eigen::Index>(i)] = m.NormResidual(c.data(), temps[i], accels[i], 9.80665);
      return r;
    };
    Eigen::MatrixXd j(static_cast<Eigen::Index>(temps.size()), layout.Size());
    for (std::size_t i = 0; i < temps.size(); ++i) {
      Eigen::VectorXd g(layout.Size());
      m.NormResidual(c0.data(), temps[i], accels[i], 9.80665, g.data());
      j.row(static_cast<Eigen::Index>(i)) = g.transpose();
    }
    EXPECT_TRUE(testing::JacobianMatchesCentralDifferences(
        j, f, c0, {testing::JacobianTolerance{1e-6, 1e-8}}))
        << "seed " << seed;

    // And against forward-mode autodiff of the templated Correct() (exact to rounding).
    using Jet = ceres::Jet<double, 40>;
    ASSERT_LE(layout.Size(), 40);
    std::vector<Jet> cj(static_cast<std::size_t>(layout.Size()));
    for (int k = 0; k < layout.Size(); ++k) cj[static_cast<std::size_t>(k)] = Jet(c0[k], k);
    for (std::size_t i = 0; i < temps.size(); ++i) {
      Jet out[3];
      m.Correct(cj.data(), temps[i], accels[i].data(), out);
      const Jet r = ceres::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
      for (int k = 0; k < layout.Size(); ++k)
        EXPECT_NEAR(r.v[k], j(static_cast<Eigen::Index>(i), k), 1e-13) << i << " " << k;
    }
  }
}

}  // namespace
}  // namespace thermocal::models
