// thermocal export MODEL --format px4|ardupilot --out FILE [--instance N] [--device-id ID]
// [--gyro-device-id ID] [--accel-device-id ID] [--sensors gyro|accel...] [--warn-error V...]:
// the cubic temperature compensation of the flight stacks, for the sensor the model's logs name
// (model.json "sensor": instances and device ids; the options override them),
// (thermal_models/firmware_export.h) as a QGroundControl parameter file (PX4) or a .parm file
// (ArduPilot). Reports per channel the worst-case difference between what the firmware will
// subtract and the full steady-state model, and warns on stderr above the threshold. Exit 0 on
// success, 2 on bad input (no file written).
#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/log.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "chamber/reader.h"
#include "channel_select.h"
#include "commands.h"
#include "enum_option.h"
#include "firmware_params.h"
#include "lut_output.h"
#include "model_io.h"
#include "thermal_models/firmware_export.h"
#include "triad_export.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using chamber::InputError;

struct ExportArgs {
  std::string model, out;
  FirmwareFormat format = FirmwareFormat::kPx4;
  std::optional<int> instance;
  std::optional<std::int64_t> device_id, gyro_device_id, accel_device_id;
  std::vector<Sensor> sensors;
  std::vector<std::string> warn_error;
};

std::string Name(Column c) { return std::string(chamber::ColumnName(c)); }
std::string Unit(Column c) { return std::string(chamber::ColumnUnit(c)); }

std::int32_t DeviceId(const std::optional<std::int64_t>& specific,
                      const std::optional<std::int64_t>& common, const char* option) {
  const std::optional<std::int64_t> v = specific ? specific : common;
  if (!v) return 0;
  if (*v < std::numeric_limits<std::int32_t>::min() || *v > kMaxDeviceId)
    throw InputError(option, fmt::format("{} does not fit a 32-bit device id", *v));
  // PX4 stores the (unsigned) device id in an int32 parameter: keep the bit pattern.
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(*v));
}

// An instance number in the firmware's range; `what` says where it came from.
void CheckInstance(bool px4, int n, const std::string& file, const std::string& what) {
  if (px4 && (n < 0 || n >= models::kPx4MaxInstances))
    throw InputError(
        file, fmt::format("{} {}: PX4 instances are 0..{}", what, n, models::kPx4MaxInstances - 1));
  if (!px4 && (n < 1 || n > models::kArduPilotMaxInstances))
    throw InputError(file, fmt::format("{} {}: ArduPilot INS_TCALn instances are 1..{}", what, n,
                                       models::kArduPilotMaxInstances));
}

// The instances and device ids: the options, else what the model's logs said (model.json
// "sensor": PX4 n = the sensor's own instance, ArduPilot n = IMU + 1), else PX4 instance 0 /
// ArduPilot 1 and device id 0. `sources` gets a line for each value taken from the model.
FirmwareParamsOptions ExportOptions(const ExportArgs& args, const ModelFile& mf,
                                    std::vector<std::string>* sources) {
  const bool px4 = args.format == FirmwareFormat::kPx4;
  FirmwareParamsOptions po;
  po.format = args.format;
  const std::optional<SensorIdentity>& id = mf.sensor;
  if (args.instance) {
    po.instance = *args.instance;
  } else if (id && id->imu_instance) {
    po.instance = *id->imu_instance + (px4 ? 0 : 1);
    CheckInstance(px4, po.instance, args.model,
                  fmt::format("the log's IMU instance {} gives instance", *id->imu_instance));
    if (px4 && id->accel_instance && *id->accel_instance != *id->imu_instance) {
      po.accel_instance = *id->accel_instance;
      CheckInstance(px4, *po.accel_instance, args.model, "the log's accelerometer instance");
    }
    sources->push_back(fmt::format(
        "instance {} from the model's log ({} IMU {}{})", po.instance,
        id->source_format.empty() ? "text log" : id->source_format, *id->imu_instance,
        po.accel_instance ? fmt::format(", accelerometer instance {}", *po.accel_instance) : ""));
  } else {
    po.instance = px4 ? 0 : 1;
  }
  if (!px4) return po;
  po.gyro_device_id = DeviceId(args.gyro_device_id, args.device_id, "--gyro-device-id");
  po.accel_device_id = DeviceId(args.accel_device_id, args.device_id, "--accel-device-id");
  auto from_model = [&](std::int32_t* out, const std::optional<std::uint32_t>& v,
                        const char* name) {
    if (*out != 0 || !v) return;
    *out = static_cast<std::int32_t>(*v);  // the bit pattern, as PX4 stores it
    sources->push_back(fmt::format("{} device id {} (0x{:x}) from the model's log", name, *v, *v));
  };
  if (id) {
    if (!args.gyro_device_id && !args.device_id)
      from_model(&po.gyro_device_id, id->gyro_device_id, "gyro");
    if (!args.accel_device_id && !args.device_id)
      from_model(&po.accel_device_id, id->accel_device_id, "accelerometer");
  }
  return po;
}

int RunExport(const ExportArgs& args, const GlobalOptions& global) {
  chamber::RefuseOutputsOverInputs({{"model", args.model}}, {{"--out", args.out}});
  FILE* summary = chamber::IsStandardOutput(args.out) ? stderr : stdout;  // the file on stdout
  const bool px4 = args.format == FirmwareFormat::kPx4;
  if (args.instance) CheckInstance(px4, *args.instance, "--instance", "--instance");
  if (!px4 && (args.device_id || args.gyro_device_id || args.accel_device_id))
    throw InputError("--device-id", "applies to --format px4 only");
  (void)DeviceId(args.gyro_device_id, args.device_id, "--gyro-device-id");
  (void)DeviceId(args.accel_device_id, args.device_id, "--accel-device-id");

  std::string sha;
  const ModelFile read_model = ReadModelFile(args.model, &sha);
  const ModelFile mf = WithTriadOffsets(read_model);  // the triad's b(T) as the accel offsets
  std::vector<std::string> sources;
  const FirmwareParamsOptions po = ExportOptions(args, mf, &sources);
  if (mf.sensor)
    if (const std::string w = DoubleCompensationWarning(*mf.sensor, "the model's log"); !w.empty())
      fmt::print(stderr, "thermocal: warning: {}\n", w);
  const std::vector<FirmwareSensor> sensors = SelectFirmwareSensors(mf, args.sensors, args.model);
  std::vector<Column> exported;
  for (const FirmwareSensor& g : sensors)
    exported.insert(exported.end(), g.columns.begin(), g.columns.end());
  const std::vector<PerChannelValue> warn =
      ParsePerChannelValues(args.warn_error, exported, "--warn-error", PerChannelValue{0.01, true});
  FirmwareParams params;
  try {
    params = MakeFirmwareParams(sensors, po);
    const bool accel = std::any_of(sensors.begin(), sensors.end(), [](const FirmwareSensor& g) {
      return g.sensor == Sensor::kAccel;
    });
    if (read_model.accel_triad && accel) AddTriadScaleParams(*read_model.accel_triad, po, &params);
    const bool gyro = std::any_of(sensors.begin(), sensors.end(), [](const FirmwareSensor& g) {
      return g.sensor == Sensor::kGyro;
    });
    if (read_model.gyro_g && gyro) AddGyroGNotCarried(*read_model.gyro_g, &params);
  } catch (const models::FirmwareExportError& e) {
    throw InputError(args.model, e.what());
  }
  for (const std::string& w : params.warnings) fmt::print(stderr, "thermocal: warning: {}\n", w);
  if (read_model.gyro_scale)  // neither stack holds a gyro scale or misalignment against T
    fmt::print(stderr, "thermocal: warning: {}\n",
               GyroScaleNotCarriedWarning(*read_model.gyro_scale,
                                          px4 ? "PX4's parameters (TC_G* holds offsets only)"
                                              : "ArduPilot's parameters (INS_TCAL*_GYR_* holds "
                                                "offsets only)"));
  chamber::WriteOutputFile(args.out, FormatFirmwareParams(params, args.format, args.model, sha));

  fmt::print(summary, "{} -> {} ({}, instance {})\n", args.model, args.out, ToString(args.format),
             po.instance);
  for (const auto& n : sources) fmt::print(summary, "  {}\n", n);
  for (const auto& n : params.notes) fmt::print(summary, "  {}\n", n);
  for (std::size_t k = 0; k < params.errors.size(); ++k) {
    const FirmwareChannelError& r = params.errors[k];
    const double threshold = warn[k].Resolve(r.span);
    fmt::print(summary,
               "  {}: worst-case difference from the model {:.3g} {} (warning above {:.3g})\n",
               Name(r.column), r.error, Unit(r.column), threshold);
    if (r.error > threshold)
      fmt::print(
          stderr,
          "thermocal: warning: {}: the exported cubic differs from the model by up to {:.3g} "
          "{} (threshold {:.3g}; a cubic in temperature cannot follow this model)\n",
          Name(r.column), r.error, Unit(r.column), threshold);
  }
  for (const ChannelModel& c : mf.channels)
    if (c.structure_tau_s > 0)
      fmt::print(stderr,
                 "thermocal: warning: {}: the model has a structure lag of {:.1f} s; the exported "
                 "steady-state cubic leaves it (and the dT/dt term) uncorrected on ramps\n",
                 chamber::ColumnName(c.channel), c.structure_tau_s);
  (void)global;
  return kExitOk;
}

}  // namespace

void RegisterExport(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* sub = app.add_subcommand(
      "export", "Flight-stack thermal compensation parameters (PX4 or ArduPilot cubic)");
  sub->add_option("model", args->model, "model.json (thermocal.model)")->required();
  AddEnumOption(sub, "--format", &args->format, "Flight stack",
                EnumNames<FirmwareFormat>{FirmwareFormat::kPx4, FirmwareFormat::kArduPilot})
      ->required();
  sub->add_option("--out", args->out, "Output parameter file; - for standard output")->required();
  sub->add_option("--instance", args->instance,
                  "Sensor instance: PX4 TC_G<n>/TC_A<n> 0..3, ArduPilot INS_TCAL<n> 1..3 "
                  "(default: from the model's log, PX4 the sensor's instance, ArduPilot IMU + 1; "
                  "else 0 / 1)");
  sub->add_option("--device-id", args->device_id,
                  "PX4 device id of the gyro and accelerometer (default: from the model's log)");
  sub->add_option("--gyro-device-id", args->gyro_device_id,
                  "PX4 TC_G<n>_ID (overrides --device-id)");
  sub->add_option("--accel-device-id", args->accel_device_id,
                  "PX4 TC_A<n>_ID (overrides --device-id)");
  AddEnumOption(sub, "--sensors", &args->sensors,
                "Sensors to export (default: every sensor with all three axes)",
                EnumNames<Sensor>{Sensor::kGyro, Sensor::kAccel});
  sub->add_option("--warn-error", args->warn_error,
                  "Warn when the cubic differs from the model by more than V | V% (of the curve's "
                  "span) | gyro=V | accel=V | <channel>=V (default 1%)");
  table.emplace_back(sub, [args, &global] { return RunExport(*args, global); });
}

}  // namespace thermocal::cli
