// report.html of `thermocal validate` (report_html.h), in stages: the plots of each channel
// (offset against temperature, hysteresis per bin, residual against time, the model curve,
// repeatability) rendered in one gnuplot batch (gnuplot.h), then the page: head, summary table,
// logs table, and per channel its trust, thin bins, metric table (the rows of metrics.h), checks
// and figures.
#include "report_html.h"

#include <fmt/core.h>
#include <fmt/format.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "gnuplot.h"
#include "thermocal_version.h"
#include "triad_report_html.h"

namespace thermocal::cli {
namespace fs = std::filesystem;
using chamber::Column;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

const char* kHeat = "#d62728";
const char* kCool = "#1f77b4";
const char* kSoak = "#8c8c8c";
const char* kHeatLight = "#f2a7a7";
const char* kCoolLight = "#a9c9ec";
const char* kSoakLight = "#d0d0d0";
const char* kTemp = "#ff7f0e";
const char* kModel = "#2ca02c";

std::string Name(Column c) { return std::string(chamber::ColumnName(c)); }

std::string Fmt(double v, const char* spec = "{:.3g}") {
  if (!std::isfinite(v)) return "n/a";
  return fmt::format(fmt::runtime(spec), v);
}

std::string PointType(std::size_t run) {
  static const int kTypes[] = {7, 5, 9, 13, 11, 3};
  return std::to_string(kTypes[run % 6]);
}

std::string LogLabel(const ValidationResult& r, std::size_t log) {
  const std::string p = r.logs[log].read_report.value("path", "");
  return fmt::format("log {} ({})", log + 1, fs::path(p).filename().string());
}

const char* VerdictClass(Verdict v) {
  return v == Verdict::kPass ? "pass" : v == Verdict::kFail ? "fail" : "nospec";
}

// =============================================================================================
// Plots

struct PlotRef {
  std::string caption;
  std::size_t index = 0;
};

/// What every plot of a channel needs.
struct ChannelPlots {
  PlotBatch& batch;
  const ValidationResult& result;
  const ChannelResult& cr;
  std::string name, unit;
  std::size_t min_branch_samples = 0;
  bool multi = false;  ///< several logs
  std::vector<PlotRef>* refs = nullptr;

  void Add(const std::string& title, const std::string& body) {
    refs->push_back({title, batch.Add(title, body)});
  }
};

/// The decimated series of a signal by branch (PlotSeries, plot_decimation.h), drawn as thin
/// lines through each column's minimum and maximum (a skipped column breaks the line): three
/// data files. `x_scale`, `x_shift`: x drawn as (x - x_shift) x x_scale.
void DrawnByBranch(PlotBatch& batch, PlotCommand& cmd, const std::array<DrawnSeries, 3>& series,
                   double x_shift = 0.0, double x_scale = 1.0) {
  static const char* kColour[3] = {kHeatLight, kCoolLight, kSoakLight};
  static const char* kTitle[3] = {"heating", "cooling", "soak"};
  for (std::size_t slot : {std::size_t{2}, std::size_t{0}, std::size_t{1}}) {
    const DrawnSeries& s = series[slot];
    std::vector<std::vector<double>> rows;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (i > 0 && s.column[i] > s.column[i - 1] + 1) rows.emplace_back();  // a blank line
      rows.push_back({(s.x[i] - x_shift) * x_scale, s.y[i]});
    }
    cmd.Add(batch.Data(rows),
            fmt::format("u 1:2 w l lw 1 lc rgb '{}' t '{} (min/max per column)'", kColour[slot],
                        kTitle[slot]),
            !rows.empty());
  }
}

void BranchBinMeans(PlotBatch& batch, PlotCommand& cmd, const models::HysteresisAnalysis& a,
                    double add, std::size_t min_count, const std::string& suffix,
                    const std::string& pt) {
  std::vector<std::vector<double>> h, c;
  for (const auto& b : a.bins) {
    if (b.heating.count >= min_count) h.push_back({b.centre_c, b.heating.mean + add});
    if (b.cooling.count >= min_count) c.push_back({b.centre_c, b.cooling.mean + add});
  }
  cmd.Add(batch.Data(h),
          fmt::format("u 1:2 w lp lw 2 pt {} ps 0.6 lc rgb '{}' t 'heating bin mean{}'", pt, kHeat,
                      suffix),
          !h.empty());
  cmd.Add(batch.Data(c),
          fmt::format("u 1:2 w lp lw 2 pt {} ps 0.6 lc rgb '{}' t 'cooling bin mean{}'", pt, kCool,
                      suffix),
          !c.empty());
}

/// 1. Offset against temperature, raw and compensated (per log).
void PlotOffsetAgainstTemperature(ChannelPlots& p) {
  for (const ChannelLogResult& l : p.cr.logs) {
    const std::string title =
        fmt::format("{}: offset against temperature, {}", p.name, LogLabel(p.result, l.log));
    std::string body = "set multiplot layout 1,2 title " + GpText(title) + "\n";
    body += "set key inside top left box opaque font ',9'\nset xlabel 'temperature [°C]'\n";
    body += "set ylabel " + GpText(p.unit) + "\n";
    PlotCommand raw, comp;
    DrawnByBranch(p.batch, raw, l.plot.raw_vs_temp);
    BranchBinMeans(p.batch, raw, l.raw, 0.0, p.min_branch_samples, "", "7");
    DrawnByBranch(p.batch, comp, l.plot.compensated_vs_temp);
    BranchBinMeans(p.batch, comp, l.compensated, 0.0, p.min_branch_samples, "", "7");
    body += "set title 'raw (mean removed)'\n" + raw.Str();
    body += "set title 'compensated (raw - model)'\n" + comp.Str();
    body += "unset multiplot\n";
    p.Add(title, body);
  }
}

/// The hysteresis series of one log for PlotHysteresisPerBin.
void HysteresisSeries(ChannelPlots& p, PlotCommand& cmd, const ChannelLogResult& l,
                      bool positive_only) {
  const std::string suffix = p.multi ? fmt::format(" (log {})", l.log + 1) : "";
  const std::string pt = PointType(l.log);
  std::vector<std::vector<double>> hr, hc, fl;
  for (const auto& b : l.raw.bins)
    if (b.has_hysteresis && (!positive_only || b.hysteresis > 0))
      hr.push_back({b.centre_c, b.hysteresis});
  for (const auto& b : l.compensated.bins) {
    if (!b.has_hysteresis) continue;
    if (!positive_only || b.hysteresis > 0) hc.push_back({b.centre_c, b.hysteresis});
    if (!positive_only || b.hysteresis_floor > 0) fl.push_back({b.centre_c, b.hysteresis_floor});
  }
  cmd.Add(p.batch.Data(hr),
          fmt::format("u 1:2 w lp lw 1.5 dt 2 pt {} ps 0.6 lc rgb '#9467bd' t 'raw{}'", pt, suffix),
          !hr.empty());
  cmd.Add(
      p.batch.Data(hc),
      fmt::format("u 1:2 w lp lw 2 pt {} ps 0.6 lc rgb '#000000' t 'compensated{}'", pt, suffix),
      !hc.empty());
  cmd.Add(p.batch.Data(fl),
          fmt::format("u 1:2 w l lw 1.5 dt 3 lc rgb '{}' t 'noise floor per bin E|D_b|{}'", kSoak,
                      suffix),
          !fl.empty());
  const MetricDef& hmax = Metric(MetricId::kHysteresisMax);
  const double fmax = FloorValue(hmax, l.compensated.floor);
  if (std::isfinite(fmax) && fmax > 0 && !hc.empty())
    cmd.AddRaw(fmt::format("{:.10g} w l lw 1.5 dt 4 lc rgb '{}' t 'noise floor of {}{}'", fmax,
                           kModel, hmax.key, suffix));
}

/// 2. Hysteresis per bin with the noise floor and the limit (all logs).
void PlotHysteresisPerBin(ChannelPlots& p) {
  const std::string title = p.name + ": hysteresis |mean(heating) - mean(cooling)| per bin";
  std::string body = "set title " + GpText(title) + "\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel " + GpText("hysteresis [" + p.unit + "]") + "\n";
  PlotCommand cmd;
  bool any_positive = false;
  for (const ChannelLogResult& l : p.cr.logs)
    for (const auto& b : l.raw.bins)
      if (b.has_hysteresis && b.hysteresis > 0) any_positive = true;
  if (any_positive) body += "set logscale y\n";
  for (const ChannelLogResult& l : p.cr.logs) HysteresisSeries(p, cmd, l, any_positive);
  const std::string hmax = Key(MetricId::kHysteresisMax);
  if (auto it = p.cr.limits.find(hmax); it != p.cr.limits.end() && it->second.max && !cmd.empty())
    cmd.AddRaw(
        fmt::format("{:.10g} w l lw 2 lc rgb '{}' t 'limit {}'", *it->second.max, kHeat, hmax));
  body += cmd.Str();
  p.Add(title, body);
}

/// 3. Residual against time with the temperature (per log).
void PlotResidualAgainstTime(ChannelPlots& p) {
  for (const ChannelLogResult& l : p.cr.logs) {
    const std::string title =
        fmt::format("{}: compensated residual against time, {}", p.name, LogLabel(p.result, l.log));
    const double t0 = l.plot.time0_s;
    std::string body = "set title " + GpText(title) + "\nset xlabel 'time [h]'\n";
    body += "set ylabel " + GpText("residual [" + p.unit + "]") + "\n";
    body += "set y2label 'temperature [°C]'\nset y2tics\nset ytics nomirror\n";
    PlotCommand cmd;
    DrawnByBranch(p.batch, cmd, l.plot.compensated_vs_time, t0, 1.0 / 3600.0);
    std::vector<std::vector<double>> blk;
    for (std::size_t i = 0; i < l.plot.block_time_s.size(); ++i)
      blk.push_back({(l.plot.block_time_s[i] - t0) / 3600.0, l.plot.block_compensated[i],
                     l.plot.block_temp_c[i]});
    const std::string f = p.batch.Data(blk);
    cmd.Add(f, "u 1:2 w l lw 1.5 lc rgb '#000000' t 'block mean'", !blk.empty());
    cmd.Add(f,
            fmt::format("u 1:3 axes x1y2 w l lw 2 lc rgb '{}' t 'temperature (right axis)'", kTemp),
            !blk.empty());
    body += cmd.Str();
    p.Add(title, body);
  }
}

/// Allan deviation of the compensated residual on the soaks, log-log, with its bounds (all logs
/// with a curve; none: no plot, the table says why).
void PlotAllan(ChannelPlots& p) {
  const std::string title = p.name + ": Allan deviation of the compensated residual on the soaks";
  std::string body = "set title " + GpText(title) + "\nset xlabel 'cluster time tau [s]'\n";
  body += "set ylabel " + GpText("Allan deviation [" + p.unit + "]") + "\n";
  body += "set logscale xy\nset format y '%.1e'\n";
  PlotCommand cmd;
  for (const ChannelLogResult& l : p.cr.logs) {
    if (!l.allan.result) continue;
    const std::string suffix = p.multi ? fmt::format(" (log {})", l.log + 1) : "";
    std::vector<std::vector<double>> pts;
    for (const models::AllanPoint& a : l.allan.result->points)
      if (a.adev > 0 && a.adev_lo > 0 && std::isfinite(a.adev_hi))
        pts.push_back({a.tau_s, a.adev, a.adev_lo, a.adev_hi});
    const std::string f = p.batch.Data(pts);
    cmd.Add(f,
            fmt::format("u 1:3:4 w filledcurves fc rgb '{}' fs transparent solid 0.3 noborder "
                        "t '{:g} % bounds{}'",
                        kSoak, 100.0 * l.allan.result->confidence, suffix),
            !pts.empty());
    cmd.Add(f,
            fmt::format("u 1:2 w lp lw 2 pt {} ps 0.6 lc rgb '#000000' t 'ADEV{}'",
                        PointType(l.log), suffix),
            !pts.empty());
  }
  if (cmd.empty()) return;
  body += cmd.Str();
  p.Add(title, body);
}

/// 4. Model curve with its 95 % band.
void PlotModelCurve(ChannelPlots& p, const ChannelModel& cm) {
  const std::string title = p.name + ": steady-state model with its 95 % band";
  const auto& sc = cm.model.scale();
  std::vector<std::vector<double>> curve;
  bool band = cm.model.has_covariance();
  constexpr int kGrid = 200;
  for (int i = 0; i <= kGrid; ++i) {
    const double T = sc.t_min_c + (sc.t_max_c - sc.t_min_c) * i / kGrid;
    const auto b = cm.model.SteadyStateBand95(T);
    if (!std::isfinite(b.lower) || !std::isfinite(b.upper)) band = false;
    curve.push_back({T, b.offset, b.lower, b.upper, b.half_width});
  }
  std::string body = "set title " + GpText(title) + "\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel " + GpQuote("offset [" + p.unit + "]") + "\n";
  PlotCommand cmd;
  const std::string f = p.batch.Data(curve);
  if (band) {
    body += "set y2label " + GpQuote("95 % half-width [" + p.unit + "]") +
            "\nset y2tics\nset ytics nomirror\nset format y2 '%.1s%c'\n";
    cmd.Add(f,
            fmt::format("u 1:3:4 w filledcurves fc rgb '{}' fs transparent solid 0.3 "
                        "noborder t '95 % band'",
                        kModel),
            true);
  }
  cmd.Add(f, fmt::format("u 1:2 w l lw 2 lc rgb '{}' t 'steady-state model'", kModel), true);
  if (band)
    cmd.Add(f, "u 1:5 axes x1y2 w l lw 1 dt 2 lc rgb '#555555' t 'band half-width (right axis)'",
            true);
  for (const ChannelLogResult& l : p.cr.logs)
    BranchBinMeans(p.batch, cmd, l.raw, l.raw_centre, p.min_branch_samples,
                   p.multi ? fmt::format(" raw (log {})", l.log + 1) : " raw", PointType(l.log));
  body += cmd.Str();
  p.Add(title, body);
}

/// 5. Repeatability.
void PlotRepeatability(ChannelPlots& p, const models::Repeatability& rep) {
  const std::string title = p.name + ": run-to-run repeatability (compensated bin means)";
  std::string body = "set title " + GpText(title) + "\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel " + GpQuote("compensated bin mean [" + p.unit + "]") + "\n";
  PlotCommand cmd;
  for (std::size_t run = 0; run < rep.runs; ++run) {
    std::vector<std::vector<double>> pts;
    for (const auto& b : rep.bins)
      if (b.run_means[run]) pts.push_back({b.centre_c, *b.run_means[run]});
    cmd.Add(p.batch.Data(pts),
            fmt::format("u 1:2 w lp lw 1.5 pt {} ps 0.6 t {}", PointType(run),
                        GpText(LogLabel(p.result, p.cr.logs[run].log))),
            !pts.empty());
  }
  body += cmd.Str();
  p.Add(title, body);
}

/// All plots of all channels, added to `batch`; per channel the references into the batch.
std::map<Column, std::vector<PlotRef>> AddPlots(PlotBatch& batch, const ValidationResult& result,
                                                const ReportInputs& inputs) {
  std::map<Column, std::vector<PlotRef>> plots;
  for (const ChannelResult& cr : result.channels) {
    ChannelPlots p{batch,
                   result,
                   cr,
                   Name(cr.channel),
                   std::string(chamber::ColumnUnit(cr.channel)),
                   inputs.options.hysteresis.min_branch_samples,
                   cr.logs.size() > 1,
                   &plots[cr.channel]};
    PlotOffsetAgainstTemperature(p);
    PlotHysteresisPerBin(p);
    PlotResidualAgainstTime(p);
    PlotAllan(p);
    if (inputs.model)
      if (const ChannelModel* cm = inputs.model->Find(cr.channel)) PlotModelCurve(p, *cm);
    if (cr.repeatability && !cr.repeatability->bins.empty())
      PlotRepeatability(p, *cr.repeatability);
  }
  return plots;
}

// =============================================================================================
// Page

std::string PageHead(const ValidationResult& result, const ReportInputs& inputs) {
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  h += "<title>thermocal calibration report</title>\n<style>\n"
       "body{font-family:Helvetica,Arial,sans-serif;margin:2em;color:#222;max-width:1000px}\n"
       "table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #ccc;padding:4px 8px;"
       "text-align:right;font-size:13px}th{background:#f3f3f3}td.l,th.l{text-align:left}\n"
       ".pass{background:#d9f2d9;font-weight:bold}.fail{background:#f8d0d0;font-weight:bold}"
       ".nospec{background:#eeeeee}\n"
       // Figures off screen are laid out and painted only when scrolled to (the browser's
       // content-visibility), so a report of many plots opens as fast as its first screen.
       "figure{margin:1em 0;content-visibility:auto;contain-intrinsic-size:auto 1000px auto "
       "560px}figure svg{max-width:100%;height:auto;border:1px solid #eee}"
       "figcaption{font-size:12px;color:#555}\n"
       "code{font-size:12px}\n</style>\n</head>\n<body>\n";
  h += "<h1>thermocal calibration report</h1>\n";
  h += fmt::format("<p>Overall verdict: <span id=\"overall-verdict\" class=\"{}\">{}</span></p>\n",
                   VerdictClass(result.overall), HtmlEscape(ToString(result.overall)));
  h += "<p>Model <code>" + HtmlEscape(inputs.model_path) + "</code> (SHA-256 <code>" +
       HtmlEscape(inputs.model_sha256) + "</code>)";
  if (!inputs.spec_path.empty())
    h += ", spec <code>" + HtmlEscape(inputs.spec_path) + "</code>";
  else
    h += ", no spec";
  h += fmt::format(". Bins of {:g} °C. thermocal {}.</p>\n", inputs.options.hysteresis.bin_width_c,
                   THERMOCAL_VERSION);
  return h;
}

/// The summary: per channel its verdict, trust and the headline metrics (raw -> compensated).
std::string SummaryTable(const ValidationResult& result) {
  using enum MetricId;
  const auto key = [](MetricId id) { return HtmlEscape(Metric(id).key); };
  std::string h = fmt::format(
      "<h2>Summary</h2>\n<table id=\"summary\">\n<tr><th class=\"l\">channel</th><th>verdict</th>"
      "<th>trust</th><th>{} raw → compensated</th><th>noise floor</th><th>ratio</th>"
      "<th>significant max</th><th>{} raw → compensated</th><th>σ before → after</th>"
      "<th>improvement ({})</th><th class=\"l\">checks failed</th></tr>\n",
      key(kHysteresisMax), key(kResidualRms), key(kHysteresisMax));
  for (const ChannelResult& cr : result.channels) {
    const auto v = [&](MetricId id) { return ValueOf(cr.values, id); };
    double floor_h = kNaN;
    for (const auto& l : cr.logs)
      if (l.log == cr.worst_log.at(Key(kHysteresisMax)))
        floor_h = FloorValue(Metric(kHysteresisMax), l.compensated.floor);
    std::string failed;
    for (const auto& c : cr.checks)
      if (!c.passed) failed += (failed.empty() ? "" : "; ") + c.metric + ": " + c.note;
    h += fmt::format(
        "<tr><td class=\"l\"><a href=\"#{0}\">{0}</a></td><td class=\"{1}\">{2}</td>"
        "<td class=\"{13}\">{14}</td><td>{3} → {4}</td><td>{5}</td><td>{6}</td><td>{15}</td>"
        "<td>{7} → {8}</td><td>{9} → {10}</td><td>{11}</td><td class=\"l\">{12}</td></tr>\n",
        Name(cr.channel), VerdictClass(cr.verdict), HtmlEscape(ToString(cr.verdict)),
        Fmt(v(kRawHysteresisMax)), Fmt(v(kHysteresisMax)), Fmt(floor_h),
        Fmt(v(kFloorRatioHysteresisMax), "{:.2f}"), Fmt(v(kRawResidualRms)), Fmt(v(kResidualRms)),
        Fmt(v(kSigmaBefore)), Fmt(v(kSigmaAfter)), Fmt(v(kImprovementHysteresisMax), "{:.1f}"),
        HtmlEscape(failed.empty() ? "-" : failed),
        cr.trust == models::Trust::kGood ? "pass" : "fail", HtmlEscape(models::ToString(cr.trust)),
        Fmt(v(kHysteresisMaxSignificant)));
  }
  h += "</table>\n<p>Values in channel units (rad/s, m/s²). Noise floor: the expected value of the "
       "metric on white noise of the same sampling (docs/report-format.md). Significant max: the "
       "largest hysteresis among the bins that stand out of their own noise (0 when none does). "
       "Trust: whether the channel's offset follows the temperature at all (model.json).</p>\n";
  return h;
}

std::string LogsTable(const ValidationResult& result) {
  std::string h =
      "<h2>Logs</h2>\n<table><tr><th class=\"l\">log</th><th>rows</th><th>skipped lines</th>"
      "<th>heating / cooling / soak rows</th><th>temperature [°C]</th><th>rows clamped</th>"
      "<th class=\"l\">SHA-256</th></tr>\n";
  for (std::size_t i = 0; i < result.logs.size(); ++i) {
    const LogSummary& l = result.logs[i];
    h += fmt::format(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{} / {} / {}</td><td>{:.1f} … "
        "{:.1f}</td><td>{}</td><td class=\"l\"><code>{}</code></td></tr>\n",
        HtmlEscape(LogLabel(result, i)), l.rows, l.read_report.value("lines_skipped", 0),
        l.heating_rows, l.cooling_rows, l.soak_rows, l.temp_min_c, l.temp_max_c, l.rows_clamped,
        HtmlEscape(l.read_report.value("sha256", "")));
  }
  return h + "</table>\n";
}

/// The trust warning and the thin bins of a channel.
std::string ChannelNotes(const ValidationResult& result, const ChannelResult& cr,
                         const ReportInputs& inputs) {
  std::string h;
  if (cr.trust != models::Trust::kGood) {
    h += "<p class=\"trust\"><span class=\"fail\">trust poor</span>: the offset of this "
         "channel does not follow the temperature; its model compensates little or nothing.</p>"
         "\n<ul>\n";
    for (const std::string& r : cr.trust_reasons) h += "<li>" + HtmlEscape(r) + "</li>\n";
    h += "</ul>\n";
  }
  for (const ChannelLogResult& l : cr.logs)
    if (l.compensated.thin_bins > 0)
      h += fmt::format(
          "<p>{}: {} thin bin{} (a branch with fewer than {} samples or {:g} s there) listed in "
          "report.json but not counted in the hysteresis.</p>\n",
          HtmlEscape(LogLabel(result, l.log)), l.compensated.thin_bins,
          l.compensated.thin_bins == 1 ? "" : "s", inputs.options.hysteresis.min_branch_samples,
          inputs.options.hysteresis.min_branch_duration_s);
  return h;
}

/// Every metric of the table (metrics.h) for one channel: value, noise floor (of the log the
/// value comes from), the direction that is worse, the definition.
std::string MetricTable(const ChannelResult& cr) {
  std::string h = fmt::format(
      "<table class=\"metrics\" id=\"metrics-{}\"><tr><th class=\"l\">metric</th><th>value</th>"
      "<th>noise floor</th><th>worse</th><th class=\"l\">definition</th></tr>\n",
      Name(cr.channel));
  for (const MetricDef& m : kMetrics) {
    const std::string key(m.key);
    const double value = ValueOf(cr.values, m.id);
    std::string shown = Fmt(value, "{:.4g}");
    if (m.unit == MetricUnit::kFlag) shown = std::string(models::ToString(cr.trust));
    double floor = kNaN;
    if (m.floor)
      for (const auto& l : cr.logs)
        if (auto it = cr.worst_log.find(key); it != cr.worst_log.end() && l.log == it->second)
          floor = FloorValue(m, l.compensated.floor);
    h += fmt::format(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td>"
        "</tr>\n",
        HtmlEscape(key), HtmlEscape(shown), m.floor ? Fmt(floor, "{:.4g}") : "-",
        m.worse == Worse::kHigher ? "higher" : "lower", HtmlEscape(m.description));
  }
  return h + "</table>\n";
}

/// One read-off of the Allan deviation: value [lo, hi] at tau, or the reason it is not observed.
std::string ReadOffCell(const models::AllanReadOff& r) {
  if (!r.observed)
    return fmt::format("not observed (≤ {}): {}", Fmt(r.upper_limit, "{:.3g}"), r.reason);
  return fmt::format("{} [{}, {}] at τ = {} s", Fmt(r.value, "{:.3g}"), Fmt(r.lo, "{:.3g}"),
                     Fmt(r.hi, "{:.3g}"), Fmt(r.tau_s, "{:.3g}"));
}

/// The Allan read-offs of each log (N, B, K), or why the log has no curve.
std::string AllanTable(const ValidationResult& result, const ChannelResult& cr) {
  const std::string u(chamber::ColumnUnit(cr.channel));
  std::string h = fmt::format(
      "<table class=\"allan\" id=\"allan-{}\"><tr><th class=\"l\">log (soaks)</th><th>τ₀ [s]</th>"
      "<th>samples</th><th class=\"l\">random walk N [{}·√s]</th><th class=\"l\">bias "
      "instability B [{}]</th><th class=\"l\">rate random walk K [{}/√s]</th></tr>\n",
      Name(cr.channel), HtmlEscape(u), HtmlEscape(u), HtmlEscape(u));
  for (const ChannelLogResult& l : cr.logs) {
    const SoakAllan& a = l.allan;
    const std::string label = HtmlEscape(LogLabel(result, l.log)) +
                              fmt::format(" ({} soaks, {} pieces, {} short pieces skipped)",
                                          a.soaks, a.pieces_used, a.pieces_short);
    if (!a.result) {
      h += fmt::format(
          "<tr><td class=\"l\">{}</td><td colspan=\"5\" class=\"l\">no Allan "
          "deviation: {}</td></tr>\n",
          label, HtmlEscape(a.reason));
      continue;
    }
    const models::AllanResult& r = *a.result;
    h += fmt::format(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td>"
        "<td class=\"l\">{}</td><td class=\"l\">{}</td></tr>\n",
        label, Fmt(r.tau0_s, "{:.4g}"), r.samples, HtmlEscape(ReadOffCell(r.random_walk)),
        HtmlEscape(ReadOffCell(r.bias_instability)), HtmlEscape(ReadOffCell(r.rate_random_walk)));
  }
  return h + "</table>\n";
}

}  // namespace

std::string ChecksTableHtml(const std::vector<LimitCheck>& checks) {
  if (checks.empty()) return {};
  std::string h =
      "<table><tr><th class=\"l\">metric</th><th>value</th><th>limit</th>"
      "<th>result</th></tr>\n";
  for (const auto& c : checks) {
    std::string lim;
    if (c.limit.max) lim += "≤ " + Fmt(*c.limit.max, "{:.4g}");
    if (c.limit.min)
      lim += (lim.empty() ? "" : ", ") + std::string("≥ ") + Fmt(*c.limit.min, "{:.4g}");
    const char* cls = c.skipped ? "nospec" : c.passed ? "pass" : "fail";
    const std::string& text = c.skipped || !c.passed ? c.note : std::string("pass");
    h += fmt::format(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>\n",
        HtmlEscape(c.metric), Fmt(c.value, "{:.4g}"), HtmlEscape(lim), cls, HtmlEscape(text));
  }
  return h + "</table>\n";
}

namespace {

std::string ChannelSection(const ValidationResult& result, const ChannelResult& cr,
                           const ReportInputs& inputs, const std::vector<PlotRef>& plots,
                           const std::vector<std::string>& svgs) {
  const std::string name = Name(cr.channel);
  std::string h = fmt::format("<h2 id=\"{0}\">{0} <span class=\"{1}\">{2}</span></h2>\n", name,
                              VerdictClass(cr.verdict), HtmlEscape(ToString(cr.verdict)));
  h += ChannelNotes(result, cr, inputs);
  h += ChecksTableHtml(cr.checks);
  h += MetricTable(cr);
  h += AllanTable(result, cr);
  for (const PlotRef& p : plots)
    h += "<figure>\n" + svgs.at(p.index) + "\n<figcaption>" + HtmlEscape(p.caption) +
         "</figcaption>\n</figure>\n";
  return h;
}

}  // namespace

std::string RenderReportHtml(const ValidationResult& result, const ReportInputs& inputs) {
  PlotBatch batch;
  std::map<Column, std::vector<PlotRef>> plots = AddPlots(batch, result, inputs);
  const TriadPlotRefs triad_plots = AddTriadPlots(batch, result);
  const std::vector<std::string> svgs = batch.Run();
  std::string h = PageHead(result, inputs);
  h += SummaryTable(result);
  if (result.triad || !result.triad_checks.empty())
    h += fmt::format(
        "<p>Triad checks (per static position of the turned unit): <a href=\"#triad\" "
        "class=\"{}\">{}</a></p>\n",
        VerdictClass(result.triad_verdict), HtmlEscape(ToString(result.triad_verdict)));
  h += LogsTable(result);
  for (const ChannelResult& cr : result.channels)
    h += ChannelSection(result, cr, inputs, plots[cr.channel], svgs);
  h += TriadSection(result, triad_plots, svgs);
  h += "</body>\n</html>\n";
  return h;
}

}  // namespace thermocal::cli
