#pragma once
/// \file gyro_g_sensitivity.h
/// \brief The gyro's g-sensitivity against temperature from static positions (issue 11 item 3).
///
/// ## Model
/// A MEMS gyro's zero-rate output moves with the specific force it feels (the proof masses are
/// pulled by gravity): per axis i, at a static position p with temperature T_p and up direction
/// n_p (the unit specific force in the sensor frame, from the CALIBRATED accelerometer: K(T)(a −
/// b(T)) normalised; thermal_models/triad_model.h),
///
///   ω_i,p = b_i(T_p) + Σ_j G_ij n_j,p  [+ Σ_{j<=k} Q_i,jk n_j,p n_k,p]  + Ω_E,i,p + e_i,p,
///
/// b_i(T) the zero-g offset, a Chebyshev polynomial in T scaled to [−1, 1] over the positions'
/// temperature range; G [rad/s per g] the linear g-sensitivity (the literature's 9-term g-dependent
/// drift model: the 3 × 3 matrix); Q the optional quadratic (g²) terms, six per axis (n_j n_k,
/// j <= k); Ω_E the Earth's rate projected on the axis. Since |n| = 1, n_x² + n_y² + n_z² = 1 is
/// the constant column: the quadratic set drops n_z² (its effect is in b and the other two), so
/// five quadratic columns per axis are identifiable.
///
/// ## The Earth's rate
/// Ω_E = 7.292115e-5 rad/s. Its vertical component Ω_E sin φ (latitude φ) is along n: the same
/// signal as a diagonal G of Ω_E sin φ per g. With the latitude given it is subtracted
/// (ω − Ω_E sin φ n); without, it is absorbed into G's diagonal (at most 7.3e-5 rad/s/g, about
/// 4 % of a consumer gyro's 0.1 °/s/g). The horizontal component Ω_E cos φ points north, and where
/// north is in the sensor frame depends on the unit's heading in each position, which no
/// accelerometer sees: it stays in the residuals as a position-to-position scatter of up to
/// Ω_E cos φ (Ω_E without the latitude), RMS |v|/√3 per axis for a vector v seen from random
/// orientations. That is the fit's noise floor per position: the weights use
/// σ_p² = se_p² + σ_E², σ_E = Ω_E cos φ / √3 (Ω_E / √3 without the latitude).
///
/// ## Fit
/// Weighted linear least squares per axis (column-pivoted QR of the whitened design, condition
/// checked), covariance (AᵀWA)⁻¹ scaled by max(1, χ²/dof). The offset's order is the smallest n
/// <= min(max_order, temperatures − 1) whose χ²_n <= dof + order_chi2_sigmas·sqrt(2 dof) on every
/// axis (the triad fit's rule, triad_fit.h), else the highest with a note. Refused (FitError, with
/// the reason) when the up directions do not span the sphere (condition of Σ n nᵀ above
/// max_spanning_condition: only z up and z down, or all in one plane, leave G's columns
/// unobservable), or with fewer positions than coefficients + 3.
#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "thermal_models/basis.h"

namespace thermocal::models {

inline constexpr double kEarthRateRadS = 7.292115e-5;

/// One static position.
struct GyroPositionObservation {
  double temp_c = 0.0;
  Eigen::Vector3d rate_rad_s = Eigen::Vector3d::Zero();     ///< mean gyro reading
  Eigen::Vector3d rate_se_rad_s = Eigen::Vector3d::Zero();  ///< standard error of the mean (> 0)
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();  ///< unit specific-force direction, sensor frame
  int id = 0;                                     ///< the caller's label, reported back
};

struct GyroGSensitivityOptions {
  std::optional<int> offset_order;  ///< fixed order of b(T); nullopt: selected (file comment)
  int max_order = 3;
  bool quadratic = false;              ///< also the g² terms
  std::optional<double> latitude_deg;  ///< subtract the vertical Earth rate; in [−90, 90]
  double order_chi2_sigmas = 3.0;
  double temp_gap_c = 2.0;  ///< positions within this share a temperature (for the order bound)
  double max_spanning_condition = 1e3;
  double max_condition_number = 1e10;  ///< of the column-equilibrated whitened design
  bool IsValid(std::string* why) const;
};

struct GyroGSensitivityModel {
  TemperatureScale scale;
  int offset_order = 0;
  bool quadratic = false;
  /// Per axis: offset Chebyshev coefficients (offset_order + 1), then G's row (3), then the
  /// quadratic terms (5: n_x², n_y², n_x n_y, n_x n_z, n_y n_z) when quadratic.
  std::array<std::vector<double>, 3> coefficients;

  int NumCoefficients() const { return offset_order + 1 + 3 + (quadratic ? 5 : 0); }
  /// b(T) [rad/s].
  Eigen::Vector3d Offset(double temp_c) const;
  /// G [rad/s per g].
  Eigen::Matrix3d G() const;
  /// b(T) + G n (+ quadratic) [rad/s]: the gyro's zero-rate output at T with up direction n.
  Eigen::Vector3d Predict(double temp_c, const Eigen::Vector3d& up) const;
  /// One row of the design: the coefficients' multipliers at (T, n).
  Eigen::VectorXd DesignRow(double temp_c, const Eigen::Vector3d& up) const;
};

struct GyroGSensitivityResult {
  GyroGSensitivityModel model;
  std::array<Eigen::MatrixXd, 3> covariance;          ///< per axis, of its coefficients
  Eigen::Matrix3d g_sigma = Eigen::Matrix3d::Zero();  ///< standard deviations of G
  std::array<double, 3> chi2{}, dof{}, residual_rms_rad_s{};
  std::array<std::vector<double>, 3> residuals_rad_s;  ///< per axis, per observation
  std::vector<std::vector<double>> order_chi2;         ///< [order][axis]: χ² per order tried
  double spanning_condition = 0, condition_number = 0;
  double earth_rate_floor_rad_s = 0;  ///< σ_E (file comment)
  int temperatures = 0;               ///< distinct temperatures (temp_gap_c)
  std::vector<std::string> notes;
};

/// Fits the model. Throws FitError (refusals with the reason) and std::invalid_argument (invalid
/// options, non-finite or non-positive standard errors, up directions that are not unit).
GyroGSensitivityResult FitGyroGSensitivity(std::span<const GyroPositionObservation> observations,
                                           const GyroGSensitivityOptions& options);

}  // namespace thermocal::models
