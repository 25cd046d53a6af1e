// The structure lag (thermal_models/structure_lag.h): the exact first-order response against
// the analytic ramp solution on irregular sampling, and the variable-projection search on
// synthetic runs whose offset follows a structure lagging the thermometer by a known tau (the
// lag found and kept, the curve recovered where the model without it is biased), and on runs
// without a lag (left out).
#include "thermal_models/structure_lag.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "fit_test_util.h"

namespace thermocal::models {
namespace {

using testing::Generate;
using testing::ProfileA;
using testing::Reduce;

constexpr double kSigma = 1e-3;

double Cubic(double temp) {
  const double u = (temp - 25.0) / 45.0;
  return 0.01 + 0.004 * u + 0.003 * u * u - 0.002 * u * u * u;
}

TEST(StructureLag, ExactRampResponseOnIrregularSampling) {
  // From equilibrium at T0, a ramp of r degC/s starting at t = 0: the structure follows
  // T0 + r t - r tau (1 - exp(-t / tau)). Irregular sampling must not matter: the drive is linear
  // between the samples and the solution exact on each interval.
  constexpr double kT0 = 20, kRate = 0.05, kTau = 120;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> step(0.1, 7.0);
  std::vector<double> t{0.0};
  while (t.back() < 2000) t.push_back(t.back() + step(rng));
  std::vector<double> temp(t.size()), ts(t.size()), rate(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) temp[i] = kT0 + kRate * t[i];
  StructureLagResponse(t, temp, 0.0, kTau, ts, rate);
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double e = std::exp(-t[i] / kTau);
    const double expect = kT0 + kRate * t[i] - kRate * kTau * (1 - e);
    EXPECT_NEAR(ts[i], expect, 1e-9) << t[i];
    EXPECT_NEAR(rate[i], kRate * (1 - e), 1e-11) << t[i];
  }
  // Starting on the ramp (quasi-steady): exactly T - r tau from the first sample on.
  StructureLagResponse(t, temp, kRate, kTau, ts, rate);
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_NEAR(ts[i], temp[i] - kRate * kTau, 1e-9);
  EXPECT_THROW(StructureLagResponse(t, temp, 0.0, 0.0, ts, rate), std::invalid_argument);
  std::vector<double> back = t;
  std::swap(back[3], back[4]);
  EXPECT_THROW(StructureLagResponse(back, temp, 0.0, kTau, ts, rate), std::invalid_argument);
}

// A synthetic run (ProfileA: -20..70 degC at 1 and 2 degC/min with soaks) whose offset is the
// cubic of a structure lagging the thermometer by tau (0 = no lag), white noise kSigma, 1 Hz.
testing::SyntheticRun LaggedRun(double tau, std::uint64_t seed) {
  testing::SyntheticRun run = Generate(
      25, ProfileA(), 1.0, [](double, double, double) { return 0.0; }, kSigma, seed);
  std::vector<double> ts(run.time_s.size()), rate(run.time_s.size());
  if (tau > 0)
    StructureLagResponse(run.time_s, run.temp_c, 0.0, tau, ts, rate);
  else
    ts = run.temp_c;
  for (std::size_t i = 0; i < ts.size(); ++i) run.value[i] += Cubic(ts[i]);
  return run;
}

double MaxCurveError(const OffsetModel& m) {
  double worst = 0;
  for (double t = -20; t <= 70; t += 0.25)
    worst = std::max(worst, std::abs(m.SteadyState(t) - Cubic(t)));
  return worst;
}

TEST(StructureLag, ALongLagIsFoundKeptAndRemovesTheBias) {
  constexpr double kTau = 300;
  // Two channels of the same unit (independent noise): the lag is searched for both together.
  const FitData a = Reduce(LaggedRun(kTau, 1), 30.0), b = Reduce(LaggedRun(kTau, 2), 30.0);
  OffsetFitOptions o;
  o.max_rbf_count = 0;
  const std::vector<StructureLagFit> lag = FitStructureLag({&a, &b}, {0}, o, {}, 2);
  ASSERT_EQ(lag.size(), 2u);
  for (const auto& l : lag) {
    EXPECT_TRUE(l.kept) << l.reason;
    EXPECT_NEAR(l.tau_s, kTau, 0.1 * kTau) << l.reason;
    EXPECT_GE(l.trials.size(), 10u);
    EXPECT_EQ(l.trials[0].tau_s, 0.0);
  }
  const OffsetFitResult with = FitOffset(WithStructureLag(a, {0}, lag[0].tau_s), o);
  const OffsetFitResult without = FitOffset(a, o);
  // Noise tolerance of the curve (offset_fit_test.cc): 5 sigma sqrt(2 p / N).
  const double tol = 5 * kSigma * std::sqrt(2.0 * with.model.layout().size() / 14100.0);
  EXPECT_LT(MaxCurveError(with.model), tol) << with.summary.BriefReport();
  EXPECT_GT(MaxCurveError(without.model), 3 * MaxCurveError(with.model))
      << without.summary.BriefReport();
}

TEST(StructureLag, NoLagIsLeftOut) {
  const FitData a = Reduce(LaggedRun(0, 3), 30.0), b = Reduce(LaggedRun(0, 4), 30.0);
  OffsetFitOptions o;
  o.max_rbf_count = 0;
  const std::vector<StructureLagFit> lag = FitStructureLag({&a, &b}, {0}, o, {}, 1);
  for (const auto& l : lag) {
    EXPECT_FALSE(l.kept) << l.reason;
    EXPECT_EQ(l.tau_s, 0.0);
    EXPECT_NE(l.reason.find("structure lag left out"), std::string::npos) << l.reason;
  }
  // Fixed terms: nothing to cross-validate, said so.
  OffsetFitOptions fixed;
  fixed.terms.poly_order = 3;
  fixed.terms.dtdt_order = 1;
  fixed.terms.rbf_count = 0;
  fixed.terms.drift = false;
  const auto f = FitStructureLag({&a}, {0}, fixed, {}, 1);
  EXPECT_FALSE(f[0].kept);
  EXPECT_NE(f[0].reason.find("every term is fixed"), std::string::npos) << f[0].reason;
}

TEST(StructureLag, RecordsAreFilteredSeparately) {
  // Two logs appended: the filter restarts at the second record (time restarts there).
  const FitData a = Reduce(LaggedRun(200, 5), 30.0);
  FitData two = a;
  two.Append(a);
  const FitData one = WithStructureLag(a, {0}, 200.0);
  const FitData both = WithStructureLag(two, {0, a.size()}, 200.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(both.temp_c[i], one.temp_c[i]);
    EXPECT_EQ(both.temp_c[a.size() + i], one.temp_c[i]);
    EXPECT_EQ(both.dtdt_c_per_s[a.size() + i], one.dtdt_c_per_s[i]);
  }
  EXPECT_THROW(WithStructureLag(two, {0}, 200.0), std::invalid_argument);  // time goes back
}

// One channel alone, six seeds: tau within 10 % every time (the spread over seeds is ~3 %).
TEST(StructureLag, OneChannelRecoversTauOverSeeds) {
  for (int seed = 11; seed <= 16; ++seed) {
    const FitData a = Reduce(LaggedRun(300, seed), 30.0);
    OffsetFitOptions o;
    o.max_rbf_count = 0;
    const auto l = FitStructureLag({&a}, {0}, o, {}, 2);
    EXPECT_TRUE(l[0].kept) << seed << ": " << l[0].reason;
    EXPECT_NEAR(l[0].tau_s, 300, 30) << seed << ": " << l[0].reason;
  }
}

// The search's score of every trial tau is each channel's own FitOffset's best linear score (with
// the search's options: dT/dt off, no RBF), to the bit: channels sharing their inputs (the same
// windows, as here) are scored together (value-free work once per tau), a robust loss scores
// them one by one; both must give what FitOffset gives.
TEST(StructureLag, TrialScoresAreEachChannelsFitOffset) {
  const FitData a = Reduce(LaggedRun(300, 21), 30.0), b = Reduce(LaggedRun(300, 22), 30.0);
  ASSERT_EQ(a.temp_c, b.temp_c);  // the same windows: scored together
  for (const bool robust : {false, true}) {
    OffsetFitOptions o;  // RBF counts up to 3: left out of the search
    StructureLagOptions so;
    if (robust) {  // one by one (a few trials: each final fit is a Ceres fit)
      o.loss = RobustLoss::kHuber;
      so.grid_points = 3;
      so.refine_iterations = 1;
    }
    const std::vector<StructureLagFit> lag = FitStructureLag({&a, &b}, {0}, o, so, 2);
    OffsetFitOptions search = o;
    search.terms.dtdt_order = 0;
    search.max_rbf_count = 0;
    for (std::size_t c = 0; c < 2; ++c) {
      const FitData& d = c == 0 ? a : b;
      ASSERT_GE(lag[c].trials.size(), 5u);
      for (const StructureLagTrial& t : lag[c].trials) {
        const OffsetFitResult r =
            FitOffset(t.tau_s == 0.0 ? d : WithStructureLag(d, {0}, t.tau_s), search);
        double best = std::numeric_limits<double>::quiet_NaN();
        std::string label;
        for (const SelectionCandidate& k : r.summary.candidates)
          if (std::isfinite(k.cv_rms) && !(k.cv_rms >= best)) {
            best = k.cv_rms;
            label = k.terms.Label();
          }
        EXPECT_EQ(t.cv_rms, best) << "robust " << robust << " channel " << c << " tau " << t.tau_s;
        EXPECT_EQ(t.terms, label) << "robust " << robust << " channel " << c << " tau " << t.tau_s;
      }
    }
  }
}

}  // namespace
}  // namespace thermocal::models
