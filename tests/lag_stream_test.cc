// The lag fit without the rows in memory (issue 14 item 2; thermal_models/lag_rows.h and
// src/lag_log_rows.h): block means built as the rows pass (Decimator), the prediction at every
// row in a second pass, give the fit of the series in memory bit for bit; and `thermocal lag` on
// a file (streamed) writes the lag.json it writes from the same bytes through a pipe (read whole).
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/derivative.h"
#include "chamber/profile.h"
#include "chamber/reader.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "thermal_models/lag_fit.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::models {
namespace {

using chamber::Column;
const std::string kSource = THERMOCAL_SOURCE_DIR;

/// A series visited in chunks of `chunk` rows (the last shorter), as a streamed log is.
class ChunkedRows : public LagRows {
 public:
  ChunkedRows(const LagSeries& s, std::size_t chunk) : s_(s), chunk_(chunk) {}
  std::size_t rows() const override { return s_.time_s.size(); }
  double first_time_s() const override { return s_.time_s.front(); }
  double last_time_s() const override { return s_.time_s.back(); }
  const std::vector<std::size_t>& break_rows() const override { return s_.break_rows; }
  void Visit(const std::function<void(const LagChunk&)>& f) const override {
    ++visits;
    const std::span<const double> t = s_.time_s, d = s_.drive_c, y = s_.sensor_c;
    for (std::size_t b = 0; b < t.size(); b += chunk_) {
      const std::size_t n = std::min(chunk_, t.size() - b);
      f(LagChunk{t.subspan(b, n), d.subspan(b, n), y.subspan(b, n), b});
    }
  }
  mutable int visits = 0;

 private:
  const LagSeries& s_;
  std::size_t chunk_;
};

chamber::SimulationResult Simulate(const std::string& profile, double rate_hz, std::uint64_t seed) {
  const chamber::Profile p = chamber::LoadProfile(kSource + "/data/profiles/" + profile);
  const chamber::SensorDescription s =
      chamber::LoadSensor(kSource + "/data/sensors/consumer-mems.json");
  chamber::SimulationOptions o;
  o.rate_hz = rate_hz;
  o.seed = seed;
  return chamber::Simulate(p, s, o);
}

LagSeries Series(const chamber::ChamberLog& log, Column drive = Column::kCaseTemp) {
  LagSeries s;
  s.time_s = log.time();
  s.drive_c = log[drive];
  s.sensor_c = log[Column::kSensorTemp];
  s.break_rows = chamber::BreakRows(log);
  return s;
}

/// A series with two recorded gaps (blocks restart after each).
LagSeries WithGaps(LagSeries s) {
  const std::size_t n = s.time_s.size();
  for (std::size_t j = n / 3; j < n; ++j) s.time_s[j] += 500.0;
  for (std::size_t j = 2 * n / 3; j < n; ++j) s.time_s[j] += 1234.5;
  s.break_rows = {n / 3, 2 * n / 3};
  return s;
}

void ExpectSameBits(const DecimatedSeries& a, const DecimatedSeries& b) {
  EXPECT_EQ(a.series.time_s, b.series.time_s);
  EXPECT_EQ(a.series.drive_c, b.series.drive_c);
  EXPECT_EQ(a.series.sensor_c, b.series.sensor_c);
  EXPECT_EQ(a.series.break_rows, b.series.break_rows);
  EXPECT_EQ(a.first_row, b.first_row);
  EXPECT_EQ(a.stretch_first_s, b.stretch_first_s);
  EXPECT_EQ(a.stretch_last_s, b.stretch_last_s);
}

TEST(LagStream, DecimatorInChunksIsDecimate) {
  const LagSeries s = WithGaps(Series(Simulate("standard.json", 1.0, 3).log));
  for (double block_s : {0.0, 1e-3, 2.5, 10.0, 60.0, 3600.0})
    for (std::size_t chunk : {std::size_t{1}, std::size_t{7}, std::size_t{4096}}) {
      Decimator d(block_s, s.break_rows, true);
      ChunkedRows(s, chunk).Visit([&](const LagChunk& c) { d.Add(c); });
      SCOPED_TRACE(fmt::format("{} s blocks, chunks of {}", block_s, chunk));
      ExpectSameBits(d.Finish(), Decimate(s, block_s));
    }
}

void ExpectSameFit(const LagFitResult& a, const LagFitResult& b) {
  ASSERT_EQ(a.summary.status, b.summary.status) << a.summary.message;
  EXPECT_EQ(a.summary.message, b.summary.message);
  EXPECT_EQ(a.summary.iterations, b.summary.iterations);
  EXPECT_EQ(a.summary.final_cost, b.summary.final_cost);
  EXPECT_EQ(a.summary.cost_evaluations, b.summary.cost_evaluations);
  EXPECT_EQ(a.model.tau_s, b.model.tau_s);
  EXPECT_EQ(a.model.self_heating_c, b.model.self_heating_c);
  EXPECT_EQ(a.values, b.values);
  EXPECT_EQ(a.std_errors, b.std_errors);
  EXPECT_EQ(a.covariance, b.covariance);
  EXPECT_EQ(a.prediction_rms_c, b.prediction_rms_c);
  EXPECT_EQ(a.residual_sigma_c, b.residual_sigma_c);
  ASSERT_EQ(a.logs.size(), b.logs.size());
  for (std::size_t l = 0; l < a.logs.size(); ++l) {
    EXPECT_EQ(a.logs[l].rows, b.logs[l].rows);
    EXPECT_EQ(a.logs[l].blocks, b.logs[l].blocks);
    EXPECT_EQ(a.logs[l].row_rms_c, b.logs[l].row_rms_c);
    EXPECT_EQ(a.logs[l].block_rms_c, b.logs[l].block_rms_c);
    EXPECT_EQ(a.logs[l].initial_c, b.logs[l].initial_c);
  }
}

TEST(LagStream, FitOverChunkedRowsIsTheFitInMemory) {
  // A long 1 Hz run (the grid search then runs on coarser blocks than the fit), with gaps; one
  // node from the case, two from the chamber (chamber -> case -> die), the fitted initial state,
  // two logs together.
  const chamber::SimulationResult sim = Simulate("standard.json", 1.0, 5);
  const LagSeries a = WithGaps(Series(sim.log));
  const LagSeries a_chamber = WithGaps(Series(sim.log, Column::kChamberTemp));
  const LagSeries b = Series(Simulate("mixed-rates.json", 0.5, 6).log);
  struct Case {
    int nodes;
    LagInitialState initial;
    bool two_logs;
  };
  for (const Case& c :
       {Case{1, LagInitialState::kSteadyState, false},
        Case{2, LagInitialState::kSteadyState, false}, Case{1, LagInitialState::kFitted, true}}) {
    LagFitOptions o;
    o.num_nodes = c.nodes;
    o.initial_state = c.initial;
    const LagSeries& first = c.nodes == 2 ? a_chamber : a;
    std::vector<LagSeries> in{first};
    if (c.two_logs) in.push_back(b);
    const LagFitResult whole = FitLag(in, o);
    const ChunkedRows ra(first, 1000), rb(b, 333);
    std::vector<const LagRows*> rows{&ra};
    if (c.two_logs) rows.push_back(&rb);
    SCOPED_TRACE(fmt::format("{} nodes, {} logs", c.nodes, rows.size()));
    EXPECT_TRUE(whole.summary.IsUsable()) << whole.summary.message;
    ExpectSameFit(FitLag(rows, o), whole);
    EXPECT_EQ(ra.visits, 2);  // the block means, the prediction
  }
}

TEST(LagStream, WithoutDecimationTheRowsMustBeInMemory) {
  const LagSeries a = Series(Simulate("standard.json", 0.2, 7).log);
  LagFitOptions o;
  o.decimate_s = 0.0;
  const ChunkedRows rows(a, 100);
  EXPECT_THROW(FitLag(std::vector<const LagRows*>{&rows}, o), std::invalid_argument);
}

/// lag.json without what names the input (its path, the command line) or the run (the time).
nlohmann::json Numbers(nlohmann::json j) {
  if (j.is_object()) {
    for (const char* key : {"path", "created_utc", "command_line", "tool_version", "solve_time_s"})
      j.erase(key);
    for (auto& [key, value] : j.items()) value = Numbers(value);
  } else if (j.is_array()) {
    for (auto& value : j) value = Numbers(value);
  }
  return j;
}

TEST(LagStream, LagOfAFileIsTheLagOfTheSameBytesReadWhole) {
  testing::TempDir dir("lag-stream");
  const std::string sim = dir / "sim.csv";
  chamber::WriteCanonicalCsvFile(sim, Simulate("mixed-rates.json", 1.0, 9).log);
  for (const std::string& log : {kSource + "/data/sample/standard-1hz.csv", sim}) {
    const std::string streamed = dir / "streamed.json", whole = dir / "whole.json";
    const std::string bin = THERMOCAL_BINARY;
    ASSERT_EQ(
        testing::ShellExitCode(bin + " --quiet lag " + log + " --drive case --out " + streamed), 0);
    // Through a pipe: copied to a temporary file (LogInput), then streamed as the file.
    ASSERT_EQ(testing::ShellExitCode("cat " + log + " | " + bin +
                                     " --quiet lag /dev/stdin --drive case --out " + whole),
              0);
    const auto a = nlohmann::json::parse(testing::Slurp(streamed));
    const auto b = nlohmann::json::parse(testing::Slurp(whole));
    EXPECT_EQ(Numbers(a), Numbers(b)) << log;
  }
}

TEST(LagStream, ALogThatCannotStreamIsReadWhole) {
  // The first 200 rows of a 1 Hz log thinned to one in 10: 20 steps of 10 s, gaps (> 5 x the
  // 1 s median) that a streamed read cannot list (chamber::UnlistedGapsError): lag reads the
  // log whole instead (a pipe from its copy), and writes the same from a file and a pipe.
  testing::TempDir dir("lag-slow-start");
  const std::string full = dir / "full.csv", slow = dir / "slow.csv";
  chamber::WriteCanonicalCsvFile(full, Simulate("mixed-rates.json", 1.0, 10).log);
  {
    std::ifstream in(full);
    std::ofstream out(slow);
    std::string line;
    for (long data = -1; std::getline(in, line);) {
      const bool is_data =
          !line.empty() && line[0] != '#' && data >= -1 && line.find("time_s") == std::string::npos;
      if (is_data) ++data;
      if (!is_data || data >= 200 || data % 10 == 0) out << line << "\n";
    }
  }
  EXPECT_EQ(chamber::ReadLog(slow, {}).report.gaps.size(), 20u);
  const std::string bin = THERMOCAL_BINARY;
  const std::string streamed = dir / "streamed.json", whole = dir / "whole.json";
  ASSERT_EQ(
      testing::ShellExitCode(bin + " --quiet lag " + slow + " --drive case --out " + streamed), 0);
  ASSERT_EQ(testing::ShellExitCode("cat " + slow + " | " + bin +
                                   " --quiet lag /dev/stdin --drive case --out " + whole),
            0);
  EXPECT_EQ(Numbers(nlohmann::json::parse(testing::Slurp(streamed))),
            Numbers(nlohmann::json::parse(testing::Slurp(whole))));
}

}  // namespace
}  // namespace thermocal::models
