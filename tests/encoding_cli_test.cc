// Text that is not UTF-8, end to end (issue 9, items 11 and 12): a log written by Windows chamber
// software (Windows-1252 header and metadata, °C as the byte 0xB0), under a file name that is
// not UTF-8 either, through check --json, segment, fit with a --map naming the 0xB0 column,
// compensate, validate (report.json and report.html), lag, lut and export. Every command exits 0
// and every file it writes is valid UTF-8 (strings from outside are decoded or escaped as \xHH,
// never a library exception after the work).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/text_encoding.h"
#include "chamber/writer.h"
#include "cli_test_util.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kSource = THERMOCAL_SOURCE_DIR;

using testing::Slurp;

struct EncodingCli : testing::CliFixture {
  EncodingCli() : CliFixture("encoding-cli", /*quiet=*/true) {}
  static std::string Q(const std::string& s) { return "'" + s + "'"; }
};

/// The simulated standard run, rewritten as Windows software would: Windows-1252 metadata, the
/// sensor temperature under the name "Temp °C" (0xB0), an unused "Note °C" text column.
std::string WindowsLog() {
  const chamber::Profile p = chamber::LoadProfile(kSource + "/data/profiles/standard.json");
  const chamber::SensorDescription s =
      chamber::LoadSensor(kSource + "/data/sensors/consumer-mems.json");
  chamber::SimulationOptions o;
  o.rate_hz = 0.2;
  o.seed = 3;
  std::ostringstream csv;
  chamber::WriteCanonicalCsv(csv, chamber::Simulate(p, s, o).log);
  std::istringstream in(csv.str());
  std::string line, text = "# operator: J\xFCrgen M\xFCller\n# site: Kl\xE4ranlage \x96 Halle 2\n";
  bool header = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') continue;
    if (!header) {
      const auto at = line.find("sensor_temp_c");
      line.replace(at, std::string("sensor_temp_c").size(),
                   "Temp \xB0"
                   "C");
      text += line +
              ",Note \xB0"
              "C\n";
      header = true;
    } else {
      text += line + ",ok \xB0\n";
    }
  }
  return text;
}

TEST_F(EncodingCli, AWindowsLogGoesThroughEveryCommand) {
  const std::string log = P("caf\xE9 run.csv");  // a file name that is not UTF-8
  std::ofstream(log, std::ios::binary) << WindowsLog();
  const std::string map = "--map " + Q("sensor_temp_c=Temp \xB0"
                                       "C");
  std::string out, err;

  ASSERT_EQ(Run("check --json " + map + " " + Q(log), &out, &err), 0) << err;
  ASSERT_TRUE(chamber::IsValidUtf8(out));
  const json check = json::parse(out);
  const json& l0 = check.at("logs").at(0);
  EXPECT_EQ(l0.at("metadata").at("operator"), "J\xC3\xBCrgen M\xC3\xBCller");
  EXPECT_EQ(l0.at("metadata").at("site"), "Kl\xC3\xA4ranlage \xE2\x80\x93 Halle 2");
  EXPECT_EQ(l0.at("path"), P("caf\\xE9 run.csv"));
  EXPECT_EQ(l0.at("read_report").at("encoding"), "windows-1252");
  EXPECT_EQ(l0.at("read_report").at("unknown_columns").at(0),
            "Note \xC2\xB0"
            "C");

  ASSERT_EQ(Run("segment --json " + map + " " + Q(log), &out, &err), 0) << err;
  ASSERT_TRUE(chamber::IsValidUtf8(out));
  EXPECT_TRUE(json::accept(out));

  ASSERT_EQ(
      Run("fit " + map + " " + Q(log) + " --channels gyro --out " + Q(P("model.json")), &out, &err),
      0)
      << err;
  const std::string model_text = Slurp(P("model.json"));
  ASSERT_TRUE(chamber::IsValidUtf8(model_text));
  const json model = json::parse(model_text);
  EXPECT_NE(model.at("provenance").at("command_line").get<std::string>().find("Temp \\xB0C"),
            std::string::npos);

  ASSERT_EQ(Run("compensate " + Q(P("model.json")) + " " + map + " " + Q(log) + " --out " +
                    Q(P("out.csv")),
                &out, &err),
            0)
      << err;
  const std::string compensated = Slurp(P("out.csv"));
  ASSERT_TRUE(chamber::IsValidUtf8(compensated));
  EXPECT_NE(compensated.find("# operator: J\xC3\xBCrgen"), std::string::npos);

  ASSERT_EQ(Run("validate " + Q(P("model.json")) + " " + map + " " + Q(log) + " --report " +
                    Q(P("report")),
                &out, &err),
            0)
      << err;
  ASSERT_TRUE(chamber::IsValidUtf8(Slurp(P("report/report.json"))));
  EXPECT_TRUE(json::accept(Slurp(P("report/report.json"))));
  ASSERT_TRUE(chamber::IsValidUtf8(Slurp(P("report/report.html"))));

  ASSERT_EQ(Run("lag " + map + " " + Q(log) + " --out " + Q(P("lag.json")), &out, &err), 0) << err;
  ASSERT_TRUE(chamber::IsValidUtf8(Slurp(P("lag.json"))));
  EXPECT_TRUE(json::accept(Slurp(P("lag.json"))));

  // A model under a path that is not UTF-8 and would close a C comment.
  fs::create_directory(P("m\xE8*"));
  const std::string odd_model = P("m\xE8*/del.json");
  fs::copy_file(P("model.json"), odd_model);
  ASSERT_EQ(Run("lut " + Q(odd_model) + " --format c-header --out " + Q(P("lut.h")), &out, &err), 0)
      << err;
  const std::string header = Slurp(P("lut.h"));
  ASSERT_TRUE(chamber::IsValidUtf8(header));
  EXPECT_NE(header.find("m\\xE8*\\/del.json"), std::string::npos) << header.substr(0, 600);
  ASSERT_EQ(Run("lut " + Q(odd_model) + " --format json --out " + Q(P("lut.json")), &out, &err), 0)
      << err;
  ASSERT_TRUE(chamber::IsValidUtf8(Slurp(P("lut.json"))));
  ASSERT_EQ(Run("export " + Q(odd_model) + " --format px4 --out " + Q(P("px4.params")), &out, &err),
            0)
      << err;
  ASSERT_TRUE(chamber::IsValidUtf8(Slurp(P("px4.params"))));
}

TEST_F(EncodingCli, StrictUtf8RefusesWithThePosition) {
  const std::string log = P("w.csv");
  std::ofstream(log, std::ios::binary) << WindowsLog();
  std::string err;
  EXPECT_EQ(Run("check --encoding utf-8 " + Q(log), nullptr, &err), 2);
  EXPECT_NE(err.find("w.csv:1:14: byte 0xFC is not UTF-8"), std::string::npos) << err;
  EXPECT_TRUE(chamber::IsValidUtf8(err));
}

}  // namespace
}  // namespace thermocal
