// Chebyshev basis: recurrence, Clenshaw sum, derivative and the exact monomial conversion.
#include "thermal_models/basis.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace thermocal::models {
namespace {
constexpr double kTol = 1e-12;

TEST(Basis, ChebyshevMatchesCosineDefinition) {
  for (double x = -1.0; x <= 1.0; x += 0.05) {
    double v[8];
    ChebyshevValues(x, 8, v);
    for (int k = 0; k < 8; ++k)
      EXPECT_NEAR(v[k], std::cos(k * std::acos(x)), kTol) << k << " " << x;
  }
}

TEST(Basis, ClenshawSumEqualsExplicitSum) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> c(7);
  for (auto& ci : c) ci = u(rng);
  for (double x = -1.0; x <= 1.0; x += 0.1) {
    double v[7];
    ChebyshevValues(x, 7, v);
    double s = 0;
    for (int k = 0; k < 7; ++k) s += c[k] * v[k];
    EXPECT_NEAR(ChebyshevSum(x, 7, c.data()), s, kTol);
    const double h = 1e-6;
    const double fd =
        (ChebyshevSum(x + h, 7, c.data()) - ChebyshevSum(x - h, 7, c.data())) / (2 * h);
    EXPECT_NEAR(ChebyshevSumDerivative(x, 7, c.data()), fd, 1e-7);
  }
}

TEST(Basis, MonomialConversionIsExact) {
  const TemperatureScale scale{-40.0, 85.0};
  const std::vector<double> c = {0.3, -0.2, 0.05, 0.01, -0.004};
  const double ref = 22.5;
  const auto m = ChebyshevToMonomial(c, scale, ref);
  ASSERT_EQ(m.size(), c.size());
  for (double t = -40.0; t <= 85.0; t += 2.5) {
    double mono = 0, p = 1;
    for (double mj : m) {
      mono += mj * p;
      p *= (t - ref);
    }
    EXPECT_NEAR(mono, ChebyshevSum(scale.ToX(t), 5, c.data()), 1e-12) << t;
  }
}

TEST(Basis, ScaleMapsRangeToUnitInterval) {
  const TemperatureScale s{-40.0, 85.0};
  EXPECT_DOUBLE_EQ(s.ToX(-40.0), -1.0);
  EXPECT_DOUBLE_EQ(s.ToX(85.0), 1.0);
  EXPECT_DOUBLE_EQ(s.FromX(s.ToX(17.0)), 17.0);
}

}  // namespace
}  // namespace thermocal::models
