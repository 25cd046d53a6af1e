#pragma once
/// \file structure_lag.h
/// \brief The lag of the sensing structure behind the thermometer, fitted with the offset model.
///
/// The offset follows the temperature of the sensing structure, which lags the die thermometer:
/// \f[ \dot T_s = (T(t) - T_s) / \tau_s, \f]
/// with the thermometer temperature T(t) linear between samples. On each interval of length
/// \f$\Delta\f$ with slope \f$s\f$ the response is exact:
/// \f[ T_s(t_k + \Delta) = T(t_k + \Delta) - \tau s
///       + (T_s(t_k) - T(t_k) + \tau s)\,e^{-\Delta/\tau}, \f]
/// starting from the quasi-steady state of the first sample,
/// \f$T_s(t_0) = T(t_0) - \tau \dot T(t_0)\f$ (the structure has followed the ramp it is on).
/// No ODE solver is needed for one linear node driven by a piecewise-linear input; the chain of
/// the thermal lag model (thermal_chain.h, CVODES) is the general case.
///
/// Fitting (FitStructureLag): variable projection over \f$\tau_s\f$. For each trial \f$\tau_s\f$
/// the offset model's linear coefficients are solved exactly and scored by the same blocked
/// cross-validation as the model selection (FitOffset, linear candidates), on the observations
/// with T and Ṫ replaced by \f$T_s\f$ and \f$\dot T_s\f$; the outer search is a grid in
/// \f$\ln\tau_s\f$ refined by golden-section search. The lag is kept only when it clearly beats
/// the best model without it (see FitStructureLag), since a short lag is to first order the same
/// as a dT/dt term (\f$b(T - \tau\dot T) \approx b(T) - \tau b'(T)\,\dot T\f$) and only a long
/// one, whose transients at the ends of the ramps no dT/dt term follows, needs the extra
/// parameter.

#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "thermal_models/offset_fit.h"

namespace thermocal::models {

/// Structure temperature [degC] and its rate [degC/s] at every sample of one continuous record.
/// `time_s` strictly increasing, same length as `temp_c`; tau_s > 0. Throws std::invalid_argument
/// otherwise.
void StructureLagResponse(std::span<const double> time_s, std::span<const double> temp_c,
                          double initial_rate_c_per_s, double tau_s, std::span<double> structure_c,
                          std::span<double> structure_rate_c_per_s);

/// StructureLagResponse over a record handed in pieces, in order (compensate's streamed pass):
/// the same recursion, so the same values as one call over the whole record. Throws as
/// StructureLagResponse (the row of an error counts from the record's first sample).
class StructureLagFilter {
 public:
  StructureLagFilter(double tau_s, double initial_rate_c_per_s);
  /// The next samples of the record; the spans of one call have the same length.
  void Run(std::span<const double> time_s, std::span<const double> temp_c,
           std::span<double> structure_c, std::span<double> structure_rate_c_per_s);

 private:
  double tau_s_, initial_rate_;
  std::size_t row_ = 0;
  double ts_ = 0.0, last_time_ = 0.0, last_temp_ = 0.0;
  double last_dt_ = std::numeric_limits<double>::quiet_NaN(), decay_ = 0.0;
};

struct StructureLagOptions {
  double min_tau_s = 5.0;     ///< search range of tau_s [s]
  double max_tau_s = 3600.0;  ///< (clipped to a quarter of the longest record)
  int grid_points = 10;       ///< log-spaced grid, then golden-section refinement
  int refine_iterations = 8;
  double one_se_factor = 2.0;  ///< the lag is kept when the paired test is this significant ...
  double min_cv_gain = 0.10;   ///< ... or the CV score (geometric mean over channels) this lower
  bool IsValid(std::string* why) const;
};

struct StructureLagTrial {
  double tau_s = 0.0;   ///< 0 = no lag (the thermometer temperature itself)
  double cv_rms = 0.0;  ///< best linear candidate's CV score [U]; NaN if none could be scored
  std::string terms;    ///< that candidate's label
};

/// One channel's outcome.
struct StructureLagFit {
  double tau_s = 0.0;  ///< lag to use, 0 = none
  bool kept = false;
  std::string reason;  ///< why it was kept or left out
  /// This channel's scores, in the order tried (tau 0 first).
  std::vector<StructureLagTrial> trials;
};

/// Chooses one structure lag for the channels of one unit by variable projection: the channels
/// share the die, so one tau is searched for all of them, minimising the sum over channels of the
/// log of each channel's CV score relative to its score without a lag (each channel's linear
/// coefficients solved exactly inside; the search leaves the dT/dt term out unless it is fixed,
/// since with it the score is nearly flat in tau). The decision is made with every term free:
/// the lag is kept when the per-fold log ratios of all channels together are significantly
/// negative (one_se_factor standard errors) or the channels' CV scores are min_cv_gain lower
/// (geometric mean; a handful of folds gives the paired test little power), and then applied to
/// each channel whose own CV score it does not make worse. `channels` are the
/// channels' observations (same windows, as ReduceRows gives them); `records` the first
/// observation of each continuous record (one per log; time restarts there), starting with 0.
/// `fit` are the fit options (term options honoured; RBF candidates are left out of the search
/// and considered in the final fit only). The channels are scored on up to `threads` threads
/// (ParallelFor); an exception from any channel's scoring other than the FitError that makes a
/// candidate unscorable (e.g. std::invalid_argument from FitData::Check for inconsistent data)
/// reaches the caller as that exception, the lowest channel's first.
std::vector<StructureLagFit> FitStructureLag(const std::vector<const FitData*>& channels,
                                             const std::vector<std::size_t>& records,
                                             const OffsetFitOptions& fit,
                                             const StructureLagOptions& options,
                                             unsigned threads = 1);

/// `data` with temp_c / dtdt_c_per_s replaced by the structure temperature and rate for tau_s
/// (each record filtered separately). tau_s == 0 returns a copy.
FitData WithStructureLag(const FitData& data, const std::vector<std::size_t>& records,
                         double tau_s);

}  // namespace thermocal::models
