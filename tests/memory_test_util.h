#pragma once
// Shared by the tests that bound memory (reader_robustness_test, reader_stream_test,
// compensate_stream_test): the process's peak RSS, whether AddressSanitizer is on, and a long
// canonical log written in blocks.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <string>

#include <fmt/core.h>

// AddressSanitizer keeps freed memory in quarantine (256 MB by default): the chunks freed as the
// rows stream past stay resident, so under it the peak RSS measures the quarantine, not the code.
#if defined(__SANITIZE_ADDRESS__)
#define THERMOCAL_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define THERMOCAL_ASAN 1
#endif
#endif

/// In a TEST body: skips a test that measures the peak RSS of streaming under AddressSanitizer
/// (its quarantine keeps the streamed chunks resident; the Release pass runs the test).
#ifdef THERMOCAL_ASAN
#define THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN() \
  GTEST_SKIP() << "peak RSS under AddressSanitizer is its quarantine (the Release pass runs this)"
#else
#define THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN() static_cast<void>(0)
#endif

namespace thermocal::testing {

/// Peak resident memory of this process so far, bytes.
inline std::size_t PeakRss() {
  struct rusage u {};
  ::getrusage(RUSAGE_SELF, &u);
  return static_cast<std::size_t>(u.ru_maxrss) * 1024;
}

/// Expects the peak RSS to have grown by less than `limit` bytes since `before` (a PeakRss()).
/// Not checked under AddressSanitizer: its quarantine keeps every freed block resident (up to
/// 256 MB), so there the peak is the sum of what was allocated since, not what was in use; the
/// Release pass of the same test checks it.
inline void ExpectPeakGrowthBelow(std::size_t before, std::size_t limit) {
#ifndef THERMOCAL_ASAN
  const std::size_t now = PeakRss();
  EXPECT_LT(now - std::min(now, before), limit) << "bytes of peak RSS growth";
#else
  (void)before;
  (void)limit;
#endif
}

/// Writes `rows` rows of time, case and sensor temperature (sensor = case + 1, the case rising by
/// `temp_step_c` per row and starting again every 100 000 rows), three gyros and accel_z to
/// `path`, every `dt_s`; the time with `time_decimals` decimals. Fails the test on a write error.
inline void WriteLongLog(const std::string& path, std::size_t rows, double dt_s, int time_decimals,
                         double temp_step_c) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr) << path;
  std::fputs(
      "time_s,case_temp_c,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_z_m_s2\n", f);
  std::string buf;
  for (std::size_t i = 0; i < rows; ++i) {
    const double temp = 20.0 + temp_step_c * static_cast<double>(i % 100'000);
    buf += fmt::format("{:.{}f},{:.3f},{:.4f},0.001,-0.002,0.0005,9.80665\n",
                       dt_s * static_cast<double>(i), time_decimals, temp, temp + 1.0);
    if (buf.size() > (1u << 20)) {
      ASSERT_EQ(std::fwrite(buf.data(), 1, buf.size(), f), buf.size());
      buf.clear();
    }
  }
  ASSERT_EQ(std::fwrite(buf.data(), 1, buf.size(), f), buf.size());
  ASSERT_EQ(std::fclose(f), 0);
}

/// The two logs of a test of memory against the rows: `short.csv` of `short_rows` rows and
/// `long.csv` of `long_rows` rows in `dir`, as WriteLongLog at 100 Hz (time with 2 decimals, the
/// case rising 1e-4 degC per row). Fails the test on a write error (check HasFatalFailure).
struct ShortAndLongLogs {
  std::string short_log, long_log;
};
inline ShortAndLongLogs WriteShortAndLongLogs(const std::string& dir, std::size_t short_rows,
                                              std::size_t long_rows) {
  ShortAndLongLogs logs{dir + "/short.csv", dir + "/long.csv"};
  WriteLongLog(logs.short_log, short_rows, 0.01, 2, 1e-4);
  if (!::testing::Test::HasFatalFailure()) WriteLongLog(logs.long_log, long_rows, 0.01, 2, 1e-4);
  return logs;
}

}  // namespace thermocal::testing
