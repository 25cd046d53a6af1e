// The IMUs of a PX4 ULog or ArduPilot DataFlash file and their samples (flight_log_source.h):
// per format the IMU list (instances, device ids, sample counts), the samples of the IMUs asked
// for, the log's parameters as metadata and the damage the parser skipped.
#include "flight_log_source.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <limits>

#include "chamber/dataflash.h"
#include "chamber/input_error.h"
#include "chamber/text_encoding.h"
#include "chamber/ulog.h"

namespace thermocal::chamber::detail {
namespace {

std::string Number(double v) { return fmt::format("{:.9g}", v); }

// A parameter changed while logging, as metadata `param_change.NAME` = "VALUE at t = T s; ..."
// (T on the log's time axis, seconds of the flight controller's clock); the first few changes of
// a name are listed and the rest counted, so a damaged log cannot grow the metadata unbounded.
void AddParameterChange(std::map<std::string, std::string>* metadata, const std::string& name,
                        double value, std::uint64_t timestamp_us) {
  constexpr std::size_t kListed = 5;
  std::string& entry = (*metadata)[ValidUtf8("param_change." + name)];
  const std::size_t listed = entry.empty() ? 0 : 1 + std::count(entry.begin(), entry.end(), ';');
  if (listed < kListed) {
    entry += fmt::format("{}{} at t = {:.1f} s", entry.empty() ? "" : "; ", Number(value),
                         static_cast<double>(timestamp_us) * 1e-6);
  } else if (listed == kListed) {
    entry += "; and more";
  }
}

// ---- PX4 ULog --------------------------------------------------------------------------------

struct ULogTopicFields {
  std::optional<ulog::FieldReader> t, device_id, x, y, z, temp;
};

ULogTopicFields ULogFields(const ulog::File& f, const ulog::Format& format) {
  ULogTopicFields r;
  r.t = ulog::FindField(f, format, "timestamp_sample");
  if (!r.t) r.t = ulog::FindField(f, format, "timestamp");
  r.device_id = ulog::FindField(f, format, "device_id");
  r.x = ulog::FindField(f, format, "x");
  r.y = ulog::FindField(f, format, "y");
  r.z = ulog::FindField(f, format, "z");
  r.temp = ulog::FindField(f, format, "temperature");
  return r;
}

bool IsImuTopic(std::string_view name) { return name == "sensor_gyro" || name == "sensor_accel"; }

// Pass 1: every sensor_gyro / sensor_accel subscription's device id (first sample) and count,
// paired into IMUs. `by_sub` gets, per subscription index, the IMU and whether it is the gyro.
std::vector<ImuInfo> ULogImus(const ulog::File& f, const std::vector<std::uint32_t>& device_ids,
                              std::vector<std::pair<int, bool>>* by_sub) {
  by_sub->assign(f.subscriptions.size(), {-1, false});
  std::vector<ImuInfo> imus;
  std::map<int, std::size_t> gyro_of_multi;  // multi_id -> IMU index
  std::vector<std::size_t> gyros, accels;
  // A topic instance subscribed again (after an 'R', or twice) continues its first subscription.
  std::map<std::pair<std::string, int>, std::size_t> first;
  std::vector<std::pair<std::size_t, std::size_t>> aliases;  // (later, first)
  for (std::size_t i = 0; i < f.subscriptions.size(); ++i) {
    const auto& s = f.subscriptions[i];
    if (!IsImuTopic(s.message_name)) continue;
    const auto [it, fresh] = first.try_emplace({s.message_name, s.multi_id}, i);
    if (!fresh) {
      aliases.emplace_back(i, it->second);
      continue;
    }
    (s.message_name == "sensor_gyro" ? gyros : accels).push_back(i);
  }
  int max_instance = -1;
  for (std::size_t i : gyros) {
    const auto& s = f.subscriptions[i];
    ImuInfo info;
    info.instance = s.multi_id;
    info.gyro_device_id = device_ids[i];
    info.gyro_samples = s.data_messages;
    gyro_of_multi[s.multi_id] = imus.size();
    (*by_sub)[i] = {static_cast<int>(imus.size()), true};
    imus.push_back(info);
    max_instance = std::max(max_instance, static_cast<int>(s.multi_id));
  }
  std::vector<bool> paired(imus.size(), false);
  auto pair = [&](std::size_t sub, std::size_t imu) {
    paired[imu] = true;
    imus[imu].accel_device_id = device_ids[sub];
    imus[imu].accel_instance = f.subscriptions[sub].multi_id;
    imus[imu].accel_samples = f.subscriptions[sub].data_messages;
    (*by_sub)[sub] = {static_cast<int>(imu), false};
  };
  std::vector<std::size_t> left;
  for (std::size_t i : accels) {  // same device id first
    const auto it = std::find_if(imus.begin(), imus.end(), [&](const ImuInfo& m) {
      return device_ids[i] != 0 && m.gyro_device_id == device_ids[i];
    });
    if (it != imus.end() && !paired[static_cast<std::size_t>(it - imus.begin())])
      pair(i, static_cast<std::size_t>(it - imus.begin()));
    else
      left.push_back(i);
  }
  for (std::size_t i : left) {  // then the same multi_id, else an accel-only IMU
    const auto g = gyro_of_multi.find(f.subscriptions[i].multi_id);
    if (g != gyro_of_multi.end() && !paired[g->second]) {
      pair(i, g->second);
      continue;
    }
    ImuInfo info;
    info.instance = ++max_instance;
    paired.push_back(false);
    imus.push_back(info);
    pair(i, imus.size() - 1);
  }
  for (const auto& [later, earlier] : aliases) {
    (*by_sub)[later] = (*by_sub)[earlier];
    ImuInfo& m = imus[static_cast<std::size_t>((*by_sub)[earlier].first)];
    ((*by_sub)[earlier].second ? m.gyro_samples : m.accel_samples) +=
        f.subscriptions[later].data_messages;
  }
  return imus;
}

// The IMUs and the samples of those `choose` picks (empty Chooser: the list only).
Source ReadULogSource(std::string_view bytes, const std::string& path, const Chooser& choose) {
  // Pass 1: the layout, the counts and the device id of each IMU topic's first sample.
  std::vector<std::uint32_t> device_ids;
  std::vector<std::optional<ulog::FieldReader>> id_fields;
  auto first_ids = [&](const ulog::Subscription& s, std::span<const std::uint8_t> fields) {
    if (!IsImuTopic(s.message_name)) return;
    if (s.index >= device_ids.size()) {
      device_ids.resize(s.index + 1, 0);
      id_fields.resize(s.index + 1);
    }
    if (s.data_messages != 1) return;    // counted before the visit: 1 = the first sample
    static const ulog::File kNoNesting;  // device_id is a basic field: no nested formats needed
    id_fields[s.index] = ulog::FindField(kNoNesting, *s.format, "device_id");
    if (id_fields[s.index])
      device_ids[s.index] = static_cast<std::uint32_t>(id_fields[s.index]->ReadUInt64(fields));
  };
  const ulog::File file = ulog::Parse(bytes, path, first_ids);
  device_ids.resize(file.subscriptions.size(), 0);
  Source src;
  src.format = FlightLogFormat::kULog;
  std::vector<std::pair<int, bool>> by_sub;
  src.imus = ULogImus(file, device_ids, &by_sub);
  for (const auto& [name, p] : file.parameters)
    src.metadata[ValidUtf8("param." + name)] = Number(p.value);
  for (const ulog::ParameterChange& c : file.changes)
    AddParameterChange(&src.metadata, c.parameter.name, c.parameter.value, c.timestamp_us);
  for (const auto& [key, value] : file.info)
    if (value.size() <= 200) src.metadata[ValidUtf8("ulog." + key)] = ValidUtf8(value);
  src.damage.truncated = file.truncated;
  src.damage.truncated_at = file.truncated_at;
  src.damage.unknown_messages = file.unknown_messages + file.cut_messages;
  if (!choose) return src;
  const std::vector<int> chosen = choose(src.imus);
  const std::vector<int>* wanted = &chosen;

  // Pass 2: the samples of the wanted IMUs.
  std::vector<int> slot(src.imus.size(), -1);  // IMU index -> src.data index
  for (std::size_t i = 0; i < src.imus.size(); ++i)
    if (std::find(wanted->begin(), wanted->end(), src.imus[i].instance) != wanted->end()) {
      slot[i] = static_cast<int>(src.data.size());
      src.data.push_back(ImuData{src.imus[i], {}, {}, false});
    }
  std::vector<ULogTopicFields> fields(file.subscriptions.size());
  for (std::size_t i = 0; i < file.subscriptions.size(); ++i) {
    if (by_sub[i].first < 0 || slot[static_cast<std::size_t>(by_sub[i].first)] < 0) continue;
    fields[i] = ULogFields(file, *file.subscriptions[i].format);
    const ULogTopicFields& f = fields[i];
    if (!f.t || !f.x || !f.y || !f.z)
      throw InputError(
          path, fmt::format("{} instance {} has no timestamp or x, y, z field",
                            file.subscriptions[i].message_name, file.subscriptions[i].multi_id));
    auto& d = src.data[static_cast<std::size_t>(slot[static_cast<std::size_t>(by_sub[i].first)])];
    (by_sub[i].second ? d.gyro : d.accel).samples.reserve(file.subscriptions[i].data_messages);
  }
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  ulog::Parse(bytes, path, [&](const ulog::Subscription& s, std::span<const std::uint8_t> b) {
    const auto [imu, is_gyro] = by_sub[s.index];
    if (imu < 0 || slot[static_cast<std::size_t>(imu)] < 0) return;
    const ULogTopicFields& f = fields[s.index];
    ImuData& d = src.data[static_cast<std::size_t>(slot[static_cast<std::size_t>(imu)])];
    (is_gyro ? d.gyro : d.accel)
        .Add({static_cast<double>(f.t->ReadUInt64(b)) * 1e-6, static_cast<float>(f.x->Read(b)),
              static_cast<float>(f.y->Read(b)), static_cast<float>(f.z->Read(b)),
              f.temp ? static_cast<float>(f.temp->Read(b)) : kNaN});
  });
  return src;
}

// ---- ArduPilot DataFlash ---------------------------------------------------------------------

// The IMU instance of a message of `f` (I field, else the name's digit: IMU2 = 1); -1 if not IMU.
int DataFlashInstance(const dataflash::Format& f, std::optional<std::size_t> i_field,
                      std::span<const std::uint8_t> p) {
  if (i_field) {
    // An instance is 0..255 (ArduPilot's I is a uint8); anything else (a damaged or foreign
    // message) is not an IMU sample.
    const double v = dataflash::Value(f, *i_field, p);
    return v >= 0 && v <= 255 && v == std::floor(v) ? static_cast<int>(v) : -1;
  }
  if (f.name == "IMU") return 0;
  if (f.name.size() == 4 && f.name.starts_with("IMU") && f.name[3] >= '2' && f.name[3] <= '9')
    return f.name[3] - '1';
  return -1;
}

struct DataFlashFields {
  std::optional<std::size_t> i, t, gx, gy, gz, ax, ay, az, temp;
};

DataFlashFields DataFlashImuFields(const dataflash::Format& f) {
  return {f.Field("I"),    f.Field("TimeUS"), f.Field("GyrX"), f.Field("GyrY"), f.Field("GyrZ"),
          f.Field("AccX"), f.Field("AccY"),   f.Field("AccZ"), f.Field("T")};
}

// One pass: every IMU's samples are collected, those `choose` does not pick are then dropped.
Source ReadDataFlashSource(std::string_view bytes, const std::string& path, const Chooser& choose) {
  Source src;
  src.format = FlightLogFormat::kDataFlash;
  std::map<int, ImuData> data;  // instance -> samples (counts only unless wanted)
  std::array<std::optional<DataFlashFields>, 256> fields;
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  const dataflash::File file = dataflash::Parse(
      bytes, path, [&](const dataflash::Format& f, std::span<const std::uint8_t> p) {
        if (!f.name.starts_with("IMU")) return;
        auto& fl = fields[f.type];
        if (!fl) fl = DataFlashImuFields(f);
        if (!fl->t || !fl->gx || !fl->gy || !fl->gz) return;  // not an IMU sample message
        const int instance = DataFlashInstance(f, fl->i, p);
        if (instance < 0) return;
        ImuData& d = data[instance];
        d.combined = true;
        d.info.instance = instance;
        ++d.info.gyro_samples;
        if (fl->ax) {
          ++d.info.accel_samples;
          d.info.accel_instance = instance;
        }
        if (!choose) return;
        const double t = dataflash::Value(f, *fl->t, p) * 1e-6;
        auto v = [&](const std::optional<std::size_t>& i) {
          return i ? static_cast<float>(dataflash::Value(f, *i, p)) : kNaN;
        };
        const float temp = v(fl->temp);
        d.gyro.Add({t, v(fl->gx), v(fl->gy), v(fl->gz), temp});
        if (fl->ax) d.accel.Add({t, v(fl->ax), v(fl->ay), v(fl->az), temp});
      });
  for (const auto& [name, value] : file.parameters)
    src.metadata[ValidUtf8("param." + name)] = Number(value);
  for (const dataflash::File::ParameterChange& c : file.changes)
    AddParameterChange(&src.metadata, c.name, c.value, c.timestamp_us);
  for (auto& [instance, d] : data) {
    const std::string n = instance == 0 ? "" : std::to_string(instance + 1);
    auto id = [&](const std::string& key) -> std::uint32_t {
      const auto it = file.parameters.find(key);
      if (it == file.parameters.end()) return 0u;
      // A device id is a parameter like any other: a damaged log can hold anything there, and
      // only a finite value in the 32-bit range converts (else the id stays unknown).
      const double v = it->second;
      return std::isfinite(v) && v >= 0.0 && v <= 4294967295.0 ? static_cast<std::uint32_t>(v) : 0u;
    };
    d.info.gyro_device_id = id("INS_GYR" + n + "_ID");
    d.info.accel_device_id = id("INS_ACC" + n + "_ID");
    src.imus.push_back(d.info);
  }
  if (choose) {
    const std::vector<int> wanted = choose(src.imus);
    for (auto& [key, d] : data) {
      const int instance = key;  // a copy: clang 14 cannot capture a structured binding
      if (std::find(wanted.begin(), wanted.end(), instance) != wanted.end()) {
        d.info = *std::find_if(src.imus.begin(), src.imus.end(),
                               [&](const ImuInfo& m) { return m.instance == instance; });
        src.data.push_back(std::move(d));
      }
    }
  }
  src.damage.truncated = file.truncated;
  src.damage.truncated_at = file.truncated_at;
  src.damage.skipped_bytes = file.skipped_bytes;
  return src;
}

Source ReadSourceBytes(const std::string& path, std::string_view bytes, const Chooser& choose) {
  const auto format = DetectFlightLog(bytes);
  if (!format)
    throw InputError(path, "offset 0: neither a PX4 ULog nor an ArduPilot DataFlash log");
  return *format == FlightLogFormat::kULog ? ReadULogSource(bytes, path, choose)
                                           : ReadDataFlashSource(bytes, path, choose);
}

}  // namespace

// The parsers' messages quote names and strings from the file (formats, fields, messages),
// which may be any bytes: every message leaves as valid UTF-8 (text_encoding.h), as the text
// reader's do (a finding of ulog_fuzz).
Source ReadFlightLogSource(const std::string& path, std::string_view bytes, const Chooser& choose) {
  try {
    return ReadSourceBytes(path, bytes, choose);
  } catch (const InputError& e) {
    if (IsValidUtf8(e.what())) throw;
    throw InputError(e.file(), e.line(), e.column(), ValidUtf8(e.message()));
  }
}

}  // namespace thermocal::chamber::detail
