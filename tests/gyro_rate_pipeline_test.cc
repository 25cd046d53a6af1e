// The gyro scale through `fit --rate-table-dps` and `compensate` (issue 11 item 4): a simulated
// rate-table run (static orientations and rate steps at each soak) fitted by FitLogs with the
// table's rates, the gyro_scale record against the simulator's truth, model.json round trips
// (and files without it still read), a held-out run (other soaks, other seed) compensated by
// Compensate: the rate steps' corrected means against the table's rates, to the noise floor and
// far below the offset-only correction; the refusals of the CLI path.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/rate_steps.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate.h"
#include "fit_pipeline.h"
#include "model_io.h"
#include "rate_table_test_util.h"
#include "simulated_run_util.h"

namespace thermocal::cli {
namespace {


chamber::SimulationResult SimulateRateRun(const std::vector<double>& soaks, std::uint64_t seed) {
  chamber::SimulationOptions o;
  o.rate_hz = 10.0;
  o.seed = seed;
  chamber::SimulationResult sim = chamber::Simulate(
      chamber::ParseProfile(testing::RateTableProfileJson(soaks, 30.0, 25.0, 12), "rate-table"),
      testing::RateTableSensor(), o);
  sim.log.report.path = "rate-table-" + std::to_string(seed) + ".csv";
  return sim;
}

FitPipelineOptions Options() {
  FitPipelineOptions o;
  o.gyro_rate.table_rates_dps = {50, 100, 200};
  return o;
}

struct Fitted {
  chamber::SimulationResult sim;
  ModelFile model;
};

const Fitted& Fit() {
  static const Fitted f = [] {
    Fitted x;
    x.sim = SimulateRateRun({0.0, 30.0, 60.0}, 5);
    x.model = FitLogs({&x.sim.log}, Options(), "gyro_rate_pipeline_test").model;
    return x;
  }();
  return f;
}

TEST(GyroRatePipeline, FitWritesTheGyroScaleAgainstTheTruth) {
  const ModelFile& m = Fit().model;
  ASSERT_TRUE(m.gyro_scale);
  ASSERT_TRUE(m.accel_triad);
  const GyroScaleRecord& g = *m.gyro_scale;
  EXPECT_EQ(g.steps, 54u);
  EXPECT_EQ(g.faces, 3);
  EXPECT_EQ(g.temperatures, 3);
  // Within 50 ppm / 0.1 mrad of the truth over the soaks' temperatures (the library test,
  // tests/gyro_rate_fit_test.cc, justifies them from the noise: ~1e-5 per soak).
  const chamber::SensorDescription sensor = testing::RateTableSensor();
  for (double t = g.model.scale.t_min_c; t <= g.model.scale.t_max_c; t += 5.0) {
    const Eigen::Matrix3d d = g.model.S(t) - sensor.GyroScaleMatrix(t);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) EXPECT_LT(std::abs(d(i, j)), i == j ? 50e-6 : 1e-4) << t;
  }
  // Round trip through model.json.
  const ModelFile back = ModelFileFromJson(ToJson(m), "model.json");
  ASSERT_TRUE(back.gyro_scale);
  EXPECT_EQ(back.gyro_scale->model.coefficients, g.model.coefficients);
  EXPECT_EQ(back.gyro_scale->model.order, g.model.order);
  EXPECT_NEAR((back.gyro_scale->SSigma(30.0) - g.SSigma(30.0)).norm(), 0.0, 1e-15);
  // Without the block the file reads as before; a bad block names its field.
  nlohmann::json j = ToJson(m);
  j["triad"].erase("gyro_scale");
  EXPECT_FALSE(ModelFileFromJson(j, "model.json").gyro_scale);
  nlohmann::json bad = ToJson(m);
  bad["triad"]["gyro_scale"]["s_row_major_chebyshev"][4] = {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0};
  try {
    ModelFileFromJson(bad, "model.json");
    FAIL();
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("s_row_major_chebyshev/4"), std::string::npos) << e.what();
  }
  nlohmann::json no_gyro = ToJson(m);
  no_gyro["channels"].erase("gyro_y_rad_s");
  try {
    ModelFileFromJson(no_gyro, "model.json");
    FAIL();
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gyro_y_rad_s has none"), std::string::npos) << e.what();
  }
}

// The held-out run (soaks 15 and 45 degC, seed 9): each rate step's mean of the compensated gyro
// against the table's rate. Compensate removes the gyro offset models (fitted on the static rows
// of the fit run) before S^-1: their own error at the held-out soaks (the gyro_z bump at 10 degC,
// the drift over the hours between the runs: ~2e-4 rad/s) is in every step, so the reference is
// what the TRUE S achieves after the same offsets, and the noise floor (the steps' standard
// errors, ~1.2e-4 rad/s per vector) bounds what no S can remove. The offset-only correction
// leaves S - I: ~3e-3 of up to 3.5 rad/s.
TEST(GyroRatePipeline, HeldOutRunCompensatesToTheNoiseFloor) {
  const ModelFile& m = Fit().model;
  const chamber::SimulationResult held = SimulateRateRun({15.0, 45.0}, 9);
  const CompensationResult with = Compensate(m, held.log);
  ModelFile offsets_only = m;
  offsets_only.gyro_scale.reset();
  const CompensationResult without = Compensate(offsets_only, held.log);
  chamber::RateStepAnalysis steps = chamber::FindRateSteps(held.log, chamber::RateStepOptions{});
  chamber::AssignCommandedRates({50, 100, 200}, 0.02, "held", &steps);
  ASSERT_EQ(steps.steps.size(), 36u);
  const chamber::SensorDescription sensor = testing::RateTableSensor();
  double ss_with = 0, ss_without = 0, ss_true = 0, ss_floor = 0;
  const std::array<chamber::Column, 3> gyros = {chamber::Column::kGyroX, chamber::Column::kGyroY,
                                                chamber::Column::kGyroZ};
  for (const chamber::RateStep& s : steps.steps) {
    Eigen::Vector3d truth = Eigen::Vector3d::Zero();
    truth[s.axis] = s.sign * s.commanded_rad_s;
    Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
    for (std::size_t r = s.begin_row; r < s.end_row; ++r)
      for (int i = 0; i < 3; ++i) {
        a[i] += with.corrected[gyros[i]][r];
        b[i] += without.corrected[gyros[i]][r];
      }
    a /= static_cast<double>(s.rows);
    b /= static_cast<double>(s.rows);
    const Eigen::Vector3d true_s = sensor.GyroScaleMatrix(s.temp_mean_c).partialPivLu().solve(b);
    ss_with += (a - truth).squaredNorm();
    ss_without += (b - truth).squaredNorm();
    ss_true += (true_s - truth).squaredNorm();
    for (double se : s.rate_se) ss_floor += se * se;
  }
  const double n = static_cast<double>(steps.steps.size());
  const double with_rms = std::sqrt(ss_with / n), without_rms = std::sqrt(ss_without / n),
               true_rms = std::sqrt(ss_true / n), floor = std::sqrt(ss_floor / n);
  EXPECT_LT(with_rms, 1.2 * true_rms) << with_rms << " true S " << true_rms;
  EXPECT_LT(with_rms, 3.0 * floor) << with_rms << " floor " << floor;
  EXPECT_LT(20.0 * with_rms, without_rms) << with_rms << " offsets only " << without_rms;
}

TEST(GyroRatePipeline, RefusesRatesThatMatchNoListedRate) {
  FitPipelineOptions o = Options();
  o.gyro_rate.table_rates_dps = {50, 100};
  try {
    FitLogs({&Fit().sim.log}, o, "test");
    FAIL();
  } catch (const chamber::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not within 2 % of any listed rate-table rate"),
              std::string::npos)
        << e.what();
  }
}

// chamber::RateStepStream (rate_steps.h): the steps of a log handed in pieces, in two passes, are
// FindRateSteps' of the whole log bit for bit (RateStepsToJson: every row count and statistic),
// for pieces of 1 row to a few thousand, on the run cut by gaps that leave stretch tails shorter
// than a block (joined to the block before) and a step split by a gap; a piece out of order is
// refused.
TEST(RateStepStream, PiecesGiveTheWholeLogsStepsBitForBit) {
  chamber::ChamberLog log = SimulateRateRun({0.0, 30.0}, 7).log;
  std::vector<bool> drop(log.rows(), false);
  const std::size_t n0 = log.rows();
  for (std::size_t cut : {n0 / 5, n0 / 3, n0 / 2 + 7, 3 * n0 / 4})
    for (std::size_t r = cut; r < cut + 100; ++r) drop[r] = true;  // 10 s gaps
  drop[n0 / 2 + 110] = true;  // a gap of one row after a 3-row stretch tail
  testing::DropRows(&log, drop);
  // The breaks as a read finds them (the gaps).
  const testing::TempDir dir("rate-step-stream");
  chamber::WriteCanonicalCsvFile(dir / "gaps.csv", log);
  log = chamber::ReadLog(dir / "gaps.csv", {});
  ASSERT_GE(log.report.gaps.size(), 4u);
  const chamber::RateStepOptions o;
  const chamber::RateStepAnalysis whole = chamber::FindRateSteps(log, o);
  ASSERT_GT(whole.steps.size(), 20u);
  ASSERT_GT(whole.trimmed_rows, 0u);
  const std::string expected = chamber::RateStepsToJson(whole, o).dump();
  std::array<bool, chamber::kNumColumns> has{};
  for (int c = 0; c < chamber::kNumColumns; ++c) has[c] = log.Has(static_cast<chamber::Column>(c));
  for (const std::size_t piece : {std::size_t{1}, std::size_t{7}, std::size_t{997}}) {
    chamber::RateStepStream s(o, log.rows(), chamber::BreakRows(log), has, log.report.median_dt_s);
    const std::vector<chamber::Column> cols = s.Columns();
    ASSERT_FALSE(cols.empty());
    auto pass = [&](bool statistics) {
      for (std::size_t b = 0; b < log.rows(); b += piece) {
        chamber::ChamberLog p;
        const std::size_t e = std::min(log.rows(), b + piece);
        for (chamber::Column c : cols)
          p[c].assign(log[c].begin() + static_cast<std::ptrdiff_t>(b),
                      log[c].begin() + static_cast<std::ptrdiff_t>(e));
        if (statistics)
          s.AddStatistics(p, b);
        else
          s.AddBlocks(p, b);
      }
    };
    pass(false);
    ASSERT_TRUE(s.NeedsStatistics());
    pass(true);
    EXPECT_EQ(chamber::RateStepsToJson(s.Finish(), o).dump(), expected) << piece;
  }
  chamber::RateStepStream s(o, log.rows(), chamber::BreakRows(log), has, log.report.median_dt_s);
  EXPECT_THROW(s.AddBlocks(log, 5), std::logic_error);
}

// The CLI: fit --rate-table-dps writes triad.gyro_scale and prints its summary; rates that match
// no listed rate exit 2 with the reason and write nothing; lut and export warn that S is not
// carried.
TEST(GyroRatePipeline, CommandLine) {
  const testing::TempDir dir("gyro-rate");
  const std::string log = dir / "rate-table.csv", model = dir / "model.json";
  chamber::WriteCanonicalCsvFile(log, Fit().sim.log);
  const testing::RunResult bad =
      testing::RunThermocal("fit '" + log + "' --rate-table-dps 50,100 --out '" + model + "'", dir);
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_NE(bad.err.find("not within 2 % of any listed rate-table rate"), std::string::npos)
      << bad.err;
  EXPECT_FALSE(std::filesystem::exists(model));
  const testing::RunResult ok = testing::RunThermocal(
      "fit '" + log + "' --rate-table-dps 50,100,200 --out '" + model + "'", dir);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.out.find("gyro scale: 54 rate steps at 3 temperatures on 3 faces"),
            std::string::npos)
      << ok.out;
  const nlohmann::json j = nlohmann::json::parse(testing::Slurp(model));
  EXPECT_TRUE(j["triad"].contains("gyro_scale"));
  const testing::RunResult lut = testing::RunThermocal(
      "lut '" + model + "' --format csv --out '" + (dir / "lut.csv") + "'", dir);
  EXPECT_EQ(lut.exit_code, 0) << lut.err;
  EXPECT_NE(lut.err.find("are not in the lookup tables"), std::string::npos) << lut.err;
  const testing::RunResult px4 = testing::RunThermocal(
      "export '" + model + "' --format px4 --out '" + (dir / "px4.params") + "'", dir);
  EXPECT_EQ(px4.exit_code, 0) << px4.err;
  EXPECT_NE(px4.err.find("PX4's parameters (TC_G* holds offsets only)"), std::string::npos)
      << px4.err;
}

}  // namespace
}  // namespace thermocal::cli
