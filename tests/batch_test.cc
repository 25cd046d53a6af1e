// thermocal batch (src/batch.h, src/batch_manifest.h): the manifest's parsing and its errors
// (file:line:column), and through the binary a batch of simulated units with a broken one and a
// missing one: every good unit's outputs equal the single-unit commands' byte for byte, the bad
// units are reported and do not stop the others, a rerun skips the unchanged units and redoes a
// changed one, and the leftovers of a killed batch are cleaned up or put back.
#include "batch_manifest.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "batch_test_util.h"
#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "profile_test_util.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using thermocal::testing::RunResult;
using thermocal::testing::RunThermocal;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

using thermocal::testing::WithoutTimes;

nlohmann::json WithoutSeconds(nlohmann::json fleet) {
  for (auto& u : fleet.at("units")) u.erase("seconds");
  return fleet;
}

// The units a batch's progress says it skipped as unchanged, sorted (units run in parallel, so
// their progress lines come in any order).
std::vector<std::string> Skipped(const std::string& err) {
  std::vector<std::string> out;
  std::istringstream in(err);
  for (std::string line; std::getline(in, line);) {
    const auto at = line.find("] unit ");
    if (at == std::string::npos || line.find("(unchanged, skipped)") == std::string::npos) continue;
    const std::string rest = line.substr(at + 7);
    out.push_back(rest.substr(0, rest.find(':')));
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string Refusal(const std::string& text) {
  try {
    ParseManifest(text, "dir/m.csv");
  } catch (const chamber::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(BatchManifest, UnitsRowsAndOptionalColumns) {
  const Manifest m = ParseManifest(
      "# a fleet\n"
      "unit, log, column_map, imu, spec\n"
      "\n"
      "u1, a.csv, , , \n"
      "u2, \"b,1.csv\", map.json, 2, /abs/spec.json\n"
      "u1, c.csv, , , \n",
      "dir/m.csv");
  ASSERT_EQ(m.units.size(), 2u);
  EXPECT_EQ(m.units[0].name, "u1");
  EXPECT_EQ(m.units[0].logs, (std::vector<std::string>{"dir/a.csv", "dir/c.csv"}));
  EXPECT_EQ(m.units[0].line, 4u);
  EXPECT_EQ(m.units[1].logs, (std::vector<std::string>{"dir/b,1.csv"}));
  EXPECT_EQ(m.units[1].column_map, "dir/map.json");
  EXPECT_EQ(m.units[1].imu, 2);
  EXPECT_EQ(m.units[1].spec, "/abs/spec.json");
  EXPECT_FALSE(m.units[0].imu.has_value());
}

TEST(BatchManifest, ErrorsNameLineAndColumn) {
  EXPECT_NE(Refusal("unit,log,colour\n").find("dir/m.csv:1:10: unknown column 'colour'"),
            std::string::npos)
      << Refusal("unit,log,colour\n");
  EXPECT_NE(Refusal("unit\nu1\n").find("no 'log' column"), std::string::npos);
  EXPECT_NE(Refusal("unit,log\n../up,a.csv\n").find("dir/m.csv:2:1: unit '../up'"),
            std::string::npos);
  EXPECT_NE(Refusal("unit,log\nu1,a.csv,x\n").find("dir/m.csv:2:1: 3 cells, the header has 2"),
            std::string::npos);
  EXPECT_NE(Refusal("unit,log\nu1,\n").find("dir/m.csv:2:4: empty log path"), std::string::npos)
      << Refusal("unit,log\nu1,\n");
  EXPECT_NE(Refusal("unit,log,imu\nu1,a.csv,1\nu1,b.csv,2\n")
                .find("dir/m.csv:3:10: unit 'u1': its imu differs from that of its row on line 2"),
            std::string::npos)
      << Refusal("unit,log,imu\nu1,a.csv,1\nu1,b.csv,2\n");
  EXPECT_NE(Refusal("unit,log,imu\nu1,a.csv,300\n").find("an IMU instance is 0..255"),
            std::string::npos);
  EXPECT_NE(Refusal("unit,log\nu1,\"a.csv\n").find("unterminated quoted cell"), std::string::npos);
  EXPECT_NE(Refusal("# nothing\n").find("no header row"), std::string::npos);
  EXPECT_NE(Refusal("unit,log\n").find("no units"), std::string::npos);
}

// Two simulated units of the bundled sensor type on a short profile (0.5 Hz, 2.8 h), a log that
// is not a log, and a unit whose log does not exist.
class BatchCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const chamber::Profile p = thermocal::testing::ProfileFromSteps(
        25, {{10, 0}, {-10, 1.0}, {15, 0}, {50, 1.0}, {15, 0}, {25, 1.0}, {10, 0}});
    const chamber::SensorDescription s =
        chamber::LoadSensor(THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json");
    for (int unit = 1; unit <= 2; ++unit) {
      chamber::SimulationOptions o;
      o.rate_hz = 0.5;
      o.seed = static_cast<std::uint64_t>(unit);
      chamber::WriteCanonicalCsvFile(dir_ / ("u" + std::to_string(unit) + ".csv"),
                                     chamber::Simulate(p, s, o).log);
    }
    std::ofstream(dir_ / "bad.csv") << "time_s,gyro_x_rad_s\n0,1\nnot a number,2\n";
    std::ofstream(dir_ / "fleet.csv") << "unit,log\nu1,u1.csv\nu2,u2.csv\nbad,bad.csv\n"
                                         "gone,missing.csv\n";
  }
  RunResult Batch(const std::string& extra = "") {
    return RunThermocal("batch " + (dir_ / "fleet.csv") + " --out " + (dir_ / "out") +
                            " --jobs 2 --spec " + THERMOCAL_SOURCE_DIR +
                            "/data/specs/consumer-mems.json" + extra,
                        dir_);
  }
  nlohmann::json Fleet() { return nlohmann::json::parse(Slurp(dir_ / "out/fleet.json")); }
  TempDir dir_{"batch"};
};

TEST_F(BatchCli, EveryUnitRunsThePipelineAndFailuresStayWithTheirUnit) {
  const auto r = Batch();
  EXPECT_EQ(r.exit_code, 1) << r.err;  // two units ended in an error
  const nlohmann::json f = Fleet();
  EXPECT_EQ(f.at("format"), "thermocal.fleet");
  EXPECT_EQ(f.at("version"), 1);
  EXPECT_EQ(f.at("counts").at("units"), 4);
  EXPECT_EQ(f.at("counts").at("error"), 2);
  const auto& units = f.at("units");
  for (int k : {0, 1}) {
    const auto& u = units.at(k);
    EXPECT_TRUE(u.at("verdict") == "pass" || u.at("verdict") == "fail") << u.dump();
    EXPECT_EQ(u.at("report"), u.at("unit").get<std::string>() + "/report/report.html");
    EXPECT_EQ(u.at("channels").size(), 6u) << u.dump();
    // A unit that misses its spec says which limits.
    if (u.at("verdict") == "fail") {
      EXPECT_FALSE(u.at("reasons").empty()) << u.dump();
    }
  }
  // Two units with a model are too few to say which is out of family: not assessed, never a guess.
  EXPECT_FALSE(f.at("out_of_family").at("assessed"));
  for (const auto& u : units) {
    EXPECT_TRUE(u.at("out_of_family").is_null()) << u.dump();
    EXPECT_NE(u.at("out_of_family_reasons").at(0).get<std::string>().find("not assessed"),
              std::string::npos);
  }
  EXPECT_NE(units.at(0)
                .at("out_of_family_reasons")
                .at(0)
                .get<std::string>()
                .find("2 units with a model, at least 5 needed"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(dir_ / "out/fleet.html"));
  EXPECT_EQ(units.at(2).at("verdict"), "error");
  EXPECT_EQ(units.at(2).at("failed_step"), "check");
  EXPECT_NE(
      units.at(2).at("reasons").at(0).get<std::string>().find("bad.csv:1:1: no temperature column"),
      std::string::npos)
      << units.at(2).dump();
  EXPECT_EQ(units.at(3).at("failed_step"), "inputs");
  EXPECT_NE(units.at(3).at("reasons").at(0).get<std::string>().find("missing.csv"),
            std::string::npos);
  EXPECT_NE(r.out.find("bad: check:"), std::string::npos) << r.out;

  // The unit's outputs are the single-unit commands', byte for byte (same arguments, same
  // working directory layout).
  const std::string single = dir_ / "single";
  fs::create_directories(single);
  const std::string log = fs::absolute(dir_ / "u1.csv").lexically_normal().string();
  const std::string cmd = "cd '" + single + "' && " + THERMOCAL_BINARY + " fit " + log +
                          " --out model.json > /dev/null 2>&1 && " + THERMOCAL_BINARY +
                          " lut model.json --format c-header --out thermocal_lut.h > "
                          "/dev/null 2>&1 && " +
                          THERMOCAL_BINARY +
                          " export model.json --format px4 --out px4-tc.params > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  for (const char* file : {"model.json", "thermocal_lut.h", "px4-tc.params"})
    EXPECT_EQ(WithoutTimes(Slurp(dir_ / ("out/u1/" + std::string(file)))),
              WithoutTimes(Slurp(single + "/" + file)))
        << file;
  const nlohmann::json unit = nlohmann::json::parse(Slurp(dir_ / "out/u1/unit.json"));
  EXPECT_EQ(unit.at("format"), "thermocal.batch-unit");
  EXPECT_EQ(unit.at("steps").size(), 7u);
  EXPECT_TRUE(fs::exists(dir_ / "out/u1/logs/fit.txt"));
  EXPECT_TRUE(fs::exists(dir_ / "out/bad/logs/check.txt"));  // kept for the diagnosis
  EXPECT_FALSE(fs::exists(dir_ / "out/bad/model.json"));

  // A rerun skips what is unchanged and redoes the units that ended in an error.
  const auto again = Batch();
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_EQ(Skipped(again.err), (std::vector<std::string>{"u1", "u2"})) << again.err;
  // fleet.json holds what the units' last runs recorded: the same, but for the run times of the
  // units redone.
  EXPECT_EQ(WithoutSeconds(Fleet()), WithoutSeconds(f));

  // A changed log: only its unit is redone. And a killed batch's leftovers: a half-built unit
  // is removed, a unit moved aside but not yet replaced is put back (and, unchanged, skipped).
  std::ofstream(dir_ / "u2.csv", std::ios::app) << "# appended comment\n";
  fs::create_directories(dir_ / "out/.partial-u1/logs");
  fs::rename(dir_ / "out/u1", dir_ / "out/.old-u1");
  const auto third = Batch();
  EXPECT_EQ(third.exit_code, 1) << third.err;
  EXPECT_EQ(Skipped(third.err), (std::vector<std::string>{"u1"})) << third.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/.partial-u1"));
  EXPECT_FALSE(fs::exists(dir_ / "out/.old-u1"));
  EXPECT_TRUE(fs::exists(dir_ / "out/u1/model.json"));
  // --force redoes everything.
  const auto forced = Batch(" --force");
  EXPECT_TRUE(Skipped(forced.err).empty()) << forced.err;
}

// Two shards into one directory (as a job array on a shared disk does), then --merge: the same
// fleet.json as one run over all units (apart from the units' run times), and each shard ran only
// its share.
TEST_F(BatchCli, ShardsMergedEqualOneRun) {
  const auto one = Batch();
  ASSERT_EQ(one.exit_code, 1) << one.err;
  const nlohmann::json single = Fleet();
  const std::string sharded = dir_ / "sharded";
  for (const char* k : {"1/2", "2/2"}) {
    const auto r =
        RunThermocal("batch " + (dir_ / "fleet.csv") + " --out " + sharded + " --shard " + k +
                         " --spec " + THERMOCAL_SOURCE_DIR + "/data/specs/consumer-mems.json",
                     dir_);
    EXPECT_EQ(r.exit_code, 1) << r.err;  // each shard holds one broken unit
  }
  // Shard 1/2 ran units 0 and 2 (u1, bad), shard 2/2 units 1 and 3 (u2, gone).
  const auto s1 = nlohmann::json::parse(Slurp(sharded + "/fleet-shard-1-of-2.json"));
  ASSERT_EQ(s1.at("units").size(), 2u);
  EXPECT_EQ(s1.at("units").at(0).at("unit"), "u1");
  EXPECT_EQ(s1.at("units").at(1).at("unit"), "bad");
  EXPECT_FALSE(fs::exists(sharded + "/fleet.json"));
  const auto m =
      RunThermocal("batch " + (dir_ / "fleet.csv") + " --out " + sharded + " --merge --spec " +
                       THERMOCAL_SOURCE_DIR + "/data/specs/consumer-mems.json",
                   dir_);
  EXPECT_EQ(m.exit_code, 1) << m.err;
  EXPECT_EQ(WithoutSeconds(nlohmann::json::parse(Slurp(sharded + "/fleet.json"))),
            WithoutSeconds(single));
  EXPECT_NE(
      RunThermocal("batch " + (dir_ / "fleet.csv") + " --out " + sharded + " --shard 3/2", dir_)
          .err.find("--shard 3/2: expected K/N with 1 <= K <= N"),
      std::string::npos);
}

TEST_F(BatchCli, AnInterruptedBatchLeavesNoHalfBuiltUnit) {
  std::ofstream(dir_ / "two.csv") << "unit,log\nu1,u1.csv\nu2,u2.csv\n";
  const std::string manifest = dir_ / "two.csv", out = dir_ / "out";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl(THERMOCAL_BINARY, THERMOCAL_BINARY, "-q", "batch", manifest.c_str(), "--out",
            out.c_str(), "--jobs", "1", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Wait until the first unit is being built (its fit step's log exists), then interrupt.
  const fs::path fit_log = fs::path(out) / ".partial-u1" / "logs" / "fit.txt";
  for (int i = 0; i < 3000 && !fs::exists(fit_log); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(fit_log));
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_FALSE(fs::exists(fs::path(out) / ".partial-u1"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "u1"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "u2"));
  const nlohmann::json f = Fleet();
  EXPECT_TRUE(f.at("interrupted"));
  EXPECT_EQ(f.at("counts").at("not_run"), 2);
  const auto again = RunThermocal("batch " + manifest + " --out " + out, dir_);
  EXPECT_NE(again.exit_code, 2) << again.err;
  EXPECT_TRUE(fs::exists(fs::path(out) / "u2" / "report" / "report.html"));
}

TEST_F(BatchCli, ABadManifestIsAnErrorOfTheBatch) {
  std::ofstream(dir_ / "m.csv") << "unit,log\nu 1,u1.csv\n";
  const auto r = RunThermocal("batch " + (dir_ / "m.csv") + " --out " + (dir_ / "o"), dir_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("m.csv:2:1: unit 'u 1'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o"));
}

}  // namespace
}  // namespace thermocal::cli
