#include "model_inputs.h"

#include <fmt/core.h>

#include <stdexcept>
#include <utility>

#include "chamber/input_error.h"
#include "thermal_models/structure_lag.h"

namespace thermocal::cli {

void RequireModelInputColumn(const chamber::ChamberLog& log, chamber::Column column) {
  if (!log.Has(column))
    throw chamber::InputError(
        log.report.path, fmt::format("the log has no {} column (the model's temperature source)",
                                     chamber::ColumnName(column)));
}

TemperatureSignal TemperatureSignal::Of(const chamber::ChamberLog& log, TemperatureSource source,
                                        const std::vector<double>* lag_temperature_c) {
  TemperatureSignal s;
  s.source_ = source;
  if (const auto column = TemperatureColumn(source)) {
    RequireModelInputColumn(log, *column);
    s.column_ = *column;
    s.log_ = &log;
    return s;
  }
  if (!lag_temperature_c)
    throw chamber::InputError(log.report.path,
                              "the lag-predicted temperature is the model's temperature source: "
                              "the lag prediction must be supplied");
  if (lag_temperature_c->size() != log.rows())
    throw chamber::InputError(log.report.path,
                              "lag temperature of a different length than the log");
  auto lag_log = std::make_shared<chamber::ChamberLog>();
  (*lag_log)[chamber::Column::kTime] = log.time();
  (*lag_log)[chamber::Column::kSensorTemp] = *lag_temperature_c;
  lag_log->report = log.report;
  s.column_ = chamber::Column::kSensorTemp;
  s.log_ = lag_log.get();
  s.owned_ = std::move(lag_log);
  return s;
}

ModelInputs ModelInputsFromSmoothed(TemperatureSource source, chamber::SmoothedSignal smoothed) {
  ModelInputs in;
  in.source = source;
  in.temp_c = std::move(smoothed.value);
  in.dtdt_c_per_s = std::move(smoothed.derivative);
  return in;
}

ModelInputs SmoothModelInputs(const TemperatureSignal& signal, double window_s, int poly_order) {
  chamber::DerivativeOptions d;
  d.window_s = window_s;
  d.poly_order = poly_order;
  d.break_rows = chamber::BreakRows(signal.log());
  return ModelInputsFromSmoothed(signal.source(),
                                 chamber::SmoothDerivative(signal.time(), signal.values(), d));
}

ModelInputs ComputeModelInputs(const chamber::ChamberLog& log, chamber::Column column,
                               double window_s, int poly_order) {
  RequireModelInputColumn(log, column);
  return SmoothModelInputs(TemperatureSignal::Of(log, SourceOfColumn(column)), window_s,
                           poly_order);
}

ModelInputs WithStructureLag(const ModelInputs& in, std::span<const double> time_s, double tau_s) {
  ModelInputs out;
  out.source = in.source;
  const std::size_t n = in.temp_c.size();
  if (n == 0) return out;
  out.temp_c.resize(n);
  out.dtdt_c_per_s.resize(n);
  models::StructureLagResponse(time_s, in.temp_c, in.dtdt_c_per_s[0], tau_s, out.temp_c,
                               out.dtdt_c_per_s);
  return out;
}

LogModelInputs::LogModelInputs(const chamber::ChamberLog& log, double window_s, int poly_order,
                               const std::vector<double>* lag_temperature_c)
    : log_(log),
      window_s_(window_s),
      poly_order_(poly_order),
      lag_temperature_c_(lag_temperature_c) {}

const TemperatureSignal& LogModelInputs::Signal(TemperatureSource source) {
  auto it = signals_.find(source);
  if (it == signals_.end())
    it = signals_.emplace(source, TemperatureSignal::Of(log_, source, lag_temperature_c_)).first;
  return it->second;
}

const ModelInputs& LogModelInputs::Smoothed(TemperatureSource source) {
  auto it = smoothed_.find(source);
  if (it == smoothed_.end())
    it = smoothed_.emplace(source, SmoothModelInputs(Signal(source), window_s_, poly_order_)).first;
  return it->second;
}

const ModelInputs& LogModelInputs::ForChannel(const ChannelModel& channel) {
  const ModelInputs& src = Smoothed(channel.temperature_source);
  if (!(channel.structure_tau_s > 0) || log_.rows() == 0) return src;
  const auto key = std::make_pair(channel.temperature_source, channel.structure_tau_s);
  auto it = lagged_.find(key);
  if (it == lagged_.end())
    it = lagged_.emplace(key, WithStructureLag(src, log_.time(), channel.structure_tau_s)).first;
  return it->second;
}

namespace {
void RequireRows(const ModelInputs& in, std::size_t rows) {
  if (in.temp_c.size() != rows || in.dtdt_c_per_s.size() != rows)
    throw std::invalid_argument("LogModelInputs: model inputs of a different length than the log");
}
}  // namespace

void LogModelInputs::Provide(TemperatureSource source, ModelInputs smoothed) {
  RequireRows(smoothed, log_.rows());
  smoothed_.insert_or_assign(source, std::move(smoothed));
}

void LogModelInputs::ProvideLagged(TemperatureSource source, double tau_s, ModelInputs lagged) {
  RequireRows(lagged, log_.rows());
  lagged_.insert_or_assign(std::make_pair(source, tau_s), std::move(lagged));
}

}  // namespace thermocal::cli
