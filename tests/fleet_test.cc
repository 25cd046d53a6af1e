// Out of family through the whole pipeline: simulated fleets (simulate --fleet, 12 units of the
// bundled sensor type, 3 with a planted defect: a bump, a 5x dT/dt term, an offset step) run
// through `thermocal batch`; the planted units are flagged out of family and no others, over
// three seeds; merged shards give the same flags as one run; fleet.html is self-contained, names
// every unit and renders in headless Chromium; batch --prior-out writes the prior `thermocal fleet`
// learns from the same directory.
//
// Expected false positives (docs/batch.md): at most 1e-4 per feature, 30 features per unit, so
// <= 3e-3 per good unit; the 27 good units here would see one false flag with probability
// <= 8 %. The seeds are fixed, so the test is deterministic; the count is asserted to be 0 and
// printed. The planted defects are 10 (bump) or 25 (step) curve spreads, or 5x (dT/dt: ~27
// spreads of the coefficient, but ~13 spreads of the rate probe, whose spread across units also
// holds the structure lag's tau f'(T) and the probe's noise on this short run); threshold 6.56
// for 12 units. With 8 units (threshold 10.5) such a dT/dt defect is at the detection limit:
// docs/batch.md "How well it finds them" has the 12-seed evaluation of both sizes.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <utility>

#include "cli_test_util.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using thermocal::testing::RunResult;
using thermocal::testing::RunThermocal;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

// 25 degC, down to -10 and up to 50 at 2 degC/min with soaks: 1.25 h; at 0.5 Hz, 2250 rows per
// unit, so that the 36 units run through the pipeline in under a minute on two idle cores.
constexpr const char* kProfile = R"({"format": "thermocal.profile", "version": 1, "name": "quick",
  "start_c": 25.0, "steps": [{"soak": 5}, {"ramp": -10.0, "rate_c_per_min": 2.0}, {"soak": 10},
  {"ramp": 50.0, "rate_c_per_min": 2.0}, {"soak": 10}]})";

class FleetCli : public ::testing::Test {
 protected:
  void SetUp() override { std::ofstream(dir_ / "quick.json") << kProfile; }
  // Simulates fleet `seed` into DIR/fleet-<seed>/ and returns its manifest.
  std::string Simulate(int seed) {
    const std::string out = dir_ / ("fleet-" + std::to_string(seed));
    const RunResult r = RunThermocal(
        "-q simulate --fleet 12 --defects 3 --rate-hz 0.5 --seed " + std::to_string(seed) +
            " --profile " + (dir_ / "quick.json") +
            " --sensor " THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json --out " + out,
        dir_);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return out;
  }
  RunResult Batch(const std::string& manifest, const std::string& out,
                  const std::string& extra = "") {
    return RunThermocal("-q batch " + manifest + " --out " + out + " --jobs 2" + extra, dir_);
  }
  TempDir dir_{"fleet"};
};

// The units' out_of_family flags of a fleet.json, by unit.
std::map<std::string, nlohmann::json> Flags(const nlohmann::json& fleet) {
  std::map<std::string, nlohmann::json> out;
  for (const auto& u : fleet.at("units")) out[u.at("unit")] = u.at("out_of_family");
  return out;
}

TEST_F(FleetCli, PlantedDefectsAreOutOfFamilyAndNoOthers) {
  std::size_t false_positives = 0, missed = 0, good = 0;
  for (int seed : {1, 2, 3}) {
    const std::string sim = Simulate(seed), out = dir_ / ("out-" + std::to_string(seed));
    const RunResult r = Batch(sim + "/manifest.csv", out);
    ASSERT_NE(r.exit_code, 2) << r.err;
    const nlohmann::json fleet = nlohmann::json::parse(Slurp(out + "/fleet.json"));
    const nlohmann::json truth = nlohmann::json::parse(Slurp(sim + "/fleet-truth.json"));
    ASSERT_TRUE(fleet.at("out_of_family").at("assessed")) << fleet.at("out_of_family").dump();
    EXPECT_DOUBLE_EQ(fleet.at("out_of_family").at("threshold"), 6.56);
    for (std::size_t i = 0; i < 12; ++i) {
      const auto& u = fleet.at("units").at(i);
      const auto& t = truth.at("units").at(i);
      ASSERT_EQ(u.at("unit"), t.at("unit"));
      ASSERT_TRUE(u.at("out_of_family").is_boolean()) << u.dump();
      const bool planted = !t.at("defect").is_null();
      const bool flagged = u.at("out_of_family").get<bool>();
      good += !planted;
      false_positives += flagged && !planted;
      missed += planted && !flagged;
      EXPECT_EQ(flagged, planted) << "seed " << seed << " " << u.at("unit") << " defect "
                                  << t.at("defect").dump() << " scores "
                                  << u.at("out_of_family_scores").dump();
      if (!planted) continue;
      // The reason names the channel the defect was planted on, and is among the unit's reasons.
      const std::string channel = t.at("defect").at("channel");
      bool named = false;
      for (const auto& reason : u.at("out_of_family_reasons"))
        named = named || reason.get<std::string>().starts_with(channel + ": ");
      EXPECT_TRUE(named) << u.at("out_of_family_reasons").dump() << " " << channel;
      bool in_reasons = false;
      for (const auto& reason : u.at("reasons"))
        in_reasons = in_reasons || reason.get<std::string>().starts_with("out of family: ");
      EXPECT_TRUE(in_reasons);
    }
    EXPECT_EQ(fleet.at("counts").at("out_of_family"), 3);
    if (seed != 1) continue;

    // fleet.html: self-contained (no external resource), every unit named, its report linked,
    // one envelope plot per channel.
    const std::string html = Slurp(out + "/fleet.html");
    EXPECT_EQ(html.find("<script"), std::string::npos);
    EXPECT_EQ(html.find("src=\""), std::string::npos);
    EXPECT_EQ(html.find("href=\"http"), std::string::npos);
    EXPECT_EQ(html.find("<link"), std::string::npos);
    for (const auto& u : fleet.at("units")) {
      const std::string name = u.at("unit");
      EXPECT_NE(html.find("<tr id=\"unit-" + name + "\">"), std::string::npos) << name;
      EXPECT_NE(html.find("href=\"" + name + "/report/report.html\""), std::string::npos);
    }
    std::size_t envelopes = 0;
    for (auto at = html.find("50 % and 95 % envelopes, every unit</title>");
         at != std::string::npos;
         at = html.find("50 % and 95 % envelopes, every unit</title>", at + 1))
      ++envelopes;
    EXPECT_EQ(envelopes, 6u);
    // It renders in headless Chromium (scripts/check-report.sh, as report.html is checked by
    // report_render_test): 5 plots per channel (envelopes and 4 histograms) with drawn paths, the
    // yield table, a non-blank screenshot. Skipped (exit 77) without Chromium.
    const std::string check =
        "PAGE=fleet.html MARKER='id=\"yield\"' " THERMOCAL_SOURCE_DIR "/scripts/check-report.sh " +
        out + " 30 " + (dir_ / "fleet.png") + " > " + (dir_ / "check.out") + " 2>&1";
    const int rendered = thermocal::testing::ShellExitCode(check);
    if (rendered != 77)
      EXPECT_EQ(rendered, 0) << Slurp(dir_ / "check.out");
    else
      std::cout << "fleet.html not rendered: Chromium not installed\n";

    // Merged shards: the statistics are computed at merge time from all units' files. A copy of
    // the run's directory (the logs are the same, so both shards skip every unit as unchanged)
    // run as three shards, each of which sees 4 units (too few: not assessed), then merged: the
    // same flags, reasons and fleet statistics as the single run.
    const std::string sharded = dir_ / "sharded";
    fs::copy(out, sharded, fs::copy_options::recursive);
    fs::remove(sharded + "/fleet.json");
    for (const char* k : {"1/3", "2/3", "3/3"}) {
      EXPECT_NE(Batch(sim + "/manifest.csv", sharded, std::string(" --shard ") + k).exit_code, 2);
      const std::string part = std::string("/fleet-shard-") + k[0] + "-of-3.json";
      EXPECT_FALSE(nlohmann::json::parse(Slurp(sharded + part)).at("out_of_family").at("assessed"));
    }
    ASSERT_NE(Batch(sim + "/manifest.csv", sharded, " --merge").exit_code, 2);
    const nlohmann::json merged = nlohmann::json::parse(Slurp(sharded + "/fleet.json"));
    EXPECT_EQ(Flags(merged), Flags(fleet));
    EXPECT_EQ(merged.at("out_of_family"), fleet.at("out_of_family"));
    for (std::size_t i = 0; i < 12; ++i)
      EXPECT_EQ(merged.at("units").at(i).at("out_of_family_reasons"),
                fleet.at("units").at(i).at("out_of_family_reasons"));
    EXPECT_TRUE(fs::exists(sharded + "/fleet.html"));

    // --family-false-alarm: the merge again at 1e-3 (ten times the false alarms): the level and
    // its threshold recorded (12 units: q = 4.48, so the floor 5), every unit flagged at 1e-4 is
    // flagged again; a level outside [1e-5, 1e-3] is refused with exit 2 and fleet.json kept.
    ASSERT_NE(Batch(sim + "/manifest.csv", sharded, " --merge --family-false-alarm 1e-3").exit_code,
              2);
    const nlohmann::json loose = nlohmann::json::parse(Slurp(sharded + "/fleet.json"));
    EXPECT_DOUBLE_EQ(loose.at("out_of_family").at("false_alarm_per_feature"), 1e-3);
    EXPECT_DOUBLE_EQ(loose.at("out_of_family").at("threshold"), 5.0);
    EXPECT_DOUBLE_EQ(fleet.at("out_of_family").at("false_alarm_per_feature"), 1e-4);
    for (const auto& [unit, flagged] : Flags(fleet)) {
      if (!flagged.get<bool>()) continue;
      EXPECT_TRUE(Flags(loose).at(unit).get<bool>()) << unit;
    }
    const RunResult refused =
        Batch(sim + "/manifest.csv", sharded, " --merge --family-false-alarm 0.01");
    EXPECT_EQ(refused.exit_code, 2);
    EXPECT_NE(refused.err.find("--family-false-alarm"), std::string::npos) << refused.err;
    EXPECT_EQ(nlohmann::json::parse(Slurp(sharded + "/fleet.json")), loose);

    // --prior-out: the prior `thermocal fleet DIR` learns from the batch's units (the same file
    // apart from its provenance), from a run (every unit skipped as unchanged) and from --merge;
    // a shard refuses it, having only its share of the units.
    const auto prior_of = [&](const std::string& path) {
      nlohmann::json j = nlohmann::json::parse(Slurp(path));
      j.erase("provenance");
      return j;
    };
    const std::string batch_prior = dir_ / "batch-prior.json", merged_prior = dir_ / "merged.json";
    const RunResult again = Batch(sim + "/manifest.csv", out, " --prior-out " + batch_prior);
    ASSERT_NE(again.exit_code, 2) << again.err;
    for (const auto& [d, file] : {std::pair{out, std::string(dir_ / "fleet-prior.json")},
                                  std::pair{sharded, std::string(dir_ / "fleet-prior-2.json")}}) {
      const RunResult f = RunThermocal("-q fleet " + d + " --out " + file, dir_);
      ASSERT_EQ(f.exit_code, 0) << f.err;
    }
    EXPECT_EQ(prior_of(batch_prior).at("units").size(), 12u);
    EXPECT_EQ(prior_of(batch_prior), prior_of(dir_ / "fleet-prior.json"));
    ASSERT_NE(
        Batch(sim + "/manifest.csv", sharded, " --merge --prior-out " + merged_prior).exit_code, 2);
    EXPECT_EQ(prior_of(merged_prior), prior_of(dir_ / "fleet-prior-2.json"));
    const RunResult shard =
        Batch(sim + "/manifest.csv", sharded, " --shard 1/2 --prior-out " + merged_prior);
    EXPECT_EQ(shard.exit_code, 2);
    EXPECT_NE(shard.err.find("--prior-out needs every unit"), std::string::npos) << shard.err;
  }
  std::cout << "good units " << good << ", false positives " << false_positives
            << ", planted units missed " << missed << "\n";
  EXPECT_EQ(good, 27u);
}

}  // namespace
}  // namespace thermocal::cli
