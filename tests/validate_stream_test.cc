// `thermocal validate` of a regular file streamed (src/validate_stream.h; issue 14 item 3)
// against the log read whole (Validator::AddLog):
// - the bundled 1 Hz sample: its 1 s block means are its rows, so the segments are the same and
//   report.json is the same document, every number to the bit, for chunks of any size (the CLI's
//   --read streamed and --read whole too, with two logs: the repeatability);
// - a simulated 50 Hz run with a 90 s gap and gyro spikes: the segments come from 1 s block means,
//   so each boundary may move by up to a block (50 rows); the same verdicts against a spec, the
//   same bins, and the metrics within the tolerances stated at ExpectCloseMetrics; with the noise
//   samples thinned (stream_sample_cap 4096 of 350 k rows) the noise sigma within 7.5 %;
// - a bad line far into the file: exit 2, file:line:column, no report directory;
// - a triad model (a turned unit) streams with the whole log's positions: at 1 Hz the whole
//   read's report, at 10 Hz its triad and gyro checks;
// - a model on the lag-predicted temperature streams (the 1 Hz sample: the whole read's report);
//   a lag temperature handed in, or a lag model without decimation, needs the
//   whole log (WholeLogNeeded);
// - memory (Release): a 4x longer log adds less than an eighth of its extra columns to the peak.
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "chamber/reader.h"
#include "cli_test_util.h"
#include "fit_pipeline.h"
#include "fit_stream.h"
#include "memory_test_util.h"
#include "metrics.h"
#include "model_io.h"
#include "report_json.h"
#include "simulated_run_util.h"
#include "spec.h"
#include "validate_plot.h"
#include "validator.h"

namespace thermocal::cli {
namespace {

using thermocal::testing::PeakRss;
using thermocal::testing::TempDir;

const std::string kSample = std::string(THERMOCAL_SOURCE_DIR) + "/data/sample/standard-1hz.csv";

ModelFile FitWhole(const std::string& path) {
  const chamber::ChamberLog log = chamber::ReadLog(path, {});
  FitPipelineOptions o;
  o.auto_model_window = true;
  return FitLogs({&log}, o, "fit").model;
}

// report.json of one log, without what differs between two runs (creation time).
nlohmann::json Report(const ValidationResult& r, const ModelFile& model, const ValidateOptions& o) {
  ReportInputs in;
  in.model = &model;
  in.options = o;
  nlohmann::json j = ReportToJson(r, in);
  j.erase("created_utc");
  return j;
}

ValidationResult Whole(const std::string& path, const ModelFile& model, const ValidateOptions& o,
                       const Spec* spec = nullptr) {
  Validator v(model, o);
  v.AddLog(chamber::ReadLog(path, {}));
  return v.Finish(spec);
}

ValidationResult Streamed(const std::string& path, const ModelFile& model, const ValidateOptions& o,
                          const chamber::ReadOptions& read = {}, const Spec* spec = nullptr) {
  Validator v(model, o);
  v.AddFile(path, read);
  return v.Finish(spec);
}

TEST(ValidateStream, SampleGivesTheWholeLogReportBitForBit) {
  const ModelFile model = FitWhole(kSample);
  const ValidateOptions o;
  const nlohmann::json whole = Report(Whole(kSample, model, o), model, o);
  chamber::ReadOptions small;  // chunks of a few hundred rows on two threads
  small.threads = 2;
  small.range_bytes = 16 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
    EXPECT_EQ(Report(Streamed(kSample, model, o, read), model, o), whole);
}

// Without the plots (`--no-html`: ValidateOptions::plots false) the report is the same, bit for
// bit, on both paths, and no channel holds a plot series (they are report.html's only).
TEST(ValidateStream, WithoutThePlotsTheReportIsTheSame) {
  const ModelFile model = FitWhole(kSample);
  const ValidateOptions o;
  ValidateOptions no_plots = o;
  no_plots.plots = false;
  const ValidationResult with = Whole(kSample, model, o);
  const nlohmann::json report = Report(with, model, o);
  ASSERT_FALSE(with.channels.empty());
  EXPECT_FALSE(with.channels.front().logs.at(0).plot.block_time_s.empty());
  for (const ValidationResult& r :
       {Whole(kSample, model, no_plots), Streamed(kSample, model, no_plots)}) {
    EXPECT_EQ(Report(r, model, o), report);
    for (const ChannelResult& c : r.channels)
      for (const ChannelLogResult& l : c.logs) {
        EXPECT_TRUE(l.plot.block_time_s.empty());
        for (const DrawnSeries& d : l.plot.compensated_vs_time) EXPECT_TRUE(d.x.empty());
      }
  }
}

TEST(ValidateStreamCli, SampleStreamedWritesTheWholeReadsReport) {
  const TempDir dir("validate-stream-cli");
  const std::string model = dir / "model.json", copy = dir / "again.csv";
  ASSERT_EQ(testing::RunThermocal("fit " + kSample + " -o " + model, dir).exit_code, 0);
  std::filesystem::copy_file(kSample, copy);
  // Two logs (each streamed, then the repeatability over them as the whole read's).
  for (const std::string mode : {"streamed", "whole"}) {
    const testing::RunResult r =
        testing::RunThermocal("validate " + model + " " + kSample + " " + copy +
                                  " --no-html --read " + mode + " --report " + (dir / mode),
                              dir);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  auto load = [&](const std::string& mode) {
    nlohmann::json j = nlohmann::json::parse(testing::Slurp((dir / mode) + "/report.json"));
    j.erase("created_utc");
    j.erase("command_line");  // names the report directory
    return j;
  };
  EXPECT_EQ(load("streamed"), load("whole"));
  EXPECT_EQ(load("whole").at("provenance").at("logs").size(), 2u);
  EXPECT_EQ(
      testing::RunThermocal(
          "validate " + model + " " + kSample + " --read sometimes --report " + (dir / "x"), dir)
          .exit_code,
      2);
}

// Standard input from a pipe, streamed (copied to a temporary file first: LogInput): the file's
// report, with the stream's name.
TEST(ValidateStreamCli, APipeIsValidatedAsTheFile) {
  const TempDir dir("validate-stream-pipe");
  const std::string model = dir / "model.json";
  ASSERT_EQ(testing::RunThermocal("fit " + kSample + " -o " + model, dir).exit_code, 0);
  const testing::RunResult file = testing::RunThermocal(
      "validate " + model + " " + kSample + " --no-html --read streamed --report " + (dir / "file"),
      dir);
  ASSERT_EQ(file.exit_code, 0) << file.err;
  const int rc = testing::ShellExitCode("cat " + kSample + " | " + THERMOCAL_BINARY + " validate " +
                                        model + " /dev/stdin --no-html --read streamed --report " +
                                        (dir / "pipe") + " 2> " + (dir / "pipe.err"));
  const std::string err = testing::Slurp(dir / "pipe.err");
  ASSERT_EQ(rc, 0) << err;
  EXPECT_NE(err.find("validating /dev/stdin as it is read"), std::string::npos) << err;
  auto load = [&](const std::string& name) {
    nlohmann::json j = nlohmann::json::parse(testing::Slurp((dir / name) + "/report.json"));
    j.erase("created_utc");
    j.erase("command_line");
    return j;
  };
  nlohmann::json f = load("file");
  const std::string dump = load("pipe").dump();
  EXPECT_NE(dump.find("/dev/stdin"), std::string::npos);
  std::string expected = f.dump();
  for (std::size_t at = 0; (at = expected.find(kSample, at)) != std::string::npos;)
    expected.replace(at, kSample.size(), "/dev/stdin");
  EXPECT_EQ(dump, expected);
}

// The streamed metrics against the whole-log ones on the 50 Hz run. The boundaries of the 16
// segments move by up to a block (50 rows, measured below) between branches; a bin's branch mean
// then changes by at most (moved rows / branch rows in the bin) x the spread of the signal in the
// bin (about the noise plus the residual's slope across the bin), which is a few percent of the
// smallest metrics here. Tolerances: the hysteresis and residual metrics within 10 % of the
// whole-log value plus 3 % of the noise sigma (the metrics at the noise floor are differences of
// noisy means); sigma and the noise sigma within 0.5 % (the same rows, a few relabelled).
void ExpectCloseMetrics(const models::HysteresisAnalysis& s, const models::HysteresisAnalysis& w,
                        const std::string& what) {
  const double sigma = w.floor.noise_sigma;
  EXPECT_NEAR(s.floor.noise_sigma, sigma, 5e-3 * sigma) << what;
  EXPECT_NEAR(s.metrics.sigma, w.metrics.sigma, 5e-3 * w.metrics.sigma) << what;
  EXPECT_EQ(s.metrics.mean, w.metrics.mean) << what;  // the same rows
  EXPECT_EQ(s.samples, w.samples) << what;
  EXPECT_EQ(s.sample_period_s, w.sample_period_s) << what;
  EXPECT_EQ(s.bins.size(), w.bins.size()) << what;
  EXPECT_EQ(s.hysteresis_bins, w.hysteresis_bins) << what;
  for (auto [a, b, name] : {std::tuple{s.metrics.hysteresis_max, w.metrics.hysteresis_max, "max"},
                            {s.metrics.hysteresis_rms, w.metrics.hysteresis_rms, "rms"},
                            {s.metrics.residual_rms, w.metrics.residual_rms, "residual_rms"},
                            {s.metrics.residual_peak, w.metrics.residual_peak, "residual_peak"}})
    EXPECT_NEAR(a, b, 0.10 * std::abs(b) + 0.03 * sigma) << what << " " << name;
}

TEST(ValidateStream, FiftyHzRunWithAGapSameVerdictsAndCloseMetrics) {
  const TempDir dir("validate-stream-50hz");
  const std::string path = testing::WriteSimulatedRun(dir, 50.0, 21);
  const ModelFile model = FitWhole(path);
  ValidateOptions o;
  // A residual limit the gyro (1.3e-5 rad/s) meets and the accelerometer (5.2e-5 m/s^2) does not.
  Spec spec;
  spec.all["residual_rms"].max = 3e-5;
  spec.all["hysteresis_max_significant"].max = 1.0;
  const ValidationResult w = Whole(path, model, o, &spec);
  ASSERT_EQ(w.channels.size(), 2u);
  EXPECT_EQ(w.channels[0].verdict, Verdict::kPass);
  EXPECT_EQ(w.channels[1].verdict, Verdict::kFail);
  chamber::ReadOptions small;
  small.threads = 2;
  small.range_bytes = 256 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small}) {
    const ValidationResult s = Streamed(path, model, o, read, &spec);
    EXPECT_EQ(s.overall, w.overall);
    ASSERT_EQ(s.logs.size(), 1u);
    const LogSummary &sl = s.logs[0], &wl = w.logs[0];
    EXPECT_EQ(sl.read_report, wl.read_report);
    EXPECT_EQ(sl.rows, wl.rows);
    EXPECT_EQ(sl.segments, wl.segments);
    const double moved = 50.0 * static_cast<double>(wl.segments);  // a block per boundary
    EXPECT_LE(std::abs(double(sl.heating_rows) - double(wl.heating_rows)), moved);
    EXPECT_LE(std::abs(double(sl.cooling_rows) - double(wl.cooling_rows)), moved);
    EXPECT_LE(std::abs(double(sl.soak_rows) - double(wl.soak_rows)), moved);
    std::printf("rows heating %zu vs %zu, cooling %zu vs %zu, soak %zu vs %zu\n", sl.heating_rows,
                wl.heating_rows, sl.cooling_rows, wl.cooling_rows, sl.soak_rows, wl.soak_rows);
    EXPECT_NEAR(sl.temp_min_c, wl.temp_min_c, 0.0);  // the same smoothed temperature
    EXPECT_NEAR(sl.temp_max_c, wl.temp_max_c, 0.0);
    ASSERT_EQ(s.channels.size(), w.channels.size());
    for (std::size_t c = 0; c < w.channels.size(); ++c) {
      const ChannelResult &sc = s.channels[c], &wc = w.channels[c];
      const std::string name(chamber::ColumnName(wc.channel));
      EXPECT_EQ(sc.channel, wc.channel);
      EXPECT_EQ(sc.verdict, wc.verdict) << name;
      const ChannelLogResult &a = sc.logs.at(0), &b = wc.logs.at(0);
      EXPECT_EQ(a.raw_centre, b.raw_centre) << name;
      ExpectCloseMetrics(a.compensated, b.compensated, name + " compensated");
      ExpectCloseMetrics(a.raw, b.raw, name + " raw");
      std::printf("%s: hysteresis_max %.6g vs %.6g, residual_rms %.6g vs %.6g\n", name.c_str(),
                  a.compensated.metrics.hysteresis_max, b.compensated.metrics.hysteresis_max,
                  a.compensated.metrics.residual_rms, b.compensated.metrics.residual_rms);
      ASSERT_TRUE(a.allan.result.has_value()) << a.allan.reason;
      ASSERT_TRUE(b.allan.result.has_value()) << b.allan.reason;
      EXPECT_EQ(a.allan.tau0_s, b.allan.tau0_s);
      EXPECT_EQ(a.allan.soaks, b.allan.soaks);
      EXPECT_LE(std::abs(double(a.allan.samples_used) - double(b.allan.samples_used)), moved);
      // The soak Allan deviation at tau0: the same noise on almost the same rows.
      const double sa = a.allan.result->points.front().adev,
                   sb = b.allan.result->points.front().adev;
      EXPECT_NEAR(sa, sb, 5e-3 * sb) << name;
    }
  }
  // Thinned noise samples (4096 of ~150 k soak differences: ~2300 kept) against all of them: the
  // noise sigma within 3 standard errors of the thinned MAD sigma (1.17 sqrt(1/2300 - 1/150000)
  // = 2.4 % for Gaussian differences: 7.5 %), the period the same (never sampled), the pairs
  // counted alike.
  ValidateOptions thin = o;
  thin.stream_sample_cap = 4096;
  const ValidationResult t = Streamed(path, model, thin), full = Streamed(path, model, o);
  for (std::size_t c = 0; c < w.channels.size(); ++c) {
    const models::HysteresisAnalysis &a = t.channels[c].logs.at(0).compensated,
                                     &b = full.channels[c].logs.at(0).compensated;
    EXPECT_NEAR(a.floor.noise_sigma, b.floor.noise_sigma, 0.075 * b.floor.noise_sigma);
    EXPECT_EQ(a.sample_period_s, b.sample_period_s);
    EXPECT_EQ(a.floor.noise_pairs, b.floor.noise_pairs);
    EXPECT_EQ(a.metrics.hysteresis_max, b.metrics.hysteresis_max);  // no noise in it
    std::printf("thinned noise sigma %.6g vs %.6g\n", a.floor.noise_sigma, b.floor.noise_sigma);
  }
}

TEST(ValidateStreamCli, ABadLineFarIntoTheFileExitsTwoWithNoReport) {
  const TempDir dir("validate-stream-bad");
  const std::string model = dir / "model.json", bad = dir / "bad.csv";
  ASSERT_EQ(testing::RunThermocal("fit " + kSample + " -o " + model, dir).exit_code, 0);
  ASSERT_TRUE(testing::WriteWithBadLineFarIn(kSample, bad));
  const testing::RunResult s = testing::RunThermocal(
      "validate " + model + " " + bad + " --read streamed --report " + (dir / "report"), dir);
  EXPECT_EQ(s.exit_code, 2) << s.err;
  EXPECT_NE(s.err.find("bad.csv:"), std::string::npos) << s.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "report"));
  const testing::RunResult w = testing::RunThermocal(
      "validate " + model + " " + bad + " --read whole --report " + (dir / "report"), dir);
  EXPECT_EQ(w.exit_code, 2);
  EXPECT_EQ(s.err.substr(s.err.find("error:")), w.err.substr(w.err.find("error:")));
}

// The plot series built from rows in pieces (a streamed log) are those of the rows in one piece
// (the whole path), for the same x ranges: every drawn point, column and block mean.
TEST(ValidateStream, PlotSeriesInPiecesEqualOnePiece) {
  const std::size_t n = 20011;
  std::vector<double> t(n), temp(n), raw(n), comp(n);
  std::vector<models::Branch> branch(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = 0.01 * static_cast<double>(i);
    temp[i] = 20 + 30 * std::sin(1e-4 * static_cast<double>(i));
    raw[i] = std::cos(0.37 * static_cast<double>(i)) + 1e-3 * temp[i];
    comp[i] = std::sin(0.61 * static_cast<double>(i));
    constexpr models::Branch kBranches[] = {models::Branch::kHeating, models::Branch::kCooling,
                                            models::Branch::kSoak};
    branch[i] = kBranches[i / 3000 % 3];
  }
  PlotRanges r;
  std::tie(r.time_lo_s, r.time_hi_s) = FiniteRange(t);
  std::tie(r.temp_lo_c, r.temp_hi_c) = FiniteRange(temp);
  const ValidateOptions o;
  PlotSeriesBuilder one(r, n, o), pieces(r, n, o);
  one.Add(t, temp, raw, comp, branch);
  for (std::size_t b = 0, len = 7; b < n; b += len, len = len * 5 % 1733 + 1) {
    const std::size_t k = std::min(n, b + len) - b;
    pieces.Add(std::span(t).subspan(b, k), std::span(temp).subspan(b, k),
               std::span(raw).subspan(b, k), std::span(comp).subspan(b, k),
               std::span(branch).subspan(b, k));
  }
  const PlotSeries a = one.Finish(), p = pieces.Finish();
  EXPECT_EQ(p.block_time_s, a.block_time_s);
  EXPECT_EQ(p.block_temp_c, a.block_temp_c);
  EXPECT_EQ(p.block_compensated, a.block_compensated);
  const std::size_t block = (n + o.plot_blocks - 1) / o.plot_blocks;  // rows per block mean
  EXPECT_EQ(a.block_time_s.size(), (n + block - 1) / block);
  for (std::size_t slot = 0; slot < 3; ++slot)
    for (const auto& [x, y] : {std::pair{&a.raw_vs_temp, &p.raw_vs_temp},
                               {&a.compensated_vs_temp, &p.compensated_vs_temp},
                               {&a.compensated_vs_time, &p.compensated_vs_time}}) {
      EXPECT_FALSE((*x)[slot].x.empty());
      EXPECT_EQ((*y)[slot].x, (*x)[slot].x);
      EXPECT_EQ((*y)[slot].y, (*x)[slot].y);
      EXPECT_EQ((*y)[slot].column, (*x)[slot].column);
    }
}

// A triad model (a turned unit: the accelerometer triad and the gyro g-sensitivity) streams: its
// positions from every row (the whole log's, bit for bit), its channels judged on their static
// rows, the triad and gyro checks from per-position sums of the replayed rows. At 1 Hz the
// report is the whole read's, every number (chunks of any size); at 10 Hz the triad and gyro
// checks are (they do not depend on the segments) and the static rows are the same.
TEST(ValidateStream, ATriadModelStreamsWithTheWholeLogsPositions) {
  const TempDir dir("validate-stream-triad");
  const std::string mp1 = testing::WriteMultiPositionRun(dir, 1.0, 3);
  const ModelFile model = FitWhole(mp1);
  ASSERT_TRUE(model.accel_triad.has_value());
  ASSERT_TRUE(model.gyro_g.has_value());
  const ValidateOptions o;
  const nlohmann::json whole = Report(Whole(mp1, model, o), model, o);
  ASSERT_FALSE(whole.at("gyro_position_residuals").is_null());
  ASSERT_GT(whole.at("gyro_position_residuals").at("positions").size(), 50u);
  ASSERT_GT(whole.at("provenance").at("logs").at(0).at("rows_not_static").get<std::size_t>(), 0u);
  chamber::ReadOptions small;  // chunks of a few hundred rows on two threads
  small.threads = 2;
  small.range_bytes = 16 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
    EXPECT_EQ(Report(Streamed(mp1, model, o, read), model, o), whole);

  const std::string mp10 = testing::WriteMultiPositionRun(dir, 10.0, 3);
  const nlohmann::json w10 = Report(Whole(mp10, model, o), model, o);
  const nlohmann::json s10 = Report(Streamed(mp10, model, o), model, o);
  for (const char* key : {"accelerometer_triad", "gyro_position_residuals", "triad_checks"})
    EXPECT_EQ(s10.at(key), w10.at(key)) << key;
  EXPECT_EQ(s10.at("provenance").at("logs").at(0).at("rows_not_static"),
            w10.at("provenance").at("logs").at(0).at("rows_not_static"));
}

// A model on the lag-predicted temperature (run-sample.sh's) streams: the lag model run once on
// the case temperature's block means, the segments on the prediction's 1 s block means (at 1 Hz
// the prediction itself), the channels compensated on it as the rows pass: the whole read's
// report.json bit for bit. What still needs the whole log: a lag temperature handed in, and a
// lag model without decimation.
TEST(ValidateStream, ALagModelStreamsAndAGivenLagTemperatureNeedsTheWholeLog) {
  ModelFile lag =
      ReadModelFile(std::string(THERMOCAL_SOURCE_DIR) + "/tests/golden/sample/model-lag.json");
  const ValidateOptions plain;
  const nlohmann::json whole = Report(Whole(kSample, lag, plain), lag, plain);
  chamber::ReadOptions small;
  small.threads = 2;
  small.range_bytes = 16 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
    EXPECT_EQ(Report(Streamed(kSample, lag, plain, read), lag, plain), whole);
  lag.lag->model.model.decimate_s = 0.0;
  Validator every_row(lag, plain);
  EXPECT_THROW(every_row.AddFile(kSample, {}), WholeLogNeeded);

  const ModelFile model = FitWhole(kSample);
  ValidateOptions o;
  o.compensate.lag_temperature_c = std::vector<double>(24601, 25.0);
  Validator v(model, o);
  EXPECT_THROW(v.AddFile(kSample, {}), WholeLogNeeded);
}

// The peak RSS of a streamed validate of 2 M rows (5.6 h at 100 Hz) over that of one of 0.5 M
// rows just before it in the same process: what the longer log adds. The noise samples are
// capped below both logs' rows (stream_sample_cap 2^16: at the default 2^20 they grow up to 1 M
// rows, 8 MB per channel and kind). The whole-log path would add at least the 84 MB of extra
// columns.
TEST(ValidateStream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  constexpr std::size_t kShort = 500'000, kLong = 2'000'000;
  const TempDir dir("validate-stream-memory");
  const testing::ShortAndLongLogs logs =
      testing::WriteShortAndLongLogs(dir.path().string(), kShort, kLong);
  const std::string &short_log = logs.short_log, &long_log = logs.long_log;
  if (HasFatalFailure()) return;
  FitPipelineOptions fo;
  fo.auto_model_window = true;
  fo.structure_tau_s = 0.0;
  const ModelFile model = FitFileStreamed(short_log, {}, fo, "fit").model;
  ValidateOptions o;
  o.stream_sample_cap = std::size_t{1} << 16;
  EXPECT_EQ(Streamed(short_log, model, o).logs.at(0).rows, kShort);
  const std::size_t before = PeakRss();
  const ValidationResult r = Streamed(long_log, model, o);
  const std::size_t growth = PeakRss() - std::min(PeakRss(), before);
  EXPECT_EQ(r.logs.at(0).rows, kLong);
  const std::size_t extra_columns = (kLong - kShort) * 7 * sizeof(double);
  // A sixth of what a whole read adds (as fit's and check's bounds): the compensation's and the
  // channels' worker threads each allocate in a malloc arena of their own, which keeps its freed
  // pieces, so the peak varies by several MB between runs whatever the rows (1-7 MB measured,
  // more under load); the 24 h and 72 h logs' validate peaks (259 and 199 MiB) bound it.
  EXPECT_LT(growth, extra_columns / 6) << growth << " bytes of peak RSS growth";
  std::printf("peak RSS growth %.1f MB for %.1f MB of extra columns; soak rows %zu\n", growth / 1e6,
              extra_columns / 1e6, r.logs.at(0).soak_rows);
}

}  // namespace
}  // namespace thermocal::cli
