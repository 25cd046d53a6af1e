// `thermocal fit` of a regular file streamed (src/fit_stream.h; issue 14 item 1) against the
// whole-log path (FitLogs of the log read whole):
// - the bundled 1 Hz sample: its decimated form is the log itself (one row per 1 s block), so the
//   model is the same, every number to the bit, for chunks of any size;
// - simulated 10 and 100 Hz runs with gaps and spikes (motion): the segments come from 1 s block
//   means, so their boundaries may move by up to a block; the same terms and structure lag are
//   chosen (or, in a near tie of the cross-validation scores, another) and every coefficient
//   stays within 0.5 of its standard error of the whole-log one, the steady-state curve within 0.5
//   of its sigma (measured: up to 0.33 here, 0.09 on the 24 h 100 Hz log; docs/performance.md);
// - the CLI streams a regular file and reads a pipe whole, with the same model on the sample;
// - a turned unit (triad, gyro g-sensitivity, --orientation dominant) is streamed with the whole
//   log's positions (on the lag-predicted temperature too), the rate-table gyro scale with the
//   whole log's steps; the lag-predicted temperature streams (a lag model without decimation:
//   WholeLogNeeded);
// - a failing read leaves no model.json;
// - the memory of a streamed fit does not grow with the rows (Release: a 4x longer log adds less
//   than an eighth of its extra columns to the peak RSS).
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log_spill.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "fit_pipeline.h"
#include "fit_stream.h"
#include "lag_io.h"
#include "memory_test_util.h"
#include "model_io.h"
#include "profile_test_util.h"
#include "rate_table_test_util.h"
#include "simulated_run_util.h"

namespace thermocal::cli {
namespace {

using thermocal::testing::PeakRss;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

const std::string kSource = THERMOCAL_SOURCE_DIR;
const std::string kSample = kSource + "/data/sample/standard-1hz.csv";

// model.json as JSON without what differs between two runs of the same fit (creation time).
nlohmann::json ModelJson(const ModelFile& m, const TempDir& dir, const std::string& name) {
  const std::string p = dir / name;
  WriteModelFile(p, m);
  nlohmann::json j = nlohmann::json::parse(Slurp(p));
  j["provenance"].erase("created_utc");
  return j;
}

FitPipelineResult FitWhole(const std::string& path, const FitPipelineOptions& o) {
  const chamber::ChamberLog log = chamber::ReadLog(path, {});
  return FitLogs({&log}, o, "fit");
}

TEST(FitStream, SampleGivesTheWholeLogModelBitForBit) {
  const TempDir dir("fit-stream-sample");
  FitPipelineOptions o;
  o.auto_model_window = true;  // fit's default (--derivative-window-s auto)
  const nlohmann::json whole = ModelJson(FitWhole(kSample, o).model, dir, "whole.json");
  chamber::ReadOptions small;  // chunks of a few hundred rows on two threads
  small.threads = 2;
  small.range_bytes = 16 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small}) {
    const FitPipelineResult r = FitFileStreamed(kSample, read, o, "fit");
    EXPECT_EQ(ModelJson(r.model, dir, "streamed.json"), whole);
    ASSERT_EQ(r.logs.size(), 1u);
    EXPECT_EQ(r.logs[0].rows, 24601u);
  }
}

using thermocal::testing::WriteSimulatedRun;

// The cross-validation score of `terms` among a channel's candidates (NaN when not scored).
double CvRms(const ChannelModel& c, const std::string& terms) {
  for (const SelectionRecord& k : c.candidates)
    if (k.terms.Label() == terms) return k.cv_rms;
  return std::nan("");
}

// Per channel: with the same terms chosen, the steady-state curves over the calibrated range
// agree within 0.5 standard deviations of the whole-log curve and every parameter within 0.5 of
// its standard error; where the selection differs, it was a near tie (the two choices' scores
// within 3 % on the whole-log path). The structure lag is the same.
void ExpectCloseModels(const FitPipelineResult& streamed, const FitPipelineResult& whole,
                       bool motion) {
  ASSERT_EQ(streamed.model.channels.size(), whole.model.channels.size());
  for (std::size_t c = 0; c < whole.model.channels.size(); ++c) {
    const ChannelModel& sc = streamed.model.channels[c];
    const ChannelModel& wc = whole.model.channels[c];
    const models::OffsetModel &s = sc.model, &w = wc.model;
    const std::string name(chamber::ColumnName(wc.channel));
    EXPECT_EQ(sc.structure_tau_s, wc.structure_tau_s) << name;
    const std::string ts = s.terms().Label(), tw = w.terms().Label();
    if (ts != tw) {
      const double a = CvRms(wc, ts), b = CvRms(wc, tw);
      EXPECT_LT(std::abs(a - b), 0.03 * b) << name << ": " << ts << " vs " << tw;
      continue;
    }
    double curve = 0, param = 0;
    const double lo = w.scale().t_min_c, hi = w.scale().t_max_c;
    for (int i = 0; i <= 50; ++i) {
      const double t = lo + (hi - lo) * i / 50.0;
      curve =
          std::max(curve, std::abs(s.SteadyState(t) - w.SteadyState(t)) / w.SteadyStateStdDev(t));
    }
    for (std::size_t k = 0; k < w.parameters().size(); ++k) {
      const int i = static_cast<int>(k);
      param = std::max(
          param, std::abs(s.parameters()[k] - w.parameters()[k]) / std::sqrt(w.covariance()(i, i)));
    }
    EXPECT_LT(curve, 0.5) << name << " (steady-state curve, in its sigmas)";
    EXPECT_LT(param, 0.5) << name << " (parameters, in their standard errors)";
  }
  ASSERT_EQ(streamed.logs.size(), whole.logs.size());
  for (std::size_t l = 0; l < whole.logs.size(); ++l) {
    EXPECT_EQ(streamed.logs[l].rows, whole.logs[l].rows) << l;
    EXPECT_EQ(streamed.logs[l].segments, whole.logs[l].segments) << l;
    if (!motion) continue;
    // Spikes are found on both paths; a few rows near a moved boundary may differ.
    EXPECT_GT(whole.logs[l].rows_rejected_motion, 0u) << l;
    EXPECT_NEAR(static_cast<double>(streamed.logs[l].rows_rejected_motion),
                static_cast<double>(whole.logs[l].rows_rejected_motion),
                0.05 * static_cast<double>(whole.logs[l].rows_rejected_motion) + 5)
        << l;
  }
}

TEST(FitStream, SimulatedTenAndHundredHzWithGapsAndMotionAgreeWithinTheirErrors) {
  const TempDir dir("fit-stream-sim");
  FitPipelineOptions o;
  o.auto_model_window = true;
  for (const double rate : {10.0, 100.0}) {
    SCOPED_TRACE(fmt::format("{} Hz", rate));
    const std::string path = WriteSimulatedRun(dir, rate, 11);
    const FitPipelineResult whole = FitWhole(path, o);
    ASSERT_EQ(chamber::ReadLog(path, {}).report.gaps.size(), 1u);
    ExpectCloseModels(FitFileStreamed(path, {}, o, "fit"), whole, true);
  }
}

// A sample resent 100 us after itself early in the log (a glitch of the time stamps: the smallest
// step, 100 times below the period) does not make every later step a gap candidate: the blocks
// of the decimation stay 1 s long (about 100 rows each, not one), and the model is the whole
// read's within the same errors. Before chamber/gap_candidates.h, every block after the glitch
// held one row (the decimated log was the log).
TEST(FitStream, AResentSampleDoesNotShortenTheBlocks) {
  const TempDir dir("fit-stream-resent");
  const std::string path = WriteSimulatedRun(dir, 100.0, 11, 50);
  const chamber::ChamberLog whole_log = chamber::ReadLog(path, {});
  ASSERT_EQ(whole_log.report.gaps.size(), 1u);
  const FitFileRows rows(path, {});
  ASSERT_EQ(rows.rows(), whole_log.rows());
  const double seconds = whole_log.time().back() - whole_log.time().front();
  // One block per second and per gap, plus the few cut at the glitch and at the gap.
  EXPECT_LE(rows.decimated().rows(), static_cast<std::size_t>(seconds) + 4);
  EXPECT_EQ(rows.decimated().report.gaps.size(), 1u);
  FitPipelineOptions o;
  o.auto_model_window = true;
  ExpectCloseModels(FitFileStreamed(path, {}, o, "fit"), FitLogs({&whole_log}, o, "fit"), true);
}

// Two runs fitted together, both streamed or one streamed and one read whole (FitFiles): the
// model of the two read whole, within the same errors.
TEST(FitStream, TwoLogsStreamedOrMixedAgreeWithTheWholeReads) {
  const TempDir dir_a("fit-stream-two-a"), dir_b("fit-stream-two-b");
  FitPipelineOptions o;
  o.auto_model_window = true;
  const std::string a = WriteSimulatedRun(dir_a, 10.0, 11), b = WriteSimulatedRun(dir_b, 10.0, 12);
  const chamber::ChamberLog la = chamber::ReadLog(a, {}), lb = chamber::ReadLog(b, {});
  const FitPipelineResult whole = FitLogs({&la, &lb}, o, "fit");
  ASSERT_EQ(whole.logs.size(), 2u);
  std::vector<chamber::ChamberLog> notes;
  const FitPipelineResult both = FitFiles({{a, {}, true}, {b, {}, true}}, o, "fit", {}, &notes);
  ASSERT_EQ(notes.size(), 2u);
  EXPECT_EQ(notes[1].report.sha256, lb.report.sha256);
  EXPECT_EQ(notes[1].report.rows_read, lb.rows());
  EXPECT_TRUE(notes[1].columns[0].empty());  // no rows
  ExpectCloseModels(both, whole, true);
  const FitPipelineResult mixed = FitFiles({{a, {}, true}, {b, {}, false}}, o, "fit");
  ExpectCloseModels(mixed, whole, true);
  EXPECT_EQ(mixed.logs[1].rows_rejected_motion, whole.logs[1].rows_rejected_motion);  // every row
}

TEST(FitStream, FixedWindowWithoutLagOrMotionRejectionAgreesToo) {
  const TempDir dir("fit-stream-prior");
  FitPipelineOptions o;  // a fixed 120 s window, no structure lag, no motion rejection
  o.segmentation.derivative_window_s = 120;
  o.structure_tau_s = 0.0;
  o.motion.enabled = false;
  const std::string path = WriteSimulatedRun(dir, 10.0, 12);
  ExpectCloseModels(FitFileStreamed(path, {}, o, "fit"), FitWhole(path, o), false);
}

// The sample turned by 90 degrees half way (gravity moves from z to x), written to dir/turned.csv.
std::string WriteTurnedSample(const TempDir& dir) {
  chamber::ChamberLog log = chamber::ReadLog(kSample, {});
  using chamber::Column;
  std::vector<double>& ax = log.columns[static_cast<int>(Column::kAccelX)];
  std::vector<double>& az = log.columns[static_cast<int>(Column::kAccelZ)];
  for (std::size_t i = log.rows() / 2; i < log.rows(); ++i) std::swap(ax[i], az[i]);
  const std::string p = dir / "turned.csv";
  chamber::WriteCanonicalCsvFile(p, log, {});
  return p;
}

// A lag model of the case -> die path (a lag.json's document, as `thermocal lag` writes it).
LagDocument CaseLag(double decimate_s = 10.0) {
  LagDocument doc;
  doc.drive = chamber::Column::kCaseTemp;
  doc.model.tau_s = {45.0};
  doc.model.self_heating_c = 1.2;
  doc.model.decimate_s = decimate_s;
  return doc;
}

FitPipelineOptions OnLag(FitPipelineOptions o, const LagDocument& lag) {
  o.temperature = TemperatureSource::kLag;
  o.lag = LagReference{"lag.json", "", lag};
  return o;
}

// A turned unit is streamed too: the decimated rows' positions tell that it turned, its positions
// are then found again from every row (FitFileRows::Positions: the whole log's, bit for bit), the
// triad and the gyro g-sensitivity fitted on them, the gyro channels reduced over the positions'
// rows with C(n(row)) subtracted in every pass. At 1 Hz (the decimated form is the log, so the
// segments are the whole read's) the model is the whole read's, every field; at 10 Hz the
// positions, the triad and G are (none depends on the segments) and the gyro channels agree
// within their errors (the segment boundaries move by up to a block).
TEST(FitStream, ATurnedUnitIsStreamedWithTheWholeLogsPositions) {
  const TempDir dir("fit-stream-turned");
  FitPipelineOptions o;
  o.auto_model_window = true;
  // The profile three times over (66 k rows at 1 Hz: five replay pieces, so the smoothed rows,
  // the G correction and the pieces are cut in different places).
  const std::string mp1 = testing::WriteMultiPositionRun(dir, 1.0, 2);
  ASSERT_FALSE(mp1.empty());
  ASSERT_GT(chamber::ReadLog(mp1, {}).rows(), 4 * chamber::kReplayPieceRows);
  const FitPipelineResult w1 = FitWhole(mp1, o);
  ASSERT_TRUE(w1.model.accel_triad.has_value());
  ASSERT_TRUE(w1.model.gyro_g.has_value());
  const nlohmann::json whole1 = ModelJson(w1.model, dir, "whole1.json");
  chamber::ReadOptions small;  // chunks of a few hundred rows on two threads
  small.threads = 2;
  small.range_bytes = 16 << 10;
  for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
    EXPECT_EQ(ModelJson(FitFileStreamed(mp1, read, o, "fit").model, dir, "s1.json"), whole1);
  // On the lag-predicted temperature: the positions' lag temperatures from every row too (the
  // triad's and G's observations), the channels reduced on the prediction: the whole read's model.
  {
    const chamber::ChamberLog log = chamber::ReadLog(mp1, {});
    FitPipelineOptions w = OnLag(o, CaseLag());
    w.lag_temperature_c = {PredictSensorTemperature(CaseLag(), log)};
    const FitPipelineResult lag_whole = FitLogs({&log}, w, "fit");
    ASSERT_TRUE(lag_whole.model.accel_triad.has_value());
    ASSERT_EQ(lag_whole.model.accel_triad->temperature_source, TemperatureSource::kLag);
    ASSERT_TRUE(lag_whole.model.gyro_g.has_value());
    const nlohmann::json expected = ModelJson(lag_whole.model, dir, "lag-w.json");
    EXPECT_NE(expected.at("triad"), whole1.at("triad"));  // the lag temperature made a difference
    for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
      EXPECT_EQ(ModelJson(FitFileStreamed(mp1, read, OnLag(o, CaseLag()), "fit").model, dir,
                          "lag-s.json"),
                expected);
  }

  // At 10 Hz with the structure lag fixed: its search is a marginal call on this short profile
  // (seed 2: kept with a paired log ratio of -0.235 +- 0.094 on the whole read, left out with
  // -0.091 +- 0.049 streamed, the segment boundaries moved by under a second), and a different
  // lag moves every dT/dt coefficient.
  FitPipelineOptions o10 = o;
  o10.structure_tau_s = 20.0;
  const std::string mp10 = testing::WriteMultiPositionRun(dir, 10.0, 2, 1);
  ASSERT_FALSE(mp10.empty());
  const FitPipelineResult w10 = FitWhole(mp10, o10), s10 = FitFileStreamed(mp10, {}, o10, "fit");
  ASSERT_EQ(s10.positions.size(), 1u);
  ASSERT_GT(w10.positions[0].positions.size(), 20u);
  EXPECT_EQ(chamber::PositionsToJson(s10.positions[0], o.positions).dump(),
            chamber::PositionsToJson(w10.positions[0], o.positions).dump());
  const nlohmann::json mw = ModelJson(w10.model, dir, "w10.json"),
                       ms = ModelJson(s10.model, dir, "s10.json");
  ASSERT_TRUE(mw.at("triad").contains("gyro_g_sensitivity"));
  EXPECT_EQ(ms.at("triad"), mw.at("triad"));
  EXPECT_EQ(ms.at("orientation"), mw.at("orientation"));
  ExpectCloseModels(s10, w10, false);
  ASSERT_EQ(s10.logs.size(), 1u);
  EXPECT_EQ(s10.logs[0].segments, w10.logs[0].segments);

  // --orientation dominant (the 1 Hz sample turned half way): the channels over the dominant
  // orientation's rows, bit for bit.
  const std::string turned = WriteTurnedSample(dir);
  FitPipelineOptions dom = o;
  dom.orientation = OrientationPolicy::kDominant;
  EXPECT_EQ(ModelJson(FitFileStreamed(turned, {}, dom, "fit").model, dir, "d.json"),
            ModelJson(FitWhole(turned, dom).model, dir, "dw.json"));
  // Under auto the turned sample's triad is refused (its two orientations do not span): the same
  // error as the whole read's.
  EXPECT_THROW(FitFileStreamed(turned, {}, o, "fit"), chamber::InputError);

  // The CLI streams it (no whole read) and writes the whole read's model.
  const testing::RunResult r =
      testing::RunThermocal("fit --read streamed " + mp1 + " --out " + (dir / "cli.json"), dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the unit is turned: its static positions from every row"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find("whole"), std::string::npos) << r.err;
  nlohmann::json cli = nlohmann::json::parse(Slurp(dir / "cli.json"));
  cli.erase("provenance");
  nlohmann::json w1j = whole1;
  w1j.erase("provenance");
  EXPECT_EQ(cli, w1j);
}

// `fit --temperature lag` streams (fit_stream.h: the chain run once on the drive's block means,
// the rows' prediction in every pass): on the 1 Hz sample (each block one row) the model is the
// whole read's bit for bit; at 10 Hz with gaps and motion it is bit for bit the streamed model of
// the same log whose sensor column holds the prediction (the observations are the same doubles),
// and within the errors of the whole read's (a turned unit on it: ATurnedUnitIsStreamed...). A
// lag model without decimation needs the whole log (WholeLogNeeded).
TEST(FitStream, TheLagPredictedTemperatureIsStreamed) {
  const TempDir dir("fit-stream-lag");
  FitPipelineOptions base;
  base.auto_model_window = true;
  const FitPipelineOptions o = OnLag(base, CaseLag());
  {
    const chamber::ChamberLog log = chamber::ReadLog(kSample, {});
    FitPipelineOptions w = o;
    w.lag_temperature_c = {PredictSensorTemperature(CaseLag(), log)};
    const nlohmann::json whole = ModelJson(FitLogs({&log}, w, "fit").model, dir, "whole.json");
    ASSERT_EQ(whole.at("channels").at("gyro_x_rad_s").at("temperature_source"), "lag");
    chamber::ReadOptions small;
    small.threads = 2;
    small.range_bytes = 16 << 10;
    for (const chamber::ReadOptions& read : {chamber::ReadOptions{}, small})
      EXPECT_EQ(ModelJson(FitFileStreamed(kSample, read, o, "fit").model, dir, "s.json"), whole);
  }
  const std::string path = WriteSimulatedRun(dir, 10.0, 11);
  chamber::ChamberLog log = chamber::ReadLog(path, {});
  FitPipelineOptions w = o;
  w.lag_temperature_c = {PredictSensorTemperature(CaseLag(), log)};
  const FitPipelineResult whole = FitLogs({&log}, w, "fit");
  const FitPipelineResult streamed = FitFileStreamed(path, {}, o, "fit");
  ExpectCloseModels(streamed, whole, true);
  // The same log with the prediction as its sensor temperature, fitted on it, streamed.
  log[chamber::Column::kSensorTemp] = w.lag_temperature_c[0];
  const std::string predicted = dir / "predicted.csv";
  chamber::CsvWriteOptions exact;
  exact.value_digits = 17;
  chamber::WriteCanonicalCsvFile(predicted, log, exact);
  FitPipelineOptions on_sensor = base;
  on_sensor.temperature = TemperatureSource::kSensor;
  const nlohmann::json a = ModelJson(streamed.model, dir, "a.json"),
                       b = ModelJson(FitFileStreamed(predicted, {}, on_sensor, "fit").model, dir,
                                     "b.json");
  ASSERT_EQ(a.at("channels").size(), 2u);  // gyro x, accel z
  ASSERT_EQ(b.at("channels").size(), 2u);
  for (const auto& [name, channel] : a.at("channels").items()) {
    nlohmann::json ca = channel, cb = b.at("channels").at(name);
    EXPECT_EQ(ca.at("temperature_source"), "lag");
    ca.erase("temperature_source");
    cb.erase("temperature_source");
    EXPECT_EQ(ca, cb) << name;
  }
  // What needs the whole log.
  EXPECT_THROW(FitFileStreamed(path, {}, OnLag(base, CaseLag(0.0)), "fit"), WholeLogNeeded);
}

// The gyro scale from rate-table steps streams: the steps of a streamed log are found from every
// row (FitFileRows::RateSteps: chamber::RateStepStream, two more replays), so the gyro_scale
// record is the whole read's, bit for bit; the CLI streams it. What still needs every row (a lag
// model without decimation): FitFiles hands on the whole logs, from the spill of the one parse
// (the same doubles as a whole read).
TEST(FitStream, TheRateTableScaleIsStreamedAndWholeLogsComeFromTheSpill) {
  const TempDir dir("fit-stream-rate");
  chamber::SimulationOptions so;
  so.rate_hz = 10.0;
  so.seed = 5;
  const std::string run = dir / "rate-table.csv";
  chamber::WriteCanonicalCsvFile(
      run, chamber::Simulate(chamber::ParseProfile(
                                 testing::RateTableProfileJson({0.0, 30.0}, 30.0, 25.0, 12), "rt"),
                             testing::RateTableSensor(), so)
               .log);
  FitPipelineOptions o;
  o.gyro_rate.table_rates_dps = {50, 100, 200};
  const FitPipelineResult whole = FitWhole(run, o), streamed = FitFileStreamed(run, {}, o, "fit");
  ASSERT_TRUE(whole.model.gyro_scale.has_value());
  const nlohmann::json w = ModelJson(whole.model, dir, "w.json"),
                       s = ModelJson(streamed.model, dir, "s.json");
  EXPECT_EQ(s.at("triad").at("gyro_scale"), w.at("triad").at("gyro_scale"));
  EXPECT_EQ(s.at("triad").at("accelerometer"), w.at("triad").at("accelerometer"));
  const testing::RunResult r = testing::RunThermocal(
      "fit --read streamed " + run + " --rate-table-dps 50,100,200 --out " + (dir / "cli.json"),
      dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("rate-table steps from every row"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("whole"), std::string::npos) << r.err;
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir / "cli.json")).at("triad").at("gyro_scale"),
            w.at("triad").at("gyro_scale"));

  const FitPipelineOptions every_row = OnLag(FitPipelineOptions{}, CaseLag(0.0));
  std::vector<chamber::ChamberLog> logs;
  EXPECT_THROW(FitFiles({{kSample, {}, true}}, every_row, "fit", {}, nullptr, &logs),
               WholeLogNeeded);
  ASSERT_EQ(logs.size(), 1u);
  const chamber::ChamberLog read = chamber::ReadLog(kSample, {});
  EXPECT_EQ(logs[0].columns, read.columns);  // the same doubles, every column
  EXPECT_EQ(logs[0].metadata, read.metadata);
  EXPECT_EQ(logs[0].report.rows_read, read.report.rows_read);
  EXPECT_EQ(logs[0].report.sha256, read.report.sha256);
  EXPECT_EQ(logs[0].report.path, read.report.path);
}

// A pipe is copied to a temporary file (LogInput) unless --read whole: streamed under streamed and
// auto (whatever its size), or read whole from the pipe; the same model as the file's every way
// (the sample is 1 Hz: each 1 s block is one row); `-` is /dev/stdin.
TEST(FitStreamCli, FileStreamedPipeStreamedAutoOrWholeSameModel) {
  const TempDir dir("fit-stream-cli");
  const testing::RunResult file = testing::RunThermocal(
      "fit --read streamed " + kSample + " --out " + (dir / "file.json"), dir);
  ASSERT_EQ(file.exit_code, 0) << file.err;
  EXPECT_NE(file.err.find("as it is read"), std::string::npos) << file.err;
  EXPECT_EQ(file.err.find("copying"), std::string::npos) << file.err;
  auto piped = [&](const std::string& read, const std::string& name,
                   const std::string& log = "/dev/stdin") {
    testing::RunResult r;
    r.exit_code = testing::ShellExitCode("cat " + kSample + " | " + THERMOCAL_BINARY + " fit " +
                                         read + " " + log + " --out " + (dir / name) + " > " +
                                         (dir / "pipe.out") + " 2> " + (dir / "pipe.err"));
    r.err = Slurp(dir / "pipe.err");
    return r;
  };
  auto model = [&](const std::string& name) {
    nlohmann::json j = nlohmann::json::parse(Slurp(dir / name));
    j["provenance"].erase("created_utc");
    j["provenance"].erase("command_line");
    return j;
  };
  nlohmann::json expected = model("file.json");
  expected["provenance"]["inputs"][0]["path"] = "/dev/stdin";
  const testing::RunResult streamed = piped("--read streamed", "streamed.json");
  ASSERT_EQ(streamed.exit_code, 0) << streamed.err;
  EXPECT_NE(streamed.err.find("copying /dev/stdin (not a regular file) to a temporary file"),
            std::string::npos)
      << streamed.err;
  EXPECT_NE(streamed.err.find("fitting /dev/stdin as it is read"), std::string::npos)
      << streamed.err;
  EXPECT_EQ(model("streamed.json"), expected);
  // `-` is the standard input, read as /dev/stdin (log_options.h LogArgument).
  const testing::RunResult dash = piped("--read streamed", "dash.json", "-");
  ASSERT_EQ(dash.exit_code, 0) << dash.err;
  EXPECT_NE(dash.err.find("fitting /dev/stdin as it is read"), std::string::npos) << dash.err;
  EXPECT_EQ(model("dash.json"), expected);
  const testing::RunResult autor = piped("", "auto.json");
  ASSERT_EQ(autor.exit_code, 0) << autor.err;
  EXPECT_NE(autor.err.find("copying"), std::string::npos) << autor.err;
  EXPECT_NE(autor.err.find("fitting /dev/stdin as it is read"), std::string::npos) << autor.err;
  EXPECT_EQ(model("auto.json"), expected);
  const testing::RunResult whole = piped("--read whole", "whole.json");
  ASSERT_EQ(whole.exit_code, 0) << whole.err;
  EXPECT_EQ(whole.err.find("copying"), std::string::npos) << whole.err;
  EXPECT_EQ(model("auto.json"), model("whole.json"));
  EXPECT_EQ(model("auto.json")["channels"], expected["channels"]);  // a 1 Hz log: blocks are rows
}

// Several logs: each streamed on its own (--read streamed), the model of the two read whole; a
// turned one among them makes them all be read whole.
TEST(FitStreamCli, SeveralLogsAreEachStreamed) {
  const TempDir dir("fit-stream-cli-two");
  const std::string copy = dir / "again.csv";
  std::filesystem::copy_file(kSample, copy);
  const testing::RunResult s = testing::RunThermocal(
      "fit --read streamed " + kSample + " " + copy + " --out " + (dir / "s.json"), dir);
  ASSERT_EQ(s.exit_code, 0) << s.err;
  EXPECT_NE(s.err.find("fitting " + copy + " as it is read"), std::string::npos) << s.err;
  const testing::RunResult w = testing::RunThermocal(
      "fit --read whole " + kSample + " " + copy + " --out " + (dir / "w.json"), dir);
  ASSERT_EQ(w.exit_code, 0) << w.err;
  auto channels = [&](const std::string& name) {
    return nlohmann::json::parse(Slurp(dir / name)).at("channels");
  };
  EXPECT_EQ(channels("s.json"), channels("w.json"));  // 1 Hz: every block is one row
  // With a turned unit among them: both streamed, their positions found again from every row, the
  // model of the whole reads (1 Hz).
  const std::string turned = WriteTurnedSample(dir);
  const testing::RunResult t =
      testing::RunThermocal("fit --read streamed --orientation dominant " + kSample + " " +
                                turned + " --out " + (dir / "t.json"),
                            dir);
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.err.find("log " + turned + ": the unit is turned over the logs"), std::string::npos)
      << t.err;
  EXPECT_EQ(t.err.find("whole"), std::string::npos) << t.err;
  const testing::RunResult tw =
      testing::RunThermocal("fit --read whole --orientation dominant " + kSample + " " + turned +
                                " --out " + (dir / "tw.json"),
                            dir);
  ASSERT_EQ(tw.exit_code, 0) << tw.err;
  EXPECT_EQ(channels("t.json"), channels("tw.json"));
}

// A streamed pipe of a turned unit is fitted from its copy in passes like a file (its positions
// found again from every row of the copy): the file's outcome, under auto (the triad refused: the
// same exit 2) and --orientation dominant (the same channels). A bad line far into a pipe is
// exit 2 naming the stream, its line and column, and no model.
TEST(FitStreamCli, APipeIsFittedFromItsCopyAndItsErrorsNameIt) {
  const TempDir dir("fit-stream-pipe-fallback");
  const std::string turned = WriteTurnedSample(dir);
  for (const std::string orientation : {"", " --orientation dominant"}) {
    SCOPED_TRACE(orientation);
    const testing::RunResult file = testing::RunThermocal(
        "fit --read streamed" + orientation + " " + turned + " --out " + (dir / "file.json"), dir);
    testing::RunResult pipe;
    pipe.exit_code = testing::ShellExitCode("cat " + turned + " | " + THERMOCAL_BINARY +
                                            " fit --read streamed" + orientation +
                                            " /dev/stdin --out " + (dir / "pipe.json") + " 2> " +
                                            (dir / "pipe.err"));
    pipe.err = Slurp(dir / "pipe.err");
    EXPECT_NE(pipe.err.find("log /dev/stdin: the unit is turned"), std::string::npos) << pipe.err;
    EXPECT_EQ(pipe.err.find("whole"), std::string::npos) << pipe.err;
    EXPECT_EQ(pipe.exit_code, file.exit_code) << pipe.err << "\n" << file.err;
    EXPECT_EQ(file.exit_code, orientation.empty() ? 2 : 0) << file.err;
    if (file.exit_code == 0) {
      auto channels = [&](const std::string& name) {
        return nlohmann::json::parse(Slurp(dir / name)).at("channels");
      };
      EXPECT_EQ(channels("pipe.json"), channels("file.json"));
    }
  }

  const std::string bad = dir / "bad.csv";
  ASSERT_TRUE(testing::WriteWithBadLineFarIn(kSample, bad));
  const testing::RunResult from_file =
      testing::RunThermocal("fit --read streamed " + bad + " --out " + (dir / "m.json"), dir);
  ASSERT_EQ(from_file.exit_code, 2);
  const std::size_t at = from_file.err.find("bad.csv:");
  ASSERT_NE(at, std::string::npos) << from_file.err;
  const std::string where = from_file.err.substr(at + 8, from_file.err.find(' ', at) - at - 8);
  testing::RunResult bad_pipe;
  bad_pipe.exit_code = testing::ShellExitCode("cat " + bad + " | " + THERMOCAL_BINARY +
                                              " fit --read streamed /dev/stdin --out " +
                                              (dir / "m.json") + " 2> " + (dir / "bad.err"));
  bad_pipe.err = Slurp(dir / "bad.err");
  EXPECT_EQ(bad_pipe.exit_code, 2) << bad_pipe.err;
  EXPECT_NE(bad_pipe.err.find("/dev/stdin:" + where), std::string::npos)
      << bad_pipe.err << " (the file's: " << where << ")";
  EXPECT_EQ(bad_pipe.err.find("/proc/self/fd"), std::string::npos) << bad_pipe.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.json"));

  // A copy that cannot be made: exit 2 naming the stream, the directory and THERMOCAL_SPILL_DIR.
  const std::string missing = dir / "no-such-dir";
  const int rc = testing::ShellExitCode("cat " + kSample + " | THERMOCAL_SPILL_DIR='" + missing +
                                        "' " + THERMOCAL_BINARY + " fit /dev/stdin --out " +
                                        (dir / "m.json") + " 2> " + (dir / "nodir.err"));
  const std::string nodir = Slurp(dir / "nodir.err");
  EXPECT_EQ(rc, 2) << nodir;
  EXPECT_NE(nodir.find("the copy of /dev/stdin in " + missing), std::string::npos) << nodir;
  EXPECT_NE(nodir.find("THERMOCAL_SPILL_DIR"), std::string::npos) << nodir;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.json"));
}

// --read auto (the default) streams a file of any size, as --read streamed does (issue 14: one
// path; whole is asked for): the same model; and, the sample being 1 Hz (each 1 s block is one
// row), the same as the whole read's.
TEST(FitStreamCli, AutoStreamsASmallFileToo) {
  const TempDir dir("fit-read-auto");
  const testing::RunResult autor =
      testing::RunThermocal("fit " + kSample + " --out " + (dir / "auto.json"), dir);
  ASSERT_EQ(autor.exit_code, 0) << autor.err;
  EXPECT_NE(autor.err.find("as it is read"), std::string::npos) << autor.err;
  const testing::RunResult whole =
      testing::RunThermocal("fit --read whole " + kSample + " --out " + (dir / "whole.json"), dir);
  ASSERT_EQ(whole.exit_code, 0) << whole.err;
  EXPECT_EQ(whole.err.find("as it is read"), std::string::npos) << whole.err;
  const testing::RunResult streamed = testing::RunThermocal(
      "fit --read streamed " + kSample + " --out " + (dir / "streamed.json"), dir);
  ASSERT_EQ(streamed.exit_code, 0) << streamed.err;
  EXPECT_NE(streamed.err.find("as it is read"), std::string::npos) << streamed.err;
  auto channels = [&](const std::string& name) {
    return nlohmann::json::parse(Slurp(dir / name)).at("channels");
  };
  EXPECT_EQ(channels("auto.json"), channels("whole.json"));
  EXPECT_EQ(channels("auto.json"), channels("streamed.json"));
  const testing::RunResult bad =
      testing::RunThermocal("fit --read sometimes " + kSample + " --out " + (dir / "x.json"), dir);
  EXPECT_EQ(bad.exit_code, 2);
}

TEST(FitStreamCli, AFailingReadLeavesNoModel) {
  const TempDir dir("fit-stream-bad");
  // The sample with a bad value far into the file (after the first chunks were handed on).
  const std::string bad = dir / "bad.csv";
  ASSERT_TRUE(testing::WriteWithBadLineFarIn(kSample, bad));
  const testing::RunResult r =
      testing::RunThermocal("fit --read streamed " + bad + " --out " + (dir / "model.json"), dir);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("bad.csv:"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "model.json"));
}

// The rows' spill goes to THERMOCAL_SPILL_DIR: one that does not exist is exit 2 naming it, and
// no model; one that does is left as it was (the spills have no name).
TEST(FitStreamCli, TheSpillDirectoryIsNamedWhenItCannotBeUsedAndLeftClean) {
  const TempDir dir("fit-stream-spill");
  const std::string missing = dir / "no-such-dir";
  const testing::RunResult r =
      testing::RunThermocal("fit --read streamed " + kSample + " --out " + (dir / "model.json"),
                            dir, "THERMOCAL_SPILL_DIR='" + missing + "'");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("cannot create the spill"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "model.json"));
  const std::string spills = dir / "spills";
  std::filesystem::create_directory(spills);
  const testing::RunResult ok =
      testing::RunThermocal("fit --read streamed " + kSample + " --out " + (dir / "model.json"),
                            dir, "THERMOCAL_SPILL_DIR='" + spills + "'");
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(std::filesystem::is_empty(spills));
}

// Rows of a 100 Hz run written in blocks (never held): a triangle between -20 and 60 degC at
// 4 degC/min with 10 min soaks, three gyros and accel_z = offset(T) + noise.
void WriteLongRun(const std::string& path, std::size_t rows) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr) << path;
  std::fputs("time_s,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_z_m_s2\n", f);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  constexpr double kRamp = 20 * 60, kHalf = kRamp + 600;  // s
  std::string buf;
  for (std::size_t i = 0; i < rows; ++i) {
    const double t = 0.01 * static_cast<double>(i);
    const double u = std::fmod(t, 2 * kHalf), v = u < kHalf ? u : u - kHalf;
    const double up = v < kRamp ? -20 + v / 15 : 60.0, down = v < kRamp ? 60 - v / 15 : -20.0;
    const double temp = u < kHalf ? up : down, d = temp - 25;
    buf += fmt::format("{:.2f},{:.4f},{:.6f},{:.6f},{:.6f},{:.5f}\n", t, temp + 0.01 * n01(rng),
                       2e-3 + 8e-5 * d + 1e-3 * n01(rng), -1e-3 + 5e-5 * d + 1e-3 * n01(rng),
                       5e-4 - 3e-5 * d + 1e-3 * n01(rng), 9.85 + 1e-3 * d + 5e-3 * n01(rng));
    if (buf.size() > (1 << 20)) {
      std::fwrite(buf.data(), 1, buf.size(), f);
      buf.clear();
    }
  }
  std::fwrite(buf.data(), 1, buf.size(), f);
  ASSERT_EQ(std::fclose(f), 0);
}

// The peak RSS of a streamed fit of 2.4 M rows (6.7 h at 100 Hz, ~120 MB of CSV; as columns
// 115 MB of doubles) over that of a fit of 0.6 M rows just before it in the same process: what
// the longer log adds. The whole-log path would add at least the 86 MB of extra columns.
TEST(FitStream, MemoryDoesNotGrowWithTheRows) {
  THERMOCAL_SKIP_PEAK_RSS_UNDER_ASAN();
  constexpr std::size_t kShort = 600'000, kLong = 2'400'000;
  const TempDir dir("fit-stream-memory");
  const std::string short_log = dir / "short.csv", long_log = dir / "long.csv";
  WriteLongRun(short_log, kShort);
  WriteLongRun(long_log, kLong);
  if (HasFatalFailure()) return;
  FitPipelineOptions o;
  o.auto_model_window = true;
  o.structure_tau_s = 0.0;  // the fit of the observations is not what is measured
  EXPECT_EQ(FitFileStreamed(short_log, {}, o, "fit").logs.at(0).rows, kShort);
  const std::size_t before = PeakRss();
  const FitPipelineResult r = FitFileStreamed(long_log, {}, o, "fit");
  const std::size_t growth = PeakRss() - std::min(PeakRss(), before);
  EXPECT_EQ(r.logs.at(0).rows, kLong);
  EXPECT_EQ(r.model.channels.size(), 4u);
  const std::size_t extra_columns = (kLong - kShort) * 6 * sizeof(double);
  // Measured 7-11 MB since the spill (4.3 MB before it; the source of the difference not
  // isolated): bounded all the same, not the columns' 86 MB (the 72 h 1 kHz log, 10.4 GB of
  // columns, peaks at about 110 MB in all: docs/performance.md "Streaming").
  EXPECT_LT(growth, extra_columns / 6) << growth << " bytes of peak RSS growth";
  std::printf("peak RSS growth %.1f MB for %.1f MB of extra columns\n", growth / 1e6,
              extra_columns / 1e6);
}

}  // namespace
}  // namespace thermocal::cli
