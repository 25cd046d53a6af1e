// thermocal lag LOG... --drive case|chamber --nodes 1|2 --out lag.json: fits the thermal lag from
// the drive temperature (case, or chamber air) to the measured sensor temperature
// (thermal_models/lag_fit.h) and writes lag.json (docs/lag-format.md). Readable summary on stdout,
// progress on stderr. Exit 0 ok, 2 on error (unreadable log, missing column, refusal because tau is
// not observable, non-convergence, failed integration); nothing is written on error.
#include <fmt/core.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "command_line.h"
#include "commands.h"
#include "enum_option.h"
#include "lag_io.h"
#include "lag_log_rows.h"
#include "log_options.h"
#include "log_passes.h"
#include "progress.h"
#include "thermal_models/lag_fit.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::cli {
namespace {

struct LagArgs {
  std::vector<std::string> logs;
  std::string out;
  std::string drive = "auto";
  int nodes = 1;
  double decimate_s = 10.0;
  models::LagInitialState initial_state = models::LagInitialState::kSteadyState;
  models::GapPolicy gap_policy = models::GapPolicy::kInterpolate;
  bool no_self_heating = false;
  std::vector<double> initial_tau_s;
  double min_drive_span_c = 2.0;
  double max_relative_std_error = 0.25;
  int max_iterations = 100;
  LogReadArgs read;
};

std::string CommandLine(const LagArgs& a) {
  std::string s = "thermocal lag";
  for (const auto& l : a.logs) s += " " + l;
  return InvocationCommandLine(s + " --out " + a.out);
}

models::LagFitOptions FitOptions(const LagArgs& args) {
  models::LagFitOptions options;
  options.num_nodes = args.nodes;
  options.decimate_s = args.decimate_s;
  options.initial_state = args.initial_state;
  options.gap_policy = args.gap_policy;
  options.fit_self_heating = !args.no_self_heating;
  options.initial_tau_s = args.initial_tau_s;
  options.min_drive_span_c = args.min_drive_span_c;
  options.max_relative_std_error = args.max_relative_std_error;
  options.max_iterations = args.max_iterations;
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("lag: " + why);
  return options;
}

/// The logs of the fit: whole (series), or streamed (rows: regular files, lag_log_rows.h: read
/// once for the report, then once for the block means and once for the prediction at every row;
/// nothing grows with the rows; a pipe copied to a temporary file first: LogInput). A fit without
/// decimation (it integrates every row) reads the logs whole.
struct LagInputs {
  bool stream = false;
  std::vector<chamber::ChamberLog> logs;  ///< whole, or (streamed) without rows
  std::vector<std::unique_ptr<LogLagRows>> streamed;
  std::vector<models::LagSeries> series;
  std::vector<const models::LagRows*> rows;
  chamber::Column drive = chamber::Column::kCaseTemp;
};

/// The logs read whole or streamed, the drive chosen, the series or rows made.
LagInputs ReadLogs(const LagArgs& args, const std::vector<LogInput>& inputs,
                   const GlobalOptions& global, const Progress& progress, bool stream) {
  LagInputs in;
  in.stream = stream;
  for (const LogInput& log : inputs) {
    progress.Step("reading {}", log.name());
    if (in.stream) {
      in.streamed.push_back(std::make_unique<LogLagRows>(log.path(), log.read()));
      in.logs.push_back(in.streamed.back()->log());
    } else {
      in.logs.push_back(LoadLog(log.path(), log.read(), global));
    }
  }
  if (in.stream)  // once every log is read (a log that cannot stream reads them all again)
    for (const chamber::ChamberLog& log : in.logs) PrintReadNotes(log, global);
  // Drive: as given, else case when every log has it, else chamber.
  if (args.drive == "auto") {
    for (std::size_t l = 0; l < in.logs.size(); ++l)
      if (!(in.stream ? in.streamed[l]->Has(chamber::Column::kCaseTemp)
                      : in.logs[l].Has(chamber::Column::kCaseTemp)))
        in.drive = chamber::Column::kChamberTemp;
  } else {
    const auto d = LagDriveFromString(args.drive);
    if (!d)
      throw std::invalid_argument("--drive " + args.drive + ": expected case, chamber or auto");
    in.drive = *d;
  }
  std::string why;
  for (std::size_t l = 0; l < in.logs.size(); ++l) {
    if (in.stream) {
      in.streamed[l]->SetDrive(in.drive);
      in.rows.push_back(in.streamed[l].get());
      continue;
    }
    in.series.push_back(LagSeriesFromLog(in.logs[l], in.drive, true));
    if (!in.series[l].IsValid(&why, true)) throw chamber::InputError(in.logs[l].report.path, why);
  }
  return in;
}

/// Streamed when the fit decimates and every log is a regular file (a stream is copied into one
/// first: LogInput); a log whose gaps a streamed read cannot list (chamber::UnlistedGapsError:
/// its first rows are sampled much slower than its median) makes every log be read whole (a
/// stream from its copy).
LagInputs ReadLagInputs(const LagArgs& args, const GlobalOptions& global,
                        const Progress& progress) {
  bool stream = args.decimate_s > 0.0;
  std::vector<LogInput> inputs;
  const chamber::ReadOptions read = MakeReadOptions(args.read);
  for (const std::string& path : args.logs) {
    inputs.emplace_back(path, stream ? LogRead::kStreamed : LogRead::kWhole, read,
                        [&](const std::string& s) { progress.Step("{}", s); });
    std::error_code ec;
    stream = stream && std::filesystem::is_regular_file(inputs.back().path(), ec);
  }
  if (stream) {
    try {
      return ReadLogs(args, inputs, global, progress, true);
    } catch (const chamber::UnlistedGapsError& e) {
      progress.Step("{}; reading the logs whole", e.what());
    }
  }
  return ReadLogs(args, inputs, global, progress, false);
}

int RunLag(const LagArgs& args, const GlobalOptions& global, const std::string& command_line) {
  std::vector<chamber::RolePath> inputs;
  for (const std::string& l : args.logs) inputs.push_back({"log", l});
  AppendReadInputs(args.read, &inputs);
  chamber::RefuseOutputsOverInputs(inputs, {{"--out", args.out}});
  FILE* summary = chamber::IsStandardOutput(args.out) ? stderr : stdout;  // lag.json on stdout
  const Progress progress(global);
  const models::LagFitOptions options = FitOptions(args);
  const LagInputs in = ReadLagInputs(args, global, progress);
  const chamber::Column drive = in.drive;
  progress.Step("fitting {} node{} from {} to {} on {} s blocks{}", options.num_nodes,
                options.num_nodes == 1 ? "" : "s", chamber::ColumnName(drive),
                chamber::ColumnName(chamber::Column::kSensorTemp), options.decimate_s,
                in.stream ? " (streamed: the logs are read twice more)" : "");
  const models::LagFitResult fit =
      in.stream ? models::FitLag(in.rows, options) : models::FitLag(in.series, options);
  if (global.verbose) progress.Step("{}", fit.summary.BriefReport());
  if (!fit.summary.IsUsable()) {
    const std::string files = [&] {
      std::string s;
      for (const auto& p : args.logs) s += (s.empty() ? "" : ", ") + p;
      return s;
    }();
    throw chamber::InputError(
        files, fmt::format("lag fit refused ({}): {}", models::ToString(fit.summary.status),
                           fit.summary.message));
  }
  const LagDocument doc = MakeLagDocument(fit, options, drive, in.logs, command_line);
  WriteLagFile(args.out, doc);
  fmt::print(summary, "{}", LagSummaryText(doc));
  progress.Step("wrote {}", args.out);
  return kExitOk;
}

}  // namespace

void RegisterLag(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<LagArgs>();
  CLI::App* sub = app.add_subcommand(
      "lag",
      "Fit the thermal lag from the case (or chamber) temperature to the sensor temperature: "
      "1 or 2 first-order nodes with self-heating, CVODES + Ceres; writes lag.json");
  LogArgument(sub->add_option("logs", args->logs,
                              "Chamber logs (one unit; fitted together; - for standard input)"))
      ->required();
  sub->add_option("--out", args->out,
                  "Output lag model (thermocal.lag JSON); - for standard output")
      ->required();
  sub->add_option("--drive", args->drive,
                  "Drive temperature: case, chamber, or auto (case when every log has it)")
      ->capture_default_str();
  sub->add_option("--nodes", args->nodes, "First-order nodes between drive and sensor: 1 or 2")
      ->check(CLI::Range(1, 2))
      ->capture_default_str();
  sub->add_option("--decimate-s", args->decimate_s,
                  "Block-average length the fit runs on [s] (0 = every row: the logs are then "
                  "read whole into memory; else the block means are built as the logs are read)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  AddEnumOption(sub, "--initial-state", &args->initial_state,
                "Initial node temperatures: steady-state (at the first drive value) or fitted",
                EnumNames<models::LagInitialState>{models::LagInitialState::kSteadyState,
                                                   models::LagInitialState::kFitted});
  AddEnumOption(
      sub, "--gap-policy", &args->gap_policy, "Drive across recorded gaps: interpolate or hold",
      EnumNames<models::GapPolicy>{models::GapPolicy::kInterpolate, models::GapPolicy::kHold});
  sub->add_flag("--no-self-heating", args->no_self_heating, "Hold the self-heating offset at 0");
  sub->add_option("--initial-tau-s", args->initial_tau_s,
                  "Starting time constants [s], one per node (default: grid search)");
  sub->add_option("--min-drive-span-c", args->min_drive_span_c,
                  "Refuse when the drive spans less [degC]")
      ->capture_default_str();
  sub->add_option("--max-relative-std-error", args->max_relative_std_error,
                  "Refuse a time constant with a larger relative standard error")
      ->capture_default_str();
  sub->add_option("--max-iterations", args->max_iterations, "Ceres iterations")
      ->capture_default_str();
  AddReadOptions(sub, &args->read);
  table.emplace_back(sub, [args, &global] { return RunLag(*args, global, CommandLine(*args)); });
}

}  // namespace thermocal::cli
