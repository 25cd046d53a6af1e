// Bias instability (thermal_models/allan.h) on flicker rate noise of known Allan deviation. The
// flicker noise is Kasdin's discrete 1/f process (Kasdin 1995, "Discrete simulation of colored
// noise and stochastic processes and 1/f^alpha power law noise generation", alpha = 1): white
// noise w (variance Q) through the filter h_0 = 1, h_k = h_{k-1} (k - 1 + alpha/2) / k, of L taps,
// by FFT convolution (Eigen's FFT), keeping the outputs that see all L taps, so the process is
// stationary. Its Allan variance is then exactly computable from h, whatever the PSD conventions:
// the difference of two consecutive m-averages is sum_t g_t w_t with g = c * h (c: -1/m on m
// samples, +1/m on the next m), so AVAR(m) = Q/2 sum g_t^2; white noise of sd s adds s^2/m. The
// analyser must find the flat bottom and read B there, its points' bounds must cover the exact
// curve, and B's bounds must cover the exact curve's minimum / 0.66428.
#include <gtest/gtest.h>

#include <unsupported/Eigen/FFT>

#include <cmath>
#include <complex>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "gauss_test_util.h"
#include "thermal_models/allan.h"

namespace {

using thermocal::models::AllanEdfModel;
using thermocal::models::AllanOptions;
using thermocal::models::AllanResult;
using thermocal::models::AnalyseAllan;
using thermocal::models::kBiasInstabilityFactor;

constexpr double kTau0 = 0.01;  // 100 Hz

using thermocal::testing::Normals;

std::vector<double> KasdinFilter(std::size_t taps) {
  std::vector<double> h(taps);
  h[0] = 1.0;
  for (std::size_t k = 1; k < taps; ++k)
    h[k] = h[k - 1] * (static_cast<double>(k) - 1.0 + 0.5) / static_cast<double>(k);
  return h;
}

// n samples of flicker (driving sd sqrt_q, L = n taps) plus white noise of sd s.
std::vector<double> FlickerPlusWhite(std::size_t n, double sqrt_q, double s, std::uint64_t seed) {
  const std::vector<double> h = KasdinFilter(n);
  const std::vector<double> w = Normals(2 * n, seed), white = Normals(n, seed + 1000);
  const std::size_t size = 4 * n;  // linear convolution of 2n and n samples, zero-padded
  std::vector<double> a(size, 0.0), b(size, 0.0);
  for (std::size_t i = 0; i < 2 * n; ++i) a[i] = sqrt_q * w[i];
  for (std::size_t i = 0; i < n; ++i) b[i] = h[i];
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> fa, fb;
  fft.fwd(fa, a);
  fft.fwd(fb, b);
  for (std::size_t i = 0; i < fa.size(); ++i) fa[i] *= fb[i];
  std::vector<double> conv;
  fft.inv(conv, fa);
  std::vector<double> y(n);
  for (std::size_t i = 0; i < n; ++i) y[i] = conv[n - 1 + i] + s * white[i];  // all n taps seen
  return y;
}

// The exact Allan deviation of that process at cluster size m.
double TrueAdev(const std::vector<double>& h, double q, double s, std::size_t m) {
  const std::size_t taps = h.size();
  std::vector<double> prefix(taps);
  double run = 0.0;
  for (std::size_t j = 0; j < taps; ++j) prefix[j] = run += h[j];
  auto H = [&](std::ptrdiff_t t) {
    if (t < 0) return 0.0;
    return prefix[std::min<std::size_t>(static_cast<std::size_t>(t), taps - 1)];
  };
  const auto mm = static_cast<std::ptrdiff_t>(m);
  double sum = 0.0;
  for (std::ptrdiff_t t = 0; t < static_cast<std::ptrdiff_t>(taps) + 2 * mm - 1; ++t) {
    const double g = (2.0 * H(t - mm) - H(t - 2 * mm) - H(t)) / static_cast<double>(m);
    sum += g * g;
  }
  return std::sqrt(0.5 * q * sum + s * s / static_cast<double>(m));
}

// 2^18 samples (43.7 min at 100 Hz). White noise sd 0.02 and flicker driven by sd sqrt(Q) =
// 2e-3. The exact curve (TrueAdev) falls at -1/2 (white) to within 10 % of its flicker floor from
// m = 1024 (10 s) on; the floor is 0.66428 sqrt(Q) = 1.33e-3 (IEEE 952's flat line sigma =
// 0.66428 B with B = sqrt(Q) for this filter), which the exact curve approaches logarithmically
// slowly: 1.5 % above it at the longest tau (checked below to 3 %, a check of TrueAdev itself).
// The exact curve's minimum over the analyser's octave grid is at the longest tau; the estimate's
// minimum is the lowest of the last four or five noisy points (7-15 % relative sd each there), so
// it lies below the exact level by one to two of those sds: [0.75, 1.10] x the truth. Observed
// over the four seeds: 0.87-0.98.
TEST(AllanFlickerTest, BiasInstabilityOfFlickerNoiseIsReadOffTheFlatBottom) {
  const std::size_t n = std::size_t{1} << 18;
  const double sqrt_q = 2e-3, s = 0.02;
  const std::vector<double> h = KasdinFilter(n);
  AllanOptions o;
  o.edf_model = AllanEdfModel::kConservative;  // bounds valid under flicker (allan.h)
  std::size_t points = 0, outside = 0, b_covered = 0;
  const int seeds = 4;
  for (int seed = 1; seed <= seeds; ++seed) {
    const std::vector<double> y = FlickerPlusWhite(n, sqrt_q, s, 40 + seed);
    const AllanResult r = AnalyseAllan(y, kTau0, o);
    double true_min = 1e300;
    for (const auto& p : r.points) {
      const double truth = TrueAdev(h, sqrt_q * sqrt_q, s, p.m);
      true_min = std::min(true_min, truth);
      outside += truth < p.adev_lo || truth > p.adev_hi;
      ++points;
    }
    ASSERT_TRUE(r.bias_instability.observed)
        << "seed " << seed << ": " << r.bias_instability.reason;
    const double b_true = true_min / kBiasInstabilityFactor;
    // The exact curve against the theory of the 1/f spectrum (see above).
    EXPECT_NEAR(true_min / (kBiasInstabilityFactor * sqrt_q), 1.0, 0.03);
    b_covered += r.bias_instability.lo <= b_true && b_true <= r.bias_instability.hi;
    EXPECT_GT(r.bias_instability.value / b_true, 0.75) << "seed " << seed;
    EXPECT_LT(r.bias_instability.value / b_true, 1.10) << "seed " << seed;
    // The white part is still read: N = s sqrt(tau0).
    ASSERT_TRUE(r.random_walk.observed) << r.random_walk.reason;
    EXPECT_NEAR(r.random_walk.value / (s * std::sqrt(kTau0)), 1.0, 0.05);
  }
  // 95 % bounds (conservative edf): at most the nominal 5 % of the points outside, with room
  // for the correlation of neighbouring points (they move in blocks): 10 %.
  EXPECT_LE(static_cast<double>(outside) / static_cast<double>(points), 0.10);
  EXPECT_GE(b_covered, 3u);
}

}  // namespace
