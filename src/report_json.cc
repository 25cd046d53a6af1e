// report.json of `thermocal validate` (report_json.h; docs/report-format.md), in stages: options,
// per channel (its metrics from the table of metrics.h, the worst log's noise floors and bins,
// checks, per-log details, repeatability), overall verdict, provenance.
#include "report_json.h"

#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "chamber/text_encoding.h"
#include "thermocal_version.h"
#include "triad_metrics.h"

namespace thermocal::cli {
using chamber::Column;
using nlohmann::json;

namespace {

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

std::string Name(Column c) { return std::string(chamber::ColumnName(c)); }

json StatsJson(const models::BranchStats& s) {
  return {{"count", s.count},
          {"duration_s", s.duration_s},
          {"mean", s.count > 0 ? json(s.mean) : json(nullptr)},
          {"sigma", s.count > 1 ? json(s.sigma) : json(nullptr)}};
}

json RawBinJson(const models::HysteresisBin& r, double raw_centre) {
  return {{"heating_mean", r.heating.count > 0 ? json(r.heating.mean + raw_centre) : json(nullptr)},
          {"cooling_mean", r.cooling.count > 0 ? json(r.cooling.mean + raw_centre) : json(nullptr)},
          {"soak_mean", r.soak.count > 0 ? json(r.soak.mean + raw_centre) : json(nullptr)},
          {"all_mean", json(r.all.mean + raw_centre)},
          {"hysteresis", r.has_hysteresis ? json(r.hysteresis) : json(nullptr)},
          {"deviation", r.in_residual ? json(r.deviation) : json(nullptr)}};
}

json BinsJson(const models::HysteresisAnalysis& comp, const models::HysteresisAnalysis& raw,
              double raw_centre) {
  json arr = json::array();
  for (std::size_t i = 0; i < comp.bins.size(); ++i) {
    const auto& b = comp.bins[i];
    json row = {
        {"index", b.index},
        {"lo_c", b.lo_c},
        {"hi_c", b.hi_c},
        {"centre_c", b.centre_c},
        {"mean_temp_c", b.mean_temp_c},
        {"heating", StatsJson(b.heating)},
        {"cooling", StatsJson(b.cooling)},
        {"soak", StatsJson(b.soak)},
        {"all", StatsJson(b.all)},
        {"hysteresis", b.has_hysteresis ? json(b.hysteresis) : json(nullptr)},
        {"hysteresis_floor", b.has_hysteresis ? json(b.hysteresis_floor) : json(nullptr)},
        {"counted", b.has_hysteresis},
        {"not_counted_reason", b.has_hysteresis ? json(nullptr) : json(b.not_counted_reason)},
        {"thin_hysteresis",
         !b.has_hysteresis && b.has_both_branches ? json(b.hysteresis) : json(nullptr)},
        {"hysteresis_sd", b.has_both_branches ? Num(b.hysteresis_sd) : json(nullptr)},
        {"significance", b.has_both_branches ? Num(b.significance) : json(nullptr)},
        {"significant", b.significant},
        {"deviation", b.in_residual ? json(b.deviation) : json(nullptr)}};
    if (i < raw.bins.size() && raw.bins[i].index == b.index)
      row["raw"] = RawBinJson(raw.bins[i], raw_centre);
    arr.push_back(std::move(row));
  }
  return arr;
}

/// A log's noise floors: one field per metric with a floor (metrics.h), and how the noise was
/// estimated.
json FloorJson(const models::NoiseFloor& f) {
  json j = {{"noise_sigma", Num(f.noise_sigma)},
            {"method", f.noise_method},
            {"pairs", f.noise_pairs},
            {"hysteresis_max_p95", Num(f.hysteresis_max_p95)}};
  for (const MetricDef& m : kMetrics)
    if (m.floor) j[std::string(m.key)] = Num(FloorValue(m, f));
  return j;
}

/// Nested JSON of the flat metric map: "raw.x" -> raw: {x}, plain keys at the top.
void PutMetrics(const MetricValues& v, json* out) {
  for (const auto& [k, val] : v) {
    const auto dot = k.find('.');
    if (dot == std::string::npos)
      (*out)[k] = Num(val);
    else
      (*out)[k.substr(0, dot)][k.substr(dot + 1)] = Num(val);
  }
}

json RepeatabilityJson(const models::Repeatability& r) {
  json bins = json::array();
  for (const auto& b : r.bins) {
    json means = json::array();
    for (const auto& m : b.run_means) means.push_back(m ? json(*m) : json(nullptr));
    bins.push_back({{"index", b.index},
                    {"centre_c", b.centre_c},
                    {"runs", b.runs},
                    {"run_means", means},
                    {"spread_sigma", b.spread_sigma},
                    {"range", b.range},
                    {"floor_sigma", b.floor_sigma}});
  }
  return {{"runs", r.runs},
          {"spread_rms", Num(r.spread_rms)},
          {"spread_rms_floor", Num(r.spread_rms_floor)},
          {"spread_max", Num(r.spread_max)},
          {"spread_max_temp_c", Num(r.spread_max_temp_c)},
          {"run_offsets", r.run_offsets},
          {"common_bins", r.common_bins},
          {"offset_spread", Num(r.offset_spread)},
          {"bins", bins}};
}

json LimitJson(const Limit& l) {
  json j = json::object();
  if (l.max) j["max"] = *l.max;
  if (l.min) j["min"] = *l.min;
  return j;
}

json OptionsJson(const ValidateOptions& o) {
  return {{"bin_width_c", o.hysteresis.bin_width_c},
          {"bin_origin_c", o.hysteresis.bin_origin_c},
          {"min_branch_samples", o.hysteresis.min_branch_samples},
          {"min_branch_duration_s", o.hysteresis.min_branch_duration_s},
          {"significance_level", o.hysteresis.significance_level},
          {"min_bin_samples", o.hysteresis.min_bin_samples},
          {"apply_drift", o.compensate.apply_drift},
          {"allan",
           {{"min_samples", o.allan.min_samples},
            {"gap_factor", o.allan.gap_factor},
            {"max_cluster_fraction", o.allan.allan.max_cluster_fraction},
            {"confidence", o.allan.allan.confidence}}},
          {"segmentation",
           {{"derivative_window_s", o.segmentation.derivative_window_s},
            {"soak_rate_c_per_min", o.segmentation.soak_rate_c_per_min},
            {"min_soak_s", o.segmentation.min_soak_s},
            {"min_segment_s", o.segmentation.min_segment_s},
            {"min_ramp_c", o.segmentation.min_ramp_c}}}};
}

/// The channel's result on log `index` (nullptr when it has none).
const ChannelLogResult* LogResult(const ChannelResult& cr, std::size_t index) {
  const ChannelLogResult* found = nullptr;
  for (const auto& l : cr.logs)
    if (l.log == index) found = &l;
  return found;
}

/// The channel's noise floors: per metric with a floor, that of the log its value comes from;
/// the rest from the worst log of hysteresis_max (`worst`).
json ChannelFloorJson(const ChannelResult& cr, const ChannelLogResult& worst) {
  json floor = json::object();
  for (const MetricDef& m : kMetrics) {
    if (!m.floor) continue;
    const ChannelLogResult* l = LogResult(cr, cr.worst_log.at(std::string(m.key)));
    floor[std::string(m.key)] =
        Num(l ? FloorValue(m, l->compensated.floor) : std::numeric_limits<double>::quiet_NaN());
  }
  floor["hysteresis_max_p95"] = Num(worst.compensated.floor.hysteresis_max_p95);
  floor["noise_sigma"] = Num(worst.compensated.floor.noise_sigma);
  floor["method"] = worst.compensated.floor.noise_method;
  return floor;
}

json ChecksJson(const std::vector<LimitCheck>& checks) {
  json out = json::array();
  for (const LimitCheck& k : checks)
    out.push_back({{"metric", k.metric},
                   {"value", Num(k.value)},
                   {"limit", LimitJson(k.limit)},
                   {"passed", k.passed},
                   {"skipped", k.skipped},
                   {"note", k.note}});
  return out;
}

/// An array of one AllanPoint field, NaN as null.
template <typename F>
json PointArray(const models::AllanResult& a, F field) {
  json arr = json::array();
  for (const models::AllanPoint& p : a.points) arr.push_back(Num(static_cast<double>(field(p))));
  return arr;
}

json ReadOffJson(const models::AllanReadOff& r) {
  return {{"observed", r.observed},
          {"value", Num(r.value)},
          {"lo", Num(r.lo)},
          {"hi", Num(r.hi)},
          {"tau_s", Num(r.tau_s)},
          {"tau_from_s", Num(r.tau_from_s)},
          {"tau_to_s", Num(r.tau_to_s)},
          {"points", r.points},
          {"upper_limit", Num(r.upper_limit)},
          {"reason", r.reason}};
}

/// The "allan" block of a log (thermal_models/allan.h, docs/report-format.md), null when no soak
/// piece was usable.
json AllanJson(const SoakAllan& s, Column channel) {
  if (!s.result) return nullptr;
  const models::AllanResult& a = *s.result;
  const std::string u(chamber::ColumnUnit(channel));
  return {{"method", "overlapping"},
          {"tau0_s", Num(a.tau0_s)},
          {"samples", a.samples},
          {"segments", a.segments},
          {"confidence", a.confidence},
          {"edf_model", std::string(models::AllanEdfModelName(a.edf_model))},
          {"units",
           {{"tau", "s"},
            {"adev", u},
            {"random_walk", u + "*sqrt(s)"},
            {"bias_instability", u},
            {"rate_random_walk", u + "/sqrt(s)"}}},
          {"tau_s", PointArray(a, [](const auto& p) { return p.tau_s; })},
          {"adev", PointArray(a, [](const auto& p) { return p.adev; })},
          {"adev_lo", PointArray(a, [](const auto& p) { return p.adev_lo; })},
          {"adev_hi", PointArray(a, [](const auto& p) { return p.adev_hi; })},
          {"clusters", PointArray(a, [](const auto& p) { return p.clusters; })},
          {"edf", PointArray(a, [](const auto& p) { return p.edf; })},
          {"random_walk", ReadOffJson(a.random_walk)},
          {"bias_instability", ReadOffJson(a.bias_instability)},
          {"rate_random_walk", ReadOffJson(a.rate_random_walk)}};
}

/// What went into the Allan deviation of a log (soak_allan.h): always present, with the reason
/// when "allan" is null.
json AllanInputJson(const SoakAllan& s) {
  return {{"tau0_s", Num(s.tau0_s)},
          {"soaks", s.soaks},
          {"gap_cuts", s.gap_cuts},
          {"non_finite", s.non_finite},
          {"pieces", s.pieces},
          {"pieces_used", s.pieces_used},
          {"pieces_short", s.pieces_short},
          {"samples_short", s.samples_short},
          {"samples_used", s.samples_used},
          {"reason", s.result ? json(nullptr) : json(s.reason)}};
}

/// One log of a channel: its metrics, floors, bin counts and bins.
json ChannelLogJson(const ChannelLogResult& l, const ValidationResult& result, Column channel) {
  json lj;
  lj["log"] = l.log;
  lj["path"] = result.logs[l.log].read_report.value("path", "");
  PutMetrics(l.values, &lj);
  lj["noise_floor"] = FloorJson(l.compensated.floor);
  lj["raw"]["noise_floor"] = FloorJson(l.raw.floor);
  lj["raw"]["centre"] = l.raw_centre;
  lj["hysteresis_bins"] = l.compensated.hysteresis_bins;
  lj["thin_bins"] = l.compensated.thin_bins;
  lj["significant_bins"] = l.compensated.significant_bins;
  lj["significance_threshold"] = Num(l.compensated.significance_threshold);
  lj["hysteresis_max_significant_temp_c"] =
      Num(l.compensated.metrics.hysteresis_max_significant_temp_c);
  lj["residual_bins"] = l.compensated.residual_bins;
  lj["samples"] = {{"total", l.compensated.samples},
                   {"heating", l.compensated.heating_samples},
                   {"cooling", l.compensated.cooling_samples},
                   {"soak", l.compensated.soak_samples}};
  lj["bins"] = BinsJson(l.compensated, l.raw, l.raw_centre);
  lj["allan"] = AllanJson(l.allan, channel);
  lj["allan_input"] = AllanInputJson(l.allan);
  return lj;
}

json ChannelJson(const ChannelResult& cr, const ValidationResult& result) {
  json c;
  c["unit"] = std::string(chamber::ColumnUnit(cr.channel));
  c["temperature_source"] = std::string(ToString(cr.source));
  c["verdict"] = std::string(ToString(cr.verdict));
  PutMetrics(cr.values, &c);
  c[Key(MetricId::kTrust)] = std::string(models::ToString(cr.trust));  // the string, not 0/1
  c["trust_reasons"] = cr.trust_reasons;
  // The worst log of hysteresis_max gives the context and the bin table.
  const ChannelLogResult* worst = LogResult(cr, cr.worst_log.at(Key(MetricId::kHysteresisMax)));
  if (!worst) worst = &cr.logs.front();
  c["noise_floor"] = ChannelFloorJson(cr, *worst);
  c["noise_sigma"] = Num(worst->compensated.floor.noise_sigma);
  c["hysteresis_max_temp_c"] = Num(worst->compensated.metrics.hysteresis_max_temp_c);
  c["hysteresis_max_significance"] = Num(worst->compensated.metrics.hysteresis_max_significance);
  c["significance_threshold"] = Num(worst->compensated.significance_threshold);
  c["residual_peak_temp_c"] = Num(worst->compensated.metrics.residual_peak_temp_c);
  c["worst_log"] = cr.worst_log;
  c["bins_log"] = worst->log;
  c["bins"] = BinsJson(worst->compensated, worst->raw, worst->raw_centre);
  c["checks"] = ChecksJson(cr.checks);
  json logs = json::array();
  for (const ChannelLogResult& l : cr.logs) logs.push_back(ChannelLogJson(l, result, cr.channel));
  c["logs"] = logs;
  c["repeatability"] = cr.repeatability ? RepeatabilityJson(*cr.repeatability) : json(nullptr);
  return c;
}

json OverallJson(const ValidationResult& result) {
  std::size_t passed = 0, failed = 0, nospec = 0;
  for (const ChannelResult& cr : result.channels)
    (cr.verdict == Verdict::kPass ? passed : cr.verdict == Verdict::kFail ? failed : nospec)++;
  return {{"verdict", std::string(ToString(result.overall))},
          {"has_spec", result.has_spec},
          {"channels_passed", passed},
          {"channels_failed", failed},
          {"channels_no_spec", nospec},
          {"triad_verdict", std::string(ToString(result.triad_verdict))}};
}

/// The triad metrics (triad_metrics.h) by group, the spec's triad checks and their verdict.
json TriadChecksJson(const ValidationResult& result) {
  json values = json::object();
  for (const TriadMetricDef& m : kTriadMetrics) {
    const auto it = result.triad_values.find(TriadMetricName(m));
    values[std::string(m.group)][std::string(m.key)] = Num(
        it == result.triad_values.end() ? std::numeric_limits<double>::quiet_NaN() : it->second);
  }
  return {{"verdict", std::string(ToString(result.triad_verdict))},
          {"values", values},
          {"checks", ChecksJson(result.triad_checks)}};
}

json LogProvenanceJson(const LogSummary& l) {
  json nl = json::array();
  for (Column c : l.not_in_log) nl.push_back(Name(c));
  return {{"path", l.read_report.value("path", "")},
          {"sha256", l.read_report.value("sha256", "")},
          {"rows", l.rows},
          {"rows_clamped", l.rows_clamped},
          {"rows_not_static", l.rows_not_static},
          {"lines_skipped", l.read_report.value("lines_skipped", 0)},
          {"segments", l.segments},
          {"heating_rows", l.heating_rows},
          {"cooling_rows", l.cooling_rows},
          {"soak_rows", l.soak_rows},
          {"temp_min_c", l.temp_min_c},
          {"temp_max_c", l.temp_max_c},
          {"channels_not_in_log", nl},
          {"read_report", l.read_report}};
}

json ProvenanceJson(const ValidationResult& result, const ReportInputs& inputs) {
  json logs = json::array();
  for (const LogSummary& l : result.logs) logs.push_back(LogProvenanceJson(l));
  return {
      {"tool_version", THERMOCAL_VERSION},
      {"model", {{"path", chamber::ValidUtf8(inputs.model_path)}, {"sha256", inputs.model_sha256}}},
      {"spec", inputs.spec_path.empty() ? json(nullptr)
                                        : json{{"path", chamber::ValidUtf8(inputs.spec_path)},
                                               {"sha256", inputs.spec_sha256}}},
      {"logs", logs}};
}

}  // namespace

json ReportToJson(const ValidationResult& result, const ReportInputs& inputs) {
  json j;
  j["format"] = std::string(kReportFormat);
  j["version"] = kReportVersion;
  j["thermocal_version"] = THERMOCAL_VERSION;
  j["created_utc"] = UtcNow();
  j["command_line"] = chamber::ValidUtf8(inputs.command_line);
  j["options"] = OptionsJson(inputs.options);
  json channels = json::object();
  json repeat = json::object();
  for (const ChannelResult& cr : result.channels) {
    json c = ChannelJson(cr, result);
    if (cr.repeatability) repeat[Name(cr.channel)] = c["repeatability"];
    channels[Name(cr.channel)] = std::move(c);
  }
  j["overall"] = OverallJson(result);
  j["channels"] = channels;
  j["repeatability"] = {{"runs", result.logs.size()}, {"channels", repeat}};
  j["provenance"] = ProvenanceJson(result, inputs);
  if (result.triad) j["accelerometer_triad"] = ToJson(*result.triad);
  if (result.gyro) j["gyro_position_residuals"] = ToJson(*result.gyro);
  if (result.triad || !result.triad_checks.empty()) j["triad_checks"] = TriadChecksJson(result);
  return j;
}

}  // namespace thermocal::cli
