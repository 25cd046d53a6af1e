#pragma once
/// \file log.h
/// \brief The in-memory chamber log: canonical columns stored column-wise.
///
/// A chamber log is a time series recorded while an IMU sits still in a thermal chamber. Every
/// reader (canonical CSV, column-mapped layouts) produces a ChamberLog; every pipeline step
/// consumes one. Values are in SI/canonical units: seconds, degrees Celsius, rad/s, m/s^2.
///
/// Memory is proportional to the columns present: absent columns hold empty vectors.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace thermocal::chamber {

/// Canonical columns, in canonical file order.
enum class Column : int {
  kTime = 0,
  kChamberTemp,
  kCaseTemp,
  kSensorTemp,
  kGyroX,
  kGyroY,
  kGyroZ,
  kAccelX,
  kAccelY,
  kAccelZ,
};
inline constexpr int kNumColumns = 10;
inline constexpr int kNumSensorChannels = 6;  ///< gyro x,y,z then accel x,y,z

/// Canonical header name with unit suffix, e.g. "gyro_x_rad_s".
std::string_view ColumnName(Column c);
/// Inverse of ColumnName; std::nullopt for unknown names.
std::optional<Column> ColumnFromName(std::string_view name);
/// Unit string of a column ("s", "degC", "rad/s", "m/s^2").
std::string_view ColumnUnit(Column c);

inline constexpr bool IsTemperature(Column c) {
  return c == Column::kChamberTemp || c == Column::kCaseTemp || c == Column::kSensorTemp;
}
inline constexpr bool IsSensorChannel(Column c) {
  return static_cast<int>(c) >= static_cast<int>(Column::kGyroX);
}
inline constexpr bool IsGyro(Column c) {
  return c == Column::kGyroX || c == Column::kGyroY || c == Column::kGyroZ;
}
/// Sensor channel index 0..5 (gyro x,y,z, accel x,y,z) to Column.
inline constexpr Column SensorChannel(int i) {
  return static_cast<Column>(static_cast<int>(Column::kGyroX) + i);
}
inline constexpr std::array<Column, 3> kTemperatureColumns = {
    Column::kSensorTemp, Column::kCaseTemp, Column::kChamberTemp};

/// A gap in time larger than the reader's gap threshold. Never interpolated across.
struct TimeGap {
  double start_s = 0.0;  ///< time of the last sample before the gap
  double end_s = 0.0;    ///< time of the first sample after the gap
  std::size_t row = 0;   ///< index of the first row after the gap
  std::size_t line = 0;  ///< file line of that row (1-based)
};

/// A line that the reader skipped under an explicit skip policy.
struct SkippedLine {
  std::size_t line = 0;    ///< 1-based file line
  std::size_t column = 0;  ///< 1-based character column of the problem
  std::string reason;
};

/// What a flight-controller log reader (chamber/flight_log.h: PX4 ULog, ArduPilot DataFlash) did;
/// absent for text logs. Nothing is dropped without a count here.
struct FlightLogReport {
  std::string format;       ///< "px4-ulog" or "ardupilot-dataflash"
  int imu = 0;              ///< IMU instance read
  int accel_instance = -1;  ///< its accelerometer's instance (PX4 sensor_accel multi_id), -1 none
  std::uint32_t gyro_device_id = 0, accel_device_id = 0;  ///< 0 = unknown
  std::size_t imus_in_log = 0;
  std::size_t gyro_samples = 0, accel_samples = 0;  ///< raw samples of this IMU read
  /// Averaging window putting gyro and accel on one time base, s (0: they share their samples).
  double window_s = 0.0;
  std::size_t min_gyro_per_window = 0, max_gyro_per_window = 0;
  std::size_t min_accel_per_window = 0, max_accel_per_window = 0;
  std::size_t windows_dropped = 0;    ///< windows without a gyro, accel or temperature sample
  std::size_t samples_dropped = 0;    ///< raw samples in those windows or before the first window
  std::size_t nonfinite_samples = 0;  ///< samples with a NaN/Inf value, left out
  std::size_t out_of_order_samples = 0;  ///< samples not after the previous one, left out
  bool truncated = false;                ///< the file ends inside a message
  std::size_t truncated_at = 0;          ///< byte offset of that message
  std::size_t skipped_bytes = 0;         ///< damaged bytes skipped (DataFlash resync)
  std::size_t unknown_messages = 0;      ///< messages of unknown type, skipped by their size
};

/// Something the reader noticed that is not an error (an empty header field, a metadata line too
/// long to read); printed on stderr by every reading command and kept in the report.
struct ReadWarning {
  std::size_t line = 0;    ///< 1-based file line
  std::size_t column = 0;  ///< 1-based character column
  std::string message;
};

/// What happened while reading; carried into every output (provenance).
struct ReadReport {
  std::string path;                  ///< file as given by the user (made valid UTF-8: ValidUtf8)
  std::string sha256;                ///< hex SHA-256 of the file bytes ("" if not computed)
  std::size_t lines_total = 0;       ///< physical lines in the file
  std::size_t comment_lines = 0;     ///< '#' lines (including metadata)
  std::size_t rows_read = 0;         ///< data rows kept
  std::size_t lines_skipped = 0;     ///< data lines dropped under the skip policy
  std::vector<SkippedLine> skipped;  ///< the first few skipped lines (up to 100), for messages
  std::vector<std::string>
      unknown_columns;  ///< header names that are not canonical and were ignored (the first 100)
  std::size_t unknown_column_count = 0;   ///< all of them
  std::size_t empty_header_fields = 0;    ///< header fields without a name (each warned about)
  std::vector<ReadWarning> warnings;      ///< the first 100 warnings
  std::size_t warning_count = 0;          ///< all of them
  std::vector<TimeGap> gaps;              ///< gaps in time larger than the threshold
  double median_dt_s = 0.0;               ///< median sample period
  bool time_synthesised = false;          ///< time built from --rate-hz (no time column)
  std::size_t blank_lines = 0;            ///< empty lines (ignored)
  std::size_t leading_lines_dropped = 0;  ///< lines dropped by skip_lines (e.g. a banner)
  std::size_t data_lines = 0;             ///< rows_read + lines_skipped
  std::string delimiter;                  ///< delimiter used ("comma", ...; auto-detected or set)
  std::optional<FlightLogReport> flight_log;  ///< set by the ULog and DataFlash readers
  std::string
      encoding;  ///< how header and metadata were decoded: "utf-8", "latin-1", "windows-1252"
  std::size_t leap_seconds = 0;  ///< leap seconds (second 60) in a clock-time column
};

/// The chamber log, column-wise.
struct ChamberLog {
  std::array<std::vector<double>, kNumColumns> columns;  ///< empty vector = column absent
  std::map<std::string, std::string> metadata;           ///< from '# key: value' comment lines
  /// Line and column (1-based) of each metadata value read from a '# key: value' line, for
  /// messages about a bad value; keys set otherwise (a flight log's) have none.
  std::map<std::string, std::pair<std::size_t, std::size_t>> metadata_at;
  ReadReport report;

  bool Has(Column c) const { return !columns[static_cast<int>(c)].empty(); }
  const std::vector<double>& operator[](Column c) const { return columns[static_cast<int>(c)]; }
  std::vector<double>& operator[](Column c) { return columns[static_cast<int>(c)]; }
  std::size_t rows() const { return columns[static_cast<int>(Column::kTime)].size(); }
  const std::vector<double>& time() const { return (*this)[Column::kTime]; }

  /// The preferred temperature column: sensor, else case, else chamber. nullopt when none.
  std::optional<Column> DefaultTemperature() const {
    for (Column c : kTemperatureColumns)
      if (Has(c)) return c;
    return std::nullopt;
  }
};

}  // namespace thermocal::chamber
