// The spec's triad limits (src/triad_metrics.h, src/spec.h) and how validate judges them: every
// triad metric accepted under its group, unknown groups and keys refused with file:line:column
// and the known names, a bare number bounding the worse side, ToJson parsing back to the same
// limits; the metric values from a triad validation (NaN where nothing is measurable, which then
// fails its limit); and end to end through the CLI on a small simulated turned run: a spec that
// the run meets passes (report.json's triad_checks, exit 0), one it misses fails (exit 1, the
// failed check named on stdout), and report.html carries the triad section with its plots.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "spec.h"
#include "triad_metrics.h"
#include "triad_test_util.h"
#include "triad_validate.h"

namespace thermocal::cli {
namespace {

using thermocal::testing::IcosahedronDirections;
using thermocal::testing::MultiPositionPlan;
using thermocal::testing::Slurp;

Spec Parse(const std::string& text) {
  const chamber::JsonDocument doc = chamber::JsonDocument::Parse(text, "spec.json");
  return SpecFromJson(doc.Root());
}

std::string ErrorOf(const std::string& text) {
  try {
    Parse(text);
  } catch (const chamber::InputError& e) {
    return e.what();
  }
  return "no error";
}

std::string TriadSpec(const std::string& body) {
  return "{\"format\": \"thermocal.spec\", \"version\": 1,\n  \"triad\": " + body + "}";
}

TEST(TriadSpec, EveryTriadMetricIsAcceptedUnderItsGroupAndRoundTrips) {
  std::map<std::string, std::string> groups;  // group -> its limits' text
  for (const TriadMetricDef& m : kTriadMetrics) {
    std::string& g = groups[std::string(m.group)];
    g += std::string(g.empty() ? "" : ", ") + "\"" + std::string(m.key) + "\": 2";
    // No triad name is a key of the channel table (spec.cc's CheckLimit relies on it).
    EXPECT_EQ(FindMetric(TriadMetricName(m)), nullptr) << TriadMetricName(m);
  }
  EXPECT_EQ(groups.size(), 2u);  // accelerometer, gyro
  std::string body = "{";
  for (const auto& [group, limits] : groups)
    body += std::string(body.size() > 1 ? ", " : "") + "\"" + group + "\": {" + limits + "}";
  const Spec s = Parse(TriadSpec(body + "}"));
  ASSERT_EQ(s.triad.size(), kTriadMetrics.size());
  for (const TriadMetricDef& m : kTriadMetrics) {
    const Limit& l = s.triad.at(TriadMetricName(m));
    // A bare number bounds the side that is worse.
    if (m.worse == Worse::kHigher) {
      EXPECT_EQ(l.max, 2.0);
      EXPECT_FALSE(l.min);
    } else {
      EXPECT_EQ(l.min, 2.0);
      EXPECT_FALSE(l.max);
    }
  }
  const Spec back = SpecFromJson(ToJson(s), "back.json");
  ASSERT_EQ(back.triad.size(), s.triad.size());
  for (const auto& [k, l] : s.triad) {
    EXPECT_EQ(back.triad.at(k).max, l.max) << k;
    EXPECT_EQ(back.triad.at(k).min, l.min) << k;
  }
}

TEST(TriadSpec, UnknownGroupsAndKeysAreRefusedWithTheirPosition) {
  std::string msg = ErrorOf(TriadSpec("{\n \"magnetometer\": {}}"));
  EXPECT_NE(msg.find("spec.json:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("/triad/magnetometer: unknown triad group (known: accelerometer, gyro)"),
            std::string::npos)
      << msg;
  msg = ErrorOf(TriadSpec("{\"accelerometer\": {\n \"norm_rms\": 1}}"));
  EXPECT_NE(msg.find("spec.json:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown triad metric (known in accelerometer: norm_error_rms_m_s2, "),
            std::string::npos)
      << msg;
  msg = ErrorOf(TriadSpec("{\"accelerometer\": {\"floor_ratio\": \"low\"}}"));
  EXPECT_NE(msg.find("expected a number (upper limit)"), std::string::npos) << msg;
}

// Values from a hand-made validation: RMS and max of the norm errors, the ratio to the floors,
// the improvement, the angles; a run without same-placement pairs has no angle values, and a
// limit on them fails as not measurable; without any triad validation everything is NaN.
TEST(TriadSpec, ValuesAndVerdicts) {
  TriadValidation v;
  for (double e : {1e-3, -2e-3, 2e-3, -1e-3}) {
    TriadPositionCheck p;
    p.norm_error_m_s2 = e;
    p.raw_norm_error_m_s2 = 20 * e;
    p.sigma_m_s2 = 1e-3;
    v.positions.push_back(p);
  }
  Summarise(&v);
  const MetricValues values = TriadMetricValues(&v, nullptr);
  const double rms = std::sqrt((1 + 4 + 4 + 1) / 4.0) * 1e-3;
  EXPECT_NEAR(values.at("accelerometer.norm_error_rms_m_s2"), rms, 1e-15);
  EXPECT_NEAR(values.at("accelerometer.norm_error_max_m_s2"), 2e-3, 1e-15);
  EXPECT_NEAR(values.at("accelerometer.floor_ratio"), rms / 1e-3, 1e-12);
  EXPECT_NEAR(values.at("accelerometer.improvement"), 20.0, 1e-12);
  EXPECT_TRUE(std::isnan(values.at("accelerometer.angle_error_rms_mrad")));

  Spec s =
      Parse(TriadSpec("{\"accelerometer\": {\"floor_ratio\": 2, \"improvement\": 10, "
                      "\"norm_error_max_m_s2\": 3e-3}}"));
  std::vector<LimitCheck> checks;
  EXPECT_EQ(EvaluateTriadLimits(s.triad, values, &checks), Verdict::kPass);
  EXPECT_EQ(checks.size(), 3u);
  s = Parse(TriadSpec("{\"accelerometer\": {\"improvement\": 25}}"));
  EXPECT_EQ(EvaluateTriadLimits(s.triad, values, &checks), Verdict::kFail);
  EXPECT_NE(checks.at(0).note.find("20 < min 25"), std::string::npos) << checks.at(0).note;
  s = Parse(TriadSpec("{\"accelerometer\": {\"angle_error_max_mrad\": 1}}"));
  EXPECT_EQ(EvaluateTriadLimits(s.triad, values, &checks), Verdict::kFail);
  EXPECT_NE(checks.at(0).note.find("not measurable"), std::string::npos);
  const MetricValues none = TriadMetricValues(nullptr, nullptr);
  for (const TriadMetricDef& m : kTriadMetrics)
    EXPECT_TRUE(std::isnan(none.at(TriadMetricName(m))));
  EXPECT_EQ(EvaluateTriadLimits({}, none, &checks), Verdict::kNoSpec);
}

struct TriadSpecCli : thermocal::testing::CliFixture {
  TriadSpecCli() : CliFixture("triad-spec-cli") {}
};

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// A 1 Hz run (5 soaks x 12 placements) fitted, then validated on a held-out run that repeats
// the placements at three other soaks: |a| - g at the floor of the position means (the fit's
// own error adds ~0.3 of it, issue 11's 1.5x), the raw norm tens of times worse.
TEST_F(TriadSpecCli, ValidateJudgesTheTriadAgainstTheSpec) {
  MultiPositionPlan plan;
  plan.soak_c = {-20.0, 5.0, 30.0, 55.0, 80.0};
  plan.directions = {IcosahedronDirections()};
  plan.settle_min = 20.0;
  chamber::SimulationOptions so;
  so.rate_hz = 1.0;
  so.seed = 8;
  const chamber::SensorDescription sensor = thermocal::testing::TriadSensor();
  chamber::WriteCanonicalCsvFile(
      P("fit.csv"),
      chamber::Simulate(thermocal::testing::MultiPositionProfile(plan), sensor, so).log);
  plan.soak_c = {-5.0, 35.0, 65.0};
  so.seed = 9;
  chamber::WriteCanonicalCsvFile(
      P("held.csv"),
      chamber::Simulate(thermocal::testing::MultiPositionProfile(plan), sensor, so).log);
  std::string out, err;
  ASSERT_EQ(Run("fit " + P("fit.csv") + " --out " + P("m.json"), &out, &err), 0) << err;

  // Met: the floor ratio under 2 (a right model gives ~1; 36 positions), an improvement of 10
  // (the raw norm is off by tens of mm/s^2, the compensated at ~1); and the gyros' systematic
  // residual under 3e-4 rad/s: judged on the static rows it is at the sensor's white-noise floor
  // of the bin means (~1e-4), whereas the turns between positions (rates of ~0.1 rad/s for 15 s)
  // would put it at ~1e-3 if they were analysed.
  WriteText(P("pass.json"),
            "{\"format\": \"thermocal.spec\", \"version\": 1, \"defaults\": {\"gyro\": "
            "{\"residual_rms\": 3e-4}},\n  \"triad\": {\"accelerometer\": {\"floor_ratio\": 2, "
            "\"improvement\": 10}, \"gyro\": {\"floor_ratio\": 2}}}");
  ASSERT_EQ(Run("validate " + P("m.json") + " " + P("held.csv") + " --spec " + P("pass.json") +
                    " --report " + P("rep"),
                &out, &err),
            0)
      << out << err;
  EXPECT_NE(out.find("triad check accelerometer.floor_ratio:"), std::string::npos) << out;
  EXPECT_NE(out.find("triad verdict: pass"), std::string::npos) << out;
  const nlohmann::json rep = nlohmann::json::parse(Slurp(P("rep/report.json")));
  EXPECT_EQ(rep["triad_checks"]["verdict"], "pass");
  EXPECT_EQ(rep["overall"]["triad_verdict"], "pass");
  EXPECT_EQ(rep["triad_checks"]["checks"].size(), 3u);
  // The gyro position residuals at their floor (white noise of a 1 min mean at 1 Hz and the
  // Earth-rate floor): ratio ~1 over 36 positions x 3 axes.
  const double gyro_ratio = rep["triad_checks"]["values"]["gyro"]["floor_ratio"];
  EXPECT_GT(gyro_ratio, 0.5);
  EXPECT_LT(gyro_ratio, 2.0);
  EXPECT_EQ(rep["overall"]["channels_passed"], 3);
  // The turns (12 per soak) and the settling moves left out and counted.
  const std::size_t not_static = rep["provenance"]["logs"][0]["rows_not_static"];
  EXPECT_GT(not_static, 36u * 10u);
  EXPECT_LT(not_static, rep["provenance"]["logs"][0]["rows"].get<std::size_t>() / 5);
  EXPECT_NE(out.find("rows left out of the channels' analyses: not in a static position"),
            std::string::npos)
      << out;
  const double ratio = rep["triad_checks"]["values"]["accelerometer"]["floor_ratio"];
  EXPECT_GT(ratio, 0.5);
  EXPECT_LT(ratio, 2.0);
  EXPECT_DOUBLE_EQ(ratio, rep["accelerometer_triad"]["floor_ratio"].get<double>());
  const std::string html = Slurp(P("rep/report.html"));
  EXPECT_NE(html.find("<h2 id=\"triad\">Triad checks <span class=\"pass\">pass</span>"),
            std::string::npos);
  EXPECT_NE(html.find("gyro: position residual per static position against temperature"),
            std::string::npos);
  EXPECT_NE(html.find("|a| - g per static position against temperature"), std::string::npos);
  EXPECT_NE(html.find("angle between the same placement at different soaks"), std::string::npos);

  // Missed: a norm error limit far under the noise floor fails the run (exit 1).
  WriteText(P("fail.json"), TriadSpec("{\"accelerometer\": {\"norm_error_rms_m_s2\": 1e-6}}"));
  EXPECT_EQ(Run("validate " + P("m.json") + " " + P("held.csv") + " --spec " + P("fail.json") +
                    " --report " + P("rep2"),
                &out, &err),
            1)
      << out << err;
  EXPECT_NE(out.find("triad check accelerometer.norm_error_rms_m_s2:"), std::string::npos) << out;
  EXPECT_NE(out.find("FAIL ("), std::string::npos) << out;
  EXPECT_NE(out.find("overall verdict: fail"), std::string::npos) << out;
}

}  // namespace
}  // namespace thermocal::cli
