#pragma once
/// \file offset_model.h
/// \brief The thermal offset model of one sensor channel: polynomial in temperature, dT/dt term,
/// optional Gaussian RBFs, optional linear time drift. Written once, templated on the scalar.
///
/// \f[
///   \mathrm{offset}(T, \dot T, t) = \sum_{k=0}^{N} a_k P_k(x)
///     + \dot T \sum_{j=0}^{J} d_j P_j(x)
///     + \sum_{i=0}^{R-1} w_i \exp\!\left(-\frac{(T-\mu_i)^2}{2\sigma_i^2}\right)
///     + e\,(t - t_0)
/// \f]
/// with \f$x = \f$ TemperatureScale::ToX(T) (x in [-1, 1] over the calibrated range) and
/// \f$P_k\f$ the Chebyshev polynomials of thermal_models/basis.h.
///
/// Units (channel unit U = rad/s for gyros, m/s^2 for accelerometers):
///   T [degC], Tdot [degC/s], t [s];  a_k [U], d_j [U/(degC/s)], w_i [U], mu_i [degC],
///   sigma_i [degC], e [U/s].
///
/// Terms (OffsetTerms): the polynomial is always present (order N >= 0); the dT/dt term
/// (Kozlov, Tarygin & Golovan 2016: coefficients on the time derivative of temperature) has its own
/// order J in 0..2 or is off; R Gaussian RBFs (Ding et al., Sensors 14(10) 2014) or none; the drift
/// (Golovatyy 2008) on or off. A lag tau of the element behind the thermometer appears as
/// d(T) = -tau * b'(T): a temperature-dependent dT/dt coefficient.
///
/// Flat parameter layout (ParameterLayout, one contiguous vector):
///   [ a_0 .. a_N | d_0 .. d_J | w_0 mu_0 sigma_0 | w_1 mu_1 sigma_1 | ... | e ]
/// Absent terms take no slots. Use the named index helpers, never raw numbers.
///
/// The steady-state curve is the offset at Tdot = 0 without the drift term (the drift is a
/// nuisance of the calibration run, see OffsetModel::SteadyState). It is what LUTs and firmware
/// exports carry.
///
/// WARNING: the model extrapolates polynomially outside the calibrated range. Callers that apply it
/// to data (compensate, LUT) must clamp the temperature with ClampTemperature() first.
/// WARNING: d_j multiplies Tdot in degC per SECOND: 1 degC/min is 1/60 degC/s.

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "thermal_models/basis.h"
#include "thermal_models/check.h"

namespace thermocal::models {

inline constexpr int kMaxPolyOrder = 10;  ///< highest polynomial order accepted
inline constexpr int kMaxDtdtOrder = 2;   ///< highest order of the dT/dt coefficient polynomial
inline constexpr int kMaxRbfCount = 8;    ///< most Gaussian RBFs accepted

/// Which terms the model has.
struct OffsetTerms {
  int poly_order = 3;   ///< N: order of the temperature polynomial, 0..kMaxPolyOrder
  int dtdt_order = -1;  ///< J: order of the dT/dt coefficient polynomial, -1 = term off, 0..2
  int rbf_count = 0;    ///< R: number of Gaussian RBFs, 0 = term off
  bool drift = false;   ///< linear time drift e (t - t0)

  bool has_dtdt() const { return dtdt_order >= 0; }
  bool has_rbf() const { return rbf_count > 0; }
  int num_poly() const { return poly_order + 1; }
  int num_dtdt() const { return has_dtdt() ? dtdt_order + 1 : 0; }
  int num_parameters() const { return num_poly() + num_dtdt() + 3 * rbf_count + (drift ? 1 : 0); }

  /// false with a reason naming the field, its value and the rule when out of range.
  bool IsValid(std::string* why) const;
  /// Short label, e.g. "poly3", "poly3+dtdt1+rbf2+drift".
  std::string Label() const;
  bool operator==(const OffsetTerms&) const = default;
};

/// Index helpers of the flat parameter vector (see the file comment for the layout).
class ParameterLayout {
 public:
  ParameterLayout() : ParameterLayout(OffsetTerms{}) {}
  explicit ParameterLayout(const OffsetTerms& terms)
      : terms_(terms),
        dtdt_begin_(terms.num_poly()),
        rbf_begin_(dtdt_begin_ + terms.num_dtdt()),
        drift_index_(rbf_begin_ + 3 * terms.rbf_count),
        size_(terms.num_parameters()) {}

  int size() const { return size_; }
  int Poly(int k) const {
    THERMOCAL_CHECK(k >= 0 && k <= terms_.poly_order, "polynomial index {} of order {}", k,
                    terms_.poly_order);
    return k;
  }
  int Dtdt(int j) const {
    THERMOCAL_CHECK(terms_.has_dtdt() && j >= 0 && j <= terms_.dtdt_order,
                    "dT/dt index {} of order {}", j, terms_.dtdt_order);
    return dtdt_begin_ + j;
  }
  int RbfWeight(int i) const {
    THERMOCAL_CHECK(i >= 0 && i < terms_.rbf_count, "RBF index {} of {}", i, terms_.rbf_count);
    return rbf_begin_ + 3 * i;
  }
  int RbfCentre(int i) const { return RbfWeight(i) + 1; }
  int RbfWidth(int i) const { return RbfWeight(i) + 2; }
  int Drift() const {
    THERMOCAL_CHECK(terms_.drift, "drift index of a model without drift");
    return drift_index_;
  }
  /// Parameters the offset is linear in: everything except RBF centres and widths.
  bool IsLinear(int index) const {
    if (index < rbf_begin_ || index >= drift_index_) return true;
    return (index - rbf_begin_) % 3 == 0;
  }
  /// Human-readable name: "a0", "d1", "rbf0.weight", "rbf0.centre_c", "rbf0.width_c", "drift".
  std::string Name(int index) const;
  const OffsetTerms& terms() const { return terms_; }

 private:
  OffsetTerms terms_;
  int dtdt_begin_ = 0, rbf_begin_ = 0, drift_index_ = 0, size_ = 0;
};

/// The offset model of one channel: terms, calibrated range, time origin, parameters and their
/// covariance.
class OffsetModel {
 public:
  OffsetModel() = default;
  /// Parameters start at zero (all-zero parameters give zero offset); RBF widths start at a
  /// tenth of the span so that a freshly built model is evaluable.
  OffsetModel(const OffsetTerms& terms, const TemperatureScale& scale, double time_origin_s = 0.0);

  const OffsetTerms& terms() const { return layout_.terms(); }
  const ParameterLayout& layout() const { return layout_; }
  /// Calibrated range: x in [-1, 1] maps onto [t_min_c, t_max_c].
  const TemperatureScale& scale() const { return scale_; }
  double time_origin_s() const { return time_origin_s_; }

  const std::vector<double>& parameters() const { return parameters_; }
  /// Size must equal layout().size().
  void set_parameters(std::vector<double> p);
  double parameter(int index) const { return parameters_[index]; }

  /// Covariance of the parameters (layout().size() square), empty when unknown.
  const Eigen::MatrixXd& covariance() const { return covariance_; }
  void set_covariance(Eigen::MatrixXd c);
  bool has_covariance() const { return covariance_.size() > 0; }

  /// The model for any scalar (double, ceres::Jet): `p` points at layout().size() parameters.
  /// Inputs are passed as T so that a caller may differentiate with respect to them too.
  template <typename T>
  T Evaluate(const T* p, const T& temp_c, const T& dtdt_c_per_s, const T& time_s) const {
    using std::exp;
    const OffsetTerms& t = layout_.terms();
    const T x = scale_.ToX(temp_c);
    T out = ChebyshevSum(x, t.num_poly(), p + layout_.Poly(0));
    if (t.has_dtdt()) out += dtdt_c_per_s * ChebyshevSum(x, t.num_dtdt(), p + layout_.Dtdt(0));
    for (int i = 0; i < t.rbf_count; ++i) {
      const T u = (temp_c - p[layout_.RbfCentre(i)]) / p[layout_.RbfWidth(i)];
      out += p[layout_.RbfWeight(i)] * exp(T(-0.5) * u * u);
    }
    if (t.drift) out += p[layout_.Drift()] * (time_s - T(time_origin_s_));
    return out;
  }

  /// Offset with the stored parameters [U]. d_offset_d_params (optional) receives
  /// layout().size() partial derivatives (analytic, Gradient()).
  double Offset(double temp_c, double dtdt_c_per_s, double time_s,
                double* d_offset_d_params = nullptr) const;

  /// The layout().size() partial derivatives d offset / d p at (T, Tdot, t), analytic. For the
  /// linear parameters (ParameterLayout::IsLinear) they are the basis functions themselves,
  /// independent of the parameters: P_k(x), Tdot P_j(x), the Gaussians, t - t0. The fitter's
  /// design matrix is made of them (thermal_models/src/linear_design.h), so the basis is written
  /// here only.
  void Gradient(double temp_c, double dtdt_c_per_s, double time_s, double* d_offset_d_params) const;
  /// The same at the parameters `p` (layout().size() of them) instead of the stored ones.
  void Gradient(const double* p, double temp_c, double dtdt_c_per_s, double time_s,
                double* d_offset_d_params) const;
  /// Evaluate(p, ...) (the same operations in the same order, so the same double) and
  /// Gradient(p, ...) together, each Gaussian computed once: the fit's residuals and analytic
  /// Jacobian (internal/offset_costs.h OffsetResiduals).
  double ValueAndGradient(const double* p, double temp_c, double dtdt_c_per_s, double time_s,
                          double* d_offset_d_params) const;

  /// Steady-state curve [U]: Tdot = 0 and no drift (the drift term is evaluated at t = t0).
  double SteadyState(double temp_c, double* d_offset_d_params = nullptr) const {
    return Offset(temp_c, 0.0, time_origin_s_, d_offset_d_params);
  }

  /// Standard deviation of the steady-state curve from the parameter covariance [U]
  /// (first-order propagation g^T C g); NaN without covariance.
  double SteadyStateStdDev(double temp_c) const;
  /// Standard deviation of the full offset at (T, Tdot, t) [U]; NaN without covariance.
  double OffsetStdDev(double temp_c, double dtdt_c_per_s, double time_s) const;

  struct Band {
    double offset = 0, lower = 0, upper = 0;  ///< [U]
    double half_width = 0;                    ///< 1.96 sigma [U]
  };
  /// 95 % band (normal approximation: +-1.96 sigma) of the steady-state curve. NaN bounds without
  /// covariance.
  Band SteadyStateBand95(double temp_c) const;

  /// Clamps to the calibrated range; `clamped` (optional) says whether it had to.
  double ClampTemperature(double temp_c, bool* clamped = nullptr) const {
    const double c = std::clamp(temp_c, scale_.t_min_c, scale_.t_max_c);
    if (clamped) *clamped = c != temp_c;
    return c;
  }

  /// Exact monomial coefficients m_0.. m_N of the POLYNOMIAL part about ref_c:
  /// sum_k a_k P_k(x(T)) = sum_j m_j (T - ref_c)^j. Leaves out dT/dt, RBF and drift terms.
  std::vector<double> PolynomialMonomials(double ref_c) const;

  /// Best polynomial of `degree` in (T - ref_c), least squares on a dense Chebyshev grid over the
  /// calibrated range, to the FULL steady-state curve (RBFs included). For exports to firmware that
  /// evaluates a cubic. `max_abs_error` (optional) receives the worst difference on a fine uniform
  /// grid over the range [U]. Exact (error at rounding level) when the model is a polynomial of
  /// degree <= `degree` without RBF.
  std::vector<double> SteadyStateMonomialFit(int degree, double ref_c,
                                             double* max_abs_error = nullptr) const;

 private:
  ParameterLayout layout_;
  TemperatureScale scale_;
  double time_origin_s_ = 0.0;
  std::vector<double> parameters_ = std::vector<double>(4, 0.0);
  Eigen::MatrixXd covariance_;
};

/// Number of uniform intervals SteadyStateSpan samples the range with.
inline constexpr int kSteadyStateSpanIntervals = 2000;

/// The span max - min [U] of `model`'s steady-state curve over [lo_c, hi_c] (each temperature
/// clamped to the calibrated range), sampled at kSteadyStateSpanIntervals + 1 uniform points: the
/// scale against which bounds given relative to the curve ("0.1%" of it) are resolved. 0 when
/// hi_c <= lo_c.
double SteadyStateSpan(const OffsetModel& model, double lo_c, double hi_c);

}  // namespace thermocal::models
