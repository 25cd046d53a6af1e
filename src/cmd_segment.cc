// thermocal segment LOG [--json] [--out FILE] [--read auto|streamed|whole]: split a chamber run
// into soaks, heating ramps and cooling ramps on one temperature column (docs/segmentation.md)
// and print a table of segments and a summary (temperature span, heating/cooling coverage, gaps,
// skipped lines, static positions and orientation changes). --json prints the
// "thermocal.segments" document instead of the table; --out writes it to a file atomically. A
// long log is streamed (segment_stream.h): its 1 s block means are segmented, not its rows.
#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/positions.h"
#include "chamber/segmentation.h"
#include "commands.h"
#include "enum_option.h"
#include "log_options.h"
#include "log_passes.h"
#include "positions_output.h"
#include "progress.h"
#include "segment_stream.h"
#include "thermal_models/hysteresis.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

struct SegmentArgs {
  std::string log;
  bool json = false;
  std::string out;
  std::string temperature;  // "" = default (sensor, else case, else chamber)
  chamber::SegmentationOptions options;
  bool no_refine = false;
  LogReadArgs read;
  LogRead read_mode = LogRead::kAuto;
  chamber::PositionOptions positions;
};

chamber::Column TemperatureFromString(const std::string& s) {
  if (s == "sensor" || s == "sensor_temp_c") return chamber::Column::kSensorTemp;
  if (s == "case" || s == "case_temp_c") return chamber::Column::kCaseTemp;
  if (s == "chamber" || s == "chamber_temp_c") return chamber::Column::kChamberTemp;
  throw std::invalid_argument("--temperature: expected sensor, case or chamber, got '" + s + "'");
}

double Percent(double part, double whole) { return whole > 0 ? 100.0 * part / whole : 0.0; }

/// For printing with `digits` decimals: values that round to zero print as 0, not -0.
double Tidy(double v, int digits) { return std::abs(v) < 0.5 * std::pow(10.0, -digits) ? 0.0 : v; }

void PrintTable(const SegmentedLog& r, const chamber::SegmentationOptions& o, FILE* out) {
  const chamber::Segmentation& seg = r.segmentation;
  const chamber::ReadReport& report = r.log.report;
  fmt::print(out, "{}: {} segments on {} (dT/dt window {:g} s, soak below {:g} degC/min)\n",
             report.path, seg.segments.size(), chamber::ColumnName(seg.temperature),
             o.derivative_window_s, o.soak_rate_c_per_min);
  fmt::print(out, "{:>4}  {:<8} {:>12} {:>12} {:>12} {:>9} {:>9} {:>14} {:>9}\n", "#", "kind",
             "start_s", "end_s", "duration_min", "start_c", "end_c", "rate_c_per_min", "samples");
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const chamber::Segment& s = seg.segments[i];
    fmt::print(out,
               "{:>4}  {:<8} {:>12.1f} {:>12.1f} {:>12.1f} {:>9.2f} {:>9.2f} {:>14.3f} {:>9}\n", i,
               models::BranchName(s.kind), s.start_s, s.end_s, s.duration_s() / 60.0, s.start_c,
               s.end_c, Tidy(s.mean_rate_c_per_min, 3), s.samples());
  }
  const double span = seg.temp_max_c - seg.temp_min_c;
  fmt::print(out, "summary:\n");
  fmt::print(out, "  time:           {:.1f} .. {:.1f} s ({:.2f} h), {} rows\n", seg.time_start_s,
             seg.time_end_s, (seg.time_end_s - seg.time_start_s) / 3600.0, r.rows);
  fmt::print(out, "  temperature:    {:.2f} .. {:.2f} degC (span {:.2f} degC)\n", seg.temp_min_c,
             seg.temp_max_c, span);
  using models::Branch;
  fmt::print(
      out, "  heating:        {} ramps, {:.1f} min, covering {:.2f} degC ({:.0f} % of the span)\n",
      seg.Count(Branch::kHeating), seg.TotalDuration(Branch::kHeating) / 60.0,
      seg.heating_coverage_c, Percent(seg.heating_coverage_c, span));
  fmt::print(
      out, "  cooling:        {} ramps, {:.1f} min, covering {:.2f} degC ({:.0f} % of the span)\n",
      seg.Count(Branch::kCooling), seg.TotalDuration(Branch::kCooling) / 60.0,
      seg.cooling_coverage_c, Percent(seg.cooling_coverage_c, span));
  fmt::print(out, "  soaks:          {}, {:.1f} min\n", seg.Count(Branch::kSoak),
             seg.TotalDuration(Branch::kSoak) / 60.0);
  fmt::print(out, "  gaps:           {}\n", seg.gaps);
  for (const chamber::TimeGap& g : report.gaps)
    fmt::print(out, "    line {}: {:.1f} s -> {:.1f} s ({:.1f} s)\n", g.line, g.start_s, g.end_s,
               g.end_s - g.start_s);
  fmt::print(out, "  skipped lines:  {}\n", seg.lines_skipped);
  PrintPositions(r.positions, 2, out);
  if (r.from_block_means)
    fmt::print(out,
               "  (segments and positions from 1 s block means, the log streamed: their rows and "
               "times those of their blocks' first and last rows)\n");
}

// The log segmented: streamed when --read and the file (or the copy of a stream: LogInput) allow
// it (StreamsFile), else (or when its gaps cannot be listed from a streamed read) read whole.
SegmentedLog Segment(const SegmentArgs& args, const chamber::ReadOptions& read,
                     const GlobalOptions& global, const Progress& progress) {
  const LogInput in(args.log, args.read_mode, read, [&](const std::string& s) {
    if (!global.quiet) fmt::print(stderr, "[thermocal] {}\n", s);
  });
  if (StreamsFile(args.read_mode, in.path())) {
    try {
      progress.Step("reading {} (streamed: segmented on its 1 s block means)", args.log);
      SegmentedLog r = SegmentFileStreamed(in.path(), in.read(), args.options, args.positions);
      PrintReadNotes(r.log, global);
      return r;
    } catch (const chamber::UnlistedGapsError& e) {
      if (!global.quiet) fmt::print(stderr, "[thermocal] {}; reading the log whole\n", e.what());
    }
  }
  progress.Step("reading {}", args.log);
  chamber::ChamberLog log = LoadLog(in.path(), in.read(), global);
  progress.Step("segmenting {} rows", log.rows());
  return SegmentLogWhole(std::move(log), args.options, args.positions);
}

int RunSegment(SegmentArgs& args, const GlobalOptions& global) {
  std::vector<chamber::RolePath> inputs = {{"log", args.log}};
  AppendReadInputs(args.read, &inputs);
  chamber::RefuseOutputsOverInputs(inputs, {{"--out", args.out}});
  // With the document on standard output (--out -), the table or --json copy goes to stderr.
  FILE* summary = !args.out.empty() && chamber::IsStandardOutput(args.out) ? stderr : stdout;
  chamber::SegmentationOptions& o = args.options;
  if (!args.temperature.empty()) o.temperature = TemperatureFromString(args.temperature);
  o.refine_boundaries = !args.no_refine;
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("segment options: " + why);
  const chamber::ReadOptions read = MakeReadOptions(args.read);  // option errors before reading

  const Progress progress(global);
  const SegmentedLog r = Segment(args, read, global, progress);

  chamber::PositionOptions po = args.positions;
  po.temperature = r.segmentation.temperature;
  nlohmann::json doc = chamber::SegmentationToJson(r.segmentation, r.log, o);
  doc["input"]["rows"] = r.rows;  // a streamed read's log holds no rows
  if (r.from_block_means) doc["segments_from"] = "block_means_1s";
  doc["positions"] = chamber::PositionsToJson(r.positions, po);
  if (r.from_block_means && !r.positions.positions.empty())
    doc["positions"]["positions_from"] = "block_means_1s";
  doc["thermocal_version"] = THERMOCAL_VERSION;
  if (!args.out.empty()) {
    chamber::WriteOutputFile(args.out, chamber::DumpJson(doc, 2) + "\n");
    progress.Step("wrote {}", args.out);
  }
  if (args.json)
    fmt::print(summary, "{}\n", chamber::DumpJson(doc, 2));
  else
    PrintTable(r, o, summary);
  return kExitOk;
}

}  // namespace

void RegisterSegment(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<SegmentArgs>();
  CLI::App* sub = app.add_subcommand(
      "segment",
      "Split a chamber run into soaks, heating ramps and cooling ramps (table of segments and "
      "a summary: temperature span, heating/cooling coverage, gaps, skipped lines)");
  LogArgument(sub->add_option("LOG", args->log, "Chamber log file (- for standard input)"))
      ->required();
  sub->add_flag("--json", args->json,
                "Print the JSON document (format thermocal.segments) instead of the table");
  sub->add_option("--out", args->out,
                  "Also write the JSON document to this file (atomically; - for standard output, "
                  "the table then on stderr)");
  const std::string group = "Segmentation";
  sub->add_option("--temperature", args->temperature,
                  "Temperature to segment on: sensor, case or chamber (default: sensor, else "
                  "case, else chamber)")
      ->group(group)
      ->check(CLI::IsMember(
          {"sensor", "case", "chamber", "sensor_temp_c", "case_temp_c", "chamber_temp_c"}));
  chamber::SegmentationOptions& o = args->options;
  sub->add_option("--window-s", o.derivative_window_s, "Smoothing window of dT/dt, s")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::PositiveNumber);
  sub->add_option("--poly-order", o.derivative_poly_order,
                  "Local polynomial order of the dT/dt filter (1 or 2)")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::IsMember({1, 2}));
  sub->add_option("--soak-rate-c-per-min", o.soak_rate_c_per_min,
                  "|dT/dt| below this is a soak, degC/min")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::PositiveNumber);
  sub->add_option("--min-soak-s", o.min_soak_s,
                  "Shortest soak inside the run, s (shorter flat parts join the ramps)")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--min-segment-s", o.min_segment_s,
                  "Shorter pieces are merged into a neighbour, s")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--min-ramp-c", o.min_ramp_c,
                  "Smallest temperature change of a ramp, degC (smaller excursions are soak)")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--refine-half-width-s", o.refine_half_width_s,
                  "Reach of the broken-line boundary fit either side of a boundary, s")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::PositiveNumber);
  sub->add_flag("--no-refine", args->no_refine,
                "Keep the threshold crossings of dT/dt as boundaries (no broken-line fit)")
      ->group(group);
  AddEnumOption(
      sub, "--read", &args->read_mode,
      "How the log is read: streamed (one parse of a regular file, nothing kept but its 1 s block "
      "means, which are segmented: memory independent of its rows; identical at 1 Hz or slower, "
      "faster a boundary may move by up to 1 s), whole (every column in memory: ~1.1 bytes per "
      "byte of CSV; the rows segmented), auto (the default: streamed whatever the size). A pipe is "
      "copied to a temporary file first (unless whole); flight-controller logs are read whole",
      EnumNames<LogRead>{LogRead::kAuto, LogRead::kStreamed, LogRead::kWhole});
  AddReadOptions(sub, &args->read);
  AddPositionOptions(sub, &args->positions);
  table.emplace_back(sub, [args, &global] { return RunSegment(*args, global); });
}

}  // namespace thermocal::cli
