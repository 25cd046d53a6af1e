#pragma once
/// \file allan.h
/// \brief Overlapping Allan deviation of uniformly sampled rate (gyro) or acceleration samples,
/// with chi-squared confidence bounds, and the IEEE Std 952 / 1293 read-offs: the random walk N
/// (angle random walk of a gyro, velocity random walk of an accelerometer), the bias instability
/// B and the rate random walk K, each saying whether the curve shows it.
///
/// Pure maths on arrays (no file I/O, no printing). Meant for `thermocal validate` on the
/// compensated residual of the soaks (issue 13, item 4).
///
/// ## Input: contiguous segments
/// The samples y_i [U] (U = rad/s for a gyro, m/s^2 for an accelerometer) must be uniformly
/// spaced at tau0 [s] WITHIN a segment. Non-uniform or gapped data are NOT resampled here: the
/// caller cuts them into contiguous segments (e.g. one per soak, split again at any gap or
/// dropped sample) and passes the list. Segments are combined by POOLING: at each cluster size m
/// the sums of squared second differences and their counts are added over the segments and
/// divided once (below), never by averaging per-segment deviations. Each segment's mean is
/// removed before its cumulative sum; that does not change the Allan variance (a constant rate is
/// a linear angle, whose second differences are zero) and it keeps the cumulative sum small, so
/// that a constant 9.81 m/s^2 under micro-g noise loses no digits. A segment shorter than 2m
/// samples contributes nothing at m; AllanPoint::segments counts those that do.
///
/// ## Definition (IEEE Std 952-1997 Annex C, IEEE Std 1293 Annex; NIST SP 1065 eq. 11)
/// Per segment of n samples, the angle (integrated rate) \f$\theta_k = \tau_0 \sum_{i<k} y_i\f$,
/// \f$k = 0..n\f$, is formed once (the cumulative sum); at cluster size m, \f$\tau = m\tau_0\f$,
/// \f[ \hat\sigma^2(\tau) = \frac{\sum_{\rm seg} \sum_{k=0}^{n-2m}
///     (\theta_{k+2m} - 2\theta_{k+m} + \theta_k)^2}{2\tau^2 \sum_{\rm seg} (n - 2m + 1)} \f]
/// i.e. half the mean squared difference of adjacent cluster averages, over every (overlapping)
/// start k. Cost O(n) per m and per segment (the cumulative sum is walked in cache-sized blocks,
/// every m over one block before the next). Rounding: with the mean removed, the cumulative sum
/// of white noise is about \f$\sigma\sqrt n\f$, so the relative error at m = 1 is about
/// \f$\epsilon\sqrt n\f$ (1e-12 at n = 1e8); a strong rate random walk grows it like
/// \f$n^{3/2}\f$ (1e-5 relative at m = 1 for n = 1.7e7 of pure random walk).
///
/// Cluster sizes: octave-spaced m = 1, 2, 4, ... (points_per_decade = 0, the default, as IEEE 952
/// and Stable32 "octave"), or log-spaced m = round(10^(j/p)) without repeats (p points per
/// decade), up to \f$m \le\f$ max_cluster_fraction x the LONGEST segment (and 2m <= its length).
/// Default fraction 0.1: a single segment still has 10 independent clusters at the last point
/// (relative error about 20 %, see below); beyond that the end of a curve is mostly chance.
///
/// ## Confidence bounds (NIST SP 1065 section 5.2, Howe, Allan & Barnes 1981)
/// \f$\nu\,\hat\sigma^2/\sigma^2 \sim \chi^2_\nu\f$ with the equivalent degrees of freedom
/// \f$\nu\f$ (edf) of the overlapping estimator, so at confidence level c the bounds are
/// \f$\hat\sigma\sqrt{\nu/\chi^2_{\nu,(1+c)/2}} \le \sigma \le
/// \hat\sigma\sqrt{\nu/\chi^2_{\nu,(1-c)/2}}\f$ (exact chi-squared quantiles, non-integer
/// \f$\nu\f$). Per segment (N = n + 1 angle points), NIST SP 1065 Table 5:
/// - white rate noise (white FM, the random walk N's noise):
///   \f$\nu = \big(\frac{3(N-1)}{2m} - \frac{2(N-2)}{N}\big)\frac{4m^2}{4m^2+5}\f$
///   (about 1.5 n/m: the overlapping estimator is worth 1.5 times the n/m independent clusters);
/// - flicker rate noise (bias instability): \f$\nu = \frac{2(N-2)^2}{2.3N-4.9}\f$ at m = 1, else
///   \f$\frac{5N^2}{4m(N+3m)}\f$ (about 1.25 n/m);
/// - rate random walk: \f$\nu = \frac{N-2}{m(N-3)^2}\big((N-1)^2 - 3m(N-1) + 4m^2\big)\f$
///   (about n/m);
/// each at least 1. Segments combine by Satterthwaite's rule for the pooled sum,
/// \f$\nu = T^2 / \sum_j T_j^2/\nu_j\f$ with \f$T_j = n_j - 2m + 1\f$ the terms of segment j
/// (\f$\sum_j \nu_j\f$ for equal segments).
/// Why chi-squared with the white-rate edf (edf_model = kWhiteRate, the default), not the simple
/// relative error \f$1/\sqrt{2(n/m-1)}\f$ of IEEE 952 Annex C: the simple formula treats the
/// overlapping estimate as if it had only the n/m independent clusters (too wide by about
/// \f$\sqrt{1.5}\f$ where white noise dominates) and gives symmetric bounds, while the
/// distribution of \f$\hat\sigma\f$ is skewed at few degrees of freedom (95 % bounds at
/// \f$\nu = 10\f$: 0.70 to 1.75 times \f$\hat\sigma\f$). WARNING: where flicker or rate random
/// walk dominate, the true edf is smaller (by up to 1.5x at large n/m), so the white-rate bounds
/// are too narrow there by up to \f$\sqrt{1.5}\f$; kConservative takes the smallest of the three
/// edf at every point (bounds valid whichever noise dominates, wider where white noise does).
/// AllanPoint::clusters, the independent (non-overlapping) clusters \f$\sum_j \lfloor n_j/m
/// \rfloor\f$, is reported beside the edf.
///
/// ## Read-offs (IEEE Std 952 Annex C.1, the slope lines of the log-log plot)
/// Model: \f$\sigma^2(\tau) = N^2/\tau + \frac{2\ln 2}{\pi} B^2 + K^2\tau/3\f$ (+ quantization,
/// drift). Local slope of point i: \f$s_i = \Delta\log\sigma / \Delta\log\tau\f$ over its two
/// neighbours (one neighbour at the ends), with standard error \f$e_i\f$ from the neighbours'
/// relative errors \f$1/\sqrt{2\nu}\f$. A point MATCHES slope \f$\alpha\f$ when
/// \f$|s_i - \alpha| \le\f$ slope_tolerance + \f$e_i\f$ (so that the noisy long-tau slopes are
/// judged by their own uncertainty).
/// - random walk N [U sqrt(s)] (= U/sqrt(Hz); a gyro in rad/s: rad/sqrt(s), times 60 x 180/pi
///   for deg/sqrt(h); an accelerometer in m/s^2: m/s/sqrt(s)): the -1/2 line
///   \f$\sigma = N/\sqrt\tau\f$ (its value at tau = 1 s) fitted to the FIRST run, from the short
///   end, of at least min_line_points consecutive points matching -1/2 whose fall is significant
///   (upper bound of its last point below the lower bound of its first); the fit is the mean of
///   \f$\log\sigma_i + \frac12\log\tau_i\f$ weighted by \f$\nu_i\f$. Leading points of another
///   slope (quantization noise, slope -1; a sensor low-pass filter) are skipped.
/// - rate random walk K [U/sqrt(s)] (a gyro: rad/s/sqrt(s); an accelerometer: m/s^2/sqrt(s)):
///   the +1/2 line \f$\sigma = K\sqrt{\tau/3}\f$ (its value at tau = 3 s) fitted the same way to
///   the LAST run matching +1/2 whose rise is significant (lower bound of its last point above the
///   upper bound of its first). A neighbouring term still contributing at the run's start biases
///   the line up: at most \f$\sqrt{1 + 1/x}\f$ with x the ratio of the K term to the rest
///   there (x >= 9 where the slope is within 0.1 of +1/2: at most 5 %).
/// - bias instability B [U]: \f$B = \sigma_{min} / \sqrt{2\ln 2/\pi}\f$ (sigma_min / 0.6643)
///   at the curve's minimum, with the tau of the minimum. REACHED only when the minimum is
///   inside the range (neither the first nor the last point) and the curve has left the
///   white-noise line there: at some point from the minimum on, the lower bound is above the
///   -1/2 line N/sqrt(tau) (when N was read off) or, after the minimum, above sigma_min.
///   Otherwise "not reached" with the reason (still falling at the longest tau: more or longer
///   soaks are needed; rising from the shortest tau: no white region).
/// Each read-off carries its confidence bounds (the bounds of its most precise point, scaled to the
/// line: conservative, since neighbouring points are correlated) and, observed or not, an
/// upper_limit: the value the term would have if it alone made the curve at the upper bound of one
/// point (N: the first point, B: the minimum, K: the last), since every term is at most the whole.
///
/// ## JSON layout (for validate's report.json; the caller writes it, NaN as null)
///   "allan": { "method": "overlapping", "tau0_s": 0.005, "samples": 1234567, "segments": 6,
///              "confidence": 0.95, "edf_model": "white-rate",
///              "tau_s": [...], "adev": [...], "adev_lo": [...], "adev_hi": [...],
///              "clusters": [...], "edf": [...],
///              "random_walk":      { "observed": true, "value": 1.2e-4, "lo": ..., "hi": ...,
///                                    "tau_s": 1, "tau_from_s": ..., "tau_to_s": ..., "points": 5,
///                                    "upper_limit": ..., "reason": "" },
///              "bias_instability": { ..., "tau_s": <tau of the minimum> },
///              "rate_random_walk": { ..., "tau_s": 3 } }
/// with the points as parallel arrays (AllanResult::points in order: one array per AllanPoint
/// field, compact and ready to plot) and each AllanReadOff's fields by their names. Units: tau in
/// s, adev and B in the channel unit U, N in U*sqrt(s), K in U/sqrt(s) (say so beside the numbers).

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace thermocal::models {

/// Which equivalent degrees of freedom set the confidence bounds (see the file comment).
enum class AllanEdfModel {
  kWhiteRate,     ///< white rate noise (white FM), Howe et al.: "white-rate"
  kConservative,  ///< the smallest of white rate, flicker rate, rate random walk: "conservative"
};
std::string_view AllanEdfModelName(AllanEdfModel model);
std::optional<AllanEdfModel> ParseAllanEdfModel(std::string_view name);

/// sqrt(2 ln 2 / pi): the flat Allan deviation of flicker rate noise of bias instability B.
inline constexpr double kBiasInstabilityFactor = 0.66428;

struct AllanOptions {
  /// 0: octave-spaced cluster sizes m = 1, 2, 4, ...; else this many per decade (1 .. 100).
  int points_per_decade = 0;
  /// Largest m as a fraction of the longest segment's samples, in (0, 0.5].
  double max_cluster_fraction = 0.1;
  /// Two-sided confidence level of the bounds, in (0, 1).
  double confidence = 0.95;
  AllanEdfModel edf_model = AllanEdfModel::kWhiteRate;
  /// Slack on the -1/2 and +1/2 slopes of the read-offs, added to each slope's error, in [0, 0.5).
  double slope_tolerance = 0.1;
  /// Consecutive matching points a slope line needs (>= 2).
  std::size_t min_line_points = 3;
  /// Threads over blocks of 16384 samples (models::ParallelFor; 0 = all cores). Results do not
  /// depend on it (the blocks' sums are added in a fixed order). Default 1: the caller (validate)
  /// may already run channels side by side.
  unsigned threads = 1;
  /// False with the reason (field, value, rule) in *why.
  bool IsValid(std::string* why) const;
};

/// One cluster time of the curve.
struct AllanPoint {
  std::size_t m = 0;         ///< cluster size [samples]
  double tau_s = 0.0;        ///< m tau0 [s]
  double adev = 0.0;         ///< sigma(tau) [U]
  double adev_lo = 0.0;      ///< lower confidence bound [U]
  double adev_hi = 0.0;      ///< upper confidence bound [U]
  double edf = 0.0;          ///< equivalent degrees of freedom (pooled)
  std::size_t clusters = 0;  ///< independent clusters, sum over segments of floor(n_j / m)
  std::size_t terms = 0;     ///< overlapping second differences, sum of (n_j - 2m + 1)
  std::size_t segments = 0;  ///< segments long enough to contribute (n_j >= 2m)
  double slope = 0.0;        ///< local log-log slope s_i (NaN with a single point)
  double slope_error = 0.0;  ///< its standard error e_i (NaN with a single point)
};

/// One read-off of the curve (see the file comment for each).
struct AllanReadOff {
  bool observed = false;
  double value = 0.0;  ///< the estimate (NaN when not observed)
  double lo = 0.0;     ///< confidence bounds on it (NaN when not observed)
  double hi = 0.0;
  double tau_s = 0.0;  ///< where it is read: 1 s (N), 3 s (K), the minimum's tau (B; NaN if none)
  double tau_from_s = 0.0;  ///< the points used: first and last tau (NaN when not observed)
  double tau_to_s = 0.0;
  std::size_t first_point = 0;  ///< index of the first point used in AllanResult::points
  std::size_t points = 0;       ///< points used (0 when not observed)
  double upper_limit = 0.0;     ///< upper limit, observed or not (see the file comment)
  std::string reason;           ///< why not observed ("" when observed)
};

struct AllanResult {
  double tau0_s = 0.0;
  std::size_t samples = 0;   ///< over all segments
  std::size_t segments = 0;  ///< segments given (including those too short for any m)
  double confidence = 0.0;
  AllanEdfModel edf_model = AllanEdfModel::kWhiteRate;
  std::vector<AllanPoint> points;  ///< ascending tau
  AllanReadOff random_walk;        ///< N [U sqrt(s)]: angle / velocity random walk
  AllanReadOff bias_instability;   ///< B [U]
  AllanReadOff rate_random_walk;   ///< K [U/sqrt(s)]
};

/// The overlapping Allan deviation of the pooled `segments` (each contiguous, sampled at tau0_s)
/// and its read-offs. std::invalid_argument naming what is wrong for: tau0_s not finite or <= 0;
/// no segment; a non-finite sample (its segment and index); fewer than 2 samples in the longest
/// segment (two adjacent clusters of one sample are the least one term needs); invalid options.
AllanResult AnalyseAllan(std::span<const std::span<const double>> segments, double tau0_s,
                         const AllanOptions& options = {});
/// One contiguous segment.
AllanResult AnalyseAllan(std::span<const double> samples, double tau0_s,
                         const AllanOptions& options = {});

/// AnalyseAllan of segments given one at a time (validate of a streamed log: src/soak_allan.h):
/// each segment's sums at every cluster size it allows (2m <= its samples) are pooled as it comes,
/// so only the segment at hand is held; Finish keeps the sizes of the longest segment
/// (ClusterSizes' rule) and gives AnalyseAllan's result of all the segments, bit for bit.
class AllanAccumulator {
 public:
  /// std::invalid_argument as AnalyseAllan for invalid options or tau0_s.
  explicit AllanAccumulator(double tau0_s, const AllanOptions& options = {});
  /// The next segment (std::invalid_argument for a non-finite sample, naming it).
  void AddSegment(std::span<const double> samples);
  std::size_t segments() const { return lengths_.size(); }
  /// std::invalid_argument as AnalyseAllan (no segment, the longest shorter than 2 samples).
  AllanResult Finish() const;

 private:
  double tau0_s_;
  AllanOptions options_;
  std::vector<std::size_t> lengths_;  // samples per segment
  std::size_t grid_to_ = 0;           // ms_: the cluster sizes up to this
  std::vector<std::size_t> ms_;
  std::vector<double> sums_;  // per ms_: the pooled sums of squared second differences
};

/// The p-quantile of the chi-squared distribution with nu > 0 (possibly non-integer) degrees of
/// freedom, 0 < p < 1 (the regularized incomplete gamma, inverted by
/// bisection to double precision). Exposed for the tests.
double ChiSquaredQuantile(double nu, double p);

/// The per-segment edf of the overlapping Allan variance at cluster size m for n samples (see the
/// file comment), at least 1. Exposed for the tests.
double AllanEdf(std::size_t n, std::size_t m, AllanEdfModel model);

}  // namespace thermocal::models
