#pragma once
/// \file log_options.h
/// \brief The log-reading options shared by every subcommand that reads chamber logs.
///
/// Usage in a cmd_<name>.cc:
///   auto args = std::make_shared<LogReadArgs>();
///   AddReadOptions(sub, args.get());
///   ... in the runner:
///   chamber::ChamberLog log = LoadLog(path, *args, global);
///
/// Options added (kebab-case): --column-map FILE, --map CANONICAL=SOURCE[:UNIT[:SCALE:OFFSET]]
/// (repeatable), --delimiter auto|comma|semicolon|tab|whitespace, --skip-lines N, --no-header,
/// --rate-hz R, --time-unit s|ms|us|ns, --on-bad-line error|skip, --max-bad-fraction F,
/// --gap-factor K, --temp-min-c, --temp-max-c, --encoding auto|utf-8|latin-1|windows-1252,
/// --max-header-bytes N, --max-line-bytes N (sizes accept KiB/MiB/GiB suffixes), and for
/// flight-controller logs (PX4 ULog, ArduPilot DataFlash) --imu K and --device-id ID. Values given
/// on the command line override the column map file, which overrides the defaults.

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/output_guard.h"
#include "chamber/reader.h"
#include "commands.h"

namespace thermocal::cli {

/// The raw command-line values (CLI11 storage); turned into chamber::ReadOptions by
/// MakeReadOptions().
struct LogReadArgs {
  std::string column_map_path;         ///< --column-map
  std::vector<std::string> map_specs;  ///< --map (repeatable)
  std::string delimiter;               ///< --delimiter ("" = unset)
  std::size_t skip_lines = 0;          ///< --skip-lines (used when given)
  bool no_header = false;              ///< --no-header
  double rate_hz = 0.0;                ///< --rate-hz (used when given)
  std::string time_unit;               ///< --time-unit ("" = unset)
  double max_bad_fraction = 0.01;      ///< --max-bad-fraction
  double gap_factor = 5.0;             ///< --gap-factor
  double temp_min_c = -100.0;          ///< --temp-min-c
  double temp_max_c = 200.0;           ///< --temp-max-c
  int imu = -1;                        ///< --imu (flight-controller logs; -1 = unset)
  std::uint32_t device_id = 0;         ///< --device-id (used when given)
  /// --on-bad-line
  chamber::BadLinePolicy on_bad_line = chamber::BadLinePolicy::kError;
  std::string encoding;                ///< --encoding ("" = unset)
  std::size_t max_header_bytes = chamber::kDefaultMaxHeaderBytes;  ///< --max-header-bytes
  std::size_t max_line_bytes = chamber::kDefaultMaxLineBytes;      ///< --max-line-bytes
  // Set by AddReadOptions, to tell "given" from "default":
  CLI::Option* skip_lines_opt = nullptr;
  CLI::Option* rate_hz_opt = nullptr;
  CLI::Option* device_id_opt = nullptr;
};

/// The standard input as a log argument: `-` is read as /dev/stdin (the name in the messages and
/// the reports), e.g. `zcat run.csv.gz | thermocal fit - --out model.json`. Applied to the log
/// arguments of every command; returns `opt`.
CLI::Option* LogArgument(CLI::Option* opt);

/// Adds the log-reading options to `sub`; `args` must outlive the parse (keep it in a shared_ptr
/// captured by the runner).
void AddReadOptions(CLI::App* sub, LogReadArgs* args);

/// Builds reader options: loads the --column-map file, applies --map overrides and the explicit
/// layout options. Throws chamber::InputError (bad map file / spec) or std::invalid_argument
/// (option out of range, message names the option).
chamber::ReadOptions MakeReadOptions(const LogReadArgs& args);

/// Appends the files the log-reading options read (the --column-map file) to `inputs`, for
/// chamber::RefuseOutputsOverInputs.
void AppendReadInputs(const LogReadArgs& args, std::vector<chamber::RolePath>* inputs);

/// Reads one log and prints to stderr a one-line summary when lines were skipped, gaps found or
/// warnings given, and each warning (with --verbose also the unknown columns and the first
/// skipped lines). Throws InputError.
chamber::ChamberLog LoadLog(const std::string& path, const chamber::ReadOptions& options,
                            const GlobalOptions& global);
/// Same, from the command-line values.
chamber::ChamberLog LoadLog(const std::string& path, const LogReadArgs& args,
                            const GlobalOptions& global);

/// LoadLog's messages about a log read (the report and the metadata; the rows are not used), for
/// a log read with chamber::StreamLog.
void PrintReadNotes(const chamber::ChamberLog& log, const GlobalOptions& global);

}  // namespace thermocal::cli
