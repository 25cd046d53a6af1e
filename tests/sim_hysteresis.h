#pragma once
// Hysteresis of a residual of a simulated run, measured against the simulator's truth (for the CLI
// tests): max over 2 degC bins of the true structure temperature of |mean(heating) -
// mean(cooling)|, ramps identified by the true structure rate (|rate| >= 0.3 degC/min), bins with
// at least 20 samples per branch. `noise` is the level the statistic reaches on white noise of
// `sigma` alone: 3.5 times the largest standard error of a bin difference (the maximum of some
// 40-60 standard normals stays below 3.5 in more than 98 % of runs).
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <vector>

#include "chamber/simulator.h"

namespace thermocal::test_support {

struct HysteresisStat {
  double max = 0;
  double noise = 0;
};

inline HysteresisStat SimHysteresis(const std::vector<double>& resid,
                                    const chamber::SimulationResult& sim, double sigma) {
  std::map<int, std::array<double, 4>> bins;  // sum_h, n_h, sum_c, n_c
  for (std::size_t i = 0; i < resid.size(); ++i) {
    const double rate = sim.structure_rate_c_per_s[i] * 60;
    if (std::abs(rate) < 0.3) continue;
    auto& b = bins[static_cast<int>(std::floor(sim.structure_c[i] / 2))];
    const int o = rate > 0 ? 0 : 2;
    b[o] += resid[i];
    b[o + 1] += 1;
  }
  HysteresisStat h;
  for (const auto& [k, b] : bins)
    if (b[1] >= 20 && b[3] >= 20) {
      h.max = std::max(h.max, std::abs(b[0] / b[1] - b[2] / b[3]));
      h.noise = std::max(h.noise, 3.5 * sigma * std::sqrt(1 / b[1] + 1 / b[3]));
    }
  return h;
}

}  // namespace thermocal::test_support
