#pragma once
/// \file reader_test_util.h
/// \brief ReaderTest, the fixture of the reader's tests (reader_test, reader_units_test,
/// reader_bmi270_test, reader_robustness_test): a temporary directory per test, files written into
/// it, and the checks of an InputError's file:line:column and message.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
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

}  // namespace thermocal::testing
