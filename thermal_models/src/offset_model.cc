#include "thermal_models/offset_model.h"

#include <fmt/core.h>
#include <Eigen/Dense>

#include <algorithm>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace thermocal::models {

bool OffsetTerms::IsValid(std::string* why) const {
  auto fail = [&](const std::string& s) {
    if (why) *why = s;
    return false;
  };
  if (poly_order < 0 || poly_order > kMaxPolyOrder)
    return fail("poly_order = " + std::to_string(poly_order) + " must be in 0.." +
                std::to_string(kMaxPolyOrder));
  if (dtdt_order < -1 || dtdt_order > kMaxDtdtOrder)
    return fail("dtdt_order = " + std::to_string(dtdt_order) + " must be -1 (off) or 0.." +
                std::to_string(kMaxDtdtOrder));
  if (rbf_count < 0 || rbf_count > kMaxRbfCount)
    return fail("rbf_count = " + std::to_string(rbf_count) + " must be in 0.." +
                std::to_string(kMaxRbfCount));
  return true;
}

std::string OffsetTerms::Label() const {
  std::string s = "poly" + std::to_string(poly_order);
  if (has_dtdt()) s += "+dtdt" + std::to_string(dtdt_order);
  if (has_rbf()) s += "+rbf" + std::to_string(rbf_count);
  if (drift) s += "+drift";
  return s;
}

std::string ParameterLayout::Name(int index) const {
  THERMOCAL_CHECK(index >= 0 && index < size_, "parameter index {} of {}", index, size_);
  if (index < dtdt_begin_) return fmt::format("a{}", index);
  if (index < rbf_begin_) return fmt::format("d{}", index - dtdt_begin_);
  if (index < drift_index_) {
    const int i = (index - rbf_begin_) / 3, r = (index - rbf_begin_) % 3;
    static const char* kField[3] = {"weight", "centre_c", "width_c"};
    return fmt::format("rbf{}.{}", i, kField[r]);
  }
  return "drift";
}

OffsetModel::OffsetModel(const OffsetTerms& terms, const TemperatureScale& scale,
                         double time_origin_s)
    : layout_(terms), scale_(scale), time_origin_s_(time_origin_s) {
  std::string why;
  if (!terms.IsValid(&why)) throw std::invalid_argument("OffsetModel: " + why);
  if (!scale.IsValid())
    throw std::invalid_argument("OffsetModel: empty calibrated range [" +
                                std::to_string(scale.t_min_c) + ", " +
                                std::to_string(scale.t_max_c) + "] degC");
  parameters_.assign(layout_.size(), 0.0);
  for (int i = 0; i < terms.rbf_count; ++i) {
    parameters_[layout_.RbfCentre(i)] = scale.mid_c();
    parameters_[layout_.RbfWidth(i)] = 0.1 * (scale.t_max_c - scale.t_min_c);
  }
}

void OffsetModel::set_parameters(std::vector<double> p) {
  if (static_cast<int>(p.size()) != layout_.size())
    throw std::invalid_argument("OffsetModel::set_parameters: " + std::to_string(p.size()) +
                                " values for " + std::to_string(layout_.size()) + " parameters");
  parameters_ = std::move(p);
}

void OffsetModel::set_covariance(Eigen::MatrixXd c) {
  if (c.size() != 0 && (c.rows() != layout_.size() || c.cols() != layout_.size()))
    throw std::invalid_argument("OffsetModel::set_covariance: " + std::to_string(c.rows()) + "x" +
                                std::to_string(c.cols()) + " for " +
                                std::to_string(layout_.size()) + " parameters");
  covariance_ = std::move(c);
}

double OffsetModel::Offset(double temp_c, double dtdt_c_per_s, double time_s,
                           double* d_offset_d_params) const {
  if (d_offset_d_params) Gradient(temp_c, dtdt_c_per_s, time_s, d_offset_d_params);
  return Evaluate(parameters_.data(), temp_c, dtdt_c_per_s, time_s);
}

void OffsetModel::Gradient(double temp_c, double dtdt_c_per_s, double time_s,
                           double* d_offset_d_params) const {
  Gradient(parameters_.data(), temp_c, dtdt_c_per_s, time_s, d_offset_d_params);
}

void OffsetModel::Gradient(const double* p, double temp_c, double dtdt_c_per_s, double time_s,
                           double* d_offset_d_params) const {
  const OffsetTerms& t = terms();
  // The dT/dt polynomial may be of a higher order than the temperature polynomial (poly1+dtdt2).
  double basis[kMaxPolyOrder + 1];
  ChebyshevValues(scale_.ToX(temp_c), std::max(t.num_poly(), t.num_dtdt()), basis);
  for (int k = 0; k < t.num_poly(); ++k) d_offset_d_params[layout_.Poly(k)] = basis[k];
  for (int j = 0; j < t.num_dtdt(); ++j)
    d_offset_d_params[layout_.Dtdt(j)] = dtdt_c_per_s * basis[j];
  for (int i = 0; i < t.rbf_count; ++i) {
    const double w = p[layout_.RbfWeight(i)];
    const double mu = p[layout_.RbfCentre(i)];
    const double s = p[layout_.RbfWidth(i)];
    const double u = (temp_c - mu) / s;
    const double g = std::exp(-0.5 * u * u);
    d_offset_d_params[layout_.RbfWeight(i)] = g;
    d_offset_d_params[layout_.RbfCentre(i)] = w * g * u / s;
    d_offset_d_params[layout_.RbfWidth(i)] = w * g * u * u / s;
  }
  if (t.drift) d_offset_d_params[layout_.Drift()] = time_s - time_origin_s_;
}

double OffsetModel::ValueAndGradient(const double* p, double temp_c, double dtdt_c_per_s,
                                     double time_s, double* d_offset_d_params) const {
  const OffsetTerms& t = terms();
  const double x = scale_.ToX(temp_c);
  double basis[kMaxPolyOrder + 1];
  ChebyshevValues(x, std::max(t.num_poly(), t.num_dtdt()), basis);
  for (int k = 0; k < t.num_poly(); ++k) d_offset_d_params[layout_.Poly(k)] = basis[k];
  for (int j = 0; j < t.num_dtdt(); ++j)
    d_offset_d_params[layout_.Dtdt(j)] = dtdt_c_per_s * basis[j];
  // The value as Evaluate<double> computes it (Clenshaw sums, then the terms in its order).
  double out = ChebyshevSum(x, t.num_poly(), p + layout_.Poly(0));
  if (t.has_dtdt()) out += dtdt_c_per_s * ChebyshevSum(x, t.num_dtdt(), p + layout_.Dtdt(0));
  for (int i = 0; i < t.rbf_count; ++i) {
    const double w = p[layout_.RbfWeight(i)];
    const double mu = p[layout_.RbfCentre(i)];
    const double s = p[layout_.RbfWidth(i)];
    const double u = (temp_c - mu) / s;
    const double g = std::exp(-0.5 * u * u);
    out += w * g;
    d_offset_d_params[layout_.RbfWeight(i)] = g;
    d_offset_d_params[layout_.RbfCentre(i)] = w * g * u / s;
    d_offset_d_params[layout_.RbfWidth(i)] = w * g * u * u / s;
  }
  if (t.drift) {
    out += p[layout_.Drift()] * (time_s - time_origin_s_);
    d_offset_d_params[layout_.Drift()] = time_s - time_origin_s_;
  }
  return out;
}

double OffsetModel::OffsetStdDev(double temp_c, double dtdt_c_per_s, double time_s) const {
  if (!has_covariance()) return std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd g(layout_.size());
  Offset(temp_c, dtdt_c_per_s, time_s, g.data());
  const double var = g.dot(covariance_ * g);
  return std::sqrt(std::max(var, 0.0));
}

double OffsetModel::SteadyStateStdDev(double temp_c) const {
  return OffsetStdDev(temp_c, 0.0, time_origin_s_);
}

OffsetModel::Band OffsetModel::SteadyStateBand95(double temp_c) const {
  constexpr double kZ95 = 1.959963984540054;
  Band b;
  b.offset = SteadyState(temp_c);
  b.half_width = kZ95 * SteadyStateStdDev(temp_c);
  b.lower = b.offset - b.half_width;
  b.upper = b.offset + b.half_width;
  return b;
}

std::vector<double> OffsetModel::PolynomialMonomials(double ref_c) const {
  const std::vector<double> cheb(parameters_.begin(), parameters_.begin() + terms().num_poly());
  return ChebyshevToMonomial(cheb, scale_, ref_c);
}

std::vector<double> OffsetModel::SteadyStateMonomialFit(int degree, double ref_c,
                                                        double* max_abs_error) const {
  if (degree < 0 || degree > kMaxPolyOrder)
    throw std::invalid_argument("SteadyStateMonomialFit: degree " + std::to_string(degree) +
                                " outside 0.." + std::to_string(kMaxPolyOrder));
  // Fit in the Chebyshev basis (well conditioned), then convert exactly to monomials.
  const int n_grid = 512;
  const int n = degree + 1;
  Eigen::MatrixXd a(n_grid, n);
  Eigen::VectorXd y(n_grid);
  for (int g = 0; g < n_grid; ++g) {
    const double x = std::cos(std::numbers::pi * (g + 0.5) / n_grid);  // Chebyshev nodes
    double v[kMaxPolyOrder + 1];
    ChebyshevValues(x, n, v);
    for (int k = 0; k < n; ++k) a(g, k) = v[k];
    y[g] = SteadyState(scale_.FromX(x));
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(y);
  const std::vector<double> cheb(c.data(), c.data() + n);
  std::vector<double> mono = ChebyshevToMonomial(cheb, scale_, ref_c);
  if (max_abs_error) {
    double worst = 0.0;
    const int n_check = 2001;
    for (int g = 0; g < n_check; ++g) {
      const double temp = scale_.t_min_c + (scale_.t_max_c - scale_.t_min_c) * g / (n_check - 1);
      double p = 0.0;
      for (int j = n - 1; j >= 0; --j) p = p * (temp - ref_c) + mono[j];
      worst = std::max(worst, std::abs(p - SteadyState(temp)));
    }
    *max_abs_error = worst;
  }
  return mono;
}

double SteadyStateSpan(const OffsetModel& model, double lo_c, double hi_c) {
  if (!(hi_c > lo_c)) return 0.0;
  double mn = std::numeric_limits<double>::infinity(), mx = -mn;
  for (int g = 0; g <= kSteadyStateSpanIntervals; ++g) {
    const double v = model.SteadyState(
        model.ClampTemperature(lo_c + (hi_c - lo_c) * g / double(kSteadyStateSpanIntervals)));
    mn = std::min(mn, v);
    mx = std::max(mx, v);
  }
  return mx - mn;
}

}  // namespace thermocal::models
