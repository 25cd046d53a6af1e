#include "compensate.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "chamber/input_error.h"
#include "gyro_g_pipeline.h"
#include "thermal_models/compensation.h"
#include "thermal_models/parallel.h"

namespace thermocal::cli {
namespace {

// The accelerometer vector through the triad: corrected = K(T)(raw − b(T)), T the triad's
// temperature source smoothed as for the offsets (no structure lag), clamped to its range.
void CompensateTriad(const TriadRecord& t, const chamber::ChamberLog& log, LogModelInputs* inputs,
                     CompensationResult* out) {
  using chamber::Column;
  if (!log.Has(Column::kAccelX) || !log.Has(Column::kAccelY) || !log.Has(Column::kAccelZ))
    return;  // listed in not_in_log
  if (!inputs->Gives(t.temperature_source))
    throw chamber::InputError(log.report.path,
                              "the accelerometer triad uses the lag-predicted temperature: the "
                              "lag prediction must be supplied");
  const std::vector<double>& temp = inputs->Smoothed(t.temperature_source).temp_c;
  const std::array<Column, 3> cols = {Column::kAccelX, Column::kAccelY, Column::kAccelZ};
  const std::size_t n = log.rows();
  std::array<std::vector<double>, 3> corrected;
  for (auto& v : corrected) v.resize(n);
  const double lo = t.model.scale.t_min_c, hi = t.model.scale.t_max_c;
  for (std::size_t r = 0; r < n; ++r) {
    const Eigen::Vector3d raw(log[cols[0]][r], log[cols[1]][r], log[cols[2]][r]);
    const Eigen::Vector3d f = t.model.Correct(temp[r], raw);  // clamps T to [lo, hi]
    for (int i = 0; i < 3; ++i) corrected[static_cast<std::size_t>(i)][r] = f[i];
    if (!(temp[r] >= lo && temp[r] <= hi)) out->clamped[r] = 1;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    out->corrected[cols[i]] = std::move(corrected[i]);
    out->compensated.push_back(cols[i]);
  }
}

// The gyro's g-sensitivity (gyro_g_pipeline.h): C(n(row)) subtracted from each compensated gyro
// channel, n from the calibrated accelerometer of the row.
void CompensateGyroG(const ModelFile& model, const chamber::ChamberLog& log, LogModelInputs* inputs,
                     CompensationResult* out) {
  const TriadRecord& t = *model.accel_triad;
  if (!inputs->Gives(t.temperature_source))
    throw chamber::InputError(log.report.path,
                              "the gyro g-sensitivity uses the lag-predicted temperature: the "
                              "lag prediction must be supplied");
  const GyroGRowCorrection c =
      GyroGCorrectionPerRow(t, *model.gyro_g, log, inputs->Smoothed(t.temperature_source).temp_c);
  out->rows_without_up = c.rows_without_up;
  const std::array<chamber::Column, 3> gyros = {chamber::Column::kGyroX, chamber::Column::kGyroY,
                                                chamber::Column::kGyroZ};
  for (std::size_t k = 0; k < out->compensated.size(); ++k)
    for (std::size_t i = 0; i < 3; ++i) {
      if (out->compensated[k] != gyros[i]) continue;
      std::vector<double>& v = out->corrected[gyros[i]];
      for (std::size_t r = 0; r < v.size(); ++r) v[r] -= c.rad_s[i][r];
    }
}

// The gyro scale factors and misalignment, at the end of the gyro correction: corrected =
// S(T)⁻¹ (gyro − offset [− G n]) on the gyro channels already corrected, T the scale's temperature
// source smoothed as for the offsets, clamped to its range (rows outside marked).
void CompensateGyroScale(const GyroScaleRecord& g, const chamber::ChamberLog& log,
                         LogModelInputs* inputs, CompensationResult* out) {
  using chamber::Column;
  const std::array<Column, 3> cols = {Column::kGyroX, Column::kGyroY, Column::kGyroZ};
  for (Column c : cols)  // not in the log: listed in not_in_log
    if (std::find(out->compensated.begin(), out->compensated.end(), c) == out->compensated.end())
      return;
  const std::vector<double>& temp = inputs->Smoothed(g.temperature_source).temp_c;
  const double lo = g.model.scale.t_min_c, hi = g.model.scale.t_max_c;
  for (std::size_t r = 0; r < log.rows(); ++r) {
    const Eigen::Vector3d w(out->corrected[cols[0]][r], out->corrected[cols[1]][r],
                            out->corrected[cols[2]][r]);
    const Eigen::Vector3d c = g.model.Correct(temp[r], w);  // clamps T to [lo, hi]
    for (std::size_t i = 0; i < 3; ++i)
      out->corrected[cols[i]][r] = c[static_cast<Eigen::Index>(i)];
    if (!(temp[r] >= lo && temp[r] <= hi)) out->clamped[r] = 1;
  }
}

}  // namespace

CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options) {
  LogModelInputs inputs(log, model.derivative_window_s, model.derivative_poly_order,
                        options.lag_temperature_c ? &*options.lag_temperature_c : nullptr);
  return Compensate(model, log, options, inputs);
}

CompensationResult Compensate(const ModelFile& model, const chamber::ChamberLog& log,
                              const CompensateOptions& options, LogModelInputs& inputs) {
  CompensationResult out;
  if (options.sensor_channels_only) {  // validate: no copy of the temperature columns
    out.corrected.columns[static_cast<int>(chamber::Column::kTime)] = log.time();
    for (int i = 0; i < chamber::kNumSensorChannels; ++i)
      if (!model.Find(chamber::SensorChannel(i)))  // fitted ones are replaced below
        out.corrected[chamber::SensorChannel(i)] = log[chamber::SensorChannel(i)];
    out.corrected.report = log.report;
  } else {
    out.corrected = log;
  }
  const std::size_t n = log.rows();
  out.clamped.assign(n, 0);
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const chamber::Column col = chamber::SensorChannel(i);
    const bool fitted = model.Find(col) || (model.accel_triad && !chamber::IsGyro(col));
    if (fitted && !log.Has(col)) out.not_in_log.push_back(col);
    if (!fitted && log.Has(col)) out.not_fitted.push_back(col);
  }
  models::CompensationOptions co;
  co.apply_drift = options.apply_drift;
  // The inputs of every channel first, on this thread (LogModelInputs caches them in maps: the
  // references stay valid), then the channels side by side (each its own result), then in order.
  std::vector<std::pair<const ChannelModel*, const ModelInputs*>> work;
  for (const ChannelModel& c : model.channels) {
    if (!log.Has(c.channel)) continue;
    if (!inputs.Gives(c.temperature_source))
      throw chamber::InputError(log.report.path,
                                fmt::format("channel {} uses the lag-predicted temperature: the "
                                            "lag prediction must be supplied",
                                            chamber::ColumnName(c.channel)));
    work.emplace_back(&c, &inputs.ForChannel(c));
  }
  std::vector<models::ChannelCompensation> done(work.size());
  models::ParallelFor(work.size(), 0, [&](std::size_t k) {
    const auto& [c, in] = work[k];
    done[k] = models::CompensateChannel(c->model, in->temp_c, in->dtdt_c_per_s, log.time(),
                                        log[c->channel], co);
  });
  for (std::size_t k = 0; k < work.size(); ++k) {
    const chamber::Column ch = work[k].first->channel;
    out.corrected[ch] = std::move(done[k].corrected);
    for (std::size_t r = 0; r < n; ++r) out.clamped[r] |= done[k].clamped[r];
    out.compensated.push_back(ch);
  }
  if (model.accel_triad) CompensateTriad(*model.accel_triad, log, &inputs, &out);
  if (model.accel_triad && model.gyro_g) CompensateGyroG(model, log, &inputs, &out);
  if (model.gyro_scale) CompensateGyroScale(*model.gyro_scale, log, &inputs, &out);
  for (uint8_t v : out.clamped) out.rows_clamped += v;
  return out;
}

}  // namespace thermocal::cli
