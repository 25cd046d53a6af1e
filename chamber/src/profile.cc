#include "chamber/profile.h"

#include <cmath>

#include "chamber/input_error.h"
#include "json_input.h"
#include "thermal_models/check.h"

namespace thermocal::chamber {

namespace {
constexpr double kMinTempC = -100.0;  // the log reader's plausible range
constexpr double kMaxTempC = 200.0;
}  // namespace

double Profile::duration_s() const {
  double d = 0.0;
  for (const ProfileStep& s : steps) d += s.duration_s;
  return d;
}

double Profile::SetpointAt(double t_s) const {
  double t = 0.0, from = start_c;
  if (t_s <= 0.0) return start_c;
  for (const ProfileStep& s : steps) {
    if (t_s < t + s.duration_s) {
      if (s.kind == ProfileStep::Kind::kSoak) return from;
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

Profile ParseProfile(std::string_view json_text, const std::string& source) {
  using detail::Fields;
  const detail::json j = ParseJsonText(json_text, source);
  detail::CheckFormat(j, source, "thermocal.profile", 1);
  const Fields top(j, source, "");
  top.OnlyKeys({"format", "version", "name", "description", "start_c", "steps"});
  Profile p;
  p.source = source;
  p.name = top.String("name", detail::FileStem(source));
  p.start_c = top.NumberIn("start_c", kMinTempC, kMaxTempC);
  const detail::json& steps = top.Get("steps");
  if (!steps.is_array() || steps.empty())
    top.Fail(
        "\"steps\" must be a non-empty array of {\"soak\": min} or {\"ramp\": to_c, "
        "\"rate_c_per_min\": r} objects");
  double from = p.start_c;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const Fields f(steps[i], source, "step " + std::to_string(i + 1));
    ProfileStep s;
    const bool soak = f.Has("soak"), ramp = f.Has("ramp");
    if (soak == ramp) f.Fail("needs exactly one of \"soak\" (minutes) or \"ramp\" (target degC)");
    if (soak) {
      f.OnlyKeys({"soak", "comment"});
      s.kind = ProfileStep::Kind::kSoak;
      const double minutes = f.Number("soak");
      if (!(minutes > 0.0))
        f.Fail("\"soak\" duration must be > 0 minutes, got " + std::to_string(minutes));
      s.duration_s = minutes * 60.0;
      s.to_c = from;
    } else {
      f.OnlyKeys({"ramp", "rate_c_per_min", "comment"});
      s.kind = ProfileStep::Kind::kRamp;
      s.to_c = f.NumberIn("ramp", kMinTempC, kMaxTempC);
      if (!f.Has("rate_c_per_min")) f.Fail("ramp needs \"rate_c_per_min\"");
      s.rate_c_per_min = std::abs(f.Number("rate_c_per_min"));
      if (!(s.rate_c_per_min > 0.0)) f.Fail("\"rate_c_per_min\" must be non-zero");
      if (s.to_c == from)
        f.Fail("ramp to " + std::to_string(s.to_c) +
               " degC starts at that temperature (use a soak)");
      s.duration_s = std::abs(s.to_c - from) / s.rate_c_per_min * 60.0;
    }
    from = s.to_c;
    p.steps.push_back(s);
  }
  return p;
}

Profile LoadProfile(const std::string& path) {
  return ParseProfile(detail::ReadTextFile(path, "profile"), path);
}

}  // namespace thermocal::chamber
