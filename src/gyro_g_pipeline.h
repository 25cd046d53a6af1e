#pragma once
/// \file gyro_g_pipeline.h
/// \brief The gyro g-sensitivity step of `fit` and its correction in `compensate` (issue 11 item
/// 3; the maths in thermal_models/gyro_g_sensitivity.h, the record in gyro_g_io.h).
///
/// ## Fit
/// With the accelerometer triad fitted (triad_pipeline.h), each static position of every log is
/// one observation: the mean gyro vector over its static rows and its standard error (the white
/// noise of the position, chamber::Position::gyro_noise, over √rows), the temperature as the
/// triad takes it (the mean of the fit's temperature source over the static rows, or of the lag
/// prediction), and the up direction n = K(T)(ā − b(T)) / |K(T)(ā − b(T))| of the FITTED triad at
/// that temperature. Positions whose temperature moves by more than max_temp_span_c, or whose
/// gyro mean or standard error is not finite and positive, are left out and counted.
/// models::FitGyroGSensitivity then fits b(T) + G n [+ quadratic] per axis. Design: G is fitted
/// with its own b(T) first; the per-channel gyro offset models (thermal_models/offset_fit.h:
/// dT/dt terms, structure lag, LUT and exports unchanged) are then fitted on ω − C(n(row)) over
/// the static rows, C(n) = G n [+ quadratic] (GyroGRecord::Correction), so compensate applies
/// corrected = raw − offset(T, dT/dt) − C(n). The G fit's own b(T) is kept in the record as a
/// diagnostic only.
///
/// Modes: auto (linear when the triad is fitted and the three gyros are fitted channels; a
/// refusal, e.g. positions that do not span for G, leaves G out and says why in the note), linear,
/// quadratic (a refusal, a missing triad or gyro axis is a models::FitError: exit 2 with the
/// reason), off (not fitted; the note says so).
///
/// ## Per row (fit and compensate: the same function)
/// n(row) = f / |f|, f = K(T)(a − b(T)) the calibrated accelerometer vector of that row at the
/// triad's model temperature (the source smoothed as compensate does, clamped to the triad's
/// range). Only the DIRECTION of the specific force is used, as in the fit (which sees |f| = g
/// only): during a turn n follows the accelerometer, which then also reads the turn's linear and
/// centripetal accelerations, and the gyro reads the turn rate itself (far above C(n)); under a
/// sustained acceleration of k g the linear effect is under-corrected by (k − 1) G. Rows whose
/// calibrated accelerometer is not finite or below 0.1 g (free fall, a corrupt row) get no
/// correction and are counted (rows_without_up).

#include <array>
#include <cstddef>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "gyro_g_io.h"
#include "model_io.h"
#include "thermal_models/gyro_g_sensitivity.h"
#include "triad_io.h"

namespace thermocal::cli {

enum class GyroGMode { kAuto, kLinear, kQuadratic, kOff };
std::string_view ToString(GyroGMode m);  ///< "auto", "linear", "quadratic", "off"
std::optional<GyroGMode> GyroGModeFromString(std::string_view s);

struct GyroGPipelineOptions {
  GyroGMode mode = GyroGMode::kAuto;
  /// latitude_deg: --latitude-deg; `quadratic` is set from the mode.
  models::GyroGSensitivityOptions fit;
  double max_temp_span_c = 0.5;  ///< a position's temperature may move by this at most [degC]
  bool IsValid(std::string* why) const;
};

/// The record (nullopt when not fitted) and, when not fitted, why ("" when the mode is auto and
/// there was nothing to fit: no triad).
struct GyroGFitOutcome {
  std::optional<GyroGRecord> record;
  std::string note;
};

/// `positions`: per log, with the temperature of `source` (for the lag prediction:
/// PositionsWithLagTemperature). `triad` nullptr: the unit was not turned (no triad).
/// `has_gyros`: the three gyro axes are fitted channels. Throws models::FitError under linear / quadratic (refusals with the reason,
/// prefixed "gyro g-sensitivity: ") and std::invalid_argument (options).
GyroGFitOutcome FitGyroG(const std::vector<const chamber::ChamberLog*>& logs,
                         const std::vector<chamber::PositionAnalysis>& positions,
                         TemperatureSource source, const TriadRecord* triad, bool has_gyros,
                         const GyroGPipelineOptions& options,
                         const std::function<void(const std::string&)>& say);

/// C(n(row)) per row and axis [rad/s] (file comment), `temp_c` the triad's model temperature per
/// row. Throws chamber::InputError when the log lacks an accelerometer axis (n is unknown).
struct GyroGRowCorrection {
  std::array<std::vector<double>, 3> rad_s;
  std::size_t rows_without_up = 0;
};
GyroGRowCorrection GyroGCorrectionPerRow(const TriadRecord& triad, const GyroGRecord& g,
                                         const chamber::ChamberLog& log,
                                         std::span<const double> temp_c);

/// C(n(row)) subtracted in place from the gyro rows `gyro` (x, y, z), n from the accelerometer rows
/// `accel` at the triad's model temperature `temp_c`, all of one length (std::invalid_argument
/// otherwise; an empty gyro span: an axis the log lacks, left out): the doubles of LogWithoutGyroG for those rows, a piece of a streamed log at a time
/// (fit_stream.h). Returns the rows without an up direction (left uncorrected).
std::size_t SubtractGyroG(const TriadRecord& triad, const GyroGRecord& g,
                          const std::array<std::span<const double>, 3>& accel,
                          std::span<const double> temp_c,
                          const std::array<std::span<double>, 3>& gyro);

/// The log with C(n(row)) subtracted from its three gyro columns (what `fit` fits the gyro
/// channels' offset models on; SubtractGyroG over every row). Throws as GyroGCorrectionPerRow.
chamber::ChamberLog LogWithoutGyroG(const TriadRecord& triad, const GyroGRecord& g,
                                    const chamber::ChamberLog& log, std::span<const double> temp_c);

/// "gyro g-sensitivity (linear): 61 positions at 5 temperatures, |G| 1.9e-03 rad/s per g
/// (0.11 deg/s), residual RMS 4.1e-05 rad/s (noise floor 4.3e-05), chi2/dof 1.1/0.9/1.0,
/// condition 3.2"
std::string GyroGSummaryLine(const GyroGRecord& g);

}  // namespace thermocal::cli
