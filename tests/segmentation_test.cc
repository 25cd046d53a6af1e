// SegmentLog on synthetic chamber runs built here: a piecewise-linear chamber profile
// (soak -> heat -> soak -> cool -> soak -> heat -> soak, at 2, 1 and 0.5 degC/min), seen through a
// first-order thermal lag, with white noise, optionally quantised to 1 degC and with a time gap.
// Every segment must come back with the right kind, boundaries and rates within stated tolerances,
// all rows covered in order, and no segment across the gap.
#include "chamber/segmentation.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "thermal_models/hysteresis.h"

namespace thermocal::chamber {
namespace {

struct Knot {
  double t_s, temp_c;
};

struct RunSpec {
  std::vector<Knot> knots;  // chamber profile, piecewise linear
  double dt_s = 1.0;
  double tau_s = 0.0;                       // first-order lag of the thermometer behind the chamber
  double noise_c = 0.0;                     // white noise sigma
  double quantum_c = 0.0;                   // rounding step, 0 = none
  double gap_start_s = -1, gap_end_s = -1;  // rows in [start, end) removed and recorded as a gap
  double jitter_s = 0.0;  // sample times moved by up to +-jitter (irregular sampling)
  unsigned seed = 1;
};

double ChamberAt(const std::vector<Knot>& k, double t) {
  if (t <= k.front().t_s) return k.front().temp_c;
  for (std::size_t i = 1; i < k.size(); ++i)
    if (t <= k[i].t_s)
      return k[i - 1].temp_c +
             (k[i].temp_c - k[i - 1].temp_c) * (t - k[i - 1].t_s) / (k[i].t_s - k[i - 1].t_s);
  return k.back().temp_c;
}

// The canonical profile of these tests (times in s): 40 min soak at 25, +2 degC/min to 85,
// 30 min soak, -1 degC/min to -40, 40 min soak, +0.5 degC/min to 0, 30 min soak.
std::vector<Knot> StandardProfile() {
  std::vector<Knot> k = {{0, 25}};
  auto soak = [&](double min) { k.push_back({k.back().t_s + 60 * min, k.back().temp_c}); };
  auto ramp = [&](double to, double rate) {
    k.push_back({k.back().t_s + 60 * std::abs(to - k.back().temp_c) / rate, to});
  };
  soak(40);
  ramp(85, 2.0);
  soak(30);
  ramp(-40, 1.0);
  soak(40);
  ramp(0, 0.5);
  soak(30);
  return k;
}

// Builds the log: the lag is integrated exactly for an input linear between samples (knots fall
// on the 1 s sampling grid): x(t+dt) = u1 - s tau + (x0 - u0 + s tau) e^{-dt/tau}.
ChamberLog BuildRun(const RunSpec& spec) {
  ChamberLog log;
  log.report.path = "synthetic.csv";
  std::mt19937_64 rng(spec.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const double end = spec.knots.back().t_s;
  double x = spec.knots.front().temp_c, u_prev = x;
  const double decay = spec.tau_s > 0 ? std::exp(-spec.dt_s / spec.tau_s) : 0.0;
  bool in_gap = false;
  for (double t = 0; t <= end + 1e-9; t += spec.dt_s) {
    const double u = ChamberAt(spec.knots, t);
    if (t > 0) {
      const double s = (u - u_prev) / spec.dt_s;
      x = spec.tau_s > 0 ? u - s * spec.tau_s + (x - u_prev + s * spec.tau_s) * decay : u;
    }
    u_prev = u;
    const bool gap = t >= spec.gap_start_s && t < spec.gap_end_s;
    if (gap) {
      in_gap = true;
      continue;
    }
    double reading = x + spec.noise_c * noise(rng);
    if (spec.quantum_c > 0) reading = spec.quantum_c * std::round(reading / spec.quantum_c);
    if (in_gap) {
      in_gap = false;
      log.report.gaps.push_back({log.time().back(), t, log.rows(), log.rows() + 2});
    }
    const double jitter =
        spec.jitter_s * (2 * std::uniform_real_distribution<double>(0, 1)(rng) - 1);
    log[Column::kTime].push_back(t + jitter);
    log[Column::kSensorTemp].push_back(reading);
    log[Column::kGyroX].push_back(0.0);
  }
  log.report.rows_read = log.rows();
  return log;
}

struct Expected {
  models::Branch kind;
  double start_s, end_s;  // where the thermometer's temperature starts/stops changing
  double rate_c_per_min;  // 0 for soaks
};

// The expected segments of a lagged profile: a first-order lag delays a ramp by tau (its
// asymptote is the input shifted by tau), so the lagged temperature's broken-line corners sit at
// the chamber corners + tau.
std::vector<Expected> ExpectedSegments(const std::vector<Knot>& k, double tau_s) {
  std::vector<Expected> e;
  for (std::size_t i = 1; i < k.size(); ++i) {
    const double dT = k[i].temp_c - k[i - 1].temp_c, dt = k[i].t_s - k[i - 1].t_s;
    const models::Branch kind = dT > 0
                                    ? models::Branch::kHeating
                                    : (dT < 0 ? models::Branch::kCooling : models::Branch::kSoak);
    e.push_back({kind, k[i - 1].t_s + (i == 1 ? 0 : tau_s),
                 k[i].t_s + (i + 1 == k.size() ? 0 : tau_s), 60 * dT / dt});
  }
  return e;
}

// Structural invariants of any segmentation: full coverage in order, non-empty segments,
// consistent times, no segment across a gap.
void ExpectCoverage(const Segmentation& seg, const ChamberLog& log) {
  ASSERT_FALSE(seg.segments.empty());
  EXPECT_EQ(seg.segments.front().begin_row, 0u);
  EXPECT_EQ(seg.segments.back().end_row, log.rows());
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const Segment& s = seg.segments[i];
    EXPECT_LT(s.begin_row, s.end_row) << "segment " << i;
    if (i > 0) {
      EXPECT_EQ(seg.segments[i - 1].end_row, s.begin_row) << "segment " << i;
    }
    EXPECT_DOUBLE_EQ(s.start_s, log.time()[s.begin_row]);
    EXPECT_DOUBLE_EQ(s.end_s, log.time()[s.end_row - 1]);
    for (const TimeGap& g : log.report.gaps)
      EXPECT_FALSE(s.begin_row < g.row && g.row < s.end_row)
          << "segment " << i << " spans the gap at row " << g.row;
  }
}

// Tolerances for a run, from the three sources of boundary error:
//  - the knot is placed at a sample: dt;
//  - a lagged corner is rounded (an exponential of time constant tau): the broken line fitted
//    between the segment midpoints puts its knot before the asymptotes' corner, by 0.08, 0.23
//    and 0.34 tau (worst boundary, tau = 60, 180, 300 s) here; the bias grows as the fit region
//    (15-20 min either side: soaks of 30-40 min) shrinks relative to tau. Tolerance 0.5 tau;
//  - a 1 degC quantiser moves each corner by up to one step period q / r (the staircase's last
//    step can fall anywhere within it).
// White noise of 0.05 degC is negligible next to these: the knot's sd is about
// sigma / (|dr| sqrt(samples near the corner)) << 1 s.
struct Tolerance {
  double boundary_s;
  double rate_rel;  // relative error of the ramp's mean rate
};

void ExpectMatches(const Segmentation& seg, const std::vector<Expected>& want,
                   const RunSpec& spec) {
  ASSERT_EQ(seg.segments.size(), want.size());
  double worst_boundary = 0, worst_rate = 0;
  for (std::size_t i = 0; i < want.size(); ++i) {
    const Segment& s = seg.segments[i];
    const Expected& w = want[i];
    EXPECT_EQ(s.kind, w.kind) << "segment " << i;
    // step period of the quantiser on the ramps either side of this segment's start
    double step_period = 0;
    for (std::size_t j : {i, i > 0 ? i - 1 : i})
      if (spec.quantum_c > 0 && want[j].rate_c_per_min != 0)
        step_period = std::max(step_period, 60 * spec.quantum_c / std::abs(want[j].rate_c_per_min));
    const double tol = spec.dt_s + 0.5 * spec.tau_s + step_period;
    if (i > 0) {
      EXPECT_NEAR(s.start_s, w.start_s, tol) << "segment " << i << " start";
      worst_boundary = std::max(worst_boundary, std::abs(s.start_s - w.start_s));
    }
    if (w.kind != models::Branch::kSoak) {
      // The ramp's duration carries two boundary errors; its temperature change is the
      // plateau-to-plateau change (the broken line's value at the knots) to within a fraction of
      // a degree. Relative rate error <= 2 tol / duration + 1 degC / change.
      const double duration = w.end_s - w.start_s;
      const double change = std::abs(w.rate_c_per_min) * duration / 60;
      const double rel = 2 * tol / duration + (spec.quantum_c > 0 ? 1.0 : 0.2) / change;
      EXPECT_NEAR(s.mean_rate_c_per_min / w.rate_c_per_min, 1.0, rel) << "segment " << i;
      worst_rate = std::max(worst_rate, std::abs(s.mean_rate_c_per_min / w.rate_c_per_min - 1));
    } else {
      EXPECT_LT(std::abs(s.mean_rate_c_per_min), 0.1) << "segment " << i;
    }
  }
  testing::Test::RecordProperty("worst_boundary_error_s", std::to_string(worst_boundary));
  testing::Test::RecordProperty("worst_rate_error_rel", std::to_string(worst_rate));
}

TEST(SegmentLog, NoiseFreeSharpCornersAreExact) {
  RunSpec spec;
  spec.knots = StandardProfile();
  const ChamberLog log = BuildRun(spec);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  // No lag, no noise: the broken line fits the corners exactly; the knot is the corner sample.
  const std::vector<Expected> want = ExpectedSegments(spec.knots, 0);
  ASSERT_EQ(seg.segments.size(), want.size());
  for (std::size_t i = 1; i < want.size(); ++i)
    EXPECT_NEAR(seg.segments[i].start_s, want[i].start_s, spec.dt_s) << "segment " << i;
  ExpectMatches(seg, want, spec);
  EXPECT_NEAR(seg.temp_min_c, -40, 0.5);  // smoothed: corners rounded by < r w / 8 = 0.3 degC
  EXPECT_NEAR(seg.temp_max_c, 85, 0.7);
  // Heating covers 25..85 and -40..0, cooling -40..85 (plateau values from the knot fits).
  EXPECT_NEAR(seg.heating_coverage_c, 100, 0.1);
  EXPECT_NEAR(seg.cooling_coverage_c, 125, 0.1);
  EXPECT_EQ(seg.Count(models::Branch::kSoak), 4u);
  EXPECT_EQ(seg.Count(models::Branch::kHeating), 2u);
  EXPECT_EQ(seg.Count(models::Branch::kCooling), 1u);
}

TEST(SegmentLog, LaggedNoisyThermometer) {
  for (double tau : {60.0, 180.0, 300.0}) {
    SCOPED_TRACE(testing::Message() << "tau " << tau);
    RunSpec spec;
    spec.knots = StandardProfile();
    spec.tau_s = tau;
    spec.noise_c = 0.05;
    spec.seed = 11;
    const ChamberLog log = BuildRun(spec);
    const Segmentation seg = SegmentLog(log, SegmentationOptions{});
    ExpectCoverage(seg, log);
    ExpectMatches(seg, ExpectedSegments(spec.knots, tau), spec);
  }
}

TEST(SegmentLog, QuantisedLaggedThermometer) {
  RunSpec spec;
  spec.knots = StandardProfile();
  spec.tau_s = 120;
  spec.noise_c = 0.05;
  spec.quantum_c = 1.0;
  spec.seed = 12;
  const ChamberLog log = BuildRun(spec);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  ExpectMatches(seg, ExpectedSegments(spec.knots, spec.tau_s), spec);
}

TEST(SegmentLog, QuantisedWithoutNoise) {
  // Whole degrees with no dither: the soak plateaus are perfectly flat and the ramps pure
  // staircases (1 step per 30 s at 2 degC/min, per 120 s at 0.5 degC/min).
  RunSpec spec;
  spec.knots = StandardProfile();
  spec.tau_s = 120;
  spec.quantum_c = 1.0;
  const ChamberLog log = BuildRun(spec);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  ExpectMatches(seg, ExpectedSegments(spec.knots, spec.tau_s), spec);
}

TEST(SegmentLog, GapSplitsASegmentAndNoSegmentSpansIt) {
  // A 10 min gap in the middle of the -1 degC/min cooling ramp (chamber 5400..9900 s... the ramp
  // runs from 5400 s to 12900 s): the ramp comes back as two cooling segments, one either side.
  RunSpec spec;
  spec.knots = StandardProfile();
  spec.tau_s = 120;
  spec.noise_c = 0.05;
  spec.gap_start_s = 8000;
  spec.gap_end_s = 8600;
  const ChamberLog log = BuildRun(spec);
  ASSERT_EQ(log.report.gaps.size(), 1u);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  EXPECT_EQ(seg.gaps, 1u);
  std::vector<Expected> want = ExpectedSegments(spec.knots, spec.tau_s);
  // split the cooling ramp (index 3) at the gap
  Expected before = want[3], after = want[3];
  before.end_s = 7999;
  after.start_s = 8600;
  want[3] = before;
  want.insert(want.begin() + 4, after);
  ASSERT_EQ(seg.segments.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(seg.segments[i].kind, want[i].kind);
  EXPECT_EQ(seg.segments[4].begin_row, log.report.gaps[0].row);
  EXPECT_DOUBLE_EQ(seg.segments[3].end_s, 7999);
  EXPECT_DOUBLE_EQ(seg.segments[4].start_s, 8600);
  // The halves still have the ramp's rate (their ends are smoothed values, one-sided windows).
  EXPECT_NEAR(seg.segments[3].mean_rate_c_per_min, -1.0, 0.05);
  EXPECT_NEAR(seg.segments[4].mean_rate_c_per_min, -1.0, 0.05);
}

TEST(SegmentLog, StepProfileWithShortRampsAndIrregularSampling) {
  // A step-soak calibration: 5 degC steps at 1 degC/min (5 min ramps, as long as the derivative
  // window) with 20 min soaks, up and back down; timestamps jittered by up to +-0.4 s (the
  // thermometer value belongs to the nominal time, so the jitter acts as up to 0.4 s of timing
  // error per sample); lag 60 s, noise 0.05 degC. Tolerances as in ExpectMatches, with the
  // jitter added to the sample period. The broken line only sees 2.5 tau of each short ramp, so
  // its knots come earlier than with long ramps: 0.42 tau measured, within the 0.5 tau allowed.
  std::vector<Knot> k = {{0, 20}};
  auto soak = [&](double min) { k.push_back({k.back().t_s + 60 * min, k.back().temp_c}); };
  auto ramp = [&](double to) {
    k.push_back({k.back().t_s + 60 * std::abs(to - k.back().temp_c), to});
  };
  soak(20);
  for (double to : {25.0, 30.0, 35.0, 30.0, 25.0}) {
    ramp(to);
    soak(20);
  }
  RunSpec spec;
  spec.knots = k;
  spec.tau_s = 60;
  spec.noise_c = 0.05;
  spec.jitter_s = 0.4;
  spec.seed = 21;
  const ChamberLog log = BuildRun(spec);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  RunSpec tol = spec;
  tol.dt_s += spec.jitter_s;
  ExpectMatches(seg, ExpectedSegments(k, spec.tau_s), tol);
}

TEST(SegmentLog, DirectReversalWithoutSoakSplitsAtThePeak) {
  // Heat at 1 degC/min straight into cooling at 1 degC/min (a triangle): the boundary is the
  // peak, found by the broken line to within a sample (no lag).
  RunSpec spec;
  spec.knots = {
      {0, 20}, {1800, 20}, {1800 + 3600, 80}, {1800 + 7200, 20}, {1800 + 7200 + 1800, 20}};
  spec.noise_c = 0.02;
  const ChamberLog log = BuildRun(spec);
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ExpectCoverage(seg, log);
  ExpectMatches(seg, ExpectedSegments(spec.knots, 0), spec);
}

TEST(SegmentLog, SingleQuantisationStepInASoakIsNotARamp) {
  // A 1 degC step within a long soak (a whole-degree thermometer settling): the smoothed rate
  // peaks at 1.5 q / w = 0.3 degC/min above the threshold, but the change is below min_ramp_c.
  ChamberLog log;
  for (int i = 0; i < 7200; ++i) {
    log[Column::kTime].push_back(i);
    log[Column::kSensorTemp].push_back(i < 3000 ? 25.0 : 26.0);
  }
  const Segmentation seg = SegmentLog(log, SegmentationOptions{});
  ASSERT_EQ(seg.segments.size(), 1u);
  EXPECT_EQ(seg.segments[0].kind, models::Branch::kSoak);
  SegmentationOptions strict;
  strict.min_ramp_c = 0.5;  // now a 1 degC change is a ramp
  const Segmentation seg2 = SegmentLog(log, strict);
  EXPECT_EQ(seg2.Count(models::Branch::kHeating), 1u);
}

TEST(SegmentLog, ChoosesTheTemperatureColumn) {
  RunSpec spec;
  spec.knots = StandardProfile();
  ChamberLog log = BuildRun(spec);
  log[Column::kChamberTemp] = std::vector<double>(log.rows(), 25.0);  // a flat chamber column
  EXPECT_EQ(SegmentLog(log, {}).temperature, Column::kSensorTemp);
  SegmentationOptions o;
  o.temperature = Column::kChamberTemp;
  const Segmentation flat = SegmentLog(log, o);
  EXPECT_EQ(flat.temperature, Column::kChamberTemp);
  ASSERT_EQ(flat.segments.size(), 1u);
  EXPECT_EQ(flat.segments[0].kind, models::Branch::kSoak);
  o.temperature = Column::kCaseTemp;
  EXPECT_THROW(SegmentLog(log, o), InputError);
}

TEST(SegmentLog, RejectsBadInputAndOptions) {
  ChamberLog log;
  log[Column::kTime] = {0, 1, 2};
  log[Column::kGyroX] = {0, 0, 0};
  EXPECT_THROW(SegmentLog(log, {}), InputError);  // no temperature column
  log[Column::kSensorTemp] = {20, 20, 20};
  EXPECT_NO_THROW(SegmentLog(log, {}));
  ChamberLog one;
  one[Column::kTime] = {0};
  one[Column::kSensorTemp] = {20};
  EXPECT_THROW(SegmentLog(one, {}), InputError);
  SegmentationOptions o;
  std::string why;
  o.soak_rate_c_per_min = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("soak_rate_c_per_min"), std::string::npos);
  EXPECT_THROW(SegmentLog(log, o), std::invalid_argument);
  o = {};
  o.derivative_window_s = -1;
  EXPECT_FALSE(o.IsValid(&why));
  o = {};
  o.temperature = Column::kGyroX;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(models::BranchName(models::Branch::kCooling), "cooling");
  EXPECT_EQ(SegmentKindFromString("heating"), models::Branch::kHeating);
  EXPECT_FALSE(SegmentKindFromString("ramp").has_value());
}

TEST(SegmentLog, SimulatedBundledProfiles) {
  // The bundled profiles through the simulator (thermal chain chamber air -> case -> die of the
  // consumer MEMS description, CVODES): segmenting sensor_temp_c must recover every profile step.
  // A cascade of first-order lags delays a ramp by the sum of its time constants, so the expected
  // boundaries are the profile's corners + sum(tau) of the nodes up to the die; the tolerance
  // follows the single-lag case above (0.5 * sum(tau) for the broken line on a rounded corner)
  // plus a sample. The chamber thermometer (air node only) is checked the same way.
  const std::string root = THERMOCAL_SOURCE_DIR;
  const SensorDescription sensor = LoadSensor(root + "/data/sensors/consumer-mems.json");
  for (const char* name : {"standard", "mixed-rates"}) {
    SCOPED_TRACE(name);
    const Profile profile = LoadProfile(root + "/data/profiles/" + name + ".json");
    SimulationOptions so;
    so.rate_hz = 0.5;
    so.seed = 5;
    const SimulationResult sim = Simulate(profile, sensor, so);
    std::vector<double> kt, kc;
    profile.Knots(&kt, &kc);
    std::vector<Knot> knots;
    for (std::size_t i = 0; i < kt.size(); ++i) knots.push_back({kt[i], kc[i]});
    const ThermalSpec& th = sensor.thermal;
    const struct {
      Column column;
      double delay_s;
    } cases[] = {{Column::kSensorTemp, th.chamber_air_tau_s + th.case_tau_s + th.die_tau_s},
                 {Column::kChamberTemp, th.chamber_air_tau_s}};
    for (const auto& c : cases) {
      SCOPED_TRACE(ColumnName(c.column));
      SegmentationOptions o;
      o.temperature = c.column;
      const Segmentation seg = SegmentLog(sim.log, o);
      ExpectCoverage(seg, sim.log);
      const std::vector<Expected> want = ExpectedSegments(knots, c.delay_s);
      ASSERT_EQ(seg.segments.size(), want.size());
      const double tol = 2.0 / so.rate_hz + 0.5 * c.delay_s;
      for (std::size_t i = 0; i < want.size(); ++i) {
        EXPECT_EQ(seg.segments[i].kind, want[i].kind) << "segment " << i;
        if (i > 0) {
          EXPECT_NEAR(seg.segments[i].start_s, want[i].start_s, tol) << "segment " << i;
        }
        if (want[i].kind != models::Branch::kSoak) {
          const double duration = want[i].end_s - want[i].start_s;
          EXPECT_NEAR(seg.segments[i].mean_rate_c_per_min / want[i].rate_c_per_min, 1.0,
                      2 * tol / duration + 0.2 / (std::abs(want[i].rate_c_per_min) * duration / 60))
              << "segment " << i;
        }
      }
    }
  }
}

TEST(SegmentLog, JsonDocument) {
  RunSpec spec;
  spec.knots = StandardProfile();
  spec.tau_s = 60;
  spec.gap_start_s = 8000;
  spec.gap_end_s = 8600;
  const ChamberLog log = BuildRun(spec);
  const SegmentationOptions o;
  const Segmentation seg = SegmentLog(log, o);
  const nlohmann::json j = SegmentationToJson(seg, log, o);
  EXPECT_EQ(j.at("format"), "thermocal.segments");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("temperature"), "sensor_temp_c");
  ASSERT_EQ(j.at("segments").size(), seg.segments.size());
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const auto& js = j["segments"][i];
    EXPECT_EQ(js.at("kind"), models::BranchName(seg.segments[i].kind));
    EXPECT_EQ(js.at("begin_row").get<std::size_t>(), seg.segments[i].begin_row);
    EXPECT_EQ(js.at("samples").get<std::size_t>(), seg.segments[i].samples());
    EXPECT_DOUBLE_EQ(js.at("mean_rate_c_per_min").get<double>(),
                     seg.segments[i].mean_rate_c_per_min);
  }
  EXPECT_EQ(j["summary"].at("gaps"), 1);
  EXPECT_EQ(j["input"].at("gaps").size(), 1u);
  EXPECT_EQ(j["summary"].at("heating_ramps"), 2);
}

}  // namespace
}  // namespace thermocal::chamber
