#pragma once
// A chamber profile from a list of steps, for the tests that simulate runs through the CLI, and
// the text of a profile document around given steps, for the tests of its parsing.
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "chamber/profile.h"

namespace thermocal::testing {

/// steps: (to_c, rate_c_per_min); rate 0 is a soak of `to_c` minutes at the current temperature.
inline chamber::Profile ProfileFromSteps(double start_c,
                                         const std::vector<std::pair<double, double>>& steps) {
  chamber::Profile p;
  p.name = "test";
  p.start_c = start_c;
  double temp = start_c;
  for (auto [v, rate] : steps) {
    chamber::ProfileStep s;
    if (rate == 0) {
      s.kind = chamber::ProfileStep::Kind::kSoak;
      s.duration_s = 60 * v;
      s.to_c = temp;
    } else {
      s.kind = chamber::ProfileStep::Kind::kRamp;
      s.to_c = v;
      s.rate_c_per_min = rate;
      s.duration_s = 60 * std::abs(v - temp) / rate;
      temp = v;
    }
    p.steps.push_back(s);
  }
  return p;
}

/// A profile document (format, version, start_c 20) with `steps` (JSON objects, comma-separated)
/// and `extra` members (each followed by a comma) before them.
inline std::string ProfileText(const std::string& steps, const std::string& extra = "") {
  return R"({"format": "thermocal.profile", "version": 1, "start_c": 20.0, )" + extra +
         R"("steps": [)" + steps + "]}";
}

}  // namespace thermocal::testing
