#include "lag_document.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <ctime>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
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
    logs.push_back({{"path", chamber::ValidUtf8(l.path)},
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
    inputs.push_back(l.read_report.is_null()
                         ? json{{"path", chamber::ValidUtf8(l.path)}, {"sha256", l.sha256}}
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
           {{"tool_version", chamber::ValidUtf8(d.tool_version)},
            {"command_line", chamber::ValidUtf8(d.command_line)},
            {"created_utc", d.created_utc},
            {"inputs", inputs}}}};
}

// ---------------------------------------------------------------------------------------------
// Reading

namespace {

using chamber::JsonField;

// "model": nodes, time constants, self-heating, initial state and gap policy.
void LagModelFrom(const JsonField& model, LagDocument* d) {
  const std::int64_t nodes = model["nodes"].Int(1, 2);
  const JsonField tau = model["tau_s"];
  d->model.tau_s = tau.Numbers();
  if (static_cast<std::int64_t>(d->model.tau_s.size()) != nodes)
    tau.Fail(fmt::format("expected {} values (nodes), got {}", nodes, d->model.tau_s.size()));
  for (std::size_t i = 0; i < d->model.tau_s.size(); ++i)
    if (!(d->model.tau_s[i] > 0.0))
      tau.At(i).Fail(fmt::format("time constant {} must be > 0", d->model.tau_s[i]));
  d->model.self_heating_c = model["self_heating_c"].Number();
  d->initial_state = model["initial_state"].Enum<models::LagInitialState>(
      {{"steady-state", models::LagInitialState::kSteadyState},
       {"fitted", models::LagInitialState::kFitted}});
  d->model.gap_policy = model["gap_policy"].Enum<models::GapPolicy>(
      {{"interpolate", models::GapPolicy::kInterpolate}, {"hold", models::GapPolicy::kHold}});
}

// "decimation" and the optional "integrator" tolerances.
void DecimationAndIntegratorFrom(const JsonField& top, LagDocument* d) {
  const JsonField block = top["decimation"]["block_s"];
  d->model.decimate_s = block.Number();
  if (!models::DecimationBlockOk(d->model.decimate_s))
    block.Fail(fmt::format("must be 0 (no decimation) or in [{}, {}] s, got {}",
                           models::kMinDecimateS, models::kMaxDecimateS, d->model.decimate_s));
  if (const auto integ = top.Find("integrator")) {
    d->rel_tol = integ->NumberOr("rel_tol", d->rel_tol);
    d->abs_tol_c = integ->NumberOr("abs_tol_c", d->abs_tol_c);
    if (!(d->rel_tol > 0.0 && d->rel_tol < 1.0))
      (*integ)["rel_tol"].Fail(fmt::format("must be in (0, 1), got {}", d->rel_tol));
    if (!(d->abs_tol_c > 0.0))
      (*integ)["abs_tol_c"].Fail(fmt::format("must be > 0, got {}", d->abs_tol_c));
  }
}

// "parameters" (names, values, standard errors of one size) and their square "covariance".
void ParametersAndCovarianceFrom(const JsonField& top, LagDocument* d) {
  const JsonField params = top["parameters"];
  d->names = params["names"].Strings();
  d->values = params["values"].Numbers();
  d->std_errors = params["std_errors"].Numbers();
  if (d->values.size() != d->names.size() || d->std_errors.size() != d->names.size())
    params.Fail(fmt::format("{} names, {} values, {} std_errors: sizes differ", d->names.size(),
                            d->values.size(), d->std_errors.size()));
  const JsonField cov = top["covariance"];
  if (cov.Size() != d->names.size())
    cov.Fail(fmt::format("expected a {0}x{0} array of numbers", d->names.size()));
  for (std::size_t r = 0; r < cov.Size(); ++r) {
    const JsonField row = cov.At(r);
    if (row.Size() != d->names.size())
      row.Fail(fmt::format("expected a row of {} numbers", d->names.size()));
    d->covariance.push_back(row.Numbers());
  }
}

// One log of "metrics.logs".
LagLogRecord LagLogRecordFrom(const JsonField& l) {
  LagLogRecord rec;
  rec.path = l["path"].String();
  rec.sha256 = l.StringOr("sha256", "");
  rec.rows = l["rows"].Count();
  rec.blocks = l["blocks"].Count();
  rec.duration_s = l.NumberOr("duration_s", 0.0);
  rec.drive_span_c = l.NumberOr("drive_span_c", 0.0);
  rec.block_rms_c = l.NumberOr("block_rms_c", 0.0);
  rec.row_rms_c = l.NumberOr("row_rms_c", 0.0);
  if (const auto init = l.Find("initial_c")) rec.initial_c = init->Numbers();
  return rec;
}

// The optional "metrics" (with the per-log records).
void MetricsFrom(const JsonField& top, LagDocument* d) {
  const auto metrics = top.Find("metrics");
  if (!metrics) return;
  d->residual_sigma_c = metrics->NumberOr("residual_sigma_c", 0.0);
  d->prediction_rms_c = metrics->NumberOr("prediction_rms_c", 0.0);
  d->condition_number = metrics->NumberOr("condition_number", 0.0);
  if (const auto logs = metrics->Find("logs"))
    for (std::size_t i = 0; i < logs->Size(); ++i) d->logs.push_back(LagLogRecordFrom(logs->At(i)));
}

// The optional "solver" object and "provenance" (each log's read report, by position).
void SolverAndProvenanceFrom(const JsonField& top, LagDocument* d) {
  if (const auto solver = top.Find("solver")) {
    solver->ExpectObject();
    d->solver = solver->json();
  }
  if (const auto prov = top.Find("provenance")) {
    d->tool_version = prov->StringOr("tool_version", "");
    d->command_line = prov->StringOr("command_line", "");
    d->created_utc = prov->StringOr("created_utc", "");
    if (const auto inputs = prov->Find("inputs"))
      for (std::size_t i = 0; i < inputs->Size() && i < d->logs.size(); ++i)
        d->logs[i].read_report = inputs->At(i).json();
  }
}

}  // namespace

LagDocument LagDocumentFromJson(const chamber::JsonField& top) {
  chamber::CheckFormat(top, kLagFormat, kLagVersion);
  LagDocument d;
  d.drive = top["drive"].Enum<chamber::Column>(
      {{"case", chamber::Column::kCaseTemp}, {"chamber", chamber::Column::kChamberTemp}});
  const JsonField model = top["model"];
  LagModelFrom(model, &d);
  DecimationAndIntegratorFrom(top, &d);
  ParametersAndCovarianceFrom(top, &d);
  MetricsFrom(top, &d);
  SolverAndProvenanceFrom(top, &d);
  std::string why;
  if (!d.model.IsValid(&why)) model.Fail(why);
  return d;
}

LagDocument LagDocumentFromJson(const json& j, const std::string& file) {
  const chamber::JsonSource source{file, {}};
  return LagDocumentFromJson(chamber::JsonField(j, source));
}

}  // namespace thermocal::cli
