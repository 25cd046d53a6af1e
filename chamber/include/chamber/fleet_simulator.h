#pragma once
/// \file fleet_simulator.h
/// \brief A fleet of simulated units of one sensor type: the type's description as the mean of a
/// population, unit-to-unit variation of every coefficient, and a few units with planted defects
/// (docs/simulator.md, "Fleets"). Each unit is a SensorDescription for Simulate() (simulator.h).
///
/// ## Population
/// For every channel of the type, unit u's coefficients are drawn independently (Gaussian):
///   c_j^u = c_j + s_j |c̃_j| n,   r_j^u = r_j + s_rate |r_j| n,   A_b^u = A_b + s_bump |A_b| n,
///   y_on^u = y_on + s_turn_on |y_on| n,
/// with n ~ N(0, 1) (a fresh draw for every coefficient), c̃_j = c_j except for accel_z's c_0,
/// where c̃_0 = c_0 − g (its offset without standard gravity), and the relative spreads s_j of
/// FleetSpread: s_0 = offset, s_1 = slope, s_j = curvature for j >= 2. A zero coefficient stays
/// zero. The thermal chain, thermometers, noise and spikes are the type's.
///
/// The curve spread of a channel at T (used to size the defects) is the standard deviation of the
/// unit's steady-state offset there:
///   σ_curve(T)² = Σ_j (s_j c̃_j (T − T_ref)^j)² + Σ_b (s_bump A_b g_b(T))² + (s_turn_on y_on)².
///
/// ## Defects (FleetDefects)
/// `defects` units (distinct, drawn at random; never more than the fleet) get one defect each on
/// one channel (drawn at random among the present channels), the kinds in turn bump, rate, step:
/// - bump: a Gaussian bump of amplitude ±bump_sigmas·σ_curve(μ) and width bump_width_c at μ;
/// - rate: the dT/dt coefficients r_j multiplied by rate_factor (only channels with r_0 != 0);
/// - step: an offset step of ±step_sigmas·σ_curve(T_0) for T >= T_0;
/// μ and T_0 uniform in the middle half of the profile's setpoint range. The truth of the unit
/// says which defect, on which channel, with which parameters (FleetUnit::defect_json).
///
/// Random numbers: chamber/src/random_stream.h streams from `seed` (one for the population, one
/// for the defects), so a seed gives the same fleet on every platform; unit i's run seed is
/// derived from `seed` and i (FleetUnit::seed).

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"

namespace thermocal::chamber {

/// Relative unit-to-unit spreads (standard deviations as fractions of the coefficient), >= 0.
struct FleetSpread {
  double offset = 0.3;     ///< c_0 (accel_z: without gravity)
  double slope = 0.2;      ///< c_1
  double curvature = 0.2;  ///< c_j, j >= 2
  double rate = 0.15;      ///< dT/dt coefficients r_j
  double bump = 0.2;       ///< bump amplitudes of the type
  double turn_on = 0.5;    ///< turn-on offset
  bool IsValid(std::string* why) const;
};

/// Sizes of the planted defects.
struct FleetDefects {
  double bump_sigmas = 10.0;  ///< bump amplitude in curve spreads σ_curve(μ)
  double bump_width_c = 5.0;  ///< bump sigma [degC]
  double rate_factor = 5.0;   ///< r_j multiplied by this
  double step_sigmas = 25.0;  ///< step height in curve spreads σ_curve(T_0)
  bool IsValid(std::string* why) const;
};

enum class DefectKind { kNone, kBump, kRate, kStep };
std::string_view ToString(DefectKind k);  ///< "none", "bump", "rate", "step"

struct FleetOptions {
  std::size_t units = 8;    ///< 1..10000
  std::size_t defects = 0;  ///< units with a planted defect, <= units
  std::uint64_t seed = 1;
  FleetSpread spread;
  FleetDefects defect;
  bool IsValid(std::string* why) const;
};

struct FleetUnit {
  std::string name;        ///< "unit-01", ... (zero-padded to the fleet's size, at least 2 digits)
  std::size_t index = 0;   ///< 0-based
  std::uint64_t seed = 0;  ///< its run's SimulationOptions::seed
  SensorDescription sensor;  ///< the unit's drawn description (defect included)
  DefectKind defect = DefectKind::kNone;
  std::optional<Column> defect_channel;
  nlohmann::json defect_json;  ///< null, or {"kind", "channel", and the defect's parameters}
};

/// The steady-state spread σ_curve(T) of a channel of the type (see the file comment).
double CurveSpread(const ChannelSpec& type_channel, Column channel, const FleetSpread& spread,
                   double temp_c);

/// Draws the fleet. `profile` gives the setpoint range the defects are placed in. Throws
/// std::invalid_argument for invalid options, InputError when a rate defect is asked for and no
/// channel of the type has a dT/dt coefficient.
std::vector<FleetUnit> DrawFleet(const SensorDescription& type, const Profile& profile,
                                 const FleetOptions& options);

/// The "fleet" object of a unit's truth: fleet seed and size, spreads, the unit's index, its drawn
/// coefficients are in the truth's channels already; "defect" null or its description.
nlohmann::json FleetTruth(const FleetUnit& unit, const FleetOptions& options);

}  // namespace thermocal::chamber
