// DIR/fleet.json of `thermocal batch` (batch.h, docs/batch.md): one row per unit with its verdict,
// the reasons, the key metrics of its report and whether it is out of family (fleet_family.h).
#include <fmt/core.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "batch.h"
#include "chamber/input_error.h"
#include "chamber/text_encoding.h"
#include "fleet_family.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;

// The unit's report.json (validate), if it has one.
std::optional<nlohmann::json> ReadReport(const fs::path& file) {
  std::ifstream in(file);
  if (!in) return std::nullopt;
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("channels")) return std::nullopt;
  return j;
}

std::string Number(const nlohmann::json& v) {
  return v.is_number() ? fmt::format("{:.4g}", v.get<double>()) : v.dump();
}

// Per channel: verdict and the report's key metrics; every failed check as a reason.
void AddReport(const nlohmann::json& report, nlohmann::json* unit) {
  nlohmann::json channels = nlohmann::json::object();
  for (const auto& [name, c] : report.at("channels").items()) {
    nlohmann::json row = nlohmann::json::object();
    for (const char* key : {"verdict", "unit", "hysteresis_max", "hysteresis_rms", "residual_rms",
                            "residual_peak", "noise_sigma", "trust"})
      if (c.contains(key)) row[key] = c[key];
    channels[name] = row;
    if (!c.contains("checks") || !c["checks"].is_array()) continue;
    for (const auto& check : c["checks"]) {
      if (check.value("passed", true) || check.value("skipped", false)) continue;
      const nlohmann::json& lim = check.value("limit", nlohmann::json::object());
      std::string limit;
      if (lim.contains("max")) limit += " > max " + Number(lim["max"]);
      if (lim.contains("min")) limit += " < min " + Number(lim["min"]);
      (*unit)["reasons"].push_back(fmt::format("{}: {} = {}{}", name, check.value("metric", "?"),
                                               Number(check.value("value", nlohmann::json())),
                                               limit));
    }
  }
  (*unit)["channels"] = channels;
  // A turned unit's accelerometer is calibrated by the triad (no per-channel accelerometer rows):
  // its key metrics.
  if (report.contains("accelerometer_triad") && report["accelerometer_triad"].is_object()) {
    const nlohmann::json& t = report["accelerometer_triad"];
    nlohmann::json row = nlohmann::json::object();
    for (const char* key : {"norm_error_rms_m_s2", "norm_error_max_m_s2", "angle_error_rms_mrad",
                            "angle_error_max_mrad", "noise_floor_rms_m_s2", "floor_ratio"})
      if (t.contains(key)) row[key] = t[key];
    (*unit)["accelerometer_triad"] = row;
  }
}

}  // namespace

FleetFamily AssessBatchFamily(const BatchOptions& o, const BatchResult& r) {
  std::vector<std::string> names;
  std::vector<std::optional<ModelFile>> models;
  for (const UnitOutcome& u : r.units) {
    names.push_back(u.unit);
    models.emplace_back();
    if (u.verdict != "pass" && u.verdict != "fail") continue;
    try {
      models.back() = ReadModelFile((fs::path(o.out_dir) / u.unit / "model.json").string());
    } catch (const chamber::InputError&) {  // a unit without a readable model is not assessed
    }
  }
  return AssessFamily(names, models, o.family_false_alarm);
}

nlohmann::json FleetJson(const Manifest& manifest, const BatchOptions& o, const BatchResult& r) {
  return FleetJson(manifest, o, r, AssessBatchFamily(o, r));
}

nlohmann::json FleetJson(const Manifest& manifest, const BatchOptions& o, const BatchResult& r,
                         const FleetFamily& family) {
  const fs::path out = o.out_dir;
  nlohmann::json units = nlohmann::json::array();
  for (std::size_t i = 0; i < r.units.size(); ++i) {
    const UnitOutcome& u = r.units[i];
    nlohmann::json row = {{"unit", u.unit},
                          {"verdict", u.verdict},
                          {"seconds", u.seconds},
                          {"reasons", nlohmann::json::array()}};
    for (const ManifestUnit& m : manifest.units)
      if (m.name == u.unit) row["logs"] = m.logs;
    if (!u.failed_step.empty()) row["failed_step"] = u.failed_step;
    if (!u.message.empty())
      row["reasons"].push_back(
          chamber::ValidUtf8(u.failed_step.empty() ? u.message : u.failed_step + ": " + u.message));
    if (u.verdict != "not-run" && fs::is_directory(out / u.unit)) {
      row["directory"] = u.unit;
      if (fs::exists(out / u.unit / "report" / "report.html"))
        row["report"] = u.unit + "/report/report.html";
      if (const auto rep = ReadReport(out / u.unit / "report" / "report.json"))
        AddReport(*rep, &row);
    }
    const FleetFamilyUnit& fam = family.units[i];
    row["out_of_family"] =
        fam.out_of_family ? nlohmann::json(*fam.out_of_family) : nlohmann::json(nullptr);
    row["out_of_family_reasons"] = fam.reasons;
    row["out_of_family_scores"] = fam.scores;
    if (fam.out_of_family.value_or(false))
      for (const std::string& reason : fam.reasons)
        row["reasons"].push_back("out of family: " + reason);
    units.push_back(row);
  }
  const std::size_t n = r.units.size(), pass = r.Count("pass");
  return {{"format", "thermocal.fleet"},
          {"version", 1},
          {"thermocal_version", THERMOCAL_VERSION},
          {"manifest", manifest.path},
          {"spec", o.spec},
          {"interrupted", r.interrupted},
          {"counts",
           {{"units", n},
            {"pass", pass},
            {"fail", r.Count("fail")},
            {"error", r.Count("error")},
            {"not_run", r.Count("not-run")},
            {"out_of_family", std::count_if(family.units.begin(), family.units.end(),
                                            [](const FleetFamilyUnit& u) {
                                              return u.out_of_family.value_or(false);
                                            })}}},
          {"yield", n ? static_cast<double>(pass) / static_cast<double>(n) : 0.0},
          {"out_of_family", FamilyJson(family)},
          {"units", units}};
}

}  // namespace thermocal::cli
