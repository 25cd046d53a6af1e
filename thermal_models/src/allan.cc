#include "thermal_models/allan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <fmt/core.h>

#include "thermal_models/parallel.h"
#include "thermal_models/require.h"

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Regularized lower incomplete gamma P(a, x), a > 0, x >= 0: the power series below a + 1, the
/// continued fraction of Q = 1 - P (modified Lentz) above.
double RegularizedGammaP(double a, double x) {
  if (x <= 0.0) return 0.0;
  const double log_prefix = -x + a * std::log(x) - std::lgamma(a);
  constexpr double kEps = 1e-16;
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int n = 1; n < 100000 && std::abs(term) > std::abs(sum) * kEps; ++n) {
      term *= x / (a + n);
      sum += term;
    }
    return std::min(1.0, sum * std::exp(log_prefix));
  }
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 100000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < kEps) break;
  }
  return std::max(0.0, 1.0 - std::exp(log_prefix) * h);
}

/// Angle-point count N = n + 1 as a double, and the per-model formulas of NIST SP 1065 Table 5.
double EdfWhiteRate(double N, double m) {
  return (3.0 * (N - 1.0) / (2.0 * m) - 2.0 * (N - 2.0) / N) * 4.0 * m * m / (4.0 * m * m + 5.0);
}
double EdfFlickerRate(double N, double m) {
  // (N - 2) SQUARED: transcriptions without the square give about 0.87 for every N, which cannot
  // be (N - 2 terms of one estimator carry more information as N grows; 0.87 N joins the m >= 2
  // branch's 1.25 N / m).
  if (m == 1.0) return 2.0 * (N - 2.0) * (N - 2.0) / (2.3 * N - 4.9);
  return 5.0 * N * N / (4.0 * m * (N + 3.0 * m));
}
double EdfRateRandomWalk(double N, double m) {
  if (N <= 3.0) return 1.0;
  return (N - 2.0) / (m * (N - 3.0) * (N - 3.0)) *
         ((N - 1.0) * (N - 1.0) - 3.0 * m * (N - 1.0) + 4.0 * m * m);
}

/// The octave or log-spaced cluster sizes 1 <= m <= max(1, m_max).
std::vector<std::size_t> ClusterGrid(std::size_t m_max, const AllanOptions& o) {
  m_max = std::max<std::size_t>(1, m_max);
  std::vector<std::size_t> ms;
  if (o.points_per_decade == 0) {
    for (std::size_t m = 1; m <= m_max; m *= 2) ms.push_back(m);
    return ms;
  }
  for (int j = 0;; ++j) {
    const auto m = static_cast<std::size_t>(
        std::llround(std::pow(10.0, static_cast<double>(j) / o.points_per_decade)));
    if (m > m_max) break;
    if (ms.empty() || m > ms.back()) ms.push_back(m);
  }
  return ms;
}

/// Cluster sizes: octave or log-spaced, 1 <= m <= max(1, fraction x longest), 2m <= longest.
std::vector<std::size_t> ClusterSizes(std::size_t longest, const AllanOptions& o) {
  const auto by_fraction =
      static_cast<std::size_t>(std::floor(o.max_cluster_fraction * static_cast<double>(longest)));
  return ClusterGrid(std::min(std::max<std::size_t>(1, by_fraction), longest / 2), o);
}

/// Checks the input; returns the longest segment's length.
std::size_t CheckInput(std::span<const std::span<const double>> segments, double tau0_s,
                       const AllanOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("Allan deviation: " + why);
  if (!(std::isfinite(tau0_s) && tau0_s > 0.0))
    throw std::invalid_argument(
        fmt::format("Allan deviation: sample period tau0_s = {} must be finite and > 0", tau0_s));
  if (segments.empty()) throw std::invalid_argument("Allan deviation: no segment given");
  std::size_t longest = 0;
  for (std::size_t j = 0; j < segments.size(); ++j) {
    const auto& s = segments[j];
    for (std::size_t i = 0; i < s.size(); ++i)
      if (!std::isfinite(s[i]))
        throw std::invalid_argument(fmt::format(
            "Allan deviation: segment {} (of {}), sample {} (of {}) is {}: only finite samples "
            "can be analysed (cut the segment there instead)",
            j, segments.size(), i, s.size(), s[i]));
    longest = std::max(longest, s.size());
  }
  if (longest < 2)
    throw std::invalid_argument(fmt::format(
        "Allan deviation: too few samples: the longest of {} segment(s) has {} sample(s); one "
        "Allan term needs two adjacent clusters, at least 2 contiguous samples",
        segments.size(), longest));
  return longest;
}

/// The cumulative sum of a segment with its mean removed, c_0 = 0, c_k = sum_{i<k} (y_i - mean),
/// in units of samples (the angle is tau0 c); empty for fewer than 2 samples.
std::vector<double> CumulativeSum(std::span<const double> s) {
  std::vector<double> c;
  if (s.size() < 2) return c;
  double mean = 0.0;
  for (double y : s) mean += y;
  mean /= static_cast<double>(s.size());
  c.resize(s.size() + 1);
  c[0] = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) c[i + 1] = c[i] + (s[i] - mean);
  return c;
}

/// Sum over k in [k0, k1) of (c[k+2m] - 2 c[k+m] + c[k])^2 (the caller keeps k1 <= n - 2m + 1,
/// c has n + 1 entries). Eight accumulator lanes (independent additions, which the compiler keeps
/// in vector registers; the order is fixed, so the result is too).
double SumSquaredSecondDifferences(const std::vector<double>& c, std::size_t m, std::size_t k0,
                                   std::size_t k1) {
  const double* a = c.data();
  const double* b = a + m;
  const double* d = a + 2 * m;
  constexpr std::size_t kLanes = 8;
  double acc[kLanes] = {};
  std::size_t k = k0;
  for (; k + kLanes <= k1; k += kLanes) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double e = d[k + l] - 2.0 * b[k + l] + a[k + l];
      acc[l] += e * e;
    }
  }
  for (; k < k1; ++k) {
    const double e = d[k] - 2.0 * b[k] + a[k];
    acc[0] += e * e;
  }
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

/// Start indices k of the terms, cut into chunks of kChunk: every cluster size runs over one chunk
/// before the next (cache blocking: the chunk of c, 128 kB, is read from memory once for all
/// small m instead of once per m). The sums are added chunk by chunk in a fixed order, so the
/// result does not depend on the thread count.
constexpr std::size_t kChunk = std::size_t{1} << 14;

/// Adds one segment's sums of squared second differences per cluster size (index as ms) to
/// `total`, chunk by chunk in order (the pooled sums are these additions over the segments in
/// order, whatever the thread count).
void AddSegmentSums(const std::vector<double>& c, const std::vector<std::size_t>& ms,
                    unsigned threads, std::vector<double>* total) {
  if (c.size() < 3) return;  // n >= 2: at least the m = 1 terms k = 0 .. n - 2
  std::vector<std::size_t> starts;
  for (std::size_t k0 = 0; k0 < c.size() - 2; k0 += kChunk) starts.push_back(k0);
  std::vector<double> partial(starts.size() * ms.size(), 0.0);
  const std::size_t n = c.size() - 1;
  ParallelFor(starts.size(), threads, [&](std::size_t ci) {
    const std::size_t k0 = starts[ci];
    for (std::size_t mi = 0; mi < ms.size() && 2 * ms[mi] <= n; ++mi) {
      const std::size_t k1 = std::min(k0 + kChunk, n - 2 * ms[mi] + 1);
      if (k1 > k0) partial[ci * ms.size() + mi] = SumSquaredSecondDifferences(c, ms[mi], k0, k1);
    }
  });
  for (std::size_t ci = 0; ci < starts.size(); ++ci)
    for (std::size_t mi = 0; mi < ms.size(); ++mi) (*total)[mi] += partial[ci * ms.size() + mi];
}

/// The point at cluster size m pooled over the segments from its sum of squares (counts, edf).
AllanPoint PoolPoint(const std::vector<std::size_t>& lengths, std::size_t m, double sum_sq,
                     double tau0_s, const AllanOptions& o) {
  AllanPoint p;
  p.m = m;
  p.tau_s = static_cast<double>(m) * tau0_s;
  double edf_denominator = 0.0;
  for (const std::size_t n : lengths) {
    if (n < 2 * m) continue;  // fewer than 2m samples
    const std::size_t t = n - 2 * m + 1;
    p.terms += t;
    p.clusters += n / m;
    ++p.segments;
    const double edf = AllanEdf(n, m, o.edf_model);
    edf_denominator += static_cast<double>(t) * static_cast<double>(t) / edf;
  }
  const double md = static_cast<double>(m);
  p.adev = std::sqrt(sum_sq / (2.0 * md * md * static_cast<double>(p.terms)));
  p.edf = static_cast<double>(p.terms) * static_cast<double>(p.terms) / edf_denominator;
  return p;
}

/// Confidence bounds and local slopes of the points (on the calling thread: lgamma is not
/// guaranteed reentrant).
void BoundsAndSlopes(std::vector<AllanPoint>& pts, double confidence) {
  for (auto& p : pts) {
    const double hi_q = ChiSquaredQuantile(p.edf, 0.5 * (1.0 + confidence));
    const double lo_q = ChiSquaredQuantile(p.edf, 0.5 * (1.0 - confidence));
    p.adev_lo = p.adev * std::sqrt(p.edf / hi_q);
    p.adev_hi = p.adev * std::sqrt(p.edf / lo_q);
  }
  const std::size_t n = pts.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (n < 2) {
      pts[i].slope = pts[i].slope_error = kNaN;
      continue;
    }
    const std::size_t a = i == 0 ? 0 : i - 1;
    const std::size_t b = i + 1 == n ? n - 1 : i + 1;
    const double dlt = std::log(pts[b].tau_s) - std::log(pts[a].tau_s);
    pts[i].slope = (std::log(pts[b].adev) - std::log(pts[a].adev)) / dlt;
    pts[i].slope_error = std::sqrt(0.5 / pts[a].edf + 0.5 / pts[b].edf) / dlt;
  }
}

bool Matches(const AllanPoint& p, double slope, double tolerance) {
  return std::abs(p.slope - slope) <= tolerance + p.slope_error;
}

/// Fits sigma = V tau^slope' (slope' = -1/2 for N at tau_read = 1 s, +1/2 for K at 3 s) to the
/// run [first, first + count): weighted mean of log sigma - slope log(tau / tau_read).
AllanReadOff FitLine(const std::vector<AllanPoint>& pts, std::size_t first, std::size_t count,
                     double slope, double tau_read_s) {
  AllanReadOff r;
  double sw = 0.0, swl = 0.0;
  std::size_t best = first;
  for (std::size_t i = first; i < first + count; ++i) {
    sw += pts[i].edf;
    swl += pts[i].edf * (std::log(pts[i].adev) - slope * std::log(pts[i].tau_s / tau_read_s));
    if (pts[i].edf > pts[best].edf) best = i;
  }
  r.observed = true;
  r.value = std::exp(swl / sw);
  r.lo = r.value * pts[best].adev_lo / pts[best].adev;
  r.hi = r.value * pts[best].adev_hi / pts[best].adev;
  r.tau_s = tau_read_s;
  r.first_point = first;
  r.points = count;
  r.tau_from_s = pts[first].tau_s;
  r.tau_to_s = pts[first + count - 1].tau_s;
  return r;
}

/// The first (from_end false) or last run of >= min_line_points points matching `slope` whose
/// change from its first to its last point is significant in the slope's direction.
AllanReadOff SlopeLine(const std::vector<AllanPoint>& pts, double slope, double tau_read_s,
                       bool from_end, const AllanOptions& o) {
  const std::size_t n = pts.size();
  std::vector<std::pair<std::size_t, std::size_t>> runs;  // (first, count)
  for (std::size_t i = 0; i < n;) {
    if (!Matches(pts[i], slope, o.slope_tolerance)) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < n && Matches(pts[j], slope, o.slope_tolerance)) ++j;
    runs.emplace_back(i, j - i);
    i = j;
  }
  if (from_end) std::reverse(runs.begin(), runs.end());
  for (const auto& [first, count] : runs) {
    if (count < o.min_line_points) continue;
    const AllanPoint& a = pts[first];
    const AllanPoint& b = pts[first + count - 1];
    const bool significant = slope < 0 ? b.adev_hi < a.adev_lo : b.adev_lo > a.adev_hi;
    if (significant) return FitLine(pts, first, count, slope, tau_read_s);
  }
  AllanReadOff r;
  r.value = r.lo = r.hi = r.tau_from_s = r.tau_to_s = kNaN;
  r.tau_s = tau_read_s;
  r.reason = fmt::format(
      "no run of {} or more consecutive points with local slope {:+.1f} within {} (plus each "
      "slope's error) and a significant {} across the run, among {} points from tau = {:.4g} s to "
      "{:.4g} s",
      o.min_line_points, slope, o.slope_tolerance, slope < 0 ? "fall" : "rise", n,
      n ? pts.front().tau_s : kNaN, n ? pts.back().tau_s : kNaN);
  return r;
}

/// B from the curve's minimum (see the file comment for when it counts as reached).
AllanReadOff BiasInstability(const std::vector<AllanPoint>& pts, const AllanReadOff& walk) {
  AllanReadOff r;
  const std::size_t n = pts.size();
  std::size_t i_min = 0;
  for (std::size_t i = 1; i < n; ++i)
    if (pts[i].adev < pts[i_min].adev) i_min = i;
  const AllanPoint& p = pts[i_min];
  r.upper_limit = p.adev_hi / kBiasInstabilityFactor;
  r.tau_s = p.tau_s;
  bool left_white = false;
  for (std::size_t i = i_min; i < n && !left_white; ++i) {
    if (walk.observed && pts[i].adev_lo > walk.value / std::sqrt(pts[i].tau_s)) left_white = true;
    if (i > i_min && pts[i].adev_lo > p.adev) left_white = true;
  }
  if (i_min + 1 == n || i_min == 0 || !left_white) {
    r.value = r.lo = r.hi = r.tau_from_s = r.tau_to_s = kNaN;
    if (p.adev == 0.0)
      r.reason = "not reached: the deviation is zero (a constant signal)";
    else if (i_min + 1 == n)
      r.reason = fmt::format(
          "not reached: the curve is still falling at the longest cluster time tau = {:.4g} s "
          "(its minimum is the last point); longer soaks are needed",
          p.tau_s);
    else if (i_min == 0)
      r.reason = fmt::format(
          "not reached: the curve rises from the shortest cluster time tau = {:.4g} s (its "
          "minimum is the first point)",
          p.tau_s);
    else
      r.reason = fmt::format(
          "not reached: the minimum at tau = {:.4g} s is within the confidence bounds of the "
          "white-noise line (the curve has not significantly flattened or risen there)",
          p.tau_s);
    return r;
  }
  r.observed = true;
  r.value = p.adev / kBiasInstabilityFactor;
  r.lo = p.adev_lo / kBiasInstabilityFactor;
  r.hi = r.upper_limit;
  r.tau_from_s = r.tau_to_s = p.tau_s;
  r.first_point = i_min;
  r.points = 1;
  return r;
}

}  // namespace

std::string_view AllanEdfModelName(AllanEdfModel model) {
  switch (model) {
    case AllanEdfModel::kWhiteRate:
      return "white-rate";
    case AllanEdfModel::kConservative:
      return "conservative";
  }
  return "unknown";
}

std::optional<AllanEdfModel> ParseAllanEdfModel(std::string_view name) {
  for (auto m : {AllanEdfModel::kWhiteRate, AllanEdfModel::kConservative})
    if (name == AllanEdfModelName(m)) return m;
  return std::nullopt;
}

bool AllanOptions::IsValid(std::string* why) const {
  return Require(why, "points_per_decade", points_per_decade,
                 points_per_decade >= 0 && points_per_decade <= 100, "in [0, 100]") &&
         Require(why, "max_cluster_fraction", max_cluster_fraction,
                 max_cluster_fraction > 0.0 && max_cluster_fraction <= 0.5, "in (0, 0.5]") &&
         Require(why, "confidence", confidence, confidence > 0.0 && confidence < 1.0,
                 "in (0, 1)") &&
         Require(
             why, "edf_model", static_cast<int>(edf_model),
             edf_model == AllanEdfModel::kWhiteRate || edf_model == AllanEdfModel::kConservative,
             "kWhiteRate or kConservative") &&
         Require(why, "slope_tolerance", slope_tolerance,
                 slope_tolerance >= 0.0 && slope_tolerance < 0.5, "in [0, 0.5)") &&
         Require(why, "min_line_points", min_line_points, min_line_points >= 2, ">= 2");
}

double ChiSquaredQuantile(double nu, double p) {
  if (!(nu > 0.0) || !(p > 0.0 && p < 1.0))
    throw std::invalid_argument(
        fmt::format("ChiSquaredQuantile: nu = {} must be > 0 and p = {} in (0, 1)", nu, p));
  const double a = 0.5 * nu;
  double lo = 0.0, hi = nu + 10.0 * std::sqrt(2.0 * nu) + 10.0;
  while (RegularizedGammaP(a, 0.5 * hi) < p) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (RegularizedGammaP(a, 0.5 * mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double AllanEdf(std::size_t n, std::size_t m, AllanEdfModel model) {
  const double N = static_cast<double>(n) + 1.0, md = static_cast<double>(m);
  double edf = EdfWhiteRate(N, md);
  if (model == AllanEdfModel::kConservative)
    edf = std::min({edf, EdfFlickerRate(N, md), EdfRateRandomWalk(N, md)});
  return std::max(1.0, edf);
}

namespace {

/// The result from the segments' lengths and pooled sums (index as ClusterSizes(longest)).
AllanResult Pooled(const std::vector<std::size_t>& lengths, std::size_t longest,
                   const std::vector<double>& sum_sq, double tau0_s, const AllanOptions& options) {
  AllanResult r;
  r.tau0_s = tau0_s;
  r.segments = lengths.size();
  for (std::size_t n : lengths) r.samples += n;
  r.confidence = options.confidence;
  r.edf_model = options.edf_model;
  const auto ms = ClusterSizes(longest, options);
  for (std::size_t i = 0; i < ms.size(); ++i)
    r.points.push_back(PoolPoint(lengths, ms[i], sum_sq[i], tau0_s, options));
  BoundsAndSlopes(r.points, options.confidence);
  r.random_walk = SlopeLine(r.points, -0.5, 1.0, false, options);
  r.random_walk.upper_limit = r.points.front().adev_hi * std::sqrt(r.points.front().tau_s);
  r.rate_random_walk = SlopeLine(r.points, 0.5, 3.0, true, options);
  r.rate_random_walk.upper_limit = r.points.back().adev_hi * std::sqrt(3.0 / r.points.back().tau_s);
  r.bias_instability = BiasInstability(r.points, r.random_walk);
  return r;
}

}  // namespace

AllanResult AnalyseAllan(std::span<const std::span<const double>> segments, double tau0_s,
                         const AllanOptions& options) {
  const std::size_t longest = CheckInput(segments, tau0_s, options);
  const auto ms = ClusterSizes(longest, options);
  std::vector<double> sum_sq(ms.size(), 0.0);
  std::vector<std::size_t> lengths;
  for (const auto& s : segments) {
    AddSegmentSums(CumulativeSum(s), ms, options.threads, &sum_sq);
    lengths.push_back(s.size());
  }
  return Pooled(lengths, longest, sum_sq, tau0_s, options);
}

AllanAccumulator::AllanAccumulator(double tau0_s, const AllanOptions& options)
    : tau0_s_(tau0_s), options_(options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("Allan deviation: " + why);
  if (!(std::isfinite(tau0_s) && tau0_s > 0.0))
    throw std::invalid_argument(
        fmt::format("Allan deviation: sample period tau0_s = {} must be finite and > 0", tau0_s));
}

void AllanAccumulator::AddSegment(std::span<const double> s) {
  for (std::size_t i = 0; i < s.size(); ++i)
    if (!std::isfinite(s[i]))
      throw std::invalid_argument(fmt::format(
          "Allan deviation: segment {}, sample {} (of {}) is {}: only finite samples can be "
          "analysed (cut the segment there instead)",
          lengths_.size(), i, s.size(), s[i]));
  lengths_.push_back(s.size());
  if (s.size() < 2) return;
  // Every cluster size a later Finish can use for this segment (2m <= its samples): the grid up
  // to the longest segment / 2, of which ClusterSizes(longest) is a prefix.
  if (s.size() / 2 > grid_to_) {
    grid_to_ = s.size() / 2;
    ms_ = ClusterGrid(grid_to_, options_);
    sums_.resize(ms_.size(), 0.0);
  }
  AddSegmentSums(CumulativeSum(s), ms_, options_.threads, &sums_);
}

AllanResult AllanAccumulator::Finish() const {
  if (lengths_.empty()) throw std::invalid_argument("Allan deviation: no segment given");
  const std::size_t longest = *std::max_element(lengths_.begin(), lengths_.end());
  if (longest < 2)
    throw std::invalid_argument(fmt::format(
        "Allan deviation: too few samples: the longest of {} segment(s) has {} sample(s); one "
        "Allan term needs two adjacent clusters, at least 2 contiguous samples",
        lengths_.size(), longest));
  return Pooled(lengths_, longest, sums_, tau0_s_, options_);
}

AllanResult AnalyseAllan(std::span<const double> samples, double tau0_s,
                         const AllanOptions& options) {
  const std::span<const double> one[] = {samples};
  return AnalyseAllan(std::span<const std::span<const double>>(one), tau0_s, options);
}

}  // namespace thermocal::models
