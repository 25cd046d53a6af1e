// thermocal simulate --profile P --sensor S --rate-hz R --seed N --out log.csv [--truth
// truth.json]: simulate a chamber run of a described sensor through a chamber profile
// (chamber/simulator.h) and write the canonical log and the truth JSON (docs/simulator.md).
#include <fmt/core.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "chamber/flight_log_writer.h"
#include "chamber/json_fields.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "commands.h"
#include "progress.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

struct SimulateArgs {
  std::string profile, sensor, out, truth;
  std::string format = "csv";  // csv | ulog | dataflash
  double rate_hz = 1.0;
  std::uint64_t seed = 1;
  double rel_tol = 1e-8;
  std::optional<int> imu;                  // flight-log formats: the IMU instance
  std::optional<std::uint32_t> device_id;  // flight-log formats: gyro and accel device id
};

chamber::FlightLogWriteOptions FlightLogOptions(const SimulateArgs& args) {
  if (args.format == "csv" && (args.imu || args.device_id))
    throw std::invalid_argument(fmt::format("{} applies to --format ulog and dataflash only",
                                            args.imu ? "--imu" : "--device-id"));
  chamber::FlightLogWriteOptions w;
  if (args.imu) w.imu = *args.imu;
  if (args.device_id) w.gyro_device_id = w.accel_device_id = *args.device_id;
  return w;
}

int RunSimulate(const SimulateArgs& args, const GlobalOptions& global) {
  chamber::RefuseOutputsOverInputs({{"profile", args.profile}, {"sensor", args.sensor}},
                                   {{"--out", args.out}, {"--truth", args.truth}});
  const Progress progress(global);
  const chamber::FlightLogWriteOptions flight_log = FlightLogOptions(args);
  const chamber::Profile profile = chamber::LoadProfile(args.profile);
  const chamber::SensorDescription sensor = chamber::LoadSensor(args.sensor);
  chamber::SimulationOptions options;
  options.rate_hz = args.rate_hz;
  options.seed = args.seed;
  options.chain.rel_tol = args.rel_tol;
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("simulate: " + why);
  progress.Step("simulating '{}' through profile '{}' ({:.1f} h) at {} Hz, seed {}", sensor.name,
                profile.name, profile.duration_s() / 3600.0, args.rate_hz, args.seed);
  chamber::SimulationResult sim = chamber::Simulate(profile, sensor, options);
  sim.log.metadata["generator"] = "thermocal " THERMOCAL_VERSION " simulate";
  sim.truth["thermocal_version"] = THERMOCAL_VERSION;
  sim.truth["log_file"] = args.out;
  if (global.verbose) progress.Step("{}", sim.chain_summary.BriefReport());

  // Both files are prepared before either is committed, so an error leaves neither behind.
  chamber::OutputFile log_file(args.out);
  if (args.format == "ulog")
    log_file.stream() << chamber::WriteULog(sim.log, flight_log);
  else if (args.format == "dataflash")
    log_file.stream() << chamber::WriteDataFlash(sim.log, flight_log);
  else
    chamber::WriteCanonicalCsv(log_file.stream(), sim.log);
  std::unique_ptr<chamber::OutputFile> truth_file;
  if (!args.truth.empty()) {
    truth_file = std::make_unique<chamber::OutputFile>(args.truth);
    truth_file->stream() << chamber::DumpJson(sim.truth, 2) << '\n';
  }
  log_file.Commit();
  if (truth_file) truth_file->Commit();
  progress.Step("wrote {} rows to {} ({})", sim.log.rows(), args.out, args.format);
  if (truth_file) progress.Step("wrote the truth to {}", args.truth);
  return kExitOk;
}

}  // namespace

void RegisterSimulate(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand(
      "simulate",
      "Simulate a chamber run: a sensor description (thermocal.sensor JSON) through a chamber "
      "profile (thermocal.profile JSON) into a canonical log plus a truth JSON");
  sub->add_option("--profile", args->profile, "Chamber profile JSON (thermocal.profile)")
      ->required();
  sub->add_option("--sensor", args->sensor, "Sensor description JSON (thermocal.sensor)")
      ->required();
  sub->add_option("--rate-hz", args->rate_hz, "Output sample rate [Hz]")->capture_default_str();
  sub->add_option("--seed", args->seed, "Random seed (same seed, same log)")->capture_default_str();
  sub->add_option("--out", args->out, "Output log (canonical CSV); - for standard output")
      ->required();
  sub->add_option("--format", args->format,
                  "Log format: csv (canonical), ulog (PX4: sensor_gyro at every row, sensor_accel "
                  "at every 2nd) or dataflash (ArduPilot IMU messages); docs/log-format.md")
      ->capture_default_str()
      ->check(CLI::IsMember({"csv", "ulog", "dataflash"}));
  sub->add_option(
         "--imu", args->imu,
         "ulog/dataflash: the IMU instance written (ULog multi_id, DataFlash I; default 0)")
      ->check(CLI::Range(0, 255));
  sub->add_option("--device-id", args->device_id,
                  "ulog/dataflash: the gyro and accelerometer device id written (default 3080226 = "
                  "0x2f0022)");
  sub->add_option("--truth", args->truth,
                  "Output truth JSON (thermocal.truth); - for standard output");
  sub->add_option("--rel-tol", args->rel_tol, "CVODES relative tolerance of the thermal chain")
      ->capture_default_str();
  table.emplace_back(sub, [args, &global] { return RunSimulate(*args, global); });
}

}  // namespace thermocal::cli
