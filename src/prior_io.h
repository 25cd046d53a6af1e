#pragma once
/// \file prior_io.h
/// \brief prior.json: the population prior of a sensor type ("format": "thermocal.prior",
/// "version": 1; docs/prior.md), learned by `thermocal fleet` from the units' model.json files
/// and used by `thermocal fit --prior`.
///
/// \code
/// { "format": "thermocal.prior", "version": 1,
///   "provenance": { "tool_version", "command_line", "created_utc" },
///   "sensor_type": { "source_format", "gyro_devtype", "accel_devtype" },  // null = unknown
///   "range_c": [lo, hi], "basis": "chebyshev", "poly_order": 3, "dtdt_order": 0,
///   "units": [ { "name", "model", "sha256" } ],
///   "channels": { "gyro_x_rad_s": { "unit", "temperature_source", "names": [...],
///                 "mean": [...], "covariance": [[...]], "shrinkage", "units" } } }
/// \endcode
/// The sensor type is what the units' models say about the sensor: the channels, their units and
/// temperature sources, the log format and the device TYPE of the gyro and accelerometer device
/// ids (bits 16..23 of a PX4 / ArduPilot device id; the bus and address bits differ between
/// units of one type).

#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "model_io.h"
#include "thermal_models/population_prior.h"

namespace thermocal::cli {

inline constexpr std::string_view kPriorFormat = "thermocal.prior";
inline constexpr int kPriorVersion = 1;

/// What identifies the sensor type beyond the channels.
struct SensorType {
  std::string source_format;                       ///< "px4-ulog", "ardupilot-dataflash", "" (text)
  std::optional<int> gyro_devtype, accel_devtype;  ///< device id bits 16..23; nullopt unknown
  bool operator==(const SensorType&) const = default;
  std::string Describe() const;  ///< "text logs, gyro device type 0x2a, accel type unknown"
};
SensorType SensorTypeOf(const ModelFile& m);

struct PriorChannel {
  chamber::Column channel = chamber::Column::kGyroX;
  TemperatureSource temperature_source = TemperatureSource::kSensor;
  models::ChannelPrior prior;
};

struct PriorUnit {
  std::string name, model, sha256;  ///< unit name, its model.json path, SHA-256 of its bytes
};

struct PriorFile {
  std::string tool_version, command_line, created_utc;
  SensorType sensor_type;
  models::TemperatureScale range;
  int poly_order = 3, dtdt_order = 0;
  std::vector<PriorUnit> units;
  std::vector<PriorChannel> channels;  ///< canonical channel order
  /// Set by ReadPriorFile (not in the file): where it was read from and the SHA-256 of its bytes.
  std::string source_path, source_sha256;
  const PriorChannel* Find(chamber::Column c) const;  ///< nullptr when absent
};

/// One unit's model for `fleet`.
struct FleetUnit {
  std::string name, path, sha256;
  ModelFile model;
};

struct FleetOptions {
  int poly_order = 3;  ///< N of the common basis
  int dtdt_order = 0;  ///< J of the common basis, -1 = no dT/dt term
  bool IsValid(std::string* why) const;
};

/// Learns the prior (population_prior.h) from the units. Throws chamber::InputError naming the
/// unit's model file when the units are not one sensor type (channels, units, temperature
/// sources, lag sources, log format, device types: the reason names both units), when their
/// calibrated ranges do not overlap, and for fewer than models::kMinPriorUnits units;
/// models::FitError from LearnChannelPrior (a parameter without spread).
PriorFile LearnPrior(const std::vector<FleetUnit>& units, const FleetOptions& options);

nlohmann::json ToJson(const PriorFile& p);
/// Throws chamber::InputError (file:line:column and JSON pointer; a covariance that is not
/// symmetric positive definite).
PriorFile PriorFileFromJson(const chamber::JsonField& root);
void WritePriorFile(const std::string& path, const PriorFile& p);
PriorFile ReadPriorFile(const std::string& path, std::string* sha256 = nullptr);

/// For `fit --prior`: throws chamber::InputError naming `prior_path` unless every channel in
/// `channels` is in the prior with the temperature source `source`, and the logs' sensor type
/// `type` agrees with the prior's (fields unknown on either side are not compared).
void CheckPriorMatches(const PriorFile& prior, const std::string& prior_path,
                       const std::vector<chamber::Column>& channels, TemperatureSource source,
                       const SensorType& type);

}  // namespace thermocal::cli
