#pragma once
/// \file compensate.h
/// \brief Applying model.json to a chamber log: corrected = raw - offset(T, dT/dt, t).
///
/// The temperature the model sees is computed exactly as `fit` computed it (ModelInputs): the
/// channel's temperature source column smoothed by chamber::SmoothDerivative with the window stored
/// in model.json, which also gives dT/dt; windows never cross a recorded time gap.
/// Temperatures outside the calibrated range are clamped to it (never extrapolated) and the rows
/// marked. Reused by `thermocal compensate` and `thermocal validate`.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "model_io.h"

namespace thermocal::cli {

/// What the model is evaluated at, per row.
struct ModelInputs {
  chamber::Column source = chamber::Column::kSensorTemp;
  std::vector<double> temp_c;        ///< smoothed temperature [degC]
  std::vector<double> dtdt_c_per_s;  ///< smoothed dT/dt [degC/s]
};

/// Smoothed temperature and dT/dt of `column` (break rows at the log's gaps). Throws InputError
/// naming `log.report.path` when the column is absent.
ModelInputs ComputeModelInputs(const chamber::ChamberLog& log, chamber::Column column,
                               double window_s, int poly_order);

/// The InputError ComputeModelInputs throws when `log` has no `column` (nothing when it has).
void RequireModelInputColumn(const chamber::ChamberLog& log, chamber::Column column);

/// ModelInputs from a smoothing already computed the way ComputeModelInputs computes it
/// (chamber::SmoothDerivative of log[column] with the same window and order and
/// BreakRows(log)), e.g. chamber::Segmentation::smoothed of SegmentLog with the same
/// derivative_window_s / derivative_poly_order on that column: the same values, computed once.
ModelInputs ModelInputsFromSmoothed(chamber::Column column, chamber::SmoothedSignal smoothed);

struct CompensateOptions {
  /// Also subtract the fitted time drift e (t - t0). Off by default: the drift belongs to the
  /// calibration run, not to the unit's thermal behaviour.
  bool apply_drift = false;
  /// For channels with temperature source "lag": the lag-predicted sensor temperature per row
  /// (issue 4 computes it from model.json's lag block). Required for such channels.
  std::optional<std::vector<double>> lag_temperature_c;
};

struct CompensationResult {
  chamber::ChamberLog corrected;             ///< input columns, fitted channels replaced
  std::vector<chamber::Column> compensated;  ///< channels replaced (fitted and present)
  std::vector<chamber::Column> not_in_log;   ///< fitted channels the log does not have
  std::vector<chamber::Column> not_fitted;   ///< log channels the model has no fit for (copied)
  /// Per row: 1 when any compensated channel's temperature was clamped to its calibrated range.
  std::vector<uint8_t> clamped;
  std::size_t rows_clamped = 0;
  /// Per compensated channel (same order as `compensated`): offset subtracted per row.
  std::vector<std::vector<double>> offsets;
};

/// Throws chamber::InputError (missing temperature column, lag source without lag temperature).
CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options = {});

/// Name of the extra CSV column marking clamped rows.
inline constexpr const char* kClampedColumn = "temp_clamped";

}  // namespace thermocal::cli
