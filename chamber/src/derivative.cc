// Smoothing derivative: local polynomial regression over a centred window, O(n) running sums.
#include "chamber/derivative.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "smooth_stretch.h"
#include "thermal_models/parallel.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::chamber {
namespace {

// Below this normalised determinant a local fit is treated as singular (falls back to a lower
// order or to a direct two-pass computation). Normalised determinants are scale free: 1 for
// perfectly spread samples, 0 for coincident ones.
constexpr double kSingularOrder2 = 1e-10;
constexpr double kSingularOrder1 = 1e-9;

// Running sums about an anchor: u = (t - anchor) / h, z = y - y_anchor.
struct Moments {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0;  // sum u^k
  double q0 = 0, q1 = 0, q2 = 0;                  // sum u^k z

  void Clear() { *this = Moments{}; }
  void Add(double u, double z, double sign) {
    const double u2 = u * u;
    s0 += sign;
    s1 += sign * u;
    s2 += sign * u2;
    s3 += sign * u2 * u;
    s4 += sign * u2 * u2;
    q0 += sign * z;
    q1 += sign * u * z;
    q2 += sign * u2 * z;
  }
};

// Moments shifted to a centre at u = d (binomial expansion of sum (u - d)^k).
struct Centred {
  double m0, m1, m2, m3, m4, p0, p1, p2;
};
Centred Shift(const Moments& m, double d) {
  const double d2 = d * d, d3 = d2 * d, d4 = d2 * d2;
  Centred c;
  c.m0 = m.s0;
  c.m1 = m.s1 - d * m.s0;
  c.m2 = m.s2 - 2 * d * m.s1 + d2 * m.s0;
  c.m3 = m.s3 - 3 * d * m.s2 + 3 * d2 * m.s1 - d3 * m.s0;
  c.m4 = m.s4 - 4 * d * m.s3 + 6 * d2 * m.s2 - 4 * d3 * m.s1 + d4 * m.s0;
  c.p0 = m.q0;
  c.p1 = m.q1 - d * m.q0;
  c.p2 = m.q2 - 2 * d * m.q1 + d2 * m.q0;
  return c;
}

// Local linear fit directly from the samples (two-pass, exact centring): used only when the
// samples of a window are so close together in time that the running sums lose precision.
void DirectLinear(std::span<const double> t, std::span<const double> y, std::size_t lo,
                  std::size_t hi, std::size_t i, double* value, double* slope) {
  const double n = static_cast<double>(hi - lo);
  double mt = 0, my = 0;
  for (std::size_t j = lo; j < hi; ++j) {
    mt += t[j] - t[i];
    my += y[j] - y[i];
  }
  mt /= n;
  my /= n;
  double stt = 0, sty = 0;
  for (std::size_t j = lo; j < hi; ++j) {
    const double dt = t[j] - t[i] - mt;
    stt += dt * dt;
    sty += dt * (y[j] - y[i] - my);
  }
  const double b = stt > 0 ? sty / stt : 0.0;
  *slope = b;
  *value = y[i] + my - b * mt;
}

void Validate(std::span<const double> t, std::span<const double> y) {
  if (t.size() != y.size())
    throw std::invalid_argument("SmoothDerivative: " + std::to_string(t.size()) + " times but " +
                                std::to_string(y.size()) + " values");
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]) || !std::isfinite(y[i]))
      throw std::invalid_argument("SmoothDerivative: non-finite time or value at row " +
                                  std::to_string(i));
    if (i > 0 && t[i] < t[i - 1])
      throw std::invalid_argument("SmoothDerivative: time decreases at row " + std::to_string(i));
  }
}

// Rows of [begin, end) where SmoothStretch re-anchors (rebuilds its sums); depends on t only.
std::vector<std::size_t> RebuildRows(std::span<const double> t, std::size_t begin, std::size_t end,
                                     double h) {
  std::vector<std::size_t> rows;
  double anchor = t[begin];
  for (std::size_t i = begin; i < end; ++i)
    if (std::abs(t[i] - anchor) > h) {
      anchor = t[i];
      rows.push_back(i);
    }
  return rows;
}

}  // namespace

namespace detail {

// Smooths rows [from, to) of the gap-free stretch [begin, end). `from` is `begin` or a row where
// the run over the whole stretch re-anchors (RebuildRows): its state there (window [lo, hi),
// anchor, sums computed from scratch) depends on t and y only, so the pieces between such rows
// can be computed independently and give bit for bit the values of one run over the stretch.
void SmoothStretch(std::span<const double> t, std::span<const double> y, std::size_t begin,
                   std::size_t end, std::size_t from, std::size_t to, double h, int order,
                   SmoothedSignal& out) {
  Moments m;
  double anchor = t[begin], y_ref = y[begin];
  std::size_t lo = begin, hi = begin;  // window rows [lo, hi)
  auto rebuild = [&](std::size_t i) {
    anchor = t[i];
    y_ref = y[i];
    m.Clear();
    for (std::size_t j = lo; j < hi; ++j) m.Add((t[j] - anchor) / h, y[j] - y_ref, 1.0);
  };
  if (from > begin) {
    // The window of row `from` exactly as the loop below would have moved it there (same
    // predicates, monotone in the row), then the re-anchoring that the run does at `from`.
    const double tf = t[from];
    const auto base = t.begin();
    hi = static_cast<std::size_t>(std::partition_point(base + static_cast<std::ptrdiff_t>(from),
                                                       base + static_cast<std::ptrdiff_t>(end),
                                                       [&](double tj) { return tj - tf <= h; }) -
                                  base);
    lo = static_cast<std::size_t>(std::partition_point(base + static_cast<std::ptrdiff_t>(begin),
                                                       base + static_cast<std::ptrdiff_t>(from),
                                                       [&](double tj) { return tf - tj > h; }) -
                                  base);
    rebuild(from);
  }
  for (std::size_t i = from; i < to; ++i) {
    const double ti = t[i];
    while (hi < end && t[hi] - ti <= h) {
      m.Add((t[hi] - anchor) / h, y[hi] - y_ref, 1.0);
      ++hi;
    }
    while (ti - t[lo] > h) {
      m.Add((t[lo] - anchor) / h, y[lo] - y_ref, -1.0);
      ++lo;
    }
    // Re-anchor when the centre drifts more than half a window from the anchor; this also bounds
    // the rounding accumulated by the additions and removals since the last rebuild.
    if (std::abs(ti - anchor) > h) rebuild(i);

    const std::size_t count = hi - lo;
    double value = y[i], slope = 0.0;
    if (count >= 2) {
      const double d = (ti - anchor) / h;
      const Centred c = Shift(m, d);
      bool done = false;
      if (order == 2 && count >= 3) {
        const double det = c.m0 * (c.m2 * c.m4 - c.m3 * c.m3) - c.m1 * (c.m1 * c.m4 - c.m3 * c.m2) +
                           c.m2 * (c.m1 * c.m3 - c.m2 * c.m2);
        const double scale = c.m0 * c.m2 * c.m4;
        if (scale > 0 && det > kSingularOrder2 * scale) {
          // Cramer's rule for beta0 and beta1.
          const double b0 = c.p0 * (c.m2 * c.m4 - c.m3 * c.m3) -
                            c.m1 * (c.p1 * c.m4 - c.m3 * c.p2) + c.m2 * (c.p1 * c.m3 - c.m2 * c.p2);
          const double b1 = c.m0 * (c.p1 * c.m4 - c.p2 * c.m3) -
                            c.p0 * (c.m1 * c.m4 - c.m3 * c.m2) + c.m2 * (c.m1 * c.p2 - c.p1 * c.m2);
          value = y_ref + b0 / det;
          slope = b1 / det / h;
          done = true;
        }
      }
      if (!done) {
        const double det = c.m0 * c.m2 - c.m1 * c.m1;
        if (c.m0 * c.m2 > 0 && det > kSingularOrder1 * c.m0 * c.m2) {
          value = y_ref + (c.m2 * c.p0 - c.m1 * c.p1) / det;
          slope = (c.m0 * c.p1 - c.m1 * c.p0) / det / h;
        } else {
          DirectLinear(t, y, lo, hi, i, &value, &slope);
        }
      }
    }
    out.value[i] = value;
    out.derivative[i] = slope;
  }
}

}  // namespace detail

bool DerivativeOptions::IsValid(std::string* why) const {
  auto fail = [why](std::string s) {
    if (why) *why = std::move(s);
    return false;
  };
  if (!(std::isfinite(window_s) && window_s > 0))
    return fail("window_s = " + std::to_string(window_s) + " must be finite and > 0");
  if (poly_order != 1 && poly_order != 2)
    return fail("poly_order = " + std::to_string(poly_order) + " must be 1 or 2");
  return true;
}

SmoothedSignal SmoothDerivative(std::span<const double> time_s, std::span<const double> value,
                                const DerivativeOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("DerivativeOptions: " + why);
  Validate(time_s, value);
  const std::size_t n = time_s.size();
  SmoothedSignal out;
  out.value.resize(n);
  out.derivative.resize(n);
  if (n == 0) return out;

  std::vector<std::size_t> breaks;
  breaks.reserve(options.break_rows.size() + 2);
  breaks.push_back(0);
  for (std::size_t b : options.break_rows)
    if (b > 0 && b < n) breaks.push_back(b);
  breaks.push_back(n);
  std::sort(breaks.begin(), breaks.end());
  breaks.erase(std::unique(breaks.begin(), breaks.end()), breaks.end());

  const double h = 0.5 * options.window_s;
  // Long stretches are cut at re-anchoring rows into pieces smoothed by up to DefaultThreads()
  // threads (ParallelFor): the same values as one sequential run (see SmoothStretch).
  constexpr std::size_t kMinPiece = std::size_t{1} << 18;
  const std::size_t workers = models::DefaultThreads();
  struct Piece {
    std::size_t begin, end, from, to;
  };
  std::vector<Piece> pieces;
  for (std::size_t k = 0; k + 1 < breaks.size(); ++k) {
    const std::size_t b = breaks[k], e = breaks[k + 1];
    const std::size_t parts = std::min(workers, (e - b) / kMinPiece);
    if (parts < 2) {
      pieces.push_back({b, e, b, e});
      continue;
    }
    const std::vector<std::size_t> rebuilds = RebuildRows(time_s, b, e, h);
    std::size_t from = b;
    for (std::size_t p = 1; p < parts; ++p) {
      const std::size_t target = b + (e - b) * p / parts;
      const auto it = std::lower_bound(rebuilds.begin(), rebuilds.end(), target);
      if (it == rebuilds.end() || *it <= from) continue;
      pieces.push_back({b, e, from, *it});
      from = *it;
    }
    pieces.push_back({b, e, from, e});
  }
  auto smooth = [&](const Piece& p) {
    detail::SmoothStretch(time_s, value, p.begin, p.end, p.from, p.to, h, options.poly_order, out);
  };
  models::ParallelFor(pieces.size(), static_cast<unsigned>(workers),
                      [&](std::size_t i) { smooth(pieces[i]); });
  return out;
}

std::vector<std::size_t> BreakRows(const ChamberLog& log) {
  return BreakRows(log.report, log.rows());
}

std::vector<std::size_t> BreakRows(const ReadReport& report, std::size_t n) {
  std::vector<std::size_t> rows;
  for (const TimeGap& g : report.gaps)
    if (g.row > 0 && g.row < n) rows.push_back(g.row);
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  return rows;
}

void WindowStats::Add(std::span<const double> time_s, std::span<const double> temp_c) {
  if (time_s.size() != temp_c.size())
    throw std::invalid_argument("ChooseDerivativeWindow: arrays of different lengths");
  // The medians from at most kWindowStatsCap evenly spread samples (memory stays small on long
  // logs); the step from every sample.
  for (std::size_t k = 0; k < time_s.size(); ++k, ++seen_) {
    const std::size_t i = seen_;
    const double t = time_s[k], y = temp_c[k];
    if (i >= 1) {
      const double d = std::abs(y - y1_);
      if (d > 1e-9) q_ = std::min(q_, d);
      if (i % stride_ == 0) {
        if (dt_.size() == kWindowStatsCap) {  // keep rows 2 s, 4 s, ...: samples 1, 3, ...
          for (std::size_t j = 1; j < dt_.size(); j += 2) {
            dt_[j / 2] = dt_[j];
            d2_[j / 2] = d2_[j];
          }
          dt_.resize(dt_.size() / 2);
          d2_.resize(d2_.size() / 2);
          stride_ *= 2;
        }
      }
      if (i % stride_ == 0) {
        dt_.push_back(t - t1_);
        d2_.push_back(i >= 2 ? std::abs(y - 2 * y1_ + y2_)
                             : std::numeric_limits<double>::quiet_NaN());
      }
    }
    y2_ = y1_;
    y1_ = y;
    t1_ = t;
  }
}

WindowChoice WindowStats::Choose(double ramp_rate_c_per_s, std::span<const double> candidates_s) {
  if (candidates_s.empty()) throw std::invalid_argument("ChooseDerivativeWindow: no candidates");
  WindowChoice c;
  c.window_s = candidates_s.back();
  if (seen_ < 8 || !(ramp_rate_c_per_s > 0) || !std::isfinite(ramp_rate_c_per_s)) {
    c.reason = "too few samples or no ramp: the longest window";
    return c;
  }
  if (!d2_.empty() && std::isnan(d2_.front())) d2_.erase(d2_.begin());  // row 1 has none
  const double mdt = models::MedianInPlace(dt_);
  // kMadToSigma * median |second difference| (about zero: a smooth temperature's second
  // differences are zero) / sqrt(6), the second difference's noise gain.
  const double sigma = models::kMadToSigma * models::MedianInPlace(d2_) / std::sqrt(6.0);
  const double q = q_;
  c.quantisation_c = std::isfinite(q) ? q : 0.0;
  c.noise_c = sigma;
  c.rate_hz = mdt > 0 ? 1.0 / mdt : 0.0;
  if (!(c.rate_hz > 0)) {
    c.reason = "no sample rate: the longest window";
    return c;
  }
  for (double w : candidates_s) {
    const double steps = c.quantisation_c > 0 ? ramp_rate_c_per_s * w / c.quantisation_c
                                              : std::numeric_limits<double>::infinity();
    const double samples = std::max(2.0, w * c.rate_hz);
    const double rate_noise = sigma * std::sqrt(12.0 / samples) / w;
    if (steps >= 10.0 && rate_noise <= 0.01 * ramp_rate_c_per_s) {
      c.window_s = w;
      c.reason = fmt::format(
          "shortest window with >= 10 quantisation steps and dT/dt noise <= 1 % of the ramp rate "
          "{:.3g} degC/min (step {:.3g} degC, noise {:.3g} degC, {:.3g} Hz)",
          60 * ramp_rate_c_per_s, c.quantisation_c, sigma, c.rate_hz);
      return c;
    }
  }
  c.reason = fmt::format(
      "no window up to {:.0f} s keeps dT/dt within 1 % of the ramp rate {:.3g} degC/min (step "
      "{:.3g} degC, noise {:.3g} degC, {:.3g} Hz): the longest",
      candidates_s.back(), 60 * ramp_rate_c_per_s, c.quantisation_c, sigma, c.rate_hz);
  return c;
}

WindowChoice ChooseDerivativeWindow(std::span<const double> time_s, std::span<const double> temp_c,
                                    double ramp_rate_c_per_s,
                                    std::span<const double> candidates_s) {
  if (time_s.size() != temp_c.size())
    throw std::invalid_argument("ChooseDerivativeWindow: arrays of different lengths");
  if (candidates_s.empty()) throw std::invalid_argument("ChooseDerivativeWindow: no candidates");
  WindowStats stats;
  stats.Add(time_s, temp_c);
  return stats.Choose(ramp_rate_c_per_s, candidates_s);
}

}  // namespace thermocal::chamber
