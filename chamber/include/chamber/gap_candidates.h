#pragma once
/// \file gap_candidates.h
/// \brief Which time steps of a log read as it streams past may be gaps (issue 14).
///
/// A gap is a step dt > gap_factor x the median step of the whole log (ReadOptions::gap_factor),
/// and the median is known only after the last row. A streamed read therefore keeps every step
/// that may turn out to be a gap, its candidates, and lists the gaps among them at the end
/// (chamber/src/time_steps.h); the fit's streamed decimation (src/fit_stream.cc) starts a block
/// at every candidate, so that no block spans a gap. Both ask this class, so they agree step for
/// step.
///
/// A step is a candidate when dt > gap_factor x a base: for the first kFirstWindowSteps steps the
/// smallest step so far; after that, half the median of the previous window of steps, the windows
/// of 16, 32, 64, ... steps up to kWindowSteps, then of kWindowSteps (the base changes at the end
/// of each; the median of a window of more than kWindowSamples steps is that of every k-th step,
/// kWindowSamples of them). Why not the smallest step of the log so far: one glitch (a sample
/// resent 100 us after the last) would make every later step a candidate, and the candidates, 32
/// bytes each in the read and a block each in the decimation, would grow with the rows. The local
/// median ignores a few odd steps, and half of it leaves room for a log whose rate drifts.
///
/// Whatever the base, the gaps listed from the candidates are exact or the read says it cannot
/// list them: a step not kept had dt <= gap_factor x its base, and max_rejected() is the largest
/// of them; if it exceeds gap_factor x the final median, a gap was missed (the log's first rows,
/// or a stretch of kWindowSteps steps or more, were sampled so much slower than the median that
/// its own steps, or a gap among them, were below its base's limit), and the streamed read throws
/// UnlistedGapsError naming that step.
///
/// Cost: a compare per step, a store per sampled step, an nth_element of kWindowSamples doubles
/// per window (about 1 ns a step); memory kWindowSamples doubles.

#include <array>
#include <cstddef>
#include <cstdint>

namespace thermocal::chamber {

class GapCandidates {
 public:
  /// Steps of the first window (the base is the smallest step so far) and of the longest (a power
  /// of 2 times the first; 41 s at 100 Hz).
  static constexpr std::size_t kFirstWindowSteps = 16;
  static constexpr std::size_t kWindowSteps = 4096;
  /// The most steps of a window whose median is taken (a power of 2, <= kWindowSteps).
  static constexpr std::size_t kWindowSamples = 512;

  explicit GapCandidates(double gap_factor) : factor_(gap_factor) {}

  /// The next step, dt = t[i] - t[i-1] for rows i = 1, 2, ... in order: true when it may be a gap
  /// (dt > gap_factor x the base).
  bool Add(double dt) {
    if (steps_ < kFirstWindowSteps && (steps_ == 0 || dt < base_)) base_ = dt;
    if ((in_window_++ & (stride_ - 1)) == 0) window_[fill_++] = dt;  // stride_: a power of 2
    ++steps_;
    const bool candidate = dt > factor_ * base_;
    if (!candidate && !(dt <= max_rejected_)) {
      max_rejected_ = dt;
      max_rejected_step_ = steps_;
    }
    if (in_window_ == window_steps_) Rebase();
    return candidate;
  }

  /// The largest step that was not a candidate (0 if none), and its number (1 for row 1's step).
  double max_rejected() const { return max_rejected_; }
  std::uint64_t max_rejected_step() const { return max_rejected_step_; }

 private:
  void Rebase();  // base_ = half the window's median; the next window, twice as long up to the last

  double factor_;
  double base_ = 0.0;
  double max_rejected_ = 0.0;
  std::uint64_t max_rejected_step_ = 0;
  std::uint64_t steps_ = 0;
  std::size_t in_window_ = 0, fill_ = 0;  // steps of the window so far, those sampled
  std::size_t window_steps_ = kFirstWindowSteps, stride_ = 1;
  std::array<double, kWindowSamples> window_{};
};

}  // namespace thermocal::chamber
