#pragma once
/// \file flight_log.h
/// \brief Flight-controller logs (PX4 ULog, ArduPilot DataFlash) read as chamber logs, one IMU at
/// a time (docs/log-format.md, "Flight-controller logs").
///
/// Detection is by the magic bytes (ULog: "ULog" 01 12 35; DataFlash: A3 95 80), whatever the
/// file's extension; ReadLog (reader.h) dispatches here.
///
/// IMUs. PX4: IMU k is `sensor_gyro` instance k (multi_id), paired with the `sensor_accel`
/// instance of the same `device_id` (else of the same multi_id); accelerometer instances left
/// unpaired are IMUs of their own (no gyro), numbered after the gyros. ArduPilot: IMU k is the
/// `IMU` messages with I = k (older logs: IMU, IMU2, IMU3), device ids from INS_GYR[n]_ID /
/// INS_ACC[n]_ID when the log has them. Each IMU's temperature (sensor_gyro.temperature, else
/// sensor_accel's; IMU.T) is its sensor_temp_c.
///
/// Time base. Time is the sample time in seconds (PX4 timestamp_sample, else timestamp; ArduPilot
/// TimeUS) as the log has it. ArduPilot's IMU messages hold gyro and accel together: one row each.
/// PX4's gyro and accel are separate topics, often at different rates: both are averaged into
/// common windows of w = the slower topic's median period, anchored so that the slower topic's
/// first sample sits in the middle of window 0 (shifted by a quarter of the faster period when
/// the rates differ, so that the faster samples, symmetric about the slower ones when the rates
/// are multiples, never sit on a boundary): row k is window [t0 + k w, t0 + (k+1) w) at its
/// centre, with the mean of the gyro samples, the mean of the accel samples and the mean of the
/// temperature samples in it. Averaging n samples of white noise divides its deviation by sqrt(n)
/// and passes the thermal offsets (which change over minutes) unchanged; nothing is interpolated.
/// Windows that lack a gyro, an accel or a finite temperature sample are dropped and counted
/// (FlightLogReport), as are non-finite and out-of-order samples.
///
/// Metadata kept for the exports: source_format, imu_instance, gyro_device_id,
/// accel_device_id, imus_in_log, and every parameter of the log as `param.NAME` (ULog 'P' at the
/// start of the log, DataFlash PARM, first value); a parameter changed while logging (ULog 'P'
/// in the data section, a later DataFlash PARM of the same name) also as `param_change.NAME` =
/// "VALUE at t = T s; ..." (its first five changes, then "and more"), so that `check` shows it
/// and the double-compensation warning (src/sensor_identity.h) sees compensation switched on
/// mid-log.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "chamber/log.h"

namespace thermocal::chamber {

struct ReadOptions;

enum class FlightLogFormat { kULog, kDataFlash };
/// "px4-ulog", "ardupilot-dataflash".
std::string_view ToString(FlightLogFormat f);
/// The format of a file starting with `first_bytes`; nullopt for anything else.
std::optional<FlightLogFormat> DetectFlightLog(std::string_view first_bytes);
/// The same from the file's first bytes (nullopt when it cannot be read or is not a regular file).
std::optional<FlightLogFormat> DetectFlightLogFile(const std::string& path);

/// Which IMU of a flight-controller log to read (--imu K, --device-id ID).
struct FlightLogSelection {
  std::optional<int> imu;
  std::optional<std::uint32_t> device_id;  ///< the gyro's or the accel's
  bool IsSet() const { return imu || device_id; }
};

/// One IMU of a flight-controller log.
struct ImuInfo {
  int instance = 0;
  /// The accelerometer's own instance: PX4's sensor_accel multi_id (which may differ from the
  /// gyro's), ArduPilot's I; -1 without an accelerometer.
  int accel_instance = -1;
  std::uint32_t gyro_device_id = 0, accel_device_id = 0;  ///< 0 = unknown
  std::size_t gyro_samples = 0, accel_samples = 0;
  /// "imu 0 (gyro device_id 2424842 = 0x25000a, 6 samples; accel ...)".
  std::string Describe() const;
};

/// The IMUs of a flight-controller log. InputError for a corrupt file.
std::vector<ImuInfo> ListImus(const std::string& path);

/// Reads the IMU that `options.flight_log` selects. Without a selection the log must hold exactly
/// one IMU; otherwise InputError lists them and says how to pick one.
ChamberLog ReadFlightLog(const std::string& path, const ReadOptions& options);

/// Reads every IMU (a selection in `options` is ignored), in instance order.
std::vector<ChamberLog> ReadEveryImu(const std::string& path, const ReadOptions& options);

/// One line for BriefReport: "px4-ulog imu 0 (device_id ...): gyro N, accel M samples averaged
/// into W s windows, D windows dropped, cut at offset X".
std::string BriefFlightLogReport(const FlightLogReport& r);
/// Every field of `r`, for the provenance block ("flight_log" in ToJson(ReadReport)).
nlohmann::json ToJson(const FlightLogReport& r);

}  // namespace thermocal::chamber
