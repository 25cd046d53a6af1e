#include "compensate.h"

#include <fmt/core.h>

#include <map>
#include <utility>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "thermal_models/structure_lag.h"

namespace thermocal::cli {

void RequireModelInputColumn(const chamber::ChamberLog& log, chamber::Column column) {
  if (!log.Has(column))
    throw chamber::InputError(
        log.report.path, fmt::format("the log has no {} column (the model's temperature source)",
                                     chamber::ColumnName(column)));
}

ModelInputs ModelInputsFromSmoothed(chamber::Column column, chamber::SmoothedSignal smoothed) {
  ModelInputs in;
  in.source = column;
  in.temp_c = std::move(smoothed.value);
  in.dtdt_c_per_s = std::move(smoothed.derivative);
  return in;
}

ModelInputs ComputeModelInputs(const chamber::ChamberLog& log, chamber::Column column,
                               double window_s, int poly_order) {
  RequireModelInputColumn(log, column);
  chamber::DerivativeOptions d;
  d.window_s = window_s;
  d.poly_order = poly_order;
  d.break_rows = chamber::BreakRows(log);
  return ModelInputsFromSmoothed(column, chamber::SmoothDerivative(log.time(), log[column], d));
}

CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options) {
  CompensationResult out;
  out.corrected = log;
  const std::size_t n = log.rows();
  out.clamped.assign(n, 0);
  // Smoothed temperatures, computed once per source.
  std::optional<ModelInputs> by_source[4];
  auto inputs_for = [&](const ChannelModel& c) -> const ModelInputs& {
    auto& slot = by_source[static_cast<int>(c.temperature_source)];
    if (slot) return *slot;
    if (c.temperature_source == TemperatureSource::kLag) {
      if (!options.lag_temperature_c)
        throw chamber::InputError(log.report.path,
                                  fmt::format("channel {} uses the lag-predicted temperature: the "
                                              "lag prediction must be supplied",
                                              chamber::ColumnName(c.channel)));
      if (options.lag_temperature_c->size() != n)
        throw chamber::InputError(log.report.path,
                                  "lag temperature of a different length than the log");
      // The lag prediction is treated as a temperature column: same smoothing as fit.
      chamber::ChamberLog tmp;
      tmp[chamber::Column::kTime] = log.time();
      tmp[chamber::Column::kSensorTemp] = *options.lag_temperature_c;
      tmp.report = log.report;
      slot = ComputeModelInputs(tmp, chamber::Column::kSensorTemp, model.derivative_window_s,
                                model.derivative_poly_order);
    } else {
      slot = ComputeModelInputs(log, *TemperatureColumn(c.temperature_source),
                                model.derivative_window_s, model.derivative_poly_order);
    }
    return *slot;
  };
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const chamber::Column col = chamber::SensorChannel(i);
    const ChannelModel* c = model.Find(col);
    if (c && !log.Has(col)) out.not_in_log.push_back(col);
    if (!c && log.Has(col)) out.not_fitted.push_back(col);
  }
  // With a structure lag the model's T and dT/dt are those of the structure, filtered from the
  // smoothed source temperature over the whole log (as in the fit); computed once per source and
  // time constant (the fit gives every channel of a unit the same one).
  std::map<std::pair<int, double>, ModelInputs> lagged;
  auto model_inputs_for = [&](const ChannelModel& c) -> const ModelInputs& {
    const ModelInputs& src = inputs_for(c);
    if (!(c.structure_tau_s > 0) || n == 0) return src;
    auto [it, fresh] =
        lagged.try_emplace({static_cast<int>(c.temperature_source), c.structure_tau_s});
    ModelInputs& l = it->second;
    if (fresh) {
      l.source = src.source;
      l.temp_c.resize(n);
      l.dtdt_c_per_s.resize(n);
      models::StructureLagResponse(log.time(), src.temp_c, src.dtdt_c_per_s[0], c.structure_tau_s,
                                   l.temp_c, l.dtdt_c_per_s);
    }
    return l;
  };
  for (const ChannelModel& c : model.channels) {
    if (!log.Has(c.channel)) continue;
    const ModelInputs& in = model_inputs_for(c);
    const std::vector<double>& raw = log[c.channel];
    std::vector<double>& dst = out.corrected[c.channel];
    std::vector<double> off(n);
    const double t0 = c.model.time_origin_s();
    const auto& time = log.time();
    for (std::size_t r = 0; r < n; ++r) {
      bool clamped = false;
      const double temp = c.model.ClampTemperature(in.temp_c[r], &clamped);
      // At a clamped temperature dT/dt no longer describes the model input: the offset is held at
      // the edge of the calibrated range with the measured rate (the rate term is small there and
      // dropping it would make the correction jump at the edge).
      off[r] = c.model.Offset(temp, in.dtdt_c_per_s[r], options.apply_drift ? time[r] : t0);
      dst[r] = raw[r] - off[r];
      if (clamped) out.clamped[r] = 1;
    }
    out.compensated.push_back(c.channel);
    out.offsets.push_back(std::move(off));
  }
  for (uint8_t v : out.clamped) out.rows_clamped += v;
  return out;
}

}  // namespace thermocal::cli
