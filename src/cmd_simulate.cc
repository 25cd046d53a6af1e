// thermocal simulate --profile P --sensor S --rate-hz R --seed N --out log.csv [--truth
// truth.json]: simulate a chamber run of a described sensor through a chamber profile
// (chamber/simulator.h) and write the canonical log and the truth JSON (docs/simulator.md).
// With --fleet N [--defects K], N units drawn from the sensor type's population
// (chamber/fleet_simulator.h) into the directory --out: each unit's log and truth, and a
// manifest.csv for `thermocal batch`.
#include <fmt/core.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "chamber/fleet_simulator.h"
#include "chamber/flight_log_writer.h"
#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "commands.h"
#include "progress.h"
#include "thermal_models/parallel.h"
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
  std::optional<std::size_t> fleet;        // --fleet N: N units into the directory --out
  std::size_t defects = 0;                 // --defects K (with --fleet)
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

// The log in the requested format into `file` (not committed).
void WriteLog(chamber::OutputFile* file, const chamber::ChamberLog& log, const SimulateArgs& args,
              const chamber::FlightLogWriteOptions& flight_log) {
  if (args.format == "ulog")
    file->stream() << chamber::WriteULog(log, flight_log);
  else if (args.format == "dataflash")
    file->stream() << chamber::WriteDataFlash(log, flight_log);
  else
    chamber::WriteCanonicalCsv(file->stream(), log);
}

// fleet-truth.json's "fleet": the fleet's seed, size and spreads.
nlohmann::json FleetSummary(const chamber::FleetOptions& fo) {
  nlohmann::json j = chamber::FleetTruth(chamber::FleetUnit{}, fo);
  for (const char* k : {"unit", "index", "run_seed", "defect"}) j.erase(k);
  return j;
}

// One unit of the fleet: simulated, its log and truth written into --out (committed by `commit`).
void SimulateUnit(const chamber::FleetUnit& u, const chamber::FleetOptions& fo,
                  const chamber::Profile& profile, chamber::SimulationOptions o,
                  const SimulateArgs& args, const chamber::FlightLogWriteOptions& flight_log,
                  const std::string& ext, const std::function<void(chamber::OutputFile*)>& commit) {
  o.seed = u.seed;
  chamber::SimulationResult sim = chamber::Simulate(profile, u.sensor, o);
  sim.log.metadata["generator"] = "thermocal " THERMOCAL_VERSION " simulate --fleet";
  sim.log.metadata["unit_id"] = u.name;
  sim.truth["thermocal_version"] = THERMOCAL_VERSION;
  sim.truth["log_file"] = u.name + ext;
  sim.truth["fleet"] = chamber::FleetTruth(u, fo);
  chamber::OutputFile log(args.out + "/" + u.name + ext);
  WriteLog(&log, sim.log, args, flight_log);
  chamber::OutputFile truth(args.out + "/" + u.name + ".truth.json");
  truth.stream() << chamber::DumpJson(sim.truth, 2) << '\n';
  commit(&log);
  commit(&truth);
}

// --fleet N: every unit's log and truth, then DIR/manifest.csv and DIR/fleet-truth.json. Units are
// simulated in parallel; an error removes every file this run wrote (the directory's other files
// stay).
int RunFleet(const SimulateArgs& args, const GlobalOptions& global) {
  namespace fs = std::filesystem;
  if (!args.truth.empty())
    throw std::invalid_argument("--truth: with --fleet each unit's truth goes into --out");
  const Progress progress(global);
  const chamber::FlightLogWriteOptions flight_log = FlightLogOptions(args);
  const chamber::Profile profile = chamber::LoadProfile(args.profile);
  const chamber::SensorDescription sensor = chamber::LoadSensor(args.sensor);
  chamber::FleetOptions fo;
  fo.units = *args.fleet;
  fo.defects = args.defects;
  fo.seed = args.seed;
  chamber::SimulationOptions options;
  options.rate_hz = args.rate_hz;
  options.chain.rel_tol = args.rel_tol;
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("simulate: " + why);
  const std::vector<chamber::FleetUnit> fleet = chamber::DrawFleet(sensor, profile, fo);
  const std::string ext = args.format == "ulog"        ? ".ulg"
                          : args.format == "dataflash" ? ".bin"
                                                       : ".csv";
  std::error_code ec;
  fs::create_directories(args.out, ec);
  if (ec || !fs::is_directory(args.out))
    throw chamber::InputError(args.out, "cannot create the output directory" +
                                            (ec ? ": " + ec.message() : std::string()));
  progress.Step(
      "simulating {} units of '{}' ({} with a defect) through profile '{}' ({:.1f} h) at {} Hz "
      "into {}",
      fo.units, sensor.name, fo.defects, profile.name, profile.duration_s() / 3600.0, args.rate_hz,
      args.out);
  std::vector<std::string> written;
  std::mutex mu;
  auto commit = [&](chamber::OutputFile* f) {
    f->Commit();
    const std::lock_guard<std::mutex> g(mu);
    written.push_back(f->path());
  };
  nlohmann::json units = nlohmann::json::array();
  std::string manifest = "unit,log\n";
  try {
    models::ParallelFor(fleet.size(), 0, [&](std::size_t i) {
      SimulateUnit(fleet[i], fo, profile, options, args, flight_log, ext, commit);
    });
    for (const chamber::FleetUnit& u : fleet) {
      manifest += u.name + "," + u.name + ext + "\n";
      units.push_back({{"unit", u.name},
                       {"log", u.name + ext},
                       {"truth", u.name + ".truth.json"},
                       {"defect", u.defect_json}});
    }
    const nlohmann::json summary = {{"format", "thermocal.fleet-truth"},
                                    {"version", 1},
                                    {"thermocal_version", THERMOCAL_VERSION},
                                    {"sensor", sensor.name},
                                    {"sensor_file", args.sensor},
                                    {"profile", profile.name},
                                    {"profile_file", args.profile},
                                    {"rate_hz", args.rate_hz},
                                    {"fleet", FleetSummary(fo)},
                                    {"units", units}};
    chamber::OutputFile truth(args.out + "/fleet-truth.json");
    truth.stream() << chamber::DumpJson(summary, 2) << '\n';
    chamber::OutputFile m(args.out + "/manifest.csv");
    m.stream() << manifest;
    commit(&truth);
    commit(&m);
  } catch (...) {
    for (const std::string& f : written) fs::remove(f, ec);
    throw;
  }
  progress.Step("wrote {} units' logs and truths, {}/manifest.csv and {}/fleet-truth.json",
                fleet.size(), args.out, args.out);
  return kExitOk;
}

int RunSimulate(const SimulateArgs& args, const GlobalOptions& global) {
  if (args.fleet) return RunFleet(args, global);
  if (args.defects > 0) throw std::invalid_argument("--defects needs --fleet");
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
  WriteLog(&log_file, sim.log, args, flight_log);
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
  sub->add_option("--out", args->out,
                  "Output log (canonical CSV); - for standard output. With --fleet: the output "
                  "directory")
      ->required();
  sub->add_option("--fleet", args->fleet,
                  "N units of the sensor type (the description as the population's mean, "
                  "unit-to-unit spread per coefficient; docs/simulator.md): DIR/<unit>.csv, "
                  "DIR/<unit>.truth.json, DIR/manifest.csv for batch, DIR/fleet-truth.json; "
                  "--seed is the fleet's seed")
      ->check(CLI::Range(1, 10000));
  sub->add_option(
         "--defects", args->defects,
         "With --fleet: K units with a planted defect (in turn a bump, a 5x dT/dt term, an "
         "offset step), named in their truth and fleet-truth.json")
      ->check(CLI::Range(0, 10000));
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
