#pragma once
/// \file model_inputs.h
/// \brief What the model sees: the temperature source of a log, its smoothing (T and dT/dt over
/// the model's window) and the structure-lag filter, built here for fit, compensate and validate.
///
/// ## The temperature source (TemperatureSignal)
/// A channel's offset is a function of one temperature (model_io.h TemperatureSource): a log
/// column (sensor, case or chamber thermometer), or the lag model's prediction of the sensor
/// temperature (lag_io.h PredictSensorTemperature). The prediction is treated exactly like a
/// sensor-temperature column: a log of the time column and that one column, with the original
/// log's read report (so errors name the file and the smoothing breaks at its gaps), is smoothed,
/// differentiated and segmented like the measured columns. It is built only here.
///
/// ## The smoothing (ModelInputs)
/// \f$T_r\f$ and \f$\dot T_r\f$ at every row r: chamber::SmoothDerivative of the source with the
/// window and polynomial order stored in model.json (derivative_window_s, derivative_poly_order),
/// windows never crossing a recorded time gap (chamber::BreakRows). chamber::SegmentLog computes
/// the same smoothing of its temperature column, so fit takes it over (ModelInputsFromSmoothed)
/// instead of computing it twice.
///
/// ## The structure lag (WithStructureLag)
/// With a structure time constant \f$\tau > 0\f$ the model sees the structure's temperature, the
/// first-order lag of the smoothed source (thermal_models/structure_lag.h
/// models::StructureLagResponse, started at the source's first rate), filtered over the whole log
/// as one record. The fit searches tau on reduced observations (models::WithStructureLag over
/// FitData, the same filter per log on the block means); compensate and validate filter the rows
/// here.
///
/// LogModelInputs computes each of these once per source (and per tau) for one log and hands out
/// references.

#include <map>
#include <memory>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "model_io.h"

namespace thermocal::cli {

/// The temperature the model is a function of, in one log: a column of `log` itself, or the lag
/// prediction as the sensor-temperature column of a log of its own (see the file comment).
class TemperatureSignal {
 public:
  /// Throws chamber::InputError naming `log.report.path` when the measured source's column is
  /// absent, or for kLag when `lag_temperature_c` is missing or of a different length than the
  /// log. `log` (and for kLag the prediction, copied) must outlive the signal.
  static TemperatureSignal Of(const chamber::ChamberLog& log, TemperatureSource source,
                              const std::vector<double>* lag_temperature_c = nullptr);

  TemperatureSource source() const { return source_; }
  /// The log holding column() (the original, or the lag log), with the original's report.
  const chamber::ChamberLog& log() const { return *log_; }
  chamber::Column column() const { return column_; }
  const std::vector<double>& time() const { return log_->time(); }
  const std::vector<double>& values() const { return (*log_)[column_]; }

 private:
  TemperatureSignal() = default;
  TemperatureSource source_ = TemperatureSource::kSensor;
  chamber::Column column_ = chamber::Column::kSensorTemp;
  std::shared_ptr<const chamber::ChamberLog> owned_;  ///< the lag log (kLag only)
  const chamber::ChamberLog* log_ = nullptr;
};

/// The InputError TemperatureSignal::Of throws when `log` has no `column` (nothing when it has).
void RequireModelInputColumn(const chamber::ChamberLog& log, chamber::Column column);

/// What the model is evaluated at, per row.
struct ModelInputs {
  TemperatureSource source = TemperatureSource::kSensor;
  std::vector<double> temp_c;        ///< smoothed temperature [degC]
  std::vector<double> dtdt_c_per_s;  ///< smoothed dT/dt [degC/s]
};

/// Smoothed temperature and dT/dt of the signal over `window_s` [s] with polynomial `poly_order`
/// (windows break at the log's gaps).
ModelInputs SmoothModelInputs(const TemperatureSignal& signal, double window_s, int poly_order);

/// Shorthand for a measured column of `log`: SmoothModelInputs(TemperatureSignal::Of(log,
/// SourceOfColumn(column)), ...). Throws InputError naming the file when the column is absent.
ModelInputs ComputeModelInputs(const chamber::ChamberLog& log, chamber::Column column,
                               double window_s, int poly_order);

/// ModelInputs from a smoothing already computed the way SmoothModelInputs computes it
/// (chamber::SmoothDerivative of the signal's column with the same window and order and
/// BreakRows of its log), e.g. chamber::Segmentation::smoothed of SegmentLog(signal.log()) with
/// the same derivative_window_s / derivative_poly_order on signal.column(): the same values,
/// computed once.
ModelInputs ModelInputsFromSmoothed(TemperatureSource source, chamber::SmoothedSignal smoothed);

/// The structure's temperature and rate behind `in` for time constant `tau_s` > 0 (the whole log
/// as one record; see the file comment). Throws std::invalid_argument for a time that does not
/// increase or a size mismatch (models::StructureLagResponse). Empty inputs stay empty.
ModelInputs WithStructureLag(const ModelInputs& in, std::span<const double> time_s, double tau_s);

/// The model inputs of one log, each computed once: per source the signal and its smoothing, per
/// (source, structure tau) the filtered inputs. References stay valid for the object's lifetime.
class LogModelInputs {
 public:
  /// `log` (and `lag_temperature_c`, when given) must outlive this object. `window_s` and
  /// `poly_order` are the model's (ModelFile::derivative_window_s / derivative_poly_order).
  LogModelInputs(const chamber::ChamberLog& log, double window_s, int poly_order,
                 const std::vector<double>* lag_temperature_c = nullptr);

  /// Throw as TemperatureSignal::Of does.
  const TemperatureSignal& Signal(TemperatureSource source);
  const ModelInputs& Smoothed(TemperatureSource source);
  /// What `channel`'s model sees: the smoothed source, filtered by its structure lag when it has
  /// one (structure_tau_s > 0).
  const ModelInputs& ForChannel(const ChannelModel& channel);

  /// Hands in what Smoothed(source) (and ForChannel for a structure lag `tau_s`) returns instead
  /// of computing it from the log: the same values computed elsewhere, e.g. by the streamed
  /// compensate pass (compensate_stream.h) for the rows of this log, which is a piece of a longer
  /// one. Sizes must be the log's rows (std::invalid_argument otherwise).
  void Provide(TemperatureSource source, ModelInputs smoothed);
  /// Whether Smoothed(source) has what it needs: always for a column (a missing column throws
  /// there), for kLag when the lag temperature was given or its smoothing handed in.
  bool Gives(TemperatureSource source) const {
    return source != TemperatureSource::kLag || lag_temperature_c_ || smoothed_.count(source);
  }
  void ProvideLagged(TemperatureSource source, double tau_s, ModelInputs lagged);

 private:
  const chamber::ChamberLog& log_;
  double window_s_;
  int poly_order_;
  const std::vector<double>* lag_temperature_c_;
  std::map<TemperatureSource, TemperatureSignal> signals_;
  std::map<TemperatureSource, ModelInputs> smoothed_;
  std::map<std::pair<TemperatureSource, double>, ModelInputs> lagged_;
};

}  // namespace thermocal::cli
