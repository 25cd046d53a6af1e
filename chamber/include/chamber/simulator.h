#pragma once
/// \file simulator.h
/// \brief Chamber-run simulator: a profile and a sensor description in, a canonical log and the
/// truth out.
///
/// ## Physics (docs/simulator.md)
/// The chamber setpoint S(t) (profile.h) drives a chain of first-order nodes
/// (thermal_chain.h): chamber air → case → die → structure, with time constants from the sensor
/// description; a node with tau = 0 is absent (it follows its upstream node instantly). The
/// self-heating q enters at the die position: die, structure sit q above the case at steady state.
/// - `chamber_temp_c` = air node (+ chamber thermometer noise, quantisation),
/// - `case_temp_c`    = case node (+ case thermometer noise, quantisation),
/// - `sensor_temp_c`  = DIE node (+ die thermometer noise, then quantisation),
/// - each channel's offset depends on the STRUCTURE temperature T_s (last node) and its rate:
/// \f[
///   y(t) = \sum_j c_j (T_s - T_{ref})^j + \sum_b A_b e^{-(T_s - \mu_b)^2 / (2\sigma_b^2)}
///        + \Big(\sum_j r_j (T_s - T_{ref})^j\Big)\,\dot T_s + y_{on} + d\,t + n(t) + \text{spikes}
/// \f]
/// so the die thermometer leads the offset during ramps (a lag, i.e. a temperature-dependent dT/dt
/// effect) and the case/chamber lead it further. Noise n ~ N(0, σ²) per sample; a spike with
/// probability p per sample adds ±(amplitude_sigma·σ).
///
/// Attitude (profile.h: turns and a start attitude): the descriptions state the accelerometer
/// offsets in the reference pose, sensor z up, with standard gravity g in accel_z's c_0. In
/// attitude R the accelerometers read y + g (R^T e_z - e_z) (gravity moves between the axes; the
/// offsets stay), the gyros y + omega (the body rate of a turn, about the sensor's own origin).
/// The Earth's rate is not simulated. Gyro g-sensitivity (optional, `gyro_g_sensitivity`: a
/// 3 × 3 matrix G [rad/s per g], rows the gyro axes, columns the specific force's direction in
/// the sensor frame) adds G (Rᵀe_z − e_z) to the gyros in attitude R: like the accelerometers'
/// gravity, the gyro offsets of the description are stated in the reference pose, so their
/// zero-g offset is y − G e_z (the truth's gyro_g_sensitivity block), and a run that never turns
/// is the same with or without G.
///
/// Accelerometer triad errors (optional, default none; docs/simulator.md): a relative scale-factor
/// error δM_i(T_s) per accelerometer channel (`scale_error_coefficients`, monomials in
/// T_s − T_ref like the offsets) and three non-orthogonality angles θ_xy, θ_xz, θ_yz(T_s) of the
/// sensitive axes (`accelerometer_axes`). The sensitive axes in the orthonormal sensor frame are
/// u_z = e_z, u_y = (0, cos θ_yz, sin θ_yz), u_x = (√(1 − sin²θ_xy − sin²θ_xz), sin θ_xy,
/// sin θ_xz): z is the frame's z, y leans towards z by θ_yz, x towards y and z by θ_xy, θ_xz (the
/// angle between two axes is 90° − θ to first order). In attitude R accelerometer i reads
/// y_i − g δ_i3 + (1 + δM_i) g u_i·Rᵀe_z: raw = M(T)(g Up) + b(T), M = diag(1 + δM) U (U's rows
/// the u_i), b the offsets without gravity. The triad calibration's K(T) = M(T)⁻¹ is
/// upper-triangular (thermal_models/triad_model.h's convention), and the truth holds it. Without
/// triad errors the outputs are bit-identical to those of a description that predates them.
///
/// Gyro scale factors and misalignment (optional, default none; docs/simulator.md): a relative
/// scale-factor error δM_i(T_s) per gyro channel (`scale_error_coefficients`) and six
/// misalignment angles θ_ij(T_s), i ≠ j (`gyro_axes`: axis i leans towards axis j by θ_ij). The
/// sensitive axes are u_i = (e_i + Σ_j θ_ij e_j) / |…| and gyro i reads
/// y_i + (1 + δM_i) u_i·ω + (g-sensitivity): gyro = S(T) ω + b, S = diag(1 + δM) U (U's rows the
/// u_i), the full 3 × 3 a rate table about known axes observes (thermal_models/gyro_rate_fit.h);
/// the truth's gyro_scale block holds S on the grid. Without them the outputs are bit-identical.
///
/// ## Sensor description JSON ("format": "thermocal.sensor", "version": 1)
/// See docs/simulator.md and data/sensors/consumer-mems.json.
///
/// Random numbers: std::mt19937_64 seeded from `seed` (one derived stream per column, so a
/// channel's noise does not depend on which other channels exist); normals by Box–Muller on 53-bit
/// uniforms, so runs are reproducible across standard libraries.

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/log.h"
#include "chamber/profile.h"
#include "thermal_models/thermal_chain.h"

namespace thermocal::chamber {

class JsonField;

inline constexpr std::string_view kSensorFormat = "thermocal.sensor";
inline constexpr int kSensorVersion = 1;
inline constexpr double kStandardGravity = 9.80665;  ///< [m/s^2], the reference pose's gravity

/// Time constants of the chain [s]; 0 = node absent. Self-heating q [degC] at the die position.
struct ThermalSpec {
  double chamber_air_tau_s = 0.0;  ///< chamber air behind the setpoint
  double case_tau_s = 0.0;         ///< package/case behind the air
  double die_tau_s = 0.0;          ///< die (thermometer) behind the case
  double structure_tau_s = 0.0;    ///< sensing structure behind the die
  double self_heating_c = 0.0;
};

/// A thermometer: Gaussian noise then quantisation (round to the nearest multiple of the step).
struct ThermometerSpec {
  bool present = true;          ///< column written to the log
  double noise_c = 0.0;         ///< σ per sample [degC], >= 0
  double quantisation_c = 0.0;  ///< step [degC]; 0 = none
  double Apply(double true_c, double standard_normal) const;
};

struct GaussianBump {
  double amplitude = 0.0;  ///< channel units
  double centre_c = 0.0;
  double sigma_c = 1.0;  ///< > 0
};

/// A step of the offset in temperature: `height` added wherever T_s >= temperature_c (a defect,
/// e.g. a package stress released above some temperature; the simulator's fleet mode plants it).
struct OffsetStep {
  double temperature_c = 0.0;
  double height = 0.0;  ///< channel units
};

/// One sensor channel, in channel units (rad/s or m/s^2).
struct ChannelSpec {
  double reference_c = 25.0;  ///< T_ref of both polynomials
  std::vector<double>
      offset_coefficients;  ///< c_j, monomials in (T_s - T_ref); accel: gravity in c_0
  std::vector<double> rate_coefficients;  ///< r_j [units per degC/s], monomials in (T_s - T_ref)
  std::vector<GaussianBump> bumps;
  std::vector<OffsetStep> steps;       ///< offset steps in temperature (none in a normal unit)
  double turn_on_offset = 0.0;         ///< y_on, constant for this run
  double noise_sigma = 0.0;            ///< σ per output sample, >= 0
  double spike_probability = 0.0;      ///< per sample, in [0, 1]
  double spike_amplitude_sigma = 0.0;  ///< spike size in units of σ
  double drift_per_hour = 0.0;         ///< d·3600, linear drift in time [units per hour]
  /// Accelerometers only: relative scale-factor error δM, monomials in (T_s - T_ref) [-]
  std::vector<double> scale_error_coefficients;

  /// Temperature part: polynomial + bumps + steps (no turn-on, no drift).
  double TemperatureOffset(double temp_c) const;
  /// The dT/dt coefficient at temperature T [units per degC/s].
  double RateCoefficient(double temp_c) const;
  /// Noise-free output at structure temperature T, rate dT/dt [degC/s], time t [s].
  double NoiseFree(double temp_c, double rate_c_per_s, double t_s) const;
  /// Steady-state offset of this run: TemperatureOffset + turn_on_offset (drift excluded).
  double SteadyStateOffset(double temp_c) const {
    return TemperatureOffset(temp_c) + turn_on_offset;
  }
  /// δM at temperature T [-] (0 without scale_error_coefficients).
  double ScaleError(double temp_c) const;
};

/// Non-orthogonality of the accelerometers' sensitive axes against temperature (see the file
/// comment for the geometry): monomials in (T_s - reference_c) [rad].
struct AccelAxesSpec {
  double reference_c = 25.0;
  std::vector<double> xy_rad, xz_rad, yz_rad;
  bool empty() const { return xy_rad.empty() && xz_rad.empty() && yz_rad.empty(); }
  /// θ_xy, θ_xz, θ_yz at T [rad].
  Eigen::Vector3d Angles(double temp_c) const;
};

/// Misalignment of the gyros' sensitive axes against temperature: θ_ij, monomials in
/// (T_s - reference_c) [rad], in the order xy, xz, yx, yz, zx, zy (kGyroAxisPairs).
struct GyroAxesSpec {
  double reference_c = 25.0;
  std::array<std::vector<double>, 6> misalignment_rad;
  bool empty() const {
    for (const auto& m : misalignment_rad)
      if (!m.empty()) return false;
    return true;
  }
  /// θ as a matrix (zero diagonal) at T [rad]: row i, column j = θ_ij.
  Eigen::Matrix3d Angles(double temp_c) const;
};
/// Names and (row, column) of GyroAxesSpec::misalignment_rad.
inline constexpr std::array<const char*, 6> kGyroAxisPairNames = {"xy", "xz", "yx",
                                                                  "yz", "zx", "zy"};
inline constexpr std::array<std::array<int, 2>, 6> kGyroAxisPairs = {
    {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}}};

struct SensorDescription {
  std::string name;    ///< "name" field, else the file stem
  std::string source;  ///< file it came from
  ThermalSpec thermal;
  ThermometerSpec sensor_thermometer;   ///< die thermometer -> sensor_temp_c
  ThermometerSpec case_thermometer;     ///< -> case_temp_c
  ThermometerSpec chamber_thermometer;  ///< -> chamber_temp_c
  std::array<std::optional<ChannelSpec>, kNumSensorChannels> channels;  ///< gyro x,y,z, accel x,y,z
  AccelAxesSpec accel_axes;  ///< non-orthogonality (empty: orthogonal axes)
  /// Gyro g-sensitivity G [rad/s per g] (zero: none; the file comment).
  Eigen::Matrix3d gyro_g_sensitivity = Eigen::Matrix3d::Zero();

  bool HasGyroGSensitivity() const { return !gyro_g_sensitivity.isZero(0.0); }
  GyroAxesSpec gyro_axes;  ///< misalignment of the gyros (empty: none)
  /// True when a gyro has a scale-factor error or the gyro axes are misaligned (the parser then
  /// requires all three gyro channels).
  bool HasGyroScaleErrors() const;
  /// S(T) = diag(1 + δM(T)) U(T): gyro = S ω + b (the file comment) at structure temperature T.
  Eigen::Matrix3d GyroScaleMatrix(double temp_c) const;

  /// True when any accelerometer has a scale-factor error or the axes are not orthogonal (the
  /// parser then requires all three accelerometer channels).
  bool HasAccelTriadErrors() const;
  /// M(T) = diag(1 + δM(T)) U(T): raw = M (g Up) + b (the file comment) at structure temperature T.
  Eigen::Matrix3d AccelAxesMatrix(double temp_c) const;
  /// The true triad calibration at T: K = M⁻¹ (upper-triangular) ...
  Eigen::Matrix3d AccelTriadK(double temp_c) const;
  /// ... and b(T): the accelerometers' steady-state offsets without gravity [m/s^2].
  Eigen::Vector3d AccelTriadOffset(double temp_c) const;
};

/// Parses sensor JSON text; InputError naming `source` and the offending field.
SensorDescription ParseSensor(std::string_view json_text, const std::string& source);
SensorDescription ParseSensor(const JsonField& root);
/// Reads and parses a sensor description file.
SensorDescription LoadSensor(const std::string& path);
/// The description as a sensor document (parses back to the same description).
nlohmann::json ToJson(const SensorDescription& s);

struct SimulationOptions {
  double rate_hz = 1.0;  ///< output sample rate, > 0
  std::uint64_t seed = 1;
  double truth_grid_step_c = 0.5;     ///< spacing of the truth curves, > 0
  models::ThermalChainOptions chain;  ///< integrator options (sensitivities ignored)
  bool IsValid(std::string* why) const;
};

/// Everything the simulator knows, for tests and the truth file.
struct SimulationResult {
  ChamberLog log;  ///< the canonical log (with metadata: sensor, profile, seed, rate_hz)
  // Noise-free per-sample truth:
  std::vector<double> setpoint_c, chamber_air_c, case_c, die_c, structure_c;
  std::vector<double> structure_rate_c_per_s;                      ///< dT_s/dt from the chain RHS
  std::array<std::vector<double>, kNumSensorChannels> noise_free;  ///< empty for absent channels
  std::array<std::size_t, kNumSensorChannels> spikes{};            ///< spikes injected per channel
  models::ThermalChainSummary chain_summary;
  nlohmann::json truth;  ///< the truth JSON ("format": "thermocal.truth", "version": 1)
};

/// Runs the simulation. Throws std::invalid_argument for invalid options, InputError for a
/// profile/sensor that cannot be simulated, SundialsError if the integration fails.
SimulationResult Simulate(const Profile& profile, const SensorDescription& sensor,
                          const SimulationOptions& options);

}  // namespace thermocal::chamber
