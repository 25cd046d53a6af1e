#pragma once
/// \file profile.h
/// \brief Thermal chamber profiles: a start temperature and a list of soak and ramp steps.
///
/// JSON format (documented in docs/simulator.md):
/// \code{.json}
/// {"format": "thermocal.profile", "version": 1, "name": "standard",
///  "start_c": 25.0,
///  "steps": [{"soak": 30}, {"ramp": -40, "rate_c_per_min": 1.0}, {"soak": 60}]}
/// \endcode
/// `{"soak": duration_min}` holds the setpoint; `{"ramp": to_c, "rate_c_per_min": r}` moves it
/// linearly to `to_c` at |r| °C/min (the sign of the rate is ignored; the direction comes from
/// `to_c`). The setpoint is piecewise linear in time.
///
/// Orientation (docs/simulator.md): `{"turn": ATTITUDE, "turn_s": s}` turns the unit to ATTITUDE
/// in s seconds (s > 0) while the setpoint holds; the unit then stays there (the next steps are
/// its dwell) until the next turn. The optional top-level `"start_attitude": ATTITUDE` is the
/// attitude at t = 0 (default: the reference pose, sensor z up). ATTITUDE is either
/// `{"up": [x, y, z]}`, the direction in sensor axes that points up (away from the Earth: the
/// accelerometer reads +g along it; the smallest rotation from the reference pose that gets
/// there), or `{"rotation_deg": [rx, ry, rz]}`, the rotation vector (axis times angle, degrees)
/// of the unit from the reference pose, in the reference frame (x, y horizontal, z up).
/// `{"positions": [ATTITUDE, ...] | N, "dwell_min": d, "turn_s": s[, "seed": k]}` is a
/// multi-position soak, expanded when read into a turn of s seconds and a soak of d minutes per
/// position; N asks for N directions spread over the sphere (Fibonacci lattice), turned as a whole
/// by a random rotation from `seed` (docs/simulator.md).
///
/// Rate table (a single-axis table with a vertical axis inside the chamber; docs/simulator.md):
/// `{"spin_dps": r, "dwell_s": h, "spin_s": a}` spins the unit about the vertical at r deg/s
/// (positive counterclockwise seen from above), reached from rest in a s, held for h s and back
/// to rest in a s (ramps (1 - cos)/2: smooth); the unit is at the table's centre (no centripetal
/// acceleration), so its up direction, and the accelerometers, do not change, and the gyros read
/// the body rate r Up(). `{"rates": [{"axis": "+x", "rate_dps": r, "dwell_s": h}, ...] |
/// {"axes": ["+x", ...], "rates_dps": [r, ...], "dwell_s": h}, "spin_s": a, "turn_s": s
/// [, "rest_s": q]}` is a rate-table session at the current setpoint, expanded when read: per
/// entry (the compact form: every axis with every rate) a turn of s seconds to the mounting
/// with that sensor axis up (only when the unit is not mounted so already), a spin at r about
/// it and q s at rest (a soak, q > 0) after it.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace thermocal::chamber {

class JsonField;

inline constexpr std::string_view kProfileFormat = "thermocal.profile";
inline constexpr int kProfileVersion = 1;
/// The longest step: a year. Longer steps are refused (the simulator samples every step, and a
/// duration is a count of samples).
inline constexpr double kMaxStepMinutes = 366.0 * 24.0 * 60.0;

/// The unit's attitude: the rotation R of the unit from the reference pose (sensor z up). R's
/// columns are the sensor axes in the reference frame (x, y horizontal, z up), so a vector v in
/// sensor axes is R v in the reference frame. At rest the accelerometer triad reads the specific
/// force g R^T e_z: g times Up().
struct Attitude {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  /// The reference frame's up direction in sensor axes (unit vector).
  Eigen::Vector3d Up() const { return rotation.transpose().col(2); }
  /// The smallest rotation from the reference pose with Up() = up / |up| (|up| > 0); upside down
  /// (up = -z) turns about the sensor x axis.
  static Attitude FromUp(const Eigen::Vector3d& up);
  /// R = exp([r]x) for the rotation vector r [deg] (axis times angle).
  static Attitude FromRotationDeg(const Eigen::Vector3d& rotation_deg);
};

struct ProfileStep {
  enum class Kind { kSoak, kRamp, kTurn, kSpin };
  Kind kind = Kind::kSoak;
  double duration_s = 0.0;      ///< soak: given; ramp: |to_c - from_c| / rate; turn: turn_s
  double to_c = 0.0;            ///< setpoint at the end of the step
  double rate_c_per_min = 0.0;  ///< ramp rate magnitude (0 for soaks and turns)
  Attitude attitude;            ///< turn: the attitude at the end of the turn
  double spin_rate_dps = 0.0;   ///< spin: the table rate about the vertical [deg/s], signed
  double spin_ramp_s = 0.0;     ///< spin: spin-up (and spin-down) time [s]; duration 2 a + h

  /// Spin: the angle turned about the vertical [rad] and its rate [rad/s] at tau s into the step.
  void SpinAngle(double tau_s, double* angle_rad, double* rate_rad_s) const;
};

struct Profile {
  std::string name;    ///< "name" field, else the file stem
  std::string source;  ///< file path (or label) it was parsed from
  double start_c = 25.0;
  Attitude start_attitude;  ///< attitude at t = 0
  std::vector<ProfileStep> steps;

  double duration_s() const;
  /// Chamber setpoint at time t (clamped to [0, duration]); it holds during a turn.
  double SetpointAt(double t_s) const;
  /// Knots (time, setpoint) of the piecewise-linear setpoint: t = 0, then the end of every step.
  void Knots(std::vector<double>* time_s, std::vector<double>* temp_c) const;
  /// True when the unit ever leaves the reference pose (a turn or a start attitude).
  bool HasAttitudeChanges() const;
  /// Attitude at time t and the body angular rate there [rad/s, sensor axes]. A turn from R0 to
  /// R1 = R0 exp(phi [n]x) (n, phi: axis and angle of R0^T R1, in sensor axes) follows
  /// R(t) = R0 exp(s(t) phi [n]x) with s = (1 - cos(pi u)) / 2, u = (t - t_start) / turn_s: it
  /// starts and stops smoothly, at the body rate omega = n phi ds/dt = n phi pi / (2 turn_s)
  /// sin(pi u) (about the sensor's own origin: no linear acceleration). A spin turns R about the
  /// vertical: R(t) = Rz(theta(t)) R0, body rate theta'(t) Up() (ProfileStep::SpinAngle).
  Attitude AttitudeAt(double t_s, Eigen::Vector3d* body_rate_rad_s = nullptr) const;
};

/// Parses profile JSON text. `source` names the file in InputError messages
/// ("file:LINE:COL: /steps/2/rate_c_per_min: ...").
Profile ParseProfile(std::string_view json_text, const std::string& source);
Profile ParseProfile(const JsonField& root);
/// Reads and parses a profile file. Throws InputError naming the file.
Profile LoadProfile(const std::string& path);
/// The profile as a profile document (parses back to the same steps).
nlohmann::json ToJson(const Profile& p);

}  // namespace thermocal::chamber
