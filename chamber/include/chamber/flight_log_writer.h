#pragma once
/// \file flight_log_writer.h
/// \brief Writers of PX4 ULog and ArduPilot DataFlash logs from a chamber log (the simulator's
/// `--format ulog|dataflash`), so that simulate -> flight log -> fit can be checked against the
/// truth. Written from the published formats, as ulog.h and dataflash.h read them.
///
/// ULog: header, flag bits, formats of sensor_gyro and sensor_accel (PX4's fields: timestamp,
/// timestamp_sample, device_id, x, y, z, temperature, error_count, ..., trailing `_padding0`,
/// which the data messages leave out as PX4's logger does), infos (sys_name, ver_sw), parameters
/// (CAL_GYRO0_ID, CAL_ACC0_ID, TC_G_ENABLE = TC_A_ENABLE = 0 unless compensation_enabled), one
/// subscription each, a logged string, then the data in time order: a gyro sample at every row and
/// an accel sample at every `accel_every`-th row (gyro and accel at different rates, as on a flight
/// controller), a sync message every 1000 messages. Timestamps in µs (rounded), values as float.
/// DataFlash: FMT of FMT, PARM, UNIT, MULT, FMTU and IMU (TimeUS, I, GyrX..Z, AccX..Z, EG, EA, T,
/// GH, AH, GHz, AHz), the unit and multiplier definitions, PARM messages (INS_GYR_ID, INS_ACC_ID,
/// INS_TCAL<imu+1>_ENABLE = 0 unless compensation_enabled), then one IMU message (I = `imu`) per
/// row.
///
/// Several IMUs (the vector overloads): ULog sensor_gyro / sensor_accel instances k = `imu` of
/// each, CAL_GYRO<k>_ID / CAL_ACC<k>_ID; DataFlash IMU messages with I = `imu`, INS_GYR<n>_ID /
/// INS_ACC<n>_ID (n = imu + 1, "" for the first) and INS_TCAL<n>_ENABLE. Samples of all IMUs are
/// written in time order (ties: in the order given).
/// `compensation_switched_on_s`: the compensation parameters are written 0 at the start and set
/// to 1 before the first sample at or after that time (ULog 'P' in the data section, a DataFlash
/// PARM with that TimeUS), as when someone switches it on mid-run.
///
/// Each log needs time, sensor_temp_c and the six sensor channels; std::invalid_argument
/// otherwise, and for instances outside 0..255 or given twice.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "chamber/log.h"

namespace thermocal::chamber {

struct FlightLogWriteOptions {
  std::uint32_t gyro_device_id = 0x2F0022;   ///< written as device_id / INS_GYR_ID
  std::uint32_t accel_device_id = 0x2F0022;  ///< PX4 logs the same id for both of one chip
  int imu = 0;                               ///< ULog multi_id / DataFlash I
  int accel_every = 2;  ///< ULog: an accel sample every this many gyro samples (>= 1)
  /// The firmware's thermal compensation recorded as on (TC_G_ENABLE = TC_A_ENABLE = 1,
  /// INS_TCAL<imu+1>_ENABLE = 1): for the double-compensation warning's tests.
  bool compensation_enabled = false;
  /// Compensation switched on while logging, at this time of the log [s] (see above).
  std::optional<double> compensation_switched_on_s;
};

/// One IMU of a multi-IMU flight log.
struct FlightLogImu {
  const ChamberLog* log = nullptr;
  std::uint32_t gyro_device_id = 0x2F0022, accel_device_id = 0x2F0022;
  int imu = 0;  ///< ULog multi_id / DataFlash I
};

/// The bytes of a ULog file holding `log`.
std::string WriteULog(const ChamberLog& log, const FlightLogWriteOptions& options = {});
/// The bytes of a DataFlash log holding `log`.
std::string WriteDataFlash(const ChamberLog& log, const FlightLogWriteOptions& options = {});
/// Several IMUs in one file; `options`' device ids and imu are ignored (each FlightLogImu has its
/// own), the rest applies to all.
std::string WriteULog(const std::vector<FlightLogImu>& imus, const FlightLogWriteOptions& options);
std::string WriteDataFlash(const std::vector<FlightLogImu>& imus,
                           const FlightLogWriteOptions& options);

}  // namespace thermocal::chamber
