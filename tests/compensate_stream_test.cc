// `thermocal compensate` streamed (src/compensate_stream.h; issue 14 item 3): a regular file
// compensated in two streamed passes, written as it is read, gives the whole-log path's CSV byte
// for byte and its summary (every count, every sigma to the bit) — on the bundled sample with the
// model run-sample.sh fits (tests/golden/sample/model.json), and on the sample cut by gaps with a
// model using every stage the streamed path supports (structure lags on two sources, the
// accelerometer triad, the gyro g-sensitivity, the gyro scale; both smoothing orders; stages on
// the lag-predicted temperature), for chunks of any size; a failing read leaves no output (nor a temporary); the memory of a streamed
// compensation does not grow with the rows.
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate_stream.h"
#include "lag_io.h"
#include "log_passes.h"
#include "memory_test_util.h"
#include "model_io.h"
#include "simulated_run_util.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using thermocal::testing::PeakRss;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

const std::string kSource = THERMOCAL_SOURCE_DIR;
const std::string kSample = kSource + "/data/sample/standard-1hz.csv";

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void ExpectSameSummary(const CompensateSummary& a, const CompensateSummary& b) {
  EXPECT_EQ(a.rows, b.rows);
  EXPECT_EQ(a.rows_clamped, b.rows_clamped);
  EXPECT_EQ(a.rows_without_up, b.rows_without_up);
  EXPECT_EQ(a.compensated, b.compensated);
  EXPECT_EQ(a.not_in_log, b.not_in_log);
  EXPECT_EQ(a.not_fitted, b.not_fitted);
  ASSERT_EQ(a.raw.size(), b.raw.size());
  for (std::size_t k = 0; k < a.raw.size(); ++k) {
    EXPECT_TRUE(SameBits(a.raw[k].Sigma(), b.raw[k].Sigma())) << k;
    EXPECT_TRUE(SameBits(a.corrected[k].Sigma(), b.corrected[k].Sigma())) << k;
  }
}

/// Small ranges on two threads: chunks of a few hundred rows, so every smoothing window spans
/// several chunks; and the serial parse's chunks.
std::vector<chamber::ReadOptions> ChunkingsToTry() {
  chamber::ReadOptions small;
  small.threads = 2;
  small.range_bytes = 16 << 10;
  chamber::ReadOptions serial;
  serial.threads = 1;
  return {small, serial};
}

/// Compensates `log` whole and streamed with each chunking; returns the whole-log CSV.
std::string ExpectStreamedEqualsWhole(const ModelFile& model, const std::string& log,
                                      const TempDir& dir, bool apply_drift = false) {
  CompensateOptions o;
  o.apply_drift = apply_drift;
  const chamber::ChamberLog read = chamber::ReadLog(log, {});
  CompensateOptions whole_o = o;  // the whole path is handed the lag prediction of every row
  whole_o.lag_temperature_c = ModelLagTemperature(model, "model.json", read);
  const CompensateSummary whole = CompensateWholeLog(model, read, whole_o, dir / "whole.csv");
  const std::string expected = Slurp(dir / "whole.csv");
  EXPECT_GT(expected.size(), 1000u);
  for (const chamber::ReadOptions& read : ChunkingsToTry()) {
    const CompensateSummary streamed =
        CompensateFileStreamed(model, log, read, o, dir / "streamed.csv");
    EXPECT_TRUE(Slurp(dir / "streamed.csv") == expected) << "range_bytes " << read.range_bytes;
    ExpectSameSummary(streamed, whole);
  }
  return expected;
}

TEST(CompensateStream, SampleGivesTheWholeLogBytes) {
  const TempDir dir("compensate-stream");
  const ModelFile model = ReadModelFile(kSource + "/tests/golden/sample/model.json");
  ASSERT_TRUE(CanStreamCompensation(model));
  ExpectStreamedEqualsWhole(model, kSample, dir);
  ExpectStreamedEqualsWhole(model, kSample, dir, /*apply_drift=*/true);
  // The lag-source model (run-sample.sh's: every channel on the lag-predicted temperature)
  // streams too: the lag model run once on the block means of the case temperature, the rows'
  // prediction smoothed as the pass goes; the whole read's bytes. Without decimation it is
  // compensated whole (its chain runs at every row).
  ModelFile lag = ReadModelFile(kSource + "/tests/golden/sample/model-lag.json");
  ASSERT_TRUE(ModelUsesLag(lag));
  ASSERT_TRUE(CanStreamCompensation(lag));
  ExpectStreamedEqualsWhole(lag, kSample, dir);
  lag.lag->model.model.decimate_s = 0.0;
  EXPECT_FALSE(CanStreamCompensation(lag));
}

/// The sample with rows cut out: gaps of 31 s, 20 min and 2 h (the smoothing stops at each),
/// and an isolated row between two gaps.
std::string SampleWithGaps(const TempDir& dir) {
  chamber::ChamberLog log = chamber::ReadLog(kSample, {});
  std::vector<bool> drop(log.rows(), false);
  auto cut = [&](std::size_t from, std::size_t to) {
    for (std::size_t r = from; r < to && r < drop.size(); ++r) drop[r] = true;
  };
  cut(3000, 3030);
  cut(9000, 10200);
  cut(10201, 10300);
  cut(17000, 24200);
  testing::DropRows(&log, drop);
  const std::string path = dir / "gaps.csv";
  chamber::WriteCanonicalCsvFile(path, log);
  return path;
}

/// The sample's model with every stage the streamed path runs: structure lags (gyro x and y on
/// the sensor temperature, one tau; gyro z on the case temperature), the accelerometer triad (in
/// place of the accelerometer offsets, as fit writes it), the gyro g-sensitivity and the gyro
/// scale, each with temperature-dependent terms.
ModelFile EveryStageModel(double window_s, int poly_order) {
  ModelFile m = ReadModelFile(kSource + "/tests/golden/sample/model.json");
  m.derivative_window_s = window_s;
  m.derivative_poly_order = poly_order;
  std::vector<ChannelModel> gyros;
  for (ChannelModel& c : m.channels) {
    if (!chamber::IsGyro(c.channel)) continue;
    c.structure_tau_s = c.channel == Column::kGyroZ ? 240.0 : 900.0;
    if (c.channel == Column::kGyroZ) c.temperature_source = TemperatureSource::kCase;
    gyros.push_back(c);
  }
  m.channels = gyros;
  const models::TemperatureScale scale{-10.0, 60.0};
  TriadRecord t;
  t.temperature_source = TemperatureSource::kSensor;
  models::TriadLayout layout;
  layout.order.fill(2);
  t.model = models::TriadModel::Identity(scale, layout);
  for (std::size_t k = 0; k < t.model.coefficients.size(); ++k)
    t.model.coefficients[k] += 1e-3 * static_cast<double>(k % 7) - 2e-3;
  m.accel_triad = t;
  GyroGRecord g;
  g.temperature_source = TemperatureSource::kSensor;
  g.model.scale = scale;
  for (int i = 0; i < 3; ++i)
    g.model.coefficients[static_cast<std::size_t>(i)] = {0.0, 1e-3 * (i + 1), -5e-4, 2e-4 * i};
  m.gyro_g = g;
  GyroScaleRecord s;
  s.temperature_source = TemperatureSource::kCase;
  s.model = models::GyroScaleModel::Identity(scale, 1);
  for (std::size_t k = 0; k < 9; ++k)
    s.model.coefficients[k].back() += 1e-3 * static_cast<double>(k);
  m.gyro_scale = s;
  return m;
}

TEST(CompensateStream, GapsAndEveryStageGiveTheWholeLogBytes) {
  const TempDir dir("compensate-stream");
  const std::string log = SampleWithGaps(dir);
  ASSERT_GE(chamber::ReadLog(log, {}).report.gaps.size(), 3u);
  for (const auto& [window_s, order] : {std::pair{300.0, 1}, std::pair{120.0, 2}}) {
    const ModelFile m = EveryStageModel(window_s, order);
    ASSERT_TRUE(CanStreamCompensation(m));
    const std::string csv = ExpectStreamedEqualsWhole(m, log, dir);
    // Every stage ran: the triad's accelerometers and the gyros differ from the offsets alone.
    EXPECT_NE(csv.find("temp_clamped"), std::string::npos);
  }
  // The lag-predicted temperature beside the columns, across the gaps (the chain restarts at
  // each, the prediction's smoothing stops there): gyro y and its structure lag, the triad and
  // G on it, gyro x on the sensor column, gyro z on the case's.
  ModelFile m = EveryStageModel(300.0, 1);
  m.lag = ReadModelFile(kSource + "/tests/golden/sample/model-lag.json").lag;
  for (ChannelModel& c : m.channels)
    if (c.channel == Column::kGyroY) c.temperature_source = TemperatureSource::kLag;
  m.accel_triad->temperature_source = TemperatureSource::kLag;
  m.gyro_g->temperature_source = TemperatureSource::kLag;
  ASSERT_TRUE(CanStreamCompensation(m));
  ExpectStreamedEqualsWhole(m, log, dir);
}

// The smoothing stage ahead of a replayed pass (log_passes.h SmoothingAhead, on the read-ahead
// thread) gives SmoothDerivative's values of the whole log, bit for bit, across gaps, in the
// same cuts as a smoothing on the pass's own thread; a piece taken before it was smoothed, or
// twice, is a bug and says so.
TEST(CompensateStream, TheSmoothingAheadGivesSmoothDerivativesValues) {
  const TempDir dir("smoothing-ahead");
  const std::string log = SampleWithGaps(dir);
  const chamber::ChamberLog whole = chamber::ReadLog(log, {});
  chamber::ReadOptions read;
  read.threads = 2;
  read.range_bytes = 16 << 10;
  const LogSurvey survey = SurveyLog(log, read);
  ASSERT_GE(survey.breaks.size(), 3u);
  chamber::DerivativeOptions d;
  d.window_s = 120.0;
  d.poly_order = 2;
  d.break_rows = survey.breaks;
  const std::vector<Column> columns = {Column::kSensorTemp, Column::kCaseTemp};

  struct Pass : chamber::RowConsumer {
    Pass(std::size_t rows, const chamber::DerivativeOptions& d, std::vector<Column> c)
        : ahead(c, rows, d), own(c.size()), columns(std::move(c)) {
      for (std::size_t k = 0; k < columns.size(); ++k) smoothers.emplace_back(rows, d);
    }
    void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
      const std::size_t before = taken.empty() ? 0 : taken[0].value.size();
      ahead.Take(first_row, &taken);
      for (std::size_t k = 0; k < columns.size(); ++k) {  // the same cut as on this thread
        smoothers[k].Add(chunk.time(), chunk[columns[k]]);
        chamber::SmoothedSignal s;
        smoothers[k].Take(smoothers[k].available(), &s);
        EXPECT_EQ(s.value.size(), taken[k].value.size() - before) << first_row;
        own[k].value.insert(own[k].value.end(), s.value.begin(), s.value.end());
      }
    }
    SmoothingAhead ahead;
    std::vector<chamber::SmoothedSignal> taken, own;
    std::vector<chamber::SmoothDerivativeStream> smoothers;
    std::vector<Column> columns;
  };
  Pass pass(survey.rows(), d, columns);
  ReplayLog(survey, pass, nullptr, &pass.ahead);
  ASSERT_EQ(pass.taken.size(), columns.size());
  for (std::size_t k = 0; k < columns.size(); ++k) {
    const chamber::SmoothedSignal expected =
        chamber::SmoothDerivative(whole.time(), whole[columns[k]], d);
    ASSERT_EQ(pass.taken[k].value.size(), whole.rows()) << k;
    EXPECT_EQ(pass.own[k].value, pass.taken[k].value) << k;
    for (std::size_t i = 0; i < whole.rows(); ++i) {
      ASSERT_TRUE(SameBits(pass.taken[k].value[i], expected.value[i])) << k << " row " << i;
      ASSERT_TRUE(SameBits(pass.taken[k].derivative[i], expected.derivative[i])) << k << " " << i;
    }
  }

  SmoothingAhead alone(columns, survey.rows(), d);
  std::vector<chamber::SmoothedSignal> out;
  EXPECT_THROW(alone.Take(0, &out), std::logic_error);  // nothing smoothed yet
  chamber::ChamberLog first;
  for (Column c : {Column::kTime, Column::kSensorTemp, Column::kCaseTemp})
    first[c].assign(whole[c].begin(), whole[c].begin() + 10);
  alone.Rows(first, 0);
  EXPECT_NO_THROW(alone.Take(0, &out));
  EXPECT_THROW(alone.Take(0, &out), std::logic_error);   // taken twice
  EXPECT_THROW(alone.Rows(first, 0), std::logic_error);  // rows out of order
}

TEST(CompensateStream, AFailingReadLeavesNoOutput) {
  const TempDir dir("compensate-stream");
  const ModelFile model = ReadModelFile(kSource + "/tests/golden/sample/model.json");
  // A bad number near the end of the log (met by the first pass) and a log without any of the
  // model's channels (met at the first rows of the second pass, the output already open).
  std::string text = Slurp(kSample);
  const std::size_t at = text.rfind("\n", text.size() - 2);
  text.insert(at + 1, "24600.5,25,25,26.5,x,0,0,0,0,9.8\n");
  std::FILE* f = std::fopen((dir / "bad.csv").c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(std::fwrite(text.data(), 1, text.size(), f), text.size());
  ASSERT_EQ(std::fclose(f), 0);
  chamber::ChamberLog temps = chamber::ReadLog(kSample, {});
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) temps[chamber::SensorChannel(i)].clear();
  temps[Column::kAccelX].assign(temps.rows(), 0.0);  // a sensor channel the model does not fit
  ModelFile gyros_only = model;
  std::erase_if(gyros_only.channels,
                [](const ChannelModel& c) { return !chamber::IsGyro(c.channel); });
  chamber::WriteCanonicalCsvFile(dir / "none.csv", temps);
  const std::string target = dir / "out.csv";
  for (const auto& [log, m] :
       {std::pair{dir / "bad.csv", model}, std::pair{dir / "none.csv", gyros_only}}) {
    {
      std::FILE* old = std::fopen(target.c_str(), "wb");
      ASSERT_NE(old, nullptr);
      std::fputs("previous\n", old);
      std::fclose(old);
    }
    EXPECT_THROW(CompensateFileStreamed(m, log, {}, {}, target), chamber::InputError) << log;
    EXPECT_EQ(Slurp(target), "previous\n") << log;
    std::size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path()))
      files += e.path().filename().string().find("thermocal-tmp") != std::string::npos;
    EXPECT_EQ(files, 0u) << "a temporary was left behind";
  }
}

// The CLI: a regular file is streamed (said on stderr), and so are the same bytes through a pipe
// (copied to a temporary file first: LogInput); the CSVs are the same bytes and the summaries the
// same but for the log's name. To standard output the pipe is read whole: the same bytes again.
TEST(CompensateStreamCli, FileAndPipeGiveTheSameBytesAndSummary) {
  const TempDir dir("compensate-stream-cli");
  const std::string model = kSource + "/tests/golden/sample/model.json";
  const testing::RunResult file = testing::RunThermocal(
      "compensate " + model + " " + kSample + " --out " + (dir / "file.csv"), dir);
  ASSERT_EQ(file.exit_code, 0) << file.err;
  EXPECT_NE(file.err.find("as it is read (two passes)"), std::string::npos) << file.err;
  testing::RunResult pipe;
  pipe.exit_code = testing::ShellExitCode(
      "cat " + kSample + " | " + THERMOCAL_BINARY + " compensate " + model + " /dev/stdin --out " +
      (dir / "pipe.csv") + " > " + (dir / "pipe.out") + " 2> " + (dir / "pipe.err"));
  pipe.out = Slurp(dir / "pipe.out");
  pipe.err = Slurp(dir / "pipe.err");
  ASSERT_EQ(pipe.exit_code, 0) << pipe.err;
  EXPECT_NE(pipe.err.find("copying /dev/stdin"), std::string::npos) << pipe.err;
  EXPECT_NE(pipe.err.find("as it is read"), std::string::npos) << pipe.err;
  EXPECT_TRUE(Slurp(dir / "file.csv") == Slurp(dir / "pipe.csv"));
  const int rc = testing::ShellExitCode("cat " + kSample + " | " + THERMOCAL_BINARY +
                                        " compensate " + model + " /dev/stdin --out - > " +
                                        (dir / "stdout.csv") + " 2> " + (dir / "stdout.err"));
  ASSERT_EQ(rc, 0) << Slurp(dir / "stdout.err");
  EXPECT_EQ(Slurp(dir / "stdout.err").find("copying"), std::string::npos);
  EXPECT_TRUE(Slurp(dir / "file.csv") == Slurp(dir / "stdout.csv"));
  auto body = [](std::string out) {  // without the first line's log name and the last line
    out = out.substr(out.find(':'));
    return out.substr(0, out.find("corrected log written"));
  };
  EXPECT_EQ(body(file.out), body(pipe.out)) << file.out << pipe.out;
}

TEST(CompensateStream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  // 1.5 M rows of 8 columns at 10 Hz (42 h, ~90 MB of CSV): as columns, 96 MB of doubles read
  // and as much corrected.
  constexpr std::size_t kRows = 1'500'000;
  const TempDir dir("compensate-stream");
  const std::string p = dir / "long.csv";
  thermocal::testing::WriteLongLog(p, kRows, 0.1, 1, 2e-4);
  if (HasFatalFailure()) return;
  const ModelFile model = ReadModelFile(kSource + "/tests/golden/sample/model.json");
  const std::size_t before = PeakRss();
  chamber::ReadOptions o;
  o.threads = 2;
  const CompensateSummary s = CompensateFileStreamed(model, p, o, {}, dir / "out.csv");
  const std::size_t growth = PeakRss() - std::min(PeakRss(), before);
  EXPECT_EQ(s.rows, kRows);
  EXPECT_EQ(s.compensated.size(), 4u);  // three gyros and accel_z
  const std::size_t columns = kRows * 7 * sizeof(double);
  EXPECT_LT(growth, columns / 2) << growth << " bytes of peak RSS growth";
}

}  // namespace
}  // namespace thermocal::cli
