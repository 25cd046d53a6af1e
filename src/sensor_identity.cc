#include "sensor_identity.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <string_view>

#include <fmt/core.h>

#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

using chamber::ChamberLog;
using chamber::InputError;

const std::string* Meta(const ChamberLog& log, const std::string& key) {
  const auto it = log.metadata.find(key);
  return it == log.metadata.end() ? nullptr : &it->second;
}

// An unsigned integer of at most `max`, in decimal or 0x hexadecimal.
std::optional<std::uint64_t> ParseUnsigned(const std::string& s, std::uint64_t max) {
  int base = 10;
  std::string_view v = s;
  if (v.size() > 2 && v[0] == '0' && (v[1] == 'x' || v[1] == 'X')) {
    base = 16;
    v.remove_prefix(2);
  }
  std::uint64_t x = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x, base);
  if (ec != std::errc() || end != v.data() + v.size() || v.empty() || x > max) return std::nullopt;
  return x;
}

// An error about metadata value `key`, at its line and column when the log's text had them.
InputError MetadataError(const ChamberLog& log, const std::string& key, const std::string& what) {
  const auto at = log.metadata_at.find(key);
  if (at == log.metadata_at.end()) return InputError(log.report.path, what);
  return InputError(log.report.path, at->second.first, at->second.second, what);
}

std::optional<std::uint32_t> DeviceIdOf(const ChamberLog& log, const std::string& key) {
  const std::string* v = Meta(log, key);
  if (!v) return std::nullopt;
  const auto x = ParseUnsigned(*v, std::numeric_limits<std::uint32_t>::max());
  if (!x)
    throw MetadataError(log, key,
                        fmt::format("metadata {} = '{}': not a device id (an unsigned 32-bit "
                                    "integer, decimal or 0x hex)",
                                    key, *v));
  if (*x == 0) return std::nullopt;  // 0 = unknown, as the firmware writes it
  return static_cast<std::uint32_t>(*x);
}

std::optional<int> InstanceOf(const ChamberLog& log, const std::string& key) {
  const std::string* v = Meta(log, key);
  if (!v) return std::nullopt;
  const auto x = ParseUnsigned(*v, 255);
  if (!x)
    throw MetadataError(
        log, key, fmt::format("metadata {} = '{}': not an instance number (0..255)", key, *v));
  return static_cast<int>(*x);
}

// A parameter of the log that is set to exactly `value`.
bool ParamIs(const ChamberLog& log, const std::string& name, double value) {
  const std::string* v = Meta(log, "param." + name);
  if (!v) return false;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  return end != v->c_str() && *end == '\0' && std::isfinite(x) && x == value;
}

// "NAME = 1" when the parameter was 1 at the start of the log, "NAME switched to 1 at t = T s"
// when a change while logging (param_change.NAME: "VALUE at t = T s; ...") set it to 1; "" else.
std::string EnabledDuringLog(const ChamberLog& log, const std::string& name) {
  if (ParamIs(log, name, 1.0)) return name + " = 1";
  const std::string* changes = Meta(log, "param_change." + name);
  if (!changes) return "";
  for (std::size_t at = 0; at < changes->size();) {
    std::size_t end = changes->find("; ", at);
    if (end == std::string::npos) end = changes->size();
    const std::string change = changes->substr(at, end - at);
    char* rest = nullptr;
    const double x = std::strtod(change.c_str(), &rest);
    if (rest != change.c_str() && x == 1.0 && std::string_view(rest).starts_with(" at "))
      return name + " switched to 1" + rest;
    at = end + 2;
  }
  return "";
}

std::vector<std::string> CompensationOn(const ChamberLog& log, const SensorIdentity& id) {
  std::vector<std::string> on;
  // ArduPilot: IMU n (1-based) of the log; the first IMU when the log does not say.
  const int n = id.imu_instance.value_or(0) + 1;
  for (const std::string& p : {std::string("TC_G_ENABLE"), std::string("TC_A_ENABLE"),
                               fmt::format("INS_TCAL{}_ENABLE", n)})
    if (std::string what = EnabledDuringLog(log, p); !what.empty()) on.push_back(std::move(what));
  return on;
}

template <class T>
void Agree(const std::optional<T>& a, const std::optional<T>& b, const char* what,
           const std::string& first, const std::string& other) {
  if (a != b)
    throw InputError(other, fmt::format("its {} ({}) differs from that of {} ({}): the logs of "
                                        "one fit must come from one sensor",
                                        what, b ? std::to_string(*b) : "none", first,
                                        a ? std::to_string(*a) : "none"));
}

}  // namespace

bool SensorIdentity::Empty() const {
  return source_format.empty() && !imu_instance && !accel_instance && !gyro_device_id &&
         !accel_device_id && compensation_on.empty();
}

SensorIdentity SensorIdentityFromLog(const ChamberLog& log) {
  SensorIdentity id;
  if (const std::string* f = Meta(log, "source_format")) id.source_format = *f;
  id.imu_instance = InstanceOf(log, "imu_instance");
  id.accel_instance = InstanceOf(log, "accel_instance");
  if (!id.accel_instance) id.accel_instance = id.imu_instance;
  id.gyro_device_id = DeviceIdOf(log, "gyro_device_id");
  id.accel_device_id = DeviceIdOf(log, "accel_device_id");
  id.compensation_on = CompensationOn(log, id);
  return id;
}

SensorIdentity CombineIdentities(const std::vector<const ChamberLog*>& logs) {
  if (logs.empty()) return {};
  SensorIdentity all = SensorIdentityFromLog(*logs.front());
  const std::string& first = logs.front()->report.path;
  for (std::size_t i = 1; i < logs.size(); ++i) {
    const SensorIdentity id = SensorIdentityFromLog(*logs[i]);
    const std::string& path = logs[i]->report.path;
    if (id.source_format != all.source_format)
      throw InputError(path,
                       fmt::format("it is a {} log and {} a {} log: the logs of one fit "
                                   "must come from one sensor",
                                   id.source_format.empty() ? "text" : id.source_format, first,
                                   all.source_format.empty() ? "text" : all.source_format));
    Agree(all.imu_instance, id.imu_instance, "IMU instance", first, path);
    Agree(all.accel_instance, id.accel_instance, "accelerometer instance", first, path);
    Agree(all.gyro_device_id, id.gyro_device_id, "gyro device id", first, path);
    Agree(all.accel_device_id, id.accel_device_id, "accelerometer device id", first, path);
    for (const std::string& p : id.compensation_on)
      if (std::find(all.compensation_on.begin(), all.compensation_on.end(), p) ==
          all.compensation_on.end())
        all.compensation_on.push_back(p);
  }
  return all;
}

std::string DoubleCompensationWarning(const SensorIdentity& id, const std::string& what) {
  if (id.compensation_on.empty()) return "";
  std::string list;
  for (const std::string& p : id.compensation_on) list += (list.empty() ? "" : ", ") + p;
  return fmt::format(
      "{} was recorded with the firmware's thermal compensation on ({}): its data are already "
      "compensated, and offsets fitted to them would be applied on top of the firmware's. Record "
      "the calibration run with the compensation off (PX4: TC_G_ENABLE = TC_A_ENABLE = 0; "
      "ArduPilot: INS_TCALn_ENABLE = 0 or 2)",
      what, list);
}

nlohmann::json ToJson(const SensorIdentity& id) {
  nlohmann::json j = nlohmann::json::object();
  if (!id.source_format.empty()) j["source_format"] = id.source_format;
  if (id.imu_instance) j["imu_instance"] = *id.imu_instance;
  if (id.accel_instance) j["accel_instance"] = *id.accel_instance;
  if (id.gyro_device_id) j["gyro_device_id"] = *id.gyro_device_id;
  if (id.accel_device_id) j["accel_device_id"] = *id.accel_device_id;
  j["compensation_on"] = id.compensation_on;
  return j;
}

SensorIdentity SensorIdentityFromJson(const chamber::JsonField& j) {
  j.OnlyKeys({"source_format", "imu_instance", "accel_instance", "gyro_device_id",
              "accel_device_id", "compensation_on"});
  SensorIdentity id;
  id.source_format = j.StringOr("source_format", "");
  if (const auto f = j.Find("imu_instance")) id.imu_instance = static_cast<int>(f->Int(0, 255));
  if (const auto f = j.Find("accel_instance")) id.accel_instance = static_cast<int>(f->Int(0, 255));
  if (const auto f = j.Find("gyro_device_id"))
    id.gyro_device_id = static_cast<std::uint32_t>(f->Int(1, 4294967295LL));
  if (const auto f = j.Find("accel_device_id"))
    id.accel_device_id = static_cast<std::uint32_t>(f->Int(1, 4294967295LL));
  if (const auto f = j.Find("compensation_on")) id.compensation_on = f->Strings();
  return id;
}

}  // namespace thermocal::cli
