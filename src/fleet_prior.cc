#include "fleet_prior.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <utility>

#include "chamber/file_text.h"
#include "chamber/input_error.h"
#include "model_io.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::InputError;

struct ModelPath {
  std::string name, path;
};

// The last component of directory `p` ("fleet/unit01/" -> "unit01").
std::string DirectoryName(const fs::path& p) {
  fs::path a = fs::absolute(p).lexically_normal();
  if (a.filename().empty()) a = a.parent_path();
  return a.filename().string();
}

// A batch output directory's units: its subdirectories with a model.json (sorted), the others
// in *skipped.
void BatchDirectoryUnits(const std::string& in, std::vector<ModelPath>* out,
                         std::vector<std::string>* skipped) {
  std::vector<fs::path> subs;
  std::error_code list_ec;
  for (const auto& e : fs::directory_iterator(fs::path(in), list_ec)) {
    std::error_code entry_ec;
    if (e.is_directory(entry_ec) && e.path().filename().string().front() != '.')
      subs.push_back(e.path());  // hidden ones are a batch's temporaries, not units
  }
  if (list_ec) throw InputError(in, "cannot list the directory: " + list_ec.message());
  std::sort(subs.begin(), subs.end());
  std::error_code ec;
  for (const fs::path& s : subs) {
    if (fs::is_regular_file(s / "model.json", ec))
      out->push_back({s.filename().string(), (s / "model.json").string()});
    else
      skipped->push_back(s.string());
  }
  if (subs.empty()) throw InputError(in, "neither model.json nor unit directories in it");
}

std::vector<ModelPath> ModelPaths(const std::vector<std::string>& inputs,
                                  std::vector<std::string>* skipped) {
  std::vector<ModelPath> out;
  for (const std::string& in : inputs) {
    std::error_code ec;
    const fs::path p(in);
    if (fs::is_directory(p, ec)) {
      if (fs::is_regular_file(p / "model.json", ec))
        out.push_back({DirectoryName(p), (p / "model.json").string()});
      else
        BatchDirectoryUnits(in, &out, skipped);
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

}  // namespace

FleetPrior LearnFleetPrior(const std::vector<std::string>& inputs, const FleetOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  FleetPrior r;
  for (const ModelPath& m : ModelPaths(inputs, &r.skipped)) {
    FleetUnit u;
    u.name = m.name;
    u.path = m.path;
    u.model = ReadModelFile(m.path, &u.sha256);
    r.units.push_back(std::move(u));
  }
  r.prior = LearnPrior(r.units, options);
  return r;
}

int ParsePriorDtdtOrder(const std::string& text, const std::string& option) {
  if (text == "off") return -1;
  if (text == "0" || text == "1" || text == "2") return text[0] - '0';
  throw std::invalid_argument(option + " " + text + ": expected 0, 1, 2 or off");
}

std::string FleetPriorSummary(const FleetPrior& p, const std::string& out) {
  const PriorFile& prior = p.prior;
  std::string s = fmt::format(
      "prior of {} units ({}), range [{:.2f}, {:.2f}] degC, {} on Chebyshev order {}{}\n",
      p.units.size(), prior.sensor_type.Describe(), prior.range.t_min_c, prior.range.t_max_c,
      prior.channels.size() == 1 ? "1 channel" : fmt::format("{} channels", prior.channels.size()),
      prior.poly_order,
      prior.dtdt_order >= 0 ? fmt::format(", dT/dt order {}", prior.dtdt_order) : "");
  if (!p.skipped.empty())
    s += fmt::format("  {} directories without model.json skipped (named on stderr)\n",
                     p.skipped.size());
  for (const PriorChannel& c : prior.channels) {
    std::string sd;
    for (Eigen::Index k = 0; k < c.prior.covariance.rows(); ++k)
      sd += fmt::format(" {:.3g}", std::sqrt(c.prior.covariance(k, k)));
    s += fmt::format("  {}: shrinkage {:.2f}, standard deviations{}\n",
                     chamber::ColumnName(c.channel), c.prior.shrinkage, sd);
  }
  s += fmt::format("prior written to {}\n", out);
  return s;
}

}  // namespace thermocal::cli
