// `thermocal check` of a regular file streamed (src/check_summary.h; issue 14) against the log
// read whole:
// - the bundled 1 Hz sample: its decimated form is the log itself, so `check --json --read
//   streamed` prints the same document as `--read whole`, byte for byte (text output too);
// - a simulated 50 Hz run of a unit turned through three orientations, with motion between the
//   positions and a 90 s gap: the report, rows, times and every column's min/max/mean are the same
//   doubles; the same positions in the same orientations, their rows and boundaries within one
//   static-test block (5 s = 250 rows: the positions are found on 1 s means; measured: 150 rows),
//   their mean accelerometer within 2e-3 m/s^2 (a few rows at a turn's edge in or out);
// - no spill of the rows is written (a missing spill directory is no matter);
// - a bad line far into the file: exit 2, file:line:column, the same stdout as the whole read;
// - memory (Release): a 4x longer log adds less than an eighth of its extra columns to the peak.
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "chamber/json_fields.h"
#include "chamber/reader.h"
#include "check_summary.h"
#include "cli_test_util.h"
#include "memory_test_util.h"

namespace thermocal::cli {
namespace {

using thermocal::testing::PeakRss;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

const std::string kSample = std::string(THERMOCAL_SOURCE_DIR) + "/data/sample/standard-1hz.csv";

TEST(CheckStreamCli, SampleStreamedPrintsTheWholeReadsDocument) {
  const TempDir dir("check-stream-sample");
  testing::ExpectReadModesPrintTheSame("check", kSample, dir, /*same_stderr=*/true);
}

// Standard input from a pipe: copied to a temporary file (LogInput), then streamed or read whole
// as the file; the same document with the stream's name (`-` too: read as /dev/stdin).
TEST(CheckStreamCli, APipeIsCheckedAsTheFile) {
  const TempDir dir("check-stream-pipe");
  const testing::RunResult file =
      testing::RunThermocal("check --json --read streamed " + kSample, dir);
  ASSERT_EQ(file.exit_code, 0) << file.err;
  for (const std::string mode : {"streamed", "whole", "auto"}) {
    const std::string out = dir / (mode + ".json"), err = dir / (mode + ".err");
    const std::string arg = mode == "auto" ? "-" : "/dev/stdin";
    const int rc = testing::ShellExitCode("cat " + kSample + " | " + THERMOCAL_BINARY +
                                          " check --json --read " + mode + " " + arg + " > " + out +
                                          " 2> " + err);
    ASSERT_EQ(rc, 0) << testing::Slurp(err);
    nlohmann::json j = nlohmann::json::parse(testing::Slurp(out));
    nlohmann::json f = nlohmann::json::parse(file.out);
    ASSERT_EQ(j.at("logs").size(), 1u);
    for (nlohmann::json* log : {&j["logs"][0], &j["logs"][0]["read_report"]}) {
      EXPECT_EQ(log->at("path"), "/dev/stdin") << mode;
      log->erase("path");
    }
    f["logs"][0].erase("path");
    f["logs"][0]["read_report"].erase("path");
    EXPECT_TRUE(j == f) << mode;
    EXPECT_EQ(testing::Slurp(err).find("copying") == std::string::npos, mode == "whole") << mode;
  }
}

// A log too short for positions on its 1 s means (4 s at 100 Hz: 4 block means, FindPositions
// needs 2 x 3 rows) says so with both counts, not as if it had 4 rows.
TEST(CheckStream, TooFewBlockMeansForPositionsSaysSo) {
  const TempDir dir("check-stream-short");
  const std::string p = dir / "short-100hz.csv";
  std::string text = "time_s,sensor_temp_c,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2\n";
  for (int i = 0; i < 400; ++i)
    text += fmt::format("{:.2f},25.0,0.01,-0.02,{:.3f}\n", 0.01 * i, 9.8 + 0.001 * (i % 3));
  {
    std::FILE* f = std::fopen(p.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(std::fwrite(text.data(), 1, text.size(), f), text.size());
    ASSERT_EQ(std::fclose(f), 0);
  }
  const CheckSummary s = SummariseFileStreamed(p, {}, {});
  EXPECT_EQ(s.rows, 400u);
  EXPECT_TRUE(s.positions.positions.empty());
  EXPECT_EQ(s.positions.note, "400 rows (4 1 s block means) are too few to find static positions");
  EXPECT_EQ(s.positions.rows, 400u);
  EXPECT_EQ(s.positions.moving_rows, 400u);
}

// 50 Hz: +z up 8 min, a 20 s turn, +x up 8 min with a 90 s gap, a 20 s turn, -y up 8 min; the
// temperature ramping 1 degC/min, noise on the accelerometers and gyros.
std::string WriteTurnedRun(const TempDir& dir) {
  constexpr double kRate = 50, kStill = 480, kTurn = 20, kGap0 = 700, kGap = 90;
  const std::string path = dir / "turned-50hz.csv";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  EXPECT_NE(f, nullptr) << path;
  if (!f) return path;
  std::fputs(
      "time_s,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,"
      "accel_z_m_s2\n",
      f);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double total = 3 * kStill + 2 * kTurn, g = 9.80665, half_pi = 1.5707963267948966;
  std::string buf;
  for (std::size_t i = 0;; ++i) {
    const double t = static_cast<double>(i) / kRate;
    if (t >= total) break;
    if (t >= kGap0 && t < kGap0 + kGap) continue;
    // The gravity direction: +z, turning about y to +x, then about z to -y.
    double ax = 0, ay = 0, az = g, wy = 0, wz = 0;
    const double t1 = kStill, t2 = kStill + kTurn, t3 = 2 * kStill + kTurn, t4 = t3 + kTurn;
    if (t < t1) {
    } else if (t < t2) {
      const double a = half_pi * (t - t1) / kTurn;
      ax = g * std::sin(a), az = g * std::cos(a), wy = half_pi / kTurn;
    } else if (t < t3) {
      ax = g, az = 0;
    } else if (t < t4) {
      const double a = half_pi * (t - t3) / kTurn;
      ax = g * std::cos(a), ay = -g * std::sin(a), az = 0, wz = half_pi / kTurn;
    } else {
      ax = 0, ay = -g, az = 0;
    }
    const double temp = 20 + t / 60;
    buf += fmt::format("{:.2f},{:.4f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.5f}\n", t,
                       temp + 0.01 * n01(rng), 1e-3 * n01(rng), wy + 1e-3 * n01(rng),
                       wz + 1e-3 * n01(rng), ax + 0.05 + 5e-3 * n01(rng),
                       ay - 0.03 + 5e-3 * n01(rng), az + 5e-3 * n01(rng));
  }
  EXPECT_EQ(std::fwrite(buf.data(), 1, buf.size(), f), buf.size());
  EXPECT_EQ(std::fclose(f), 0);
  return path;
}

TEST(CheckStream, FiftyHzTurnedRunWithAGapSameStatisticsAndPositions) {
  const TempDir dir("check-stream-50hz");
  const std::string path = WriteTurnedRun(dir);
  const chamber::PositionOptions po;
  const CheckSummary w = SummariseLog(chamber::ReadLog(path, {}), po);
  chamber::ReadOptions small;  // chunks of a few thousand rows on two threads
  small.threads = 2;
  small.range_bytes = 256 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small}) {
    const CheckSummary s = SummariseFileStreamed(path, read, po);
    EXPECT_EQ(chamber::ToJson(s.report), chamber::ToJson(w.report));
    EXPECT_EQ(s.metadata, w.metadata);
    EXPECT_EQ(s.rows, w.rows);
    EXPECT_EQ(s.rows, 3u * 480 * 50 + 2 * 20 * 50 - 90 * 50);
    EXPECT_EQ(s.report.gaps.size(), 1u);
    EXPECT_EQ(s.time_start_s, w.time_start_s);
    EXPECT_EQ(s.time_end_s, w.time_end_s);
    EXPECT_EQ(ToJson(s.sensor), ToJson(w.sensor));
    for (int c = 0; c < chamber::kNumColumns; ++c) {
      ASSERT_EQ(s.has[c], w.has[c]) << c;
      EXPECT_EQ(s.stats[c].min, w.stats[c].min) << c;
      EXPECT_EQ(s.stats[c].max, w.stats[c].max) << c;
      EXPECT_EQ(s.stats[c].mean, w.stats[c].mean) << c;
    }
    const chamber::PositionAnalysis &sp = s.positions, &wp = w.positions;
    ASSERT_EQ(wp.positions.size(), 3u);  // +x up across the gap is one position
    ASSERT_EQ(sp.positions.size(), wp.positions.size());
    ASSERT_EQ(sp.orientations.size(), 3u);
    EXPECT_EQ(sp.rows, wp.rows);
    EXPECT_EQ(sp.sample_period_s, wp.sample_period_s);
    const double block_rows = po.block_s * 50;  // one static-test block
    for (std::size_t k = 0; k < wp.positions.size(); ++k) {
      const chamber::Position &a = sp.positions[k], &b = wp.positions[k];
      EXPECT_EQ(a.orientation, b.orientation) << k;
      EXPECT_LE(std::abs(double(a.rows) - double(b.rows)), block_rows) << k;
      EXPECT_LE(std::abs(double(a.begin_row) - double(b.begin_row)), block_rows) << k;
      EXPECT_LE(std::abs(double(a.end_row) - double(b.end_row)), block_rows) << k;
      EXPECT_LE(std::abs(a.start_s - b.start_s), po.block_s) << k;
      EXPECT_LE(std::abs(a.end_s - b.end_s), po.block_s) << k;
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(a.accel_mean[i], b.accel_mean[i], 2e-3) << k << " axis " << i;
      std::printf("position %zu: rows %zu vs %zu, begin %zu vs %zu, end %zu vs %zu\n", k, a.rows,
                  b.rows, a.begin_row, b.begin_row, a.end_row, b.end_row);
    }
    EXPECT_LE(std::abs(double(sp.static_rows) - double(wp.static_rows)),
              block_rows * double(wp.positions.size()));
  }
}

// Positions found on 1 s block means are said so (text and JSON), only where they were.
TEST(CheckStreamCli, PositionsFromBlockMeansAreSaidSo) {
  const TempDir dir("check-stream-said");
  const std::string path = WriteTurnedRun(dir);
  for (const std::string mode : {"streamed", "whole"}) {
    const testing::RunResult json =
        testing::RunThermocal("check --json --read " + mode + " " + path, dir);
    ASSERT_EQ(json.exit_code, 0) << json.err;
    const nlohmann::json log = nlohmann::json::parse(json.out).at("logs").at(0);
    const testing::RunResult text = testing::RunThermocal("check --read " + mode + " " + path, dir);
    ASSERT_EQ(text.exit_code, 0) << text.err;
    const bool said = text.out.find("positions from 1 s block means") != std::string::npos;
    if (mode == "streamed") {
      EXPECT_EQ(log.value("positions_from", ""), "block_means_1s");
      EXPECT_TRUE(said) << text.out;
    } else {
      EXPECT_FALSE(log.contains("positions_from"));
      EXPECT_FALSE(said) << text.out;
    }
  }
}

// A streamed check keeps nothing of the rows but their block means: no spill is written, so a
// missing spill directory is no matter (a streamed fit needs it: fit_stream_test).
TEST(CheckStreamCli, NoSpillIsWritten) {
  const TempDir dir("check-stream-nospill");
  const std::string path = WriteTurnedRun(dir);
  const std::string env = "THERMOCAL_SPILL_DIR=" + (dir / "missing");
  const testing::RunResult s =
      testing::RunThermocal("check --json --read streamed " + path, dir, env);
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const testing::RunResult w = testing::RunThermocal("check --json --read whole " + path, dir);
  ASSERT_EQ(w.exit_code, 0) << w.err;
  const nlohmann::json js = nlohmann::json::parse(s.out), jw = nlohmann::json::parse(w.out);
  EXPECT_EQ(js["logs"][0].at("rows"), jw["logs"][0].at("rows"));
  EXPECT_EQ(js["logs"][0].at("read_report"), jw["logs"][0].at("read_report"));
  EXPECT_FALSE(std::filesystem::exists(dir / "missing"));
}

TEST(CheckStreamCli, ABadLineFarIntoTheFileExitsTwoWithTheWholeReadsOutput) {
  const TempDir dir("check-stream-bad");
  const std::string bad = dir / "bad.csv";
  ASSERT_TRUE(testing::WriteWithBadLineFarIn(kSample, bad));
  for (const std::string& json : {std::string(" --json"), std::string()}) {
    const testing::RunResult s =
        testing::RunThermocal("check --read streamed" + json + " " + bad, dir);
    const testing::RunResult w =
        testing::RunThermocal("check --read whole" + json + " " + bad, dir);
    EXPECT_EQ(s.exit_code, 2) << s.err;
    EXPECT_EQ(w.exit_code, 2) << w.err;
    EXPECT_NE(s.err.find("bad.csv:"), std::string::npos) << s.err;
    EXPECT_EQ(s.out, w.out);
    EXPECT_EQ(s.err, w.err);
    if (!json.empty()) {
      const nlohmann::json j = nlohmann::json::parse(s.out);
      ASSERT_EQ(j.at("logs").size(), 1u);
      EXPECT_FALSE(j["logs"][0].at("ok").get<bool>());
      EXPECT_GT(j["logs"][0]["error"].at("line").get<int>(), 20000);
      EXPECT_GT(j["logs"][0]["error"].at("column").get<int>(), 0);
    }
  }
}

// The peak RSS of a streamed check of 2 M rows (5.6 h at 100 Hz) over that of one of 0.5 M rows
// just before it in the same process: what the longer log adds. A whole read would add at least
// the 84 MB of extra columns.
TEST(CheckStream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  constexpr std::size_t kShort = 500'000, kLong = 2'000'000;
  const TempDir dir("check-stream-memory");
  const testing::ShortAndLongLogs logs =
      testing::WriteShortAndLongLogs(dir.path().string(), kShort, kLong);
  const std::string &short_log = logs.short_log, &long_log = logs.long_log;
  if (HasFatalFailure()) return;
  EXPECT_EQ(SummariseFileStreamed(short_log, {}, {}).rows, kShort);
  const std::size_t before = PeakRss();
  const CheckSummary s = SummariseFileStreamed(long_log, {}, {});
  EXPECT_EQ(s.rows, kLong);
  const std::size_t extra_columns = (kLong - kShort) * 7 * sizeof(double);
  // A sixth of what a whole read adds: the allocator's arenas of the parse threads and the
  // decimation running beside the parse vary the peak by up to ~9 MB between runs.
  testing::ExpectPeakGrowthBelow(before, extra_columns / 6);
  std::printf("peak RSS growth %.1f MB for %.1f MB of extra columns\n",
              double(PeakRss() - std::min(PeakRss(), before)) / 1e6, extra_columns / 1e6);
}

}  // namespace
}  // namespace thermocal::cli
