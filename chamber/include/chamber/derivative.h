#pragma once
/// \file derivative.h
/// \brief Smoothing derivative dT/dt of a sampled temperature signal.
///
/// Local polynomial regression (a Savitzky–Golay filter generalised to irregular sampling): at
/// every sample \f$t_i\f$ the samples with \f$|t_j - t_i| \le w/2\f$ of the same gap-free stretch
/// are fitted by least squares with
/// \f[ y(t) \approx \beta_0 + \beta_1 (t - t_i) \;[+\, \beta_2 (t - t_i)^2], \f]
/// and \f$\hat y_i = \beta_0\f$, \f$\widehat{\dot y}_i = \beta_1\f$.
///
/// Properties:
/// - exact (up to rounding) for linear signals with poly_order 1 and for quadratics with
///   poly_order 2, for any sampling, including one-sided windows at edges;
/// - windows never reach across a break row (a recorded TimeGap): near a break or the ends of the
///   data the window is clipped, i.e. it shrinks asymmetrically;
/// - white noise of standard deviation \f$\sigma\f$ sampled uniformly with N samples per window
///   leaves \f$\sigma_{\dot y} \approx \sigma \sqrt{12 / N} / w\f$ on the derivative (both orders,
///   centred window) and \f$\sigma/\sqrt N\f$ (order 1) or \f$1.5\,\sigma/\sqrt N\f$ (order 2) on
///   the value;
/// - a quantised thermometer (steps of q) on a ramp of rate r is a staircase whose slope the fit
///   recovers to within a relative error of about \f$3 (q / (r w))^2\f$ once the window spans
///   several steps (see tests/derivative_test.cc for the derivation).
///
/// Cost O(n): running moment sums over a two-pointer window. The sums are kept about a local
/// anchor time (re-anchored and recomputed from scratch whenever the centre moves more than half a
/// window away), in time units of w/2 and with the anchor value subtracted, so that neither long
/// absolute times (1e9 s epochs) nor 10^7 samples cause cancellation. Since the state after a
/// re-anchoring depends on the data only, a long gap-free stretch (at least 2 x 2^18 samples) is
/// cut at re-anchoring rows into pieces smoothed by up to models::DefaultThreads() threads
/// (thermal_models/parallel.h), with bit for bit the values of one sequential pass.
///
/// Units: values in X, time in seconds -> derivative in X per second.

#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "chamber/log.h"

namespace thermocal::chamber {

/// Candidate windows of ChooseDerivativeWindow [s], shortest first.
inline constexpr double kDerivativeWindowsS[] = {60.0, 90.0, 120.0, 180.0, 240.0, 300.0};

struct DerivativeOptions {
  double window_s = 300.0;  ///< full window width w [s]; must be finite and > 0
  int poly_order = 1;       ///< 1 (local linear) or 2 (local quadratic)
  /// Rows where a new gap-free stretch begins (e.g. TimeGap::row); windows never cross them.
  /// Any order; duplicates, 0 and rows >= n are ignored.
  std::vector<std::size_t> break_rows;

  /// False (with the reason in *why, if given) for a non-positive/non-finite window or an order
  /// other than 1 and 2.
  bool IsValid(std::string* why) const;
};

struct SmoothedSignal {
  std::vector<double> value;       ///< smoothed value at each sample [X]
  std::vector<double> derivative;  ///< smoothed derivative at each sample [X/s]
};

/// Smoothed value and derivative at every sample.
///
/// A window holding a single sample (an isolated row between breaks) gives the raw value and a
/// derivative of 0. A window whose quadratic fit is singular (fewer than three distinct times)
/// falls back to the linear fit.
///
/// Throws std::invalid_argument for mismatched sizes, invalid options, non-finite values or times
/// that decrease.
SmoothedSignal SmoothDerivative(std::span<const double> time_s, std::span<const double> value,
                                const DerivativeOptions& options);

/// Break rows of a log (the first row after each recorded gap), sorted and unique.
std::vector<std::size_t> BreakRows(const ChamberLog& log);
/// The same from a read report of a log of `rows` rows (a streamed read: chamber/reader.h
/// StreamLog).
std::vector<std::size_t> BreakRows(const ReadReport& report, std::size_t rows);

/// SmoothDerivative of a signal handed in pieces, in order: bit for bit the same values. The rows
/// are smoothed between the rows where one run re-anchors its sums (see the file comment), each
/// piece as soon as the window of its last row is complete (or its gap-free stretch has ended),
/// so the memory is about one window of rows and the last piece handed in, not the signal.
class SmoothDerivativeStream {
 public:
  /// `rows`: the signal's length (the break rows are counted in it); `options` as for
  /// SmoothDerivative. Throws std::invalid_argument for invalid options.
  SmoothDerivativeStream(std::size_t rows, const DerivativeOptions& options);
  /// The next samples. Throws std::invalid_argument as SmoothDerivative (non-finite time or value,
  /// time decreasing), or for more rows than announced.
  void Add(std::span<const double> time_s, std::span<const double> value);
  /// Rows smoothed and not yet taken (all remaining ones once every row was added).
  std::size_t available() const { return value_.size(); }
  /// Moves the next `count` (<= available()) smoothed rows into *out (replacing its contents).
  void Take(std::size_t count, SmoothedSignal* out);

 private:
  void Advance();
  void Smooth(std::size_t begin, std::size_t end, std::size_t to);
  void Trim();
  std::size_t StretchBegin(std::size_t row) const;
  std::size_t StretchEnd(std::size_t row) const;

  std::size_t rows_;
  double h_;
  int order_;
  std::vector<std::size_t> breaks_;         // sorted, unique, in (0, rows)
  std::vector<double> t_, y_;               // rows [base_, base_ + t_.size())
  std::size_t base_ = 0, from_ = 0;         // from_: the next row to smooth
  std::size_t next_break_ = 0;              // index in breaks_ of the next break to arrive
  double anchor_ = 0.0;                     // the run's anchor time at the last row added
  double last_t_ = 0.0;                     // the time of the last row added
  std::vector<std::size_t> rebuilds_;       // re-anchoring rows > from_ (arrival order)
  std::vector<double> value_, derivative_;  // smoothed rows not yet taken
  SmoothedSignal scratch_;
};

/// The shortest smoothing window for the model's T and dT/dt that this thermometer allows.
///
/// A long window rounds the corners of the chamber profile (the local line across the start or end
/// of a ramp is off by a fraction of the rate change times the window, over a whole window), which
/// biases a temperature model fitted through them; a short one lets the thermometer's noise and
/// quantisation into dT/dt. From the raw temperature: its quantisation step q (the smallest
/// non-zero difference between consecutive samples), its white noise sigma (from second
/// differences, robustly: 1.4826 MAD / sqrt(6)) and the sample rate; and the typical ramp rate r
/// (> 0, degC/s). The choice is the shortest candidate w for which the staircase spans at least
/// 10 steps (r w / q >= 10: slope error <= 3 %) and the noise on dT/dt, sigma sqrt(12 / N) / w
/// with N = w x rate, is at most 1 % of r; the longest candidate when none qualifies.
struct WindowChoice {
  double window_s = 0;
  double quantisation_c = 0, noise_c = 0, rate_hz = 0;
  std::string reason;
};
WindowChoice ChooseDerivativeWindow(std::span<const double> time_s, std::span<const double> temp_c,
                                    double ramp_rate_c_per_s,
                                    std::span<const double> candidates_s = kDerivativeWindowsS);

/// ChooseDerivativeWindow of a temperature handed in pieces, in order (issue 14: a streamed fit,
/// which does not know the row count until the end): ChooseDerivativeWindow is this class, so the
/// same statistics and the same choice. The step q is the smallest over every row; the medians of
/// the sample step and of the |second differences| are those of the rows i (i >= 1) that are
/// multiples of a stride s, a power of 2 that doubles (every other sample dropped) whenever
/// kWindowStatsCap samples are held: evenly spread rows, between kWindowStatsCap / 2 and
/// kWindowStatsCap of them on a long log, every row on one of up to kWindowStatsCap rows.
/// Memory: at most 2 x kWindowStatsCap doubles (4 MiB).
inline constexpr std::size_t kWindowStatsCap = std::size_t{1} << 18;
class WindowStats {
 public:
  /// The next rows. Throws std::invalid_argument for mismatched sizes.
  void Add(std::span<const double> time_s, std::span<const double> temp_c);
  /// After every row was added: ChooseDerivativeWindow's choice (once: the medians reorder the
  /// statistics).
  WindowChoice Choose(double ramp_rate_c_per_s,
                      std::span<const double> candidates_s = kDerivativeWindowsS);

 private:
  std::size_t stride_ = 1, seen_ = 0;
  double t1_ = 0, y1_ = 0, y2_ = 0;  // the last row's time and the last two temperatures
  double q_ = std::numeric_limits<double>::infinity();
  // Sample j is row (j + 1) * stride_: its step and |second difference| (NaN for row 1).
  std::vector<double> dt_, d2_;
};

}  // namespace thermocal::chamber
