#pragma once
/// \file triad_fit.h
/// \brief Joint fit of the accelerometer triad against temperature (triad_model.h) over the static
/// positions of all soaks of a run: the scalar |g| method (Tedaldi et al., ICRA 2014, at one
/// temperature; here every parameter a Chebyshev polynomial in T, all soaks at once).
///
/// ## Observations and residual
/// One observation per static position: the mean raw accelerometer vector a_i [m/s^2], its mean
/// temperature T_i and σ_i, the standard deviation of |a_i| (the white noise of the samples along
/// gravity over sqrt(rows), what remains of thermometer and temperature non-uniformity ignored).
/// \f[
///   r_i = \frac{|K(T_i)(a_i - b(T_i))| - g}{\sigma_i}
/// \f]
/// minimised with Ceres (analytic Jacobian, TriadModel::NormResidual; checked against central
/// differences in tests/triad_model_test.cc), under an optional robust loss with its scale in
/// units of σ (a position disturbed by a bump on the table is down-weighted). Gravity g is a
/// parameter (TriadFitOptions::gravity_m_s2, default standard gravity), not fitted: |g| and the
/// three scale factors cannot be told apart (a local g off by ε reads as all scale factors off by
/// ε).
///
/// ## Soaks and observability
/// Positions are grouped into soaks by temperature: sorted by T, a gap above soak_gap_c starts a
/// new soak. A soak SPANS when it has at least min_positions_per_soak positions and its
/// spanning matrix (rows [u_x², u_y², u_z², u_x u_y, u_x u_z, u_y u_z, u_x, u_y, u_z], u the unit
/// gravity direction: the Jacobian of the nine constant parameters at K = I, b = 0, columns scaled
/// to unit norm) has condition <= max_soak_condition: the nine parameters at that temperature are
/// then determined by its positions alone. z up and z down only (or any set of directions on one
/// great circle, or lacking one axis pair) do not span. Refused with FitError (the reason named):
/// - fewer than min_positions_per_soak positions in all;
/// - no soak spans (each soak's positions and condition listed);
/// - fewer than min_soaks spanning soak temperatures ("one temperature only": a triad against
///   temperature needs at least two);
/// - the joint problem's condition number (column-equilibrated whitened Jacobian at the
///   solution) above max_condition_number, or Ceres' covariance rank-deficient;
/// - a Ceres summary that is not usable (every solve is checked), or a non-positive scale factor
///   at a soak temperature.
/// Positions of soaks that do not span are still fitted (they constrain what they see).
///
/// ## Orders (a documented rule, per parameter, from the per-soak estimates)
/// Fixed when TriadFitOptions::layout is given. Otherwise each parameter's order is the smallest
/// n <= min(max_order, spanning soaks − 2) at which a weighted Chebyshev fit of order n to that
/// parameter's per-soak estimates (one per spanning soak, weighted by their σ) is consistent with
/// their noise: χ²_n <= dof + order_chi2_sigmas·sqrt(2 dof), dof = soaks − n − 1 (a χ² of dof
/// degrees of freedom has mean dof and sd sqrt(2 dof)); when no order is, the highest, with a note.
/// The offset models' cross-validation (offset_fit.h, model_selection.h) does not fit here: it
/// scores one channel's FitData, while the nine triad parameters are coupled in every residual,
/// and a joint leave-one-soak-out search over nine orders (tried first) costs hundreds of joint
/// fits and stalled far from the noise floor, because raising one order at a time gains little
/// while the others still misfit. The per-soak estimates decouple the parameters: each is
/// determined at each soak by that soak alone. With exactly two spanning soaks every order is 1
/// (the straight line two temperatures determine), and the summary says so.
///
/// ## Uncertainty
/// The covariance of the coefficients is Ceres' (Covariance, dense SVD) of the whitened problem,
/// times the variance factor s² = χ²/(n − p) (how far the σ_i describe the misfit). Per-soak
/// estimates (nine constants from that soak's positions only, with their σ) are reported for
/// diagnostics: a joint model that does not follow them shows in their differences.

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "thermal_models/offset_fit.h"
#include "thermal_models/triad_model.h"

namespace thermocal::models {

inline constexpr double kStandardGravityM_S2 = 9.80665;

/// One static position.
struct TriadObservation {
  Eigen::Vector3d accel_m_s2 = Eigen::Vector3d::Zero();  ///< mean raw accelerometer vector
  double temp_c = 0.0;                                   ///< mean temperature
  double sigma_m_s2 = 0.0;  ///< standard deviation of |accel_m_s2| (> 0)
  int id = 0;               ///< the caller's label (a position id), reported back
};

/// sigma of |mean| from the per-axis white noise [m/s^2] of `rows` samples and the gravity
/// direction u: sqrt(sum_i u_i² noise_i² / rows).
double TriadSigma(const Eigen::Vector3d& noise_m_s2, const Eigen::Vector3d& direction,
                  std::size_t rows);

struct TriadFitOptions {
  double gravity_m_s2 = kStandardGravityM_S2;  ///< local gravity [m/s^2], in [9.7, 9.9]
  std::optional<TriadLayout> layout;           ///< fixed orders; nullopt: selected (file comment)
  int max_order = 3;                           ///< highest order automatic selection tries
  double soak_gap_c = 2.0;                     ///< a temperature gap above this starts a soak
  std::size_t min_positions_per_soak = 9;      ///< a spanning soak has at least these (>= 9)
  double max_soak_condition = 1e3;             ///< of a soak's spanning matrix
  int min_soaks = 2;                           ///< spanning soak temperatures needed (>= 2)
  double max_condition_number = 1e8;           ///< of the joint whitened Jacobian
  double order_chi2_sigmas = 3.0;              ///< order rule: chi² threshold in its sd (> 0)
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale = 3.0;   ///< robust loss scale, in σ of an observation (> 0)
  int max_iterations = 100;  ///< Ceres iterations per solve
  bool IsValid(std::string* why) const;
};

/// A soak: positions at one temperature.
struct TriadSoak {
  double temp_c = 0, temp_min_c = 0, temp_max_c = 0;  ///< mean, min, max of its positions
  std::vector<std::size_t> observations;              ///< indices into the input
  double condition = 0;  ///< of its spanning matrix (inf when singular)
  bool spans = false;
  std::string note;  ///< why it does not span
  /// Per-soak estimate (spanning soaks): the nine constants and their standard deviations.
  bool estimated = false;
  std::array<double, kNumTriadParameters> estimate{}, sigma{};
  double residual_rms_m_s2 = 0;  ///< of |f| - g of its own fit
  double chi2 = 0, dof = 0;      ///< of its own fit (robust chi²; positions − 9)
};

/// How one parameter's order was chosen: chi² and dof of the per-soak estimates' fit per order
/// tried (0, 1, ...).
struct TriadOrderChoice {
  TriadParameter parameter = TriadParameter::kScaleX;
  std::vector<double> chi2, dof;
  int order = 0;  ///< chosen
};

struct TriadFitSummary {
  enum class Status { kOk, kFailed };
  Status status = Status::kFailed;
  std::string message;
  std::vector<std::string> notes;  ///< how the orders were chosen, soaks that do not span
  std::size_t observations = 0;
  int spanning_soaks = 0;
  std::vector<TriadSoak> soaks;
  std::vector<TriadOrderChoice> orders;  ///< per parameter (empty when fixed or two soaks)
  double soak_variance_factor = 0;       ///< pooled chi²/dof of the per-soak fits
  double condition_number = 0;           ///< column-equilibrated whitened Jacobian
  double chi2 = 0;                       ///< sum of squared whitened residuals
  double dof = 0;                        ///< observations − coefficients
  double variance_factor = 0;            ///< robust chi² (the loss's rho) / dof
  double residual_rms_m_s2 = 0;          ///< RMS of |f| − g over the observations
  std::vector<double> residuals_m_s2;    ///< |f| − g per observation (input order)
  double outlier_fraction = 0;           ///< beyond loss_scale σ
  int ceres_iterations = 0;
  std::string ceres_termination;

  bool IsUsable() const { return status == Status::kOk; }
  std::string BriefReport() const;
};

struct TriadFitResult {
  TriadModel model;
  Eigen::MatrixXd covariance;  ///< of model.coefficients, times the variance factor
  TriadFitSummary summary;
  /// Standard deviation of parameter p at T, from the covariance.
  double ParameterSigma(TriadParameter p, double temp_c) const;
};

/// The spanning matrix's condition number of unit directions (inf when rank-deficient).
double SpanningCondition(std::span<const Eigen::Vector3d> directions);

/// Fits the triad. Throws FitError (refusals with the reason, solver failures) and
/// std::invalid_argument for invalid options.
TriadFitResult FitTriad(std::span<const TriadObservation> observations,
                        const TriadFitOptions& options);

}  // namespace thermocal::models
