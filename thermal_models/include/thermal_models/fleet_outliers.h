#pragma once
/// \file fleet_outliers.h
/// \brief Out-of-family units of a fleet: robust z-scores of each unit's curve features against
/// the fleet's, arrays in, scores and flags out (no I/O). Used by `thermocal batch`'s fleet.json
/// (src/fleet_family.h, docs/batch.md "Out of family").
///
/// ## Per channel
/// Input: the units' steady-state curves y_u(T_k) on a common grid T_0 < ... < T_{K-1} (the
/// overlap of their calibrated ranges), each unit's curve standard error e_u (from its own fit),
/// its dT/dt rate r_u with standard error f_u (src/fleet_family.cc passes every unit's rate probe,
/// thermal_models/rate_probe.h; for model files from before the probe, the chosen model's dT/dt
/// coefficient, NaN when its model has no dT/dt term: it is then not scored, since counting it as
/// 0 would mix "term off" with fitted values), and its fit residual RMS q_u.
///
/// Robust scale: Qn (thermal_models/robust_stats.h QnSigma, Rousseeuw and Croux 1993), not the
/// MAD: both ignore up to half the values being outliers, but Qn is 82 % efficient for Gaussian
/// values against the MAD's 37 %, and with a few units the scale's own noise is what sets the
/// threshold (below).
///
/// - Fleet median curve m_k = median_u y_u(T_k) and pointwise robust spread s_k = Qn_u y_u(T_k);
///   the 50 % and 95 % envelopes are m_k ± 0.674 s_k and m_k ± 1.960 s_k (the Gaussian bands of
///   the robust estimates). They describe the fleet (and the reasons say where a unit leaves
///   them); they do not decide, because a pointwise spread from ~10 units is itself too noisy for
///   a maximum over the grid to be a test (a Gaussian unit leaves m ± 5 s_k somewhere in several
///   % of cases).
/// - The deviation d_u(T) = y_u(T) − m(T) is reduced to three features by a least-squares line in
///   x = ToX(T) in [−1, 1] over the grid: `level` b0 (its mean) and `slope` b1 (half its change
///   over the range) [channel units], and `shape`, the RMS of d_u about that line (bumps, steps,
///   curvature).
/// - `rate`: r_u; `residual`: q_u.
///
/// ## Scores
/// For each feature v_u: z_u = (v_u − median v) / max(Qn(v), floor) with the floors
///   level, slope, shape: median_u e_u (a difference the units' own fits cannot resolve is not a
///   difference); rate: f̃ = median of the f_u known; residual: 5 % of median q (noise estimates
///   of one sensor type differ by less).
/// `rate` is scored on the units with a rate (all of them with probes), against the median of
/// their r_u when at least half the units have one, else against 0 (most of the fleet's data need
/// no dT/dt term: a unit with a large, well-determined one is then the odd one); its Qn is taken
/// over those units when at least kMinFleetUnits have one (else only the floor).
/// For `rate` the unit's own standard error replaces the typical one that the fleet's spread
/// holds: z_u = (r_u − median) / √(scale² − f̃² + f_u²) (without a measured fleet spread,
/// √(scale² + f_u²)), so that a rate the unit's own fit does not resolve is not held against it
/// and a well-measured one is not excused by the others' noise.
/// (The curve features use the floor only: a curve's standard error is not that of its shape.)
/// `shape` and `residual` are one-sided (only larger than the fleet is out of family; z < 0 is 0).
/// A unit is out of family when any |z| exceeds OutlierThreshold(n) for the n units of the
/// channel.
///
/// ## Threshold
/// OutlierThreshold(n, p) = max(5, q_p(n)) where q_p(n) is the |z| that a unit of a Gaussian
/// population of n exceeds with probability p per feature, the false-alarm level (default 1e-4;
/// 1e-5 to 1e-3, tabulated at the three decades and interpolated in log p; a Monte Carlo of this
/// very statistic, scripts/tools/outlier-thresholds.cc, in thermal_models/src/fleet_outliers.cc).
/// At 1e-4: the
/// scale of a few units is itself uncertain, so with the plain Gaussian 5 a good unit of a small
/// fleet would exceed it far more often. q(8) = 10.5, q(10) = 7.9, q(12) = 6.6, q(16) = 5.6,
/// q(20) = 5.05, q(n) < 5 from n = 22 (with the MAD: 13.7, 10.6, 8.9, 7.2, 6.3). With 5 features
/// on 6 channels the expected false-positive rate is then at most 30 x 1e-4 = 3e-3 per good unit
/// (Gaussian unit-to-unit variation; the floors and the one-sided features make it lower), i.e.
/// at most ~3 % of fleets of 10 good units have one flagged. At 1e-3, q(8) = 5.9 and q(n) < 5 from
/// n = 10 (ten times the false alarms, for more power in small fleets); at 1e-5, q(8) = 18.6,
/// q(12) = 9.4. The floor 5 (real fleets have heavier tails than Gaussian ones) makes the level
/// matter for small fleets only.
/// Fewer than kMinFleetUnits units: nothing is assessed.

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

namespace thermocal::models {

inline constexpr std::size_t kMinFleetUnits = 5;  ///< fewer units: out of family not assessed
inline constexpr double kMinOutlierZ = 5.0;       ///< the threshold never goes below this

/// The false-alarm level: the probability per feature that a unit of a Gaussian fleet is flagged.
inline constexpr double kDefaultFalseAlarm = 1e-4;
inline constexpr double kMinFalseAlarm = 1e-5, kMaxFalseAlarm = 1e-3;  ///< the tabulated range
bool IsFalseAlarmLevel(double p);  ///< p in [kMinFalseAlarm, kMaxFalseAlarm]

/// max(kMinOutlierZ, the per-feature false-positive z at level `false_alarm` of n Gaussian
/// units); see the file comment. n < kMinFleetUnits: +infinity. Throws std::invalid_argument for
/// a level outside [kMinFalseAlarm, kMaxFalseAlarm].
double OutlierThreshold(std::size_t n, double false_alarm = kDefaultFalseAlarm);

/// (v − median v) / max(Qn(v), floor) for every value (one_sided: negative scores 0).
/// NaN values score NaN and do not enter the median; median and scale are returned (optional).
std::vector<double> RobustZ(const std::vector<double>& v, double floor, bool one_sided,
                            double* median = nullptr, double* scale = nullptr);

/// One channel's fleet: curves on the common grid and the units' scalars (see the file comment).
struct FleetChannelInput {
  std::vector<double> grid_c;               ///< K >= 3 increasing temperatures [degC]
  std::vector<std::vector<double>> curves;  ///< [unit][k] steady-state offset [U]
  std::vector<double> curve_sigma;          ///< [unit] e_u, >= 0 (0: unknown)
  std::vector<double> rate, rate_sigma;     ///< [unit] r_u [U/(degC/s)], f_u (NaN: no rate)
  std::vector<double> residual_rms;         ///< [unit] q_u [U]
  double false_alarm = kDefaultFalseAlarm;  ///< the thresholds' level (OutlierThreshold)
  bool IsValid(std::string* why) const;
};

struct FleetFeature {
  std::string name;              ///< "level", "slope", "shape", "rate", "residual"
  std::vector<double> value, z;  ///< [unit]; NaN: not scored
  double median = 0, scale = 0;  ///< of the value; scale after the floor
  bool one_sided = false;
  std::size_t scored = 0;  ///< units scored (rate: those with a rate)
  double threshold = 0;    ///< OutlierThreshold(units of the channel)
  /// True when unit u's |z| exceeds the threshold.
  bool Flags(std::size_t u) const { return std::abs(z[u]) > threshold; }
};

struct FleetChannelResult {
  std::vector<double> median, spread;  ///< m_k, s_k (envelopes: m ± 0.674 s, m ± 1.960 s)
  std::vector<FleetFeature> features;  ///< level, slope, shape, rate, residual
  /// [unit] how far the curve leaves the 95 % envelope at its worst grid point (0 = inside) [U],
  /// and that point's index.
  std::vector<double> outside95;
  std::vector<std::size_t> outside95_at;
};

/// Envelope, features and scores of one channel. Throws std::invalid_argument on invalid input.
FleetChannelResult AnalyseFleetChannel(const FleetChannelInput& input);

}  // namespace thermocal::models
