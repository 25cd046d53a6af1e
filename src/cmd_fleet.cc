// thermocal fleet DIR|MODEL... --out prior.json [--order N] [--dtdt-order J|off]: learns the
// population prior of a sensor type from its units' model.json files (prior_io.h,
// docs/prior.md). Each argument is a model file (the unit is named after its directory when the
// file is called model.json, else after the file's stem), a unit directory holding model.json, or
// a batch output directory whose subdirectories DIR/<unit>/model.json are the units
// (subdirectories without model.json, e.g. failed units, are counted and named on stderr).
// Exit 0 on success, 2 on bad input (no file written).
#include <fmt/core.h>

#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "command_line.h"
#include "commands.h"
#include "fleet_prior.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct FleetArgs {
  std::vector<std::string> inputs;
  std::string out;
  int order = 3;
  std::string dtdt_order = "0";
};

int RunFleet(const FleetArgs& a, const GlobalOptions& global) {
  const Progress progress(global);
  FleetOptions o;
  o.poly_order = a.order;
  o.dtdt_order = ParsePriorDtdtOrder(a.dtdt_order, "--dtdt-order");
  const FleetPrior learned = LearnFleetPrior(a.inputs, o);
  std::vector<chamber::RolePath> ins;
  for (const FleetUnit& u : learned.units) ins.push_back({"model", u.path});
  chamber::RefuseOutputsOverInputs(ins, {{"--out", a.out}});
  for (const std::string& s : learned.skipped)
    progress.Step("skipped {}: no model.json (a failed or unfinished unit)", s);
  progress.Step("learned the prior of {} units ({} skipped)", learned.units.size(),
                learned.skipped.size());
  PriorFile prior = learned.prior;
  prior.command_line = InvocationCommandLine("thermocal fleet");
  WritePriorFile(a.out, prior);
  FILE* summary = chamber::IsStandardOutput(a.out) ? stderr : stdout;
  fmt::print(summary, "{}", FleetPriorSummary(learned, a.out));
  return kExitOk;
}

}  // namespace

void RegisterFleet(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<FleetArgs>();
  CLI::App* sub = app.add_subcommand(
      "fleet", "Population prior of a sensor type from its units' models (for fit --prior)");
  sub->add_option("INPUT", args->inputs,
                  "model.json files, unit directories holding model.json, or batch output "
                  "directories (DIR/<unit>/model.json)")
      ->required();
  sub->add_option("--out,-o", args->out, "Output prior file (prior.json); - for standard output")
      ->required();
  sub->add_option("--order", args->order,
                  "Chebyshev order of the common steady-state basis (default 3)")
      ->capture_default_str();
  sub->add_option("--dtdt-order", args->dtdt_order,
                  "Order of the common dT/dt coefficient basis: 0, 1, 2 or off (default 0)")
      ->capture_default_str();
  table.emplace_back(sub, [args, &global] { return RunFleet(*args, global); });
}

}  // namespace thermocal::cli
