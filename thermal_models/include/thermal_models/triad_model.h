#pragma once
/// \file triad_model.h
/// \brief The accelerometer triad against temperature: scale factors, non-orthogonality and
/// offsets, each a Chebyshev polynomial in temperature (issue 11, the scalar |g| method).
///
/// ## Model
/// \f[
///   f = K(T)\,\big(a - b(T)\big), \qquad
///   K = \begin{pmatrix} k_x & k_{xy} & k_{xz} \\ 0 & k_y & k_{yz} \\ 0 & 0 & k_z \end{pmatrix}
/// \f]
/// a the raw accelerometer vector [m/s^2], b(T) the offsets [m/s^2], f the corrected specific
/// force in an orthonormal frame tied to the triad. The diagonal holds the scale factors (1 for a
/// perfect axis; a scale-factor error δM of the universal model, X = (1 + δM)(A⁻¹ X* + δX), gives
/// k ≈ 1 − δM), the three entries above it the non-orthogonality (dimensionless, ≈ the angle in
/// rad by which an axis leans from perpendicular, sign such that K removes it).
///
/// Each of the nine entries p(T) = Σ_j c_j T_j(x), x = (2T − T_max − T_min) / (T_max − T_min)
/// (basis.h); T is clamped to [T_min, T_max] (firmware clamps likewise: no extrapolation).
///
/// ## Why upper-triangular (the rotation is not observable)
/// The scalar method's only reference is |f| = g. For any rotation Q, |Q K (a − b)| = |K (a − b)|:
/// a general K (9 entries) is determined only up to a rotation, three of its degrees of freedom
/// are invisible to |g|. The convention fixing them: K is upper-triangular with a positive
/// diagonal (every matrix is a rotation times exactly one such matrix: the QR decomposition), i.e.
/// the frame's z axis is the sensor's z axis, its y axis lies in the plane of the sensor's y and z
/// axes, and x completes it. That frame is not the case's frame: aligning the triad with the
/// vehicle (a rotation) needs an external reference and is not part of this calibration.
///
/// ## Parameter layout
/// TriadLayout holds the Chebyshev order of each parameter; the coefficient vector is the
/// parameters' coefficients one after the other in TriadParameter order (kScaleX's c_0 ..
/// c_{n_0}, then kScaleY's, ...). TriadLayout::Offset(p) is the first index of parameter p.
///
/// WARNING: k_x is a scale *factor* (≈ 1), not the error; and the offsets are subtracted before
/// K is applied (b is in raw units, as the offset-only model's).

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "thermal_models/basis.h"

namespace thermocal::models {

/// The nine parameters of the triad, in layout order.
enum class TriadParameter : int {
  kScaleX = 0,  ///< k_x, scale factor of x (≈ 1) [-]
  kScaleY,      ///< k_y [-]
  kScaleZ,      ///< k_z [-]
  kNonOrthXY,   ///< k_xy, row x column y [-] (≈ rad)
  kNonOrthXZ,   ///< k_xz [-]
  kNonOrthYZ,   ///< k_yz [-]
  kOffsetX,     ///< b_x [m/s^2]
  kOffsetY,     ///< b_y [m/s^2]
  kOffsetZ,     ///< b_z [m/s^2]
};
inline constexpr int kNumTriadParameters = 9;
inline constexpr int kMaxTriadOrder = 8;  ///< highest Chebyshev order of one parameter

/// "scale_x", "scale_y", "scale_z", "non_orth_xy", "non_orth_xz", "non_orth_yz", "offset_x", ...
std::string_view ToString(TriadParameter p);
/// Row and column of a K entry (p < kOffsetX).
inline constexpr std::array<std::array<int, 2>, 6> kTriadKEntry = {
    {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}}};

/// Chebyshev orders per parameter and the flat coefficient layout.
struct TriadLayout {
  std::array<int, kNumTriadParameters> order{};  ///< order n_p (n_p + 1 coefficients), >= 0

  int Count(int p) const { return order[static_cast<std::size_t>(p)] + 1; }
  int Offset(int p) const {
    int o = 0;
    for (int q = 0; q < p; ++q) o += Count(q);
    return o;
  }
  int Size() const { return Offset(kNumTriadParameters); }
  /// Every order in [0, kMaxTriadOrder]; `why` names the parameter otherwise.
  bool IsValid(std::string* why) const;
  /// "scale 2/2/1, non-orth 0/0/0, offset 3/3/2"
  std::string ToString() const;
  /// All nine of one order.
  static TriadLayout Uniform(int n) {
    TriadLayout l;
    l.order.fill(n);
    return l;
  }
};

/// The fitted triad: the temperature scale, the layout and the coefficients.
struct TriadModel {
  TemperatureScale scale;
  TriadLayout layout;
  std::vector<double> coefficients;  ///< layout.Size() values

  /// K = I, b = 0: every scale factor's c_0 = 1, everything else 0.
  static TriadModel Identity(const TemperatureScale& scale, const TriadLayout& layout);
  /// The same model with `layout` (orders may grow or shrink; coefficients beyond an order are
  /// dropped, new ones are 0).
  TriadModel WithLayout(const TriadLayout& layout) const;

  /// Basis variable of T, clamped to [-1, 1].
  double X(double temp_c) const { return std::clamp(scale.ToX(temp_c), -1.0, 1.0); }

  /// Parameter p at basis variable x from coefficient vector c (any scalar: double, ceres::Jet).
  template <typename S>
  S Parameter(const S* c, int p, double x) const {
    const int n = layout.Count(p);
    const S* cp = c + layout.Offset(p);
    // Clenshaw on the coefficients (which carry the scalar type) at a plain double x.
    S b1(0.0), b2(0.0);
    for (int k = n - 1; k >= 1; --k) {
      S b0 = 2.0 * x * b1 - b2 + cp[k];
      b2 = b1;
      b1 = b0;
    }
    return x * b1 - b2 + cp[0];
  }

  /// The corrected vector f = K(T)(a − b(T)) from coefficient vector c.
  template <typename S>
  void Correct(const S* c, double temp_c, const double* raw, S* out) const {
    const double x = X(temp_c);
    S d[3];
    for (int i = 0; i < 3; ++i)
      d[i] = raw[i] - Parameter(c, static_cast<int>(TriadParameter::kOffsetX) + i, x);
    out[0] = Parameter(c, 0, x) * d[0] + Parameter(c, 3, x) * d[1] + Parameter(c, 4, x) * d[2];
    out[1] = Parameter(c, 1, x) * d[1] + Parameter(c, 5, x) * d[2];
    out[2] = Parameter(c, 2, x) * d[2];
  }

  /// Value of parameter p at T (this model's coefficients).
  double ParameterAt(TriadParameter p, double temp_c) const {
    return Parameter(coefficients.data(), static_cast<int>(p), X(temp_c));
  }
  Eigen::Matrix3d K(double temp_c) const;
  Eigen::Vector3d Offset(double temp_c) const;
  /// corrected = K(T)(raw − b(T)) [m/s^2]
  Eigen::Vector3d Correct(double temp_c, const Eigen::Vector3d& raw) const;

  /// Norm residual r = |K(T)(a − b(T))| − g [m/s^2] at coefficients c (layout.Size() values) and
  /// its gradient dr/dc (analytic; layout.Size() values) when d_r_d_c is not null.
  double NormResidual(const double* c, double temp_c, const Eigen::Vector3d& raw,
                      double gravity_m_s2, double* d_r_d_c = nullptr) const;
};

}  // namespace thermocal::models
