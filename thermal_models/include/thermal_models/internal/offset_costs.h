#pragma once
/// \file offset_costs.h
/// \brief Ceres cost functions of the offset fit (offset_solve.cc) and the Jacobian tests.
///
/// All act on ONE parameter block: the model's flat parameter vector (OffsetModel layout). The
/// fit's residuals (OffsetResiduals) use the analytic OffsetModel::Gradient; OffsetResidual, the
/// same residual by automatic differentiation of the templated OffsetModel::Evaluate, is the
/// reference the tests check it against.
/// Requires Ceres (thermal_models links it privately; tests link it themselves).

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/offset_model.h"

namespace thermocal::models {

/// r = sqrt(w) * (y - offset(T, Tdot, t; p)) for one observation.
struct OffsetResidual {
  OffsetResidual(const OffsetModel* model, double temp_c, double dtdt_c_per_s, double time_s,
                 double value, double sqrt_weight)
      : model_(model),
        temp_c_(temp_c),
        dtdt_c_per_s_(dtdt_c_per_s),
        time_s_(time_s),
        value_(value),
        sqrt_weight_(sqrt_weight) {}

  template <typename T>
  bool operator()(T const* const* params, T* residual) const {
    residual[0] = T(sqrt_weight_) * (T(value_) - model_->Evaluate(params[0], T(temp_c_),
                                                                  T(dtdt_c_per_s_), T(time_s_)));
    return true;
  }

  /// `model` must outlive the cost function (only its layout, scale and t0 are used).
  static ceres::CostFunction* Create(const OffsetModel* model, double temp_c, double dtdt_c_per_s,
                                     double time_s, double value, double sqrt_weight) {
    auto* cost = new ceres::DynamicAutoDiffCostFunction<OffsetResidual, 8>(
        new OffsetResidual(model, temp_c, dtdt_c_per_s, time_s, value, sqrt_weight));
    cost->AddParameterBlock(model->layout().size());
    cost->SetNumResiduals(1);
    return cost;
  }

 private:
  const OffsetModel* model_;
  const double temp_c_, dtdt_c_per_s_, time_s_, value_, sqrt_weight_;
};

/// r_i = sqrt(w_i) * (y_i - offset(T_i, Tdot_i, t_i; p)) for the observations [begin, end) of
/// `data`, as one residual block, with the analytic Jacobian (OffsetModel::ValueAndGradient at p):
/// the fit's cost (offset_solve.cc). Mathematically OffsetResidual's residuals and derivatives (the
/// test checks both against it and against central differences), without the per-observation
/// blocks and dual numbers: the Jacobian of 824 observations and 15 parameters costs ~50 us
/// instead of ~5 ms. Without a robust loss the fit makes one block of all observations; a loss
/// acts on a block's squared norm, so with one each observation is its own block (end = begin+1).
///
/// Ceres evaluates the Jacobian at the same point more than once: with bounds, every trust-region
/// step is followed by a projected line search that evaluates the Jacobian at the trial point
/// (the cubic interpolation uses the gradient), and an accepted point's Jacobian is evaluated again
/// at the next iteration. The last kCached Jacobian evaluations are therefore kept with their
/// parameters, and a Jacobian evaluation at bit-identical parameters copies them instead of
/// recomputing: the same numbers, so the same iterations (a fleet unit's RBF fits: 29 % fewer
/// Jacobians computed). Residual-only evaluations are always computed (by Evaluate, whose value
/// may differ from ValueAndGradient's in the last bit where the compiler fuses multiply-adds).
/// Not thread-safe: one Ceres problem evaluated by one thread (Solver::Options::num_threads = 1).
class OffsetResiduals final : public ceres::CostFunction {
 public:
  /// `model` (its layout, scale and time origin), `data` and `sqrt_weight` (data.size() values)
  /// must outlive the cost function.
  OffsetResiduals(const OffsetModel* model, const FitData* data, const double* sqrt_weight,
                  std::size_t begin, std::size_t end)
      : model_(model), data_(data), sqrt_weight_(sqrt_weight), begin_(begin), end_(end) {
    mutable_parameter_block_sizes()->push_back(model->layout().size());
    set_num_residuals(static_cast<int>(end - begin));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* p = parameters[0];
    const std::size_t np = static_cast<std::size_t>(model_->layout().size());
    const std::size_t nr = end_ - begin_;
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    if (const Cached* c = jac != nullptr ? Find(p, np) : nullptr) {
      std::copy(c->residuals.begin(), c->residuals.end(), residuals);
      std::copy(c->jacobian.begin(), c->jacobian.end(), jac);
      return true;
    }
    const FitData& d = *data_;
    for (std::size_t i = begin_, k = 0; i < end_; ++i, ++k) {
      const double sw = sqrt_weight_[i];
      if (jac == nullptr) {
        residuals[k] =
            sw * (d.value[i] - model_->Evaluate(p, d.temp_c[i], d.dtdt_c_per_s[i], d.time_s[i]));
        continue;
      }
      double* row = jac + k * np;
      residuals[k] = sw * (d.value[i] - model_->ValueAndGradient(p, d.temp_c[i], d.dtdt_c_per_s[i],
                                                                 d.time_s[i], row));
      for (std::size_t j = 0; j < np; ++j) row[j] *= -sw;
    }
    if (jac != nullptr) {
      Cached& c = cache_[next_];
      next_ = (next_ + 1) % kCached;
      c.parameters.assign(p, p + np);
      c.residuals.assign(residuals, residuals + nr);
      c.jacobian.assign(jac, jac + nr * np);
    }
    return true;
  }

 private:
  static constexpr std::size_t kCached = 4;
  struct Cached {
    std::vector<double> parameters, residuals, jacobian;  ///< parameters empty: unused
  };
  // The cached evaluation at exactly `p` (bitwise: -0 and 0 differ, as they may in the result).
  const Cached* Find(const double* p, std::size_t np) const {
    for (const Cached& c : cache_)
      if (c.parameters.size() == np &&
          std::memcmp(c.parameters.data(), p, np * sizeof(double)) == 0)
        return &c;
    return nullptr;
  }

  const OffsetModel* model_;
  const FitData* data_;
  const double* sqrt_weight_;
  std::size_t begin_, end_;
  mutable std::array<Cached, kCached> cache_;
  mutable std::size_t next_ = 0;
};

/// Ridge prior on the RBF weights: r_i = sqrt(lambda) * w_i, one residual per RBF. Keeps an RBF
/// that explains nothing at zero amplitude instead of letting it wander onto noise.
struct RbfWeightPrior {
  RbfWeightPrior(const ParameterLayout& layout, double sqrt_lambda)
      : layout_(layout), sqrt_lambda_(sqrt_lambda) {}

  template <typename T>
  bool operator()(T const* const* params, T* residual) const {
    for (int i = 0; i < layout_.terms().rbf_count; ++i)
      residual[i] = T(sqrt_lambda_) * params[0][layout_.RbfWeight(i)];
    return true;
  }

  static ceres::CostFunction* Create(const ParameterLayout& layout, double sqrt_lambda) {
    auto* cost = new ceres::DynamicAutoDiffCostFunction<RbfWeightPrior, 8>(
        new RbfWeightPrior(layout, sqrt_lambda));
    cost->AddParameterBlock(layout.size());
    cost->SetNumResiduals(layout.terms().rbf_count);
    return cost;
  }

 private:
  const ParameterLayout layout_;
  const double sqrt_lambda_;
};

}  // namespace thermocal::models
