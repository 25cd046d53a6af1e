#include "thermal_models/firmware_export.h"

#include <fmt/core.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>

#include "thermal_models/check.h"

namespace thermocal::models {
namespace {

constexpr int kFitPoints = 2001;    // Lawson grid
constexpr int kCheckPoints = 4001;  // reported worst case
constexpr int kLawsonIterations = 400;

double ClampedSteadyState(const OffsetModel& m, double temp_c) {
  return m.SteadyState(m.ClampTemperature(temp_c));
}

double EvalMonomials(const std::vector<double>& m, double ref_c, double temp_c) {
  double p = 0.0;
  for (int j = static_cast<int>(m.size()) - 1; j >= 0; --j) p = p * (temp_c - ref_c) + m[j];
  return p;
}

double UniformPoint(double lo, double hi, int n, int i) {
  return i == n - 1 ? hi : lo + (hi - lo) * static_cast<double>(i) / (n - 1);
}

double ToFloat(double v) { return static_cast<double>(static_cast<float>(v)); }

// Range ends rounded to float32 towards the inside, so that the firmware's clamp never reaches
// beyond the calibrated range.
double LowerEndToFloat(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) < v) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return static_cast<double>(f);
}
double UpperEndToFloat(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) > v) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return static_cast<double>(f);
}

// Lawson's iteration (see MinimaxMonomialFit) on the Chebyshev values `a` (n per point) of the
// curve `y`: weights w <- w |e| / sum(w |e|) drive weighted least squares towards minimax. Each
// iteration accumulates the n x n normal equations sum_g w_g a_g a_g^T c = sum_g w_g y_g a_g in
// one pass (no point-by-n temporaries: an export's twelve fits took 80 ms as matrix products).
// N is n when known at compile time (the exports' cubics: N = 4, loops unrolled), else 0.
template <int N>
std::vector<double> LawsonFit(const std::vector<double>& a, const std::vector<double>& y, int n,
                              double negligible) {
  constexpr int kMaxN = kMaxPolyOrder + 1;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxN, kMaxN>;
  using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxN, 1>;
  const int nn = N > 0 ? N : n;
  const std::size_t points = y.size();
  std::vector<double> w(points, 1.0 / static_cast<double>(points)), e(points);
  SmallVector best;
  double best_err = std::numeric_limits<double>::infinity();
  for (int it = 0; it < kLawsonIterations; ++it) {
    Small normal = Small::Zero(nn, nn);
    SmallVector rhs = SmallVector::Zero(nn);
    for (std::size_t g = 0; g < points; ++g) {
      const double* ag = &a[g * nn];
      for (int k = 0; k < nn; ++k) {
        const double wa = w[g] * ag[k];
        rhs[k] += wa * y[g];
        for (int j = 0; j <= k; ++j) normal(k, j) += wa * ag[j];
      }
    }
    const SmallVector c = normal.template selfadjointView<Eigen::Lower>().ldlt().solve(rhs);
    double err = 0.0, sum = 0.0;
    for (std::size_t g = 0; g < points; ++g) {
      const double* ag = &a[g * nn];
      double p = 0.0;
      for (int k = 0; k < nn; ++k) p += ag[k] * c[k];
      e[g] = std::abs(p - y[g]);
      if (!(e[g] <= err)) err = e[g];  // a NaN sticks: the loop then stops
      sum += w[g] * e[g];
    }
    if (!std::isfinite(err)) break;
    if (err < best_err) {
      best_err = err;
      best = c;
    }
    if (err <= negligible) break;
    if (!(sum > 0.0)) break;
    for (std::size_t g = 0; g < points; ++g) w[g] = w[g] * e[g] / sum;
  }
  return std::vector<double>(best.data(), best.data() + best.size());
}

}  // namespace

std::vector<double> MinimaxMonomialFit(const OffsetModel& model, int degree, double lo_c,
                                       double hi_c, double ref_c, double* max_abs_error) {
  if (degree < 0 || degree > kMaxPolyOrder)
    throw std::invalid_argument(
        fmt::format("MinimaxMonomialFit: degree {} outside 0..{}", degree, kMaxPolyOrder));
  if (!(hi_c > lo_c))
    throw std::invalid_argument(
        fmt::format("MinimaxMonomialFit: empty range {} .. {} degC", lo_c, hi_c));
  const TemperatureScale scale{lo_c, hi_c};
  const int n = degree + 1;
  // The Chebyshev values row by row (n per point) and the curve.
  std::vector<double> a(static_cast<std::size_t>(kFitPoints) * n);
  std::vector<double> y(kFitPoints);
  double y_max = 0.0;
  for (int g = 0; g < kFitPoints; ++g) {
    const double t = UniformPoint(lo_c, hi_c, kFitPoints, g);
    ChebyshevValues(scale.ToX(t), n, &a[static_cast<std::size_t>(g) * n]);
    y[g] = ClampedSteadyState(model, t);
    y_max = std::max(y_max, std::abs(y[g]));
  }
  const double negligible = 1e-15 * std::max(y_max, std::numeric_limits<double>::min());
  const std::vector<double> cheb =
      n == 4 ? LawsonFit<4>(a, y, n, negligible) : LawsonFit<0>(a, y, n, negligible);
  if (static_cast<int>(cheb.size()) != n)
    throw FirmwareExportError("polynomial fit failed: the steady-state curve is not finite");
  std::vector<double> mono = ChebyshevToMonomial(cheb, scale, ref_c);
  if (max_abs_error) {
    double worst = 0.0;
    for (int g = 0; g < kCheckPoints; ++g) {
      const double t = UniformPoint(lo_c, hi_c, kCheckPoints, g);
      worst =
          std::max(worst, std::abs(EvalMonomials(mono, ref_c, t) - ClampedSteadyState(model, t)));
    }
    *max_abs_error = worst;
  }
  return mono;
}

std::array<double, 2> CommonRange(const std::vector<const OffsetModel*>& models) {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  for (const OffsetModel* m : models) {
    THERMOCAL_CHECK(m != nullptr, "no model");
    lo = std::max(lo, m->scale().t_min_c);
    hi = std::min(hi, m->scale().t_max_c);
  }
  if (models.empty() || !(hi > lo))
    throw FirmwareExportError(fmt::format(
        "the calibrated ranges of the exported channels have no common part ({} .. {} degC)", lo,
        hi));
  return {lo, hi};
}

Px4SensorCalibration MakePx4Calibration(const std::array<const OffsetModel*, 3>& axes, bool accel) {
  const std::array<double, 2> range = CommonRange({axes[0], axes[1], axes[2]});
  Px4SensorCalibration cal;
  cal.accel = accel;
  cal.t_min_c = LowerEndToFloat(range[0]);
  cal.t_max_c = UpperEndToFloat(range[1]);
  cal.t_ref_c = ToFloat(0.5 * (range[0] + range[1]));
  for (int axis = 0; axis < 3; ++axis) {
    const std::vector<double> m =
        MinimaxMonomialFit(*axes[axis], 3, range[0], range[1], cal.t_ref_c);
    for (int k = 0; k < 4; ++k) cal.x[axis][k] = ToFloat(m[k]);
    if (accel) {
      cal.removed_constant[axis] = m[0];
      cal.x[axis][0] = 0.0;
    }
    double worst = 0.0;
    for (int g = 0; g < kCheckPoints; ++g) {
      const double t = UniformPoint(cal.t_min_c, cal.t_max_c, kCheckPoints, g);
      const double fw = Px4Offset(cal, axis, t) + cal.removed_constant[axis];
      worst = std::max(worst, std::abs(fw - ClampedSteadyState(*axes[axis], t)));
    }
    cal.max_error[axis] = worst;
  }
  return cal;
}

double Px4Offset(const Px4SensorCalibration& cal, int axis, double temp_c) {
  THERMOCAL_CHECK(axis >= 0 && axis < 3, "axis {}", axis);
  // TemperatureCompensation: clip to [min_temp, max_temp], then the cubic in float.
  const float t = static_cast<float>(temp_c);
  const float tmin = static_cast<float>(cal.t_min_c), tmax = static_cast<float>(cal.t_max_c);
  const float tref = static_cast<float>(cal.t_ref_c);
  float delta_temp;
  if (t > tmax)
    delta_temp = tmax - tref;
  else if (t < tmin)
    delta_temp = tmin - tref;
  else
    delta_temp = t - tref;
  const float delta_temp_2 = delta_temp * delta_temp;
  const float delta_temp_3 = delta_temp_2 * delta_temp;
  const auto& x = cal.x[axis];
  const float offset = static_cast<float>(x[0]) + static_cast<float>(x[1]) * delta_temp +
                       static_cast<float>(x[2]) * delta_temp_2 +
                       static_cast<float>(x[3]) * delta_temp_3;
  return static_cast<double>(offset);
}

double ArduPilotPolynomial(const std::array<double, 3>& coeff, double t_min_c, double t_max_c,
                           double temp_c) {
  const float tmin = static_cast<float>(t_min_c), tmax = static_cast<float>(t_max_c);
  const float temperature = std::clamp(static_cast<float>(temp_c), tmin, tmax);
  const float tdiff = temperature - static_cast<float>(kArduPilotReferenceC);
  const float c0 = static_cast<float>(coeff[0]), c1 = static_cast<float>(coeff[1]),
              c2 = static_cast<float>(coeff[2]);
  const float coeff_scale = static_cast<float>(kArduPilotCoeffScale);
  return static_cast<double>((c0 + (c1 + c2 * tdiff) * tdiff) * tdiff * coeff_scale);
}

double ArduPilotCorrection(const std::array<double, 3>& coeff, double t_min_c, double t_max_c,
                           double temp_c, double cal_temp_c) {
  return ArduPilotPolynomial(coeff, t_min_c, t_max_c, temp_c) -
         ArduPilotPolynomial(coeff, t_min_c, t_max_c, cal_temp_c);
}

ArduPilotImuCalibration MakeArduPilotCalibration(const std::array<const OffsetModel*, 3>* gyro,
                                                 const std::array<const OffsetModel*, 3>* accel) {
  std::vector<const OffsetModel*> all;
  if (gyro) all.insert(all.end(), gyro->begin(), gyro->end());
  if (accel) all.insert(all.end(), accel->begin(), accel->end());
  if (all.empty()) throw FirmwareExportError("nothing to export: neither gyro nor accelerometer");
  const std::array<double, 2> range = CommonRange(all);
  ArduPilotImuCalibration cal;
  cal.t_min_c = LowerEndToFloat(range[0]);
  cal.t_max_c = UpperEndToFloat(range[1]);
  cal.has_gyro = gyro != nullptr;
  cal.has_accel = accel != nullptr;
  auto fill = [&](const std::array<const OffsetModel*, 3>& axes,
                  std::array<std::array<double, 3>, 3>& coeff, std::array<double, 3>& error) {
    for (int axis = 0; axis < 3; ++axis) {
      const std::vector<double> m =
          MinimaxMonomialFit(*axes[axis], 3, range[0], range[1], kArduPilotReferenceC);
      for (int k = 0; k < 3; ++k) coeff[axis][k] = ToFloat(m[k + 1] / kArduPilotCoeffScale);
      double worst = 0.0;
      for (int g = 0; g < kCheckPoints; ++g) {
        const double t = UniformPoint(cal.t_min_c, cal.t_max_c, kCheckPoints, g);
        const double fw = ArduPilotPolynomial(coeff[axis], cal.t_min_c, cal.t_max_c, t) + m[0];
        worst = std::max(worst, std::abs(fw - ClampedSteadyState(*axes[axis], t)));
      }
      error[axis] = worst;
    }
  };
  if (gyro) fill(*gyro, cal.gyr, cal.gyr_error);
  if (accel) fill(*accel, cal.acc, cal.acc_error);
  return cal;
}

}  // namespace thermocal::models
