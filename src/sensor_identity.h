#pragma once
/// \file sensor_identity.h
/// \brief Which sensor a model belongs to, as the logs say it (model.json "sensor"), so that
/// `export` can write the parameters the firmware matches against, and the warning for data
/// recorded with the firmware's own thermal compensation switched on.
///
/// Taken from the log's metadata (chamber/log.h): the flight-controller readers set
/// `source_format`, `imu_instance`, `accel_instance`, `gyro_device_id`, `accel_device_id` and
/// every parameter as `param.NAME` (chamber/flight_log.h); a CSV log may carry the same keys as
/// `# key: value` metadata lines. The logs of one fit must agree on them.
///
/// The firmware's parameters (docs/exports.md):
/// - PX4 matches TC_G<n>_ID / TC_A<n>_ID against each sensor's device id; PX4's own script
///   (process_sensor_caldata.py) takes n from the sensor's uORB instance, so do we: n = the
///   sensor_gyro instance for TC_G, the sensor_accel instance for TC_A.
/// - ArduPilot's INS_TCAL<n> is IMU n (1-based): n = imu_instance + 1.
///
/// Compensation already on while the log was recorded: PX4 TC_G_ENABLE / TC_A_ENABLE = 1,
/// ArduPilot INS_TCAL<n>_ENABLE = 1 for the IMU read (2 is ArduPilot's "learn" mode, which does
/// not compensate), at the start of the log or switched on while logging (the readers'
/// `param_change.NAME`). The data are then compensated already, and offsets fitted to them would be
/// applied on top of the firmware's: the classic double compensation.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/json_fields.h"
#include "chamber/log.h"

namespace thermocal::cli {

struct SensorIdentity {
  std::string source_format;           ///< "px4-ulog", "ardupilot-dataflash", "" (text log)
  std::optional<int> imu_instance;     ///< the gyro's instance (ULog multi_id, DataFlash I)
  std::optional<int> accel_instance;   ///< the accelerometer's (PX4: its own multi_id)
  std::optional<std::uint32_t> gyro_device_id, accel_device_id;
  /// Parameters that show the firmware's thermal compensation on while the log was recorded
  /// ("TC_G_ENABLE = 1"); empty when off or unknown.
  std::vector<std::string> compensation_on;

  /// Nothing known (no field set): model.json then has no "sensor".
  bool Empty() const;
};

/// What `log`'s metadata says. InputError (naming the log) for a malformed value, e.g. a device
/// id that is not an unsigned 32-bit integer.
SensorIdentity SensorIdentityFromLog(const chamber::ChamberLog& log);

/// The identity of several logs of one unit: they must agree on format, instances and device ids
/// (InputError naming the two logs that differ); compensation_on is the union.
SensorIdentity CombineIdentities(const std::vector<const chamber::ChamberLog*>& logs);

/// The warning for `id.compensation_on` ("" when empty).
std::string DoubleCompensationWarning(const SensorIdentity& id, const std::string& what);

nlohmann::json ToJson(const SensorIdentity& id);
SensorIdentity SensorIdentityFromJson(const chamber::JsonField& j);

}  // namespace thermocal::cli
