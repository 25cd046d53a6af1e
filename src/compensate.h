#pragma once
/// \file compensate.h
/// \brief Applying model.json to a chamber log: corrected = raw - offset(T, dT/dt, t) per channel,
/// and for a model with the accelerometer triad (triad_io.h) the accelerometer vector
/// corrected = K(T)(raw − b(T)) (T the triad's temperature source smoothed like the offsets',
/// clamped to its calibrated range; the per-channel "offset" reported is raw − corrected); with
/// the gyro g-sensitivity (gyro_g_io.h) the gyros also lose C(n) = G n [+ quadratic], n the row's
/// calibrated accelerometer direction (gyro_g_pipeline.h: turns and dynamic rows), after their
/// offset models: corrected = raw − offset(T, dT/dt) − C(n). A log without the three
/// accelerometer axes is then refused (InputError: n unknown). A model with the gyro scale
/// (gyro_rate_io.h) then turns the corrected gyro vector into S(T)⁻¹ (gyro − offset − C(n)), at
/// the end of the gyro correction.
///
/// The temperature the model sees is computed exactly as `fit` computed it (model_inputs.h
/// LogModelInputs: the channel's temperature source smoothed with the window stored in model.json,
/// which also gives dT/dt, and filtered by the structure lag); the model is applied to those arrays
/// by models::CompensateChannel (thermal_models/compensation.h): temperatures outside the
/// calibrated range are clamped to it (never extrapolated) and the rows marked. This file only
/// assembles the log. Reused by `thermocal compensate` and `thermocal validate`.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "chamber/log.h"
#include "model_inputs.h"
#include "model_io.h"

namespace thermocal::cli {

struct CompensateOptions {
  /// Also subtract the fitted time drift e (t - t0). Off by default: the drift belongs to the
  /// calibration run, not to the unit's thermal behaviour.
  bool apply_drift = false;
  /// For channels with temperature source "lag": the lag-predicted sensor temperature per row
  /// (lag_io.h ModelLagTemperature computes it from model.json's lag block). Required for such
  /// channels.
  std::optional<std::vector<double>> lag_temperature_c;
  /// `corrected` holds the time and the six sensor channels (compensated, or as read when not
  /// fitted) only, not a copy of the temperature columns: what validate needs (a 24 h log at
  /// 100 Hz: 207 MB less).
  bool sensor_channels_only = false;
};

struct CompensationResult {
  chamber::ChamberLog corrected;             ///< input columns, fitted channels replaced
  std::vector<chamber::Column> compensated;  ///< channels replaced (fitted and present)
  std::vector<chamber::Column> not_in_log;   ///< fitted channels the log does not have
  std::vector<chamber::Column> not_fitted;   ///< log channels the model has no fit for (copied)
  /// Per row: 1 when any compensated channel's temperature was clamped to its calibrated range.
  std::vector<uint8_t> clamped;
  std::size_t rows_clamped = 0;
  /// With the gyro g-sensitivity: rows whose calibrated accelerometer gives no up direction (not
  /// finite, below 0.1 g): their gyros got the offset only (gyro_g_pipeline.h).
  std::size_t rows_without_up = 0;
};

/// Throws chamber::InputError (missing temperature column, lag source without lag temperature).
CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options = {});
/// The same with the model inputs of `log` (constructed on `log` with the model's window and
/// order; some handed in with LogModelInputs::Provide, the rest computed from `log`).
CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options, LogModelInputs& inputs);

/// Name of the extra CSV column marking clamped rows.
inline constexpr const char* kClampedColumn = "temp_clamped";

}  // namespace thermocal::cli
