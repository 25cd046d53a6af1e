// Static positions and orientation changes (chamber/positions.h) on simulated runs with known
// attitudes (chamber/profile.h turns): the positions and their gravity directions, temperatures
// and noise; no false position change on z-up runs from noise, spikes or the accelerometer
// offsets' thermal drift; pauses during a turn; logs without an accelerometer.
#include "chamber/positions.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <random>
#include <string>

#include "chamber/derivative.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"

namespace thermocal::chamber {
namespace {

const std::string kSourceDir = THERMOCAL_SOURCE_DIR;

Profile ProfileFrom(const std::string& steps) {
  return ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "start_c": 25.0, "steps": [)" + steps + "]}",
      "test-profile");
}

// Six orientations at a soak, back to z up, a ramp, two more turns at a cold soak.
const char* kSixSteps = R"(
  {"soak": 20},
  {"turn": {"up": [1, 0, 0]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [-1, 0, 0]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [0, 1, 0]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [0, -1, 0]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [0, 0, -1]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [0, 0, 1]}, "turn_s": 20},
  {"ramp": -10, "rate_c_per_min": 1.0}, {"soak": 30},
  {"turn": {"rotation_deg": [45, 0, 0]}, "turn_s": 20}, {"soak": 10},
  {"turn": {"up": [0, 0, 1]}, "turn_s": 20},
  {"ramp": 25, "rate_c_per_min": 1.0}, {"soak": 10})";

SimulationResult Sim(const Profile& p, std::uint64_t seed, double rate_hz = 1.0) {
  SimulationOptions o;
  o.seed = seed;
  o.rate_hz = rate_hz;
  return Simulate(p, LoadSensor(kSourceDir + "/data/sensors/consumer-mems.json"), o);
}

// A slice of the log's rows [b, e), every column it has.
ChamberLog Piece(const ChamberLog& log, std::size_t b, std::size_t e) {
  ChamberLog piece;
  for (int i = 0; i < kNumColumns; ++i)
    if (!log.columns[i].empty())
      piece.columns[i].assign(log.columns[i].begin() + static_cast<std::ptrdiff_t>(b),
                              log.columns[i].begin() + static_cast<std::ptrdiff_t>(e));
  return piece;
}

// Hands the log to `pass` in pieces of 1 to 7000 rows (sizes from `rng`).
template <typename Pass>
void InPieces(const ChamberLog& log, std::mt19937& rng, Pass pass) {
  std::uniform_int_distribution<std::size_t> size(1, 7000);
  for (std::size_t b = 0; b < log.rows();) {
    const std::size_t e = std::min(log.rows(), b + (size(rng) % 4 == 0 ? 1 : size(rng)));
    pass(Piece(log, b, e), b);
    b = e;
  }
}

// PositionStream in pieces (1 to 7000 rows, the second pass cut elsewhere than the first) gives
// FindPositions's analysis of the whole log bit for bit: with gaps that leave a stretch a tail
// shorter than min_block_rows (joined to the block before) or a single short block, a gap inside
// a position, and a position of more than 100000 first differences (every 2nd taken for its
// noise).
TEST(Positions, StreamedInPiecesIsTheWholeLogsAnalysisBitForBit) {
  const Profile p = ProfileFrom(R"({"soak": 20}, {"turn": {"up": [1, 0, 0]}, "turn_s": 20},
    {"soak": 10}, {"ramp": 35, "rate_c_per_min": 2.0}, {"turn": {"up": [0, -1, 0]}, "turn_s": 20},
    {"soak": 10})");
  SimulationResult r = Sim(p, 5, 100.0);
  ChamberLog& log = r.log;
  for (const std::size_t row : {50'001u, 60'000u, 60'002u, 150'257u, 150'258u, 200'001u}) {
    ASSERT_LT(row, log.rows());
    log.report.gaps.push_back({log.time()[row - 1], log.time()[row], row, row + 2});
  }
  const PositionOptions o;
  const PositionAnalysis whole = FindPositions(log, o);
  ASSERT_EQ(whole.positions.size(), 3u) << whole.Summary();
  ASSERT_GT(whole.positions[0].rows, 100'001u);
  std::array<bool, kNumColumns> has{};
  for (int i = 0; i < kNumColumns; ++i) has[i] = log.Has(static_cast<Column>(i));
  for (const std::uint32_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    PositionStream s(o, log.rows(), BreakRows(log), has);
    InPieces(log, rng, [&](const ChamberLog& piece, std::size_t first) {
      s.AddBlocks(piece, first);
    });
    ASSERT_TRUE(s.NeedsStatistics());
    InPieces(log, rng, [&](const ChamberLog& piece, std::size_t first) {
      s.AddStatistics(piece, first);
    });
    const PositionAnalysis streamed = s.Finish();
    EXPECT_EQ(PositionsToJson(streamed, o).dump(), PositionsToJson(whole, o).dump()) << seed;
    EXPECT_EQ(streamed.sample_period_s, whole.sample_period_s);
  }
}

TEST(Positions, AStreamRefusesRowsOutOfOrderAndAnEarlyFinish) {
  const SimulationResult r = Sim(ProfileFrom(R"({"soak": 10})"), 1);
  std::array<bool, kNumColumns> has{};
  for (int i = 0; i < kNumColumns; ++i) has[i] = r.log.Has(static_cast<Column>(i));
  PositionStream s({}, r.log.rows(), {}, has);
  EXPECT_THROW(s.AddBlocks(Piece(r.log, 5, 10), 5), std::logic_error);  // not from row 0
  s.AddBlocks(Piece(r.log, 0, 100), 0);
  EXPECT_THROW(s.NeedsStatistics(), std::logic_error);  // rows 100.. missing
  ChamberLog no_gyro = Piece(r.log, 100, 200);
  no_gyro[Column::kGyroX].clear();
  EXPECT_THROW(s.AddBlocks(no_gyro, 100), std::logic_error);
  s.AddBlocks(Piece(r.log, 100, r.log.rows()), 100);
  ASSERT_TRUE(s.NeedsStatistics());
  s.AddStatistics(Piece(r.log, 0, 50), 0);
  EXPECT_THROW(s.Finish(), std::logic_error);  // the position is not summed yet
}

TEST(Positions, FindsEveryDwellWithItsGravityDirection) {
  const Profile p = ProfileFrom(kSixSteps);
  const SimulationResult r = Sim(p, 3);
  const PositionAnalysis a = FindPositions(r.log, {});
  ASSERT_TRUE(a.has_accelerometer);
  ASSERT_EQ(a.positions.size(), 9u) << a.Summary();
  EXPECT_EQ(a.orientations.size(), 7u) << a.Summary();  // +-x, +-y, +-z, and 45 deg about x
  EXPECT_TRUE(a.ChangesOrientation());
  EXPECT_EQ(a.static_rows + a.unsettled_rows + a.moving_rows, a.rows);
  // The dominant orientation is z up (the first soak and both ramps).
  EXPECT_EQ(a.orientations[static_cast<std::size_t>(a.dominant)].Label(), "+z up");
  // Each position's gravity direction is the simulated "up" within 1 deg: the accelerometer
  // offsets (0.05..0.09 m/s^2 at 25 degC, 0.1 m/s^2 across gravity: 0.6 deg) tilt it a little.
  const double s45 = std::sqrt(0.5);
  const Vector3 expected[9] = {{0, 0, 1},  {1, 0, 0}, {-1, 0, 0},    {0, 1, 0}, {0, -1, 0},
                               {0, 0, -1}, {0, 0, 1}, {0, s45, s45}, {0, 0, 1}};
  for (std::size_t i = 0; i < a.positions.size(); ++i) {
    const Position& q = a.positions[i];
    EXPECT_EQ(q.id, static_cast<int>(i));
    EXPECT_LT(AngleDeg(q.gravity_direction, expected[i]), 1.0) << i;
    EXPECT_NEAR(q.accel_norm_m_s2, kStandardGravity, 0.2) << i;
    // White noise per axis: the description's 5e-3 / 5e-3 / 6e-3 m/s^2 within 15 % (a few hundred
    // first differences per dwell: the MAD estimate's sd ~ 1.2 / sqrt(600) = 5 %).
    EXPECT_NEAR(q.accel_noise[0], 5e-3, 0.15 * 5e-3) << i;
    EXPECT_NEAR(q.accel_noise[2], 6e-3, 0.15 * 6e-3) << i;
    EXPECT_NEAR(q.gyro_noise[0], 1e-3, 0.15 * 1e-3) << i;
    EXPECT_LE(q.begin_row, q.end_row);
    EXPECT_LE(q.rows, q.end_row - q.begin_row);
    if (i > 0) {
      EXPECT_GE(q.begin_row, a.positions[i - 1].end_row);
    }
  }
  // The dwells of the first soak are 10 min (600 rows) minus the blocks a turn touches.
  for (std::size_t i = 1; i <= 5; ++i) {
    EXPECT_GT(a.positions[i].rows, 560u) << i;
    EXPECT_LE(a.positions[i].rows, 600u) << i;
    // At the 25 degC soak (the sensor die sits 1.5 degC above: self-heating) and not moving.
    EXPECT_NEAR(a.positions[i].temp_mean_c, 26.5, 0.1) << i;
    EXPECT_NEAR(60.0 * a.positions[i].dtdt_c_per_s, 0.0, 0.01) << i;
  }
  // Angles between positions: each direction is tilted by up to 0.6 deg by the offsets, so a
  // difference of two is off by up to 1.2 deg.
  EXPECT_NEAR(a.positions[1].angle_from_previous_deg, 90.0, 1.5);
  EXPECT_NEAR(a.positions[2].angle_from_previous_deg, 180.0, 1.5);
  EXPECT_NEAR(a.positions[7].angle_from_previous_deg, 45.0, 1.5);
  EXPECT_TRUE(std::isnan(a.positions[0].angle_from_previous_deg));
  // The z-up dwells share one orientation.
  EXPECT_EQ(a.positions[0].orientation, a.positions[6].orientation);
  EXPECT_EQ(a.positions[0].orientation, a.positions[8].orientation);
  EXPECT_NE(a.positions[0].orientation, a.positions[1].orientation);
  // The summary names the counts and the angles.
  const std::string s = a.Summary();
  EXPECT_NE(s.find("9 positions in 7 orientations"), std::string::npos) << s;
  EXPECT_NE(s.find("the gravity direction turns by 89."), std::string::npos) << s;
  // JSON.
  const nlohmann::json j = PositionsToJson(a, {});
  EXPECT_EQ(j["positions"].size(), 9u);
  EXPECT_EQ(j["orientations"].size(), 7u);
  EXPECT_TRUE(j["changes_orientation"].get<bool>());
  EXPECT_EQ(j["positions"][1]["rows"], a.positions[1].rows);
  EXPECT_EQ(j["positions"][1]["gravity_direction"].size(), 3u);
  EXPECT_EQ(j["orientations"][0]["label"], "+z up");
}

// z-up runs of the bundled sensor through the standard profile (-40..+85 degC: its accelerometer
// offsets drift by ~0.13 m/s^2, 0.7 deg of apparent tilt), over seeds and with spikes: one
// position, one orientation. Then with 5x the thermal drift of the offsets (3.6 deg): still one.
TEST(Positions, ZUpRunsHaveOnePositionWhateverTheNoiseAndDrift) {
  const Profile standard = LoadProfile(kSourceDir + "/data/profiles/standard.json");
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    const SimulationResult r = Sim(standard, seed);
    const PositionAnalysis a = FindPositions(r.log, {});
    EXPECT_EQ(a.positions.size(), 1u) << seed << ": " << a.Summary();
    EXPECT_EQ(a.orientations.size(), 1u) << seed;
    EXPECT_FALSE(a.ChangesOrientation());
    // Spikes (1e-4 .. 5e-5 per sample and channel) and nothing else make blocks non-static.
    EXPECT_LT(a.moving_rows, a.rows / 50) << seed;
    EXPECT_EQ(a.unsettled_rows, 0u) << seed;
  }
  SensorDescription drifty = LoadSensor(kSourceDir + "/data/sensors/consumer-mems.json");
  for (int c = 3; c < 5; ++c)
    for (double& k : drifty.channels[static_cast<std::size_t>(c)]->offset_coefficients) k *= 5.0;
  SimulationOptions o;
  o.seed = 9;
  const SimulationResult r = Simulate(standard, drifty, o);
  const PositionAnalysis a = FindPositions(r.log, {});
  EXPECT_EQ(a.positions.size(), 1u) << a.Summary();
  // ... and at 10 Hz (more rows per block, the same decisions).
  const PositionAnalysis fast = FindPositions(Sim(ProfileFrom(R"({"soak": 30},
      {"ramp": 60, "rate_c_per_min": 3}, {"soak": 20})"),
                                                  5, 10.0)
                                                  .log,
                                              {});
  EXPECT_EQ(fast.positions.size(), 1u) << fast.Summary();
}

// A hand turn that pauses half-way (10 s at 45 deg) leaves no position of its own: its rows are
// unsettled, the two dwells either side stay two positions.
TEST(Positions, PausesDuringATurnAreNotPositions) {
  const Profile p = ProfileFrom(R"({"soak": 10}, {"turn": {"rotation_deg": [45, 0, 0]},
    "turn_s": 10}, {"soak": 0.2}, {"turn": {"rotation_deg": [90, 0, 0]}, "turn_s": 10},
    {"soak": 10})");
  const PositionAnalysis a = FindPositions(Sim(p, 4).log, {});
  ASSERT_EQ(a.positions.size(), 2u) << a.Summary();
  EXPECT_NEAR(a.positions[1].angle_from_previous_deg, 90.0, 1.0);
  EXPECT_GT(a.unsettled_rows, 0u);
  EXPECT_LE(a.unsettled_rows, 12u);
  EXPECT_EQ(a.static_rows + a.unsettled_rows + a.moving_rows, a.rows);
}

TEST(Positions, LogsWithoutAnAccelerometerTriadAreNotJudged) {
  SimulationResult r = Sim(ProfileFrom(R"({"soak": 10})"), 1);
  r.log[Column::kAccelY].clear();
  const PositionAnalysis a = FindPositions(r.log, {});
  EXPECT_FALSE(a.has_accelerometer);
  EXPECT_TRUE(a.positions.empty());
  EXPECT_NE(a.note.find("no full accelerometer triad"), std::string::npos);
  EXPECT_EQ(a.Summary(), a.note);
  PositionOptions bad;
  bad.angle_threshold_deg = 0;
  EXPECT_THROW(FindPositions(r.log, bad), std::invalid_argument);
}

TEST(Positions, OrientationsOfSeveralLogsAreGroupedTogether) {
  const PositionAnalysis up = FindPositions(Sim(ProfileFrom(R"({"soak": 10})"), 1).log, {});
  const PositionAnalysis side = FindPositions(
      Sim(ProfileFrom(R"({"turn": {"up": [0, 1, 0]}, "turn_s": 10}, {"soak": 10})"), 2).log, {});
  const PositionAnalysis up2 = FindPositions(Sim(ProfileFrom(R"({"soak": 5})"), 3).log, {});
  const std::vector<Orientation> g = GroupOrientations({&up, &side, &up2}, 5.0);
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].Label(), "+z up");
  EXPECT_EQ(g[1].Label(), "+y up");
  ASSERT_EQ(g[0].positions.size(), 2u);
  EXPECT_EQ(g[0].positions[1].first, 2u);  // log index
  EXPECT_EQ(g[0].rows, up.static_rows + up2.static_rows);
}

}  // namespace
}  // namespace thermocal::chamber
