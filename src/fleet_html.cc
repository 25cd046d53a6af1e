// fleet.html of `thermocal batch` (fleet_html.h): the plots of each assessed channel (the fleet's
// curves and envelopes, histograms of the units' level, dT/dt rate probe and residual RMS)
// rendered in one gnuplot batch, then the page: yield, the units' table, the channels.
#include "fleet_html.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "gnuplot.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

using nlohmann::json;

const char* kMedian = "#000000";
const char* kBand50 = "#7fa7d6";
const char* kBand95 = "#cfdcef";
const char* kUnit = "#9a9a9a";
const char* kOut = "#d62728";

std::string Fmt(const json& v, const char* spec = "{:.3g}") {
  if (!v.is_number()) return "-";
  return fmt::format(fmt::runtime(spec), v.get<double>());
}

struct Figure {
  std::size_t index;
  std::string caption;
};

// The channel's curves: every unit (out-of-family ones in red, named), median and envelopes.
Figure CurvePlot(PlotBatch& batch, const FleetFamilyChannel& ch, const FleetFamily& fam) {
  const std::string name(chamber::ColumnName(ch.channel)), unit(chamber::ColumnUnit(ch.channel));
  const auto& r = ch.result;
  std::vector<std::vector<double>> env;
  for (std::size_t k = 0; k < ch.input.grid_c.size(); ++k)
    env.push_back({ch.input.grid_c[k], r.median[k], r.median[k] - 0.674 * r.spread[k],
                   r.median[k] + 0.674 * r.spread[k], r.median[k] - 1.96 * r.spread[k],
                   r.median[k] + 1.96 * r.spread[k]});
  const std::string title = name + ": fleet median curve, 50 % and 95 % envelopes, every unit";
  std::string body = "set title " + GpText(title) + "\nset xlabel 'temperature [°C]'\n";
  body += "set ylabel " + GpText("steady-state offset [" + unit + "]") + "\n";
  PlotCommand cmd;
  const std::string e = batch.Data(env);
  cmd.Add(e,
          fmt::format("u 1:5:6 w filledcurves fc rgb '{}' fs solid 1 noborder t '95 % envelope'",
                      kBand95),
          true);
  cmd.Add(e,
          fmt::format("u 1:3:4 w filledcurves fc rgb '{}' fs solid 1 noborder t '50 % envelope'",
                      kBand50),
          true);
  bool labelled = false;
  for (std::size_t j = 0; j < ch.units.size(); ++j) {
    const FleetFamilyUnit& u = fam.units[ch.units[j]];
    std::vector<std::vector<double>> rows;
    for (std::size_t k = 0; k < ch.input.grid_c.size(); ++k)
      rows.push_back({ch.input.grid_c[k], ch.input.curves[j][k]});
    bool out = false;  // out of family on this channel
    for (const models::FleetFeature& f : r.features) out = out || f.Flags(j);
    const std::string t = out ? GpText(u.unit + " (out of family)")
                              : (labelled ? std::string("notitle") : "t 'units'");
    if (!out) labelled = true;
    cmd.Add(batch.Data(rows),
            fmt::format("u 1:2 w l lw {} lc rgb '{}' {}", out ? 2 : 1, out ? kOut : kUnit,
                        out ? "t " + t : t),
            true);
  }
  cmd.Add(e, fmt::format("u 1:2 w l lw 2.5 lc rgb '{}' t 'fleet median'", kMedian), true);
  body += cmd.Str();
  return {batch.Add(title, body),
          fmt::format("{}: the units' steady-state curves on the common range {:.1f} … {:.1f} °C "
                      "(the overlap of their calibrated ranges); envelopes: median ± 0.674 and "
                      "± 1.96 × the pointwise robust spread (1.4826 MAD).",
                      name, ch.input.grid_c.front(), ch.input.grid_c.back())};
}

// A histogram of one feature's values over the units (those scored), out-of-family units marked.
Figure Histogram(PlotBatch& batch, const FleetFamilyChannel& ch, const models::FleetFeature& f,
                 const std::string& what, const std::string& unit) {
  const std::string name(chamber::ColumnName(ch.channel));
  std::vector<double> v;
  for (double x : f.value)
    if (std::isfinite(x)) v.push_back(x);
  const std::string title = name + ": " + what + " over the units";
  std::string body = "set title " + GpText(title) + "\nset xlabel " +
                     GpText(what + " [" + unit + "]") +
                     "\nset ylabel 'units'\nset style fill solid 0.6 border -1\nset yrange [0:*]\n";
  PlotCommand cmd;
  if (!v.empty()) {
    const auto [lo_it, hi_it] = std::minmax_element(v.begin(), v.end());
    const double lo = *lo_it, hi = *hi_it;
    const std::size_t bins =
        std::max<std::size_t>(5, static_cast<std::size_t>(std::sqrt(v.size()) * 2));
    const double width =
        hi > lo ? (hi - lo) / static_cast<double>(bins) : std::max(std::abs(lo), 1e-12) * 0.1;
    std::vector<double> count(bins, 0.0);
    for (double x : v) ++count[std::min(bins - 1, static_cast<std::size_t>((x - lo) / width))];
    std::vector<std::vector<double>> rows;
    for (std::size_t b = 0; b < bins; ++b)
      rows.push_back({lo + (static_cast<double>(b) + 0.5) * width, count[b], width});
    cmd.Add(batch.Data(rows), fmt::format("u 1:2:3 w boxes lc rgb '{}' t 'units'", kUnit), true);
    if (std::isfinite(f.median) && std::isfinite(f.threshold) && !f.one_sided)
      body += fmt::format(
          "set arrow from {0:.10g}, graph 0 to {0:.10g}, graph 1 nohead lw 2 lc rgb "
          "'{1}'\n",
          f.median, kMedian);
  }
  body += cmd.Str();
  return {batch.Add(title, body),
          fmt::format("{}: {} of the {} units scored (fleet median {:.3g}, robust scale {:.3g}).",
                      name, what, v.size(), f.median, f.scale)};
}

std::string PageHead(const json& fleet) {
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<title>thermocal fleet summary</title>\n<style>\n"
      "body{font-family:Helvetica,Arial,sans-serif;margin:2em;color:#222;max-width:1100px}\n"
      "table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #ccc;padding:4px 8px;"
      "text-align:right;font-size:13px;vertical-align:top}th{background:#f3f3f3}"
      "td.l,th.l{text-align:left}\n"
      ".pass{background:#d9f2d9;font-weight:bold}.fail,.error,.out{background:#f8d0d0;"
      "font-weight:bold}.nospec,.not-run{background:#eeeeee}\n"
      "figure{margin:1em 0;content-visibility:auto;contain-intrinsic-size:auto 1000px auto "
      "480px}figure svg{max-width:100%;height:auto;border:1px solid #eee}"
      "figcaption{font-size:12px;color:#555}ul{margin:0;padding-left:1.2em}\n"
      "code{font-size:12px}\n</style>\n</head>\n<body>\n<h1>thermocal fleet summary</h1>\n";
  const json& c = fleet.at("counts");
  const std::string spec = fleet.value("spec", "");
  h += fmt::format(
      "<h2>Yield</h2>\n<table id=\"yield\"><tr><th class=\"l\">spec</th><th>units</th><th>pass</th>"
      "<th>fail</th><th>error</th><th>not run</th><th>yield</th><th>out of family</th></tr>\n"
      "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>"
      "<td id=\"yield-value\">{:.1f} %</td><td>{}</td></tr>\n</table>\n",
      spec.empty() ? std::string("none (pass = every step ran)")
                   : "<code>" + HtmlEscape(spec) + "</code>",
      c.value("units", 0), c.value("pass", 0), c.value("fail", 0), c.value("error", 0),
      c.value("not_run", 0), 100.0 * fleet.value("yield", 0.0), c.value("out_of_family", 0));
  h += fmt::format("<p>Manifest <code>{}</code>. thermocal {}.{}</p>\n",
                   HtmlEscape(fleet.value("manifest", "")), THERMOCAL_VERSION,
                   fleet.value("interrupted", false) ? " <b>The batch was interrupted.</b>" : "");
  return h;
}

// Per channel, how many units failed its spec checks.
std::string ChannelYield(const json& fleet) {
  std::map<std::string, std::pair<int, int>> n;  // channel -> (with a verdict, failed)
  for (const json& u : fleet.at("units"))
    if (u.contains("channels"))
      for (const auto& [ch, row] : u["channels"].items()) {
        ++n[ch].first;
        n[ch].second += row.value("verdict", "") == "fail";
      }
  if (n.empty()) return {};
  std::string h =
      "<table id=\"channel-yield\"><tr><th class=\"l\">channel</th><th>units</th>"
      "<th>failed its checks</th></tr>\n";
  for (const auto& [ch, v] : n)
    h += fmt::format("<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td></tr>\n", HtmlEscape(ch),
                     v.first, v.second);
  return h + "</table>\n";
}

std::string UnitsTable(const json& fleet, const FleetFamily& fam) {
  std::vector<std::string> channels;
  for (const FleetFamilyChannel& ch : fam.channels)
    channels.emplace_back(chamber::ColumnName(ch.channel));
  std::string h = "<h2>Units</h2>\n";
  h += "<p>" +
       HtmlEscape(
           fam.assessed
               ? fmt::format("Out of family assessed over {} units: robust z of each channel's "
                             "curve level, slope and shape, dT/dt rate probe and residual "
                             "RMS against the fleet's, flagged above {:.1f} (false-alarm "
                             "level {:g} per feature; docs/batch.md).",
                             fam.units_assessed, fam.threshold, fam.false_alarm)
               : "Out of family " + fam.note + ".") +
       "</p>\n";
  h += "<table id=\"units\"><tr><th class=\"l\">unit</th><th>verdict</th><th>out of family</th>";
  for (const std::string& c : channels)
    h += "<th>" + HtmlEscape(c) + "<br>residual RMS / hyst. max</th>";
  h += "<th class=\"l\">reasons</th></tr>\n";
  for (const json& u : fleet.at("units")) {
    const std::string name = u.value("unit", ""), verdict = u.value("verdict", "");
    const std::string link =
        u.contains("report")
            ? fmt::format("<a href=\"{}\">{}</a>", HtmlEscape(u["report"].get<std::string>()),
                          HtmlEscape(name))
            : HtmlEscape(name);
    const json& oof = u.value("out_of_family", json());
    const std::string oof_cell =
        oof.is_boolean() ? (oof.get<bool>() ? "<td class=\"out\">yes</td>" : "<td>no</td>")
                         : "<td class=\"nospec\">not assessed</td>";
    h += fmt::format("<tr id=\"unit-{0}\"><td class=\"l\">{1}</td><td class=\"{2}\">{2}</td>{3}",
                     HtmlEscape(name), link, HtmlEscape(verdict), oof_cell);
    for (const std::string& c : channels) {
      const json row =
          u.contains("channels") ? u["channels"].value(c, json::object()) : json::object();
      h += fmt::format("<td>{} / {}</td>", Fmt(row.value("residual_rms", json())),
                       Fmt(row.value("hysteresis_max", json())));
    }
    std::string reasons;
    for (const json& r : u.value("reasons", json::array()))
      reasons += "<li>" + HtmlEscape(r.get<std::string>()) + "</li>";
    h += "<td class=\"l\">" + (reasons.empty() ? std::string("-") : "<ul>" + reasons + "</ul>") +
         "</td></tr>\n";
  }
  return h + "</table>\n";
}

}  // namespace

std::string RenderFleetHtml(const json& fleet, const FleetFamily& fam) {
  PlotBatch batch;
  std::vector<std::vector<Figure>> figures;
  for (const FleetFamilyChannel& ch : fam.channels) {
    const std::string unit(chamber::ColumnUnit(ch.channel));
    std::vector<Figure> f = {CurvePlot(batch, ch, fam)};
    for (const models::FleetFeature& feature : ch.result.features) {
      if (feature.name == "level")
        f.push_back(Histogram(batch, ch, feature, "curve level against the fleet median", unit));
      else if (feature.name == "slope")
        f.push_back(Histogram(batch, ch, feature, "curve slope against the fleet median", unit));
      else if (feature.name == "rate")
        f.push_back(Histogram(batch, ch, feature,
                              ch.rate_probes ? "dT/dt rate probe" : "dT/dt coefficient",
                              unit + " per °C/s"));
      else if (feature.name == "residual")
        f.push_back(Histogram(batch, ch, feature, "fit residual RMS", unit));
    }
    figures.push_back(std::move(f));
  }
  const std::vector<std::string> svgs = batch.Run();
  std::string h = PageHead(fleet);
  h += ChannelYield(fleet);
  h += UnitsTable(fleet, fam);
  for (const std::string& note : fam.channel_notes)
    h += "<p>Not assessed: " + HtmlEscape(note) + "</p>\n";
  for (std::size_t i = 0; i < fam.channels.size(); ++i) {
    const std::string name(chamber::ColumnName(fam.channels[i].channel));
    h += fmt::format("<h2 id=\"{0}\">{0}</h2>\n", HtmlEscape(name));
    for (const Figure& f : figures[i])
      h += "<figure>\n" + svgs.at(f.index) + "\n<figcaption>" + HtmlEscape(f.caption) +
           "</figcaption>\n</figure>\n";
  }
  return h + "</body>\n</html>\n";
}

}  // namespace thermocal::cli
