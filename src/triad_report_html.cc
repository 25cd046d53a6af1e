// The triad section of report.html (triad_report_html.h).
#include "triad_report_html.h"

#include <fmt/core.h>
#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

#include "report_html.h"
#include "triad_metrics.h"

namespace thermocal::cli {
namespace {

const char* kRaw = "#a0a0a0";
const char* kCompensated = "#1f77b4";

std::string Fmt(double v, const char* spec = "{:.3g}") {
  if (!std::isfinite(v)) return "n/a";
  return fmt::format(fmt::runtime(spec), v);
}

const char* VerdictClass(Verdict v) {
  return v == Verdict::kPass ? "pass" : v == Verdict::kFail ? "fail" : "nospec";
}

/// |a| − g per position against temperature: raw and compensated (left), compensated with its
/// noise floor (right), in mm/s².
std::string NormErrorPlot(PlotBatch& batch, const TriadValidation& v, std::string* title) {
  *title = "accelerometer triad: |a| - g per static position against temperature";
  std::vector<std::vector<double>> raw, comp;
  for (const TriadPositionCheck& p : v.positions) {
    raw.push_back({p.temp_c, 1e3 * p.raw_norm_error_m_s2});
    comp.push_back({p.temp_c, 1e3 * p.norm_error_m_s2, 1e3 * p.sigma_m_s2});
  }
  const std::string raw_file = batch.Data(raw), comp_file = batch.Data(comp);
  std::string body = "set multiplot layout 1,2 title " + GpText(*title) + "\n";
  body += "set key inside top left box opaque font ',9'\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel '|a| - g [mm/s²]'\n";
  PlotCommand both, alone;
  both.Add(raw_file, fmt::format("u 1:2 w p pt 6 ps 0.7 lc rgb '{}' t 'uncompensated'", kRaw),
           !raw.empty());
  both.Add(comp_file,
           fmt::format("u 1:2 w p pt 7 ps 0.6 lc rgb '{}' t 'compensated'", kCompensated),
           !comp.empty());
  alone.Add(
      comp_file,
      fmt::format("u 1:2:3 w yerrorbars pt 7 ps 0.6 lc rgb '{}' t 'compensated ± noise floor'",
                  kCompensated),
      !comp.empty());
  alone.AddRaw("0 w l lw 1 lc rgb '#444444' notitle");
  body += "set title " + GpText("uncompensated and compensated") + "\n" + both.Str();
  body += "set title " + GpText("compensated, error bar = the position's noise floor") + "\n" +
          alone.Str();
  body += "unset multiplot\n";
  return body;
}

/// The same-placement angles against the soaks' temperature difference.
std::string AnglePlot(PlotBatch& batch, const TriadValidation& v, std::string* title) {
  *title = "accelerometer triad: angle between the same placement at different soaks";
  std::vector<std::vector<double>> raw, comp;
  for (const TriadPairCheck& p : v.pairs) {
    const double dt = std::abs(p.temp_b_c - p.temp_a_c);
    raw.push_back({dt, p.raw_angle_mrad});
    comp.push_back({dt, p.angle_mrad, p.sigma_mrad});
  }
  std::string body = "set title " + GpText(*title) + "\n";
  body += "set key inside top left box opaque font ',9'\n";
  body += "set xlabel 'temperature difference of the two soaks [°C]'\nset ylabel 'angle [mrad]'\n";
  PlotCommand cmd;
  cmd.Add(batch.Data(raw), fmt::format("u 1:2 w p pt 6 ps 0.7 lc rgb '{}' t 'uncompensated'", kRaw),
          !raw.empty());
  cmd.Add(batch.Data(comp),
          fmt::format("u 1:2:3 w yerrorbars pt 7 ps 0.6 lc rgb '{}' t 'compensated ± noise floor'",
                      kCompensated),
          !comp.empty());
  return body + cmd.Str();
}

/// The gyro position residuals per axis against temperature (compensated with the position's
/// floor as error bar; without G beside them when the model has it), in mrad/s.
std::string GyroResidualPlot(PlotBatch& batch, const GyroValidation& g, std::string* title) {
  *title = "gyro: position residual per static position against temperature";
  static const char* kAxis[3] = {"x", "y", "z"};
  static const char* kColour[3] = {"#d62728", "#2ca02c", "#1f77b4"};
  std::string body = "set title " + GpText(*title) + "\n";
  body += "set key inside top left box opaque font ',9'\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel 'mean compensated rate - Earth rate [mrad/s]'\n";
  PlotCommand cmd;
  for (int a = 0; a < 3; ++a) {
    std::vector<std::vector<double>> comp, without;
    for (const GyroPositionCheck& p : g.positions) {
      comp.push_back({p.temp_c, 1e3 * p.residual_rad_s[a], 1e3 * p.floor_rad_s[a]});
      without.push_back({p.temp_c, 1e3 * p.residual_without_g_rad_s[a]});
    }
    if (g.has_g)
      cmd.Add(
          batch.Data(without),
          fmt::format("u 1:2 w p pt 6 ps 0.6 lc rgb '{}' t '{} without G'", kColour[a], kAxis[a]),
          !without.empty());
    cmd.Add(batch.Data(comp),
            fmt::format("u 1:2:3 w yerrorbars pt 7 ps 0.5 lc rgb '{}' t '{} compensated ± floor'",
                        kColour[a], kAxis[a]),
            !comp.empty());
  }
  cmd.AddRaw("0 w l lw 1 lc rgb '#444444' notitle");
  return body + cmd.Str();
}

std::string MetricRows(const ValidationResult& result) {
  std::string h =
      "<table><tr><th class=\"l\">metric</th><th>value</th><th>unit</th>"
      "<th class=\"l\">meaning</th></tr>\n";
  for (const TriadMetricDef& m : kTriadMetrics) {
    const auto it = result.triad_values.find(TriadMetricName(m));
    const double value = it == result.triad_values.end() ? std::nan("") : it->second;
    h += fmt::format(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>\n",
        HtmlEscape(TriadMetricName(m)), Fmt(value, "{:.4g}"), HtmlEscape(m.unit),
        HtmlEscape(m.description));
  }
  return h + "</table>\n";
}

}  // namespace

TriadPlotRefs AddTriadPlots(PlotBatch& batch, const ValidationResult& result) {
  TriadPlotRefs refs;
  if (!result.triad) return refs;
  std::string title;
  if (!result.triad->positions.empty()) {
    const std::string body = NormErrorPlot(batch, *result.triad, &title);
    refs.emplace_back(title, batch.Add(title, body));
  }
  if (!result.triad->pairs.empty()) {
    const std::string body = AnglePlot(batch, *result.triad, &title);
    refs.emplace_back(title, batch.Add(title, body));
  }
  if (result.gyro && !result.gyro->positions.empty()) {
    const std::string body = GyroResidualPlot(batch, *result.gyro, &title);
    refs.emplace_back(title, batch.Add(title, body));
  }
  return refs;
}

std::string TriadSection(const ValidationResult& result, const TriadPlotRefs& plots,
                         const std::vector<std::string>& svgs) {
  if (!result.triad && result.triad_checks.empty()) return {};
  std::string h =
      fmt::format("<h2 id=\"triad\">Triad checks <span class=\"{}\">{}</span></h2>\n",
                  VerdictClass(result.triad_verdict), HtmlEscape(ToString(result.triad_verdict)));
  if (result.triad) {
    const TriadValidation& v = *result.triad;
    h += fmt::format(
        "<p>{} static positions ({} left out: their temperature moved by more than 0.5 °C), {} "
        "pairs of the same placement at different soaks ({} other placements not judged). "
        "Gravity {:.6g} m/s². What is observable without a reference: the norm of the "
        "compensated vector against gravity, and the angle between the same placement at "
        "different temperatures (docs/report-format.md).</p>\n",
        v.positions.size(), v.positions_skipped, v.pairs.size(), v.pairs_other_placement,
        v.gravity_m_s2);
  } else {
    h += "<p>The spec limits the triad, but the model has no accelerometer triad (or the logs no "
         "accelerometer triad): the limits are not measurable.</p>\n";
  }
  if (result.gyro) {
    const GyroValidation& g = *result.gyro;
    h += fmt::format(
        "<p>Gyros: {} static positions ({} left out), residual = mean compensated rate − the "
        "Earth rate taken off ({}); floor = white noise of the mean and the Earth-rate floor "
        "{:.3g} rad/s (the horizontal Earth rate, whose direction the accelerometer cannot "
        "see). {}</p>\n",
        g.positions.size(), g.positions_skipped,
        g.latitude_deg ? fmt::format("latitude {:g}°", *g.latitude_deg)
                       : std::string("none: no latitude"),
        g.earth_rate_floor_rad_s,
        g.has_g ? "The model has the g-sensitivity G: the residuals without it are drawn beside."
                : "The model has no g-sensitivity.");
  }
  h += ChecksTableHtml(result.triad_checks);
  h += MetricRows(result);
  for (const auto& [caption, index] : plots)
    h += "<figure>\n" + svgs.at(index) + "\n<figcaption>" + HtmlEscape(caption) +
         "</figcaption>\n</figure>\n";
  return h;
}

}  // namespace thermocal::cli
