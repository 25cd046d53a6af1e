// MotionReductionStream (motion_reduction_stream.h) against RejectMotion + ReduceRows on whole
// columns: the same flags, robust sigmas and observations, bit for bit, however the rows are cut
// into chunks.
#include "thermal_models/motion_reduction_stream.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include "thermal_models/robust_stats.h"

namespace thermocal::models {
namespace {

// A log: 100 Hz with one 40 s gap, a temperature ramp and soak, three noisy channels with
// knocks (a few seconds of large excursions), and quantised readings on one.
struct Rows {
  std::vector<double> t, temp, dtdt;
  std::vector<std::vector<double>> ch;
};

Rows MakeRows(std::size_t n, double rate_hz, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  Rows r;
  r.ch.resize(3);
  double t = 1.7e9;
  for (std::size_t i = 0; i < n; ++i) {
    if (i == n / 3) t += 40.0;  // a gap
    r.t.push_back(t);
    const double rel = t - 1.7e9;
    const double temp = rel < 1500 ? 20.0 + 0.01 * rel : 35.0;
    r.temp.push_back(temp + 0.01 * noise(rng));
    r.dtdt.push_back(rel < 1500 ? 0.01 : 0.0);
    const bool knock = std::fmod(rel, 700.0) < 3.0;
    r.ch[0].push_back(0.002 * temp + 1e-4 * noise(rng) + (knock ? 0.05 * noise(rng) : 0.0));
    r.ch[1].push_back(-0.001 * temp + 2e-4 * noise(rng));
    r.ch[2].push_back(9.8 + std::round((0.01 * temp + 3e-3 * noise(rng)) / 1e-3) * 1e-3 +
                      (knock ? 0.5 : 0.0));
    t += 1.0 / rate_hz;
  }
  return r;
}

struct Whole {
  MotionSummary motion;
  std::vector<FitData> data;
  int next_segment = 0, next_block = 0;
  int passes = 0;  ///< the stream's
};

Whole RunWhole(const Rows& r, const std::vector<RowSpan>& spans, const MotionOptions& mo,
               const ReductionOptions& ro, std::size_t fitted) {
  Whole w;
  w.next_segment = 3;
  w.next_block = 7;
  std::vector<std::span<const double>> motion(r.ch.begin(), r.ch.end());
  std::vector<std::span<const double>> fit(r.ch.begin(), r.ch.begin() + fitted);
  std::vector<uint8_t> keep;
  w.motion = RejectMotion(r.t, motion, spans, mo, &keep);
  ReduceRows(r.t, r.temp, r.dtdt, fit, spans, keep, ro, &w.next_segment, &w.next_block, &w.data);
  return w;
}

// The deviations of the first pass kept in memory, read back by the later passes.
class MemoryStore : public DeviationStore {
 public:
  void Append(std::span<const float> d) override { data.insert(data.end(), d.begin(), d.end()); }
  void ReadNext(std::span<float> d) override {
    ASSERT_LE(next + d.size(), data.size());
    std::copy_n(data.begin() + static_cast<std::ptrdiff_t>(next), d.size(), d.begin());
    next += d.size();
    read += d.size();
  }
  void Rewind() override { next = 0; }
  std::vector<float> data;
  std::size_t next = 0, read = 0;
};

Whole RunStream(const Rows& r, const std::vector<RowSpan>& spans, const MotionOptions& mo,
                const ReductionOptions& ro, std::size_t fitted, unsigned seed,
                DeviationStore* store = nullptr) {
  const std::size_t n = r.t.size();
  MotionReductionStream s(n, spans, r.ch.size(), fitted, mo, ro, 3, 7, store);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::size_t> len(1, 5000);
  while (s.pass() < s.passes()) {
    for (std::size_t first = 0; first < n;) {
      const std::size_t k = std::min(n - first, len(rng));
      FitRowsChunk c;
      c.first_row = first;
      c.time_s = std::span(r.t).subspan(first, k);
      for (const auto& x : r.ch) c.motion.push_back(std::span(x).subspan(first, k));
      if (s.ReductionPass()) {
        c.temp_c = std::span(r.temp).subspan(first, k);
        c.dtdt_c_per_s = std::span(r.dtdt).subspan(first, k);
        for (std::size_t j = 0; j < fitted; ++j) c.channels.push_back(c.motion[j]);
      }
      s.Add(c);
      first += k;
    }
    s.EndPass();
  }
  Whole w;
  s.Finish(&w.next_segment, &w.next_block, &w.data);
  w.motion = s.motion();
  w.passes = s.passes();
  return w;
}

// Bit for bit (NaN equal to NaN).
void ExpectSameDoubles(const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::isnan(a[i]) && std::isnan(b[i]))) {
      ASSERT_EQ(a[i], b[i]) << i;
    }
}

void ExpectSame(const Whole& a, const Whole& b) {
  EXPECT_EQ(a.motion.rows_checked, b.motion.rows_checked);
  EXPECT_EQ(a.motion.rows_rejected, b.motion.rows_rejected);
  EXPECT_EQ(a.motion.flagged_per_channel, b.motion.flagged_per_channel);
  ExpectSameDoubles(a.motion.robust_sigma, b.motion.robust_sigma);
  EXPECT_EQ(a.next_segment, b.next_segment);
  EXPECT_EQ(a.next_block, b.next_block);
  ASSERT_EQ(a.data.size(), b.data.size());
  for (std::size_t c = 0; c < a.data.size(); ++c) {
    const FitData &x = a.data[c], &y = b.data[c];
    ExpectSameDoubles(x.time_s, y.time_s);
    ExpectSameDoubles(x.temp_c, y.temp_c);
    ExpectSameDoubles(x.dtdt_c_per_s, y.dtdt_c_per_s);
    ExpectSameDoubles(x.value, y.value);
    ExpectSameDoubles(x.count, y.count);
    ExpectSameDoubles(x.within_var, y.within_var);
    EXPECT_EQ(x.segment, y.segment);
    EXPECT_EQ(x.block, y.block);
    EXPECT_TRUE(x.branch == y.branch);
    ExpectSameDoubles({x.temp_min_c, x.temp_max_c, x.start_time_s},
                      {y.temp_min_c, y.temp_max_c, y.start_time_s});
  }
}

// Spans as a segmentation cut to positions gives them: rows outside any span, an empty span, a
// span ending at the gap and one ending at the last row.
std::vector<RowSpan> Spans(std::size_t n) {
  return {{100, n / 3, Branch::kHeating},
          {n / 3, n / 3, Branch::kSoak},
          {n / 3, n / 2, Branch::kHeating},
          {n / 2 + 50, n, Branch::kSoak}};
}

TEST(MotionReductionStream, SameAsWholeColumnsBitForBit) {
  const Rows r = MakeRows(300'000, 100.0, 1);  // 50 min
  const std::vector<RowSpan> spans = Spans(r.t.size());
  const MotionOptions mo;
  const ReductionOptions ro;
  const Whole whole = RunWhole(r, spans, mo, ro, 2);
  EXPECT_GT(whole.motion.rows_rejected, 1000u);  // the knocks are found
  EXPECT_GT(whole.data[0].size(), 90u);
  for (unsigned seed : {1u, 2u}) {
    const Whole s = RunStream(r, spans, mo, ro, 2, seed);
    ExpectSame(whole, s);
    EXPECT_EQ(s.passes, 2);  // no deviation within 2^-13 of a threshold
  }
  // With the deviations stored by the first pass: the same, and read back once.
  MemoryStore store;
  ExpectSame(whole, RunStream(r, spans, mo, ro, 2, 3, &store));
  EXPECT_EQ(store.data.size(), 3 * whole.motion.rows_checked);  // 3 motion channels
  EXPECT_EQ(store.read, store.data.size());
}

// One channel of 100 Hz rows whose values are unit * {0, 1, -1, 2, -2, 1, -1, 0} in turn (the
// local line is 0, the deviations |x| exactly, their median unit), with spikes of `spike` at
// three rows.
Rows IntegerRows(std::size_t n, double unit, double spike) {
  static constexpr double kPattern[] = {0, 1, -1, 2, -2, 1, -1, 0};
  Rows r;
  r.ch.resize(1);
  for (std::size_t i = 0; i < n; ++i) {
    r.t.push_back(0.01 * static_cast<double>(i));
    r.temp.push_back(20.0 + 1e-4 * static_cast<double>(i));
    r.dtdt.push_back(0.01);
    r.ch[0].push_back(i % 9973 == 5000 ? spike : unit * kPattern[i % 8]);
  }
  return r;
}

TEST(MotionReductionStream, ADecisionLeftOpenByTheMediansBinTakesAThirdPass) {
  const std::size_t n = 60'000;
  const std::vector<RowSpan> spans = {{0, n, Branch::kHeating}};
  const MotionOptions mo;
  const ReductionOptions ro;
  // Median 1: the threshold is the float of 8 robust sigmas; a spike one float above it is
  // flagged, but only the exact median tells (any median in its 22-bit bin could put the
  // threshold above the spike).
  const float threshold = static_cast<float>(mo.threshold_sigma * kMadToSigma * 1.0);
  const double just_above = std::nextafter(threshold, 1e9f);
  const Rows open = IntegerRows(n, 1.0, just_above);
  const Whole whole = RunWhole(open, spans, mo, ro, 1);
  EXPECT_EQ(whole.motion.rows_rejected, 6u);  // 6 spikes in 60 000 rows
  EXPECT_EQ(whole.motion.robust_sigma[0], kMadToSigma);
  const Whole s = RunStream(open, spans, mo, ro, 1, 7);
  ExpectSame(whole, s);
  EXPECT_EQ(s.passes, 3);
  MemoryStore store;  // read back by both later passes
  ExpectSame(whole, RunStream(open, spans, mo, ro, 1, 7, &store));
  EXPECT_EQ(store.read, 2 * store.data.size());
  // A spike well beyond the interval is decided in pass 2.
  const Rows decided = IntegerRows(n, 1.0, 2.0 * threshold);
  const Whole d = RunStream(decided, spans, mo, ro, 1, 8);
  ExpectSame(RunWhole(decided, spans, mo, ro, 1), d);
  EXPECT_EQ(d.passes, 2);
  // A median in the bin of 0: nothing flagged in pass 2; exact when the median is 0 (half the
  // rows 0: no flagging, two passes), a third pass when it is the smallest denormal float.
  Rows zero = IntegerRows(n, 0.0, 1.0);
  const Whole z = RunStream(zero, spans, mo, ro, 1, 9);
  ExpectSame(RunWhole(zero, spans, mo, ro, 1), z);
  EXPECT_EQ(z.motion.rows_rejected, 0u);
  EXPECT_EQ(z.passes, 2);
  const Rows tiny = IntegerRows(n, std::ldexp(1.0, -149), 1.0);
  const Whole t = RunStream(tiny, spans, mo, ro, 1, 10);
  ExpectSame(RunWhole(tiny, spans, mo, ro, 1), t);
  EXPECT_EQ(t.motion.rows_rejected, 6u);
  EXPECT_EQ(t.passes, 3);
}

TEST(MotionReductionStream, SameAtOtherWindowsAndRates) {
  const Rows r = MakeRows(60'000, 10.0, 2);  // 100 min at 10 Hz
  const std::vector<RowSpan> spans = Spans(r.t.size());
  MotionOptions mo;
  mo.window_s = 47.0;
  mo.threshold_sigma = 5.0;
  ReductionOptions ro;
  ro.window_s = 12.5;
  ro.max_window_c = 0.05;
  ro.cv_block_s = 100.0;
  ExpectSame(RunWhole(r, spans, mo, ro, 3), RunStream(r, spans, mo, ro, 3, 3));
  ro.window_s = 0;  // every kept row
  ExpectSame(RunWhole(r, spans, mo, ro, 1), RunStream(r, spans, mo, ro, 1, 4));
}

TEST(MotionReductionStream, OnePassWithoutMotionRejection) {
  const Rows r = MakeRows(50'000, 100.0, 3);
  const std::vector<RowSpan> spans = Spans(r.t.size());
  MotionOptions off;
  off.enabled = false;
  const ReductionOptions ro;
  MotionReductionStream s(r.t.size(), spans, 3, 2, off, ro, 0, 0);
  EXPECT_EQ(s.passes(), 1);
  ExpectSame(RunWhole(r, spans, off, ro, 2), RunStream(r, spans, off, ro, 2, 5));
  // No span: nothing checked, one pass, no observation.
  ExpectSame(RunWhole(r, {}, MotionOptions{}, ro, 2), RunStream(r, {}, MotionOptions{}, ro, 2, 6));
}

TEST(MotionReductionStream, RefusesBadSpansAndRows) {
  const MotionOptions mo;
  const ReductionOptions ro;
  EXPECT_THROW(MotionReductionStream(10, {{0, 11, Branch::kSoak}}, 1, 1, mo, ro, 0, 0),
               std::invalid_argument);
  EXPECT_THROW(
      MotionReductionStream(10, {{0, 5, Branch::kSoak}, {4, 8, Branch::kSoak}}, 1, 1, mo, ro, 0, 0),
      std::invalid_argument);
  MotionReductionStream s(10, {{0, 10, Branch::kSoak}}, 1, 1, mo, ro, 0, 0);
  const std::vector<double> t(4, 1.0);
  FitRowsChunk c;
  c.time_s = t;
  c.motion = {std::span<const double>(t)};
  c.first_row = 2;  // not the next row
  EXPECT_THROW(s.Add(c), std::invalid_argument);
  c.first_row = 0;
  s.Add(c);
  EXPECT_THROW(s.EndPass(), std::invalid_argument);  // 4 of 10 rows
}

}  // namespace
}  // namespace thermocal::models
