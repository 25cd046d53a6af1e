#include "thermal_models/rate_probe.h"

#include <fmt/core.h>

#include <cmath>

namespace thermocal::models {

OffsetTerms RateProbeTerms(const OffsetTerms& chosen) {
  OffsetTerms t = chosen;
  t.dtdt_order = 0;
  return t;
}

RateProbe ProbeRate(const FitData& data, const OffsetTerms& chosen,
                    const OffsetFitOptions& options) {
  RateProbe p;
  p.terms = RateProbeTerms(chosen);
  const OffsetFitResult fit = FitOffsetTerms(data, p.terms, options);
  const int k = fit.model.layout().Dtdt(0);
  p.coefficient = fit.model.parameter(k);
  const double var = fit.model.has_covariance() ? fit.model.covariance()(k, k) : -1.0;
  if (!(std::isfinite(p.coefficient) && var > 0 && std::isfinite(var)))
    throw FitError(
        FitErrorKind::kNotObservable,
        fmt::format("the dT/dt rate probe ({}) has no usable standard error", p.terms.Label()));
  p.standard_error = std::sqrt(var);
  return p;
}

}  // namespace thermocal::models
