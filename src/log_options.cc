#include "log_options.h"

#include "sensor_identity.h"

#include <fmt/core.h>

#include <cstdio>
#include <stdexcept>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "enum_option.h"

namespace thermocal::cli {

CLI::Option* LogArgument(CLI::Option* opt) {
  return opt->transform([](std::string s) { return s == "-" ? std::string("/dev/stdin") : s; }, "",
                        "standard input");
}

void AddReadOptions(CLI::App* sub, LogReadArgs* args) {
  const std::string group = "Log reading";
  sub->add_option("--column-map", args->column_map_path,
                  "JSON column map for non-canonical layouts (docs/log-format.md)")
      ->group(group);
  sub->add_option("--map", args->map_specs,
                  "Map one column: CANONICAL=SOURCE[:UNIT[:SCALE:OFFSET]], SOURCE a header name "
                  "or 0-based index (repeatable; overrides --column-map)")
      ->group(group)
      ->allow_extra_args(false);
  sub->add_option("--delimiter", args->delimiter, "Field delimiter (default: auto-detect)")
      ->group(group)
      ->check(CLI::IsMember({"auto", "comma", "semicolon", "tab", "whitespace"}));
  args->skip_lines_opt =
      sub->add_option("--skip-lines", args->skip_lines,
                      "Lines to drop at the top of the file (e.g. a terminal banner)")
          ->group(group);
  sub->add_flag("--no-header", args->no_header,
                "The file has no header line (columns by index through a column map)")
      ->group(group);
  args->rate_hz_opt =
      sub->add_option("--rate-hz", args->rate_hz, "Sample rate for logs without a time column, Hz")
          ->group(group)
          ->check(CLI::PositiveNumber);
  sub->add_option("--time-unit", args->time_unit,
                  "Unit of the time column (default: s): s, ms, us, ns, min, h, iso8601 (date-time "
                  "text, e.g. 2026-12-16T04:31:47.250Z, to Unix seconds) or time-of-day "
                  "(hh:mm:ss.f, midnights counted)")
      ->group(group)
      ->check(CLI::IsMember({"s", "ms", "us", "ns", "min", "h", "iso8601", "time-of-day"}));
  AddEnumOption(sub, "--on-bad-line", &args->on_bad_line,
                "Broken data lines: error, or skip and count them",
                EnumNames<chamber::BadLinePolicy>{chamber::BadLinePolicy::kError,
                                                  chamber::BadLinePolicy::kSkip})
      ->group(group);
  sub->add_option("--max-bad-fraction", args->max_bad_fraction,
                  "With --on-bad-line skip: largest tolerated fraction of bad data lines")
      ->capture_default_str()
      ->group(group)
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--gap-factor", args->gap_factor,
                  "A gap is recorded where dt > gap-factor x median dt")
      ->capture_default_str()
      ->group(group);
  sub->add_option("--temp-min-c", args->temp_min_c, "Lowest plausible temperature, degC")
      ->capture_default_str()
      ->group(group);
  sub->add_option("--temp-max-c", args->temp_max_c, "Highest plausible temperature, degC")
      ->capture_default_str()
      ->group(group);
  sub->add_option("--imu", args->imu,
                  "Flight-controller log (PX4 .ulg, ArduPilot .bin): the IMU instance to read")
      ->group(group)
      ->check(CLI::Range(0, 255));
  args->device_id_opt =
      sub->add_option("--device-id", args->device_id,
                      "Flight-controller log: the IMU whose gyro or accel has this device id")
          ->group(group);
  sub->add_option("--encoding", args->encoding,
                  "Text encoding of the header and metadata: auto (default: UTF-8 where valid, "
                  "else windows-1252), utf-8, latin-1 or windows-1252")
      ->group(group)
      ->check(CLI::IsMember({"auto", "utf-8", "latin-1", "windows-1252"}));
  sub->add_option("--max-header-bytes", args->max_header_bytes,
                  "Longest line up to and including the header (default 1 MiB; KiB/MiB/GiB "
                  "suffixes)")
      ->group(group)
      ->transform(CLI::AsSizeValue(false));
  sub->add_option("--max-line-bytes", args->max_line_bytes,
                  "Longest data line; a longer one is a bad line (default 64 KiB)")
      ->group(group)
      ->transform(CLI::AsSizeValue(false));
}

chamber::ReadOptions MakeReadOptions(const LogReadArgs& args) {
  chamber::ReadOptions o;
  if (!args.column_map_path.empty()) o.column_map = chamber::LoadColumnMap(args.column_map_path);
  if (!args.map_specs.empty()) {
    if (!o.column_map) o.column_map = chamber::ColumnMap{};
    for (const auto& spec : args.map_specs) chamber::ApplyColumnOverride(&*o.column_map, spec);
  }
  if (!args.delimiter.empty()) {
    const auto d = chamber::DelimiterFromString(args.delimiter);
    if (!d) throw std::invalid_argument("--delimiter: unknown value '" + args.delimiter + "'");
    o.delimiter = *d;
  }
  if (args.skip_lines_opt && args.skip_lines_opt->count() > 0) o.skip_lines = args.skip_lines;
  if (args.no_header) o.has_header = false;
  if (args.rate_hz_opt && args.rate_hz_opt->count() > 0) {
    o.rate_hz = args.rate_hz;
    if (o.column_map && o.column_map->Has(chamber::Column::kTime))
      throw std::invalid_argument("--rate-hz given but the column map names a time column");
  }
  if (!args.time_unit.empty()) {
    const auto u = chamber::UnitFromString(args.time_unit);
    if (!u || !chamber::UnitFits(chamber::Column::kTime, *u))
      throw std::invalid_argument("--time-unit: '" + args.time_unit +
                                  "' is not s, ms, us, ns, min, h, iso8601 or time-of-day");
    o.time_unit = *u;
  }
  o.on_bad_line = args.on_bad_line;
  o.max_bad_fraction = args.max_bad_fraction;
  o.gap_factor = args.gap_factor;
  o.temp_min_c = args.temp_min_c;
  o.temp_max_c = args.temp_max_c;
  if (args.imu >= 0) o.flight_log.imu = args.imu;
  if (args.device_id_opt && args.device_id_opt->count() > 0)
    o.flight_log.device_id = args.device_id;
  if (!args.encoding.empty()) {
    const auto e = chamber::TextEncodingFromString(args.encoding);
    if (!e) throw std::invalid_argument("--encoding: unknown value '" + args.encoding + "'");
    o.encoding = *e;
  }
  o.max_header_bytes = args.max_header_bytes;
  o.max_line_bytes = args.max_line_bytes;
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("log reading options: " + why);
  return o;
}

void AppendReadInputs(const LogReadArgs& args, std::vector<chamber::RolePath>* inputs) {
  if (!args.column_map_path.empty()) inputs->push_back({"column map", args.column_map_path});
}

chamber::ChamberLog LoadLog(const std::string& path, const chamber::ReadOptions& options,
                            const GlobalOptions& global) {
  chamber::ChamberLog log = chamber::ReadLog(path, options);
  PrintReadNotes(log, global);
  return log;
}

void PrintReadNotes(const chamber::ChamberLog& log, const GlobalOptions& global) {
  const chamber::ReadReport& r = log.report;
  if (r.lines_skipped > 0 || !r.gaps.empty() || r.warning_count > 0 || r.flight_log ||
      global.verbose)
    fmt::print(stderr, "[thermocal] {}\n", chamber::BriefReport(r));
  for (const auto& w : r.warnings)
    fmt::print(stderr, "[thermocal] {}:{}:{}: warning: {}\n", r.path, w.line, w.column, w.message);
  if (r.warnings.size() < r.warning_count)
    fmt::print(stderr, "[thermocal] {}: ... and {} more warnings\n", r.path,
               r.warning_count - r.warnings.size());
  // Data recorded with the firmware's own compensation on (sensor_identity.h): every command
  // that reads the log says so.
  if (const std::string w = DoubleCompensationWarning(SensorIdentityFromLog(log), r.path);
      !w.empty())
    fmt::print(stderr, "[thermocal] warning: {}\n", w);
  if (global.verbose) {
    if (!r.unknown_columns.empty()) {
      std::string list;
      for (const auto& c : r.unknown_columns) list += (list.empty() ? "" : ", ") + c;
      if (r.unknown_columns.size() < r.unknown_column_count)
        list += fmt::format(" and {} more", r.unknown_column_count - r.unknown_columns.size());
      fmt::print(stderr, "[thermocal] {}: ignored unknown columns: {}\n", r.path, list);
    }
    for (const auto& s : r.skipped)
      fmt::print(stderr, "[thermocal] {}:{}:{}: skipped: {}\n", r.path, s.line, s.column, s.reason);
    if (r.skipped.size() < r.lines_skipped)
      fmt::print(stderr, "[thermocal] {}: ... and {} more skipped lines\n", r.path,
                 r.lines_skipped - r.skipped.size());
    for (const auto& g : r.gaps)
      fmt::print(stderr, "[thermocal] {}:{}: gap in time: {} s -> {} s ({} s)\n", r.path, g.line,
                 g.start_s, g.end_s, g.end_s - g.start_s);
  }
}

chamber::ChamberLog LoadLog(const std::string& path, const LogReadArgs& args,
                            const GlobalOptions& global) {
  return LoadLog(path, MakeReadOptions(args), global);
}

}  // namespace thermocal::cli
