#include "lag_io.h"

#include <fmt/core.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "chamber/json_parse.h"
#include "chamber/output_file.h"
#include "chamber/reader.h"
#include "thermocal_version.h"

namespace thermocal::cli {

using nlohmann::json;

std::optional<chamber::Column> LagDriveFromString(std::string_view s) {
  if (s == "case") return chamber::Column::kCaseTemp;
  if (s == "chamber") return chamber::Column::kChamberTemp;
  return std::nullopt;
}

std::string_view LagDriveName(chamber::Column drive) {
  return drive == chamber::Column::kChamberTemp ? "chamber" : "case";
}

models::ThermalChainOptions LagDocument::ChainOptions() const {
  models::ThermalChainOptions o = models::LagFitOptions{}.chain;
  o.rel_tol = rel_tol;
  o.abs_tol_c = abs_tol_c;
  o.gap_policy = model.gap_policy;
  return o;
}

// ---------------------------------------------------------------------------------------------
// Building and writing

LagDocument MakeLagDocument(const models::LagFitResult& fit, const models::LagFitOptions& options,
                            chamber::Column drive, const std::vector<chamber::ChamberLog>& logs,
                            const std::string& command_line) {
  LagDocument d;
  d.drive = drive;
  d.model = fit.model;
  d.initial_state = fit.initial_state;
  d.rel_tol = options.chain.rel_tol;
  d.abs_tol_c = options.chain.abs_tol_c;
  d.names = fit.names;
  d.values.assign(fit.values.data(), fit.values.data() + fit.values.size());
  d.std_errors.assign(fit.std_errors.data(), fit.std_errors.data() + fit.std_errors.size());
  for (Eigen::Index r = 0; r < fit.covariance.rows(); ++r) {
    d.covariance.emplace_back();
    for (Eigen::Index c = 0; c < fit.covariance.cols(); ++c)
      d.covariance.back().push_back(fit.covariance(r, c));
  }
  d.residual_sigma_c = fit.residual_sigma_c;
  d.prediction_rms_c = fit.prediction_rms_c;
  d.condition_number = fit.condition_number;
  for (std::size_t l = 0; l < fit.logs.size(); ++l) {
    LagLogRecord rec;
    if (l < logs.size()) {
      rec.path = logs[l].report.path;
      rec.sha256 = logs[l].report.sha256;
      rec.read_report = chamber::ToJson(logs[l].report);
    }
    const models::LagLogFit& lf = fit.logs[l];
    rec.rows = lf.rows;
    rec.blocks = lf.blocks;
    rec.duration_s = lf.duration_s;
    rec.drive_span_c = lf.drive_span_c;
    rec.block_rms_c = lf.block_rms_c;
    rec.row_rms_c = lf.row_rms_c;
    rec.initial_c = lf.initial_c;
    d.logs.push_back(std::move(rec));
  }
  const models::LagFitSummary& s = fit.summary;
  d.solver = {{"status", models::ToString(s.status)},
              {"message", s.message},
              {"ceres_termination", s.ceres_termination},
              {"ceres_message", s.ceres_message},
              {"iterations", s.iterations},
              {"initial_cost", s.initial_cost},
              {"final_cost", s.final_cost},
              {"cost_evaluations", s.cost_evaluations},
              {"solve_time_s", s.solve_time_s},
              {"jacobian", "CVODES forward sensitivities"},
              {"integrator",
               {{"method", models::ToString(options.chain.method)},
                {"rel_tol", options.chain.rel_tol},
                {"abs_tol_c", options.chain.abs_tol_c},
                {"steps", s.chain.steps},
                {"rhs_evals", s.chain.rhs_evals},
                {"sens_rhs_evals", s.chain.sens_rhs_evals},
                {"error_test_failures", s.chain.error_test_failures}}}};
  d.tool_version = THERMOCAL_VERSION;
  d.command_line = command_line;
  {
    // ISO 8601 UTC.
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&now, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    d.created_utc = buf;
  }
  return d;
}

json ToJson(const LagDocument& d) {
  json logs = json::array();
  for (const LagLogRecord& l : d.logs)
    logs.push_back({{"path", l.path},
                    {"sha256", l.sha256},
                    {"rows", l.rows},
                    {"blocks", l.blocks},
                    {"duration_s", l.duration_s},
                    {"drive_span_c", l.drive_span_c},
                    {"block_rms_c", l.block_rms_c},
                    {"row_rms_c", l.row_rms_c},
                    {"initial_c", l.initial_c}});
  json inputs = json::array();
  for (const LagLogRecord& l : d.logs)
    inputs.push_back(l.read_report.is_null() ? json{{"path", l.path}, {"sha256", l.sha256}}
                                             : l.read_report);
  return {{"format", kLagFormat},
          {"version", kLagVersion},
          {"drive", LagDriveName(d.drive)},
          {"drive_column", chamber::ColumnName(d.drive)},
          {"sensor_column", chamber::ColumnName(chamber::Column::kSensorTemp)},
          {"model",
           {{"nodes", d.model.num_nodes()},
            {"tau_s", d.model.tau_s},
            {"self_heating_c", d.model.self_heating_c},
            {"self_heating_node", d.model.num_nodes() - 1},
            {"initial_state", models::ToString(d.initial_state)},
            {"gap_policy", models::ToString(d.model.gap_policy)}}},
          {"decimation",
           {{"method", "block-average"},
            {"block_s", d.model.decimate_s},
            {"rate_hz", d.model.decimate_s > 0.0 ? 1.0 / d.model.decimate_s : 0.0}}},
          {"parameters", {{"names", d.names}, {"values", d.values}, {"std_errors", d.std_errors}}},
          {"covariance", d.covariance},
          {"metrics",
           {{"residual_sigma_c", d.residual_sigma_c},
            {"prediction_rms_c", d.prediction_rms_c},
            {"condition_number", d.condition_number},
            {"logs", logs}}},
          {"integrator", {{"rel_tol", d.rel_tol}, {"abs_tol_c", d.abs_tol_c}}},
          {"solver", d.solver},
          {"provenance",
           {{"tool_version", d.tool_version},
            {"command_line", d.command_line},
            {"created_utc", d.created_utc},
            {"inputs", inputs}}}};
}

void WriteLagFile(const std::string& path, const LagDocument& doc) {
  chamber::OutputFile out(path);
  out.stream() << ToJson(doc).dump(2) << '\n';
  out.Commit();
}

// ---------------------------------------------------------------------------------------------
// Reading

namespace {

/// Typed access to one JSON object with errors "file: /json/pointer: what".
class Node {
 public:
  Node(const json& j, const std::string& file, std::string pointer)
      : j_(j), file_(file), ptr_(std::move(pointer)) {
    if (!j_.is_object()) Fail(ptr_.empty() ? "/" : ptr_, "expected an object");
  }
  [[noreturn]] void Fail(const std::string& where, const std::string& what) const {
    throw chamber::InputError(file_, where + ": " + what);
  }
  std::string Path(const char* key) const { return ptr_ + "/" + key; }
  bool Has(const char* key) const { return j_.contains(key); }
  const json& Get(const char* key) const {
    if (!j_.contains(key)) Fail(Path(key), "missing");
    return j_.at(key);
  }
  Node Object(const char* key) const { return Node(Get(key), file_, Path(key)); }
  double Number(const char* key) const {
    const json& v = Get(key);
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      Fail(Path(key), "expected a finite number, got " + v.dump());
    return v.get<double>();
  }
  double NumberOr(const char* key, double fallback) const {
    return Has(key) ? Number(key) : fallback;
  }
  long Integer(const char* key) const {
    const json& v = Get(key);
    if (!v.is_number_integer()) Fail(Path(key), "expected an integer, got " + v.dump());
    return v.get<long>();
  }
  std::string String(const char* key) const {
    const json& v = Get(key);
    if (!v.is_string()) Fail(Path(key), "expected a string, got " + v.dump());
    return v.get<std::string>();
  }
  std::vector<double> Numbers(const char* key) const {
    const json& v = Get(key);
    if (!v.is_array()) Fail(Path(key), "expected an array of numbers, got " + v.dump());
    std::vector<double> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        Fail(Path(key) + "/" + std::to_string(i), "expected a finite number, got " + v[i].dump());
      out.push_back(v[i].get<double>());
    }
    return out;
  }
  std::vector<std::string> Strings(const char* key) const {
    const json& v = Get(key);
    if (!v.is_array()) Fail(Path(key), "expected an array of strings, got " + v.dump());
    std::vector<std::string> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string())
        Fail(Path(key) + "/" + std::to_string(i), "expected a string, got " + v[i].dump());
      out.push_back(v[i].get<std::string>());
    }
    return out;
  }
  const std::string& file() const { return file_; }

 private:
  const json& j_;
  const std::string& file_;
  std::string ptr_;
};

}  // namespace

LagDocument LagDocumentFromJson(const json& j, const std::string& file) {
  const Node top(j, file, "");
  const std::string format = top.String("format");
  if (format != kLagFormat)
    top.Fail("/format", fmt::format("expected \"{}\", got \"{}\"", kLagFormat, format));
  const long version = top.Integer("version");
  if (version != kLagVersion)
    top.Fail("/version",
             fmt::format("unsupported version {} (this tool reads {})", version, kLagVersion));
  LagDocument d;
  const std::string drive = top.String("drive");
  const auto column = LagDriveFromString(drive);
  if (!column) top.Fail("/drive", "expected \"case\" or \"chamber\", got \"" + drive + "\"");
  d.drive = *column;

  const Node model = top.Object("model");
  const long nodes = model.Integer("nodes");
  if (nodes != 1 && nodes != 2)
    model.Fail("/model/nodes", fmt::format("expected 1 or 2, got {}", nodes));
  d.model.tau_s = model.Numbers("tau_s");
  if (static_cast<long>(d.model.tau_s.size()) != nodes)
    model.Fail("/model/tau_s",
               fmt::format("expected {} values (nodes), got {}", nodes, d.model.tau_s.size()));
  for (std::size_t i = 0; i < d.model.tau_s.size(); ++i)
    if (!(d.model.tau_s[i] > 0.0))
      model.Fail("/model/tau_s/" + std::to_string(i),
                 fmt::format("time constant {} must be > 0", d.model.tau_s[i]));
  d.model.self_heating_c = model.Number("self_heating_c");
  const std::string initial = model.String("initial_state");
  const auto init = models::LagInitialStateFromString(initial);
  if (!init)
    model.Fail("/model/initial_state",
               "expected \"steady-state\" or \"fitted\", got \"" + initial + "\"");
  d.initial_state = *init;
  const std::string gap = model.String("gap_policy");
  const auto policy = models::GapPolicyFromString(gap);
  if (!policy)
    model.Fail("/model/gap_policy", "expected \"interpolate\" or \"hold\", got \"" + gap + "\"");
  d.model.gap_policy = *policy;

  const Node dec = top.Object("decimation");
  d.model.decimate_s = dec.Number("block_s");
  if (!(d.model.decimate_s >= 0.0))
    dec.Fail("/decimation/block_s", fmt::format("must be >= 0, got {}", d.model.decimate_s));

  if (top.Has("integrator")) {
    const Node integ = top.Object("integrator");
    d.rel_tol = integ.NumberOr("rel_tol", d.rel_tol);
    d.abs_tol_c = integ.NumberOr("abs_tol_c", d.abs_tol_c);
    if (!(d.rel_tol > 0.0 && d.rel_tol < 1.0))
      integ.Fail("/integrator/rel_tol", fmt::format("must be in (0, 1), got {}", d.rel_tol));
    if (!(d.abs_tol_c > 0.0))
      integ.Fail("/integrator/abs_tol_c", fmt::format("must be > 0, got {}", d.abs_tol_c));
  }

  const Node params = top.Object("parameters");
  d.names = params.Strings("names");
  d.values = params.Numbers("values");
  d.std_errors = params.Numbers("std_errors");
  if (d.values.size() != d.names.size() || d.std_errors.size() != d.names.size())
    params.Fail("/parameters", fmt::format("{} names, {} values, {} std_errors: sizes differ",
                                           d.names.size(), d.values.size(), d.std_errors.size()));
  const json& cov = top.Get("covariance");
  if (!cov.is_array() || cov.size() != d.names.size())
    top.Fail("/covariance", fmt::format("expected a {0}x{0} array of numbers", d.names.size()));
  for (std::size_t r = 0; r < cov.size(); ++r) {
    if (!cov[r].is_array() || cov[r].size() != d.names.size())
      top.Fail("/covariance/" + std::to_string(r),
               fmt::format("expected a row of {} numbers", d.names.size()));
    d.covariance.emplace_back();
    for (std::size_t c = 0; c < cov[r].size(); ++c) {
      if (!cov[r][c].is_number())
        top.Fail(fmt::format("/covariance/{}/{}", r, c),
                 "expected a number, got " + cov[r][c].dump());
      d.covariance.back().push_back(cov[r][c].get<double>());
    }
  }

  if (top.Has("metrics")) {
    const Node metrics = top.Object("metrics");
    d.residual_sigma_c = metrics.NumberOr("residual_sigma_c", 0.0);
    d.prediction_rms_c = metrics.NumberOr("prediction_rms_c", 0.0);
    if (metrics.Has("condition_number") && metrics.Get("condition_number").is_number())
      d.condition_number = metrics.Get("condition_number").get<double>();
    if (metrics.Has("logs")) {
      const json& logs = metrics.Get("logs");
      if (!logs.is_array()) metrics.Fail("/metrics/logs", "expected an array");
      for (std::size_t i = 0; i < logs.size(); ++i) {
        const Node l(logs[i], file, "/metrics/logs/" + std::to_string(i));
        LagLogRecord rec;
        rec.path = l.String("path");
        rec.sha256 = l.Has("sha256") ? l.String("sha256") : "";
        rec.rows = static_cast<std::size_t>(l.Integer("rows"));
        rec.blocks = static_cast<std::size_t>(l.Integer("blocks"));
        rec.duration_s = l.NumberOr("duration_s", 0.0);
        rec.drive_span_c = l.NumberOr("drive_span_c", 0.0);
        rec.block_rms_c = l.NumberOr("block_rms_c", 0.0);
        rec.row_rms_c = l.NumberOr("row_rms_c", 0.0);
        if (l.Has("initial_c")) rec.initial_c = l.Numbers("initial_c");
        d.logs.push_back(std::move(rec));
      }
    }
  }
  if (top.Has("solver")) d.solver = top.Get("solver");
  if (top.Has("provenance")) {
    const Node prov = top.Object("provenance");
    if (prov.Has("tool_version")) d.tool_version = prov.String("tool_version");
    if (prov.Has("command_line")) d.command_line = prov.String("command_line");
    if (prov.Has("created_utc")) d.created_utc = prov.String("created_utc");
    if (prov.Has("inputs")) {
      const json& inputs = prov.Get("inputs");
      if (!inputs.is_array()) prov.Fail("/provenance/inputs", "expected an array");
      for (std::size_t i = 0; i < inputs.size() && i < d.logs.size(); ++i)
        d.logs[i].read_report = inputs[i];
    }
  }
  std::string why;
  if (!d.model.IsValid(&why)) top.Fail("/model", why);
  return d;
}

namespace {
std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw chamber::InputError(path, std::string("cannot open lag model: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw chamber::InputError(path, "cannot read lag model");
  return ss.str();
}
}  // namespace

LagDocument ReadLagFile(const std::string& path) {
  const json j = chamber::ParseJsonText(ReadText(path), path);
  return LagDocumentFromJson(j, path);
}

std::string FileSha256(const std::string& path) { return chamber::Sha256Hex(ReadText(path)); }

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

std::vector<double> PredictSensorTemperature(const json& lag_document, const std::string& source,
                                             const chamber::ChamberLog& log) {
  return PredictSensorTemperature(LagDocumentFromJson(lag_document, source), log);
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
  return PredictSensorTemperature(model.lag->model, source + " lag block", log);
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
