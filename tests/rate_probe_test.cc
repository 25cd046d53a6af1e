// The dT/dt rate probe (thermal_models/rate_probe.h) against known truth: synthetic runs
// (fit_test_util.h: exact temperature and dT/dt, Gaussian white noise) whose offset follows dT/dt
// with a known constant coefficient; the probe recovers it with a standard error that matches the
// scatter over noise seeds, whatever the chosen model's dT/dt term was.
#include "thermal_models/rate_probe.h"

#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_util.h"

namespace thermocal::models {
namespace {

using testing::Generate;
using testing::ProfileA;
using testing::Reduce;

constexpr double kRate = 0.02;  // U per degC/s: 2 degC/min ramps shift the offset by 6.7e-4 U
constexpr double kNoise = 1e-3;

FitData SimulatedRun(std::uint64_t seed, double rate = kRate) {
  const auto truth = [rate](double t, double tdot, double) {
    return 1e-3 * (t - 25) + 2e-5 * (t - 25) * (t - 25) + rate * tdot;
  };
  return Reduce(Generate(25, ProfileA(), 1.0, truth, kNoise, seed), 30.0);
}

TEST(RateProbe, TermsAreTheChosenOnesWithAConstantDtdtCoefficient) {
  OffsetTerms chosen;
  chosen.poly_order = 4;
  chosen.dtdt_order = 2;
  chosen.rbf_count = 1;
  chosen.drift = true;
  const OffsetTerms t = RateProbeTerms(chosen);
  EXPECT_EQ(t.dtdt_order, 0);
  EXPECT_EQ(t.poly_order, 4);
  EXPECT_EQ(t.rbf_count, 1);
  EXPECT_TRUE(t.drift);
  chosen.dtdt_order = -1;
  EXPECT_EQ(RateProbeTerms(chosen).dtdt_order, 0);
}

// 20 noise seeds: each probe within 4 standard errors of the truth, and the RMS of the
// standardised errors within [0.55, 1.45] (for 20 values it has sd ~ 1/sqrt(40) = 0.16: 2.8 sd).
// The chosen model had no dT/dt term at all: the probe forces it in.
TEST(RateProbe, RecoversAKnownRateWithAnHonestStandardError) {
  OffsetTerms chosen;
  chosen.poly_order = 2;
  OffsetFitOptions o;
  double ss = 0;
  const int seeds = 20;
  for (int s = 1; s <= seeds; ++s) {
    const RateProbe p = ProbeRate(SimulatedRun(static_cast<std::uint64_t>(s)), chosen, o);
    EXPECT_EQ(p.terms.dtdt_order, 0);
    ASSERT_GT(p.standard_error, 0);
    const double z = (p.coefficient - kRate) / p.standard_error;
    EXPECT_LT(std::abs(z), 4.0) << "seed " << s << " " << p.coefficient << " +- "
                                << p.standard_error;
    ss += z * z;
  }
  const double rms = std::sqrt(ss / seeds);
  EXPECT_GT(rms, 0.55);
  EXPECT_LT(rms, 1.45);
}

// A unit with five times the rate is told apart by many of its own standard errors.
TEST(RateProbe, FiveTimesTheRateStandsOut) {
  OffsetTerms chosen;
  chosen.poly_order = 2;
  const RateProbe good = ProbeRate(SimulatedRun(3), chosen, OffsetFitOptions{});
  const RateProbe bad = ProbeRate(SimulatedRun(4, 5 * kRate), chosen, OffsetFitOptions{});
  EXPECT_GT(
      (bad.coefficient - good.coefficient) / std::hypot(good.standard_error, bad.standard_error),
      10.0);
}

// Soaks only: dT/dt never varies, the probe cannot be computed and says so.
TEST(RateProbe, RefusedWhenDtdtNeverVaries) {
  const auto truth = [](double t, double, double) { return 1e-3 * t; };
  const FitData d = Reduce(Generate(25, {testing::Soak(120)}, 1.0, truth, kNoise, 1), 30.0);
  OffsetTerms chosen;
  chosen.poly_order = 0;
  EXPECT_THROW(ProbeRate(d, chosen, OffsetFitOptions{}), FitError);
}

}  // namespace
}  // namespace thermocal::models
