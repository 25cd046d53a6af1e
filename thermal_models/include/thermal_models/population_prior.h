#pragma once
/// \file population_prior.h
/// \brief The population prior of one sensor type's channel, and the MAP fit of a new unit with
/// it (issue 12, item 4; docs/prior.md).
///
/// ## Common coordinates (PriorBasis)
/// Units fitted one by one have their own calibrated ranges, orders and terms, so their
/// parameters are not comparable. The prior works on ONE basis for the whole population: the
/// Chebyshev polynomials of order N on a common range [T_lo, T_hi] (x = ToX(T) there) for the
/// steady-state curve, and of order J for the dT/dt coefficient function:
/// \f[ b(T) = \sum_{k=0}^{N} a_k P_k(x), \qquad D(T) = \sum_{j=0}^{J} d_j P_j(x), \f]
/// theta = [a_0..a_N, d_0..d_J] (the OffsetModel layout of the terms polyN+dtdtJ, no RBF, no
/// drift). A unit's coefficients on it (ProjectOntoBasis) are the least-squares fit, on
/// kPriorProjectionPoints uniform temperatures over the common range, of its own fitted
/// steady-state curve (RBFs included; drift excluded: the steady state is at t = t0) and of its
/// own dT/dt coefficient function. A unit fitted with a structure lag tau (structure_lag.h) sees
/// the structure's temperature, which lags the source by tau: to first order in tau,
/// b(T_s) = b(T - tau Tdot) = b(T) - tau b'(T) Tdot, so its dT/dt function on the source's
/// temperature is D(T) - tau b'(T) (b' by central differences of the fitted curve).
///
/// ## Learning (LearnChannelPrior)
/// Mean mu and covariance Sigma of the units' theta. The sample covariance S (divisor n - 1) is
/// shrunk towards its diagonal with the Schaefer & Strimmer (2005, target "D") / Ledoit-Wolf
/// intensity, computed from the data:
/// \f[ \lambda = \frac{\sum_{i \ne j} \widehat{\mathrm{Var}}(r_{ij})}{\sum_{i \ne j} r_{ij}^2},
///     \qquad \Sigma_{ij} = (1 - \lambda) S_{ij} \;(i \ne j), \quad \Sigma_{ii} = S_{ii}, \f]
/// r_ij the sample correlations, Var^(r_ij) = n / (n-1)^3 sum_k (w_kij - mean w_ij)^2 over the
/// standardised products w_kij; lambda clipped to [0, 1]. With few units (n < 2 p) the
/// correlations are mostly noise and lambda is large; with many it goes to 0; with n <= p (a
/// singular sample correlation) lambda is at least 0.1. Fewer than
/// kMinPriorUnits units are refused, and so is a parameter that does not vary over the units
/// (a zero variance would pin it exactly).
///
/// ## MAP fit (FitOffsetMap)
/// The prior as a Gaussian penalty in the same weighted least-squares problem as the ordinary
/// fit (FitOffsetTerms with the prior's terms and range):
/// \f[ \min_\theta \; \kappa \sum_i w_i (y_i - x_i^T \theta)^2
///        + \| L^{-1} (\theta - \mu) \|^2, \qquad \Sigma = L L^T, \f]
/// w_i the fit weights (FitWeights: the temperature balance of the ordinary fit) and
/// kappa = (sum_i n_i) / (s^2 sum_i w_i), so that the data carry the information of their raw
/// samples, sum_i n_i / s^2, distributed the fit's way (n_i raw samples behind observation i,
/// s^2 the per-sample variance). s^2 is estimated from the MAP residuals,
/// s^2 = sum_i n_i r_i^2 / (m - p_data), p_data = sum_k (1 - pi_k), iterated from the pooled
/// within-window variance until it changes by less than 1 %. The rows are solved by column-pivoting
/// QR of the column-equilibrated stack [sqrt(kappa W) X ; L^-1].
///
/// Effective prior weight of parameter k: pi_k = P_kk / Sigma_kk, P = (kappa X^T W X +
/// Sigma^-1)^-1 the posterior covariance. For one parameter the MAP estimate is
/// pi mu + (1 - pi) theta_data exactly, so pi is the share of the prior in the estimate: 0 when
/// the data determine the parameter alone (an infinitely weak prior), 1 when the data say nothing
/// about it (or the prior is infinitely strong). The model's covariance is P.
///
/// Units: a_k and mu, Sigma entries of the curve in the channel unit U; d_j in U/(degC/s).

#include <Eigen/Core>

#include <cstddef>
#include <string>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/offset_model.h"

namespace thermocal::models {

inline constexpr int kPriorProjectionPoints = 401;  ///< uniform projection grid
inline constexpr std::size_t kMinPriorUnits = 3;    ///< fewer units are refused

/// The common coordinates of a channel's prior.
struct PriorBasis {
  TemperatureScale scale;  ///< the common range [T_lo, T_hi]
  int poly_order = 3;      ///< N, 0..kMaxPolyOrder
  int dtdt_order = 0;      ///< J, -1 (no dT/dt term) or 0..kMaxDtdtOrder

  /// polyN(+dtdtJ), no RBF, no drift.
  OffsetTerms Terms() const { return OffsetTerms{poly_order, dtdt_order, 0, false}; }
  int size() const { return Terms().num_parameters(); }
  bool IsValid(std::string* why) const;
};

/// theta of `model` on `basis` (see the file comment); `structure_tau_s` the unit's structure
/// lag (0 = none). The common range must lie within the model's calibrated range (checked: a
/// projection never extrapolates a unit's curve).
Eigen::VectorXd ProjectOntoBasis(const OffsetModel& model, double structure_tau_s,
                                 const PriorBasis& basis);

/// One channel's population: mean and (shrunk) covariance of theta.
struct ChannelPrior {
  PriorBasis basis;
  Eigen::VectorXd mean;
  Eigen::MatrixXd covariance;  ///< the regularised one, positive definite
  double shrinkage = 0;        ///< lambda applied to the off-diagonal (0..1)
  std::size_t units = 0;       ///< units it was learned from

  /// Sizes agree with the basis, entries finite, covariance symmetric positive definite.
  bool IsValid(std::string* why) const;
};

/// Learns the prior from the units' theta (each basis.size() long). Throws FitError kBadInput
/// (fewer than kMinPriorUnits units; a parameter without spread, naming it and `what`).
ChannelPrior LearnChannelPrior(const std::vector<Eigen::VectorXd>& thetas, const PriorBasis& basis,
                               const std::string& what = "the channel");

struct MapFitOptions {
  /// The unit's temperatures may leave the prior's range by this much [degC] (the smoothed
  /// temperature overshoots the setpoint's ends a little); beyond it the fit is refused.
  double range_tolerance_c = 1.0;
  int max_noise_iterations = 20;  ///< re-estimations of s^2
  bool IsValid(std::string* why) const;
};

struct MapFitResult {
  OffsetFitResult fit;               ///< model on the prior's range and terms, covariance = P
  std::vector<double> prior_weight;  ///< pi_k per parameter (layout order), in [0, 1]
  double sample_sigma = 0;           ///< s, per raw sample [U]
  int noise_iterations = 0;
};

/// The MAP fit (file comment). Throws FitError: kBadInput when the data leave the prior's range
/// by more than the tolerance (naming both ranges) or hold fewer than 2 observations;
/// std::invalid_argument for invalid options or an invalid prior. Robust losses are not used
/// (options.loss must be kNone).
MapFitResult FitOffsetMap(const FitData& data, const ChannelPrior& prior,
                          const OffsetFitOptions& options, const MapFitOptions& map = {});

}  // namespace thermocal::models
