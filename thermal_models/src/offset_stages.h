#pragma once
/// \file offset_stages.h
/// \brief (internal to thermal_models) The first stages of FitOffset (offset_fit.h, offset_fit.cc):
/// the problem (weights, range, time origin), the observability of every term per polynomial
/// order (stage 1), the superset design of every candidate's columns (stage 2) and why a
/// candidate cannot be scored. Shared by FitOffset and the multi-channel scores of the
/// structure-lag search (linear_scores.h), so that both score the same candidates the same way.

#include <Eigen/Core>

#include <algorithm>
#include <string>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/model_selection.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/offset_model.h"

namespace thermocal::models::internal {

/// What every stage reads: the data, the options, the calibrated range, the time origin, the fit
/// weights and the values.
struct FitProblem {
  const FitData& data;
  const OffsetFitOptions& options;
  TemperatureScale scale;
  double span_c = 0;
  double t0 = 0;
  Eigen::VectorXd w, y;
};

/// The problem of `data`: its scale, time origin, weights (FitWeights) and values. Throws FitError
/// (kSpanTooSmall) when the temperature does not change. `data` and `options` must outlive it.
FitProblem Prepare(const FitData& data, const OffsetFitOptions& options);

// ----- stage 1: observability

/// The terms each candidate may have, and why some were left out. dT/dt and drift are judged per
/// polynomial order n: the part of the regressor that the order-n temperature polynomial does not
/// explain (a high order explains more of dT/dt and time than a low one, so one check at the
/// highest order would take the term away from the low orders too).
struct Observability {
  std::vector<int> polys;                   ///< polynomial orders to score (or the one fixed)
  std::vector<int> dtdts;                   ///< dT/dt orders (-1 = off)
  std::vector<bool> drifts;                 ///< drift off / on
  std::vector<int> rbfs;                    ///< RBF counts
  std::vector<double> dtdt_rms_c_per_min;   ///< by polynomial order: independent dT/dt RMS
  std::vector<double> drift_fraction;       ///< by polynomial order: independent time fraction
  std::vector<std::string> explicit_notes;  ///< observability notes on terms the user fixed
  std::vector<Exclusion> excluded;

  int max_poly() const { return polys.back(); }
  int max_rbf() const { return *std::max_element(rbfs.begin(), rbfs.end()); }
  int max_dtdt() const { return *std::max_element(dtdts.begin(), dtdts.end()); }
  bool rbf_forced() const { return rbfs.size() == 1 && rbfs[0] > 0; }
  bool DtdtOk(int n, const OffsetFitOptions& o) const {
    const double v = dtdt_rms_c_per_min[static_cast<std::size_t>(n)];
    return v >= o.min_dtdt_variation_c_per_min && v > 0;
  }
  bool DriftOk(int n, const OffsetFitOptions& o) const {
    return drift_fraction[static_cast<std::size_t>(n)] >= o.min_drift_independence;
  }
  std::string DtdtMessage(int n, const OffsetFitOptions& o) const {
    return fmt::format(
        "the dT/dt term is not observable: dT/dt does not vary independently of temperature (its "
        "RMS after removing what a temperature polynomial of order {} explains is {:.3g} degC/min, "
        "below {:.3g} degC/min; ramps at one constant rate cannot separate dT/dt from T — add "
        "ramps at other rates or in the other direction)",
        n, dtdt_rms_c_per_min[static_cast<std::size_t>(n)], o.min_dtdt_variation_c_per_min);
  }
  std::string DriftMessage(int n, const OffsetFitOptions& o) const {
    return fmt::format(
        "the drift term is not observable: time is almost a function of temperature in this run "
        "(fraction of its variation not explained by a temperature polynomial of order {}: {:.3g}, "
        "below {:.3g}; add soaks or a second cycle)",
        n, drift_fraction[static_cast<std::size_t>(n)], o.min_drift_independence);
  }
  /// A fixed dT/dt or drift term is checked at the polynomial order the fit ends with.
  void NoteFixedTerms(int n, const OffsetFitOptions& o) {
    if (o.terms.dtdt_order && *o.terms.dtdt_order >= 0 && !DtdtOk(n, o))
      explicit_notes.push_back(DtdtMessage(n, o));
    if (o.terms.drift && *o.terms.drift && !DriftOk(n, o))
      explicit_notes.push_back(DriftMessage(n, o));
  }
};

/// Stage 1: the polynomial orders, dT/dt orders, drift and RBF counts to score, and what was left
/// out and why.
Observability CheckObservability(const FitProblem& p);

// ----- stage 2: the superset of candidate columns

/// One design holding every column any candidate uses: polynomial 0..max order, dT/dt 0..max
/// order, the drift, then the RBF weights of each model of the greedy RBF sequence (centres and
/// widths fixed). A candidate is a subset of its columns (Indices).
struct Columns {
  Eigen::MatrixXd x;
  int dtdt_begin = 0;
  int drift_col = -1;
  std::vector<int> rbf_begin;  ///< by RBF count r: first column of that model's RBFs
  std::vector<OffsetModel> rbf_models;

  std::vector<int> Indices(const OffsetTerms& t) const {
    std::vector<int> idx;
    for (int k = 0; k <= t.poly_order; ++k) idx.push_back(k);
    for (int q = 0; q <= t.dtdt_order; ++q) idx.push_back(dtdt_begin + q);
    if (t.drift) idx.push_back(drift_col);
    for (int i = 0; i < t.rbf_count; ++i) idx.push_back(rbf_begin[t.rbf_count] + i);
    return idx;
  }
};

/// Stage 2: the superset design (the greedy RBF sequence by Ceres when RBF counts are scored; its
/// failure is noted in obs->excluded).
Columns CandidateColumns(const FitProblem& p, Observability* obs);

// Why a candidate cannot be scored before its Gram matrix is looked at; empty when it can.
std::string Unscorable(const FitProblem& p, const Observability& obs, const Columns& c,
                       const OffsetTerms& t);

}  // namespace thermocal::models::internal
