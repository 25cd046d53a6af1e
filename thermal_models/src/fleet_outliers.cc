#include "thermal_models/fleet_outliers.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "thermal_models/robust_stats.h"

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// q_p(n): the robust z (this file's statistic: upper median, Qn scale, no floor) that a unit of
// n standard normal units exceeds with probability p = 1e-3, 1e-4, 1e-5, from a Monte Carlo of
// 1e7 scores per n (scripts/tools/outlier-thresholds.cc: std::normal_distribution on
// mt19937_64, seed 1; the 1e-4 quantile from ~1000 exceedances, so to about 3 %, 1e-5 from ~100,
// to about 10 %). Every n up to 31 (odd and even n differ: for odd n the median is one of the
// values); beyond, a few n, interpolated linearly in 1/n towards the Gaussian limits.
struct ThresholdRow {
  double n, q[3];  // q for p = 1e-3, 1e-4, 1e-5
};
constexpr std::array<ThresholdRow, 34> kThresholdTable = {{
    {5, {20.06, 64.15, 190.13}}, {6, {8.31, 17.99, 36.99}}, {7, {8.75, 18.72, 39.49}},
    {8, {5.92, 10.49, 18.55}},   {9, {6.02, 10.42, 18.70}}, {10, {4.96, 7.85, 12.48}},
    {11, {5.04, 7.88, 12.59}},   {12, {4.48, 6.56, 9.37}},  {13, {4.54, 6.70, 9.54}},
    {14, {4.23, 5.94, 8.12}},    {15, {4.24, 5.91, 8.09}},  {16, {4.05, 5.56, 7.47}},
    {17, {4.04, 5.51, 7.37}},    {18, {3.92, 5.27, 6.95}},  {19, {3.92, 5.24, 6.74}},
    {20, {3.84, 5.05, 6.41}},    {21, {3.82, 5.05, 6.52}},  {22, {3.76, 4.87, 6.20}},
    {23, {3.74, 4.87, 6.24}},    {24, {3.70, 4.81, 5.91}},  {25, {3.68, 4.73, 5.84}},
    {26, {3.65, 4.64, 5.77}},    {27, {3.64, 4.65, 5.74}},  {28, {3.62, 4.59, 5.63}},
    {29, {3.60, 4.56, 5.61}},    {30, {3.59, 4.53, 5.57}},  {31, {3.56, 4.49, 5.44}},
    {35, {3.52, 4.39, 5.27}},    {41, {3.48, 4.29, 5.05}},  {51, {3.43, 4.18, 4.92}},
    {71, {3.37, 4.08, 4.75}},    {101, {3.35, 4.00, 4.63}}, {150, {3.33, 3.98, 4.60}},
    {200, {3.32, 3.95, 4.51}},
}};
constexpr double kLevels[3] = {-3.0, -4.0, -5.0};               // log10 p of the columns
constexpr double kGaussianLimit[3] = {3.2905, 3.8906, 4.4172};  // two-sided p quantiles of N(0,1)

// Column c of the table at n (interpolated in 1/n; beyond the last row towards the limit).
double TableQuantile(std::size_t c, double x) {
  if (x > kThresholdTable.back().n) {
    const ThresholdRow& r = kThresholdTable.back();
    return kGaussianLimit[c] + (r.q[c] - kGaussianLimit[c]) * r.n / x;
  }
  for (std::size_t i = 0; i + 1 < kThresholdTable.size(); ++i) {
    const ThresholdRow &r0 = kThresholdTable[i], &r1 = kThresholdTable[i + 1];
    if (x > r1.n) continue;
    const double w = (1.0 / r0.n - 1.0 / x) / (1.0 / r0.n - 1.0 / r1.n);
    return r0.q[c] + w * (r1.q[c] - r0.q[c]);
  }
  return kThresholdTable.front().q[c];
}

// The scale of a unit's score: the fleet's spread `scale` holds the units' typical standard
// error `typical` (the spread of values measured with that error); the unit's own error `own`
// replaces it, sqrt(scale^2 - typical^2 + own^2), so that a value the unit's own fit does not
// resolve is not held against it and a well-measured one is not excused by the others' noise.
// Unknown own error: the fleet's scale alone.
double WithOwn(double scale, double typical, double own) {
  if (!(std::isfinite(own) && own > 0)) return scale;
  const double t = std::isfinite(typical) ? std::min(typical, scale) : 0.0;
  return std::sqrt(scale * scale - t * t + own * own);
}

// The dT/dt coefficient (see the header): only units whose model has the term are scored, against
// the median of those when at least half the units have it (else against 0: most of the fleet's
// data need no dT/dt term), on the Qn scale of those when at least kMinFleetUnits have it, never
// below the floor; the threshold is that of all n units.
FleetFeature RateFeature(const std::vector<double>& rate, const std::vector<double>& sigma,
                         double floor, double false_alarm) {
  FleetFeature f;
  f.name = "rate";
  f.value = rate;
  std::vector<double> known;
  for (double x : rate)
    if (std::isfinite(x)) known.push_back(x);
  f.scored = known.size();
  f.threshold = OutlierThreshold(rate.size(), false_alarm);
  f.median = 2 * known.size() >= rate.size() ? Median(known) : 0.0;
  const bool spread = known.size() >= kMinFleetUnits;  // else the floor alone, no fleet spread
  f.scale = std::max(spread ? QnSigma(known) : 0.0, floor);
  f.z.assign(rate.size(), kNaN);
  if (f.scale > 0.0)
    for (std::size_t u = 0; u < rate.size(); ++u)
      if (std::isfinite(rate[u]))
        f.z[u] = (rate[u] - f.median) / WithOwn(f.scale, spread ? floor : 0.0, sigma[u]);
  return f;
}

}  // namespace

bool IsFalseAlarmLevel(double p) { return p >= kMinFalseAlarm && p <= kMaxFalseAlarm; }

double OutlierThreshold(std::size_t n, double false_alarm) {
  if (!IsFalseAlarmLevel(false_alarm))
    throw std::invalid_argument(fmt::format("false-alarm level {} is outside [{}, {}]", false_alarm,
                                            kMinFalseAlarm, kMaxFalseAlarm));
  if (n < kMinFleetUnits) return std::numeric_limits<double>::infinity();
  const double x = static_cast<double>(n);
  // Linear in log10 p between the two columns that bracket it (exact at the tabulated levels).
  const double l = std::log10(false_alarm);
  const std::size_t c = l >= kLevels[1] ? 0 : 1;
  const double w = (kLevels[c] - l) / (kLevels[c] - kLevels[c + 1]);
  const double q = (1.0 - w) * TableQuantile(c, x) + w * TableQuantile(c + 1, x);
  return std::max(kMinOutlierZ, q);
}

std::vector<double> RobustZ(const std::vector<double>& v, double floor, bool one_sided,
                            double* median, double* scale) {
  std::vector<double> known;
  for (double x : v)
    if (std::isfinite(x)) known.push_back(x);
  const double m = Median(known);
  const double s = std::max(QnSigma(known), floor);
  std::vector<double> z(v.size(), kNaN);
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i]) || !(s > 0.0)) continue;
    z[i] = (v[i] - m) / s;
    if (one_sided) z[i] = std::max(z[i], 0.0);
  }
  if (median) *median = m;
  if (scale) *scale = s;
  return z;
}

bool FleetChannelInput::IsValid(std::string* why) const {
  const std::size_t n = curves.size();
  if (grid_c.size() < 3) return *why = "the common grid needs at least 3 points", false;
  for (std::size_t k = 1; k < grid_c.size(); ++k)
    if (!(grid_c[k] > grid_c[k - 1])) return *why = "the grid must increase", false;
  for (const auto& c : curves)
    if (c.size() != grid_c.size()) return *why = "a curve's length differs from the grid's", false;
  if (curve_sigma.size() != n || rate.size() != n || rate_sigma.size() != n ||
      residual_rms.size() != n)
    return *why = fmt::format("{} curves but other per-unit arrays of other sizes", n), false;
  if (!IsFalseAlarmLevel(false_alarm))
    return *why = fmt::format("false_alarm = {} must be in [{}, {}]", false_alarm, kMinFalseAlarm,
                              kMaxFalseAlarm),
           false;
  return true;
}

FleetChannelResult AnalyseFleetChannel(const FleetChannelInput& in) {
  std::string why;
  if (!in.IsValid(&why)) throw std::invalid_argument("AnalyseFleetChannel: " + why);
  const std::size_t n = in.curves.size(), k_count = in.grid_c.size();
  FleetChannelResult r;
  r.median.resize(k_count);
  r.spread.resize(k_count);
  std::vector<double> column(n);
  for (std::size_t k = 0; k < k_count; ++k) {
    for (std::size_t u = 0; u < n; ++u) column[u] = in.curves[u][k];
    r.median[k] = Median(column);
    r.spread[k] = QnSigma(column);
  }
  // Level, slope and shape of each unit's deviation from the median curve (a least-squares line
  // in x over the grid; x is not symmetric about 0 for an uneven grid, hence the full 2x2 solve).
  const double lo = in.grid_c.front(), hi = in.grid_c.back();
  std::vector<double> x(k_count);
  double sx = 0, sxx = 0;
  for (std::size_t k = 0; k < k_count; ++k) {
    x[k] = (2.0 * in.grid_c[k] - lo - hi) / (hi - lo);
    sx += x[k];
    sxx += x[k] * x[k];
  }
  const double kd = static_cast<double>(k_count), det = kd * sxx - sx * sx;
  std::vector<double> level(n), slope(n), shape(n);
  r.outside95.assign(n, 0.0);
  r.outside95_at.assign(n, 0);
  for (std::size_t u = 0; u < n; ++u) {
    double sd = 0, sxd = 0;
    for (std::size_t k = 0; k < k_count; ++k) {
      const double d = in.curves[u][k] - r.median[k];
      sd += d;
      sxd += x[k] * d;
      const double out = std::abs(d) - 1.96 * r.spread[k];
      if (out > r.outside95[u]) {
        r.outside95[u] = out;
        r.outside95_at[u] = k;
      }
    }
    level[u] = (sxx * sd - sx * sxd) / det;
    slope[u] = (kd * sxd - sx * sd) / det;
    double ss = 0;
    for (std::size_t k = 0; k < k_count; ++k) {
      const double e = in.curves[u][k] - r.median[k] - level[u] - slope[u] * x[k];
      ss += e * e;
    }
    shape[u] = std::sqrt(ss / kd);
  }
  const double e_floor = Median(in.curve_sigma);
  std::vector<double> known_f;
  for (std::size_t u = 0; u < n; ++u)
    if (std::isfinite(in.rate[u]) && std::isfinite(in.rate_sigma[u]))
      known_f.push_back(in.rate_sigma[u]);
  const double f_floor = known_f.empty() ? 0.0 : Median(known_f);
  const double q_floor = 0.05 * Median(in.residual_rms);
  auto add = [&](std::string name, std::vector<double> v, double floor, bool one_sided,
                 const std::vector<double>* own) {
    FleetFeature f;
    f.name = std::move(name);
    f.one_sided = one_sided;
    f.scored = n;
    f.threshold = OutlierThreshold(n, in.false_alarm);
    f.z = RobustZ(v, floor, one_sided, &f.median, &f.scale);
    if (own)
      for (std::size_t u = 0; u < n; ++u) f.z[u] *= f.scale / WithOwn(f.scale, 0.0, (*own)[u]);
    f.value = std::move(v);
    r.features.push_back(std::move(f));
  };
  add("level", std::move(level), e_floor, false, nullptr);
  add("slope", std::move(slope), e_floor, false, nullptr);
  add("shape", std::move(shape), e_floor, true, nullptr);
  r.features.push_back(RateFeature(in.rate, in.rate_sigma, f_floor, in.false_alarm));
  add("residual", in.residual_rms, q_floor, true, nullptr);
  return r;
}

}  // namespace thermocal::models
