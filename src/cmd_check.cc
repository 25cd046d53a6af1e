// thermocal check LOG... [--json]: read and validate chamber logs and describe them (rows,
// columns, time span, sample rate, temperature ranges, skipped lines, gaps, unknown columns,
// metadata, static positions and orientation changes). Exit 0 when every log is readable, 2
// otherwise (one file:line:column message per unreadable log on stderr). Writes no file.
// --read: a long regular file in streamed passes (check_summary.h), as `fit --read`.
#include <fmt/core.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "chamber/output_guard.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "check_summary.h"
#include "commands.h"
#include "enum_option.h"
#include "log_options.h"
#include "log_passes.h"
#include "positions_output.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

struct CheckArgs {
  std::vector<std::string> logs;
  bool json = false;
  LogReadArgs read;
  LogRead read_mode = LogRead::kAuto;
  chamber::PositionOptions positions;
};

// Whether the positions found were found on 1 s block means rather than on the rows: a streamed
// read of a log sampled faster than 1 Hz (check_summary.h).
bool FromBlockMeans(const CheckSummary& log) {
  return log.streamed && !log.positions.positions.empty() && log.report.median_dt_s > 0.0 &&
         log.report.median_dt_s < 1.0;
}

nlohmann::json LogJson(const CheckSummary& log, const chamber::PositionOptions& po) {
  const chamber::ReadReport& r = log.report;
  nlohmann::json j;
  j["path"] = chamber::ValidUtf8(r.path);
  j["ok"] = true;
  j["rows"] = log.rows;
  nlohmann::json cols = nlohmann::json::object();
  for (int i = 0; i < chamber::kNumColumns; ++i) {
    const auto c = static_cast<chamber::Column>(i);
    if (!log.Has(c)) continue;
    const ColumnStats& s = log.Stats(c);
    cols[std::string(chamber::ColumnName(c))] = {{"unit", std::string(chamber::ColumnUnit(c))},
                                                 {"min", s.min},
                                                 {"max", s.max},
                                                 {"mean", s.mean}};
  }
  j["columns"] = cols;
  j["time_start_s"] = log.time_start_s;
  j["time_end_s"] = log.time_end_s;
  j["duration_s"] = log.time_end_s - log.time_start_s;
  j["sample_rate_hz"] = r.median_dt_s > 0.0 ? 1.0 / r.median_dt_s : 0.0;
  j["metadata"] = log.metadata;
  j["sensor"] = ToJson(log.sensor);
  j["double_compensation_warning"] = DoubleCompensationWarning(log.sensor, r.path);
  j["read_report"] = chamber::ToJson(r);
  j["positions"] = chamber::PositionsToJson(log.positions, po);
  if (FromBlockMeans(log)) j["positions_from"] = "block_means_1s";
  return j;
}

void PrintText(const CheckSummary& log) {
  const chamber::ReadReport& r = log.report;
  const double t0 = log.time_start_s, t1 = log.time_end_s;
  fmt::print("{}: readable\n", r.path);
  fmt::print(
      "  rows:            {} ({} lines: {} data, {} skipped, {} comment, {} blank, {} dropped "
      "at the top)\n",
      log.rows, r.lines_total, r.data_lines, r.lines_skipped, r.comment_lines, r.blank_lines,
      r.leading_lines_dropped);
  std::string cols;
  for (int i = 0; i < chamber::kNumColumns; ++i) {
    const auto c = static_cast<chamber::Column>(i);
    if (!log.Has(c)) continue;
    if (!cols.empty()) cols += ", ";
    cols += chamber::ColumnName(c);
    if (c == chamber::Column::kTime && r.time_synthesised) cols += " (from the sample rate)";
  }
  fmt::print("  columns:         {} (delimiter {}, encoding {})\n", cols, r.delimiter, r.encoding);
  fmt::print("  time:            {:.6g} .. {:.6g} s, span {:.6g} s\n", t0, t1, t1 - t0);
  if (r.median_dt_s > 0.0)
    fmt::print("  sample rate:     {:.6g} Hz (median dt {:.6g} s)\n", 1.0 / r.median_dt_s,
               r.median_dt_s);
  for (chamber::Column c : chamber::kTemperatureColumns) {
    if (!log.Has(c)) continue;
    const ColumnStats& s = log.Stats(c);
    fmt::print("  {:<16} {:.4f} .. {:.4f} degC (mean {:.4f})\n",
               std::string(chamber::ColumnName(c)) + ":", s.min, s.max, s.mean);
  }
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const auto c = chamber::SensorChannel(i);
    if (!log.Has(c)) continue;
    const ColumnStats& s = log.Stats(c);
    fmt::print("  {:<16} mean {:.6g} {} (min {:.6g}, max {:.6g})\n",
               std::string(chamber::ColumnName(c)) + ":", s.mean, chamber::ColumnUnit(c), s.min,
               s.max);
  }
  fmt::print("  skipped lines:   {}\n", r.lines_skipped);
  for (const auto& s : r.skipped) fmt::print("    {}:{}: {}\n", s.line, s.column, s.reason);
  if (r.skipped.size() < r.lines_skipped)
    fmt::print("    ... and {} more\n", r.lines_skipped - r.skipped.size());
  fmt::print("  gaps:            {}\n", r.gaps.size());
  for (const auto& g : r.gaps)
    fmt::print("    line {}: {:.6g} s -> {:.6g} s ({:.6g} s)\n", g.line, g.start_s, g.end_s,
               g.end_s - g.start_s);
  if (r.leap_seconds > 0) fmt::print("  leap seconds:    {}\n", r.leap_seconds);
  if (!r.unknown_columns.empty()) {
    std::string list;
    for (const auto& u : r.unknown_columns) list += (list.empty() ? "" : ", ") + u;
    if (r.unknown_columns.size() < r.unknown_column_count)
      list += fmt::format(" and {} more", r.unknown_column_count - r.unknown_columns.size());
    fmt::print("  unknown columns: {} (ignored)\n", list);
  }
  if (r.warning_count > 0) {
    fmt::print("  warnings:        {}\n", r.warning_count);
    for (const auto& w : r.warnings) fmt::print("    {}:{}: {}\n", w.line, w.column, w.message);
    if (r.warnings.size() < r.warning_count)
      fmt::print("    ... and {} more\n", r.warning_count - r.warnings.size());
  }
  if (!log.metadata.empty()) {
    fmt::print("  metadata:\n");
    std::size_t params = 0;  // a flight-controller log's parameters: counted (all in --json)
    for (const auto& [k, v] : log.metadata)
      if (k.starts_with("param."))
        ++params;
      else
        fmt::print("    {}: {}\n", k, v);
    if (params > 0)
      fmt::print("    {} parameters of the log (param.*; listed by --json)\n", params);
  }
  PrintPositions(log.positions, 2);
  if (FromBlockMeans(log))
    fmt::print(
        "  (positions from 1 s block means, the log streamed: their rows and times those of their "
        "blocks, their sigma and noise those of the means)\n");
  if (!r.sha256.empty()) fmt::print("  sha256:          {}\n", r.sha256);
}

// The summary of one log: streamed when --read and the file (or the copy of a stream: LogInput)
// allow it (StreamsFile), else (or when its gaps cannot be listed from a streamed read) read
// whole.
CheckSummary Summarise(const std::string& path, const CheckArgs& args,
                       const chamber::ReadOptions& options, const GlobalOptions& global) {
  const LogInput in(path, args.read_mode, options, [&](const std::string& s) {
    if (!global.quiet) fmt::print(stderr, "[thermocal] {}\n", s);
  });
  if (StreamsFile(args.read_mode, in.path())) {
    try {
      chamber::ChamberLog read_log;
      CheckSummary s = SummariseFileStreamed(in.path(), in.read(), args.positions, &read_log);
      PrintReadNotes(read_log, global);
      return s;
    } catch (const chamber::UnlistedGapsError& e) {
      if (!global.quiet) fmt::print(stderr, "[thermocal] {}; reading the log whole\n", e.what());
    }
  }
  return SummariseLog(LoadLog(in.path(), in.read(), global), args.positions);
}

int RunCheck(const CheckArgs& args, const GlobalOptions& global) {
  std::vector<chamber::RolePath> inputs;
  for (const std::string& l : args.logs) inputs.push_back({"log", l});
  AppendReadInputs(args.read, &inputs);
  chamber::RefuseOutputsOverInputs(inputs, {});  // standard output must not be a log
  const chamber::ReadOptions options = MakeReadOptions(args.read);
  nlohmann::json out;
  out["format"] = "thermocal.check";
  out["version"] = 1;
  out["thermocal_version"] = THERMOCAL_VERSION;
  out["logs"] = nlohmann::json::array();
  int rc = kExitOk;
  for (const auto& path : args.logs) {
    try {
      const CheckSummary log = Summarise(path, args, options, global);
      if (args.json)
        out["logs"].push_back(LogJson(log, args.positions));
      else
        PrintText(log);
    } catch (const chamber::InputError& e) {
      std::fflush(stdout);
      fmt::print(stderr, "thermocal: error: {}\n", e.what());
      rc = kExitError;
      if (args.json)
        out["logs"].push_back({{"path", chamber::ValidUtf8(path)},
                               {"ok", false},
                               {"error",
                                {{"file", chamber::ValidUtf8(e.file())},
                                 {"line", e.line()},
                                 {"column", e.column()},
                                 {"message", chamber::ValidUtf8(e.message())}}}});
    }
  }
  if (args.json) fmt::print("{}\n", chamber::DumpJson(out, 2));
  return rc;
}

}  // namespace

void RegisterCheck(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* sub = app.add_subcommand(
      "check",
      "Read and validate chamber logs; print rows, columns, time span, rate, "
      "temperature ranges, skipped lines, gaps (exit 2 on the first problem per log)");
  LogArgument(sub->add_option("LOG", args->logs, "Chamber log file(s) (- for standard input)"))
      ->required();
  sub->add_flag("--json", args->json, "Print a JSON report (format thermocal.check) to stdout");
  AddEnumOption(
      sub, "--read", &args->read_mode,
      "How a log is read: streamed (one parse of a regular file and a replay of its spill, "
      "memory independent of its rows; the statistics exact, the static positions from 1 s block "
      "means: "
      "identical at 1 Hz or slower, their sigma and noise those of the means), whole "
      "(every column in memory: ~1.1 bytes per byte of CSV), auto (the default: streamed "
      "whatever the size). A pipe is copied to a temporary file first (unless whole) and read as a "
      "file of its size; flight-controller logs are read whole",
      EnumNames<LogRead>{LogRead::kAuto, LogRead::kStreamed, LogRead::kWhole});
  AddReadOptions(sub, &args->read);
  AddPositionOptions(sub, &args->positions);
  table.emplace_back(sub, [args, &global] { return RunCheck(*args, global); });
}

}  // namespace thermocal::cli
