// thermocal fleet DIR|MODEL... --out prior.json [--order N] [--dtdt-order J|off]: learns the
// population prior of a sensor type from its units' model.json files (prior_io.h,
// docs/prior.md). Each argument is a model file (the unit is named after its directory when the
// file is called model.json, else after the file's stem), a unit directory holding model.json, or
// a batch output directory whose subdirectories DIR/<unit>/model.json are the units
// (subdirectories without model.json, e.g. failed units, are counted and named on stderr).
// Exit 0 on success, 2 on bad input (no file written).
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "chamber/file_text.h"
#include "chamber/input_error.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "command_line.h"
#include "commands.h"
#include "model_io.h"
#include "prior_io.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::InputError;

struct FleetArgs {
  std::vector<std::string> inputs;
  std::string out;
  int order = 3;
  std::string dtdt_order = "0";
};

struct ModelPath {
  std::string name, path;
};

// The last component of directory `p` ("fleet/unit01/" -> "unit01").
std::string DirectoryName(const fs::path& p) {
  fs::path a = fs::absolute(p).lexically_normal();
  if (a.filename().empty()) a = a.parent_path();
  return a.filename().string();
}

// The model files the arguments name (see the file comment); `skipped` receives the batch
// subdirectories without a model.json.
std::vector<ModelPath> ModelPaths(const std::vector<std::string>& inputs,
                                  std::vector<std::string>* skipped) {
  std::vector<ModelPath> out;
  for (const std::string& in : inputs) {
    std::error_code ec;
    const fs::path p(in);
    if (fs::is_directory(p, ec)) {
      if (fs::is_regular_file(p / "model.json", ec)) {
        out.push_back({DirectoryName(p), (p / "model.json").string()});
        continue;
      }
      std::vector<fs::path> subs;
      std::error_code list_ec;
      for (const auto& e : fs::directory_iterator(p, list_ec)) {
        std::error_code entry_ec;
        if (e.is_directory(entry_ec) && e.path().filename().string().front() != '.')
          subs.push_back(e.path());  // hidden ones are a batch's temporaries, not units
      }
      if (list_ec) throw InputError(in, "cannot list the directory: " + list_ec.message());
      std::sort(subs.begin(), subs.end());
      for (const fs::path& s : subs) {
        if (fs::is_regular_file(s / "model.json", ec))
          out.push_back({s.filename().string(), (s / "model.json").string()});
        else
          skipped->push_back(s.string());
      }
      if (subs.empty()) throw InputError(in, "neither model.json nor unit directories in it");
    } else if (fs::is_regular_file(p, ec)) {
      const std::string name = p.filename() == "model.json"
                                   ? DirectoryName(fs::absolute(p).parent_path())
                                   : chamber::FileStem(in);
      out.push_back({name, in});
    } else {
      throw InputError(in, "no such file or directory");
    }
  }
  std::set<std::string> names;
  for (const ModelPath& m : out)
    if (!names.insert(m.name).second)
      throw InputError(m.path, fmt::format("a second unit named \"{}\": unit names must be unique "
                                           "(give the model files of distinct units)",
                                           m.name));
  return out;
}

int ParseDtdtOrder(const std::string& s) {
  if (s == "off") return -1;
  if (s == "0" || s == "1" || s == "2") return s[0] - '0';
  throw std::invalid_argument("--dtdt-order " + s + ": expected 0, 1, 2 or off");
}

int RunFleet(const FleetArgs& a, const GlobalOptions& global) {
  const Progress progress(global);
  FleetOptions o;
  o.poly_order = a.order;
  o.dtdt_order = ParseDtdtOrder(a.dtdt_order);
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(why);
  std::vector<std::string> skipped;
  const std::vector<ModelPath> paths = ModelPaths(a.inputs, &skipped);
  std::vector<chamber::RolePath> ins;
  for (const ModelPath& m : paths) ins.push_back({"model", m.path});
  chamber::RefuseOutputsOverInputs(ins, {{"--out", a.out}});
  for (const std::string& s : skipped)
    progress.Step("skipped {}: no model.json (a failed or unfinished unit)", s);
  std::vector<FleetUnit> units;
  for (const ModelPath& m : paths) {
    FleetUnit u;
    u.name = m.name;
    u.path = m.path;
    u.model = ReadModelFile(m.path, &u.sha256);
    units.push_back(std::move(u));
  }
  progress.Step("learning the prior of {} units ({} skipped)", units.size(), skipped.size());
  PriorFile prior = LearnPrior(units, o);
  prior.command_line = InvocationCommandLine("thermocal fleet");
  WritePriorFile(a.out, prior);
  FILE* summary = chamber::IsStandardOutput(a.out) ? stderr : stdout;
  fmt::print(
      summary,
      "prior of {} units ({}), range [{:.2f}, {:.2f}] degC, {} on Chebyshev "
      "order {}{}\n",
      units.size(), prior.sensor_type.Describe(), prior.range.t_min_c, prior.range.t_max_c,
      prior.channels.size() == 1 ? "1 channel" : fmt::format("{} channels", prior.channels.size()),
      prior.poly_order,
      prior.dtdt_order >= 0 ? fmt::format(", dT/dt order {}", prior.dtdt_order) : "");
  if (!skipped.empty())
    fmt::print(summary, "  {} directories without model.json skipped (named on stderr)\n",
               skipped.size());
  for (const PriorChannel& c : prior.channels) {
    std::string sd;
    for (Eigen::Index k = 0; k < c.prior.covariance.rows(); ++k)
      sd += fmt::format(" {:.3g}", std::sqrt(c.prior.covariance(k, k)));
    fmt::print(summary, "  {}: shrinkage {:.2f}, standard deviations{}\n",
               chamber::ColumnName(c.channel), c.prior.shrinkage, sd);
  }
  fmt::print(summary, "prior written to {}\n", a.out);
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
