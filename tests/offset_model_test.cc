// OffsetModel: the one templated model of a channel's thermal offset. Layout, evaluation against
// the explicit formula, analytic and Jet Jacobians against central differences, monomial
// conversion for exports, the 95 % band, clamping, and the Ceres cost functors through
// ceres::GradientChecker.
#include "thermal_models/offset_model.h"

#include <ceres/ceres.h>
#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "jacobian_check.h"
#include "thermal_models/internal/offset_costs.h"

namespace thermocal::models {
namespace {

using thermocal::testing::JacobianMatchesCentralDifferences;
using thermocal::testing::JacobianTolerance;

const TemperatureScale kScale{-40.0, 85.0};
constexpr double kTol = 1e-12;  // rounding level for O(1) values

OffsetModel RandomModel(const OffsetTerms& terms, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  OffsetModel m(terms, kScale, 1000.0);
  std::vector<double> p(m.layout().size());
  for (auto& v : p) v = u(rng);
  for (int i = 0; i < terms.rbf_count; ++i) {
    p[m.layout().RbfCentre(i)] = 20.0 + 15.0 * u(rng);
    p[m.layout().RbfWidth(i)] = 6.0 + 2.0 * u(rng);
  }
  m.set_parameters(p);
  return m;
}

const OffsetTerms kFull{4, 2, 2, true};

TEST(OffsetModel, LayoutIsFlatAndNamed) {
  const ParameterLayout l(kFull);
  EXPECT_EQ(l.size(), 5 + 3 + 6 + 1);
  EXPECT_EQ(l.Poly(0), 0);
  EXPECT_EQ(l.Dtdt(0), 5);
  EXPECT_EQ(l.RbfWeight(0), 8);
  EXPECT_EQ(l.RbfCentre(1), 12);
  EXPECT_EQ(l.Drift(), 14);
  EXPECT_EQ(l.Name(6), "d1");
  EXPECT_EQ(l.Name(13), "rbf1.width_c");
  EXPECT_EQ(l.Name(14), "drift");
  EXPECT_TRUE(l.IsLinear(l.RbfWeight(1)));
  EXPECT_FALSE(l.IsLinear(l.RbfCentre(1)));
  EXPECT_FALSE(l.IsLinear(l.RbfWidth(0)));
  EXPECT_TRUE(l.IsLinear(l.Drift()));
  EXPECT_EQ(kFull.Label(), "poly4+dtdt2+rbf2+drift");
  EXPECT_EQ((OffsetTerms{3, -1, 0, false}.Label()), "poly3");
}

TEST(OffsetModel, InvalidTermsAreRejectedWithTheField) {
  std::string why;
  EXPECT_FALSE((OffsetTerms{3, 3, 0, false}.IsValid(&why)));
  EXPECT_NE(why.find("dtdt_order = 3"), std::string::npos) << why;
  EXPECT_FALSE((OffsetTerms{-1, -1, 0, false}.IsValid(&why)));
  EXPECT_NE(why.find("poly_order = -1"), std::string::npos) << why;
  EXPECT_THROW(OffsetModel(OffsetTerms{3, -1, 0, false}, TemperatureScale{10, 10}),
               std::invalid_argument);
}

TEST(OffsetModel, ZeroParametersGiveZeroOffset) {
  OffsetModel m(kFull, kScale, 0.0);
  std::vector<double> p(m.layout().size(), 0.0);
  for (int i = 0; i < 2; ++i) p[m.layout().RbfWidth(i)] = 5.0;
  m.set_parameters(p);
  for (double t = -40; t <= 85; t += 5) EXPECT_EQ(m.Offset(t, 0.01, 500.0), 0.0);
}

TEST(OffsetModel, MatchesTheExplicitFormula) {
  const OffsetModel m = RandomModel(kFull, 3);
  const ParameterLayout& l = m.layout();
  for (double temp = -40; temp <= 85; temp += 7.5) {
    const double tdot = 0.02, time = 4321.0;
    const double x = (temp - 22.5) / 62.5;
    const double cheb[5] = {1, x, 2 * x * x - 1, 4 * x * x * x - 3 * x,
                            8 * x * x * x * x - 8 * x * x + 1};
    double expect = 0;
    for (int k = 0; k < 5; ++k) expect += m.parameter(l.Poly(k)) * cheb[k];
    for (int j = 0; j < 3; ++j) expect += tdot * m.parameter(l.Dtdt(j)) * cheb[j];
    for (int i = 0; i < 2; ++i) {
      const double u = (temp - m.parameter(l.RbfCentre(i))) / m.parameter(l.RbfWidth(i));
      expect += m.parameter(l.RbfWeight(i)) * std::exp(-0.5 * u * u);
    }
    expect += m.parameter(l.Drift()) * (time - 1000.0);
    EXPECT_NEAR(m.Offset(temp, tdot, time), expect, kTol) << temp;
    // Steady state: no rate term, no drift.
    double ss = expect - m.parameter(l.Drift()) * (time - 1000.0);
    for (int j = 0; j < 3; ++j) ss -= tdot * m.parameter(l.Dtdt(j)) * cheb[j];
    EXPECT_NEAR(m.SteadyState(temp), ss, kTol) << temp;
  }
}

// Central differences with step h = 1e-6: truncation O(h^2 f''') ~ 1e-12 and rounding
// O(eps/h) ~ 1e-10 for these O(1) functions, so 1e-7 of max(1, |derivative|) has a wide margin
// while a wrong term is off by O(1).
TEST(OffsetModel, AnalyticJacobianMatchesCentralDifferences) {
  const OffsetModel m = RandomModel(kFull, 5);
  const int n = m.layout().size();
  for (double temp : {-35.0, 0.0, 21.0, 33.3, 80.0}) {
    Eigen::MatrixXd g(1, n);
    m.Offset(temp, -0.015, 2000.0, g.data());
    const auto f = [&](const Eigen::VectorXd& p) {
      return Eigen::VectorXd::Constant(1, m.Evaluate(p.data(), temp, -0.015, 2000.0));
    };
    const Eigen::VectorXd p0 = Eigen::Map<const Eigen::VectorXd>(m.parameters().data(), n);
    EXPECT_TRUE(JacobianMatchesCentralDifferences(g, f, p0, {JacobianTolerance{1e-6, 1e-7}},
                                                  [&](int k) { return m.layout().Name(k); }))
        << "at " << temp << " degC";
  }
}

TEST(OffsetModel, JetEvaluationGivesTheSameValueAndDerivatives) {
  const OffsetModel m = RandomModel(kFull, 7);
  const int n = m.layout().size();
  using Jet = ceres::Jet<double, 16>;
  ASSERT_LE(n, 16);
  std::vector<Jet> p(n);
  for (int k = 0; k < n; ++k) p[k] = Jet(m.parameter(k), k);
  const Jet v = m.Evaluate(p.data(), Jet(12.0), Jet(0.01), Jet(1500.0));
  std::vector<double> g(n);
  EXPECT_NEAR(v.a, m.Offset(12.0, 0.01, 1500.0, g.data()), kTol);
  for (int k = 0; k < n; ++k) EXPECT_NEAR(v.v[k], g[k], kTol) << m.layout().Name(k);
}

TEST(OffsetModel, PolynomialMonomialsAreExact) {
  const OffsetModel m = RandomModel(OffsetTerms{3, -1, 0, false}, 11);
  const double ref = 22.5;
  const std::vector<double> mono = m.PolynomialMonomials(ref);
  ASSERT_EQ(mono.size(), 4u);
  for (double t = -40; t <= 85; t += 5) {
    const double d = t - ref;
    EXPECT_NEAR(mono[0] + d * (mono[1] + d * (mono[2] + d * mono[3])), m.SteadyState(t), 1e-12);
  }
}

TEST(OffsetModel, SteadyStateMonomialFitIsExactForACubicAndReportsItsErrorOtherwise) {
  const OffsetModel cubic = RandomModel(OffsetTerms{3, 1, 0, true}, 13);
  double err = -1;
  const std::vector<double> mono = cubic.SteadyStateMonomialFit(3, 35.0, &err);
  EXPECT_LT(err, 1e-12);
  const std::vector<double> exact = cubic.PolynomialMonomials(35.0);
  for (int j = 0; j < 4; ++j)
    EXPECT_NEAR(mono[j], exact[j], 1e-12 * std::pow(10.0, j == 0 ? 0 : 0));

  const OffsetModel bumpy = RandomModel(OffsetTerms{3, -1, 1, false}, 17);
  const std::vector<double> approx = bumpy.SteadyStateMonomialFit(3, 35.0, &err);
  // The reported worst error is the true worst error on a fine grid (recomputed independently).
  double worst = 0;
  for (double t = -40; t <= 85; t += 0.01) {
    const double d = t - 35.0;
    const double p = approx[0] + d * (approx[1] + d * (approx[2] + d * approx[3]));
    worst = std::max(worst, std::abs(p - bumpy.SteadyState(t)));
  }
  EXPECT_GT(err, 1e-3);  // a Gaussian of width ~6 degC is not a cubic
  EXPECT_NEAR(err, worst, 1e-3 * worst);
}

TEST(OffsetModel, BandFollowsTheCovariance) {
  OffsetModel m = RandomModel(OffsetTerms{2, 0, 0, false}, 19);
  EXPECT_TRUE(std::isnan(m.SteadyStateBand95(10.0).half_width));
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(4, 4);
  c(0, 0) = 4e-6;  // a0: sigma 2e-3, everywhere
  c(1, 1) = 1e-6;  // a1: sigma 1e-3 * x
  c(3, 3) = 1.0;   // d0 does not enter the steady state
  m.set_covariance(c);
  for (double t : {-40.0, 22.5, 85.0}) {
    const double x = (t - 22.5) / 62.5;
    const double sd = std::sqrt(4e-6 + 1e-6 * x * x);
    const auto b = m.SteadyStateBand95(t);
    EXPECT_NEAR(b.half_width, 1.959963984540054 * sd, 1e-15);
    EXPECT_NEAR(b.upper - b.lower, 2 * b.half_width, 1e-15);
    EXPECT_NEAR(b.offset, m.SteadyState(t), 0.0);
  }
  EXPECT_THROW(m.set_covariance(Eigen::MatrixXd::Zero(3, 3)), std::invalid_argument);
}

TEST(OffsetModel, ClampsToTheCalibratedRange) {
  const OffsetModel m = RandomModel(OffsetTerms{3, -1, 0, false}, 23);
  bool clamped = false;
  EXPECT_EQ(m.ClampTemperature(90.0, &clamped), 85.0);
  EXPECT_TRUE(clamped);
  EXPECT_EQ(m.ClampTemperature(-50.0, &clamped), -40.0);
  EXPECT_TRUE(clamped);
  EXPECT_EQ(m.ClampTemperature(20.0, &clamped), 20.0);
  EXPECT_FALSE(clamped);
}

// ceres::GradientChecker: the autodiff Jacobians of both cost functors against numeric
// differentiation (Ridders' extrapolation for accuracy), relative precision 1e-8.
TEST(OffsetCosts, GradientCheckerAcceptsEveryCost) {
  ceres::NumericDiffOptions nd;
  nd.ridders_relative_initial_step_size = 1e-3;
  // Temperatures within two widths of both RBF centres and a time near t0, so that no Jacobian
  // entry is at the numeric-differentiation noise floor (eps |r| / h) of the other terms.
  OffsetModel m = RandomModel(kFull, 29);
  std::vector<double> p = m.parameters();
  p[m.layout().RbfCentre(0)] = 20.0;
  p[m.layout().RbfWidth(0)] = 6.0;
  p[m.layout().RbfCentre(1)] = 28.0;
  p[m.layout().RbfWidth(1)] = 7.0;
  m.set_parameters(p);
  const double* blocks[] = {p.data()};
  for (double temp : {15.0, 22.0, 26.0, 31.0}) {
    std::unique_ptr<ceres::CostFunction> cost(
        OffsetResidual::Create(&m, temp, 0.02, 1010.0, 0.4, 1.7));
    ceres::GradientChecker checker(
        cost.get(), static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(blocks, 1e-8, &results)) << results.error_log;
  }
  std::unique_ptr<ceres::CostFunction> prior(RbfWeightPrior::Create(m.layout(), 0.3));
  ceres::GradientChecker checker(
      prior.get(), static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(blocks, 1e-8, &results)) << results.error_log;
  // The residual is sqrt(w) (y - offset).
  double r = 0;
  std::unique_ptr<ceres::CostFunction> cost(
      OffsetResidual::Create(&m, 5.0, 0.01, 100.0, 0.25, 2.0));
  ASSERT_TRUE(cost->Evaluate(blocks, &r, nullptr));
  EXPECT_NEAR(r, 2.0 * (0.25 - m.Offset(5.0, 0.01, 100.0)), kTol);
}

// The fit's cost (OffsetResiduals: one block of many observations, analytic Jacobian) against
// the autodiff reference OffsetResidual observation by observation: residuals and Jacobians to
// rounding (kTol; the Jacobian relative to its largest entry: analytic and automatic derivatives
// round differently, and the compiler may fuse the dual numbers' multiply-adds otherwise); then its
// Jacobian against numeric differentiation (GradientChecker, Ridders, relative precision 1e-8).
// Different parameters than the model's own, since the fit evaluates at trial points.
TEST(OffsetCosts, BlockOfObservationsMatchesAutodiffResidual) {
  const OffsetModel m = RandomModel(kFull, 31);
  FitData d;
  std::vector<double> sqrt_w;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 40; ++i) {
    const double temp = 10.0 + 25.0 * u(rng), dtdt = 0.05 * (u(rng) - 0.5);
    d.Push(900.0 + 10.0 * i, temp, dtdt, u(rng) - 0.5, 10, 0.0, 0, i / 10, Branch::kHeating);
    sqrt_w.push_back(0.5 + u(rng));
  }
  std::vector<double> p = RandomModel(kFull, 37).parameters();
  const int np = m.layout().size();
  const double* blocks[] = {p.data()};
  OffsetResiduals all(&m, &d, sqrt_w.data(), 0, d.size());
  ASSERT_EQ(all.num_residuals(), 40);
  std::vector<double> r(d.size()), jac(d.size() * static_cast<std::size_t>(np));
  double* jacs[] = {jac.data()};
  ASSERT_TRUE(all.Evaluate(blocks, r.data(), jacs));
  for (std::size_t i = 0; i < d.size(); ++i) {
    std::unique_ptr<ceres::CostFunction> ref(OffsetResidual::Create(
        &m, d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i], d.value[i], sqrt_w[i]));
    double ri = 0;
    std::vector<double> ji(static_cast<std::size_t>(np));
    double* jis[] = {ji.data()};
    ASSERT_TRUE(ref->Evaluate(blocks, &ri, jis));
    EXPECT_NEAR(r[i], ri, kTol) << i;
    double big = 0;
    for (double v : ji) big = std::max(big, std::abs(v));
    for (int k = 0; k < np; ++k)
      EXPECT_NEAR(jac[i * static_cast<std::size_t>(np) + static_cast<std::size_t>(k)], ji[k],
                  kTol * big)
          << "observation " << i << " parameter " << m.layout().Name(k);
  }
  // ValueAndGradient is Evaluate and Gradient in one (the same operations; to rounding, since
  // the compiler may fuse multiply-adds differently in each).
  std::vector<double> g1(static_cast<std::size_t>(np)), g2(g1.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double v =
        m.ValueAndGradient(p.data(), d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i], g1.data());
    EXPECT_NEAR(v, m.Evaluate(p.data(), d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i]), kTol);
    m.Gradient(p.data(), d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i], g2.data());
    for (int k = 0; k < np; ++k)
      EXPECT_NEAR(g1[static_cast<std::size_t>(k)], g2[static_cast<std::size_t>(k)], kTol);
  }
  // One observation's block (the robust-loss case) is that observation's row.
  OffsetResiduals one(&m, &d, sqrt_w.data(), 7, 8);
  double r7 = 0;
  ASSERT_TRUE(one.Evaluate(blocks, &r7, nullptr));
  EXPECT_EQ(r7, r[7]);
  ceres::NumericDiffOptions nd;
  nd.ridders_relative_initial_step_size = 1e-3;
  ceres::GradientChecker checker(
      &one, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(blocks, 1e-8, &results)) << results.error_log;
}

// OffsetResiduals keeps its last Jacobian evaluations: evaluating again at the same parameters
// (after others, more than the cache holds, and at a point one ulp away) gives exactly what a
// fresh cost function computes there, residuals and Jacobian bit for bit (the cache must not
// change a single iteration of the fit).
TEST(OffsetCosts, CachedJacobianIsTheComputedOne) {
  const OffsetModel m = RandomModel(kFull, 41);
  FitData d;
  std::vector<double> sqrt_w;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 30; ++i) {
    d.Push(100.0 + 10.0 * i, 5.0 + 30.0 * u(rng), 0.04 * (u(rng) - 0.5), u(rng) - 0.5, 10, 0.0, 0,
           i / 10, Branch::kCooling);
    sqrt_w.push_back(0.5 + u(rng));
  }
  const std::size_t np = static_cast<std::size_t>(m.layout().size()), n = d.size();
  std::vector<std::vector<double>> points;
  for (int k = 0; k < 7; ++k) points.push_back(RandomModel(kFull, 50 + k).parameters());
  points.push_back(points[0]);
  const std::size_t width = static_cast<std::size_t>(m.layout().RbfWidth(0));
  points.back()[width] = std::nextafter(points[0][width], 1e300);  // one ulp from points[0]
  auto evaluate = [&](const OffsetResiduals& cost, const std::vector<double>& p,
                      std::vector<double>* r, std::vector<double>* j) {
    const double* blocks[] = {p.data()};
    r->assign(n, 0.0);
    j->assign(n * np, 0.0);
    double* jacs[] = {j->data()};
    ASSERT_TRUE(cost.Evaluate(blocks, r->data(), jacs));
  };
  OffsetResiduals cached(&m, &d, sqrt_w.data(), 0, n);
  // Order: 0 1 0 (a hit), 2..6 (0 leaves the cache), 0 (computed again), 7 (one ulp away), 7.
  const std::vector<std::size_t> order = {0, 1, 0, 2, 3, 4, 5, 6, 0, 7, 7, 1};
  for (std::size_t k : order) {
    std::vector<double> r, j, r_ref, j_ref;
    evaluate(cached, points[k], &r, &j);
    const OffsetResiduals fresh(&m, &d, sqrt_w.data(), 0, n);
    evaluate(fresh, points[k], &r_ref, &j_ref);
    EXPECT_EQ(r, r_ref) << "point " << k;
    EXPECT_EQ(j, j_ref) << "point " << k;
  }
  // The two points one ulp apart have different Jacobians (so a hit on the wrong one would show).
  std::vector<double> r0, j0, r7, j7;
  const OffsetResiduals fresh(&m, &d, sqrt_w.data(), 0, n);
  evaluate(fresh, points[0], &r0, &j0);
  evaluate(fresh, points[7], &r7, &j7);
  EXPECT_NE(j0, j7);
}

}  // namespace
}  // namespace thermocal::models
