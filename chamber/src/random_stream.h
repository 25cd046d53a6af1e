#pragma once
// Portable random numbers of the simulators (chamber/simulator.h, chamber/fleet_simulator.h):
// std::mt19937_64 seeded through SplitMix64 with a stream id, uniforms from the top 53 bits,
// normals by Box-Muller, so a seed gives the same numbers with every standard library.

#include <cmath>
#include <cstdint>
#include <random>

namespace thermocal::chamber::internal {

/// SplitMix64: derives independent seeds for the per-column streams from one user seed.
inline std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// Portable random numbers: uniforms from the top 53 bits, normals by Box–Muller.
class Stream {
 public:
  Stream(std::uint64_t seed, std::uint64_t id) : engine_(SplitMix64(seed ^ SplitMix64(id + 1))) {}
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 2.0 * 3.14159265358979323846 * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace thermocal::chamber::internal
