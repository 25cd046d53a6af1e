// chamber::OutputFile, OutputDirectory (chamber/output_file.h) and RefuseOutputsOverInputs
// (chamber/output_guard.h) in-process: a regular target is replaced only at Commit() (through a
// hidden temporary beside it, which an exception or a SIGINT / SIGTERM removes), symbolic links
// and permissions are kept, device nodes and FIFOs are written through and stay what they are,
// /dev/full reports ENOSPC, "-" and /dev/stdout write the process's standard output, stale
// temporaries of dead processes are removed; the guard refuses an output that is an input by
// identity. Signals are tested in forked children (the exit status must be the signal's).
#include "chamber/output_file.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/output_guard.h"

namespace thermocal::chamber {
namespace {

namespace fs = std::filesystem;

class OutputFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("thermocal-output-file-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path P(const std::string& name) const { return dir_ / name; }
  static std::string Slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void Put(const fs::path& p, const std::string& text) {
    std::ofstream(p, std::ios::binary) << text;
  }
  /// Names in the directory that look like thermocal temporaries.
  std::vector<std::string> Temporaries() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.path().filename().string().find(".thermocal-tmp.") != std::string::npos)
        out.push_back(e.path().filename().string());
    return out;
  }
  /// A pid that is certainly not running: a child that has exited and been reaped.
  static pid_t DeadPid() {
    const pid_t pid = ::fork();
    if (pid == 0) ::_exit(0);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return pid;
  }

  fs::path dir_;
};

TEST_F(OutputFileTest, ARegularFileIsReplacedOnlyAtCommit) {
  const fs::path target = P("out.csv");
  Put(target, "previous\n");
  {
    OutputFile out(target.string());
    EXPECT_TRUE(out.replaces_by_rename());
    out.stream() << "new content\n";
    // Before Commit: the previous file is untouched, one hidden temporary beside it.
    EXPECT_EQ(Slurp(target), "previous\n");
    const auto tmp = Temporaries();
    ASSERT_EQ(tmp.size(), 1u);
    EXPECT_TRUE(tmp[0].starts_with(".out.csv.thermocal-tmp." + std::to_string(::getpid()) + "."))
        << tmp[0];
    out.Commit();
  }
  EXPECT_EQ(Slurp(target), "new content\n");
  EXPECT_TRUE(Temporaries().empty());
}

TEST_F(OutputFileTest, WithoutCommitNothingChangesAndNoTemporaryStays) {
  const fs::path target = P("model.json");
  Put(target, "previous\n");
  try {
    OutputFile out(target.string());
    out.stream() << "half a document";
    throw std::runtime_error("the work failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(Slurp(target), "previous\n");
  EXPECT_TRUE(Temporaries().empty());
  {
    OutputFile fresh(P("new.json").string());
    fresh.stream() << "x";
  }
  EXPECT_FALSE(fs::exists(P("new.json")));
  EXPECT_TRUE(Temporaries().empty());
}

TEST_F(OutputFileTest, ASymbolicLinkIsKeptAndItsFileReplacedWithItsMode) {
  fs::create_directories(P("real"));
  const fs::path file = P("real/data.csv");
  Put(file, "old");
  ::chmod(file.c_str(), 0640);
  fs::create_symlink("real/data.csv", P("link.csv"));
  WriteOutputFile(P("link.csv").string(), "new");
  EXPECT_TRUE(fs::is_symlink(P("link.csv")));
  EXPECT_EQ(Slurp(file), "new");
  struct stat st {};
  ASSERT_EQ(::stat(file.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640u);
  // A dangling link: the file is created where it points, the link stays.
  fs::create_symlink("real/created.csv", P("dangling.csv"));
  WriteOutputFile(P("dangling.csv").string(), "made");
  EXPECT_TRUE(fs::is_symlink(P("dangling.csv")));
  EXPECT_EQ(Slurp(P("real/created.csv")), "made");
}

TEST_F(OutputFileTest, DevNullIsWrittenThroughAndStaysADevice) {
  OutputFile out("/dev/null");
  EXPECT_FALSE(out.replaces_by_rename());
  out.stream() << std::string(1 << 20, 'x');
  out.Commit();
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST_F(OutputFileTest, DevFullReportsNoSpaceAndStaysADevice) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  std::string message;
  try {
    OutputFile out("/dev/full");
    out.stream() << std::string(1 << 17, 'x');  // more than the buffer: fails while writing
    out.Commit();
  } catch (const InputError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("/dev/full: cannot write: No space left on device"), std::string::npos)
      << message;
  // A short write fails at Commit's flush.
  try {
    OutputFile out("/dev/full");
    out.stream() << "short";
    out.Commit();
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos);
  }
  struct stat st {};
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST_F(OutputFileTest, AFifoIsWrittenThroughToItsReader) {
  const fs::path fifo = P("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = Slurp(fifo); });
  const std::string text(300000, 'z');
  WriteOutputFile(fifo.string(), text);
  reader.join();
  EXPECT_EQ(got, text);
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_TRUE(Temporaries().empty());
}

TEST_F(OutputFileTest, DirectoriesAndBlockDevicesAreRefused) {
  EXPECT_THROW(OutputFile(dir_.string()), InputError);
  EXPECT_THROW(OutputFile(P("no/such/dir/file").string()), InputError);
  for (const char* dev : {"/dev/loop0", "/dev/sda", "/dev/vda"}) {
    struct stat st {};
    if (::stat(dev, &st) == 0 && S_ISBLK(st.st_mode)) {
      EXPECT_THROW(OutputFile{dev}, InputError) << dev;
      break;
    }
  }
}

// Standard output redirected to a file for the duration of the test.
class RedirectStdout {
 public:
  explicit RedirectStdout(const fs::path& file) {
    std::fflush(stdout);
    saved_ = ::dup(STDOUT_FILENO);
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, STDOUT_FILENO);
    ::close(fd);
  }
  ~RedirectStdout() {
    std::fflush(stdout);
    ::dup2(saved_, STDOUT_FILENO);
    ::close(saved_);
  }

 private:
  int saved_ = -1;
};

TEST_F(OutputFileTest, DashAndDevStdoutWriteStandardOutputWithoutReplacingIt) {
  const fs::path file = P("stdout.txt");
  struct stat before {
  }, after{};
  {
    RedirectStdout r(file);
    ASSERT_EQ(::stat(file.c_str(), &before), 0);
    EXPECT_TRUE(IsStandardOutput("-"));
    EXPECT_TRUE(IsStandardOutput("/dev/stdout"));
    EXPECT_TRUE(IsStandardOutput(file.string()));  // the file stdout is: written through fd 1
    EXPECT_FALSE(IsStandardOutput(P("other").string()));
    WriteOutputFile("-", "one\n");
    OutputFile out("/dev/stdout");
    EXPECT_FALSE(out.replaces_by_rename());
    out.stream() << "two\n";
    out.Commit();
  }
  ASSERT_EQ(::stat(file.c_str(), &after), 0);
  EXPECT_EQ(before.st_ino, after.st_ino);  // the same file: written, not renamed onto
  EXPECT_EQ(Slurp(file), "one\ntwo\n");
  EXPECT_TRUE(Temporaries().empty());
}

TEST_F(OutputFileTest, StaleTemporariesOfDeadProcessesAreRemoved) {
  const pid_t dead = DeadPid();
  const std::string stale_file =
      ".out.csv.thermocal-tmp." + std::to_string(dead) + ".0123456789abcdef";
  const std::string stale_dir =
      ".out.csv.thermocal-tmp." + std::to_string(dead) + ".fedcba9876543210";
  const std::string alive =
      ".out.csv.thermocal-tmp." + std::to_string(::getppid()) + ".00000000000000aa";
  const std::string other =
      ".other.csv.thermocal-tmp." + std::to_string(dead) + ".0123456789abcdef";
  const std::string unrelated = ".out.csv.thermocal-tmp.notapid";
  for (const auto& n : {stale_file, alive, other, unrelated}) Put(P(n), "left over");
  fs::create_directories(P(stale_dir));
  Put(P(stale_dir) / "report.json", "{}");
  WriteOutputFile(P("out.csv").string(), "fresh");
  EXPECT_FALSE(fs::exists(P(stale_file)));
  EXPECT_FALSE(fs::exists(P(stale_dir)));
  EXPECT_TRUE(fs::exists(P(alive)));      // its process runs: maybe still writing
  EXPECT_TRUE(fs::exists(P(other)));      // another target's
  EXPECT_TRUE(fs::exists(P(unrelated)));  // not our name pattern
  EXPECT_EQ(Slurp(P("out.csv")), "fresh");
}

/// Runs `body` in a child that then raises `sig`; returns the child's wait status.
template <typename Body>
int InChildRaising(int sig, Body body) {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    body();
    ::raise(sig);
    ::_exit(99);  // not reached when the signal ends the process
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

TEST_F(OutputFileTest, SigintAndSigtermRemoveTheTemporaryAndEndWithTheSignal) {
  for (int sig : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(sig);
    const fs::path target = P("log.csv");
    Put(target, "previous\n");
    const int status = InChildRaising(sig, [&] {
      auto* out = new OutputFile(target.string());  // never destroyed: the signal ends the child
      out->stream() << std::string(200000, 'n');
    });
    ASSERT_TRUE(WIFSIGNALED(status)) << status;
    EXPECT_EQ(WTERMSIG(status), sig);
    EXPECT_EQ(Slurp(target), "previous\n");
    EXPECT_TRUE(Temporaries().empty());
  }
}

TEST_F(OutputFileTest, AnIgnoredSigintStaysIgnored) {
  const fs::path target = P("x.csv");
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::signal(SIGINT, SIG_IGN);
    OutputFile out(target.string());
    out.stream() << "kept";
    ::raise(SIGINT);  // ignored: the write goes on
    out.Commit();
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(Slurp(target), "kept");
}

TEST_F(OutputFileTest, OutputDirectoryIsSwappedInWholeAndRemovedOnSigint) {
  const fs::path report = P("report");
  fs::create_directories(report);
  Put(report / "report.json", "old");
  {
    OutputDirectory out(report.string());
    WriteOutputFile((fs::path(out.temporary_path()) / "report.json").string(), "new");
    EXPECT_EQ(Slurp(report / "report.json"), "old");  // untouched until Commit
    EXPECT_EQ(Temporaries().size(), 1u);
    out.Commit();
  }
  EXPECT_EQ(Slurp(report / "report.json"), "new");
  EXPECT_TRUE(Temporaries().empty());  // the previous directory is gone too
  {
    OutputDirectory abandoned(report.string());
    WriteOutputFile((fs::path(abandoned.temporary_path()) / "report.json").string(), "lost");
  }
  EXPECT_EQ(Slurp(report / "report.json"), "new");
  EXPECT_TRUE(Temporaries().empty());
  const int status = InChildRaising(SIGINT, [&] {
    auto* out = new OutputDirectory(report.string());
    WriteOutputFile((fs::path(out->temporary_path()) / "report.json").string(), "interrupted");
    WriteOutputFile((fs::path(out->temporary_path()) / "report.html").string(), "<html>");
  });
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGINT);
  EXPECT_EQ(Slurp(report / "report.json"), "new");
  EXPECT_TRUE(Temporaries().empty());
  // A new directory (nothing to replace) and a trailing slash.
  OutputDirectory fresh(P("fresh/").string());
  WriteOutputFile((fs::path(fresh.temporary_path()) / "a").string(), "a");
  fresh.Commit();
  EXPECT_EQ(Slurp(P("fresh/a")), "a");
}

// ---------------------------------------------------------------------------------------------
// RefuseOutputsOverInputs

std::string Refusal(const std::vector<RolePath>& in, const std::vector<RolePath>& out,
                    const std::vector<RolePath>& dirs = {}) {
  try {
    RefuseOutputsOverInputs(in, out, dirs);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST_F(OutputFileTest, GuardRefusesAnOutputThatIsAnInputByIdentity) {
  const std::string log = P("run.csv").string();
  Put(log, "data");
  fs::create_symlink("run.csv", P("sym.csv"));
  fs::create_hard_link(log, P("hard.csv"));
  for (const std::string& out :
       {log, P("sym.csv").string(), P("hard.csv").string(), (dir_ / "." / "run.csv").string()}) {
    SCOPED_TRACE(out);
    const std::string m =
        Refusal({{"model", P("none.json").string()}, {"log", log}}, {{"--out", out}});
    EXPECT_NE(m.find(out + ": the output (--out) is the same file as the input log " + log),
              std::string::npos)
        << m;
  }
  EXPECT_NE(Refusal({{"log", log}}, {{"--out", P("sym.csv").string()}}).find("through a"),
            std::string::npos);
  // Different files, new files, devices: fine.
  EXPECT_EQ(Refusal({{"log", log}}, {{"--out", P("new.csv").string()}}), "");
  EXPECT_EQ(Refusal({{"log", "/dev/null"}}, {{"--out", "/dev/null"}}), "");
  EXPECT_EQ(Refusal({{"log", log}}, {{"--out", "-"}}), "");  // stdout is not the log here
  EXPECT_EQ(Refusal({{"log", log}}, {}), "");
}

TEST_F(OutputFileTest, GuardRefusesTwoOutputsThatAreOneFile) {
  const std::string m =
      Refusal({}, {{"--out", P("a.csv").string()}, {"--truth", (dir_ / "." / "a.csv").string()}});
  EXPECT_NE(m.find("the outputs --out and --truth are the same file"), std::string::npos) << m;
  EXPECT_NE(Refusal({}, {{"--out", "-"}, {"--truth", "-"}}).find("same file"), std::string::npos);
  EXPECT_EQ(Refusal({}, {{"--out", P("a.csv").string()}, {"--truth", P("b.json").string()}}), "");
}

// One stream named as two inputs (`fit - -`, a FIFO twice) is refused: the second read would
// find it empty. Two regular files, the same one twice or a FIFO once are not refused.
TEST_F(OutputFileTest, GuardRefusesOneStreamNamedAsTwoInputs) {
  const fs::path fifo = P("stream");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string twice = Refusal({{"log", fifo.string()}, {"log", fifo.string()}}, {});
  EXPECT_NE(twice.find(fifo.string() + ": named twice (log and log): a stream (a pipe or FIFO) "
                                       "can be read only once; name it once"),
            std::string::npos)
      << twice;
  EXPECT_EQ(Refusal({{"log", fifo.string()}}, {}), "");
  const fs::path log = P("run.csv");
  Put(log, "data");
  EXPECT_EQ(Refusal({{"log", log.string()}, {"log", log.string()}}, {}), "");
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);  // standard input from a pipe, as `-` and /dev/stdin
  const std::string in = "/proc/self/fd/" + std::to_string(fds[0]);
  const std::string other = "/dev/fd/" + std::to_string(fds[0]);  // the same pipe, another name
  const std::string both = Refusal({{"log", in}, {"log", other}}, {});
  EXPECT_NE(both.find(other + ": the same stream as the log " + in), std::string::npos) << both;
  ::close(fds[0]);
  ::close(fds[1]);
}

TEST_F(OutputFileTest, GuardRefusesStandardOutputRedirectedToAnInput) {
  const fs::path log = P("run.csv");
  Put(log, "data");
  std::string implicit, dash, other;
  {
    RedirectStdout r(log);  // as `thermocal check run.csv >> run.csv` (truncated here; no matter)
    implicit = Refusal({{"log", log.string()}}, {});
    dash = Refusal({{"log", log.string()}}, {{"--out", "-"}});
    other = Refusal({{"log", P("other.csv").string()}}, {{"--out", "/dev/stdout"}});
  }
  EXPECT_NE(implicit.find("standard output: is the input log " + log.string()), std::string::npos)
      << implicit;
  EXPECT_NE(dash.find("--out - writes to it, and it is the input log"), std::string::npos) << dash;
  EXPECT_EQ(other, "");  // /dev/stdout as the output is standard output itself, not a second one
}

TEST_F(OutputFileTest, GuardRefusesAReportDirectoryThatIsOrHoldsAnInput) {
  fs::create_directories(P("rep/sub"));
  const std::string inside = P("rep/sub/run.csv").string();
  Put(inside, "data");
  const std::string model = P("model.json").string();
  Put(model, "{}");
  std::string m = Refusal({{"log", inside}}, {}, {{"--report", P("rep").string()}});
  EXPECT_NE(m.find("the output directory (--report) contains the input log " + inside),
            std::string::npos)
      << m;
  fs::create_hard_link(model, P("rep/report.json"));  // a hard link inside: the same file
  m = Refusal({{"model", model}}, {}, {{"--report", P("rep").string()}});
  EXPECT_NE(m.find("which is the input model " + model), std::string::npos) << m;
  m = Refusal({{"model", model}}, {}, {{"--report", model}});
  EXPECT_NE(m.find("the output directory (--report) is the input model"), std::string::npos) << m;
  fs::create_directory_symlink("rep", P("replink"));
  m = Refusal({{"log", inside}}, {}, {{"--report", P("replink").string()}});
  EXPECT_NE(m.find("contains the input log"), std::string::npos) << m;
  EXPECT_EQ(Refusal({{"log", inside}}, {}, {{"--report", P("elsewhere").string()}}), "");
}

}  // namespace
}  // namespace thermocal::chamber
