#pragma once
// Private to thermal_models: shared by the lag model (lag_model.cc) and its fit (lag_fit.cc).
#include <functional>
#include <span>
#include <vector>

#include "thermal_models/lag_fit.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::models::detail {

/// The predicted sensor temperature at every row of `in` from an explicit initial state (one
/// temperature per node; empty: the steady state at the first drive value). Throws
/// std::invalid_argument (invalid model or series) and SundialsError.
std::vector<double> PredictLagRows(const LagModel& model, const LagSeries& in,
                                   std::vector<double> initial_c, const ThermalChainOptions& chain,
                                   ThermalChainSummary* summary);

/// Receives the prediction at the rows of a chunk (pred[k] at row chunk.first_row + k).
using RowPredictions = std::function<void(const LagChunk& chunk, std::span<const double> pred)>;

/// The prediction at every row of `rows` (PredictLagRows without keeping it): `blocks` is
/// Decimate(rows, model.decimate_s) (unused, may be null, when decimate_s == 0: the rows must then
/// be in memory). Visits the rows once (decimate_s > 0). Throws as PredictLagRows, and
/// std::runtime_error naming the first row whose prediction is not finite.
void PredictRows(const LagModel& model, const LagRows& rows, const DecimatedSeries* blocks,
                 std::vector<double> initial_c, const ThermalChainOptions& chain,
                 ThermalChainSummary* summary, const RowPredictions& f);

}  // namespace thermocal::models::detail
