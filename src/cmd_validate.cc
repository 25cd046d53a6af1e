// thermocal validate model.json LOG... --report DIR [--spec spec.json] [--bin-c 2]: compensate
// each log with the model (the same path as `compensate`), split the residual into heating,
// cooling and soak samples by the ramp segmentation, bin it by temperature and measure hysteresis,
// systematic residual, sigma before/after, their noise floors, the raw signal's metrics and the
// improvement factors; with several logs the run-to-run repeatability. Verdicts against the spec;
// DIR/report.json and DIR/report.html (gnuplot SVG inline) written as a unit.
// Exit 0 pass or no spec, 1 a limit exceeded, 2 error (no report directory written).
#include <fmt/core.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "chamber/flight_log.h"
#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "chamber/output_guard.h"
#include "chamber/reader.h"
#include "commands.h"
#include "enum_option.h"
#include "fit_pipeline.h"
#include "log_options.h"
#include "log_passes.h"
#include "model_io.h"
#include "progress.h"
#include "report_dir.h"
#include "report_html.h"
#include "report_json.h"
#include "spec.h"
#include "validate_summary.h"
#include "validator.h"

namespace thermocal::cli {
namespace {

struct ValidateArgs {
  std::string model, report, spec;
  std::vector<std::string> logs;
  double bin_c = 2.0;
  std::size_t min_branch_samples = models::HysteresisOptions{}.min_branch_samples;
  double min_branch_duration_s = models::HysteresisOptions{}.min_branch_duration_s;
  double significance_level = models::HysteresisOptions{}.significance_level;
  bool apply_drift = false, no_html = false;
  chamber::SegmentationOptions segmentation;
  LogReadArgs read;
  LogRead read_mode = LogRead::kAuto;
};

std::string CommandLine(const ValidateArgs& a) {
  std::string s = "thermocal validate " + a.model;
  for (const auto& l : a.logs) s += " " + l;
  s += " --report " + a.report;
  if (!a.spec.empty()) s += " --spec " + a.spec;
  s += fmt::format(" --bin-c {:g} --min-branch-samples {} --min-branch-duration-s {:g}", a.bin_c,
                   a.min_branch_samples, a.min_branch_duration_s);
  if (a.apply_drift) s += " --apply-drift";
  if (a.no_html) s += " --no-html";
  return s;
}

ValidateOptions OptionsFrom(const ValidateArgs& a) {
  ValidateOptions opt;
  opt.hysteresis.bin_width_c = a.bin_c;
  opt.hysteresis.min_branch_samples = a.min_branch_samples;
  opt.hysteresis.min_branch_duration_s = a.min_branch_duration_s;
  opt.hysteresis.significance_level = a.significance_level;
  opt.segmentation = a.segmentation;
  opt.compensate.apply_drift = a.apply_drift;
  opt.plots = !a.no_html;  // the plots' series are report.html's only
  std::string why;
  if (!opt.IsValid(&why)) throw std::invalid_argument("validate: " + why);
  return opt;
}

/// Refuses a report directory over an input.
void RefuseReportOverInputs(const ValidateArgs& a) {
  std::vector<chamber::RolePath> inputs = {{"model", a.model}};
  for (const std::string& l : a.logs) inputs.push_back({"log", l});
  if (!a.spec.empty()) inputs.push_back({"spec", a.spec});
  AppendReadInputs(a.read, &inputs);
  chamber::RefuseOutputsOverInputs(inputs, {}, {{"--report", a.report}});
}

/// The spec (if any), its provenance in `in`; a note for limits on channels the model lacks.
std::optional<Spec> ReadSpec(const ValidateArgs& a, const ModelFile& model, ReportInputs* in) {
  if (a.spec.empty()) return std::nullopt;
  Spec spec = ReadSpecFile(a.spec);
  in->spec_path = a.spec;
  in->spec_sha256 = spec.sha256;
  for (const auto& [c, limits] : spec.channels)
    if (!model.Find(c))
      fmt::print(stderr,
                 "thermocal: note: spec limits for {} (not fitted in the model) are unused\n",
                 chamber::ColumnName(c));
  return spec;
}

// A log validated as it is read (validate_stream.h) when --read and the file allow it
// (StreamsFile); false when it is to be read whole (also when it turns out that it needs the whole
// log: WholeLogNeeded, or its gaps cannot be listed from a streamed read).
bool AddStreamed(const LogInput& in, LogRead mode, const GlobalOptions& global,
                 const Progress& progress, Validator* validator) {
  if (!StreamsFile(mode, in.path())) {
    if (mode == LogRead::kStreamed && chamber::DetectFlightLogFile(in.path()))
      progress.Step("not streamed: {} is a flight-controller log; reading it whole", in.name());
    return false;
  }
  try {
    progress.Step("validating {} as it is read (streamed passes)", in.name());
    chamber::ChamberLog read_log;
    validator->AddFile(in.path(), in.read(), &read_log);
    PrintReadNotes(read_log, global);
    return true;
  } catch (const chamber::UnlistedGapsError& e) {
    progress.Step("{}; reading the log whole", e.what());
  } catch (const WholeLogNeeded& e) {
    progress.Step("not streamed: {}; reading the log whole", e.what());
  }
  return false;
}

ValidationResult ValidateLogs(const ValidateArgs& a, const GlobalOptions& global,
                              const ModelFile& model, const ValidateOptions& opt, const Spec* spec,
                              const Progress& progress) {
  const chamber::ReadOptions read = MakeReadOptions(a.read);
  Validator validator(model, opt);
  for (const auto& path : a.logs) {
    const LogInput in(path, a.read_mode, read,
                      [&](const std::string& s) { progress.Step("{}", s); });
    if (AddStreamed(in, a.read_mode, global, progress, &validator)) continue;
    progress.Step("reading {}", path);
    const chamber::ChamberLog log = LoadLog(in.path(), in.read(), global);
    progress.Step("validating {} ({} rows)", path, log.rows());
    validator.AddLog(log);
  }
  return validator.Finish(spec);
}

void WriteReport(const ValidateArgs& a, const ValidationResult& result, const ReportInputs& in,
                 const Progress& progress) {
  const std::string json_text = chamber::DumpJson(ReportToJson(result, in), 2) + "\n";
  std::string html;
  if (!a.no_html) {
    progress.Step("plotting with gnuplot");
    html = RenderReportHtml(result, in);
  }
  WriteReportDirectory(a.report, json_text, html);
}

int RunValidate(const ValidateArgs& a, const GlobalOptions& global) {
  RefuseReportOverInputs(a);
  const Progress progress(global);
  const ValidateOptions opt = OptionsFrom(a);
  CheckReportDirectory(a.report);
  progress.Step("reading model {}", a.model);
  ReportInputs in;
  const ModelFile model = ReadModelFile(a.model, &in.model_sha256);
  in.model_path = a.model;
  const std::optional<Spec> spec = ReadSpec(a, model, &in);
  in.command_line = CommandLine(a);
  in.model = &model;
  in.options = opt;

  const ValidationResult result =
      ValidateLogs(a, global, model, opt, spec ? &*spec : nullptr, progress);
  WriteReport(a, result, in, progress);

  fmt::print("{}{}", MetricTableText(result), ChannelNotesText(result));
  for (const LogSummary& l : result.logs)
    if (l.rows_not_static > 0)
      fmt::print(
          "{}: {} of {} rows left out of the channels' analyses: not in a static position (turns "
          "between positions; the turned unit's channels were fitted on its static rows)\n",
          l.read_report.value("path", ""), l.rows_not_static, l.rows);
  if (result.triad) fmt::print("{}", TriadValidationText(*result.triad));
  if (result.gyro) fmt::print("{}", GyroValidationText(*result.gyro));
  for (const LimitCheck& c : result.triad_checks)
    fmt::print("  triad check {}: {:.4g} {}\n", c.metric, c.value,
               c.passed ? std::string("pass") : "FAIL (" + c.note + ")");
  if (!result.triad_checks.empty())
    fmt::print("triad verdict: {}\n", ToString(result.triad_verdict));
  fmt::print("overall verdict: {}\n", ToString(result.overall));
  fmt::print("report written to {}/report.json{}\n", a.report,
             a.no_html ? "" : fmt::format(" and {}/report.html", a.report));
  return result.overall == Verdict::kFail ? kExitValidationFailed : kExitOk;
}

}  // namespace

void RegisterValidate(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* sub = app.add_subcommand(
      "validate",
      "Hysteresis and residual validation of a model on chamber logs, verdicts against a spec, "
      "and the calibration report (exit 0 pass/no spec, 1 limit exceeded, 2 error)");
  sub->add_option("MODEL", args->model, "Model file from thermocal fit")->required();
  LogArgument(sub->add_option("LOG", args->logs,
                              "Chamber log(s) of the unit (several: repeatability; - for "
                              "standard input)"))
      ->required();
  sub->add_option("--report", args->report,
                  "Report directory (report.json, report.html); replaced as a whole")
      ->required();
  sub->add_option("--spec", args->spec, "Spec file with limits (format thermocal.spec)");
  sub->add_option("--bin-c", args->bin_c, "Temperature bin width, degC")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  sub->add_option("--min-branch-samples", args->min_branch_samples,
                  "Samples a branch needs in a bin to enter its hysteresis (thinner bins are "
                  "listed in report.json but not counted)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 40));
  sub->add_option("--min-branch-duration-s", args->min_branch_duration_s,
                  "Time a branch needs in a bin to enter its hysteresis, s")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--significance-level", args->significance_level,
                  "Family-wise level of the per-bin hysteresis significance test "
                  "(hysteresis_max_significant)")
      ->capture_default_str()
      ->check(CLI::Range(1e-12, 0.5));
  sub->add_flag("--apply-drift", args->apply_drift,
                "Also subtract the fitted time drift (as compensate --apply-drift)");
  sub->add_flag("--no-html", args->no_html, "Write report.json only (no gnuplot needed)");
  chamber::SegmentationOptions& o = args->segmentation;
  sub->add_option("--soak-rate-c-per-min", o.soak_rate_c_per_min,
                  "Segmentation: |dT/dt| below this is a soak, degC/min")
      ->capture_default_str();
  sub->add_option("--min-soak-s", o.min_soak_s, "Segmentation: shortest soak inside a run, s")
      ->capture_default_str();
  sub->add_option("--min-ramp-c", o.min_ramp_c,
                  "Segmentation: a ramp changes the temperature by at least this, degC")
      ->capture_default_str();
  AddEnumOption(sub, "--read", &args->read_mode,
                "How each log is read: streamed (one parse of a regular file and replays of its "
                "spill, memory independent of its rows but for its longest soak piece; segments "
                "from 1 s block means: identical at 1 Hz or slower, docs/report-format.md "
                "\"Validating a long log\"), whole (every column in memory: ~1.1 bytes per byte "
                "of CSV), auto (the default: streamed whatever the size). A pipe is copied to a "
                "temporary file first (unless whole) and read as a file of its size; a triad "
                "model's positions from every row, a \"lag\" temperature source's prediction as "
                "the rows pass. Read whole anyway: flight-controller logs, a lag model without "
                "decimation",
                EnumNames<LogRead>{LogRead::kAuto, LogRead::kStreamed, LogRead::kWhole});
  AddReadOptions(sub, &args->read);
  table.emplace_back(sub, [args, &global] { return RunValidate(*args, global); });
}

}  // namespace thermocal::cli
