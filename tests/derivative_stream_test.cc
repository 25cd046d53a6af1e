// SmoothDerivativeStream (chamber/derivative.h): the smoothing of a signal handed in pieces is
// bit for bit SmoothDerivative's over the whole signal, for any piece sizes, both orders, gaps
// (break rows), irregular and sparse sampling, and a stretch long enough to be cut into pieces
// on threads by SmoothDerivative. WindowStats: ChooseDerivativeWindow's statistics in pieces.
#include "chamber/derivative.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "thermal_models/robust_stats.h"

namespace thermocal::chamber {
namespace {

struct Signal {
  std::vector<double> t, y;
  std::vector<std::size_t> breaks;
};

// A noisy ramp-and-soak profile at `rate_hz` with jittered sampling, gaps of 40 s and 900 s and
// a sparse stretch (one sample per 200 s: windows of one or two samples).
Signal MakeSignal(std::size_t n, double rate_hz, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  Signal s;
  double t = 1.7e9;  // a Unix epoch: long absolute times
  for (std::size_t i = 0; i < n; ++i) {
    double dt = (1.0 + jitter(rng)) / rate_hz;
    if (i == n / 5) dt = 40.0;
    if (i == n / 2) dt = 900.0;
    if (i > 3 * n / 4 && i < 3 * n / 4 + 6) dt = 200.0;
    t += dt;
    if (i == n / 5 || i == n / 2 || i == 3 * n / 4 + 1) s.breaks.push_back(i);
    s.t.push_back(t);
    const double x = (t - 1.7e9) / 3600.0;
    s.y.push_back(20.0 + 15.0 * std::sin(x) + std::floor(4.0 * x) + noise(rng));
  }
  return s;
}

void ExpectSameBits(const std::vector<double>& a, const std::vector<double>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    ASSERT_EQ(std::memcmp(&a[i], &b[i], sizeof(double)), 0)
        << what << " row " << i << ": " << a[i] << " vs " << b[i];
}

// Streams `s` in pieces of `piece` rows (taking what is ready after each) and compares.
void ExpectStreamedEqualsWhole(const Signal& s, const DerivativeOptions& o, std::size_t piece) {
  const SmoothedSignal whole = SmoothDerivative(s.t, s.y, o);
  SmoothDerivativeStream stream(s.t.size(), o);
  SmoothedSignal got, part;
  std::size_t most_held = 0;
  for (std::size_t i = 0; i < s.t.size(); i += piece) {
    const std::size_t k = std::min(piece, s.t.size() - i);
    stream.Add(std::span(s.t).subspan(i, k), std::span(s.y).subspan(i, k));
    most_held = std::max(most_held, i + k - got.value.size() - stream.available());
    stream.Take(stream.available(), &part);
    got.value.insert(got.value.end(), part.value.begin(), part.value.end());
    got.derivative.insert(got.derivative.end(), part.derivative.begin(), part.derivative.end());
  }
  ExpectSameBits(got.value, whole.value, "value");
  ExpectSameBits(got.derivative, whole.derivative, "derivative");
  // Rows waiting for their window: at most about two windows of rows and a piece.
  const double rate = static_cast<double>(s.t.size()) / (s.t.back() - s.t.front());
  EXPECT_LT(static_cast<double>(most_held), 3.0 * o.window_s * rate * 2 + piece + 10)
      << "piece " << piece;
}

TEST(SmoothDerivativeStream, SameBitsAsTheWholeSignalForAnyPieces) {
  const Signal s = MakeSignal(60'000, 10.0, 7);
  for (int order : {1, 2}) {
    DerivativeOptions o;
    o.window_s = order == 1 ? 120.0 : 300.0;
    o.poly_order = order;
    o.break_rows = s.breaks;
    for (std::size_t piece :
         {std::size_t{1}, std::size_t{7}, std::size_t{1000}, std::size_t{65536}})
      ExpectStreamedEqualsWhole(s, o, piece);
  }
}

TEST(SmoothDerivativeStream, SameBitsOnAStretchSmoothedOnThreads) {
  // Over 2 x 2^18 rows without a gap: SmoothDerivative cuts the stretch into pieces on threads.
  Signal s = MakeSignal(700'000, 100.0, 11);
  DerivativeOptions o;
  o.window_s = 60.0;
  o.break_rows = {};  // one gap-free record (the jumps stay in, not marked)
  ExpectStreamedEqualsWhole(s, o, 65536);
}

TEST(SmoothDerivativeStream, RejectsWhatSmoothDerivativeRejects) {
  DerivativeOptions o;
  SmoothDerivativeStream s(3, o);
  const std::vector<double> t = {0.0, 1.0}, y = {1.0, NAN};
  EXPECT_THROW(s.Add(t, y), std::invalid_argument);
  SmoothDerivativeStream d(3, o);
  const std::vector<double> t2 = {1.0, 0.5}, y2 = {1.0, 2.0};
  EXPECT_THROW(d.Add(t2, y2), std::invalid_argument);
  SmoothDerivativeStream m(1, o);
  const std::vector<double> y3 = {1.0, 2.0};
  EXPECT_THROW(m.Add(t, y3), std::invalid_argument);  // more rows than announced
  o.window_s = 0.0;
  EXPECT_THROW(SmoothDerivativeStream(3, o), std::invalid_argument);
}

// WindowStats (ChooseDerivativeWindow in pieces): the same statistics to the bit and the same
// choice, for logs short and long enough that the medians come from every 2nd..4th row.
TEST(WindowStats, SameChoiceAsChooseDerivativeWindowForAnyPieces) {
  for (const std::size_t n : {std::size_t{5}, std::size_t{20'000}, std::size_t{1'700'000}}) {
    Signal s = MakeSignal(std::max<std::size_t>(n, 8), 10.0, 3);
    s.t.resize(n);
    s.y.resize(n);
    for (double& y : s.y) y = std::round(y * 256.0) / 256.0;  // a quantised thermometer
    for (const double rate : {0.0, 1.0 / 60, 0.5 / 60}) {
      const WindowChoice whole = ChooseDerivativeWindow(s.t, s.y, rate);
      for (const std::size_t piece : {std::size_t{1}, std::size_t{777}, std::size_t{65'536}}) {
        WindowStats stats;
        for (std::size_t i = 0; i < n; i += piece) {
          const std::size_t k = std::min(piece, n - i);
          stats.Add(std::span(s.t).subspan(i, k), std::span(s.y).subspan(i, k));
        }
        const WindowChoice got = stats.Choose(rate);
        EXPECT_EQ(got.window_s, whole.window_s) << n << " rows, piece " << piece;
        ExpectSameBits({got.quantisation_c, got.noise_c, got.rate_hz},
                       {whole.quantisation_c, whole.noise_c, whole.rate_hz}, "statistics");
        EXPECT_EQ(got.reason, whole.reason);
      }
    }
  }
  WindowStats stats;
  const std::vector<double> t(5, 0.0), y(4, 0.0);
  EXPECT_THROW(stats.Add(t, y), std::invalid_argument);  // different lengths
}

// The medians of a long log come from evenly spread rows, between kWindowStatsCap / 2 and
// kWindowStatsCap of them: a sample step that changes half way (10 Hz, then 20 Hz for 1.2 times
// as many rows) has its median, 0.05 s, from the second half; the second differences of a
// temperature that is a parabola in the row (constant second difference 2e-9, to the rounding
// of values up to ~5000: a few 1e-12) are all that constant, so their median is too.
TEST(WindowStats, LongLogsMedianComesFromEvenlySpreadRows) {
  const std::size_t n1 = 1'000'000, n = n1 + 1'200'000;
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = i < n1 ? 0.1 * static_cast<double>(i)
                  : 0.1 * static_cast<double>(n1) + 0.05 * static_cast<double>(i - n1);
    const double r = static_cast<double>(i);
    y[i] = 20.0 + 1e-9 * r * r;
  }
  WindowStats stats;
  stats.Add(t, y);
  const WindowChoice c = stats.Choose(1.0 / 60);
  EXPECT_NEAR(c.rate_hz, 20.0, 1e-6);
  const double noise = models::kMadToSigma * 2e-9 / std::sqrt(6.0);
  EXPECT_NEAR(c.noise_c, noise, 0.01 * noise);
}

}  // namespace
}  // namespace thermocal::chamber
