#include "lag_io.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <ctime>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/output_file.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "thermocal_version.h"

namespace thermocal::cli {

using nlohmann::json;

void WriteLagFile(const std::string& path, const LagDocument& doc) {
  chamber::OutputFile out(path);
  out.stream() << chamber::DumpJson(ToJson(doc), 2) << '\n';
  out.Commit();
}

LagDocument ReadLagFile(const std::string& path, std::string* sha256) {
  const chamber::JsonDocument doc = chamber::JsonDocument::Load(path, "lag model");
  if (sha256) *sha256 = doc.sha256();
  return LagDocumentFromJson(doc.Root());
}

// ---------------------------------------------------------------------------------------------
// Prediction

models::LagSeries LagSeriesFromLog(const chamber::ChamberLog& log, chamber::Column drive,
                                   bool with_sensor) {
  if (!log.Has(drive))
    throw chamber::InputError(log.report.path,
                              fmt::format("the lag model is driven by {} but the log has no such "
                                          "column",
                                          chamber::ColumnName(drive)));
  if (with_sensor && !log.Has(chamber::Column::kSensorTemp))
    throw chamber::InputError(log.report.path,
                              fmt::format("fitting the lag needs the measured {} column",
                                          chamber::ColumnName(chamber::Column::kSensorTemp)));
  if (log.rows() < 2)
    throw chamber::InputError(log.report.path,
                              fmt::format("{} rows: a lag needs at least 2", log.rows()));
  models::LagSeries s;
  s.time_s = log.time();
  s.drive_c = log[drive];
  if (with_sensor) s.sensor_c = log[chamber::Column::kSensorTemp];
  s.break_rows = chamber::BreakRows(log);
  s.break_rows.erase(std::remove_if(s.break_rows.begin(), s.break_rows.end(),
                                    [&](std::size_t r) { return r == 0 || r >= log.rows(); }),
                     s.break_rows.end());
  return s;
}

std::vector<double> PredictSensorTemperature(const LagDocument& doc,
                                             const chamber::ChamberLog& log) {
  const models::LagSeries s = LagSeriesFromLog(log, doc.drive, false);
  std::string why;
  if (!s.IsValid(&why, false)) throw chamber::InputError(log.report.path, why);
  return models::PredictLag(doc.model, s, doc.ChainOptions());
}

std::optional<std::vector<double>> ModelLagTemperature(const ModelFile& model,
                                                       const std::string& source,
                                                       const chamber::ChamberLog& log) {
  bool uses_lag = false;
  for (const ChannelModel& c : model.channels)
    if (c.temperature_source == TemperatureSource::kLag && log.Has(c.channel)) uses_lag = true;
  if (!uses_lag) return std::nullopt;
  if (!model.lag)
    throw chamber::InputError(source,
                              "the model uses the lag-predicted temperature but has no lag block");
  return PredictSensorTemperature(model.lag->model, log);
}

std::string LagSummaryText(const LagDocument& d) {
  std::string s = fmt::format(
      "thermal lag: {} -> {}, {} node{}, initial state {}, {} s blocks ({:g} Hz)\n",
      chamber::ColumnName(d.drive), chamber::ColumnName(chamber::Column::kSensorTemp),
      d.model.num_nodes(), d.model.num_nodes() == 1 ? "" : "s", models::ToString(d.initial_state),
      d.model.decimate_s, d.model.decimate_s > 0.0 ? 1.0 / d.model.decimate_s : 0.0);
  for (std::size_t i = 0; i < d.names.size(); ++i)
    s += fmt::format("  {:<22} {:>12.6g} +- {:.3g}\n", d.names[i], d.values[i], d.std_errors[i]);
  s += fmt::format(
      "  residual sigma {:.4f} degC (blocks), prediction RMS {:.4f} degC (rows), "
      "condition number {:.3g}\n",
      d.residual_sigma_c, d.prediction_rms_c, d.condition_number);
  for (const LagLogRecord& l : d.logs)
    s +=
        fmt::format("  {}: {} rows, {} blocks, {:.2f} h, drive span {:.2f} degC, RMS {:.4f} degC\n",
                    l.path, l.rows, l.blocks, l.duration_s / 3600.0, l.drive_span_c, l.row_rms_c);
  if (d.solver.is_object()) {
    auto str = [&](const char* k) {
      return d.solver.contains(k) && d.solver[k].is_string() ? d.solver[k].get<std::string>()
                                                             : std::string();
    };
    auto num = [&](const char* k) {
      return d.solver.contains(k) && d.solver[k].is_number() ? d.solver[k].get<double>() : 0.0;
    };
    s += fmt::format(
        "  solver: {}, Ceres {} after {:g} iterations, cost {:.6g} -> {:.6g}, {:g} "
        "CVODES integrations, {:.3f} s (Jacobian from CVODES forward sensitivities)\n",
        str("status"), str("ceres_termination"), num("iterations"), num("initial_cost"),
        num("final_cost"), num("cost_evaluations"), num("solve_time_s"));
    if (!str("message").empty()) s += "  note: " + str("message") + "\n";
  }
  return s;
}

}  // namespace thermocal::cli
