#include "thermal_models/hysteresis.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/core.h>

#include "thermal_models/robust_stats.h"

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// The noise sigma is taken from the soak differences when there are at least this many.
constexpr std::size_t kMinSoakPairs = 16;

/// MAD sigma / sqrt(2) of the differences (thermal_models/robust_stats.h).
double RobustSigmaOfDifferences(std::vector<double> d) {
  if (d.empty()) return 0.0;
  return MadSigmaInPlace(d) / std::numbers::sqrt2;
}

// The smallest z (to 1e-15 relative) at which std::erf returns exactly 1: beyond it a term of
// LogCdfMax is log(1) = 0 and need not be computed (the sum is the same double).
double ErfSaturation() {
  double lo = 1.0, hi = 10.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (std::erf(mid) == 1.0 ? hi : lo) = mid;
  }
  return hi;
}

/// log P(max_b |X_b| <= x) for X_b ~ N(0, s_b^2).
double LogCdfMax(std::span<const double> scales, double x) {
  static const double kErfOne = ErfSaturation();
  double s = 0.0;
  for (double sb : scales) {
    if (sb <= 0.0) continue;
    const double z = x / (sb * std::numbers::sqrt2);
    if (z >= kErfOne) continue;  // erf(z) == 1: log 1 = 0
    const double p = std::erf(z);
    if (p <= 0.0) return -std::numeric_limits<double>::infinity();
    s += std::log(p);
  }
  return s;
}

}  // namespace

BranchStats WelfordSum::Stats() const {
  BranchStats s;
  s.count = n;
  s.mean = n > 0 ? mean : 0.0;
  s.sigma = n > 1 ? std::sqrt(m2 / static_cast<double>(n - 1)) : 0.0;
  return s;
}

std::string_view BranchName(Branch b) {
  switch (b) {
    case Branch::kSoak:
      return "soak";
    case Branch::kHeating:
      return "heating";
    case Branch::kCooling:
      return "cooling";
  }
  return "soak";
}

bool HysteresisOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why) *why = msg;
    return false;
  };
  // Bins finer than 1 mdegC are below any thermometer's resolution; the ranges also keep the bin
  // index of any temperature a log can hold (|T| <= 1e4 degC) a small integer.
  if (!(bin_width_c >= 1e-3 && bin_width_c <= 1e3))
    return fail("bin_width_c = " + std::to_string(bin_width_c) + ": must be in [0.001, 1000]");
  if (!(std::abs(bin_origin_c) <= 1e4))
    return fail("bin_origin_c = " + std::to_string(bin_origin_c) + ": must be in [-1e4, 1e4]");
  if (min_branch_samples < 1) return fail("min_branch_samples = 0: must be >= 1");
  if (min_bin_samples < 1) return fail("min_bin_samples = 0: must be >= 1");
  if (!std::isfinite(min_branch_duration_s) || min_branch_duration_s < 0.0)
    return fail("min_branch_duration_s = " + std::to_string(min_branch_duration_s) +
                ": must be finite and >= 0");
  if (!(significance_level > 0.0 && significance_level < 1.0))
    return fail("significance_level = " + std::to_string(significance_level) +
                ": must be in (0, 1)");
  return true;
}

double HysteresisAnalysis::Ratio(double metric, double floor_value) const {
  if (!std::isfinite(metric) || !(floor_value > 0.0)) return kNaN;
  return metric / floor_value;
}

double MetricRatio(double num, double den) {
  if (!std::isfinite(num) || !std::isfinite(den) || den <= 0.0) return kNaN;
  return num / den;
}

HysteresisComparison CompareHysteresis(const HysteresisAnalysis& compensated,
                                       const HysteresisAnalysis& raw) {
  const SignalMetrics& c = compensated.metrics;
  const SignalMetrics& r = raw.metrics;
  const NoiseFloor& f = compensated.floor;
  HysteresisComparison out;
  out.improvement_hysteresis_max = MetricRatio(r.hysteresis_max, c.hysteresis_max);
  out.improvement_hysteresis_rms = MetricRatio(r.hysteresis_rms, c.hysteresis_rms);
  out.improvement_residual_rms = MetricRatio(r.residual_rms, c.residual_rms);
  out.improvement_sigma = MetricRatio(r.sigma, c.sigma);
  out.floor_ratio_hysteresis_max = MetricRatio(c.hysteresis_max, f.hysteresis_max);
  out.floor_ratio_hysteresis_rms = MetricRatio(c.hysteresis_rms, f.hysteresis_rms);
  out.floor_ratio_residual_rms = MetricRatio(c.residual_rms, f.residual_rms);
  out.floor_ratio_residual_peak = MetricRatio(c.residual_peak, f.residual_peak);
  out.floor_ratio_sigma = MetricRatio(c.sigma, f.sigma);
  return out;
}

double EstimateWhiteNoise(std::span<const double> residual, std::span<const Branch> branch,
                          std::size_t* pairs, bool* from_soak) {
  std::vector<double> soak, all;
  all.reserve(residual.size());
  for (std::size_t i = 1; i < residual.size(); ++i) {
    const double d = residual[i] - residual[i - 1];
    all.push_back(d);
    if (branch[i] == Branch::kSoak && branch[i - 1] == Branch::kSoak) soak.push_back(d);
  }
  const bool use_soak = soak.size() >= kMinSoakPairs;
  if (pairs) *pairs = use_soak ? soak.size() : all.size();
  if (from_soak) *from_soak = use_soak;
  return RobustSigmaOfDifferences(use_soak ? std::move(soak) : std::move(all));
}

double ExpectedMaxAbsNormal(std::span<const double> scales) {
  double smax = 0.0;
  for (double s : scales) smax = std::max(smax, s);
  if (smax <= 0.0) return 0.0;
  // E[M] = int_0^inf (1 - F(x)) dx, F = prod erf(x / (s_b sqrt 2)), an integrand that falls
  // smoothly from 1 to 0. Below x0, where log F < -40, it is exactly 1 in double (F < 5e-18):
  // that part is x0 (found by bisection on log F, which grows with x). Beyond x1 = z1 sqrt 2 smax,
  // z1 the smallest z with erf(z) == 1, every erf is exactly 1 and the integrand exactly 0. On
  // [x0, x1]: Simpson's rule on nested grids (trapezoid sums halved each level, only the new
  // midpoints evaluated; Simpson = (4 T_2n - T_n) / 3), stopped when two successive values of the
  // whole integral agree to 1e-12 relative (at least 128 intervals, at most 16384). Each point
  // costs B erf and log calls: 125 bins take ~4x fewer than the fixed 4000 intervals on [0, 12
  // smax] used before, for the same value to 1e-13 (tests/hysteresis_test.cc checks the
  // analytic one- and two-scale cases).
  static const double kErfOne = ErfSaturation();
  constexpr double kLogCdfOne = -40.0;
  const double x1 = kErfOne * std::numbers::sqrt2 * smax;
  double x0 = 0.0, hi = x1;  // log F(0) = -inf, log F(x1) = 0
  for (int it = 0; it < 60 && hi - x0 > 1e-3 * smax; ++it) {
    const double mid = 0.5 * (x0 + hi);
    (LogCdfMax(scales, mid) < kLogCdfOne ? x0 : hi) = mid;
  }
  auto integrand = [&](double x) { return 1.0 - std::exp(LogCdfMax(scales, x)); };
  constexpr int kFirstIntervals = 128, kMaxIntervals = 16384;
  constexpr double kRelTol = 1e-12;
  int n = kFirstIntervals;
  double h = (x1 - x0) / n;
  double trap = 0.5 * (integrand(x0) + integrand(x1));
  for (int i = 1; i < n; ++i) trap += integrand(x0 + i * h);
  trap *= h;  // T_n
  double simpson = std::numeric_limits<double>::quiet_NaN();
  while (n < kMaxIntervals) {
    double mid = 0.0;  // T_2n = T_n / 2 + h/2 * sum f(new midpoints)
    for (int i = 0; i < n; ++i) mid += integrand(x0 + (i + 0.5) * h);
    const double trap2 = 0.5 * trap + 0.5 * h * mid;
    const double next = (4.0 * trap2 - trap) / 3.0;
    n *= 2;
    h *= 0.5;
    trap = trap2;
    const bool converged = std::abs(next - simpson) <= kRelTol * (x0 + std::abs(next));
    simpson = next;
    if (converged) break;
  }
  return x0 + simpson;
}

double QuantileMaxAbsNormal(std::span<const double> scales, double q) {
  if (!(q > 0.0 && q < 1.0))
    throw std::invalid_argument("QuantileMaxAbsNormal: q must be in (0, 1)");
  double smax = 0.0;
  for (double s : scales) smax = std::max(smax, s);
  if (smax <= 0.0) return 0.0;
  const double target = std::log(q);
  double lo = 0.0, hi = smax;
  while (LogCdfMax(scales, hi) < target) hi *= 2.0;
  for (int it = 0; it < 100 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (LogCdfMax(scales, mid) < target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

namespace {

// QuantileMaxAbsNormal of `count` unit scales: P(max |X_b| <= x) = erf(x / sqrt 2)^count, so the
// q point solves erf(x / sqrt 2) = q^(1/count); bisection on one erf per step (the general
// function costs `count` erf and log calls per step).
double QuantileMaxAbsStandardNormal(std::size_t count, double q) {
  const double target = std::pow(q, 1.0 / static_cast<double>(count));
  double lo = 0.0, hi = 1.0;
  while (std::erf(hi / std::numbers::sqrt2) < target) hi *= 2.0;
  for (int it = 0; it < 100 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (std::erf(mid / std::numbers::sqrt2) < target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

void CheckSizes(std::span<const double> residual, std::span<const double> temp_c,
                std::span<const Branch> branch, std::span<const double> time_s) {
  if (residual.size() != temp_c.size() || residual.size() != branch.size() ||
      residual.size() != time_s.size())
    throw std::invalid_argument(
        "AnalyseHysteresis: residual, temperature, branch and time sizes differ (" +
        std::to_string(residual.size()) + ", " + std::to_string(temp_c.size()) + ", " +
        std::to_string(branch.size()) + ", " + std::to_string(time_s.size()) + ")");
}

/// Why a bin with enough of neither/either branch is not counted ("" when it is).
std::string NotCountedReason(const BranchStats& h, const BranchStats& c,
                             const HysteresisOptions& o) {
  if (h.count == 0 && c.count == 0) return "no ramp samples";
  if (h.count == 0) return "no heating samples";
  if (c.count == 0) return "no cooling samples";
  std::string why;
  auto check = [&](const char* name, const BranchStats& b) {
    if (b.count >= o.min_branch_samples && b.duration_s >= o.min_branch_duration_s) return;
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s%s: %zu samples, %.4g s (needs %zu samples and %.4g s)",
                  why.empty() ? "" : "; ", name, b.count, b.duration_s, o.min_branch_samples,
                  o.min_branch_duration_s);
    why += buf;
  };
  check("heating", h);
  check("cooling", c);
  return why;
}

// One bin's edges, branch statistics and durations, D_b, s_b, z_b and why it is not counted.
template <class Sums>
HysteresisBin MakeBin(long k, const Sums& b, double sigma, double period_s,
                      const HysteresisOptions& options) {
  HysteresisBin bin;
  bin.index = k;
  bin.lo_c = options.bin_origin_c + static_cast<double>(k) * options.bin_width_c;
  bin.hi_c = bin.lo_c + options.bin_width_c;
  bin.centre_c = 0.5 * (bin.lo_c + bin.hi_c);
  bin.mean_temp_c = b.temp_sum / static_cast<double>(b.all.n);
  bin.heating = b.h.Stats();
  bin.cooling = b.c.Stats();
  bin.soak = b.s.Stats();
  bin.all = b.all.Stats();
  for (BranchStats* st : {&bin.heating, &bin.cooling, &bin.soak, &bin.all})
    st->duration_s = static_cast<double>(st->count) * period_s;
  if (b.h.n > 0 && b.c.n > 0) {
    bin.has_both_branches = true;
    bin.hysteresis = std::abs(bin.heating.mean - bin.cooling.mean);
    bin.hysteresis_sd =
        sigma * std::sqrt(1.0 / static_cast<double>(b.h.n) + 1.0 / static_cast<double>(b.c.n));
    bin.significance = bin.hysteresis_sd > 0.0 ? bin.hysteresis / bin.hysteresis_sd : kNaN;
  }
  bin.not_counted_reason = NotCountedReason(bin.heating, bin.cooling, options);
  return bin;
}

// hysteresis_max / _rms / _max_significant, the significance of every counted bin and the noise
// floors of the hysteresis metrics; `scales` are the counted bins' s_b.
void HysteresisMetrics(const std::vector<double>& hyst_scales, const HysteresisOptions& options,
                       HysteresisAnalysis* a) {
  HysteresisAnalysis& out = *a;
  SignalMetrics& m = out.metrics;
  NoiseFloor& fl = out.floor;
  out.hysteresis_bins = hyst_scales.size();
  m.hysteresis_max_significant_temp_c = kNaN;
  if (hyst_scales.empty()) {
    m.hysteresis_max = m.hysteresis_rms = m.hysteresis_max_temp_c = kNaN;
    m.hysteresis_max_significance = m.hysteresis_max_significant = kNaN;
    out.significance_threshold = kNaN;
    fl.hysteresis_max = fl.hysteresis_max_p95 = fl.hysteresis_rms = kNaN;
  } else {
    // z_c: the (1 - level) point of the maximum of B_h standard half-normals.
    out.significance_threshold =
        QuantileMaxAbsStandardNormal(hyst_scales.size(), 1.0 - options.significance_level);
    double sum2 = 0.0, scale2 = 0.0;
    m.hysteresis_max = -1.0;
    m.hysteresis_max_significant = 0.0;
    for (HysteresisBin& b : out.bins) {
      if (!b.has_hysteresis) continue;
      sum2 += b.hysteresis * b.hysteresis;
      if (b.hysteresis > m.hysteresis_max) {
        m.hysteresis_max = b.hysteresis;
        m.hysteresis_max_temp_c = b.centre_c;
        m.hysteresis_max_significance = b.significance;
      }
      // A noiseless signal (s_b = 0) makes every non-zero difference significant.
      b.significant =
          b.hysteresis_sd > 0.0 ? b.significance >= out.significance_threshold : b.hysteresis > 0.0;
      if (!b.significant) continue;
      ++out.significant_bins;
      if (b.hysteresis > m.hysteresis_max_significant) {
        m.hysteresis_max_significant = b.hysteresis;
        m.hysteresis_max_significant_temp_c = b.centre_c;
      }
    }
    for (double s : hyst_scales) scale2 += s * s;
    const double nb = static_cast<double>(hyst_scales.size());
    m.hysteresis_rms = std::sqrt(sum2 / nb);
    fl.hysteresis_rms = std::sqrt(scale2 / nb);
    fl.hysteresis_max = ExpectedMaxAbsNormal(hyst_scales);
    fl.hysteresis_max_p95 = QuantileMaxAbsNormal(hyst_scales, 0.95);
  }
}

// residual_rms / _peak, the bins' deviations and their noise floors; `resid_var` are the
// residual bins' v_b.
void ResidualMetrics(const std::vector<double>& resid_var, HysteresisAnalysis* a) {
  HysteresisAnalysis& out = *a;
  SignalMetrics& m = out.metrics;
  NoiseFloor& fl = out.floor;
  out.residual_bins = resid_var.size();
  if (resid_var.empty()) {
    m.residual_rms = m.residual_peak = m.residual_peak_temp_c = kNaN;
    fl.residual_rms = fl.residual_peak = kNaN;
  } else {
    double mbar = 0.0;
    for (const HysteresisBin& b : out.bins)
      if (b.in_residual) mbar += b.all.mean;
    const double nb = static_cast<double>(resid_var.size());
    mbar /= nb;
    double sum2 = 0.0;
    m.residual_peak = -1.0;
    for (HysteresisBin& b : out.bins) {
      if (!b.in_residual) continue;
      b.deviation = b.all.mean - mbar;
      sum2 += b.deviation * b.deviation;
      if (std::abs(b.deviation) > m.residual_peak) {
        m.residual_peak = std::abs(b.deviation);
        m.residual_peak_temp_c = b.centre_c;
      }
    }
    m.residual_rms = std::sqrt(sum2 / nb);
    double vsum = 0.0;
    for (double v : resid_var) vsum += v;
    fl.residual_rms = std::sqrt((1.0 - 1.0 / nb) * vsum / nb);
    std::vector<double> u;
    u.reserve(resid_var.size());
    for (double v : resid_var)
      u.push_back(std::sqrt(std::max(0.0, v * (1.0 - 2.0 / nb) + vsum / (nb * nb))));
    fl.residual_peak = ExpectedMaxAbsNormal(u);
  }
}

}  // namespace

HysteresisAccumulator::HysteresisAccumulator(const HysteresisOptions& options,
                                             const HysteresisSampling& sampling)
    : options_(options),
      sampling_(sampling),
      soak_diffs_(sampling.cap),
      all_diffs_(sampling.cap),
      steps_(sampling.cap) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("HysteresisOptions: " + why);
}

// One checked row of bin k (Add's loop body; AddPair runs it for two accumulators side by side).
inline void HysteresisAccumulator::Row(long k, double r, double temp_c, Branch branch, double t,
                                       std::size_t i) {
  if (!last_bin_ || k != last_k_) {  // consecutive rows mostly share a bin
    last_bin_ = &bins_[k];
    last_k_ = k;
  }
  BinSums& b = *last_bin_;
  b.all.Add(r);
  b.temp_sum += temp_c;
  total_.Add(r);
  switch (branch) {
    case Branch::kHeating:
      b.h.Add(r);
      ++heating_;
      break;
    case Branch::kCooling:
      b.c.Add(r);
      ++cooling_;
      break;
    case Branch::kSoak:
      b.s.Add(r);
      ++soak_;
      break;
  }
  if (i > 0) {
    if (sampling_.estimate_noise) {  // EstimateWhiteNoise's differences
      const double d = r - last_residual_;
      all_diffs_.Add(d);
      if (branch == Branch::kSoak && last_branch_ == Branch::kSoak) soak_diffs_.Add(d);
    }
    if (sampling_.measure_period && t > last_time_) steps_.Add(t - last_time_);
  }
  last_residual_ = r;
  last_time_ = t;
  last_branch_ = branch;
}

// The bin of a temperature; nullopt beyond what a long holds exactly (and NaN).
std::optional<long> HysteresisAccumulator::Bin(double temp_c) const {
  const double kd = std::floor((temp_c - options_.bin_origin_c) / options_.bin_width_c);
  if (!(std::abs(kd) <= 1e15)) return std::nullopt;
  return static_cast<long>(kd);
}

void HysteresisAccumulator::Add(std::span<const double> residual, std::span<const double> temp_c,
                                std::span<const Branch> branch, std::span<const double> time_s) {
  CheckSizes(residual, temp_c, branch, time_s);
  for (std::size_t j = 0; j < residual.size(); ++j) {
    const std::size_t i = samples_ + j;  // in the whole stream
    const double r = residual[j], t = time_s[j];
    if (!std::isfinite(r) || !std::isfinite(temp_c[j]) || !std::isfinite(t))
      throw std::invalid_argument("AnalyseHysteresis: non-finite value at sample " +
                                  std::to_string(i));
    if (i > 0 && t < last_time_)
      throw std::invalid_argument("AnalyseHysteresis: time decreases at sample " +
                                  std::to_string(i));
    const std::optional<long> k = Bin(temp_c[j]);
    if (!k)
      throw std::invalid_argument(fmt::format(
          "AnalyseHysteresis: temperature {} degC is out of the bins' range", temp_c[j]));
    Row(*k, r, temp_c[j], branch[j], t, i);
  }
  samples_ += residual.size();
}

void HysteresisAccumulator::AddPair(HysteresisAccumulator& a, std::span<const double> residual_a,
                                    HysteresisAccumulator& b, std::span<const double> residual_b,
                                    std::span<const double> temp_c, std::span<const Branch> branch,
                                    std::span<const double> time_s) {
  // The rows checked and their bins found once, for both; anything Add would refuse (or two
  // accumulators that do not share their rows and bins) goes through Add, for its message.
  const std::size_t n = residual_a.size();
  bool paired = &a != &b && residual_b.size() == n && temp_c.size() == n && branch.size() == n &&
                time_s.size() == n && a.samples_ == b.samples_ &&
                a.options_.bin_origin_c == b.options_.bin_origin_c &&
                a.options_.bin_width_c == b.options_.bin_width_c &&
                (a.samples_ == 0 || a.last_time_ == b.last_time_);
  std::vector<long>& keys = a.keys_;
  keys.resize(paired ? n : 0);
  double last_t = a.last_time_;
  for (std::size_t j = 0; j < n && paired; ++j) {
    const double t = time_s[j];
    const std::optional<long> k = a.Bin(temp_c[j]);
    paired = std::isfinite(residual_a[j]) && std::isfinite(residual_b[j]) &&
             std::isfinite(temp_c[j]) && std::isfinite(t) && !(a.samples_ + j > 0 && t < last_t) &&
             k.has_value();
    if (paired) keys[j] = *k;
    last_t = t;
  }
  if (!paired) {
    a.Add(residual_a, temp_c, branch, time_s);
    b.Add(residual_b, temp_c, branch, time_s);
    return;
  }
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t i = a.samples_ + j;
    a.Row(keys[j], residual_a[j], temp_c[j], branch[j], time_s[j], i);
    b.Row(keys[j], residual_b[j], temp_c[j], branch[j], time_s[j], i);
  }
  a.samples_ += n;
  b.samples_ += n;
}

HysteresisAnalysis HysteresisAccumulator::Finish(std::optional<double> noise_sigma,
                                                 std::optional<double> sample_period_s) {
  if (samples_ < 2) throw std::invalid_argument("AnalyseHysteresis: at least 2 samples are needed");
  if ((!noise_sigma && !sampling_.estimate_noise) ||
      (!sample_period_s && !sampling_.measure_period))
    throw std::invalid_argument(
        "HysteresisAccumulator::Finish: the noise sigma or sample period was neither held nor "
        "given");
  HysteresisAnalysis out;
  out.samples = samples_;
  out.heating_samples = heating_;
  out.cooling_samples = cooling_;
  out.soak_samples = soak_;
  out.sample_period_s = sample_period_s           ? *sample_period_s
                        : steps_.values().empty() ? 0.0
                                                  : MedianInPlace(steps_.values());

  // Noise (EstimateWhiteNoise on the held differences).
  NoiseFloor& fl = out.floor;
  if (noise_sigma) {
    fl.noise_sigma = *noise_sigma;
    fl.noise_method = "given";
  } else {
    const bool from_soak = soak_diffs_.seen() >= kMinSoakPairs;
    StridedSample& d = from_soak ? soak_diffs_ : all_diffs_;
    fl.noise_pairs = d.seen();
    fl.noise_sigma = RobustSigmaOfDifferences(std::move(d.values()));
    fl.noise_method = from_soak ? "soak first differences (MAD)" : "all first differences (MAD)";
  }
  const double sigma = fl.noise_sigma;
  fl.sigma = sigma;

  // Bins.
  std::vector<double> hyst_scales, resid_var;
  for (const auto& [k, b] : bins_) {
    HysteresisBin bin = MakeBin(k, b, sigma, out.sample_period_s, options_);
    if (bin.not_counted_reason.empty()) {
      bin.has_hysteresis = true;
      bin.hysteresis_floor = std::sqrt(2.0 / std::numbers::pi) * bin.hysteresis_sd;
      hyst_scales.push_back(bin.hysteresis_sd);
    } else if (bin.has_both_branches) {
      ++out.thin_bins;
    }
    if (b.all.n >= options_.min_bin_samples) {
      bin.in_residual = true;
      resid_var.push_back(sigma * sigma / static_cast<double>(b.all.n));
    }
    out.bins.push_back(bin);
  }

  // Metrics.
  out.metrics.mean = total_.Stats().mean;
  out.metrics.sigma = total_.Stats().sigma;
  HysteresisMetrics(hyst_scales, options_, &out);
  ResidualMetrics(resid_var, &out);
  return out;
}

HysteresisAnalysis AnalyseHysteresis(std::span<const double> residual,
                                     std::span<const double> temp_c, std::span<const Branch> branch,
                                     std::span<const double> time_s,
                                     const HysteresisOptions& options,
                                     std::optional<double> noise_sigma) {
  HysteresisSampling sampling;
  sampling.estimate_noise = !noise_sigma;
  HysteresisAccumulator acc(options, sampling);
  CheckSizes(residual, temp_c, branch, time_s);
  if (residual.size() < 2)
    throw std::invalid_argument("AnalyseHysteresis: at least 2 samples are needed");
  acc.Add(residual, temp_c, branch, time_s);
  return acc.Finish(noise_sigma);
}

Repeatability AnalyseRepeatability(std::span<const HysteresisAnalysis* const> runs) {
  Repeatability rep;
  rep.runs = runs.size();
  rep.spread_rms = rep.spread_max = rep.spread_max_temp_c = rep.spread_rms_floor = kNaN;
  rep.offset_spread = kNaN;
  const std::size_t L = runs.size();
  struct Cell {
    double centre_c = 0.0;
    std::vector<std::optional<double>> means;
    std::vector<double> vars;
  };
  std::map<long, Cell> cells;
  for (std::size_t i = 0; i < L; ++i) {
    const HysteresisAnalysis& a = *runs[i];
    const double s2 = a.floor.noise_sigma * a.floor.noise_sigma;
    for (const HysteresisBin& b : a.bins) {
      if (!b.in_residual) continue;
      Cell& c = cells[b.index];
      if (c.means.empty()) c.means.assign(L, std::nullopt);
      c.centre_c = b.centre_c;
      c.means[i] = b.all.mean;
      c.vars.push_back(s2 / static_cast<double>(b.all.count));
    }
  }
  double s2_sum = 0.0, floor2_sum = 0.0;
  std::vector<double> offsets(L, 0.0);
  for (const auto& [k, c] : cells) {
    WelfordSum acc;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& v : c.means)
      if (v) {
        acc.Add(*v);
        lo = std::min(lo, *v);
        hi = std::max(hi, *v);
      }
    if (acc.n < 2) continue;
    RepeatabilityBin rb;
    rb.index = k;
    rb.centre_c = c.centre_c;
    rb.run_means = c.means;
    rb.runs = acc.n;
    rb.spread_sigma = acc.Stats().sigma;
    rb.range = hi - lo;
    double vmean = 0.0;
    for (double v : c.vars) vmean += v;
    vmean /= static_cast<double>(c.vars.size());
    rb.floor_sigma = std::sqrt(vmean);
    s2_sum += rb.spread_sigma * rb.spread_sigma;
    floor2_sum += vmean;
    if (std::isnan(rep.spread_max) || rb.range > rep.spread_max) {
      rep.spread_max = rb.range;
      rep.spread_max_temp_c = rb.centre_c;
    }
    if (acc.n == L) {
      ++rep.common_bins;
      for (std::size_t i = 0; i < L; ++i) offsets[i] += *c.means[i];
    }
    rep.bins.push_back(std::move(rb));
  }
  if (!rep.bins.empty()) {
    const double nb = static_cast<double>(rep.bins.size());
    rep.spread_rms = std::sqrt(s2_sum / nb);
    rep.spread_rms_floor = std::sqrt(floor2_sum / nb);
  }
  if (rep.common_bins > 0 && L >= 2) {
    WelfordSum acc;
    for (double& o : offsets) {
      o /= static_cast<double>(rep.common_bins);
      acc.Add(o);
    }
    rep.run_offsets = offsets;
    rep.offset_spread = acc.Stats().sigma;
  }
  return rep;
}

}  // namespace thermocal::models
