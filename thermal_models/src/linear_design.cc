#include "linear_design.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>

#include "thermal_models/offset_fit.h"

namespace thermocal::models {
namespace internal {

TemperatureScale ScaleOf(const FitData& d) {
  TemperatureScale s;
  if (std::isfinite(d.temp_min_c) && std::isfinite(d.temp_max_c) && d.temp_max_c > d.temp_min_c) {
    s.t_min_c = d.temp_min_c;
    s.t_max_c = d.temp_max_c;
  } else {
    const auto [lo, hi] = std::minmax_element(d.temp_c.begin(), d.temp_c.end());
    s.t_min_c = *lo;
    s.t_max_c = *hi;
  }
  return s;
}

double TimeOrigin(const FitData& d) {
  if (std::isfinite(d.start_time_s)) return d.start_time_s;
  return *std::min_element(d.time_s.begin(), d.time_s.end());
}

std::vector<int> LinearIndices(const ParameterLayout& layout) {
  std::vector<int> idx;
  for (int i = 0; i < layout.size(); ++i)
    if (layout.IsLinear(i)) idx.push_back(i);
  return idx;
}

Eigen::MatrixXd GradientColumns(const FitData& d, const OffsetModel& model,
                                const std::vector<int>& params) {
  const Eigen::Index m = static_cast<Eigen::Index>(d.size());
  Eigen::MatrixXd x(m, static_cast<Eigen::Index>(params.size()));
  std::vector<double> g(static_cast<std::size_t>(model.layout().size()));
  for (Eigen::Index i = 0; i < m; ++i) {
    model.Gradient(d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i], g.data());
    for (std::size_t j = 0; j < params.size(); ++j)
      x(i, static_cast<Eigen::Index>(j)) = g[static_cast<std::size_t>(params[j])];
  }
  return x;
}

Eigen::MatrixXd LinearDesign(const FitData& d, const OffsetModel& model) {
  return GradientColumns(d, model, LinearIndices(model.layout()));
}

double ConditionOf(const Eigen::MatrixXd& r) {
  if (r.cols() == 0) return 1.0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(r);
  const auto& s = svd.singularValues();
  const double smin = s[s.size() - 1];
  return smin > 0 ? s[0] / smin : std::numeric_limits<double>::infinity();
}

namespace {

// The weighted least-squares solution of SolveWls, and (when `condition` is not null) the
// condition number of the column-equilibrated sqrt(W) X.
Eigen::VectorXd SolveScaled(const Eigen::MatrixXd& x, const Eigen::VectorXd& y,
                            const Eigen::VectorXd& w, double* condition) {
  const Eigen::VectorXd sw = w.cwiseSqrt();
  Eigen::MatrixXd a = sw.asDiagonal() * x;
  Eigen::VectorXd scale(a.cols());
  for (Eigen::Index j = 0; j < a.cols(); ++j) {
    const double n = a.col(j).norm();
    scale[j] = n > 0 ? 1.0 / n : 1.0;
  }
  a = a * scale.asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (condition) {
    const Eigen::MatrixXd r = qr.matrixR().topRows(a.cols()).triangularView<Eigen::Upper>();
    *condition = ConditionOf(r);
  }
  return scale.asDiagonal() * qr.solve(sw.cwiseProduct(y));
}

}  // namespace

WlsSolution SolveWls(const Eigen::MatrixXd& x, const Eigen::VectorXd& y, const Eigen::VectorXd& w) {
  WlsSolution s;
  s.beta = SolveScaled(x, y, w, &s.condition_number);
  return s;
}

// The same solution as SolveWls without its condition number (an SVD this caller does not need:
// the observability checks call it for every polynomial order of every fit).
double IndependentRms(const Eigen::MatrixXd& x, const Eigen::VectorXd& v,
                      const Eigen::VectorXd& w) {
  const Eigen::VectorXd beta = SolveScaled(x, v, w, nullptr);
  const Eigen::VectorXd r = v - x * beta;
  return std::sqrt(r.cwiseProduct(r).dot(w) / w.sum());
}

double WeightedStd(const Eigen::VectorXd& v, const Eigen::VectorXd& w) {
  const double mean = v.dot(w) / w.sum();
  const Eigen::VectorXd c = v.array() - mean;
  return std::sqrt(c.cwiseProduct(c).dot(w) / w.sum());
}

double LinearFit(const FitData& d, const Eigen::VectorXd& y, const Eigen::VectorXd& w,
                 OffsetModel* model) {
  std::vector<double> p = model->parameters();
  const std::vector<int> idx = LinearIndices(model->layout());
  const WlsSolution s = SolveWls(GradientColumns(d, *model, idx), y, w);
  for (std::size_t j = 0; j < idx.size(); ++j) p[idx[j]] = s.beta[static_cast<Eigen::Index>(j)];
  model->set_parameters(p);
  return s.condition_number;
}

Eigen::VectorXd Residuals(const FitData& d, const OffsetModel& model) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(d.size()));
  for (std::size_t i = 0; i < d.size(); ++i)
    r[static_cast<Eigen::Index>(i)] =
        d.value[i] - model.Offset(d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i]);
  return r;
}

}  // namespace internal

// ----- weights ----------------------------------------------------------------------------------

std::vector<double> FitWeights(const FitData& d, const OffsetFitOptions& o) {
  std::vector<double> w(d.size(), 0.0);
  if (d.size() == 0) return w;
  if (o.weighting == Weighting::kTime) {
    for (std::size_t i = 0; i < d.size(); ++i) w[i] = d.count[i];
  } else {
    const TemperatureScale s = internal::ScaleOf(d);
    std::map<std::pair<long, int>, double> cell;
    auto key = [&](std::size_t i) {
      return std::make_pair(
          static_cast<long>(std::floor((d.temp_c[i] - s.t_min_c) / o.weight_bin_c)),
          static_cast<int>(d.branch[i]));
    };
    for (std::size_t i = 0; i < d.size(); ++i) cell[key(i)] += d.count[i];
    for (std::size_t i = 0; i < d.size(); ++i) w[i] = d.count[i] / cell[key(i)];
  }
  const double sum = std::accumulate(w.begin(), w.end(), 0.0);
  for (double& v : w) v *= static_cast<double>(d.size()) / sum;
  return w;
}

}  // namespace thermocal::models
