#pragma once
/// \file rate_probe.h
/// \brief The dT/dt "rate probe" of one channel: how strongly its offset follows the rate of
/// temperature change, measured the same way in every unit of a fleet, whatever the model
/// selection kept.
///
/// A unit's chosen model is the best predictor of its own offset, not a measurement that can be
/// compared across units: selection keeps a weak dT/dt term in one unit and drops it in the next,
/// a structure lag tau (thermal_models/structure_lag.h) makes an offset f(T − tau dT/dt) ≈ f(T) −
/// tau f′(T) dT/dt that trades off against a dT/dt term, and a coefficient that trades off
/// carries a large standard error. Scoring those coefficients against the fleet leaves a unit
/// whose rate effect is five times the type's either unscored (its model took a lag instead) or
/// hidden behind its own standard error (docs/batch.md "Out of family").
///
/// The probe refits the channel's observations with the chosen polynomial, RBF and drift terms
/// and a CONSTANT dT/dt coefficient d (dtdt_order 0) forced in, on the source temperature
/// without the structure lag, and reports d with its standard error (the sandwich covariance
/// of FitOffsetTerms). d then holds every effect that follows dT/dt, the lag's included, in the
/// same form for every unit. It is a fleet statistic only: the model that compensates is the
/// chosen one.

#include <string>

#include "thermal_models/offset_fit.h"

namespace thermocal::models {

struct RateProbe {
  OffsetTerms terms;          ///< the probe's terms (the chosen ones with dtdt_order 0)
  double coefficient = 0;     ///< d [U per degC/s]
  double standard_error = 0;  ///< its standard error [U per degC/s], > 0
};

/// The probe terms for a chosen model: `chosen` with dtdt_order 0.
OffsetTerms RateProbeTerms(const OffsetTerms& chosen);

/// Fits the probe on `data` (without any structure lag). Throws FitError when it cannot be
/// computed (e.g. dT/dt that never varies independently of T: kNotObservable), with the reason.
RateProbe ProbeRate(const FitData& data, const OffsetTerms& chosen,
                    const OffsetFitOptions& options);

}  // namespace thermocal::models
