#pragma once
/// \file gyro_rate_fit.h
/// \brief Gyro scale factors and misalignment against temperature from rate-table steps (issue 11
/// item 4).
///
/// ## Model
/// A gyro triad on a rate table turning at a known rate ω (a vector in the fixture's axes: the
/// commanded magnitude along the axis the unit is mounted on) reads
///
///   ω_meas = S(T) ω + b(T) + c_f + e,
///
/// S(T) = (1 + δM(T)) A⁻¹(T) the 3 × 3 scale-factor and misalignment matrix (the universal
/// model's, as for the accelerometer: diagonal ≈ 1 + the scale-factor error, off-diagonal ≈ the
/// angle in rad by which sensitive axis i leans towards fixture axis j), each of its nine entries
/// a Chebyshev polynomial in T of one order n_S over the steps' temperature range (T clamped to
/// it); b(T) the zero-rate offset, a Chebyshev polynomial of order n_b; c_f a constant per
/// mounting FACE f (the up direction during the step; the first face's is 0). The face constants
/// absorb whatever depends on how the unit sits on the table and not on the rate: the gyro's
/// g-sensitivity G n (n the up direction, constant on a vertical table axis), its quadratic terms,
/// and the Earth's rate along the table axis (Ω_E sin φ n). So opposite-sign steps on one face
/// determine S's column along that axis whatever G is; b(T)'s temperature shape comes from all
/// of them. The Earth's horizontal rate turns with the table and averages out over whole turns
/// (a 60 s dwell at 50 deg/s is 8 turns; the residual part of a turn is at most Ω_E / (2π
/// turns) ≈ 1.5e-6 rad/s at 8 turns, below a step's standard error).
///
/// With a rate table about KNOWN axes the full S (nine entries, rotation included) is observable,
/// unlike the accelerometer's |g| method (triad_model.h: upper-triangular by convention). It is
/// relative to the FIXTURE's axes: a unit mounted on the table with a small rotation R reads
/// S R ω, so the mounting misalignment and the gyro's own misalignment cannot be told apart:
/// what is calibrated is the gyro against the fixture's faces.
///
/// ## Fit
/// Per gyro axis i, weighted linear least squares (column-pivoted QR of the whitened design; the
/// condition number of the column-equilibrated design checked) for S's row i, b_i and the face
/// constants; covariance (AᵀWA)⁻¹ scaled by max(1, χ²/dof). Orders: the pair (n_S, n_b) with the
/// fewest coefficients (ties: the lower n_S) whose χ² <= dof + order_chi2_sigmas·√(2 dof) on every
/// axis (the triad fit's rule, triad_fit.h), each at most min(max_order, temperatures − 1), else
/// the highest with a note; fixed orders when given.
///
/// Refusals (FitError with the reason): the true rates' directions do not span three axes
/// (condition of Σ ω̂ ω̂ᵀ above max_axes_condition: S's column along a missing axis is unknown);
/// a fixed order above temperatures − 1 (one temperature only gives order 0); fewer steps than
/// coefficients + 3; a design whose condition number exceeds max_condition_number (e.g. a face
/// whose steps all turn one way: its constant and S's column are then one signal).
#include <Eigen/Core>

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "thermal_models/basis.h"

namespace thermocal::models {

/// One constant-rate step.
struct GyroRateObservation {
  double temp_c = 0.0;
  Eigen::Vector3d rate_rad_s = Eigen::Vector3d::Zero();       ///< mean gyro reading
  Eigen::Vector3d rate_se_rad_s = Eigen::Vector3d::Zero();    ///< its standard error (> 0)
  Eigen::Vector3d true_rate_rad_s = Eigen::Vector3d::Zero();  ///< the table's rate, fixture axes
  int face = 0;  ///< mounting face (>= 0; steps of one face share c_f)
  int id = 0;    ///< the caller's label
};

struct GyroRateFitOptions {
  std::optional<int> scale_order;   ///< fixed n_S; nullopt: selected
  std::optional<int> offset_order;  ///< fixed n_b; nullopt: selected
  int max_order = 3;
  double order_chi2_sigmas = 3.0;
  double temp_gap_c = 2.0;  ///< steps within this share a temperature (for the order bound)
  double max_axes_condition = 1e3;
  double max_condition_number = 1e10;
  bool IsValid(std::string* why) const;
};

/// S(T): nine Chebyshev polynomials of one order in T over `scale` (T clamped).
struct GyroScaleModel {
  TemperatureScale scale;
  int order = 0;
  std::array<std::vector<double>, 9> coefficients;  ///< row-major S_ij, order + 1 each

  double X(double temp_c) const;
  Eigen::Matrix3d S(double temp_c) const;
  /// S(T)⁻¹ ω: the rate in the fixture's axes from a gyro reading without its offset [rad/s].
  Eigen::Vector3d Correct(double temp_c, const Eigen::Vector3d& rate_minus_offset) const;
  /// The identity at every T.
  static GyroScaleModel Identity(const TemperatureScale& scale, int order);
};

struct GyroRateFitResult {
  GyroScaleModel model;
  int offset_order = 0;
  std::array<std::vector<double>, 3> offset_coefficients;  ///< b_i(T), Chebyshev on model.scale
  int faces = 0;
  std::vector<Eigen::Vector3d> face_offsets_rad_s;  ///< c_f (face 0: zero)
  /// Per gyro axis i, the covariance of its coefficients: S_i0 (order + 1), S_i1, S_i2, b_i
  /// (offset_order + 1), then the face constants 1 .. faces − 1.
  std::array<Eigen::MatrixXd, 3> covariance;
  std::array<double, 3> chi2{}, dof{}, residual_rms_rad_s{};
  std::array<std::vector<double>, 3> residuals_rad_s;  ///< per axis, per observation
  std::vector<std::array<int, 2>> orders_tried;        ///< (n_S, n_b) in the order tried
  double axes_condition = 0, condition_number = 0;
  int temperatures = 0;
  std::vector<std::string> notes;

  /// Standard deviation of each S entry at T from the covariance.
  Eigen::Matrix3d SSigma(double temp_c) const;
  /// b(T) [rad/s].
  Eigen::Vector3d Offset(double temp_c) const;
};

/// Fits the model. Throws FitError (refusals with the reason) and std::invalid_argument (invalid
/// options, non-finite inputs, non-positive standard errors, negative faces).
GyroRateFitResult FitGyroRates(std::span<const GyroRateObservation> observations,
                               const GyroRateFitOptions& options);

}  // namespace thermocal::models
