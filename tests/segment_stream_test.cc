// `thermocal segment` of a regular file streamed (src/segment_stream.h; issue 14) against the log
// read whole:
// - the bundled 1 Hz sample: its 1 s block means are its rows, so `segment --read streamed`
//   prints the same table and the same JSON as `--read whole`, byte for byte;
// - a simulated 50 Hz run with a 90 s gap (tests/simulated_run_util.h): the same segments of the
//   same kinds, adjacent as read whole, each boundary within a few blocks of the whole read's
//   (measured: printed), their times exactly those of their first and last rows, the gaps, row
//   count and time span the whole read's, the temperatures within the thermometer's noise of
//   the rows';
// - streamed, no spill is written: it runs with THERMOCAL_SPILL_DIR naming a missing directory;
// - standard input from a pipe: the file's document but for its name;
// - a bad line far into the file: exit 2, file:line:column, the same output as the whole read;
// - memory (Release): a 4x longer log adds less than a sixth of its extra columns to the peak.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "chamber/reader.h"
#include "chamber/segmentation.h"
#include "cli_test_util.h"
#include "memory_test_util.h"
#include "segment_stream.h"
#include "simulated_run_util.h"

namespace thermocal::cli {
namespace {

using thermocal::testing::PeakRss;
using thermocal::testing::TempDir;

const std::string kSample = std::string(THERMOCAL_SOURCE_DIR) + "/data/sample/standard-1hz.csv";

TEST(SegmentStreamCli, SampleStreamedPrintsTheWholeReadsOutput) {
  const TempDir dir("segment-stream-sample");
  // The progress lines on stderr say how the log was read.
  testing::ExpectReadModesPrintTheSame("segment", kSample, dir, /*same_stderr=*/false);
  const testing::RunResult s = testing::RunThermocal("segment --read streamed " + kSample, dir);
  EXPECT_NE(s.out.find("soak"), std::string::npos) << s.out;
  EXPECT_EQ(s.out.find("block means"), std::string::npos) << s.out;
}

// Standard input from a pipe: copied to a temporary file (LogInput), then streamed or read whole
// as the file; the same document but for the stream's name.
TEST(SegmentStreamCli, APipeIsSegmentedAsTheFile) {
  const TempDir dir("segment-stream-pipe");
  const testing::RunResult file = testing::RunThermocal("segment --json " + kSample, dir);
  ASSERT_EQ(file.exit_code, 0) << file.err;
  nlohmann::json f = nlohmann::json::parse(file.out);
  f["input"].erase("path");
  for (const std::string mode : {"streamed", "whole"}) {
    const std::string out = dir / (mode + ".json"), err = dir / (mode + ".err");
    const int rc =
        testing::ShellExitCode("cat " + kSample + " | " + THERMOCAL_BINARY +
                               " segment --json --read " + mode + " - > " + out + " 2> " + err);
    ASSERT_EQ(rc, 0) << testing::Slurp(err);
    nlohmann::json j = nlohmann::json::parse(testing::Slurp(out));
    EXPECT_EQ(j["input"].at("path"), "/dev/stdin") << mode;
    j["input"].erase("path");
    EXPECT_TRUE(j == f) << mode;
    EXPECT_EQ(testing::Slurp(err).find("copying") == std::string::npos, mode == "whole") << mode;
  }
}

TEST(SegmentStream, FiftyHzRunSameSegmentsWithinBlocks) {
  const TempDir dir("segment-stream-50hz");
  const std::string path = testing::WriteSimulatedRun(dir, 50, 3);
  const chamber::ChamberLog log = chamber::ReadLog(path, {});
  const std::vector<double> t = log.time();
  const chamber::SegmentationOptions o;
  const SegmentedLog w = SegmentLogWhole(log, o, {});
  chamber::ReadOptions small;  // chunks of a few thousand rows on two threads
  small.threads = 2;
  small.range_bytes = 256 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small}) {
    const SegmentedLog s = SegmentFileStreamed(path, read, o, {});
    EXPECT_TRUE(s.from_block_means);
    EXPECT_FALSE(w.from_block_means);
    EXPECT_EQ(s.rows, log.rows());
    EXPECT_EQ(chamber::ToJson(s.log.report), chamber::ToJson(w.log.report));
    const chamber::Segmentation &ss = s.segmentation, &ws = w.segmentation;
    EXPECT_TRUE(ss.smoothed.value.empty());
    EXPECT_EQ(ss.temperature, ws.temperature);
    EXPECT_EQ(ss.time_start_s, ws.time_start_s);
    EXPECT_EQ(ss.time_end_s, ws.time_end_s);
    EXPECT_EQ(ss.gaps, ws.gaps);
    EXPECT_EQ(ss.gaps, 1u);
    EXPECT_EQ(ss.lines_skipped, ws.lines_skipped);
    // The smoothed temperature's span and the coverages: of 1 s means of a thermometer with
    // 0.01 degC noise and 1/256 degC steps, smoothed over 300 s: within 0.05 degC.
    EXPECT_NEAR(ss.temp_min_c, ws.temp_min_c, 0.05);
    EXPECT_NEAR(ss.temp_max_c, ws.temp_max_c, 0.05);
    EXPECT_NEAR(ss.heating_coverage_c, ws.heating_coverage_c, 0.1);
    EXPECT_NEAR(ss.cooling_coverage_c, ws.cooling_coverage_c, 0.1);
    ASSERT_EQ(ss.segments.size(), ws.segments.size());
    ASSERT_GE(ws.segments.size(), 7u);  // 4 soaks and 3 ramps, the hot soak cut by the gap
    EXPECT_EQ(ss.segments.front().begin_row, 0u);
    EXPECT_EQ(ss.segments.back().end_row, log.rows());
    double worst_s = 0;
    for (std::size_t k = 0; k < ws.segments.size(); ++k) {
      const chamber::Segment &a = ss.segments[k], &b = ws.segments[k];
      EXPECT_EQ(a.kind, b.kind) << k;
      ASSERT_LT(a.begin_row, a.end_row) << k;
      ASSERT_LE(a.end_row, log.rows()) << k;
      // The times of the segment's first and last rows, as read whole.
      EXPECT_EQ(a.start_s, t[a.begin_row]) << k;
      EXPECT_EQ(a.end_s, t[a.end_row - 1]) << k;
      if (k + 1 < ws.segments.size()) {
        EXPECT_EQ(a.end_row == ss.segments[k + 1].begin_row,
                  b.end_row == ws.segments[k + 1].begin_row)
            << k;
      }
      worst_s = std::max({worst_s, std::abs(a.start_s - b.start_s), std::abs(a.end_s - b.end_s)});
      // A refined boundary is the knot of a broken line fitted to the temperature: on 1 s means
      // or on the rows, the same line within the noise; 5 s is 2.5 % of a 200 s corner.
      EXPECT_NEAR(a.start_s, b.start_s, 5.0) << k;
      EXPECT_NEAR(a.end_s, b.end_s, 5.0) << k;
      EXPECT_NEAR(a.start_c, b.start_c, 0.05) << k;
      EXPECT_NEAR(a.end_c, b.end_c, 0.05) << k;
      EXPECT_NEAR(a.mean_rate_c_per_min, b.mean_rate_c_per_min,
                  0.01 * std::abs(b.mean_rate_c_per_min) + 1e-3)
          << k;
    }
    std::printf("%zu segments: boundaries within %.2f s of the whole read's\n", ws.segments.size(),
                worst_s);
  }
}

// Streamed segment keeps no rows: no spill (SurveyKeeps::kNone), so a missing spill directory,
// which a streamed fit refuses, is no matter; the streamed read says where its segments came from.
TEST(SegmentStreamCli, NoSpillAndTheBlockMeansAreSaidSo) {
  const TempDir dir("segment-stream-said");
  const std::string path = testing::WriteSimulatedRun(dir, 20, 5);
  const std::string env = "THERMOCAL_SPILL_DIR=" + (dir / "missing");
  for (const std::string mode : {"streamed", "whole"}) {
    const testing::RunResult json =
        testing::RunThermocal("segment --json --read " + mode + " " + path, dir, env);
    ASSERT_EQ(json.exit_code, 0) << json.err;
    const nlohmann::json doc = nlohmann::json::parse(json.out);
    EXPECT_EQ(doc.at("format"), "thermocal.segments");
    EXPECT_EQ(doc.at("input").at("rows").get<std::size_t>(), chamber::ReadLog(path, {}).rows());
    const testing::RunResult text =
        testing::RunThermocal("segment --read " + mode + " " + path, dir, env);
    ASSERT_EQ(text.exit_code, 0) << text.err;
    const bool said =
        text.out.find("segments and positions from 1 s block means") != std::string::npos;
    EXPECT_EQ(doc.value("segments_from", ""), mode == "streamed" ? "block_means_1s" : "");
    EXPECT_EQ(said, mode == "streamed") << text.out;
  }
  const testing::RunResult fit =
      testing::RunThermocal("fit --read streamed " + path + " --out " + (dir / "m.json"), dir, env);
  EXPECT_EQ(fit.exit_code, 2) << fit.err;  // the fit replays its spill: it needs the directory
  EXPECT_NE(fit.err.find("THERMOCAL_SPILL_DIR"), std::string::npos) << fit.err;
}

TEST(SegmentStreamCli, ABadLineFarIntoTheFileExitsTwoWithTheWholeReadsOutput) {
  const TempDir dir("segment-stream-bad");
  const std::string bad = dir / "bad.csv", out = dir / "segments.json";
  ASSERT_TRUE(testing::WriteWithBadLineFarIn(kSample, bad));
  for (const std::string mode : {"streamed", "whole"}) {
    const testing::RunResult r =
        testing::RunThermocal("segment --read " + mode + " " + bad + " --out " + out, dir);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("bad.csv:"), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_FALSE(std::filesystem::exists(out)) << mode;  // nothing written
  }
  const testing::RunResult s = testing::RunThermocal("segment --read streamed " + bad, dir);
  const testing::RunResult w = testing::RunThermocal("segment --read whole " + bad, dir);
  // The same error (the progress lines before it say how each read).
  auto error = [](const std::string& err) { return err.substr(err.find("thermocal: error:")); };
  ASSERT_NE(s.err.find("thermocal: error:"), std::string::npos) << s.err;
  EXPECT_EQ(error(s.err), error(w.err));
}

// The peak RSS of a streamed segment of 2 M rows (5.6 h at 100 Hz) over that of one of 0.5 M
// rows just before it in the same process: what the longer log adds. A whole read would add at
// least the 84 MB of extra columns.
TEST(SegmentStream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  constexpr std::size_t kShort = 500'000, kLong = 2'000'000;
  const TempDir dir("segment-stream-memory");
  const testing::ShortAndLongLogs logs =
      testing::WriteShortAndLongLogs(dir.path().string(), kShort, kLong);
  if (HasFatalFailure()) return;
  const chamber::SegmentationOptions o;
  EXPECT_EQ(SegmentFileStreamed(logs.short_log, {}, o, {}).rows, kShort);
  const std::size_t before = PeakRss();
  const SegmentedLog s = SegmentFileStreamed(logs.long_log, {}, o, {});
  EXPECT_EQ(s.rows, kLong);
  EXPECT_FALSE(s.segmentation.segments.empty());
  const std::size_t extra_columns = (kLong - kShort) * 7 * sizeof(double);
  testing::ExpectPeakGrowthBelow(before, extra_columns / 6);
  std::printf("peak RSS growth %.1f MB for %.1f MB of extra columns\n",
              double(PeakRss() - std::min(PeakRss(), before)) / 1e6, extra_columns / 1e6);
}

}  // namespace
}  // namespace thermocal::cli
