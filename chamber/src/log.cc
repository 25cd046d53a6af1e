#include "chamber/log.h"

namespace thermocal::chamber {
namespace {
constexpr std::array<std::string_view, kNumColumns> kNames = {
    "time_s",       "chamber_temp_c", "case_temp_c",  "sensor_temp_c", "gyro_x_rad_s",
    "gyro_y_rad_s", "gyro_z_rad_s",   "accel_x_m_s2", "accel_y_m_s2",  "accel_z_m_s2"};
constexpr std::array<std::string_view, kNumColumns> kUnits = {
    "s", "degC", "degC", "degC", "rad/s", "rad/s", "rad/s", "m/s^2", "m/s^2", "m/s^2"};
}  // namespace

std::string_view ColumnName(Column c) { return kNames[static_cast<int>(c)]; }
std::string_view ColumnUnit(Column c) { return kUnits[static_cast<int>(c)]; }
std::optional<Column> ColumnFromName(std::string_view name) {
  for (int i = 0; i < kNumColumns; ++i)
    if (kNames[i] == name) return static_cast<Column>(i);
  return std::nullopt;
}

}  // namespace thermocal::chamber
