// Explicit choices honoured, automatic orders decided by the statistics (issue 9, item 6), on a
// simulated thermal-vacuum gyro run with a 9.9 degC span: slow ramps (0.25..0.5 degC/min) between
// long soaks at 20 and 29.9 degC, a true offset with curvature (quadratic + cubic in T) and a
// dT/dt effect. The old rule (5 degC per polynomial order) held the automatic fit to a line and
// refused `--order 2` ("it needs at least 10.00 degC"); on the real log that left 1.27x the
// held-out residual of the best quadratic or cubic.
//
// Here: automatic selection must pick order >= 2 and beat the line on a held-out run (other seed,
// other ramp rates); `fit --order 2` must fit and warn (stderr and model.json) with the
// condition number, standard errors and the band at the range ends.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "compensate.h"
#include "fit_pipeline.h"
#include "model_io.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::Column;

constexpr double kSigma = 1e-3;  // gyro white noise per sample [rad/s] at 1 Hz

chamber::SensorDescription TvGyro() {
  chamber::SensorDescription s;
  s.name = "tv-gyro";
  s.thermal.case_tau_s = 300;  // in vacuum the unit follows the plate slowly
  s.thermal.die_tau_s = 30;
  s.sensor_thermometer.noise_c = 0.01;
  s.sensor_thermometer.quantisation_c = 1.0 / 256;
  s.case_thermometer.present = false;
  s.chamber_thermometer.present = false;
  chamber::ChannelSpec g;
  g.reference_c = 25;
  // Over the range (T - 25 in -5..+5): 1.5e-3 of quadratic and 0.75e-3 of cubic excursion; a
  // line leaves ~0.75e-3 RMS on top of the 1e-3 white noise: 1.25x the residual of the model,
  // as on the real log (1.27x).
  g.offset_coefficients = {1e-3, 2e-4, 6e-5, 6e-6};
  g.rate_coefficients = {0.02};
  g.noise_sigma = kSigma;
  s.channels[0] = g;
  return s;
}

chamber::Profile TvProfile(double rate1, double rate2) {
  chamber::Profile p;
  p.name = "tv";
  p.start_c = 20;
  double temp = 20;
  auto soak = [&](double min) {
    p.steps.push_back({chamber::ProfileStep::Kind::kSoak, 60 * min, temp, 0.0, {}});
  };
  auto ramp = [&](double to, double rate) {
    p.steps.push_back(
        {chamber::ProfileStep::Kind::kRamp, 60 * std::abs(to - temp) / rate, to, rate, {}});
    temp = to;
  };
  soak(60);
  ramp(29.9, rate1);
  soak(60);
  ramp(20, rate2);
  soak(60);
  ramp(29.9, rate2);
  soak(60);
  ramp(20, rate1);
  soak(60);
  return p;
}

chamber::SimulationResult SimulateTv(const chamber::Profile& p, std::uint64_t seed) {
  chamber::SimulationOptions o;
  o.rate_hz = 1.0;
  o.seed = seed;
  return chamber::Simulate(p, TvGyro(), o);
}

// `order` fixed (and then no RBF: the old rule's straight line), else automatic.
ModelFile Fit(const chamber::ChamberLog& log, std::optional<int> order) {
  FitPipelineOptions o;
  o.channels = {Column::kGyroX};
  o.fit.terms.poly_order = order;
  if (order) o.fit.terms.rbf_count = 0;
  o.auto_model_window = true;
  return FitLogs({&log}, o, "test").model;
}

double HeldOutRms(const ModelFile& m, const chamber::ChamberLog& log) {
  const CompensationResult c = Compensate(m, log);
  const std::vector<double>& r = c.corrected[Column::kGyroX];
  double ss = 0;
  for (double v : r) ss += v * v;
  return std::sqrt(ss / static_cast<double>(r.size()));
}

TEST(SmallSpan, AutomaticOrderFollowsTheStatisticsAndBeatsTheLine) {
  const auto a = SimulateTv(TvProfile(0.25, 0.5), 31);
  const auto b = SimulateTv(TvProfile(0.35, 0.3), 32);  // held out: other seed, other rates
  const ModelFile automatic = Fit(a.log, std::nullopt);
  const ModelFile line = Fit(a.log, 1);
  const ChannelModel& g = automatic.channels.at(0);
  const double span = g.model.scale().t_max_c - g.model.scale().t_min_c;
  ASSERT_LT(span, 10.0);  // below the old rule's 10 degC for order 2
  EXPECT_GE(g.model.terms().poly_order, 2) << g.model.terms().Label();
  EXPECT_TRUE(g.warnings.empty());
  EXPECT_EQ(g.trust, models::Trust::kGood);
  const double rms_auto = HeldOutRms(automatic, b.log);
  const double rms_line = HeldOutRms(line, b.log);
  ::testing::Test::RecordProperty("held_out_rms_auto", std::to_string(rms_auto));
  ::testing::Test::RecordProperty("held_out_rms_line", std::to_string(rms_line));
  // The model leaves the white noise (within 3 %: the held-out run has ~30000 samples, the
  // curve's own error is far below the noise); the line leaves its misfit on top (~1.25x here,
  // the 1.27x; the bound 1.15x leaves a margin far above the ratio's sampling error,
  // ~0.6 % for 30000 samples).
  EXPECT_LT(rms_auto, 1.03 * kSigma) << rms_auto;
  EXPECT_GT(rms_line, 1.15 * rms_auto) << rms_line << " vs " << rms_auto;
  // The steady-state curve follows the truth within its band (4 standard deviations).
  const chamber::SensorDescription sensor = TvGyro();
  const chamber::ChannelSpec& spec = *sensor.channels[0];
  for (double t = g.model.scale().t_min_c + 0.5; t <= g.model.scale().t_max_c - 0.5; t += 0.5)
    EXPECT_LT(std::abs(g.model.SteadyState(t) - spec.SteadyStateOffset(t)),
              4.0 * g.model.SteadyStateStdDev(t))
        << t;
}

TEST(SmallSpan, ExplicitOrderIsFittedAndWarns) {
  const auto a = SimulateTv(TvProfile(0.25, 0.5), 31);
  const fs::path dir =
      fs::temp_directory_path() / ("thermocal_small_span_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string log = (dir / "tv.csv").string(), model = (dir / "model.json").string();
  const std::string err = (dir / "err.txt").string(), out = (dir / "out.txt").string();
  chamber::WriteCanonicalCsvFile(log, a.log);
  const std::string cmd = std::string(THERMOCAL_BINARY) + " fit " + log + " --out " + model +
                          " --order 2 --channels gyro_x >" + out + " 2>" + err;
  const int rc = testing::ShellExitCode(cmd);
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  const std::string e = slurp(err), o = slurp(out);
  ASSERT_EQ(rc, 0) << e;
  EXPECT_NE(e.find("thermocal: warning: gyro_x_rad_s: the temperature span 9."), std::string::npos)
      << e;
  EXPECT_NE(e.find("is small for polynomial order 2"), std::string::npos) << e;
  EXPECT_NE(e.find("fitted as requested: condition number"), std::string::npos) << e;
  EXPECT_NE(e.find("standard errors a0 "), std::string::npos) << e;
  EXPECT_NE(e.find("steady-state 95 % band half-width"), std::string::npos) << e;
  EXPECT_NE(o.find("WARNING: the temperature span"), std::string::npos) << o;
  const ModelFile m = ReadModelFile(model);
  const ChannelModel& g = m.channels.at(0);
  EXPECT_EQ(g.model.terms().poly_order, 2);
  ASSERT_GE(g.warnings.size(), 2u);
  EXPECT_NE(g.warnings.back().find("condition number"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace thermocal::cli
