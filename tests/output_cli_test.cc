// Output-path misuse and interrupted writes through the binary (THERMOCAL_BINARY): every command
// refuses, before reading anything, an output that is one of its inputs (the same path, a
// symbolic link, a hard link, standard output redirected to it, a report directory holding it):
// exit 2, one message naming both, the input byte-identical, nothing written. Device nodes stay
// device nodes (/dev/null written through, /dev/full and a closed pipe give exit 2 with the
// system's message), FIFOs and "-" are written through. A `compensate` of a large simulated log
// killed while writing (polled until its temporary exists) leaves the previous output
// byte-identical: no temporary after SIGINT / SIGTERM (exit status = the signal), and after
// SIGKILL a leftover that the next run removes.
//
// Data: tests/validate_test_data.h (a 1 Hz run and its true model), copies of data/ files, and a
// 5 Hz run from `thermocal simulate` (13 MB: its corrected copy takes ~0.5 s to write).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_test_util.h"
#include "validate_test_data.h"

extern char** environ;

namespace thermocal {
namespace {

namespace fs = std::filesystem;

class OutputCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() /
                        ("thermocal-output-cli-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    WriteValidateTestData(*dir_, 1);  // run0.csv, model.json
    const fs::path data = fs::path(THERMOCAL_SOURCE_DIR) / "data";
    fs::copy_file(data / "profiles/standard.json", P("profile.json"));
    fs::copy_file(data / "sensors/consumer-mems.json", P("sensor.json"));
    fs::copy_file(data / "specs/consumer-mems.json", P("spec.json"));
    fs::copy_file(data / "column-maps/bmi270.json", P("map.json"));
    std::ofstream(P("lag.json")) << "{}\n";
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path P(const std::string& name) { return *dir_ / name; }
  static std::string Q(const std::string& name) { return P(name).string(); }

  /// Runs `thermocal -q <args>` through the shell; returns the exit code, stdout and stderr in
  /// `out` / `err`. `args` may redirect stdout itself (`>> file`): the shell applies redirections
  /// left to right, so the capture's come first and theirs win.
  static int Run(const std::string& args, std::string* out = nullptr, std::string* err = nullptr) {
    std::ofstream(P("cmd.out")).close();
    const std::string cmd = std::string(THERMOCAL_BINARY) + " > " + Q("cmd.out") + " 2> " +
                            Q("cmd.err") + " -q " + args;
    const int code = testing::ShellExitCode(cmd);
    if (out) *out = Slurp(P("cmd.out"));
    if (err) *err = Slurp(P("cmd.err"));
    return code;
  }
  /// Names in the test directory that are thermocal temporaries.
  static std::vector<std::string> Temporaries() {
    std::vector<std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(*dir_))
      if (e.path().filename().string().find(".thermocal-tmp.") != std::string::npos)
        out.push_back(e.path().string());
    return out;
  }

  static fs::path* dir_;
};
fs::path* OutputCli::dir_ = nullptr;

struct Misuse {
  std::string args;    // after "thermocal -q"
  std::string victim;  // the input named as an output
  std::string expect;  // in the one message
};

TEST_F(OutputCli, EveryCommandRefusesAnOutputThatIsAnInput) {
  fs::create_symlink(Q("run0.csv"), P("link.csv"));
  fs::create_hard_link(Q("model.json"), P("hard.json"));
  fs::create_directories(P("rep"));
  fs::copy_file(Q("run0.csv"), P("rep/run.csv"));
  const std::string m = Q("model.json"), log = Q("run0.csv");
  const std::string same = "is the same file as the input";
  const std::vector<Misuse> cases = {
      {"compensate " + m + " " + log + " --out " + log, log, same + " log " + log},
      {"compensate " + m + " " + log + " --out " + m, m, same + " model " + m},
      {"compensate " + m + " " + log + " --out " + Q("link.csv"), log, same + " log " + log},
      {"compensate " + m + " " + log + " --column-map " + Q("map.json") + " --out " + Q("map.json"),
       Q("map.json"), same + " column map"},
      {"fit " + log + " --out " + log, log, same + " log " + log},
      {"fit " + log + " --lag " + Q("lag.json") + " --out " + Q("lag.json"), Q("lag.json"),
       same + " lag model"},
      {"lag " + log + " --out " + log, log, same + " log " + log},
      {"lut " + m + " --format csv --out " + m, m, same + " model " + m},
      {"lut " + m + " --format csv --out " + Q("hard.json"), m, same + " model " + m},
      {"export " + m + " --format px4 --out " + m, m, same + " model " + m},
      {"segment " + log + " --out " + log, log, same + " log " + log},
      {"simulate --profile " + Q("profile.json") + " --sensor " + Q("sensor.json") + " --out " +
           Q("profile.json"),
       Q("profile.json"), same + " profile"},
      {"simulate --profile " + Q("profile.json") + " --sensor " + Q("sensor.json") + " --out " +
           Q("sim.csv") + " --truth " + Q("sensor.json"),
       Q("sensor.json"), same + " sensor"},
      {"simulate --profile " + Q("profile.json") + " --sensor " + Q("sensor.json") + " --out " +
           Q("sim.csv") + " --truth " + Q("sim.csv"),
       Q("sensor.json"), "the outputs --out and --truth are the same file"},
      {"validate " + m + " " + log + " --spec " + Q("spec.json") + " --report " + Q("spec.json"),
       Q("spec.json"), "the output directory (--report) is the input spec"},
      {"validate " + m + " " + Q("rep/run.csv") + " --report " + Q("rep"), Q("rep/run.csv"),
       "the output directory (--report) contains the input log " + Q("rep/run.csv")},
      {"check " + log + " >> " + log, log, "standard output: is the input log " + log},
      {"compensate " + m + " " + log + " --out - >> " + log, log,
       "--out - writes to it, and it is the input log " + log},
  };
  for (const Misuse& c : cases) {
    SCOPED_TRACE(c.args);
    const std::string before = Slurp(c.victim);
    const auto mtime = fs::last_write_time(c.victim);
    std::string out, err;
    EXPECT_EQ(Run(c.args, &out, &err), 2);
    EXPECT_EQ(Count(err, "\n"), 1u) << err;  // one message
    EXPECT_TRUE(err.starts_with("thermocal: error: ")) << err;
    EXPECT_NE(err.find(c.expect), std::string::npos) << err;
    EXPECT_EQ(out, "");
    EXPECT_EQ(Slurp(c.victim), before);
    EXPECT_EQ(fs::last_write_time(c.victim), mtime);
    EXPECT_FALSE(fs::exists(P("sim.csv")));
    EXPECT_TRUE(Temporaries().empty());
  }
  EXPECT_TRUE(fs::is_symlink(P("link.csv")));
  EXPECT_EQ(fs::hard_link_count(P("hard.json")), 2u);
}

TEST_F(OutputCli, DeviceNodesAreWrittenThroughAndStayDevices) {
  const std::string lut = "lut " + Q("model.json") + " --format csv --out ";
  std::string out, err;
  EXPECT_EQ(Run(lut + "/dev/null", &out, &err), 0) << err;
  if (fs::exists("/dev/full")) {
    EXPECT_EQ(Run(lut + "/dev/full", &out, &err), 2);
    EXPECT_NE(err.find("thermocal: error: /dev/full: cannot write: No space left on device"),
              std::string::npos)
        << err;
    EXPECT_EQ(Count(err, "\n"), 1u) << err;
    EXPECT_EQ(
        Run("compensate " + Q("model.json") + " " + Q("run0.csv") + " --out /dev/full", &out, &err),
        2);
    EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
    // Standard output on a full device: the summary cannot be written either.
    EXPECT_EQ(Run("check " + Q("run0.csv") + " > /dev/full", &out, &err), 2);
    EXPECT_NE(err.find("standard output: cannot write: No space left on device"), std::string::npos)
        << err;
  }
  for (const char* dev : {"/dev/null", "/dev/full"}) {
    struct stat st {};
    if (::stat(dev, &st) == 0) {
      EXPECT_TRUE(S_ISCHR(st.st_mode)) << dev << " was replaced";
    }
  }
}

TEST_F(OutputCli, DashAndDevStdoutAndFifosWriteThrough) {
  const std::string lut = "lut " + Q("model.json") + " --format json --out ";
  std::string file_out, out, err;
  ASSERT_EQ(Run(lut + Q("lut.json"), &file_out), 0);
  const std::string expect = Slurp(P("lut.json"));
  ASSERT_FALSE(expect.empty());
  // "-": the table on stdout, the summary on stderr.
  EXPECT_EQ(Run(lut + "-", &out, &err), 0) << err;
  EXPECT_EQ(out, expect);
  EXPECT_NE(err.find(" -> - (json)"), std::string::npos) << err;
  EXPECT_EQ(Run(lut + "/dev/stdout", &out, &err), 0) << err;
  EXPECT_EQ(out, expect);
  const std::string comp = "compensate " + Q("model.json") + " " + Q("run0.csv") + " --out ";
  ASSERT_EQ(Run(comp + Q("comp.csv")), 0);
  EXPECT_EQ(Run(comp + "-", &out, &err), 0) << err;
  EXPECT_EQ(out, Slurp(P("comp.csv")));
  EXPECT_NE(err.find("corrected log written to -"), std::string::npos) << err;
  // A FIFO: written through to its reader, still a FIFO afterwards.
  const fs::path fifo = P("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = Slurp(fifo); });
  EXPECT_EQ(Run(lut + fifo.string(), &out, &err), 0) << err;
  reader.join();
  EXPECT_EQ(got, expect);
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_TRUE(Temporaries().empty());
}

TEST_F(OutputCli, AClosedPipeIsAnErrorWithTheMessage) {
  // The corrected log (~1 MB) is more than a pipe holds: `head` closes it after 100 bytes.
  const std::string cmd = "bash -c '" + std::string(THERMOCAL_BINARY) + " -q compensate " +
                          Q("model.json") + " " + Q("run0.csv") + " --out - 2> " + Q("pipe.err") +
                          " | head -c 100 > /dev/null; exit ${PIPESTATUS[0]}'";
  const int st = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 2);
  const std::string err = Slurp(P("pipe.err"));
  EXPECT_NE(err.find("thermocal: error: standard output: cannot write: Broken pipe"),
            std::string::npos)
      << err;
}

// ---------------------------------------------------------------------------------------------
// Interrupted writes

class InterruptedWrite : public OutputCli {
 protected:
  static void SetUpTestSuite() {
    OutputCli::SetUpTestSuite();
    const std::string cmd = std::string(THERMOCAL_BINARY) + " -q simulate --profile " +
                            Q("profile.json") + " --sensor " + Q("sensor.json") +
                            " --rate-hz 5 --seed 3 --out " + Q("big.csv");
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }

  /// Starts `thermocal -q compensate model.json big.csv --out out.csv`; returns its pid.
  static pid_t StartCompensate() {
    std::vector<std::string> args = {THERMOCAL_BINARY, "-q",    "compensate", Q("model.json"),
                                     Q("big.csv"),     "--out", Q("out.csv")};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, Q("kill.err").c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, THERMOCAL_BINARY, &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    return rc == 0 ? pid : -1;
  }

  /// Polls (every ms, up to 30 s) until the process's temporary for out.csv exists.
  static bool WaitForTemporary(pid_t pid) {
    const std::string prefix = ".out.csv.thermocal-tmp." + std::to_string(pid) + ".";
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < end) {
      for (const auto& e : fs::directory_iterator(*dir_))
        if (e.path().filename().string().starts_with(prefix)) return true;
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) return false;  // finished before: too fast
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }

  /// Kills compensate with `sig` while it writes; returns its wait status.
  static int KillWhileWriting(int sig) {
    const pid_t pid = StartCompensate();
    EXPECT_GT(pid, 0);
    if (pid <= 0) return -1;
    const bool writing = WaitForTemporary(pid);
    EXPECT_TRUE(writing) << "the temporary never appeared: " << Slurp(P("kill.err"));
    if (writing) ::kill(pid, sig);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return status;
  }
};

const std::string kPrevious = "time_s,gyro_x_rad_s\n0,0.001\n1,0.002\n";  // the previous output

TEST_F(InterruptedWrite, SigintAndSigtermLeaveThePreviousOutputAndNoTemporary) {
  for (int sig : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(sig);
    std::ofstream(P("out.csv"), std::ios::binary) << kPrevious;
    const int status = KillWhileWriting(sig);
    ASSERT_TRUE(WIFSIGNALED(status)) << status;
    EXPECT_EQ(WTERMSIG(status), sig);  // the default action, re-raised after the clean-up
    EXPECT_EQ(Slurp(P("out.csv")), kPrevious);
    EXPECT_TRUE(Temporaries().empty());
  }
}

TEST_F(InterruptedWrite, SigkillLeavesThePreviousOutputAndTheNextRunCleansUp) {
  std::ofstream(P("out.csv"), std::ios::binary) << kPrevious;
  const int status = KillWhileWriting(SIGKILL);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
  EXPECT_EQ(Slurp(P("out.csv")), kPrevious);
  const std::vector<std::string> left = Temporaries();
  ASSERT_EQ(left.size(), 1u);  // SIGKILL cannot be caught: its temporary stays, hidden
  EXPECT_TRUE(fs::path(left[0]).filename().string().starts_with(".out.csv.thermocal-tmp."));
  // The next run is not disturbed by it, writes the output and removes the leftover.
  std::string err;
  ASSERT_EQ(Run("compensate " + Q("model.json") + " " + Q("big.csv") + " --out " + Q("out.csv"),
                nullptr, &err),
            0)
      << err;
  EXPECT_TRUE(Slurp(P("out.csv")).find("temp_clamped") != std::string::npos);
  EXPECT_TRUE(Temporaries().empty());
}

}  // namespace
}  // namespace thermocal
