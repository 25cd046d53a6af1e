// The Monte Carlo behind models::OutlierThreshold (thermal_models/src/fleet_outliers.cc): for
// each fleet size n, the robust z |x_u - Median(x)| / QnSigma(x) of n standard normal units
// (the very statistic of fleet_outliers.cc, from thermal_models/robust_stats.h, without a floor)
// and the values it exceeds with probability 1e-3, 1e-4 and 1e-5 per unit: the three tables of
// fleet_outliers.cc (1e-5 from ~100 exceedances at 1e7 scores, so to about 10 %).
//
//   g++ -O2 -std=c++20 -I thermal_models/include scripts/tools/outlier-thresholds.cc \
//       -o /tmp/outlier-thresholds && /tmp/outlier-thresholds [scores per n, default 1e7]
//
// std::normal_distribution on mt19937_64, seed 1 (the table was made with the default).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "thermal_models/robust_stats.h"

int main(int argc, char** argv) {
  const double scores = argc > 1 ? std::atof(argv[1]) : 1e7;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> normal;
  const int sizes[] = {5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15, 16, 17, 18, 19,  20,  21,
                       22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 35, 41, 51, 71, 101, 150, 200};
  for (int n : sizes) {
    const long fleets = static_cast<long>(scores / n);
    std::vector<double> x(static_cast<std::size_t>(n)), z;
    z.reserve(static_cast<std::size_t>(fleets) * static_cast<std::size_t>(n));
    for (long f = 0; f < fleets; ++f) {
      for (double& v : x) v = normal(rng);
      const double m = thermocal::models::Median(x), s = thermocal::models::QnSigma(x);
      for (double v : x) z.push_back(std::abs(v - m) / s);
    }
    std::printf("{%d", n);
    for (double p : {1e-3, 1e-4, 1e-5}) {
      const auto k = static_cast<std::size_t>((1.0 - p) * static_cast<double>(z.size()));
      std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(k), z.end());
      std::printf(", %.2f", z[k]);
    }
    std::printf("},\n");
    std::fflush(stdout);
  }
}
