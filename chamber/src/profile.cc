#include "chamber/profile.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/text_encoding.h"
#include "thermal_models/check.h"

namespace thermocal::chamber {

namespace {
constexpr double kMinTempC = -100.0;  // the log reader's plausible range
constexpr double kMaxTempC = 200.0;

// {"up": [x, y, z]} or {"rotation_deg": [rx, ry, rz]}.
Attitude ParseAttitude(const JsonField& f) {
  f.ExpectObject();
  f.OnlyKeys({"up", "rotation_deg", "comment"});
  const bool up = f.Has("up"), rot = f.Has("rotation_deg");
  if (up == rot)
    f.Fail("needs exactly one of \"up\" ([x, y, z]) or \"rotation_deg\" ([rx, ry, rz])");
  const JsonField v = f[up ? "up" : "rotation_deg"];
  if (!v.IsArray() || v.Size() != 3) v.Fail("must hold 3 numbers");
  // Angles beyond a few turns are meaningless and their sines lose all precision.
  const double limit = up ? 1e12 : 3600.0;
  const Eigen::Vector3d e(v.At(0).NumberIn(-limit, limit), v.At(1).NumberIn(-limit, limit),
                          v.At(2).NumberIn(-limit, limit));
  if (up) {
    if (!(e.norm() > 1e-12)) v.Fail("must not be the zero vector");
    return Attitude::FromUp(e);
  }
  return Attitude::FromRotationDeg(e);
}

// N up directions spread evenly over the sphere (a Fibonacci lattice: equal-area bands in z,
// longitudes stepped by the golden angle), turned as a whole by a rotation drawn from `seed`
// (0: not turned). Portable: the rotation comes from mt19937_64's raw outputs, whose sequence
// the standard fixes, not from a distribution (those differ between standard libraries).
std::vector<Attitude> SpreadPositions(int n, std::uint64_t seed) {
  Eigen::Matrix3d turn = Eigen::Matrix3d::Identity();
  if (seed != 0) {
    std::mt19937_64 rng(seed);
    auto uniform = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
    // A uniformly distributed rotation (Shoemake's unit quaternion from three uniforms).
    const double u1 = uniform(), u2 = 2 * std::numbers::pi * uniform(),
                 u3 = 2 * std::numbers::pi * uniform();
    const Eigen::Quaterniond q(std::sqrt(u1) * std::cos(u3), std::sqrt(1 - u1) * std::sin(u2),
                               std::sqrt(1 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3));
    turn = q.normalized().toRotationMatrix();
  }
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  std::vector<Attitude> out;
  for (int k = 0; k < n; ++k) {
    const double z = 1.0 - (2.0 * k + 1.0) / n, r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d up(r * std::cos(golden * k), r * std::sin(golden * k), z);
    out.push_back(Attitude::FromUp(turn * up));
  }
  return out;
}

// {"positions": [ATTITUDE, ...] | N, "dwell_min": d, "turn_s": s[, "seed": k]}: for each
// position a turn of s seconds to it, then d minutes there (the setpoint holds).
void AppendPositions(const JsonField& f, double setpoint_c, std::vector<ProfileStep>* steps) {
  f.OnlyKeys({"positions", "dwell_min", "turn_s", "seed", "comment"});
  const JsonField list = f["positions"];
  std::vector<Attitude> attitudes;
  if (list.IsArray()) {
    if (list.Size() == 0) list.Fail("must hold at least one attitude");
    for (std::size_t i = 0; i < list.Size(); ++i) attitudes.push_back(ParseAttitude(list.At(i)));
    if (f.Has("seed")) f["seed"].Fail("applies to a number of positions, not to a list");
  } else {
    const int n = static_cast<int>(list.Int(1, 1000));
    const std::uint64_t seed = f.Has("seed") ? static_cast<std::uint64_t>(f["seed"].Int(0)) : 0;
    attitudes = SpreadPositions(n, seed);
  }
  const double dwell_min = f["dwell_min"].NumberIn(0.0, kMaxStepMinutes);
  if (!(dwell_min > 0.0)) f["dwell_min"].Fail("a position must last > 0 minutes");
  const double turn_s = f["turn_s"].NumberIn(1e-3, 86400.0);
  for (const Attitude& a : attitudes) {
    ProfileStep turn;
    turn.kind = ProfileStep::Kind::kTurn;
    turn.attitude = a;
    turn.duration_s = turn_s;
    turn.to_c = setpoint_c;
    steps->push_back(turn);
    ProfileStep dwell;
    dwell.kind = ProfileStep::Kind::kSoak;
    dwell.duration_s = dwell_min * 60.0;
    dwell.to_c = setpoint_c;
    steps->push_back(dwell);
  }
}

// "+x", "-y", ...: the unit vector of that sensor axis.
Eigen::Vector3d ParseAxis(const JsonField& f) {
  const std::string a = f.String();
  if (a.size() == 2 && (a[0] == '+' || a[0] == '-') && a[1] >= 'x' && a[1] <= 'z') {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[a[1] - 'x'] = a[0] == '+' ? 1.0 : -1.0;
    return e;
  }
  f.Fail("must be a sensor axis: \"+x\", \"-x\", \"+y\", \"-y\", \"+z\" or \"-z\"");
}

constexpr double kMaxSpinDps = 20000.0;  // far beyond any rate table (and any MEMS gyro's range)

ProfileStep SpinStep(double rate_dps, double dwell_s, double spin_s, double setpoint_c) {
  ProfileStep s;
  s.kind = ProfileStep::Kind::kSpin;
  s.spin_rate_dps = rate_dps;
  s.spin_ramp_s = spin_s;
  s.duration_s = 2.0 * spin_s + dwell_s;
  s.to_c = setpoint_c;
  return s;
}

// {"spin_dps": r, "dwell_s": h, "spin_s": a}: one spin about the vertical in the current mount.
ProfileStep ParseSpin(const JsonField& f, double setpoint_c) {
  f.OnlyKeys({"spin_dps", "dwell_s", "spin_s", "comment"});
  const double r = f["spin_dps"].NumberIn(-kMaxSpinDps, kMaxSpinDps);
  if (r == 0.0) f["spin_dps"].Fail("a spin needs a non-zero rate (use a soak)");
  const double h = f["dwell_s"].NumberIn(0.0, kMaxStepMinutes * 60.0);
  if (!(h > 0.0)) f["dwell_s"].Fail("a spin's constant rate must last > 0 s");
  return SpinStep(r, h, f["spin_s"].NumberIn(1e-3, 86400.0), setpoint_c);
}

// {"rates": [{"axis", "rate_dps", "dwell_s"}, ...] | {"axes", "rates_dps", "dwell_s"},
//  "spin_s": a, "turn_s": s[, "rest_s": q]}: per entry a turn to the mount with that axis up
// (when not mounted so already), a spin, and a rest.
void AppendRates(const JsonField& f, double setpoint_c, const Attitude& start,
                 std::vector<ProfileStep>* steps) {
  f.OnlyKeys({"rates", "spin_s", "turn_s", "rest_s", "comment"});
  struct Entry {
    Eigen::Vector3d axis;
    double rate_dps, dwell_s;
  };
  std::vector<Entry> entries;
  const JsonField list = f["rates"];
  auto rate_of = [](const JsonField& v) {
    const double r = v.NumberIn(-kMaxSpinDps, kMaxSpinDps);
    if (r == 0.0) v.Fail("a rate step needs a non-zero rate");
    return r;
  };
  auto dwell_of = [](const JsonField& v) {
    const double h = v.NumberIn(0.0, kMaxStepMinutes * 60.0);
    if (!(h > 0.0)) v.Fail("the constant rate must last > 0 s");
    return h;
  };
  if (list.IsArray()) {
    if (list.Size() == 0) list.Fail("must hold at least one rate step");
    for (std::size_t i = 0; i < list.Size(); ++i) {
      const JsonField e = list.At(i);
      e.ExpectObject();
      e.OnlyKeys({"axis", "rate_dps", "dwell_s", "comment"});
      entries.push_back({ParseAxis(e["axis"]), rate_of(e["rate_dps"]), dwell_of(e["dwell_s"])});
    }
  } else {
    list.ExpectObject();
    list.OnlyKeys({"axes", "rates_dps", "dwell_s", "comment"});
    const JsonField axes = list["axes"], rates = list["rates_dps"];
    if (!axes.IsArray() || axes.Size() == 0) axes.Fail("must hold at least one axis");
    if (!rates.IsArray() || rates.Size() == 0) rates.Fail("must hold at least one rate");
    const double h = dwell_of(list["dwell_s"]);
    for (std::size_t i = 0; i < axes.Size(); ++i)
      for (std::size_t j = 0; j < rates.Size(); ++j)
        entries.push_back({ParseAxis(axes.At(i)), rate_of(rates.At(j)), h});
  }
  const double spin_s = f["spin_s"].NumberIn(1e-3, 86400.0);
  const double turn_s = f["turn_s"].NumberIn(1e-3, 86400.0);
  double rest_s = 0.0;
  if (const auto q = f.Find("rest_s")) rest_s = q->NumberIn(0.0, kMaxStepMinutes * 60.0);
  Eigen::Vector3d up = start.Up();
  for (const Entry& e : entries) {
    if ((up - e.axis).norm() > 1e-9) {
      ProfileStep turn;
      turn.kind = ProfileStep::Kind::kTurn;
      turn.attitude = Attitude::FromUp(e.axis);
      turn.duration_s = turn_s;
      turn.to_c = setpoint_c;
      steps->push_back(turn);
      up = e.axis;
    }
    steps->push_back(SpinStep(e.rate_dps, e.dwell_s, spin_s, setpoint_c));
    if (rest_s > 0.0) {
      ProfileStep rest;
      rest.kind = ProfileStep::Kind::kSoak;
      rest.duration_s = rest_s;
      rest.to_c = setpoint_c;
      steps->push_back(rest);
    }
  }
}

// The attitude at the end of the steps so far (the mount a rates step starts from).
Attitude EndAttitude(const Attitude& start, const std::vector<ProfileStep>& steps) {
  Attitude a = start;
  for (const ProfileStep& s : steps)
    if (s.kind == ProfileStep::Kind::kTurn) a = s.attitude;
  return a;
}

// The attitude as {"rotation_deg": [...]} (ParseAttitude reads it back to the same rotation up
// to rounding).
nlohmann::json AttitudeToJson(const Attitude& a) {
  const Eigen::AngleAxisd aa(a.rotation);
  const Eigen::Vector3d r = aa.axis() * (aa.angle() * 180.0 / std::numbers::pi);
  return {{"rotation_deg", {r.x(), r.y(), r.z()}}};
}
}  // namespace

void ProfileStep::SpinAngle(double tau_s, double* angle_rad, double* rate_rad_s) const {
  const double r = spin_rate_dps * std::numbers::pi / 180.0, a = spin_ramp_s;
  const double h = duration_s - 2.0 * a, pi = std::numbers::pi;
  const double tau = std::clamp(tau_s, 0.0, duration_s);
  double angle, rate;
  if (tau < a) {
    const double u = tau / a;
    rate = 0.5 * r * (1.0 - std::cos(pi * u));
    angle = 0.5 * r * a * (u - std::sin(pi * u) / pi);
  } else if (tau < a + h) {
    rate = r;
    angle = 0.5 * r * a + r * (tau - a);
  } else {
    const double u = (tau - a - h) / a;
    rate = 0.5 * r * (1.0 + std::cos(pi * u));
    angle = 0.5 * r * a + r * h + 0.5 * r * a * (u + std::sin(pi * u) / pi);
  }
  if (angle_rad) *angle_rad = angle;
  if (rate_rad_s) *rate_rad_s = rate;
}

double Profile::duration_s() const {
  double d = 0.0;
  for (const ProfileStep& s : steps) d += s.duration_s;
  return d;
}

Attitude Attitude::FromUp(const Eigen::Vector3d& up) {
  if (!(up.norm() > 0)) throw std::invalid_argument("Attitude::FromUp: the zero vector");
  // R u = e_z: the rotation taking u to e_z, about u x e_z.
  const Eigen::Vector3d u = up.normalized();
  Attitude a;
  if (u.z() < -1.0 + 1e-12)
    a.rotation = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  else
    a.rotation = Eigen::Quaterniond::FromTwoVectors(u, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return a;
}

Attitude Attitude::FromRotationDeg(const Eigen::Vector3d& rotation_deg) {
  Attitude a;
  const double angle = rotation_deg.norm() * std::numbers::pi / 180.0;
  if (angle > 0)
    a.rotation = Eigen::AngleAxisd(angle, rotation_deg.normalized()).toRotationMatrix();
  return a;
}

bool Profile::HasAttitudeChanges() const {
  if (!(start_attitude.rotation.array() == Eigen::Matrix3d::Identity().array()).all()) return true;
  for (const ProfileStep& s : steps)
    if (s.kind == ProfileStep::Kind::kTurn || s.kind == ProfileStep::Kind::kSpin) return true;
  return false;
}

Attitude Profile::AttitudeAt(double t_s, Eigen::Vector3d* body_rate_rad_s) const {
  if (body_rate_rad_s) body_rate_rad_s->setZero();
  Attitude current = start_attitude;
  double t = 0.0;
  for (const ProfileStep& s : steps) {
    if (t_s < t) break;
    if (s.kind == ProfileStep::Kind::kSpin) {
      double angle = 0.0, rate = 0.0;
      s.SpinAngle(t_s - t, &angle, &rate);
      const Eigen::Vector3d up = current.Up();
      current.rotation =
          Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix() * current.rotation;
      if (t_s < t + s.duration_s) {
        if (body_rate_rad_s) *body_rate_rad_s = rate * up;
        return current;
      }
    }
    if (s.kind == ProfileStep::Kind::kTurn) {
      if (t_s >= t + s.duration_s) {
        current = s.attitude;
      } else {
        const Eigen::AngleAxisd delta(current.rotation.transpose() * s.attitude.rotation);
        const double u = (t_s - t) / s.duration_s;
        const double frac = 0.5 * (1.0 - std::cos(std::numbers::pi * u));
        const double rate =
            std::numbers::pi / (2.0 * s.duration_s) * std::sin(std::numbers::pi * u);
        current.rotation = current.rotation *
                           Eigen::AngleAxisd(frac * delta.angle(), delta.axis()).toRotationMatrix();
        if (body_rate_rad_s) *body_rate_rad_s = delta.axis() * delta.angle() * rate;
        return current;
      }
    }
    t += s.duration_s;
  }
  return current;
}

double Profile::SetpointAt(double t_s) const {
  double t = 0.0, from = start_c;
  if (t_s <= 0.0) return start_c;
  for (const ProfileStep& s : steps) {
    if (t_s < t + s.duration_s) {
      if (s.kind != ProfileStep::Kind::kRamp) return from;
      return from + (s.to_c - from) * (t_s - t) / s.duration_s;
    }
    t += s.duration_s;
    from = s.to_c;
  }
  return from;
}

void Profile::Knots(std::vector<double>* time_s, std::vector<double>* temp_c) const {
  THERMOCAL_CHECK(time_s != nullptr && temp_c != nullptr);
  time_s->assign(1, 0.0);
  temp_c->assign(1, start_c);
  double t = 0.0;
  for (const ProfileStep& s : steps) {
    t += s.duration_s;
    time_s->push_back(t);
    temp_c->push_back(s.to_c);
  }
}

Profile ParseProfile(const JsonField& top) {
  CheckFormat(top, kProfileFormat, kProfileVersion);
  top.OnlyKeys({"format", "version", "name", "description", "start_c", "start_attitude", "steps"});
  Profile p;
  p.source = top.source().name;
  p.name = top.StringOr("name", FileStem(p.source));
  if (const auto d = top.Find("description")) (void)d->String();
  p.start_c = top["start_c"].NumberIn(kMinTempC, kMaxTempC);
  if (const auto a = top.Find("start_attitude")) p.start_attitude = ParseAttitude(*a);
  const JsonField steps = top["steps"];
  if (!steps.IsArray() || steps.Size() == 0)
    steps.Fail(
        "must be a non-empty array of {\"soak\": min}, {\"ramp\": to_c, \"rate_c_per_min\": r}, "
        "{\"turn\": {...}, \"turn_s\": s}, {\"positions\": [...] or N, \"dwell_min\": d, "
        "\"turn_s\": s}, {\"spin_dps\": r, ...} or {\"rates\": [...], ...} objects");
  double from = p.start_c;
  for (std::size_t i = 0; i < steps.Size(); ++i) {
    const JsonField f = steps.At(i);
    f.ExpectObject();
    ProfileStep s;
    const bool soak = f.Has("soak"), ramp = f.Has("ramp"), turn = f.Has("turn"),
               positions = f.Has("positions"), spin = f.Has("spin_dps"), rates = f.Has("rates");
    if (int{soak} + int{ramp} + int{turn} + int{positions} + int{spin} + int{rates} != 1)
      f.Fail(
          "needs exactly one of \"soak\" (minutes), \"ramp\" (target degC), \"turn\" "
          "(attitude), \"positions\" (attitudes or a number of them), \"spin_dps\" (a table "
          "rate) or \"rates\" (rate-table steps)");
    if (rates) {
      AppendRates(f, from, EndAttitude(p.start_attitude, p.steps), &p.steps);
      if (const auto c = f.Find("comment")) (void)c->String();
      continue;
    }
    if (spin) {
      p.steps.push_back(ParseSpin(f, from));
      if (const auto c = f.Find("comment")) (void)c->String();
      continue;
    }
    if (positions) {
      AppendPositions(f, from, &p.steps);
      if (const auto c = f.Find("comment")) (void)c->String();
      continue;
    }
    if (turn) {
      f.OnlyKeys({"turn", "turn_s", "comment"});
      s.kind = ProfileStep::Kind::kTurn;
      s.attitude = ParseAttitude(f["turn"]);
      s.duration_s = f["turn_s"].NumberIn(1e-3, 86400.0);
      s.to_c = from;
    } else if (soak) {
      f.OnlyKeys({"soak", "comment"});
      s.kind = ProfileStep::Kind::kSoak;
      // At most a year per step: the simulator samples every step (kMaxStepMinutes).
      const double minutes = f["soak"].NumberIn(0.0, kMaxStepMinutes);
      if (!(minutes > 0.0)) f["soak"].Fail("a soak must last > 0 minutes");
      s.duration_s = minutes * 60.0;
      s.to_c = from;
    } else {
      f.OnlyKeys({"ramp", "rate_c_per_min", "comment"});
      s.kind = ProfileStep::Kind::kRamp;
      s.to_c = f["ramp"].NumberIn(kMinTempC, kMaxTempC);
      s.rate_c_per_min = std::abs(f["rate_c_per_min"].Number());
      if (!(s.rate_c_per_min > 0.0)) f["rate_c_per_min"].Fail("must be non-zero");
      if (s.to_c == from)
        f["ramp"].Fail(
            fmt::format("a ramp to {} degC starts at that temperature (use a soak)", s.to_c));
      const double minutes = std::abs(s.to_c - from) / s.rate_c_per_min;
      if (!(minutes <= kMaxStepMinutes))
        f["rate_c_per_min"].Fail(fmt::format(
            "the ramp from {} to {} degC would last {:.3g} minutes, more than the {} of a step",
            from, s.to_c, minutes, kMaxStepMinutes));
      s.duration_s = minutes * 60.0;
    }
    if (const auto c = f.Find("comment")) (void)c->String();
    from = s.to_c;
    p.steps.push_back(s);
  }
  return p;
}

Profile ParseProfile(std::string_view json_text, const std::string& source) {
  const JsonDocument doc = JsonDocument::Parse(std::string(json_text), source);
  return ParseProfile(doc.Root());
}

Profile LoadProfile(const std::string& path) {
  const JsonDocument doc = JsonDocument::Load(path, "profile");
  return ParseProfile(doc.Root());
}

nlohmann::json ToJson(const Profile& p) {
  nlohmann::json steps = nlohmann::json::array();
  for (const ProfileStep& s : p.steps) {
    if (s.kind == ProfileStep::Kind::kSoak)
      steps.push_back({{"soak", s.duration_s / 60.0}});
    else if (s.kind == ProfileStep::Kind::kTurn)
      steps.push_back({{"turn", AttitudeToJson(s.attitude)}, {"turn_s", s.duration_s}});
    else if (s.kind == ProfileStep::Kind::kSpin)
      steps.push_back({{"spin_dps", s.spin_rate_dps},
                       {"dwell_s", s.duration_s - 2.0 * s.spin_ramp_s},
                       {"spin_s", s.spin_ramp_s}});
    else
      steps.push_back({{"ramp", s.to_c}, {"rate_c_per_min", s.rate_c_per_min}});
  }
  nlohmann::json doc = {{"format", kProfileFormat},
                        {"version", kProfileVersion},
                        {"name", ValidUtf8(p.name)},
                        {"start_c", p.start_c},
                        {"steps", steps}};
  if (!(p.start_attitude.rotation.array() == Eigen::Matrix3d::Identity().array()).all())
    doc["start_attitude"] = AttitudeToJson(p.start_attitude);
  return doc;
}

}  // namespace thermocal::chamber
