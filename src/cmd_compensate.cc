// thermocal compensate model.json LOG --out corrected.csv: the canonical columns of LOG with each
// fitted channel replaced by raw - offset(T, dT/dt); temperatures outside the calibrated range are
// clamped (never extrapolated) and those rows marked in the extra column temp_clamped (1/0).
// A regular file is read in two streamed passes and written as it is read (bounded memory:
// compensate_stream.h), and so is a pipe, copied to a temporary file first (log_passes.h
// LogInput); a model on the lag-predicted temperature adds one pass (the lag model's chain on the
// drive's block means); a lag model without decimation and outputs that are not regular files
// take the whole log. Exit 0 ok, 2 on error (bad model file, unreadable log,
// missing temperature column); nothing is written on error.
#include <fmt/core.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "commands.h"
#include "compensate.h"
#include "compensate_stream.h"
#include "lag_io.h"
#include "log_options.h"
#include "log_passes.h"
#include "model_io.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct CompensateArgs {
  std::string model, log, out;
  bool apply_drift = false;
  LogReadArgs read;
};

void PrintSummary(FILE* summary, const CompensateArgs& a, const ModelFile& model,
                  const CompensateSummary& r) {
  fmt::print(summary, "{}: {} rows, {} with the temperature clamped to the calibrated range\n",
             a.log, r.rows, r.rows_clamped);
  for (std::size_t k = 0; k < r.compensated.size(); ++k)
    fmt::print(summary, "  {}: sigma {:.6g} -> {:.6g}\n", chamber::ColumnName(r.compensated[k]),
               r.raw[k].Sigma(), r.corrected[k].Sigma());
  for (chamber::Column c : r.not_in_log)
    fmt::print(summary, "  {}: fitted in the model but not in the log\n", chamber::ColumnName(c));
  for (chamber::Column c : r.not_fitted)
    fmt::print(summary, "  {}: not in the model, copied unchanged\n", chamber::ColumnName(c));
  if (model.gyro_g)
    fmt::print(summary,
               "  gyros: also - G n (the gyro g-sensitivity, n the calibrated accelerometer "
               "direction of each row); {} rows without an up direction (|a| below 0.1 g or not "
               "finite) got the offset only\n",
               r.rows_without_up);
  fmt::print(summary, "corrected log written to {}\n", a.out);
}

/// Whether the log can be compensated as it is read (compensate_stream.h): the model has no stage
/// on the lag-predicted temperature of a lag model without decimation and the output is a file renamed into place (a pipe or
/// standard output would receive rows before the read is known to succeed). It then is when the
/// log is a regular file, or a stream copied into one (LogInput).
bool CanStream(const CompensateArgs& a, const ModelFile& model) {
  std::error_code ec;
  const bool out_file =
      !chamber::IsStandardOutput(a.out) &&
      (std::filesystem::is_regular_file(a.out, ec) || !std::filesystem::exists(a.out, ec));
  return CanStreamCompensation(model) && out_file;
}

CompensateSummary CompensateWhole(const CompensateArgs& a, const LogInput& in,
                                  const ModelFile& model, const GlobalOptions& global,
                                  const Progress& progress) {
  progress.Step("reading {}", a.log);
  const chamber::ChamberLog log = LoadLog(in.path(), in.read(), global);
  CompensateOptions o;
  o.apply_drift = a.apply_drift;
  o.lag_temperature_c = ModelLagTemperature(model, a.model, log);
  if (o.lag_temperature_c) progress.Step("predicted the sensor temperature from the lag model");
  progress.Step("compensating and writing {}", a.out);
  return CompensateWholeLog(model, log, o, a.out);
}

int RunCompensate(const CompensateArgs& a, const GlobalOptions& global) {
  std::vector<chamber::RolePath> inputs = {{"model", a.model}, {"log", a.log}};
  AppendReadInputs(a.read, &inputs);
  chamber::RefuseOutputsOverInputs(inputs, {{"--out", a.out}});
  // With the corrected log on standard output, the summary goes to stderr.
  FILE* summary = chamber::IsStandardOutput(a.out) ? stderr : stdout;
  const Progress progress(global);
  progress.Step("reading model {}", a.model);
  const ModelFile model = ReadModelFile(a.model);
  std::optional<CompensateSummary> r;
  const bool stream = CanStream(a, model);
  const LogInput in(a.log, stream ? LogRead::kStreamed : LogRead::kWhole, MakeReadOptions(a.read),
                    [&](const std::string& s) { progress.Step("{}", s); });
  std::error_code ec;
  if (stream && std::filesystem::is_regular_file(in.path(), ec)) {
    try {
      progress.Step("compensating {} into {} as it is read ({} passes{})", a.log, a.out,
                    ModelUsesLag(model) ? "three" : "two",
                    ModelUsesLag(model) ? ": the lag model run on the drive's block means first"
                                        : "");
      CompensateOptions o;
      o.apply_drift = a.apply_drift;
      chamber::ChamberLog read;
      r = CompensateFileStreamed(model, in.path(), in.read(), o, a.out, &read);
      PrintReadNotes(read, global);
    } catch (const chamber::UnlistedGapsError& e) {
      progress.Step("{}; reading the log whole", e.what());
    }
  }
  if (!r) r = CompensateWhole(a, in, model, global, progress);
  PrintSummary(summary, a, model, *r);
  return kExitOk;
}

}  // namespace

void RegisterCompensate(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<CompensateArgs>();
  CLI::App* sub = app.add_subcommand(
      "compensate",
      "Apply model.json to a log: each fitted channel becomes raw - offset. A regular file is "
      "read twice and written as it is read (memory bounded by the smoothing window, not the "
      "log; a pipe is copied to a temporary file first; a model on the lag-predicted temperature "
      "adds one pass, for the lag model's block means); a lag model without decimation or an "
      "output that is not a regular file (-, a FIFO, a device) take the log whole");
  sub->add_option("MODEL", args->model, "Model file from thermocal fit")->required();
  LogArgument(sub->add_option("LOG", args->log, "Chamber log to compensate (- for standard input)"))
      ->required();
  sub->add_option("--out,-o", args->out,
                  "Output CSV (canonical columns + temp_clamped); - for standard output")
      ->required();
  sub->add_flag(
      "--apply-drift", args->apply_drift,
      "Also subtract the fitted time drift (belongs to the calibration run; off by default)");
  AddReadOptions(sub, &args->read);
  table.emplace_back(sub, [args, &global] { return RunCompensate(*args, global); });
}

}  // namespace thermocal::cli
