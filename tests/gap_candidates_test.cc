// chamber::GapCandidates (chamber/gap_candidates.h; issue 14): the steps a streamed read keeps as
// possible gaps. Checked against the definition of a gap on the whole log (dt > gap_factor x the
// median step, as chamber::ReadLog lists them): every gap is a candidate, or the largest step not
// kept is itself a gap, which is how the streamed read knows to refuse; and the candidates stay
// few where the smallest-step-so-far rule kept nearly every step (a resent sample, a slower
// stretch after a fast start).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <random>
#include <vector>

#include "chamber/gap_candidates.h"

namespace thermocal::chamber {
namespace {

constexpr double kFactor = 5.0;

// The whole log's median step (ReadLog's: the mean of the two middle ones for an even count).
double Median(std::vector<double> dt) {
  const auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  double m = *mid;
  if (dt.size() % 2 == 0) m = 0.5 * (m + *std::max_element(dt.begin(), mid));
  return m;
}

struct Outcome {
  std::size_t candidates = 0, gaps = 0, gaps_missed = 0;
  bool refused = false;  // the largest step not kept is a gap: a streamed read says it cannot list
};

Outcome Candidates(const std::vector<double>& dt) {
  GapCandidates c(kFactor);
  std::vector<bool> kept;
  double largest_not_kept = 0.0;
  for (double d : dt) {
    kept.push_back(c.Add(d));
    if (!kept.back()) largest_not_kept = std::max(largest_not_kept, d);
  }
  EXPECT_EQ(c.max_rejected(), largest_not_kept);
  if (c.max_rejected() > 0) {
    EXPECT_EQ(dt.at(c.max_rejected_step() - 1), c.max_rejected());
  }
  const double limit = kFactor * Median(dt);
  Outcome o;
  for (std::size_t i = 0; i < dt.size(); ++i) {
    o.candidates += kept[i];
    if (dt[i] > limit) {
      ++o.gaps;
      o.gaps_missed += !kept[i];
    }
  }
  o.refused = c.max_rejected() > limit;
  // The guarantee: a gap not kept makes the read refuse.
  if (o.gaps_missed > 0) {
    EXPECT_TRUE(o.refused);
  }
  return o;
}

TEST(GapCandidates, AResentSampleIsOneOddStepNotTheNewBase) {
  // 100 Hz with jitter, one step of 100 us (a resent sample) at step 30, three gaps.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-2e-4, 2e-4);
  std::vector<double> dt(200'000);
  for (double& d : dt) d = 0.01 + jitter(rng);
  dt[30] = 1e-4;
  for (std::size_t at : {5'000u, 90'000u, 150'000u}) dt[at] = 0.3;
  const Outcome o = Candidates(dt);
  EXPECT_FALSE(o.refused);
  EXPECT_EQ(o.gaps, 3u);
  EXPECT_EQ(o.gaps_missed, 0u);
  // The glitch falls in the window of steps 16-47, whose median does not see it: the gaps are
  // the only candidates. The smallest-so-far rule kept all 199 969 steps after the glitch.
  EXPECT_EQ(o.candidates, 3u);
}

TEST(GapCandidates, ASlowerStretchIsNotKeptStepByStep) {
  // 100 Hz, then 30 s at 40 Hz (not gaps: 0.025 s < 5 x 0.01 s), then 100 Hz again, with a gap
  // in each part: the 40 Hz steps are above 5 x the first part's smallest step, so the old rule
  // kept every one of them.
  std::vector<double> dt;
  for (int i = 0; i < 50'000; ++i) dt.push_back(i == 20'000 ? 1.0 : 0.01);
  for (int i = 0; i < 12'000; ++i) dt.push_back(i == 8'000 ? 1.0 : 0.025);
  for (int i = 0; i < 50'000; ++i) dt.push_back(i == 30'000 ? 1.0 : 0.01);
  const Outcome o = Candidates(dt);
  EXPECT_FALSE(o.refused);
  EXPECT_EQ(o.gaps, 3u);
  EXPECT_EQ(o.gaps_missed, 0u);
  // The 40 Hz steps before the base moved to their median (at most a window's), the gaps.
  EXPECT_LE(o.candidates, GapCandidates::kWindowSteps + 3);
  EXPECT_GE(o.candidates, 3u);
}

TEST(GapCandidates, AStretchWhoseStepsAreGapsIsRefusedNotMislisted) {
  // 100 Hz, then 10 000 steps at 10 Hz: every one of those is a gap of the whole log (0.1 s >
  // 5 x 0.01 s). Past the first window of them the base is 0.05 s and they are not kept: the read
  // must refuse, not list a part of them.
  std::vector<double> dt(60'000, 0.01);
  dt.insert(dt.begin() + 30'000, 10'000, 0.1);
  const Outcome o = Candidates(dt);
  EXPECT_EQ(o.gaps, 10'000u);
  EXPECT_GT(o.gaps_missed, 0u);
  EXPECT_TRUE(o.refused);
}

TEST(GapCandidates, RandomLogsKeepEveryGapOrRefuse) {
  // Rates changing by up to 4x between stretches, jitter, glitches (1 step in 1000) and gaps of
  // every size near the limit: whatever the mix, no gap is missed without a refusal (checked in
  // Candidates), and the candidates are about the gaps, not the steps.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::size_t refused = 0, listed = 0, steps = 0, candidates = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> dt;
    const int stretches = 1 + static_cast<int>(u(rng) * 6);
    for (int s = 0; s < stretches; ++s) {
      const double period = 0.01 * (0.5 + 1.5 * u(rng));
      const int n = 100 + static_cast<int>(u(rng) * 12'000);
      for (int i = 0; i < n; ++i) {
        double d = period * (1.0 + 0.05 * (u(rng) - 0.5));
        const double r = u(rng);
        if (r < 1e-3)
          d = period * 1e-3;  // a resent sample
        else if (r < 2e-3)
          d = period * (2 + 8 * u(rng));  // a gap, or nearly one
        dt.push_back(d);
      }
    }
    const Outcome o = Candidates(dt);
    (o.refused ? refused : listed) += 1;
    steps += dt.size();
    candidates += o.candidates;
  }
  EXPECT_GT(listed, 150u);  // most such logs are listed exactly
  EXPECT_LT(candidates, steps / 50);
  std::printf("%zu of 200 listed, %zu refused; %zu candidates of %zu steps\n", listed, refused,
              candidates, steps);
}

}  // namespace
}  // namespace thermocal::chamber
