#pragma once
/// \file gauss_test_util.h
/// \brief Standard normals for tests from mt19937_64 by Box-Muller: the same numbers with every
/// standard library (std::normal_distribution is implementation-defined), so that a test's
/// simulated noise, and its thresholds, do not change with the platform.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

namespace thermocal::testing {

class Gauss {
 public:
  explicit Gauss(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    if (have_) {
      have_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(rng_() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * std::numbers::pi * u2);
    have_ = true;
    return r * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool have_ = false;
};

/// n standard normals of `seed`.
inline std::vector<double> Normals(std::size_t n, std::uint64_t seed) {
  Gauss g(seed);
  std::vector<double> out(n);
  for (double& x : out) x = g();
  return out;
}

}  // namespace thermocal::testing
