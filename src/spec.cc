// The spec file of `thermocal validate` (spec.h): its metric keys (from the table of
// metrics.h), reading it through chamber::JsonField (file, JSON pointer, line:column in every
// message), writing it back, and the verdicts of limits on metric values. Needs no other .cc of
// src/: the spec's fuzz target (tests/fuzz/spec_fuzz.cc) links the reader alone.
#include "spec.h"

#include <fmt/core.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using nlohmann::json;

/// A limit of `metric`: a bare number bounds the side that is worse (a maximum when higher is
/// worse, a minimum when lower is worse: improvement factors), or {"max": x, "min": y}.
Limit ParseLimit(const chamber::JsonField& v, Worse worse) {
  Limit l;
  if (v.IsNumber()) {
    (worse == Worse::kHigher ? l.max : l.min) = v.Number();
  } else if (v.IsObject()) {
    v.OnlyKeys({"max", "min"});
    if (const auto f = v.Find("max")) l.max = f->Number();
    if (const auto f = v.Find("min")) l.min = f->Number();
    if (!l.max && !l.min) v.Fail("expected \"max\" and/or \"min\"");
  } else {
    v.Fail(std::string("expected a number (") + (worse == Worse::kHigher ? "upper" : "lower") +
           " limit) or {\"max\": x, \"min\": y}, got " + chamber::DescribeJson(v.json()));
  }
  return l;
}

LimitSet ParseLimitSet(const chamber::JsonField& j) {
  j.ExpectObject();
  LimitSet set;
  for (const std::string& key : j.Keys()) {
    const MetricDef* metric = FindMetric(key);
    if (!metric) {
      std::string list;
      for (const auto& k : SpecMetricKeys()) list += (list.empty() ? "" : ", ") + k;
      j[key].Fail("unknown metric (known: " + list + ")");
    }
    if (metric->limit_form == LimitForm::kGood) {  // "trust": "good": the model's trust is good
      if (!j[key].IsString() || j[key].String() != "good") j[key].Fail("expected \"good\"");
      set[key].min = 1.0;
      continue;
    }
    set[key] = ParseLimit(j[key], metric->worse);
  }
  return set;
}

/// The spec's "triad" object: {"<group>": {"<key>": limit}} into "<group>.<key>" limits.
LimitSet ParseTriadLimits(const chamber::JsonField& j) {
  j.ExpectObject();
  LimitSet set;
  for (const std::string& group : j.Keys()) {
    const chamber::JsonField g = j[group];
    g.ExpectObject();
    bool known_group = false;
    std::string groups;
    for (const TriadMetricDef& m : kTriadMetrics) {
      known_group = known_group || m.group == group;
      if (groups.find(m.group) == std::string::npos)
        groups += (groups.empty() ? "" : ", ") + std::string(m.group);
    }
    if (!known_group) g.Fail("unknown triad group (known: " + groups + ")");
    for (const std::string& key : g.Keys()) {
      const TriadMetricDef* metric = FindTriadMetric(group, key);
      if (!metric) {
        std::string list;
        for (const TriadMetricDef& m : kTriadMetrics)
          if (m.group == group) list += (list.empty() ? "" : ", ") + std::string(m.key);
        g[key].Fail("unknown triad metric (known in " + group + ": " + list + ")");
      }
      set[TriadMetricName(*metric)] = ParseLimit(g[key], metric->worse);
    }
  }
  return set;
}

/// The check of one limit (its value looked up in `values`).
LimitCheck CheckLimit(const std::string& key, const Limit& limit, const MetricValues& values,
                      std::size_t runs) {
  LimitCheck c;
  c.metric = key;
  c.limit = limit;
  const auto it = values.find(key);
  c.value = it == values.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
  const MetricDef* metric = FindMetric(key);
  if (metric && metric->computed.source == MetricSource::kRepeatability && runs < 2) {
    c.skipped = true;
    c.passed = true;
    c.note = "skipped: repeatability needs at least two logs";
  } else if (!std::isfinite(c.value)) {
    c.passed = false;
    c.note = "not measurable";
  } else if (metric && metric->limit_form == LimitForm::kGood) {
    c.passed = !limit.min || c.value >= *limit.min;
    if (!c.passed) c.note = "the model's trust is poor: its offset does not follow the temperature";
  } else {
    c.passed = true;
    if (limit.max && !(c.value <= *limit.max)) {
      c.passed = false;
      c.note = fmt::format("{:.6g} > max {:.6g}", c.value, *limit.max);
    }
    if (limit.min && !(c.value >= *limit.min)) {
      c.passed = false;
      c.note = fmt::format("{:.6g} < min {:.6g}", c.value, *limit.min);
    }
  }
  return c;
}

}  // namespace

const std::vector<std::string>& SpecMetricKeys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const MetricDef& m : kMetrics) k.emplace_back(m.key);
    return k;
  }();
  return keys;
}

LimitSet Spec::For(Column c) const {
  LimitSet out = all;
  for (const auto& [k, v] : (chamber::IsGyro(c) ? gyro : accel)) out[k] = v;
  if (auto it = channels.find(c); it != channels.end())
    for (const auto& [k, v] : it->second) out[k] = v;
  return out;
}

Spec SpecFromJson(const chamber::JsonField& root) {
  chamber::CheckFormat(root, kSpecFormat, kSpecVersion);
  root.OnlyKeys({"format", "version", "comment", "name", "defaults", "channels", "triad"});
  Spec s;
  s.path = root.source().name;
  if (const auto defaults = root.Find("defaults")) {
    defaults->OnlyKeys({"all", "gyro", "accel"});
    if (const auto g = defaults->Find("all")) s.all = ParseLimitSet(*g);
    if (const auto g = defaults->Find("gyro")) s.gyro = ParseLimitSet(*g);
    if (const auto g = defaults->Find("accel")) s.accel = ParseLimitSet(*g);
  }
  if (const auto channels = root.Find("channels")) {
    for (const std::string& key : channels->Keys()) {
      const auto col = chamber::ColumnFromName(key);
      if (!col || !chamber::IsSensorChannel(*col))
        (*channels)[key].Fail("not a canonical sensor channel (e.g. gyro_x_rad_s, accel_z_m_s2)");
      s.channels[*col] = ParseLimitSet((*channels)[key]);
    }
  }
  if (const auto triad = root.Find("triad")) s.triad = ParseTriadLimits(*triad);
  return s;
}

Spec SpecFromJson(const json& j, const std::string& file) {
  const chamber::JsonSource source{file, {}};
  return SpecFromJson(chamber::JsonField(j, source));
}

Spec ReadSpecFile(const std::string& path) {
  const chamber::JsonDocument doc = chamber::JsonDocument::Load(path, "spec");
  Spec s = SpecFromJson(doc.Root());
  s.sha256 = doc.sha256();
  return s;
}

json ToJson(const Spec& s) {
  const auto limits = [](const LimitSet& set) {
    json j = json::object();
    for (const auto& [key, l] : set) {
      const MetricDef* metric = FindMetric(key);
      if (metric && metric->limit_form == LimitForm::kGood) {  // written as it is read
        j[key] = "good";
        continue;
      }
      json e = json::object();
      if (l.max) e["max"] = *l.max;
      if (l.min) e["min"] = *l.min;
      j[key] = e;
    }
    return j;
  };
  json channels = json::object();
  for (const auto& [c, set] : s.channels)
    channels[std::string(chamber::ColumnName(c))] = limits(set);
  json out = {
      {"format", kSpecFormat},
      {"version", kSpecVersion},
      {"defaults", {{"all", limits(s.all)}, {"gyro", limits(s.gyro)}, {"accel", limits(s.accel)}}},
      {"channels", channels}};
  if (!s.triad.empty()) {
    json triad = json::object();
    for (const auto& [name, l] : s.triad) {
      const std::size_t dot = name.find('.');
      json e = json::object();
      if (l.max) e["max"] = *l.max;
      if (l.min) e["min"] = *l.min;
      triad[name.substr(0, dot)][name.substr(dot + 1)] = e;
    }
    out["triad"] = triad;
  }
  return out;
}

// =============================================================================================
// Verdicts

std::string_view ToString(Verdict v) {
  switch (v) {
    case Verdict::kNoSpec:
      return "no spec";
    case Verdict::kPass:
      return "pass";
    case Verdict::kFail:
      return "fail";
  }
  return "no spec";
}

Verdict EvaluateLimits(const LimitSet& limits, const MetricValues& values, std::size_t runs,
                       std::vector<LimitCheck>* checks) {
  if (checks) checks->clear();
  bool any = false, failed = false;
  for (const auto& [key, limit] : limits) {
    LimitCheck c = CheckLimit(key, limit, values, runs);
    if (!c.skipped) any = true;
    if (!c.passed) failed = true;
    if (checks) checks->push_back(std::move(c));
  }
  if (failed) return Verdict::kFail;
  return any ? Verdict::kPass : Verdict::kNoSpec;
}

Verdict EvaluateTriadLimits(const LimitSet& limits, const MetricValues& values,
                            std::vector<LimitCheck>* checks) {
  if (checks) checks->clear();
  bool any = false, failed = false;
  for (const auto& [name, limit] : limits) {
    // The triad's names ("accelerometer.x") are not keys of the channel table, so CheckLimit
    // treats them as plain limits (no repeatability skip, no "good" form).
    LimitCheck c = CheckLimit(name, limit, values, 1);
    if (!std::isfinite(c.value))
      c.note = "not measurable (no triad check of this kind in the validated logs)";
    any = true;
    if (!c.passed) failed = true;
    if (checks) checks->push_back(std::move(c));
  }
  if (failed) return Verdict::kFail;
  return any ? Verdict::kPass : Verdict::kNoSpec;
}

Verdict CombineVerdicts(const std::vector<Verdict>& verdicts) {
  bool pass = false;
  for (Verdict v : verdicts) {
    if (v == Verdict::kFail) return Verdict::kFail;
    if (v == Verdict::kPass) pass = true;
  }
  return pass ? Verdict::kPass : Verdict::kNoSpec;
}

}  // namespace thermocal::cli
