#pragma once
/// \file hysteresis.h
/// \brief Hysteresis and systematic-residual metrics of a (compensated or raw) sensor signal,
/// binned by temperature and split by branch (heating / cooling / soak), with their noise floors.
///
/// Pure maths on arrays (no file I/O). Used by `thermocal validate` (src/validator.h) on the
/// residual raw - offset(T, dT/dt) and on the raw signal.
///
/// ## Definitions (per channel and log)
/// Bins: \f$[T_0 + k w, T_0 + (k+1) w)\f$ with width \f$w\f$ (default 2 degC) on a fixed grid
/// (origin \f$T_0\f$ = 0 degC), so that bins of different runs match by index k.
/// In bin b, for branch \f$\beta \in \{h, c, s\}\f$ (heating, cooling, soak): count
/// \f$n_{b\beta}\f$, mean \f$m_{b\beta}\f$, standard deviation; over all samples of the bin:
/// \f$N_b\f$, \f$m_b\f$.
/// - hysteresis per bin \f$D_b = |m_{bh} - m_{bc}|\f$. A bin is COUNTED (enters the hysteresis
///   metrics; B_h such bins) only when each branch has at least min_branch_samples samples AND
///   min_branch_duration_s of data there (duration = samples x the median sample period).
///   Thin bins (a branch grazing the bin at a ramp's end, 15 samples = 1.5 s at 10 Hz against
///   600 of the other branch) are listed with their counts, durations, D_b and the reason, but
///   not counted: their mean is a second of data taken at a ramp corner, where the structure has
///   not settled into the ramp (its lag behind the thermometer, tens of seconds), and its
///   standard error is dominated by the thin branch. Defaults: 30 samples and 30 s per branch
///   (a 2 degC bin takes 120 s at 1 degC/min and 30 s at 4 degC/min, so every steady ramp up to
///   4 degC/min is counted; 30 samples make the bin mean's error sigma/sqrt(30) and its normal
///   approximation sound even with rare spikes).
///   \f$\mathrm{hysteresis\_max} = \max_b D_b\f$ over the counted bins (the plain maximum),
///   \f$\mathrm{hysteresis\_rms} = \sqrt{\frac{1}{B_h}\sum_b D_b^2}\f$;
/// - significance per bin: \f$z_b = D_b / s_b\f$ with \f$s_b = \sigma\sqrt{1/n_{bh} +
///   1/n_{bc}}\f$ the standard deviation of \f$m_{bh} - m_{bc}\f$ under white noise (below). A
///   counted bin is SIGNIFICANT when \f$z_b \ge z_c\f$, the (1 - significance_level) point (95 %
///   by default) of the maximum of B_h independent standard half-normals (QuantileMaxAbsNormal of
///   B_h unit scales: 1.96 for one bin, about 3.0 for 20, 3.2 for 40): on pure white noise no bin
///   of the run is called significant with probability 1 - significance_level (a family-wise
///   level, so that the number of bins does not manufacture detections). WARNING: under
///   correlated noise s_b is optimistic (see the noise floor below) and z_b too large;
/// - the significance-aware maximum \f$\mathrm{hysteresis\_max\_significant} = \max D_b\f$
///   over the significant bins, 0 when no bin is significant (NaN when no bin is counted). It is
///   what verdicts should limit: it equals hysteresis_max whenever the largest hysteresis
///   stands out of its own noise, and it does not let a noisy bin (large D_b, larger s_b) fail a
///   spec. Its noise floor: on pure white noise it is 0 in 95 % of runs (by the choice of
///   \f$z_c\f$); a real hysteresis H in a bin is reported once \f$H \gtrsim z_c s_b\f$;
/// - systematic residual: over the B bins with at least min_bin_samples samples,
///   \f$\bar m = \frac1B \sum_b m_b\f$ (uniform in temperature),
///   \f$\mathrm{residual\_rms} = \sqrt{\frac1B \sum_b (m_b - \bar m)^2}\f$,
///   \f$\mathrm{residual\_peak} = \max_b |m_b - \bar m|\f$;
/// - sigma: standard deviation of all samples (sigma before/after compensation when applied to the
///   raw and the compensated signal).
///
/// ## Noise floor (the value each metric takes on pure white noise of the same sampling)
/// White-noise sigma \f$\sigma\f$ from the soak samples: \f$\hat\sigma = 1.4826\,
/// \mathrm{MAD}(\Delta r) / \sqrt 2\f$ over first differences \f$\Delta r_i = r_i - r_{i-1}\f$ of
/// consecutive soak samples (all samples when fewer than 16 soak pairs). Why first differences: the
/// difference of two white samples has variance \f$2\sigma^2\f$, while a thermal signal varying on
/// minute time scales contributes \f$(\dot r\,\Delta t)^2\f$, negligible at the sample rate; the
/// within-bin sigma would instead include the offset's slope across the bin
/// (\f$\approx |b'| w / \sqrt{12}\f$) on the raw signal. Why the MAD: rare spikes (50 sigma) would
/// inflate a plain RMS. WARNING: correlated noise (flicker, bias random walk, a low-pass filter in
/// the sensor) makes bin means scatter more than \f$\sigma/\sqrt n\f$; the floor is then
/// optimistic and ratios above 1 may be noise, not hysteresis.
///
/// Under pure white noise, \f$m_{bh} - m_{bc} \sim N(0, s_b^2)\f$ with
/// \f$s_b^2 = \sigma^2 (1/n_{bh} + 1/n_{bc})\f$, so \f$D_b\f$ is half-normal with
/// \f$E[D_b] = \sqrt{2/\pi}\, s_b\f$ (the per-bin floor, HysteresisBin::hysteresis_floor).
/// - hysteresis_rms floor \f$= \sqrt{\frac{1}{B_h}\sum_b s_b^2}\f$ (exactly
/// \f$\sqrt{E[\mathrm{rms}^2]}\f$);
/// - hysteresis_max floor \f$= E[\max_b D_b] = \int_0^\infty \big(1 - \prod_b
///   \mathrm{erf}(x / (s_b\sqrt 2))\big)\,dx\f$ (bins independent), by quadrature; its 95 % point
///   solves \f$\prod_b \mathrm{erf}(x/(s_b\sqrt2)) = 0.95\f$. One bin gives \f$\sqrt{2/\pi}\,s\f$.
/// - residual: \f$m_b \sim N(\mu, v_b)\f$, \f$v_b = \sigma^2/N_b\f$;
///   \f$\mathrm{Var}(m_b - \bar m) = u_b = v_b (1 - 2/B) + \frac{1}{B^2}\sum_k v_k\f$ and
///   \f$E[\sum_b (m_b - \bar m)^2] = (1 - 1/B) \sum_b v_b\f$: residual_rms floor
///   \f$= \sqrt{(1 - 1/B)\,\overline{v}}\f$; residual_peak floor = the expected maximum of
///   \f$|N(0, u_b)|\f$ by the integral above (the deviations are weakly correlated, -1/(B-1); the
///   independence approximation is checked by Monte Carlo in tests/hysteresis_test.cc);
/// - sigma floor = \f$\hat\sigma\f$.
/// The ratio metric / floor is about 1 for a signal at its noise floor (hysteresis_rms^2/floor^2
/// is chi^2_B/B distributed for equal s_b: 1 +- sqrt(2/B)).
///
/// ## Repeatability (several runs of one unit)
/// For every bin present (>= min_bin_samples) in at least two runs: the sample standard deviation
/// \f$S_b\f$ and the range (max - min) of the runs' bin means. spread_rms =
/// \f$\sqrt{\overline{S_b^2}}\f$, spread_max = the largest range; offsets per run = mean of its bin
/// means over the bins common to ALL runs (the turn-on offset after compensation), offset_spread =
/// their sample standard deviation. Floor of spread_rms: \f$E[S_b^2] = \frac1L\sum_i v_{ib}\f$ for
/// independent runs with the same mean, so floor = \f$\sqrt{\overline{\frac1L \sum_i v_{ib}}}\f$.
/// A turn-on shift of Delta between two runs gives range Delta and S_b = Delta/sqrt 2 per bin.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "thermal_models/offset_fit.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::models {

/// Branch labels are models::Branch of thermal_models/offset_fit.h (heating / cooling / soak, the
/// same labels the fitter uses).
std::string_view BranchName(Branch b);  ///< "soak", "heating", "cooling"

struct HysteresisOptions {
  double bin_width_c = 2.0;   ///< w [degC], finite, > 0
  double bin_origin_c = 0.0;  ///< T_0 [degC], finite
  /// A branch enters the hysteresis of a bin only with at least this many samples there (>= 1)
  /// ...
  std::size_t min_branch_samples = 30;
  /// ... and at least this much time there [s] (>= 0): samples x the median sample period.
  double min_branch_duration_s = 30.0;
  /// Family-wise level of the per-bin significance test (see the file comment), in (0, 1).
  double significance_level = 0.05;
  /// A bin enters the systematic residual only with at least this many samples (>= 1).
  std::size_t min_bin_samples = 5;
  /// False with the reason (field, value, rule) in *why.
  bool IsValid(std::string* why) const;
};

struct BranchStats {
  std::size_t count = 0;
  double duration_s = 0.0;  ///< count x the median sample period [s]
  double mean = 0.0;        ///< [U]; 0 when count == 0
  double sigma = 0.0;       ///< sample standard deviation [U]; 0 when count < 2
};

struct HysteresisBin {
  long index = 0;                 ///< k: the bin is [origin + k w, origin + (k+1) w)
  double lo_c = 0.0, hi_c = 0.0;  ///< bin edges [degC]
  double centre_c = 0.0;          ///< (lo + hi) / 2
  double mean_temp_c = 0.0;       ///< mean temperature of the samples in the bin
  BranchStats heating, cooling, soak, all;
  /// Counted: both branches have >= min_branch_samples and >= min_branch_duration_s.
  bool has_hysteresis = false;
  /// Both branches have samples in the bin (counted or thin): D_b, s_b and z_b are defined.
  bool has_both_branches = false;
  std::string not_counted_reason;  ///< why a bin is not counted ("" when counted)
  double hysteresis = 0.0;         ///< D_b = |mean_h - mean_c| (when has_both_branches)
  double hysteresis_sd = 0.0;      ///< s_b = sigma sqrt(1/n_h + 1/n_c) (when has_both_branches)
  double significance = 0.0;       ///< z_b = D_b / s_b (when has_both_branches; NaN if s_b = 0)
  bool significant = false;        ///< counted and z_b >= the threshold z_c
  double hysteresis_floor = 0.0;   ///< E[D_b] = sqrt(2/pi) s_b (when has_hysteresis)
  bool in_residual = false;        ///< all.count >= min_bin_samples
  double deviation = 0.0;          ///< m_b - mean over bins of m_b (when in_residual)
};

/// The scalar metrics of one signal; NaN where not measurable (e.g. no bin with both branches).
struct SignalMetrics {
  double hysteresis_max = 0.0;
  double hysteresis_rms = 0.0;
  double hysteresis_max_temp_c = 0.0;        ///< bin centre where the maximum is
  double hysteresis_max_significance = 0.0;  ///< z_b of that bin
  /// Largest D_b over the significant bins; 0 when none is, NaN when no bin is counted.
  double hysteresis_max_significant = 0.0;
  double hysteresis_max_significant_temp_c = 0.0;  ///< its bin centre (NaN when none)
  double residual_rms = 0.0;
  double residual_peak = 0.0;
  double residual_peak_temp_c = 0.0;
  double sigma = 0.0;  ///< standard deviation of all samples
  double mean = 0.0;   ///< mean of all samples
};

/// Expected values of the metrics under pure white noise (see the file comment).
struct NoiseFloor {
  double noise_sigma = 0.0;     ///< white-noise sigma estimate [U]
  std::string noise_method;     ///< "soak first differences (MAD)" or "all first differences (MAD)"
  std::size_t noise_pairs = 0;  ///< first differences used
  double hysteresis_max = 0.0;  ///< E[max D_b]
  double hysteresis_max_p95 = 0.0;  ///< 95 % point of max D_b
  double hysteresis_rms = 0.0;
  double residual_rms = 0.0;
  double residual_peak = 0.0;
  double sigma = 0.0;  ///< = noise_sigma
};

struct HysteresisAnalysis {
  std::vector<HysteresisBin> bins;  ///< non-empty bins, ascending temperature
  SignalMetrics metrics;
  NoiseFloor floor;
  std::size_t hysteresis_bins = 0;  ///< B_h (counted)
  std::size_t thin_bins = 0;        ///< bins with both branches that are not counted
  std::size_t significant_bins = 0;
  double significance_threshold = 0.0;  ///< z_c (NaN when no bin is counted)
  double sample_period_s = 0.0;         ///< median time step, the unit of the durations
  std::size_t residual_bins = 0;        ///< B
  std::size_t samples = 0, heating_samples = 0, cooling_samples = 0, soak_samples = 0;
  /// metric / floor (NaN when the floor is 0 or the metric not measurable).
  double Ratio(double metric, double floor) const;
};

/// Analyses one signal. `residual`, `temp_c`, `branch` and `time_s` have equal sizes (>= 2) and
/// finite values, time increasing (else std::invalid_argument naming the first bad index).
/// `noise_sigma`, when given, replaces the estimate (e.g. the compensated signal's estimate reused
/// for the raw signal, whose first differences are the same up to the offset's tiny change per
/// sample).
HysteresisAnalysis AnalyseHysteresis(std::span<const double> residual,
                                     std::span<const double> temp_c, std::span<const Branch> branch,
                                     std::span<const double> time_s,
                                     const HysteresisOptions& options,
                                     std::optional<double> noise_sigma = std::nullopt);

/// Welford's running mean and sum of squared deviations (the bins' statistics, in row order).
struct WelfordSum {
  std::size_t n = 0;
  double mean = 0.0, m2 = 0.0;
  void Add(double x) {
    ++n;
    const double d = x - mean;
    mean += d / static_cast<double>(n);
    m2 += d * (x - mean);
  }
  BranchStats Stats() const;  ///< count, mean, sample sigma (duration 0)
};

/// What a HysteresisAccumulator holds for the estimates taken after the rows (StridedSample of
/// thermal_models/robust_stats.h): the first differences of the noise sigma (none when the sigma
/// will be given to Finish), the time steps of the sample period (none when it will be given).
struct HysteresisSampling {
  /// The most first differences (of each kind: soak, all) and time steps held; with no more than
  /// that, Finish gives AnalyseHysteresis' result bit for bit. Beyond, the estimates are those of
  /// the evenly thinned sample of n' >= cap / 2 of the n values (robust_stats.h): the MAD sigma's
  /// relative standard error against the full sample's is about 1.17 sqrt(1/n' - 1/n) for
  /// Gaussian differences (at most 0.16 % at cap = 2^20).
  std::size_t cap = std::numeric_limits<std::size_t>::max();
  bool estimate_noise = true;
  bool measure_period = true;
};

/// AnalyseHysteresis of rows given in consecutive pieces (a log streamed: src/validate_stream.h):
/// the bins' accumulators (Welford, in row order: the same doubles however the rows are cut), the
/// first differences across the pieces, the checks of AnalyseHysteresis with the row index in the
/// whole stream. AnalyseHysteresis is one Add of every row and Finish.
class HysteresisAccumulator {
 public:
  /// Throws std::invalid_argument for invalid options.
  explicit HysteresisAccumulator(const HysteresisOptions& options,
                                 const HysteresisSampling& sampling = {});
  HysteresisAccumulator(const HysteresisAccumulator&) = delete;  // holds a pointer into bins_
  HysteresisAccumulator& operator=(const HysteresisAccumulator&) = delete;
  HysteresisAccumulator(HysteresisAccumulator&&) = default;
  HysteresisAccumulator& operator=(HysteresisAccumulator&&) = default;
  /// The next rows (equal sizes, finite values, time not decreasing from the previous rows);
  /// std::invalid_argument as AnalyseHysteresis otherwise.
  void Add(std::span<const double> residual, std::span<const double> temp_c,
           std::span<const Branch> branch, std::span<const double> time_s);
  /// a.Add(residual_a, ...) then b.Add(residual_b, ...) of the same rows (validate's compensated
  /// residual and raw signal of a channel), the same doubles, the same errors; when the two
  /// accumulators have the same bins and rows so far, the rows are checked and binned once and
  /// the two accumulators' sums updated side by side (their dependency chains overlap).
  static void AddPair(HysteresisAccumulator& a, std::span<const double> residual_a,
                      HysteresisAccumulator& b, std::span<const double> residual_b,
                      std::span<const double> temp_c, std::span<const Branch> branch,
                      std::span<const double> time_s);
  std::size_t samples() const { return samples_; }
  /// The analysis of every row added (at least 2, else std::invalid_argument); `noise_sigma` and
  /// `sample_period_s` replace the estimates (required when the sampling did not hold them:
  /// std::invalid_argument otherwise). Consumes the held samples: call once.
  HysteresisAnalysis Finish(std::optional<double> noise_sigma = std::nullopt,
                            std::optional<double> sample_period_s = std::nullopt);

 private:
  struct BinSums {
    WelfordSum h, c, s, all;
    double temp_sum = 0.0;
  };
  void Row(long k, double r, double temp_c, Branch branch, double t, std::size_t i);
  std::optional<long> Bin(double temp_c) const;

  HysteresisOptions options_;
  HysteresisSampling sampling_;
  std::map<long, BinSums> bins_;
  std::vector<long> keys_;       // AddPair's bins of the rows at hand
  BinSums* last_bin_ = nullptr;  // the bin of the previous row (map nodes do not move)
  long last_k_ = 0;
  WelfordSum total_;
  std::size_t samples_ = 0, heating_ = 0, cooling_ = 0, soak_ = 0;
  StridedSample soak_diffs_, all_diffs_, steps_;
  double last_residual_ = 0.0, last_time_ = 0.0;
  Branch last_branch_ = Branch::kSoak;
};

/// White-noise sigma from first differences (see the file comment). `pairs` receives the number of
/// differences used and `from_soak` whether only soak pairs were used.
double EstimateWhiteNoise(std::span<const double> residual, std::span<const Branch> branch,
                          std::size_t* pairs = nullptr, bool* from_soak = nullptr);

/// E[max_b |X_b|] for independent X_b ~ N(0, scales[b]^2) (quadrature of 1 - prod erf). 0 for an
/// empty list.
double ExpectedMaxAbsNormal(std::span<const double> scales);
/// The q-quantile (0 < q < 1) of max_b |X_b| (bisection).
double QuantileMaxAbsNormal(std::span<const double> scales, double q);

/// The compensated signal against the raw one (both analysed on the same rows): how many times the
/// compensation reduced each metric, and how far above its noise floor each compensated metric
/// still is. Every ratio is NaN when either side is not finite or the denominator is not > 0
/// (nothing measured, or a perfect signal).
struct HysteresisComparison {
  /// raw / compensated (> 1: the compensation helped).
  double improvement_hysteresis_max = 0.0;
  double improvement_hysteresis_rms = 0.0;
  double improvement_residual_rms = 0.0;
  double improvement_sigma = 0.0;
  /// compensated / its noise floor (about 1: at the noise floor).
  double floor_ratio_hysteresis_max = 0.0;
  double floor_ratio_hysteresis_rms = 0.0;
  double floor_ratio_residual_rms = 0.0;
  double floor_ratio_residual_peak = 0.0;
  double floor_ratio_sigma = 0.0;
};

/// num / den, or NaN unless both are finite and den > 0 (the ratio rule of HysteresisComparison).
double MetricRatio(double num, double den);

HysteresisComparison CompareHysteresis(const HysteresisAnalysis& compensated,
                                       const HysteresisAnalysis& raw);

/// Run-to-run repeatability of one channel over several runs' analyses (same options).
struct RepeatabilityBin {
  long index = 0;
  double centre_c = 0.0;
  std::vector<std::optional<double>> run_means;  ///< per run: bin mean, nullopt when absent
  std::size_t runs = 0;                          ///< runs present
  double spread_sigma = 0.0;                     ///< sample std of the present runs' means
  double range = 0.0;                            ///< max - min
  double floor_sigma = 0.0;                      ///< sqrt(mean_i v_ib)
};

struct Repeatability {
  std::size_t runs = 0;
  std::vector<RepeatabilityBin> bins;  ///< bins present in >= 2 runs
  double spread_rms = 0.0;             ///< NaN when no bin is shared
  double spread_max = 0.0;             ///< largest range
  double spread_max_temp_c = 0.0;
  double spread_rms_floor = 0.0;
  std::vector<double> run_offsets;  ///< per run, over the bins common to all runs
  std::size_t common_bins = 0;
  double offset_spread = 0.0;  ///< sample std of run_offsets (NaN without common bins)
};

/// `runs` are analyses of the same channel on different logs (>= 2 for meaningful numbers; with
/// one run the result has no bins and NaN metrics).
Repeatability AnalyseRepeatability(std::span<const HysteresisAnalysis* const> runs);

}  // namespace thermocal::models
