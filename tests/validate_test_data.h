#pragma once
// Test data for `thermocal validate` (tests/validate_cli_test.cc, tests/validate_allan_test.cc,
// tests/report_render_test.cc), and ValidateSuite, the suite fixture of the two CLI tests:
// simulated chamber runs (chamber/simulator.h, written with chamber/writer.h) and the simulator's
// truth written as model.json in code (WriteModelFile). The truth per channel is the offset
// c0 + c1 (T - 25) + c2 (T - 25)^2 plus a constant dT/dt coefficient d, which the Chebyshev model
// on [-15, 65] degC (x = (T - 25) / 40, h = 40) holds exactly: a0 = c0 + c2 h^2 / 2, a1 = c1 h,
// a2 = c2 h^2 / 2, d0 = d. Run k has the turn-on offset k * 1e-3.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <Eigen/Core>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "cli_test_util.h"
#include "model_io.h"

namespace thermocal {

namespace fs = std::filesystem;

inline constexpr double kD = 0.03;           // [U per degC/s]
inline constexpr double kRate = 1.0 / 60.0;  // 1 degC/min in degC/s
inline constexpr double kC0 = 0.01, kC1 = 2e-4, kC2 = -3e-6;
inline constexpr double kHalfSpan = 40.0, kMid = 25.0;

using testing::Slurp;

inline std::size_t Count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t pos = s.find(what); pos != std::string::npos; pos = s.find(what, pos + 1)) ++n;
  return n;
}

inline chamber::SensorDescription Sensor(double turn_on) {
  chamber::SensorDescription s;
  s.name = "validate-cli";
  s.thermal.chamber_air_tau_s = 600.0;  // rounded corners: the smoothed dT/dt follows them
  s.sensor_thermometer.noise_c = 0.005;
  s.case_thermometer.present = false;
  s.chamber_thermometer.present = false;
  for (int ch : {0, 5}) {  // gyro_x, accel_z
    chamber::ChannelSpec c;
    c.reference_c = kMid;
    c.offset_coefficients = {kC0 + (ch == 5 ? 9.80665 : 0.0), kC1, kC2};
    c.rate_coefficients = {kD};
    c.noise_sigma = 2e-4;
    c.turn_on_offset = turn_on;
    s.channels[ch] = c;
  }
  return s;
}

inline cli::ModelFile TrueModel() {
  cli::ModelFile m;
  m.provenance.tool_version = "test";
  m.provenance.command_line = "validate_cli_test";
  m.provenance.created_utc = "2026-01-01T00:00:00Z";
  m.derivative_window_s = 300.0;
  m.derivative_poly_order = 1;
  for (chamber::Column col : {chamber::Column::kGyroX, chamber::Column::kAccelZ}) {
    models::OffsetTerms terms;
    terms.poly_order = 2;
    terms.dtdt_order = 0;
    models::TemperatureScale scale{kMid - kHalfSpan, kMid + kHalfSpan};
    models::OffsetModel model(terms, scale, 0.0);
    std::vector<double> p(terms.num_parameters(), 0.0);
    const auto& L = model.layout();
    const double c0 = kC0 + (col == chamber::Column::kAccelZ ? 9.80665 : 0.0);
    p[L.Poly(0)] = c0 + kC2 * kHalfSpan * kHalfSpan / 2.0;
    p[L.Poly(1)] = kC1 * kHalfSpan;
    p[L.Poly(2)] = kC2 * kHalfSpan * kHalfSpan / 2.0;
    p[L.Dtdt(0)] = kD;
    model.set_parameters(p);
    model.set_covariance(Eigen::MatrixXd::Identity(terms.num_parameters(), terms.num_parameters()) *
                         1e-12);
    cli::ChannelModel cm;
    cm.channel = col;
    cm.temperature_source = cli::TemperatureSource::kSensor;
    cm.model = model;
    cm.reference_temp_c = kMid;
    m.channels.push_back(cm);
  }
  return m;
}

/// Writes dir/run0.csv .. run<n-1>.csv (1 Hz, -15..65 degC at 1 degC/min) and dir/model.json.
inline void WriteValidateTestData(const std::filesystem::path& dir, int runs) {
  const chamber::Profile profile = chamber::ParseProfile(
      R"({"format": "thermocal.profile", "version": 1, "name": "cli", "start_c": 25.0,
          "steps": [{"soak": 30}, {"ramp": 65, "rate_c_per_min": 1.0}, {"soak": 30},
                    {"ramp": -15, "rate_c_per_min": 1.0}, {"soak": 30},
                    {"ramp": 25, "rate_c_per_min": 1.0}, {"soak": 20}]})",
      "cli-profile");
  for (int k = 0; k < runs; ++k) {
    chamber::SimulationOptions o;
    o.rate_hz = 1.0;
    o.seed = 40 + k;
    const auto sim = chamber::Simulate(profile, Sensor(k * 1e-3), o);
    chamber::WriteCanonicalCsvFile((dir / ("run" + std::to_string(k) + ".csv")).string(), sim.log);
  }
  cli::WriteModelFile((dir / "model.json").string(), TrueModel());
}

/// The suite fixture of the validate CLI tests: one directory for the whole suite (removed after
/// it) holding WriteValidateTestData's `Runs` runs and model.json, P(name) for a path in it, and
/// RunValidate.
template <int Runs>
class ValidateSuite : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("thermocal-validate-" + std::to_string(Runs) +
                                                     "-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    WriteValidateTestData(*dir_, Runs);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  static fs::path P(const std::string& name) { return *dir_ / name; }

  /// Runs `thermocal -q validate <args>`; returns the exit code; stdout and stderr in `out`.
  static int RunValidate(const std::string& args, std::string* out = nullptr) {
    const fs::path log = *dir_ / "cmd.out";
    const std::string cmd =
        std::string(THERMOCAL_BINARY) + " -q validate " + args + " > " + log.string() + " 2>&1";
    const int code = testing::ShellExitCode(cmd);
    if (out) *out = Slurp(log);
    return code;
  }

  inline static fs::path* dir_ = nullptr;
};

}  // namespace thermocal
