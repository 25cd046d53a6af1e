// thermocal fit LOG... --out model.json: fits the thermal offset model of every gyro and
// accelerometer channel (polynomial in temperature, dT/dt term, optional RBFs, optional drift),
// with automatic model selection unless the terms are fixed; when the unit was turned through
// static positions, the accelerometer triad instead of the accelerometer offsets (triad_io.h).
// Readable summary on stdout, progress on stderr. Exit 0 ok, 2 on error (unreadable log, refusal,
// non-convergence).
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/flight_log.h"
#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/positions.h"
#include "channel_select.h"
#include "command_line.h"
#include "commands.h"
#include "enum_option.h"
#include "fit_pipeline.h"
#include "fit_prior.h"
#include "fit_stream.h"
#include "lag_io.h"
#include "log_options.h"
#include "log_passes.h"
#include "model_io.h"
#include "positions_output.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct FitArgs {
  std::vector<std::string> logs;
  std::string out;
  std::optional<TemperatureSource> temperature;  // nullopt = default
  std::string lag;                               // lag.json for --temperature lag
  std::string order = "auto", dtdt_order = "auto", rbf = "auto", drift = "auto";
  std::string structure_lag_s = "auto";
  models::RobustLoss loss = models::RobustLoss::kNone;
  models::Weighting weighting = models::Weighting::kTemperature;
  std::vector<std::string> channels;
  int max_order = 6, max_rbf = 3;
  double reduce_window_s = 30.0, weight_bin_c = 1.0;
  std::string derivative_window_s = "auto";
  double motion_threshold_sigma = 8.0, motion_window_s = 300.0;
  bool no_motion_rejection = false;
  OrientationPolicy orientation = OrientationPolicy::kAuto;
  double gravity_m_s2 = models::kStandardGravityM_S2;
  GyroGMode gyro_g = GyroGMode::kAuto;
  std::optional<double> latitude_deg;
  std::vector<double> rate_table_dps;  // --rate-table-dps: the gyro scale from rate steps
  double rate_tolerance = 0.02;
  chamber::PositionOptions positions;
  int cv_folds = 8;
  std::string prior;  // prior.json for a MAP fit (fit_prior.h)
  LogReadArgs read;
  LogRead read_mode = LogRead::kAuto;
};

std::string CommandLine(const FitArgs& a) {
  std::string s = "thermocal fit";
  for (const auto& l : a.logs) s += " " + l;
  return InvocationCommandLine(s + " --out " + a.out);
}

// The whole of `v` as a number; else "OPTION V: expected EXPECTED".
double ParseNumber(const std::string& v, const char* option, const char* expected) {
  try {
    std::size_t pos = 0;
    const double x = std::stod(v, &pos);
    if (pos == v.size()) return x;
  } catch (const std::exception&) {
  }
  throw std::invalid_argument(fmt::format("{} {}: expected {}", option, v, expected));
}

// "auto" -> nullopt, "off" -> off_value, else an integer in [lo, hi].
std::optional<int> ParseCount(const std::string& v, const char* option, int off_value, int lo,
                              int hi) {
  if (v == "auto") return std::nullopt;
  if (v == "off") return off_value;
  int n = 0;
  try {
    std::size_t pos = 0;
    n = std::stoi(v, &pos);
    if (pos != v.size()) throw std::invalid_argument(v);
  } catch (const std::exception&) {
    throw std::invalid_argument(fmt::format("{} {}: expected auto, off or an integer", option, v));
  }
  if (n < lo || n > hi)
    throw std::invalid_argument(fmt::format("{} {}: must be in {}..{}", option, v, lo, hi));
  return n;
}

// The triad: the summary line, how the orders were chosen, the soaks, the parameters at the
// reference temperature with their sigma.
void PrintTriad(const TriadRecord& t, const std::optional<OrientationRecord>& o, FILE* out) {
  fmt::print(out, "\n{}\n", TriadSummaryLine(t));
  if (o) fmt::print(out, "  {}\n", o->note);
  fmt::print(
      out,
      "  corrected = K(T) (raw - b(T)), T = {} temperature clamped to {:.2f} .. {:.2f} degC, "
      "gravity {} m/s^2; the accelerometer channels have no offset model of their own\n",
      ToString(t.temperature_source), t.model.scale.t_min_c, t.model.scale.t_max_c, t.gravity_m_s2);
  for (const TriadSoakRecord& s : t.soaks)
    fmt::print(out, "  soak {:7.2f} degC: {:3} positions, {}{}\n", s.temp_c, s.positions,
               s.spans ? fmt::format("spans (condition {:.3g})", s.condition) : "does not span",
               s.note.empty() ? "" : ": " + s.note);
  fmt::print(out, "  at {:.2f} degC:", t.reference_temp_c);
  for (int p = 0; p < models::kNumTriadParameters; ++p) {
    const auto q = static_cast<models::TriadParameter>(p);
    fmt::print(out, "{}{} {:.7g} +- {:.2g}", p % 3 == 0 ? "\n    " : ", ", models::ToString(q),
               t.model.ParameterAt(q, t.reference_temp_c), t.ParameterSigma(q, t.reference_temp_c));
  }
  fmt::print(out,
             "\n  Ceres: {} after {} iterations, {:.2f} % positions beyond the {} loss scale\n",
             t.ceres_termination, t.ceres_iterations, 100.0 * t.outlier_fraction,
             models::ToString(t.loss));
  for (const std::string& n : t.notes) fmt::print(out, "  note: {}\n", n);
}

// The g-sensitivity: the summary line, G with sigma (deg/s per g), the latitude, the notes.
void PrintGyroG(const GyroGRecord& g, FILE* out) {
  fmt::print(out, "\n{}\n", GyroGSummaryLine(g));
  fmt::print(out,
             "  corrected gyro = raw - offset(T, dT/dt) - G n{}, n the calibrated accelerometer "
             "direction; the gyro offsets below are the zero-g offsets\n",
             g.model.quadratic ? " - quadratic terms" : "");
  const Eigen::Matrix3d m = g.model.G();
  constexpr double kDeg = 180.0 / M_PI;
  for (int i = 0; i < 3; ++i)
    fmt::print(out,
               "  G row {}: {:+.4f} +- {:.4f}, {:+.4f} +- {:.4f}, {:+.4f} +- {:.4f} deg/s per g\n",
               "xyz"[i], kDeg * m(i, 0), kDeg * g.g_sigma(i, 0), kDeg * m(i, 1),
               kDeg * g.g_sigma(i, 1), kDeg * m(i, 2), kDeg * g.g_sigma(i, 2));
  fmt::print(
      out, "  {}; Earth-rate floor {:.2g} rad/s per axis\n",
      g.latitude_deg
          ? fmt::format("latitude {} deg: the vertical Earth rate taken off", *g.latitude_deg)
          : std::string("no latitude: the vertical Earth rate is in G's diagonal"),
      g.earth_rate_floor_rad_s);
  for (const std::string& n : g.notes) fmt::print(out, "  note: {}\n", n);
}

void PrintSummary(const FitPipelineResult& r, FILE* out) {
  for (std::size_t i = 0; i < r.logs.size(); ++i) {
    const FitLogReport& l = r.logs[i];
    fmt::print(out, "{}: {} rows, {} segments, {} rows rejected as motion\n", l.path, l.rows,
               l.segments, l.rows_rejected_motion);
    if (i < r.positions.size()) fmt::print(out, "  positions: {}\n", r.positions[i].Summary());
  }
  if (const auto& o = r.model.orientation;
      o && o->policy == OrientationPolicy::kDominant && o->rows_left_out > 0)
    fmt::print(out, "\n*** ORIENTATION: {} ***\n\n", o->note);
  if (r.model.accel_triad) PrintTriad(*r.model.accel_triad, r.model.orientation, out);
  if (r.model.gyro_g) PrintGyroG(*r.model.gyro_g, out);
  if (!r.model.gyro_g_note.empty()) fmt::print(out, "\n*** {} ***\n", r.model.gyro_g_note);
  if (r.model.gyro_scale) fmt::print(out, "\n{}\n", GyroScaleSummaryLine(*r.model.gyro_scale));
  for (const std::string& w : r.window_notes) fmt::print(out, "{}\n", w);
  fmt::print(out, "model temperature and dT/dt smoothed over {:.0f} s\n",
             r.model.derivative_window_s);
  for (std::size_t i = 0; i < r.model.channels.size(); ++i) {
    const ChannelModel& c = r.model.channels[i];
    const models::OffsetFitSummary& s = r.summaries[i];
    const std::string unit(chamber::ColumnUnit(c.channel));
    fmt::print(out, "\n{} [{}] vs {} temperature, range {:.2f} .. {:.2f} degC\n",
               chamber::ColumnName(c.channel), unit, ToString(c.temperature_source),
               c.model.scale().t_min_c, c.model.scale().t_max_c);
    fmt::print(out, "  model: {} ({} parameters), condition number {:.3g}\n",
               c.model.terms().Label(), c.model.layout().size(), c.condition_number);
    if (!c.structure_lag_note.empty()) fmt::print(out, "  {}\n", c.structure_lag_note);
    fmt::print(
        out,
        "  sigma before {:.6g}, after {:.6g}, white noise {:.6g}, systematic residual RMS {:.6g}\n",
        c.sigma_before, c.sigma_after, c.noise_sigma, c.residual_rms);
    if (s.used_ceres)
      fmt::print(out, "  Ceres: {} after {} iterations{}\n", s.ceres_termination,
                 s.ceres_iterations,
                 c.loss != models::RobustLoss::kNone
                     ? fmt::format(", {:.2f} % observations beyond the {} loss scale",
                                   100.0 * s.outlier_fraction, models::ToString(c.loss))
                     : std::string());
    if (!c.candidates.empty()) {
      // The chosen one and the best few by score.
      std::vector<const SelectionRecord*> scored;
      for (const auto& k : c.candidates)
        if (std::isfinite(k.cv_rms)) scored.push_back(&k);
      std::sort(scored.begin(), scored.end(),
                [](const auto* a, const auto* b) { return a->cv_rms < b->cv_rms; });
      fmt::print(out, "  selection by cross-validation ({} candidates scored of {}):\n",
                 scored.size(), c.candidates.size());
      for (std::size_t k = 0; k < scored.size() && k < 6; ++k)
        fmt::print(out, "    {} {:<24} cv_rms {:.6g}\n", scored[k]->chosen ? "*" : " ",
                   scored[k]->terms.Label(), scored[k]->cv_rms);
      for (const auto& k : c.candidates)
        if (k.chosen &&
            std::find(scored.begin(), scored.begin() + std::min<std::size_t>(6, scored.size()),
                      &k) == scored.begin() + std::min<std::size_t>(6, scored.size()))
          fmt::print(out, "    * {:<24} cv_rms {:.6g}\n", k.terms.Label(), k.cv_rms);
    }
    for (const std::string& e : c.excluded) fmt::print(out, "  note: {}\n", e);
    for (const std::string& w : c.warnings) fmt::print(out, "  WARNING: {}\n", w);
    fmt::print(out, "  trust: {}\n", models::ToString(c.trust));
    for (const std::string& t : c.trust_reasons) fmt::print(out, "    {}\n", t);
  }
}

// Warnings on stderr as well, whatever --quiet says: explicit terms the data hardly support,
// channels whose offset does not follow the temperature, the orientation cut.
void PrintWarnings(const FitPipelineResult& r) {
  std::fflush(stdout);
  if (const auto& o = r.model.orientation;
      o && o->policy == OrientationPolicy::kDominant && o->rows_left_out > 0)
    fmt::print(stderr, "thermocal: warning: {}\n", o->note);
  for (const ChannelModel& c : r.model.channels) {
    const std::string name(chamber::ColumnName(c.channel));
    for (const std::string& w : c.warnings)
      fmt::print(stderr, "thermocal: warning: {}: {}\n", name, w);
    for (const std::string& t : c.trust_reasons)
      fmt::print(stderr, "thermocal: warning: {}: trust poor: {}\n", name, t);
  }
}

// Reads the logs with `read` and fits them: each streamed when it can be (else, or when it turns
// out they cannot, read whole: from the file, or from the copy of a stream).
FitPipelineResult ReadAndFit(const FitArgs& a, FitPipelineOptions o,
                             const chamber::ReadOptions& read, const Progress& progress,
                             const GlobalOptions& global) {
  const auto say = [&](const std::string& s) { progress.Step("{}", s); };
  if (o.temperature && *o.temperature == TemperatureSource::kLag) {
    progress.Step("reading lag model {}", a.lag);
    std::string lag_sha256;
    LagDocument lag = ReadLagFile(a.lag, &lag_sha256);
    o.lag = LagReference{a.lag, lag_sha256, std::move(lag)};
  }
  // Each log is streamed when it is a regular text file (a stream copied into one: LogInput) and
  // --read is streamed or auto, the others read whole (FitFiles).
  const LogRead mode = a.read_mode;
  std::vector<LogInput> inputs;
  std::vector<FitFileInput> files;
  for (const std::string& path : a.logs) {
    inputs.emplace_back(path, mode, read, say);
    files.push_back(
        {inputs.back().path(), inputs.back().read(), StreamsFile(mode, inputs.back().path())});
  }
  // The logs read whole: from the spills of their streamed parse when the fit found that it
  // needs every row (FitFiles), else read now.
  std::vector<chamber::ChamberLog> logs;
  if (std::any_of(files.begin(), files.end(), [](const auto& f) { return f.streamed; })) {
    try {
      for (std::size_t i = 0; i < files.size(); ++i) {
        if (files[i].streamed)
          progress.Step("fitting {} as it is read (streamed passes)", inputs[i].name());
        else
          progress.Step("reading {}", inputs[i].name());
      }
      std::vector<chamber::ChamberLog> read_logs;
      FitPipelineResult r = FitFiles(files, o, CommandLine(a), say, &read_logs, &logs);
      for (const chamber::ChamberLog& l : read_logs) PrintReadNotes(l, global);
      return r;
    } catch (const chamber::UnlistedGapsError& e) {
      progress.Step("{}; reading the logs whole", e.what());
    } catch (const WholeLogNeeded& e) {
      progress.Step("not streamed: {}; reading the logs whole", e.what());
    }
  }
  if (logs.size() == inputs.size()) {
    for (std::size_t i = 0; i < logs.size(); ++i) {
      if (files[i].streamed)
        progress.Step("reading {} whole from the spill of its parse (not parsed again)",
                      inputs[i].name());
      PrintReadNotes(logs[i], global);
    }
  } else {
    logs.reserve(inputs.size());
    for (const LogInput& in : inputs) {
      progress.Step("reading {}", in.name());
      logs.push_back(LoadLog(in.path(), in.read(), global));
    }
  }
  if (o.temperature && *o.temperature == TemperatureSource::kLag) {
    const LagDocument& lag = o.lag->model;
    for (std::size_t i = 0; i < logs.size(); ++i) {
      progress.Step("predicting the sensor temperature of {} from its {} temperature", a.logs[i],
                    LagDriveName(lag.drive));
      o.lag_temperature_c.push_back(PredictSensorTemperature(lag, logs[i]));
    }
  }
  std::vector<const chamber::ChamberLog*> ptrs;
  for (const auto& l : logs) ptrs.push_back(&l);
  CheckLogsAgainstPrior(ptrs, o);
  return FitLogs(ptrs, o, CommandLine(a), say);
}

// Writes the model to `out` and prints the summary and warnings.
void WriteAndReport(const FitPipelineResult& r, const std::string& out, FILE* summary) {
  WriteModelFile(out, r.model);
  PrintSummary(r, summary);
  PrintWarnings(r);
  PrintPriorContribution(r.model, stderr);
  fmt::print(summary, "\nmodel written to {}\n", out);
}

// The IMU instances to fit one by one: those of the flight-controller logs when one of them
// holds several IMUs and --imu / --device-id picks none (docs/log-format.md); empty otherwise.
// Every log must then be a flight-controller log holding each of those IMUs.
std::vector<int> EveryImu(const std::vector<std::string>& logs, const chamber::ReadOptions& read) {
  if (read.flight_log.IsSet()) return {};
  std::vector<std::vector<chamber::ImuInfo>> lists;
  bool several = false;
  for (const std::string& path : logs) {
    lists.emplace_back();
    if (!chamber::DetectFlightLogFile(path)) continue;
    lists.back() = chamber::ListImus(path);
    several = several || lists.back().size() > 1;
  }
  if (!several) return {};
  std::vector<int> imus;
  for (std::size_t i = 0; i < logs.size(); ++i) {
    if (lists[i].empty())
      throw chamber::InputError(logs[i],
                                "fitting every IMU of the flight-controller logs, but "
                                "this log has none (pick one IMU with --imu K)");
    std::vector<int> here;
    for (const auto& m : lists[i]) here.push_back(m.instance);
    if (i > 0 && !imus.empty() && here != imus)
      throw chamber::InputError(logs[i], "its IMUs differ from those of " + logs.front() +
                                             " (pick one IMU with --imu K)");
    imus = here;
  }
  return imus;
}

// The model file of IMU `k`: `out` with {imu} replaced, or DIR/model-imu<k>.json when `out` is a
// directory (or ends with '/').
std::string ImuOutput(const std::string& out, int k, std::size_t n) {
  if (const auto p = out.find("{imu}"); p != std::string::npos)
    return out.substr(0, p) + std::to_string(k) + out.substr(p + 5);
  std::error_code ec;
  if ((!out.empty() && out.back() == '/') || std::filesystem::is_directory(out, ec))
    return (std::filesystem::path(out) / fmt::format("model-imu{}.json", k)).string();
  throw std::invalid_argument(fmt::format(
      "--out {}: the log has {} IMUs and fit writes one model per IMU: give --out a pattern with "
      "{{imu}} (e.g. model-imu{{imu}}.json) or a directory, or pick one IMU with --imu K",
      out, n));
}

// Before any IMU is fitted: a directory --out (ending with '/') is created, and every model's
// directory must exist, so that a wrong --out fails at once and not after the fits.
void PrepareImuOutputs(const std::string& out, const std::vector<std::string>& outs) {
  std::error_code ec;
  if (!out.empty() && out.back() == '/') {
    std::filesystem::create_directories(out, ec);
    if (ec)
      throw std::invalid_argument(
          fmt::format("--out {}: cannot create the directory: {}", out, ec.message()));
  }
  for (const std::string& o : outs) {
    const std::filesystem::path dir = std::filesystem::path(o).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir, ec))
      throw std::invalid_argument(
          fmt::format("--out {}: the directory {} of {} does not exist", out, dir.string(), o));
  }
}

// The model file of a fit of one IMU: `out`, with {imu} replaced by the IMU instance the logs
// name (a flight-controller log's, picked by --imu / --device-id or its only one), so that one
// --out pattern serves every IMU; a pattern for logs that name none is refused.
std::string SingleImuOutput(const std::string& out, const ModelFile& model) {
  const auto p = out.find("{imu}");
  if (p == std::string::npos) return out;
  if (!model.sensor || !model.sensor->imu_instance)
    throw std::invalid_argument(
        fmt::format("--out {}: {{imu}} stands for the IMU instance of a flight-controller log, "
                    "and the logs name none",
                    out));
  return ImuOutput(out, *model.sensor->imu_instance, 1);
}

// Every file fit reads, for RefuseOutputsOverInputs.
std::vector<chamber::RolePath> FitInputs(const FitArgs& a) {
  std::vector<chamber::RolePath> inputs;
  for (const std::string& l : a.logs) inputs.push_back({"log", l});
  if (!a.lag.empty()) inputs.push_back({"lag model", a.lag});
  if (!a.prior.empty()) inputs.push_back({"prior", a.prior});
  AppendReadInputs(a.read, &inputs);
  return inputs;
}

// The temperature source from --temperature and --lag (--lag alone means the lag prediction).
std::optional<TemperatureSource> SourceOf(const FitArgs& a) {
  std::optional<TemperatureSource> source = a.temperature;
  if (!source && !a.lag.empty())
    source = TemperatureSource::kLag;  // --lag alone means: fit on the lag prediction
  const bool on_lag = source && *source == TemperatureSource::kLag;
  if (on_lag && a.lag.empty())
    throw std::invalid_argument("--temperature lag needs --lag lag.json (from thermocal lag)");
  if (!on_lag && !a.lag.empty())
    throw std::invalid_argument("--lag is only used with --temperature lag");
  return source;
}

// The terms fixed on the command line (--order, --dtdt-order, --rbf, --drift); auto leaves them
// to the model selection.
models::TermChoice TermsOf(const FitArgs& a) {
  models::TermChoice terms;
  terms.poly_order = ParseCount(a.order, "--order", -1, 0, models::kMaxPolyOrder);
  if (terms.poly_order && *terms.poly_order < 0)
    throw std::invalid_argument("--order off: the polynomial cannot be switched off (use 0)");
  terms.dtdt_order = ParseCount(a.dtdt_order, "--dtdt-order", -1, 0, models::kMaxDtdtOrder);
  terms.rbf_count = ParseCount(a.rbf, "--rbf", 0, 0, models::kMaxRbfCount);
  if (a.drift == "on")
    terms.drift = true;
  else if (a.drift == "off")
    terms.drift = false;
  else if (a.drift != "auto")
    throw std::invalid_argument("--drift " + a.drift + ": expected on, off or auto");
  return terms;
}

// --structure-lag-s: nullopt = auto, 0 = off, else the fixed time constant [s].
std::optional<double> StructureLagOf(const FitArgs& a) {
  if (a.structure_lag_s == "auto") return std::nullopt;
  if (a.structure_lag_s == "off") return 0.0;
  const double tau = ParseNumber(a.structure_lag_s, "--structure-lag-s",
                                 "auto, off or a time constant in seconds");
  if (!(tau > 0) || !std::isfinite(tau))
    throw std::invalid_argument("--structure-lag-s " + a.structure_lag_s +
                                ": the time constant must be > 0 (or off)");
  return tau;
}

// The pipeline's options from the command line, checked (std::invalid_argument naming the
// option).
FitPipelineOptions PipelineOptionsOf(const FitArgs& a) {
  FitPipelineOptions o;
  o.temperature = SourceOf(a);
  o.fit.terms = TermsOf(a);
  o.structure_tau_s = StructureLagOf(a);
  o.fit.loss = a.loss;
  o.fit.weighting = a.weighting;
  o.fit.max_poly_order = a.max_order;
  o.fit.max_rbf_count = a.max_rbf;
  o.fit.weight_bin_c = a.weight_bin_c;
  o.fit.cv_folds = a.cv_folds;
  o.reduction.window_s = a.reduce_window_s;
  o.motion.enabled = !a.no_motion_rejection;
  o.motion.threshold_sigma = a.motion_threshold_sigma;
  o.motion.window_s = a.motion_window_s;
  if (a.derivative_window_s == "auto") {
    o.auto_model_window = true;  // segmentation at its default window, the model's chosen
  } else {
    o.segmentation.derivative_window_s =
        ParseNumber(a.derivative_window_s, "--derivative-window-s", "auto or a window in seconds");
  }
  o.channels = ParseChannelNames(a.channels, "--channels");
  o.orientation = a.orientation;
  o.positions = a.positions;
  if (!a.prior.empty())
    UsePrior(a.prior,
             {a.order != "auto" || a.dtdt_order != "auto" || a.rbf != "auto" || a.drift != "auto",
              a.structure_lag_s != "auto" && a.structure_lag_s != "off",
              a.loss != models::RobustLoss::kNone},
             &o);
  if (!(a.gravity_m_s2 >= 9.7 && a.gravity_m_s2 <= 9.9))
    throw std::invalid_argument(fmt::format(
        "--gravity-m-s2 {}: local gravity must be in 9.7 .. 9.9 m/s^2", a.gravity_m_s2));
  o.triad.fit.gravity_m_s2 = a.gravity_m_s2;
  o.gyro_g.mode = a.gyro_g;
  if (a.latitude_deg && !(*a.latitude_deg >= -90.0 && *a.latitude_deg <= 90.0))
    throw std::invalid_argument(
        fmt::format("--latitude-deg {}: must be in -90 .. 90", *a.latitude_deg));
  o.gyro_g.fit.latitude_deg = a.latitude_deg;
  o.gyro_rate.table_rates_dps = a.rate_table_dps;
  o.gyro_rate.rate_tolerance = a.rate_tolerance;
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(why);
  return o;
}

// A flight-controller log with several IMUs and none picked: one model per IMU, every IMU fitted
// before any model is written.
void FitEveryImu(const FitArgs& a, const FitPipelineOptions& o, const chamber::ReadOptions& read,
                 const std::vector<int>& imus, const std::vector<chamber::RolePath>& inputs,
                 const Progress& progress, const GlobalOptions& global, FILE* summary) {
  std::vector<std::string> outs;
  for (int k : imus) outs.push_back(ImuOutput(a.out, k, imus.size()));
  PrepareImuOutputs(a.out, outs);
  std::vector<FitPipelineResult> results;
  for (std::size_t i = 0; i < imus.size(); ++i) {
    chamber::RefuseOutputsOverInputs(inputs, {{"--out", outs[i]}});
    progress.Step("fitting imu {} (model {})", imus[i], outs[i]);
    chamber::ReadOptions one = read;
    one.flight_log.imu = imus[i];
    results.push_back(ReadAndFit(a, o, one, progress, global));
  }
  for (std::size_t i = 0; i < imus.size(); ++i) {
    fmt::print(summary, "{}imu {} -> {}\n", i ? "\n" : "", imus[i], outs[i]);
    WriteAndReport(results[i], outs[i], summary);
  }
  fmt::print(summary, "\n{} IMUs fitted:", imus.size());
  for (std::size_t i = 0; i < imus.size(); ++i)
    fmt::print(summary, " imu {} -> {};", imus[i], outs[i]);
  fmt::print(summary, "\n");
}

int RunFit(const FitArgs& a, const GlobalOptions& global) {
  const std::vector<chamber::RolePath> inputs = FitInputs(a);
  chamber::RefuseOutputsOverInputs(inputs, {{"--out", a.out}});
  FILE* summary = chamber::IsStandardOutput(a.out) ? stderr : stdout;  // model.json on stdout
  const Progress progress(global);
  const FitPipelineOptions o = PipelineOptionsOf(a);
  const chamber::ReadOptions read = MakeReadOptions(a.read);
  const std::vector<int> imus = EveryImu(a.logs, read);
  if (!imus.empty()) {
    FitEveryImu(a, o, read, imus, inputs, progress, global, summary);
    return kExitOk;
  }
  const FitPipelineResult result = ReadAndFit(a, o, read, progress, global);
  const std::string out = SingleImuOutput(a.out, result.model);  // {imu}: the picked IMU
  chamber::RefuseOutputsOverInputs(inputs, {{"--out", out}});
  WriteAndReport(result, out, summary);
  return kExitOk;
}

// The options of a turned unit: local gravity for the triad, the gyro g-sensitivity, the rate
// table's rates.
void AddTurnedUnitOptions(CLI::App* sub, FitArgs* args) {
  sub->add_option("--gravity-m-s2", args->gravity_m_s2,
                  "Local gravity for the accelerometer triad, m/s^2 (9.7 .. 9.9; a local g off by "
                  "e reads as every scale factor off by e)")
      ->capture_default_str();
  AddEnumOption(
      sub, "--gyro-g-sensitivity", &args->gyro_g,
      "Gyro g-sensitivity with the accelerometer triad (docs/triad.md): auto (default: linear when "
      "the triad is fitted; positions that do not span for G leave it out, and say so), linear "
      "(b(T) + G n; refused with the reason, exit 2), quadratic (also the g^2 terms) or off",
      EnumNames<GyroGMode>{GyroGMode::kAuto, GyroGMode::kLinear, GyroGMode::kQuadratic,
                           GyroGMode::kOff});
  sub->add_option("--latitude-deg", args->latitude_deg,
                  "Latitude of the chamber, deg (-90 .. 90): the vertical Earth rate is taken off "
                  "the gyros before G is fitted; without it G's diagonal holds it (up to 7.3e-5 "
                  "rad/s) and the Earth-rate floor is 4.2e-5 rad/s per axis");
  sub->add_option("--rate-table-dps", args->rate_table_dps,
                  "The rate table's rate magnitudes, deg/s, comma-separated (e.g. 50,100,200): "
                  "fit the gyro scale factors and misalignment against T from the log's "
                  "constant-rate steps (each matched to the nearest listed rate, refused beyond "
                  "--rate-tolerance); docs/triad.md")
      ->delimiter(',');
  sub->add_option("--rate-tolerance", args->rate_tolerance,
                  "Relative distance a step's measured rate may have from the listed rate")
      ->capture_default_str();
}

}  // namespace

// The model's terms, their selection, the reduction, the weighting and motion rejection.
void AddModelOptions(CLI::App* sub, FitArgs* args) {
  sub->add_option("--order", args->order, "Polynomial order N or auto (default auto)");
  sub->add_option("--dtdt-order", args->dtdt_order,
                  "Order of the dT/dt coefficient: 0..2, off or auto");
  sub->add_option("--rbf", args->rbf, "Number of Gaussian RBFs: N, off or auto");
  sub->add_option("--drift", args->drift, "Linear time drift: on, off or auto");
  sub->add_option("--structure-lag-s", args->structure_lag_s,
                  "Lag of the sensing structure behind the temperature source: auto (chosen by "
                  "cross-validation, kept only when it helps significantly), off, or a time "
                  "constant in s (default auto)");
  AddEnumOption(sub, "--loss", &args->loss, "Robust loss",
                EnumNames<models::RobustLoss>{models::RobustLoss::kNone, models::RobustLoss::kHuber,
                                              models::RobustLoss::kCauchy});
  AddEnumOption(
      sub, "--weighting", &args->weighting,
      "Observation weights: temperature (each temperature bin and branch equal) or time",
      EnumNames<models::Weighting>{models::Weighting::kTemperature, models::Weighting::kTime});
  sub->add_option("--channels", args->channels,
                  "Channels to fit (canonical names, gyro_x.., gyro, accel; default all present)");
  sub->add_option("--max-order", args->max_order,
                  "Highest polynomial order tried by auto (default 6)");
  sub->add_option("--max-rbf", args->max_rbf, "Most RBFs tried by auto (default 3)");
  sub->add_option(
      "--reduce-window-s", args->reduce_window_s,
      "Average samples over windows of this length before fitting, 0 = off (default 30)");
  sub->add_option("--derivative-window-s", args->derivative_window_s,
                  "Smoothing window of the model's temperature and dT/dt in s, or auto: the "
                  "shortest of 60..300 s the thermometer's noise and quantisation allow on the "
                  "log's ramps (default auto; segmentation keeps 300 s)");
  sub->add_option("--weight-bin-c", args->weight_bin_c,
                  "Temperature bin of the weighting (default 1)");
  sub->add_option("--cv-folds", args->cv_folds, "Cross-validation folds (default 8)");
  sub->add_option("--motion-threshold-sigma", args->motion_threshold_sigma,
                  "Reject samples this many robust sigmas from the local median (default 8)");
  sub->add_option("--motion-window-s", args->motion_window_s,
                  "Window of the local robust line for motion rejection (default 300)");
  sub->add_flag("--no-motion-rejection", args->no_motion_rejection, "Keep every sample");
}

void RegisterFit(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* sub =
      app.add_subcommand("fit",
                         "Fit the thermal offset model of each channel (writes model.json). Each "
                         "regular text file (unless --read whole) is read in "
                         "streamed passes (memory independent of its rows; positions and "
                         "segments from 1 s block means: docs/model-format.md \"Fitting a long "
                         "log\"; a pipe is first copied to a temporary file and then read as a "
                         "file of its size; a turned unit's positions, the rate-table steps of "
                         "--rate-table-dps and the lag prediction of --temperature lag from every "
                         "row, in two more passes each); flight-controller logs are read whole");
  LogArgument(sub->add_option("LOG", args->logs,
                              "Chamber log file(s), fitted together (- for standard input)"))
      ->required();
  sub->add_option("--out,-o", args->out, "Output model file (model.json); - for standard output")
      ->required();
  AddEnumOption(sub, "--temperature", &args->temperature,
                "Temperature source (default: sensor when present; lag = the sensor temperature "
                "predicted from the case/chamber by --lag)",
                EnumNames<TemperatureSource>{TemperatureSource::kSensor, TemperatureSource::kCase,
                                             TemperatureSource::kChamber, TemperatureSource::kLag});
  sub->add_option("--lag", args->lag,
                  "Lag model (lag.json from thermocal lag) for --temperature lag; embedded in "
                  "model.json so that compensate and validate use it too");
  AddEnumOption(sub, "--read", &args->read_mode,
                "How each log is read: streamed (passes over the file, memory independent of its "
                "rows; positions and segments from 1 s block means, docs/model-format.md "
                "\"Fitting a long log\"), whole (every column in memory: ~1.1 bytes per byte of "
                "CSV; positions and segments from every row), auto (the default: streamed "
                "whatever the size)",
                EnumNames<LogRead>{LogRead::kAuto, LogRead::kStreamed, LogRead::kWhole});
  sub->add_option("--prior", args->prior,
                  "Population prior (prior.json from thermocal fleet): MAP fit on its range and "
                  "terms (docs/prior.md)");
  AddModelOptions(sub, args.get());
  AddEnumOption(
      sub, "--orientation", &args->orientation,
      "Logs in which the unit is turned (gravity moves between the axes): auto (default: the "
      "accelerometer triad when the unit is turned, refused with the reason when its positions "
      "do not allow it), triad (the triad from all positions, whatever the orientations), single "
      "(refuse them, naming the positions and angles) or dominant (fit only the "
      "positions in the orientation with the most static data, and say so)",
      EnumNames<OrientationPolicy>{OrientationPolicy::kAuto, OrientationPolicy::kTriad,
                                   OrientationPolicy::kSingle, OrientationPolicy::kDominant});
  AddTurnedUnitOptions(sub, args.get());
  AddPositionOptions(sub, &args->positions);
  AddReadOptions(sub, &args->read);
  table.emplace_back(sub, [args, &global] { return RunFit(*args, global); });
}

}  // namespace thermocal::cli
