#pragma once
/// \file cli_test_util.h
/// \brief Test utilities for tests that run the thermocal binary: a temporary directory that
/// removes itself, whole-file reads, the exit code of a shell command, a runner that captures the
/// exit code, stdout and stderr, and CliFixture, a test fixture of the three.
/// THERMOCAL_KEEP_TEST_DIR set in the environment keeps the directories (for a look at what a
/// failing test wrote).
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace thermocal::testing {

/// The whole file as bytes ("" when it cannot be opened).
inline std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A copy of the CSV `source` at `path` with a bad line ("12345.0,abc,...": a text value)
/// inserted at the first line start after 90 % of its bytes, i.e. after the streamed readers have
/// handed on their first chunks. False when `path` cannot be written.
inline bool WriteWithBadLineFarIn(const std::filesystem::path& source,
                                  const std::filesystem::path& path) {
  std::string text = Slurp(source);
  const std::size_t at = text.find('\n', text.size() * 9 / 10) + 1;
  text.insert(at, "12345.0,abc,1,2,3,4,5,6,7,8\n");
  std::ofstream out(path, std::ios::binary);
  out << text;
  return static_cast<bool>(out.flush());
}

/// A fresh directory under the system's temporary directory, removed with everything in it when
/// the object goes away. `tag` goes into the name (one per test suite keeps them apart).
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    static std::atomic<int> counter{0};
    path_ =
        std::filesystem::temp_directory_path() /
        ("thermocal-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    if (std::getenv("THERMOCAL_KEEP_TEST_DIR")) return;
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  /// A path inside the directory, as a string.
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

/// The exit code of a shell command run by std::system (-1 when it did not exit normally: a
/// signal).
inline int ShellExitCode(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// What a run of the binary gave.
struct RunResult {
  int exit_code = -1;  ///< -1 when the process did not exit normally (signal)
  std::string out, err;
};

/// Runs `THERMOCAL_BINARY <args>` through the shell, with stdout and stderr captured in files of
/// `dir`. `args` is pasted verbatim (quote paths with spaces yourself).
/// `env`, when given, is put before the command (shell assignments: "NAME='value' ...").
inline RunResult RunThermocal(const std::string& args, const TempDir& dir,
                              const std::string& env = "") {
  const std::string out = dir / ".run.out", err = dir / ".run.err";
  const std::string cmd = (env.empty() ? "" : env + " ") + std::string(THERMOCAL_BINARY) + " " +
                          args + " > '" + out + "' 2> '" + err + "'";
  RunResult r;
  r.exit_code = ShellExitCode(cmd);
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

/// `thermocal COMMAND --read streamed`, `--read whole` and `COMMAND` (auto) of `log`, each with
/// and without --json: every run exits 0 with the same stdout (and, with `same_stderr`, the same
/// stderr) as the whole read: a log that is its own 1 s block means (1 Hz or slower) streamed.
/// An unknown --read value exits 2.
inline void ExpectReadModesPrintTheSame(const std::string& command, const std::string& log,
                                        const TempDir& dir, bool same_stderr) {
  for (const std::string& json : {std::string(" --json"), std::string()}) {
    const RunResult w = RunThermocal(command + " --read whole" + json + " " + log, dir);
    ASSERT_EQ(w.exit_code, 0) << w.err;
    for (const std::string& read : {std::string(" --read streamed"), std::string()}) {
      const RunResult s = RunThermocal(command + read + json + " " + log, dir);
      ASSERT_EQ(s.exit_code, 0) << read << ": " << s.err;
      EXPECT_EQ(s.out, w.out) << command << read << json;
      if (same_stderr) {
        EXPECT_EQ(s.err, w.err) << command << read << json;
      }
    }
  }
  EXPECT_EQ(RunThermocal(command + " --read sometimes " + log, dir).exit_code, 2);
}

/// A fixture for tests that run the binary on files of their own: a fresh directory per test,
/// P(name) for a path in it, Run for the exit code with stdout and stderr.
class CliFixture : public ::testing::Test {
 protected:
  /// `tag` goes into the directory's name; `quiet` puts --quiet before every command.
  explicit CliFixture(const std::string& tag, bool quiet = false) : dir_(tag), quiet_(quiet) {}

  /// A path in the test's directory.
  std::string P(const std::string& name) const { return dir_ / name; }
  const TempDir& dir() const { return dir_; }

  /// Runs `thermocal [--quiet] <args>`; the exit code (-1 on a signal), stdout in *out and
  /// stderr in *err when given.
  int Run(const std::string& args, std::string* out, std::string* err) const {
    const RunResult r = RunThermocal((quiet_ ? "--quiet " : "") + args, dir_);
    if (out) *out = r.out;
    if (err) *err = r.err;
    return r.exit_code;
  }
  int Run(const std::string& args) const { return Run(args, nullptr, nullptr); }

 private:
  TempDir dir_;
  bool quiet_;
};

}  // namespace thermocal::testing
