#pragma once
/// \file reader_test_util.h
/// \brief ReaderTest, the fixture of the reader's tests (reader_test, reader_units_test,
/// reader_bmi270_test, reader_robustness_test, reader_parallel_test): a temporary directory per
/// test, files written into it, the checks of an InputError's file:line:column and message, the
/// exact comparison of two reads (ExpectSameLog) and a read through a pipe (ReadThroughFifo).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "cli_test_util.h"

namespace thermocal::testing {

/// Values are parsed by std::from_chars (correctly rounded) and converted with one multiply-add,
/// so conversions agree with the same expression in the test to within a couple of ulps.
inline constexpr double kTight = 1e-12;

/// The canonical header of the small logs of the tests.
inline const std::string kHeader = "time_s,sensor_temp_c,gyro_x_rad_s\n";

class ReaderTest : public ::testing::Test {
 protected:
  /// Writes `content` (bytes as given) to `name` in the test's directory; returns its path.
  std::string Write(const std::string& name, const std::string& content) {
    const std::string p = (dir_ / name).string();
    std::ofstream f(p, std::ios::binary);
    f << content;
    f.close();
    EXPECT_TRUE(f.good()) << p;
    return p;
  }

  /// The InputError of reading `path` (fails the test when the read succeeds).
  static chamber::InputError ErrorOf(const std::string& path, const chamber::ReadOptions& o = {}) {
    try {
      chamber::ReadLog(path, o);
    } catch (const chamber::InputError& e) {
      return e;
    }
    ADD_FAILURE() << "no error reading " << path;
    return chamber::InputError("", "none");
  }

  static void ExpectHas(const chamber::InputError& e, const std::string& what) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
        << "expected '" << what << "' in: " << e.what();
  }

  /// Reads `content` and expects an InputError at line:column whose message starts with
  /// "file:line:column: " and contains `what`.
  void ExpectError(const std::string& content, const chamber::ReadOptions& o, std::size_t line,
                   std::size_t column, const std::string& what) {
    const std::string p = Write("bad.csv", content);
    try {
      chamber::ReadLog(p, o);
      ADD_FAILURE() << "no error for:\n" << content;
    } catch (const chamber::InputError& e) {
      EXPECT_EQ(e.file(), p);
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(e.column(), column) << e.what();
      const std::string prefix =
          p + ":" + std::to_string(line) + ":" + std::to_string(column) + ": ";
      EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
      ExpectHas(e, what);
    }
  }

  TempDir tmp_{"reader"};
  const std::filesystem::path dir_ = tmp_.path();  ///< the test's directory, removed after it
};

/// Everything a read produces, bit for bit: columns, metadata and where it was, the report.
inline void ExpectSameLog(const chamber::ChamberLog& a, const chamber::ChamberLog& b,
                          const std::string& what) {
  for (int c = 0; c < chamber::kNumColumns; ++c) {
    ASSERT_EQ(a.columns[c].size(), b.columns[c].size()) << what << " column " << c;
    for (std::size_t i = 0; i < a.columns[c].size(); ++i)
      ASSERT_EQ(std::memcmp(&a.columns[c][i], &b.columns[c][i], sizeof(double)), 0)
          << what << " column " << c << " row " << i;
  }
  EXPECT_EQ(a.metadata, b.metadata) << what;
  EXPECT_EQ(a.metadata_at, b.metadata_at) << what;
  EXPECT_EQ(chamber::ToJson(a.report).dump(), chamber::ToJson(b.report).dump()) << what;
  EXPECT_EQ(a.report.lines_total, b.report.lines_total) << what;
  EXPECT_EQ(a.report.comment_lines, b.report.comment_lines) << what;
  EXPECT_EQ(a.report.blank_lines, b.report.blank_lines) << what;
  EXPECT_EQ(a.report.warning_count, b.report.warning_count) << what;
  ASSERT_EQ(a.report.warnings.size(), b.report.warnings.size()) << what;
  for (std::size_t i = 0; i < a.report.warnings.size(); ++i) {
    EXPECT_EQ(a.report.warnings[i].line, b.report.warnings[i].line) << what;
    EXPECT_EQ(a.report.warnings[i].column, b.report.warnings[i].column) << what;
    EXPECT_EQ(a.report.warnings[i].message, b.report.warnings[i].message) << what;
  }
  ASSERT_EQ(a.report.skipped.size(), b.report.skipped.size()) << what;
  for (std::size_t i = 0; i < a.report.skipped.size(); ++i) {
    EXPECT_EQ(a.report.skipped[i].line, b.report.skipped[i].line) << what;
    EXPECT_EQ(a.report.skipped[i].column, b.report.skipped[i].column) << what;
    EXPECT_EQ(a.report.skipped[i].reason, b.report.skipped[i].reason) << what;
  }
  ASSERT_EQ(a.report.gaps.size(), b.report.gaps.size()) << what;
  for (std::size_t i = 0; i < a.report.gaps.size(); ++i) {
    EXPECT_EQ(a.report.gaps[i].row, b.report.gaps[i].row) << what;
    EXPECT_EQ(a.report.gaps[i].line, b.report.gaps[i].line) << what;
  }
  EXPECT_EQ(a.report.sha256, b.report.sha256) << what;
  EXPECT_EQ(a.report.encoding, b.report.encoding) << what;
}

/// The forked writer of ThroughFifo: `path` copied into `fifo` with system calls only (what a
/// child of a multi-threaded process may call before it exits: no stream objects, no allocation),
/// every short write and EINTR retried. Returns the exit status: 0, or 10 + the step that failed.
inline int CopyToFifo(const char* path, const char* fifo) {
  const int in = ::open(path, O_RDONLY | O_CLOEXEC);
  if (in < 0) return 11;
  const int out = ::open(fifo, O_WRONLY | O_CLOEXEC);
  if (out < 0) return 12;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(in, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return 13;
    if (n == 0) break;
    for (ssize_t done = 0; done < n;) {
      const ssize_t w = ::write(out, buf + done, static_cast<std::size_t>(n - done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) return 14;
      done += w;
    }
  }
  return ::close(out) == 0 ? 0 : 15;
}

/// `read(fifo)` while a child process writes `path` into the named pipe `fifo` (created here).
template <typename Read>
chamber::ChamberLog ThroughFifo(const std::string& path, const std::string& fifo, Read read) {
  if (::mkfifo(fifo.c_str(), 0600) != 0) throw std::runtime_error("mkfifo " + fifo);
  const pid_t child = ::fork();
  if (child == 0) _exit(CopyToFifo(path.c_str(), fifo.c_str()));
  chamber::ChamberLog log = read(fifo);
  int status = 0;
  ::waitpid(child, &status, 0);
  // A writer that stopped early would hand the reader a shorter log: say why.
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "the writer of " << fifo << ": "
      << (WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status))
                            : "signal " + std::to_string(WTERMSIG(status)));
  return log;
}

/// `path` read through the named pipe `fifo` (created here), written by a child process: the
/// reader's path for pipes and stdin.
inline chamber::ChamberLog ReadThroughFifo(const std::string& path, const std::string& fifo,
                                           const chamber::ReadOptions& o) {
  return ThroughFifo(path, fifo, [&](const std::string& f) { return chamber::ReadLog(f, o); });
}

}  // namespace thermocal::testing
