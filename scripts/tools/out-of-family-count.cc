// Counts, over fleets simulated with `thermocal simulate --fleet` and run through `batch`, how
// many planted defects of each kind fleet.json flags out of family and how many good units it
// flags (scripts/eval-out-of-family.sh builds and runs it).
//
//   out-of-family-count TRUTH.json FLEET.json [TRUTH.json FLEET.json ...]
//
// Prints one line per missed defect or false positive (fleet, unit, kind, channel, the unit's
// reasons or its scores on the defect's channel), then the table. Exit 0, 2 on bad input.
#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <map>
#include <string>

namespace {

nlohmann::json Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  return nlohmann::json::parse(in);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3 || argc % 2 == 0) {
    fmt::print(stderr, "usage: {} TRUTH.json FLEET.json [TRUTH.json FLEET.json ...]\n", argv[0]);
    return 2;
  }
  std::map<std::string, std::pair<int, int>> found;  // kind -> (flagged, planted)
  int good = 0, false_positives = 0;
  try {
    for (int i = 1; i + 1 < argc; i += 2) {
      const nlohmann::json truth = Load(argv[i]), fleet = Load(argv[i + 1]);
      const auto& tu = truth.at("units");
      const auto& fu = fleet.at("units");
      if (tu.size() != fu.size())
        throw std::runtime_error(std::string(argv[i + 1]) + ": units differ");
      for (std::size_t u = 0; u < tu.size(); ++u) {
        const nlohmann::json& d = tu[u].at("defect");
        const bool flagged =
            fu[u].at("out_of_family").is_boolean() && fu[u].at("out_of_family").get<bool>();
        if (d.is_null()) {
          ++good;
          false_positives += flagged;
          if (flagged)
            fmt::print("{} {} good unit flagged: {}\n", argv[i + 1],
                       tu[u].at("unit").get<std::string>(),
                       fu[u].at("out_of_family_reasons").dump());
          continue;
        }
        const std::string kind = d.at("kind"), channel = d.at("channel");
        auto& [f, p] = found[kind];
        ++p;
        f += flagged;
        if (!flagged) {
          const nlohmann::json& s = fu[u].at("out_of_family_scores");
          fmt::print("{} {} {} on {} missed: scores {}\n", argv[i + 1],
                     tu[u].at("unit").get<std::string>(), kind, channel,
                     s.is_object() && s.contains(channel) ? s.at(channel).dump() : "null");
        }
      }
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "out-of-family-count: {}\n", e.what());
    return 2;
  }
  fmt::print("\n| defect | found |\n|---|---|\n");
  for (const auto& [kind, fp] : found) fmt::print("| {} | {} / {} |\n", kind, fp.first, fp.second);
  fmt::print("| good units flagged | {} / {} |\n", false_positives, good);
  return 0;
}
