// The Slurm round trip of issue 12: a batch of simulated units submitted as a job array of three
// shards (scripts/slurm/submit.sh) to a throwaway one-node cluster started for the test
// (scripts/slurm/local-cluster.sh: munged, slurmctld and slurmd as root from a temporary
// directory, non-default ports, stopped by their pids), merged by the dependent job, and compared
// with the same batch run on this machine in one go; and the GNU parallel recipe of docs/batch.md
// the same way. Skipped (with the reason) when not root or when slurm-wlm, munge or parallel are
// not installed; scripts/install-deps.sh installs them.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "batch_test_util.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "profile_test_util.h"

namespace thermocal {
namespace {

namespace fs = std::filesystem;
using thermocal::testing::RunResult;
using thermocal::testing::RunThermocal;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

bool Installed(const char* exe) {
  return std::system(
             ("command -v " + std::string(exe) + " > /dev/null 2>&1 || test -x /usr/sbin/" + exe)
                 .c_str()) == 0;
}

int Shell(const std::string& cmd) { return testing::ShellExitCode(cmd); }

using thermocal::testing::WithoutTimes;

// fleet.json without the units' run times.
nlohmann::json Fleet(const std::string& dir) {
  nlohmann::json f = nlohmann::json::parse(Slurp(dir + "/fleet.json"));
  for (auto& u : f.at("units")) u.erase("seconds");
  return f;
}

constexpr int kUnits = 12;

std::string Script(const std::string& name) {
  return std::string(THERMOCAL_SOURCE_DIR) + "/scripts/slurm/" + name;
}

std::string Spec() {
  return std::string(" --spec ") + THERMOCAL_SOURCE_DIR + "/data/specs/consumer-mems.json";
}

// The units and their batch on this machine, made once for both tests (ctest runs this file as
// one process, tests/CMakeLists.txt).
class SlurmRoundTrip : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("slurm");
    // Twelve units of the bundled sensor type on a short profile (0.5 Hz, 2.8 h), one log each.
    const chamber::Profile p = thermocal::testing::ProfileFromSteps(
        25, {{10, 0}, {-10, 1.0}, {15, 0}, {50, 1.0}, {15, 0}, {25, 1.0}, {10, 0}});
    const chamber::SensorDescription s =
        chamber::LoadSensor(THERMOCAL_SOURCE_DIR "/data/sensors/consumer-mems.json");
    std::ofstream manifest(*dir_ / "fleet.csv");
    manifest << "unit,log\n";
    for (int unit = 1; unit <= kUnits; ++unit) {
      chamber::SimulationOptions o;
      o.rate_hz = 0.5;
      o.seed = static_cast<std::uint64_t>(100 + unit);
      const std::string name = std::string("u").append(std::to_string(unit));
      chamber::WriteCanonicalCsvFile(*dir_ / (name + ".csv"), chamber::Simulate(p, s, o).log);
      manifest << name << "," << name << ".csv\n";
    }
    manifest.close();
    local_ = new RunResult(RunThermocal(
        "batch " + (*dir_ / "fleet.csv") + " --out " + (*dir_ / "local") + " --jobs 2" + Spec(),
        *dir_));
  }
  static void TearDownTestSuite() {
    delete local_;
    delete dir_;
  }
  void SetUp() override {
    ASSERT_TRUE(local_->exit_code == 0 || local_->exit_code == 1) << local_->err;
    ASSERT_EQ(Fleet(*dir_ / "local").at("counts").at("units"), kUnits);
  }
  void TearDown() override {
    if (!cluster_started_) return;
    if (HasFailure()) Shell("bash " + Script("local-cluster.sh") + " logs " + (*dir_ / "cluster"));
    EXPECT_EQ(Shell("bash " + Script("local-cluster.sh") + " stop " + (*dir_ / "cluster")), 0);
    // The daemons are gone: their pid files were removed after each one exited.
    for (const char* pid : {"munged.pid", "slurmctld.pid", "slurmd.pid"})
      EXPECT_FALSE(fs::exists(*dir_ / ("cluster/run/" + std::string(pid)))) << pid;
  }

  // Every unit's outputs in `dir` equal the local run's, apart from the run times.
  static void ExpectSameUnits(const std::string& dir) {
    for (int unit = 1; unit <= kUnits; ++unit) {
      const std::string u = "/u" + std::to_string(unit) + "/";
      for (const char* file : {"model.json", "thermocal_lut.h", "px4-tc.params"})
        EXPECT_EQ(WithoutTimes(Slurp(dir + u + file)),
                  WithoutTimes(Slurp((*dir_ / "local") + u + file)))
            << dir << u << file;
    }
  }

  static TempDir* dir_;
  static RunResult* local_;
  bool cluster_started_ = false;
};

TempDir* SlurmRoundTrip::dir_ = nullptr;
RunResult* SlurmRoundTrip::local_ = nullptr;

TEST_F(SlurmRoundTrip, AJobArrayOfThreeShardsMergedEqualsOneLocalBatch) {
  if (::geteuid() != 0) GTEST_SKIP() << "the one-node test cluster runs its daemons as root";
  for (const char* exe : {"munged", "slurmctld", "slurmd", "sbatch", "scontrol"})
    if (!Installed(exe))
      GTEST_SKIP() << exe << " is not installed (scripts/install-deps.sh installs it)";

  // A port pair of its own per test process, so that runs in other checkouts do not collide.
  const int port = 20000 + 2 * static_cast<int>(::getpid() % 5000);
  cluster_started_ = true;
  ASSERT_EQ(
      Shell("THERMOCAL_SLURM_PORT=" + std::to_string(port) + " bash " + Script("local-cluster.sh") +
            " start " + (*dir_ / "cluster") + " > " + (*dir_ / "cluster.env")),
      0)
      << Slurp(*dir_ / "cluster.env");
  ::setenv("SLURM_CONF", (*dir_ / "cluster/slurm.conf").c_str(), 1);

  const int submitted =
      Shell("bash " + Script("submit.sh") + " " + (*dir_ / "fleet.csv") + " " + (*dir_ / "slurm") +
            " --shards 3 --cpus-per-task 1 --thermocal " + THERMOCAL_BINARY + " --wait --" +
            Spec() + " > " + (*dir_ / "submit.out") + " 2>&1");
  ::unsetenv("SLURM_CONF");
  EXPECT_EQ(submitted, local_->exit_code) << Slurp(*dir_ / "submit.out");
  for (int k = 1; k <= 3; ++k)
    EXPECT_TRUE(fs::exists(*dir_ / ("slurm/fleet-shard-" + std::to_string(k) + "-of-3.json"))) << k;
  ASSERT_TRUE(fs::exists(*dir_ / "slurm/fleet.json")) << Slurp(*dir_ / "submit.out");
  EXPECT_EQ(Fleet(*dir_ / "slurm"), Fleet(*dir_ / "local"));
  ExpectSameUnits(*dir_ / "slurm");
}

TEST_F(SlurmRoundTrip, TheGnuParallelRecipeGivesTheSameFleet) {
  if (!Installed("parallel"))
    GTEST_SKIP() << "GNU parallel is not installed (scripts/install-deps.sh installs it)";
  // docs/batch.md: three shards as three processes, then the merge.
  const std::string batch = std::string(THERMOCAL_BINARY) + " -q batch " + (*dir_ / "fleet.csv") +
                            " --out " + (*dir_ / "par") + Spec();
  Shell("parallel --will-cite -j 2 " + batch + " --jobs 1 --shard {}/3 ::: 1 2 3 > " +
        (*dir_ / "par.out") + " 2>&1");
  EXPECT_EQ(Shell(batch + " --merge > " + (*dir_ / "merge.out") + " 2>&1"), local_->exit_code)
      << Slurp(*dir_ / "merge.out");
  EXPECT_EQ(Fleet(*dir_ / "par"), Fleet(*dir_ / "local"));
  ExpectSameUnits(*dir_ / "par");
}

}  // namespace
}  // namespace thermocal
