#pragma once
// Synthetic chamber runs for the offset-fit tests: an exact piecewise-linear temperature profile
// (soaks and ramps), the offset from a known truth function, Gaussian white noise. The fitter gets
// the exact temperature and dT/dt, so these tests check the maths of fitting alone; the
// end-to-end tests (fit_cli_test) go through the simulator, smoothing and segmentation.
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <span>
#include <vector>

#include "thermal_models/offset_fit.h"

namespace thermocal::models::testing {

struct Step {
  bool soak = true;
  double minutes = 0;  // soak duration
  double to_c = 0;     // ramp target
  double rate_c_per_min = 0;
};

inline Step Soak(double minutes) { return {true, minutes, 0, 0}; }
inline Step Ramp(double to_c, double rate) { return {false, 0, to_c, rate}; }

/// offset(T, Tdot [degC/s], t)
using Truth = std::function<double(double, double, double)>;

struct SyntheticRun {
  std::vector<double> time_s, temp_c, dtdt_c_per_s, value;
  std::vector<RowSpan> spans;  // one per step
};

inline SyntheticRun Generate(double start_c, const std::vector<Step>& steps, double rate_hz,
                             const Truth& truth, double noise_sigma, std::uint64_t seed) {
  SyntheticRun r;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  double t0 = 0, temp0 = start_c;
  std::size_t row = 0;
  for (const Step& s : steps) {
    const double dur =
        s.soak ? 60.0 * s.minutes : 60.0 * std::abs(s.to_c - temp0) / s.rate_c_per_min;
    const double rate = s.soak ? 0.0 : (s.to_c > temp0 ? 1 : -1) * s.rate_c_per_min / 60.0;
    const std::size_t begin = row;
    const std::size_t ns = static_cast<std::size_t>(std::llround(dur * rate_hz));
    for (std::size_t k = 0; k < ns; ++k) {
      const double t = t0 + k / rate_hz;
      const double temp = temp0 + rate * (t - t0);
      r.time_s.push_back(t);
      r.temp_c.push_back(temp);
      r.dtdt_c_per_s.push_back(rate);
      r.value.push_back(truth(temp, rate, t) + noise_sigma * n01(rng));
      ++row;
    }
    Branch b = Branch::kSoak;
    if (!s.soak) b = rate > 0 ? Branch::kHeating : Branch::kCooling;
    r.spans.push_back({begin, row, b});
    t0 += dur;
    temp0 = s.soak ? temp0 : s.to_c;
  }
  return r;
}

inline FitData Reduce(const SyntheticRun& r, double window_s, std::span<const uint8_t> keep = {}) {
  ReductionOptions o;
  o.window_s = window_s;
  int seg = 0, blk = 0;
  std::vector<FitData> out;
  const std::vector<std::span<const double>> ch = {r.value};
  ReduceRows(r.time_s, r.temp_c, r.dtdt_c_per_s, ch, r.spans, keep, o, &seg, &blk, &out);
  return out[0];
}

/// A standard profile: 25 -> -20 at 1 degC/min, soak, -> 70 at 2 degC/min, soak, -> 25 at
/// 1 degC/min, with soaks at the ends (both branches, two rates).
inline std::vector<Step> ProfileA() {
  return {Soak(20), Ramp(-20, 1.0), Soak(30), Ramp(70, 2.0), Soak(30), Ramp(25, 1.0), Soak(20)};
}
/// Another profile: other rates and range.
inline std::vector<Step> ProfileB() {
  return {Soak(15), Ramp(60, 1.5), Soak(20), Ramp(-10, 0.5), Soak(20), Ramp(30, 3.0), Soak(15)};
}

}  // namespace thermocal::models::testing
