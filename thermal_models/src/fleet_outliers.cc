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

// q(n): the robust z (this file's statistic: upper median, 1.4826 MAD, no floor) that a unit of
// n standard normal units exceeds with probability 1e-4, from a Monte Carlo of 1e7 scores per n
// (std::normal_distribution on mt19937_64, seed 1; the 1e-4 quantile from ~1000 exceedances, so
// to about 3 %). Every n up to 31 (odd n differ from even ones: the median is then one of the
// values and the MAD has a zero among its terms); beyond, odd n only (the larger of the two
// parities), interpolated linearly in 1/n towards the Gaussian limit 3.89.
constexpr std::array<std::pair<double, double>, 34> kThresholdTable = {{
    {5, 94.45}, {6, 21.36},  {7, 29.17}, {8, 13.74},  {9, 16.77},  {10, 10.61}, {11, 12.29},
    {12, 8.89}, {13, 10.09}, {14, 7.74}, {15, 8.58},  {16, 7.16},  {17, 7.76},  {18, 6.70},
    {19, 7.20}, {20, 6.29},  {21, 6.77}, {22, 5.97},  {23, 6.40},  {24, 5.80},  {25, 6.12},
    {26, 5.56}, {27, 5.89},  {28, 5.45}, {29, 5.72},  {30, 5.36},  {31, 5.57},  {35, 5.30},
    {41, 5.08}, {51, 4.80},  {71, 4.50}, {101, 4.33}, {150, 4.14}, {200, 4.08},
}};
constexpr double kGaussianLimit = 3.89;  // two-sided 1e-4 quantile of N(0, 1)

// The scale of a unit's score: the fleet's combined with the unit's own standard error (unknown:
// the fleet's alone), so that a feature the unit's own fit does not resolve is not held against it.
double WithOwn(double scale, double own) {
  return std::isfinite(own) && own > 0 ? std::hypot(scale, own) : scale;
}

// The dT/dt coefficient (see the header): only units whose model has the term are scored, against
// the median of those when at least half the units have it (else against 0: most of the fleet's
// data need no dT/dt term), on the MAD of those when at least kMinFleetUnits have it, never below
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
  f.scale = std::max(known.size() >= kMinFleetUnits ? MadSigma(known) : 0.0, floor);
  f.z.assign(rate.size(), kNaN);
  if (f.scale > 0.0)
    for (std::size_t u = 0; u < rate.size(); ++u)
      if (std::isfinite(rate[u])) f.z[u] = (rate[u] - f.median) / WithOwn(f.scale, sigma[u]);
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
  const double s = std::max(MadSigma(known), floor);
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
    r.spread[k] = MadSigma(column);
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
      for (std::size_t u = 0; u < n; ++u) f.z[u] *= f.scale / WithOwn(f.scale, (*own)[u]);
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
