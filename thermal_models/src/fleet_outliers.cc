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

// q(n): the robust z (this file's statistic: upper median, Qn scale, no floor) that a unit of
// n standard normal units exceeds with probability 1e-4, from a Monte Carlo of 1e7 scores per n
// (scripts/tools/outlier-thresholds.cc: std::normal_distribution on mt19937_64, seed 1; the 1e-4
// quantile from ~1000 exceedances, so to about 3 %). Every n up to 31 (odd and even n differ:
// for odd n the median is one of the values); beyond, a few n, interpolated linearly in 1/n
// towards the Gaussian limit 3.89.
constexpr std::array<std::pair<double, double>, 34> kThresholdTable = {{
    {5, 64.15}, {6, 17.99}, {7, 18.72}, {8, 10.49}, {9, 10.42}, {10, 7.85}, {11, 7.88},
    {12, 6.56}, {13, 6.70}, {14, 5.94}, {15, 5.91}, {16, 5.56}, {17, 5.51}, {18, 5.27},
    {19, 5.24}, {20, 5.05}, {21, 5.05}, {22, 4.87}, {23, 4.87}, {24, 4.81}, {25, 4.73},
    {26, 4.64}, {27, 4.65}, {28, 4.59}, {29, 4.56}, {30, 4.53}, {31, 4.49}, {35, 4.39},
    {41, 4.29}, {51, 4.18}, {71, 4.08}, {101, 4.00}, {150, 3.98}, {200, 3.95},
}};
constexpr double kGaussianLimit = 3.89;  // two-sided 1e-4 quantile of N(0, 1)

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
// data need no dT/dt term), on the Qn scale of those when at least kMinFleetUnits have it, never below
// the floor; the threshold is that of all n units.
FleetFeature RateFeature(const std::vector<double>& rate, const std::vector<double>& sigma,
                         double floor) {
  FleetFeature f;
  f.name = "rate";
  f.value = rate;
  std::vector<double> known;
  for (double x : rate)
    if (std::isfinite(x)) known.push_back(x);
  f.scored = known.size();
  f.threshold = OutlierThreshold(rate.size());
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

double OutlierThreshold(std::size_t n) {
  if (n < kMinFleetUnits) return std::numeric_limits<double>::infinity();
  const double x = static_cast<double>(n);
  double q = kGaussianLimit;
  if (x <= kThresholdTable.back().first) {
    for (std::size_t i = 0; i + 1 < kThresholdTable.size(); ++i) {
      const auto [n0, q0] = kThresholdTable[i];
      const auto [n1, q1] = kThresholdTable[i + 1];
      if (x > n1) continue;
      const double w = (1.0 / n0 - 1.0 / x) / (1.0 / n0 - 1.0 / n1);
      q = q0 + w * (q1 - q0);
      break;
    }
  } else {  // between the last entry and the Gaussian limit (1/n -> 0)
    const auto [n0, q0] = kThresholdTable.back();
    q = kGaussianLimit + (q0 - kGaussianLimit) * n0 / x;
  }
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
    f.threshold = OutlierThreshold(n);
    f.z = RobustZ(v, floor, one_sided, &f.median, &f.scale);
    if (own)
      for (std::size_t u = 0; u < n; ++u) f.z[u] *= f.scale / WithOwn(f.scale, 0.0, (*own)[u]);
    f.value = std::move(v);
    r.features.push_back(std::move(f));
  };
  add("level", std::move(level), e_floor, false, nullptr);
  add("slope", std::move(slope), e_floor, false, nullptr);
  add("shape", std::move(shape), e_floor, true, nullptr);
  r.features.push_back(RateFeature(in.rate, in.rate_sigma, f_floor));
  add("residual", in.residual_rms, q_floor, true, nullptr);
  return r;
}

}  // namespace thermocal::models
