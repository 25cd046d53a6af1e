#include "chamber/fleet_simulator.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "chamber/input_error.h"
#include "random_stream.h"

namespace thermocal::chamber {
namespace {

using internal::SplitMix64;
using internal::Stream;

// Stream ids of the fleet's random numbers.
constexpr std::uint64_t kPopulationStream = 100, kDefectStream = 101;

// The coefficient's magnitude its spread is relative to (accel_z's c_0 without gravity).
double SpreadBase(const std::vector<double>& c, std::size_t j, Column channel) {
  const double v = c[j];
  return std::abs(j == 0 && channel == Column::kAccelZ ? v - kStandardGravity : v);
}

double OrderSpread(const FleetSpread& s, std::size_t j) {
  return j == 0 ? s.offset : j == 1 ? s.slope : s.curvature;
}

ChannelSpec DrawChannel(const ChannelSpec& t, Column channel, const FleetSpread& s, Stream* rng) {
  ChannelSpec c = t;
  for (std::size_t j = 0; j < c.offset_coefficients.size(); ++j)
    c.offset_coefficients[j] +=
        OrderSpread(s, j) * SpreadBase(t.offset_coefficients, j, channel) * rng->Normal();
  for (double& r : c.rate_coefficients) r += s.rate * std::abs(r) * rng->Normal();
  for (GaussianBump& b : c.bumps) b.amplitude += s.bump * std::abs(b.amplitude) * rng->Normal();
  c.turn_on_offset += s.turn_on * std::abs(t.turn_on_offset) * rng->Normal();
  return c;
}

// The present channels (with r_0 != 0 when `rate` is asked for).
std::vector<int> Candidates(const SensorDescription& type, bool rate) {
  std::vector<int> out;
  for (int ch = 0; ch < kNumSensorChannels; ++ch) {
    const auto& c = type.channels[static_cast<std::size_t>(ch)];
    if (!c) continue;
    if (rate && (c->rate_coefficients.empty() || c->rate_coefficients[0] == 0.0)) continue;
    out.push_back(ch);
  }
  return out;
}

// Plants a defect of `kind` into `u` (its channel drawn from `rng`).
void Plant(DefectKind kind, const SensorDescription& type, const FleetOptions& o, double lo_c,
           double hi_c, Stream* rng, FleetUnit* u) {
  const std::vector<int> pick = Candidates(type, kind == DefectKind::kRate);
  if (pick.empty())
    throw InputError(type.source, "a dT/dt defect needs a channel with rate_coefficients[0] != 0");
  const int ch =
      pick[std::min(pick.size() - 1,
                    static_cast<std::size_t>(rng->Uniform() * static_cast<double>(pick.size())))];
  const Column column = SensorChannel(ch);
  const ChannelSpec& t = *type.channels[static_cast<std::size_t>(ch)];
  ChannelSpec& c = *u->sensor.channels[static_cast<std::size_t>(ch)];
  const double where = lo_c + (0.25 + 0.5 * rng->Uniform()) * (hi_c - lo_c);
  const double sign = rng->Uniform() < 0.5 ? -1.0 : 1.0;
  nlohmann::json j = {{"kind", ToString(kind)}, {"channel", ColumnName(column)}};
  if (kind == DefectKind::kBump) {
    const double a = sign * o.defect.bump_sigmas * CurveSpread(t, column, o.spread, where);
    c.bumps.push_back({a, where, o.defect.bump_width_c});
    j.update({{"amplitude", a}, {"centre_c", where}, {"sigma_c", o.defect.bump_width_c}});
  } else if (kind == DefectKind::kRate) {
    for (double& r : c.rate_coefficients) r *= o.defect.rate_factor;
    j.update({{"rate_factor", o.defect.rate_factor}, {"rate_coefficients", c.rate_coefficients}});
  } else {
    const double h = sign * o.defect.step_sigmas * CurveSpread(t, column, o.spread, where);
    c.steps.push_back({where, h});
    j.update({{"temperature_c", where}, {"height", h}});
  }
  u->defect = kind;
  u->defect_channel = column;
  u->defect_json = j;
}

}  // namespace

std::string_view ToString(DefectKind k) {
  switch (k) {
    case DefectKind::kBump:
      return "bump";
    case DefectKind::kRate:
      return "rate";
    case DefectKind::kStep:
      return "step";
    case DefectKind::kNone:
      break;
  }
  return "none";
}

bool FleetSpread::IsValid(std::string* why) const {
  for (const auto& [name, v] :
       {std::pair{"offset", offset}, std::pair{"slope", slope}, std::pair{"curvature", curvature},
        std::pair{"rate", rate}, std::pair{"bump", bump}, std::pair{"turn_on", turn_on}})
    if (!(std::isfinite(v) && v >= 0.0 && v <= 10.0))
      return *why = fmt::format("spread {} = {} must be in [0, 10]", name, v), false;
  return true;
}

bool FleetDefects::IsValid(std::string* why) const {
  if (!(std::isfinite(bump_sigmas) && std::isfinite(step_sigmas) && bump_sigmas >= 0.0 &&
        step_sigmas >= 0.0))
    return *why = "defect sizes must be finite and >= 0", false;
  if (!(bump_width_c > 0.0 && bump_width_c <= 100.0))
    return *why = fmt::format("bump_width_c = {} must be in (0, 100]", bump_width_c), false;
  if (!(std::isfinite(rate_factor)))
    return *why = fmt::format("rate_factor = {} must be finite", rate_factor), false;
  return true;
}

bool FleetOptions::IsValid(std::string* why) const {
  if (units < 1 || units > 10000)
    return *why = fmt::format("--fleet {}: 1 to 10000 units", units), false;
  if (defects > units)
    return *why = fmt::format("--defects {}: more than the {} units", defects, units), false;
  return spread.IsValid(why) && defect.IsValid(why);
}

double CurveSpread(const ChannelSpec& t, Column channel, const FleetSpread& s, double temp_c) {
  double var = 0.0, power = 1.0;
  const double dt = temp_c - t.reference_c;
  for (std::size_t j = 0; j < t.offset_coefficients.size(); ++j, power *= dt) {
    const double v = OrderSpread(s, j) * SpreadBase(t.offset_coefficients, j, channel) * power;
    var += v * v;
  }
  for (const GaussianBump& b : t.bumps) {
    const double z = (temp_c - b.centre_c) / b.sigma_c;
    const double v = s.bump * b.amplitude * std::exp(-0.5 * z * z);
    var += v * v;
  }
  const double on = s.turn_on * t.turn_on_offset;
  return std::sqrt(var + on * on);
}

std::vector<FleetUnit> DrawFleet(const SensorDescription& type, const Profile& profile,
                                 const FleetOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("fleet: " + why);
  std::vector<double> knot_t, knot_c;
  profile.Knots(&knot_t, &knot_c);
  const auto [lo, hi] = std::minmax_element(knot_c.begin(), knot_c.end());
  const int width = std::max<int>(2, static_cast<int>(std::to_string(o.units).size()));
  Stream population(o.seed, kPopulationStream);
  std::vector<FleetUnit> fleet(o.units);
  for (std::size_t i = 0; i < o.units; ++i) {
    FleetUnit& u = fleet[i];
    u.index = i;
    u.name = fmt::format("unit-{:0{}}", i + 1, width);
    u.seed = SplitMix64(o.seed ^ SplitMix64(1000 + i));
    u.sensor = type;
    for (int ch = 0; ch < kNumSensorChannels; ++ch)
      if (const auto& t = type.channels[static_cast<std::size_t>(ch)])
        u.sensor.channels[static_cast<std::size_t>(ch)] =
            DrawChannel(*t, SensorChannel(ch), o.spread, &population);
  }
  // The defective units: the first `defects` of a random permutation (Fisher-Yates).
  Stream defects(o.seed, kDefectStream);
  std::vector<std::size_t> order(o.units);
  std::iota(order.begin(), order.end(), 0);
  for (std::size_t k = o.units; k > 1; --k)
    std::swap(order[k - 1],
              order[std::min(
                  k - 1, static_cast<std::size_t>(defects.Uniform() * static_cast<double>(k)))]);
  constexpr DefectKind kKinds[] = {DefectKind::kBump, DefectKind::kRate, DefectKind::kStep};
  for (std::size_t k = 0; k < o.defects; ++k)
    Plant(kKinds[k % 3], type, o, *lo, *hi, &defects, &fleet[order[k]]);
  return fleet;
}

nlohmann::json FleetTruth(const FleetUnit& u, const FleetOptions& o) {
  return {{"fleet_seed", o.seed},
          {"units", o.units},
          {"defects", o.defects},
          {"unit", u.name},
          {"index", u.index},
          {"run_seed", u.seed},
          {"spread",
           {{"offset", o.spread.offset},
            {"slope", o.spread.slope},
            {"curvature", o.spread.curvature},
            {"rate", o.spread.rate},
            {"bump", o.spread.bump},
            {"turn_on", o.spread.turn_on}}},
          {"defect", u.defect_json}};
}

}  // namespace thermocal::chamber
