// thermocal compensate model.json LOG --out corrected.csv: the canonical columns of LOG with each
// fitted channel replaced by raw - offset(T, dT/dt); temperatures outside the calibrated range are
// clamped (never extrapolated) and those rows marked in the extra column temp_clamped (1/0).
// Exit 0 ok, 2 on error (bad model file, unreadable log, missing temperature column).
#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/writer.h"
#include "commands.h"
#include "compensate.h"
#include "lag_io.h"
#include "log_options.h"
#include "model_io.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct CompensateArgs {
  std::string model, log, out;
  bool apply_drift = false;
  LogReadArgs read;
};

double Rms(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size()));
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
  progress.Step("reading {}", a.log);
  const chamber::ChamberLog log = LoadLog(a.log, a.read, global);
  CompensateOptions o;
  o.apply_drift = a.apply_drift;
  o.lag_temperature_c = ModelLagTemperature(model, a.model, log);
  if (o.lag_temperature_c) progress.Step("predicted the sensor temperature from the lag model");
  const CompensationResult r = Compensate(model, log, o);
  if (r.compensated.empty())
    throw chamber::InputError(a.log, "the log has none of the channels the model fits");
  chamber::CsvWriteOptions w;
  chamber::ExtraColumn mark{kClampedColumn,
                            std::vector<double>(r.clamped.begin(), r.clamped.end())};
  w.extra_columns.push_back(std::move(mark));
  w.value_digits = 10;
  progress.Step("writing {}", a.out);
  chamber::WriteCanonicalCsvFile(a.out, r.corrected, w);
  fmt::print(summary, "{}: {} rows, {} with the temperature clamped to the calibrated range\n",
             a.log, log.rows(), r.rows_clamped);
  for (chamber::Column c : r.compensated)
    fmt::print(summary, "  {}: sigma {:.6g} -> {:.6g}\n", chamber::ColumnName(c), Rms(log[c]),
               Rms(r.corrected[c]));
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
  return kExitOk;
}

}  // namespace

void RegisterCompensate(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<CompensateArgs>();
  CLI::App* sub = app.add_subcommand(
      "compensate", "Apply model.json to a log: each fitted channel becomes raw - offset");
  sub->add_option("MODEL", args->model, "Model file from thermocal fit")->required();
  sub->add_option("LOG", args->log, "Chamber log to compensate")->required();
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
