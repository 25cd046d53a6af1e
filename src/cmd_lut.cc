// thermocal lut MODEL --out FILE [--format csv|json|c-header] [--from-c T] [--to-c T]
// [--step-c H | --max-interp-error V...] [--clamp] [--band] [--c-type float|int16|int32]
// [--c-name PREFIX] [--channels NAME...]: the steady-state offset of each channel on a uniform
// temperature grid (thermal_models/lut.h), written as CSV, JSON or a C header (lut_output.h).
// Exit 0 on success, 2 on bad input (no file written).
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/reader.h"
#include "channel_select.h"
#include "commands.h"
#include "enum_option.h"
#include "lut_output.h"
#include "model_io.h"
#include "thermal_models/lut.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using chamber::InputError;

struct LutArgs {
  std::string model, out;
  LutFormat format = LutFormat::kCsv;
  std::optional<double> from_c, to_c, step_c;
  std::vector<std::string> max_interp_error;
  bool clamp = false, band = false;
  CType c_type = CType::kFloat;
  std::string c_name = "thermocal_lut";
  std::vector<std::string> channels;
};

/// Channels named on the command line (channel_select.h), in canonical order; every fitted
/// channel when `names` is empty. Throws InputError for unknown or unfitted channels.
std::vector<Column> SelectModelChannels(const ModelFile& mf, const std::vector<std::string>& names,
                                        const std::string& model_path) {
  std::vector<Column> out;
  if (names.empty()) {
    for (const auto& ch : mf.channels) out.push_back(ch.channel);
    if (out.empty() && !mf.accel_triad)
      throw InputError(model_path, "the model file has no fitted channel");
    return out;
  }
  std::string missing;
  for (Column c : CanonicalOrder(ParseChannelNames(names, "--channels"))) {
    if (mf.accel_triad && !chamber::IsGyro(c)) continue;  // the triad's table
    if (mf.Find(c) == nullptr)
      missing += (missing.empty() ? "" : ", ") + std::string(chamber::ColumnName(c));
    else
      out.push_back(c);
  }
  if (!missing.empty())
    throw InputError(model_path, "requested channels not in the model: " + missing);
  return out;
}

// The table's options from the command line; InputError for a bad --step-c or range.
models::LutOptions LutOptionsOf(const LutArgs& args) {
  models::LutOptions opt;
  if (args.from_c) opt.from_c = *args.from_c;
  if (args.to_c) opt.to_c = *args.to_c;
  opt.allow_clamp = args.clamp;
  opt.band = args.band;
  if (args.step_c) {
    if (!(*args.step_c > 0.0) || !std::isfinite(*args.step_c))
      throw InputError("--step-c",
                       fmt::format("{} must be a positive number of degC", *args.step_c));
    opt.step_c = *args.step_c;
  }
  std::string why;
  if (!opt.IsValid(&why)) throw InputError("thermocal lut", why);
  return opt;
}

// The nodes and each channel's interpolation (and for a C header storage) error.
void PrintTableSummary(FILE* summary, const LutArgs& args, const std::vector<Column>& channels,
                       const models::LutTable& t, const LutText& out) {
  fmt::print(summary, "{} -> {} ({}): {} nodes, {:.12g} .. {:.12g} degC, step {:.12g} degC ({})\n",
             args.model, args.out, ToString(args.format), t.n, t.t0_c, t.to_c(), t.step_c,
             t.automatic_step ? "automatic" : "fixed");
  if (args.clamp)
    fmt::print(summary, "  clamped rows: {}\n",
               std::count(t.clamped.begin(), t.clamped.end(), true));
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const auto& ch = t.channels[k];
    const std::string unit(chamber::ColumnUnit(channels[k]));
    std::string line =
        fmt::format("  {}: interpolation error {:.3g} {}", ch.name, ch.interp_error, unit);
    if (t.automatic_step) line += fmt::format(" (bound {:.3g})", ch.max_interp_error);
    if (args.format == LutFormat::kCHeader) {
      line += fmt::format(", storage error {:.3g} {}", out.storage_error[k], unit);
      if (out.scales[k] > 0.0)
        line += fmt::format(" (scale {:.6g} {} per LSB)", out.scales[k], unit);
    }
    fmt::print(summary, "{}\n", line);
  }
}

// What the table leaves to the firmware or carries beside it: the structure-lag filter, the
// accelerometer triad's entries, the gyro g-sensitivity constants.
void PrintCarriedNotes(FILE* summary, const LutArgs& args, const ModelFile& mf,
                       const std::vector<Column>& channels, const LutDocument& doc) {
  for (Column col : channels)
    if (const ChannelModel* c = mf.Find(col); c && c->structure_tau_s > 0)
      fmt::print(summary,
                 "  {}: steady-state table; the model's structure lag ({:.1f} s) is applied by "
                 "filtering the temperature before the lookup, T += dt/tau (T_sensor - T)\n",
                 chamber::ColumnName(col), c->structure_tau_s);
  if (doc.triad) {
    std::string errs;
    for (int q = 0; q < models::kNumTriadParameters; ++q)
      errs += fmt::format("{}{} {:.2g}", q ? ", " : "", TriadLutColumn(q).substr(6),
                          doc.triad->interp_error[static_cast<std::size_t>(q)]);
    fmt::print(summary,
               "  accelerometer triad (K upper-triangular, b m/s^2) on the same nodes{}: "
               "interpolation error {}\n",
               args.format == LutFormat::kCHeader ? " (float arrays)" : "", errs);
  }
  if (doc.gyro_g)
    fmt::print(
        summary,
        "  gyro g-sensitivity G{} as constants next to the gyro table (corrected gyro = raw "
        "- offset(T) - G n, n the calibrated accelerometer direction; worst case {:.3g} "
        "rad/s at 1 g){}\n",
        doc.gyro_g->quadratic ? " and its quadratic terms" : "", doc.gyro_g->worst_case_rad_s,
        args.format == LutFormat::kCHeader ? "; <prefix>_gyro_g_correction(accel, out)" : "");
}

int RunLut(const LutArgs& args, const GlobalOptions& global) {
  chamber::RefuseOutputsOverInputs({{"model", args.model}}, {{"--out", args.out}});
  FILE* summary = chamber::IsStandardOutput(args.out) ? stderr : stdout;  // the table on stdout
  if (args.format != LutFormat::kCHeader && args.c_type != CType::kFloat)
    throw InputError("--c-type", "applies to --format c-header only");

  std::string sha;
  const ModelFile mf = ReadModelFile(args.model, &sha);
  const std::vector<Column> channels = SelectModelChannels(mf, args.channels, args.model);
  if (mf.gyro_scale)
    fmt::print(stderr, "thermocal: warning: {}\n",
               GyroScaleNotCarriedWarning(*mf.gyro_scale, "the lookup tables"));
  const models::LutOptions opt = LutOptionsOf(args);

  // The triad (an accelerometer with a triad model) unless --channels names no accelerometer.
  bool triad = args.channels.empty();
  for (Column c : CanonicalOrder(ParseChannelNames(args.channels, "--channels")))
    triad = triad || !chamber::IsGyro(c);
  const LutDocument doc =
      MakeLutDocument(mf, args.model, sha, channels, opt, args.max_interp_error, triad);
  CHeaderOptions h;
  h.type = args.c_type;
  h.prefix = args.c_name;
  const LutText out = RenderLut(doc, args.format, h);
  chamber::WriteOutputFile(args.out, out.text);

  PrintTableSummary(summary, args, channels, doc.table, out);
  PrintCarriedNotes(summary, args, mf, channels, doc);
  (void)global;
  return kExitOk;
}

}  // namespace

void RegisterLut(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<LutArgs>();
  CLI::App* sub = app.add_subcommand(
      "lut", "Temperature lookup table of the steady-state offsets (CSV, JSON or C header)");
  sub->add_option("model", args->model, "model.json (thermocal.model)")->required();
  sub->add_option("--out", args->out, "Output file; - for standard output")->required();
  AddEnumOption(sub, "--format", &args->format, "Output format",
                EnumNames<LutFormat>{LutFormat::kCsv, LutFormat::kJson, LutFormat::kCHeader});
  sub->add_option("--from-c", args->from_c,
                  "First grid temperature [degC] (default: calibrated range)");
  sub->add_option("--to-c", args->to_c, "Last grid temperature [degC] (default: calibrated range)");
  auto* step = sub->add_option("--step-c", args->step_c,
                               "Grid step [degC] (reduced to divide the range into whole steps)");
  auto* err = sub->add_option("--max-interp-error", args->max_interp_error,
                              "Automatic step: largest linear-interpolation error, V | V% (of the "
                              "curve's span) | gyro=V | accel=V | <channel>=V (default 0.1%)");
  step->excludes(err);
  sub->add_flag("--clamp", args->clamp,
                "Allow grid points outside the calibrated range (clamped values, marked)");
  sub->add_flag("--band", args->band, "Add the 95 % band columns (needs the covariance)");
  AddEnumOption(sub, "--c-type", &args->c_type, "C header storage",
                EnumNames<CType>{CType::kFloat, CType::kInt16, CType::kInt32});
  sub->add_option("--c-name", args->c_name, "C identifier prefix in the header")
      ->capture_default_str();
  sub->add_option("--channels", args->channels,
                  "Channels (canonical names, gyro_x.., gyro, accel); default: all fitted");
  table.emplace_back(sub, [args, &global] { return RunLut(*args, global); });
}

}  // namespace thermocal::cli
