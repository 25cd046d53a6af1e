#pragma once
// Private to the thermal_models library: the deviations of one motion-rejection window from its
// robust local line (motion.h), shared by RejectMotion (whole columns) and MotionReductionStream
// (rows as they stream past), so that both compute the same floats.
#include <cstdint>
#include <span>
#include <vector>

namespace thermocal::models::detail {

/// Scratch buffers of WindowDeviations (reused from window to window).
struct WindowScratch {
  std::vector<double> buf, scratch;
  std::vector<uint32_t> hist;
};

/// The rows (t, x) of one window (t[0] its first row, every t within window_s of it): the robust
/// local line (slope from the medians of the two halves when the window has >= 8 rows, level from
/// the median of the detrended values) and dev[q] = |x[q] - line(t[q])| as a float.
void WindowDeviations(std::span<const double> t, std::span<const double> x, WindowScratch& wk,
                      float* dev);

}  // namespace thermocal::models::detail
