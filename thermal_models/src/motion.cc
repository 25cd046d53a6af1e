#include "thermal_models/motion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "motion_window.h"
#include "thermal_models/parallel.h"
#include "thermal_models/require.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::models {

bool MotionOptions::IsValid(std::string* why) const {
  return Require(why, "window_s", window_s, window_s > 0, "> 0") &&
         Require(why, "threshold_sigma", threshold_sigma, threshold_sigma > 0, "> 0");
}

namespace {

// Median (element size/2 in order, as std::nth_element) of the non-negative floats dev[q] over
// the rows of the spans (rows counted once per span holding them), by a 16-bit radix pass on the
// IEEE bit patterns (non-negative floats order like their bits) and std::nth_element on the one
// bin that holds it: exactly what std::nth_element over the gathered values gives, without
// gathering them.
float SpanMedian(const std::vector<float>& dev, const std::vector<RowSpan>& spans,
                 std::size_t total) {
  auto bits = [](float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
  };
  std::vector<std::size_t> hist(std::size_t{1} << 16, 0);
  for (const RowSpan& sp : spans)
    for (std::size_t q = sp.begin_row; q < sp.end_row; ++q) ++hist[bits(dev[q]) >> 16];
  const std::size_t k = total / 2;
  std::size_t below = 0, bin = 0;
  for (; bin + 1 < hist.size() && below + hist[bin] <= k; ++bin) below += hist[bin];
  std::vector<float> sel;
  sel.reserve(hist[bin]);
  for (const RowSpan& sp : spans)
    for (std::size_t q = sp.begin_row; q < sp.end_row; ++q)
      if ((bits(dev[q]) >> 16) == bin) sel.push_back(dev[q]);
  const auto mid = sel.begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(sel.begin(), mid, sel.end());
  return *mid;
}

// One worker's state: the deviations of its current channel and the rows it flagged.
struct MotionWorker {
  std::vector<float> dev;
  std::vector<uint8_t> flag;
  detail::WindowScratch window;
};

// Deviations of channel x from its robust local lines, its robust sigma over the `used` checked
// rows (*sigma_out) and the rows beyond threshold_sigma of it (wk.flag, counted in *flagged_out).
void FlagChannel(std::span<const double> time_s, std::span<const double> x,
                 const std::vector<RowSpan>& spans, const MotionOptions& options, std::size_t used,
                 MotionWorker& wk, double* sigma_out, std::size_t* flagged_out) {
  std::vector<float>& dev = wk.dev;
  for (const RowSpan& sp : spans) {
    std::size_t r = sp.begin_row;
    while (r < sp.end_row) {
      const std::size_t b = r;
      while (r < sp.end_row && time_s[r] - time_s[b] < options.window_s) ++r;
      detail::WindowDeviations(time_s.subspan(b, r - b), x.subspan(b, r - b), wk.window, &dev[b]);
    }
  }
  // robust sigma over all checked rows
  if (used == 0) return;
  const double sigma = kMadToSigma * static_cast<double>(SpanMedian(dev, spans, used));
  *sigma_out = sigma;
  if (!(sigma > 0)) return;  // a noiseless channel cannot tell motion from signal
  const float thr = static_cast<float>(options.threshold_sigma * sigma);
  std::size_t flagged = 0;
  for (const RowSpan& sp : spans)
    for (std::size_t q = sp.begin_row; q < sp.end_row; ++q)
      if (dev[q] > thr) {
        ++flagged;
        wk.flag[q] = 1;
      }
  *flagged_out = flagged;
}

}  // namespace

MotionSummary RejectMotion(std::span<const double> time_s,
                           const std::vector<std::span<const double>>& channels,
                           const std::vector<RowSpan>& spans, const MotionOptions& options,
                           std::vector<uint8_t>* keep) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("MotionOptions: " + why);
  const std::size_t n = time_s.size();
  if (keep->empty()) keep->assign(n, 1);
  if (keep->size() != n) throw std::invalid_argument("RejectMotion: keep of a different length");
  MotionSummary s;
  s.flagged_per_channel.assign(channels.size(), 0);
  s.robust_sigma.assign(channels.size(), 0.0);
  for (const RowSpan& sp : spans) s.rows_checked += sp.end_row - sp.begin_row;
  const std::size_t used = s.rows_checked;
  if (!options.enabled) return s;
  for (const auto& x : channels)
    if (x.size() != n) throw std::invalid_argument("RejectMotion: channel of a different length");

  // Channels are independent: up to DefaultThreads() workers take them in turn (ParallelFor: the
  // first error by channel order reaches the caller). Each channel writes only its own summary
  // entries and its worker's scratch; the flags are OR-ed afterwards, so the result does not
  // depend on the number of workers or on the schedule.
  const unsigned threads = DefaultThreads();
  std::vector<MotionWorker> workers(ParallelWorkers(channels.size(), threads));
  for (MotionWorker& w : workers) {
    w.dev.resize(n);
    w.flag.assign(n, 0);
  }
  ParallelFor(channels.size(), threads, [&](std::size_t c, unsigned w) {
    FlagChannel(time_s, channels[c], spans, options, used, workers[w], &s.robust_sigma[c],
                &s.flagged_per_channel[c]);
  });
  for (std::size_t q = 0; q < n; ++q) {
    uint8_t f = 0;
    for (const MotionWorker& w : workers) f |= w.flag[q];
    if (f && (*keep)[q]) {
      (*keep)[q] = 0;
      ++s.rows_rejected;
    }
  }
  return s;
}

}  // namespace thermocal::models
