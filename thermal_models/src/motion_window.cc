// The window deviations of motion.h RejectMotion (motion_window.h).
#include "motion_window.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace thermocal::models::detail {
namespace {

// k-th smallest of v (0-based; v may be reordered; lo, hi: its min and max): exactly the value
// std::nth_element leaves at v[k], found by one bucket pass over [lo, hi] and std::nth_element on
// the one bucket that holds it. Bucketing by floor((x - lo) * scale) is monotone in x (rounding is
// monotone), so every element of a lower bucket is <= every element of a higher one. About 2.5x
// cheaper than std::nth_element on the whole window for noise-like data.
double KthSmallest(std::vector<double>& v, std::size_t k, double lo, double hi,
                   std::vector<double>& scratch, std::vector<uint32_t>& hist) {
  const std::size_t n = v.size();
  if (n < 512) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }
  if (!(std::isfinite(lo) && std::isfinite(hi))) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }
  if (!(hi > lo)) return lo;  // all equal
  const std::size_t nb = std::max<std::size_t>(64, n / 16);
  const double scale = static_cast<double>(nb) / (hi - lo);
  auto bucket = [&](double x) {
    return std::min<std::size_t>(nb - 1, static_cast<std::size_t>((x - lo) * scale));
  };
  hist.assign(nb, 0);
  for (double x : v) {
    const double u = (x - lo) * scale;
    if (!(u >= 0 && u < 2.0 * static_cast<double>(nb))) {  // NaN or infinity: no bucketing
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
      return v[k];
    }
    ++hist[std::min<std::size_t>(nb - 1, static_cast<std::size_t>(u))];
  }
  std::size_t below = 0, b = 0;
  for (; b + 1 < nb && below + hist[b] <= k; ++b) below += hist[b];
  scratch.clear();
  for (double x : v)
    if (bucket(x) == b) scratch.push_back(x);
  const auto mid = scratch.begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(scratch.begin(), mid, scratch.end());
  return *mid;
}

}  // namespace

void WindowDeviations(std::span<const double> time_s, std::span<const double> x, WindowScratch& wk,
                      float* dev) {
  const std::size_t b = 0, r = time_s.size();
  // Robust local line: slope from the medians of the two halves (robust while an event covers
  // less than a quarter of the window), level from the median of the detrended values. The trend
  // matters during fast ramps of sensors with a steep thermal slope.
  auto median = [&](std::size_t lo, std::size_t hi, double slope, double tm) {
    wk.buf.resize(hi - lo);
    double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
    for (std::size_t q = lo; q < hi; ++q) {
      const double v = x[q] - slope * (time_s[q] - tm);
      wk.buf[q - lo] = v;
      vmin = v < vmin ? v : vmin;
      vmax = v > vmax ? v : vmax;
    }
    return KthSmallest(wk.buf, wk.buf.size() / 2, vmin, vmax, wk.scratch, wk.hist);
  };
  const std::size_t h = b + (r - b) / 2;
  double slope = 0.0;
  const double tm = 0.5 * (time_s[b] + time_s[r - 1]);
  if (r - b >= 8) {
    const double t1 = 0.5 * (time_s[b] + time_s[h - 1]), t2 = 0.5 * (time_s[h] + time_s[r - 1]);
    if (t2 > t1) slope = (median(h, r, 0.0, tm) - median(b, h, 0.0, tm)) / (t2 - t1);
  }
  const double level = median(b, r, slope, tm);
  for (std::size_t q = b; q < r; ++q)
    dev[q] = static_cast<float>(std::abs(x[q] - level - slope * (time_s[q] - tm)));
}

}  // namespace thermocal::models::detail
