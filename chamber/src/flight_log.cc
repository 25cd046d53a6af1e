// Flight-controller logs as chamber logs: the IMUs of a ULog or DataFlash file (ulog.h,
// dataflash.h), their samples, the common time base and the ChamberLog (flight_log.h). Just over
// 600 lines: the two formats' IMU extraction shares the Sample/Stream/Source types with the time
// base and the selection, which are private to this file.
#include "chamber/flight_log.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <future>
#include <limits>
#include <map>

#include "binary_util.h"
#include "chamber/dataflash.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "chamber/ulog.h"

namespace thermocal::chamber {
namespace {

struct Sample {
  double t_s;
  float x, y, z, temp_c;
};

// One sensor's samples, time-ordered; bad samples counted, not kept.
struct Stream {
  std::vector<Sample> samples;
  std::size_t nonfinite = 0, out_of_order = 0;
  void Add(const Sample& s) {
    if (!std::isfinite(s.t_s) || !std::isfinite(s.x) || !std::isfinite(s.y) ||
        !std::isfinite(s.z)) {
      ++nonfinite;
    } else if (!samples.empty() && !(s.t_s > samples.back().t_s)) {
      ++out_of_order;
    } else {
      samples.push_back(s);
    }
  }
};

struct ImuData {
  ImuInfo info;
  Stream gyro, accel;
  bool combined = false;  // DataFlash: gyro and accel in the same messages
};

// What a format-specific reader hands over.
struct Source {
  FlightLogFormat format = FlightLogFormat::kULog;
  std::vector<ImuInfo> imus;
  std::vector<ImuData> data;  // the IMUs asked for, with samples
  std::map<std::string, std::string> metadata;
  FlightLogReport damage;  // truncated, skipped_bytes, unknown_messages
};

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

// Which IMU instances to collect, given the IMUs of the log.
using Chooser = std::function<std::vector<int>(const std::vector<ImuInfo>&)>;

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

Source ReadSourceBytes(const std::string& path, std::string_view bytes, const Chooser& choose);

// The parsers' messages quote names and strings from the file (formats, fields, messages),
// which may be any bytes: every message leaves as valid UTF-8 (text_encoding.h), as the text
// reader's do (a finding of ulog_fuzz).
Source ReadSource(const std::string& path, std::string_view bytes, const Chooser& choose) {
  try {
    return ReadSourceBytes(path, bytes, choose);
  } catch (const InputError& e) {
    if (IsValidUtf8(e.what())) throw;
    throw InputError(e.file(), e.line(), e.column(), ValidUtf8(e.message()));
  }
}

Source ReadSourceBytes(const std::string& path, std::string_view bytes, const Chooser& choose) {
  const auto format = DetectFlightLog(bytes);
  if (!format)
    throw InputError(path, "offset 0: neither a PX4 ULog nor an ArduPilot DataFlash log");
  return *format == FlightLogFormat::kULog ? ReadULogSource(bytes, path, choose)
                                           : ReadDataFlashSource(bytes, path, choose);
}

// ---- One time base ---------------------------------------------------------------------------

double MedianPeriod(const std::vector<Sample>& s) {
  if (s.size() < 2) return 0.0;
  std::vector<double> dt;
  const std::size_t step = std::max<std::size_t>(1, s.size() / 100000);  // a sample is enough
  for (std::size_t i = step; i < s.size(); i += step) dt.push_back(s[i].t_s - s[i - 1].t_s);
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  return dt[dt.size() / 2];
}

// Per-window sums of one stream (consecutive samples of the same window merged).
struct WindowSums {
  std::int64_t k;
  double x, y, z, temp;
  std::uint32_t n, n_temp;
};

std::vector<WindowSums> Windows(const std::vector<Sample>& s, double t0, double w,
                                std::size_t* before) {
  std::vector<WindowSums> out;
  for (const Sample& v : s) {
    const double u = (v.t_s - t0) / w;
    if (u < 0) {
      ++*before;
      continue;
    }
    const auto k = static_cast<std::int64_t>(u);
    if (out.empty() || out.back().k != k) out.push_back({k, 0, 0, 0, 0, 0, 0});
    WindowSums& o = out.back();
    o.x += v.x;
    o.y += v.y;
    o.z += v.z;
    ++o.n;
    if (std::isfinite(v.temp_c)) {
      o.temp += v.temp_c;
      ++o.n_temp;
    }
  }
  return out;
}

void Put(ChamberLog* log, Column first, double x, double y, double z) {
  (*log)[first].push_back(x);
  (*log)[static_cast<Column>(static_cast<int>(first) + 1)].push_back(y);
  (*log)[static_cast<Column>(static_cast<int>(first) + 2)].push_back(z);
}

// Rows straight from the samples (DataFlash: gyro and accel share them; or a single sensor).
void Direct(const ImuData& d, ChamberLog* log, FlightLogReport* r) {
  const bool gyro = !d.gyro.samples.empty();
  const std::vector<Sample>& s = gyro ? d.gyro.samples : d.accel.samples;
  const bool accel = d.combined ? !d.accel.samples.empty() : !gyro;
  // The gyro and accel streams of one message each drop their own bad samples (non-finite,
  // out of order), so they are joined by time: a row needs both, else it is dropped and counted.
  std::size_t j = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Sample* a = &s[i];
    if (gyro && accel) {
      while (j < d.accel.samples.size() && d.accel.samples[j].t_s < s[i].t_s) ++j;
      a = j < d.accel.samples.size() && d.accel.samples[j].t_s == s[i].t_s ? &d.accel.samples[j]
                                                                           : nullptr;
    }
    if (!std::isfinite(s[i].temp_c) || !a) {
      ++r->samples_dropped;
      continue;
    }
    (*log)[Column::kTime].push_back(s[i].t_s);
    (*log)[Column::kSensorTemp].push_back(s[i].temp_c);
    if (gyro) Put(log, Column::kGyroX, s[i].x, s[i].y, s[i].z);
    if (accel) Put(log, Column::kAccelX, a->x, a->y, a->z);
  }
}

// Gyro and accel averaged into common windows (flight_log.h).
void Averaged(const std::string& path, const ImuData& d, ChamberLog* log, FlightLogReport* r) {
  const double pg = MedianPeriod(d.gyro.samples), pa = MedianPeriod(d.accel.samples);
  const double w = std::max(pg, pa);
  if (!(pg > 0) || !(pa > 0))
    throw InputError(path, fmt::format("{}: fewer than two distinct gyro or accel sample times, so "
                                       "no sample period to average them over",
                                       d.info.Describe()));
  const std::vector<Sample>& slow = pa >= pg ? d.accel.samples : d.gyro.samples;
  // The slower topic's first sample mid-window; shifted by a quarter of the faster period when
  // the rates differ, so that the faster samples (symmetric about the slower ones when the rates
  // are multiples) never sit on a window boundary.
  const double fast = std::min(pg, pa);
  const double t0 = slow.front().t_s - 0.5 * w + (fast < w ? 0.25 * fast : 0.0);
  r->window_s = w;
  std::size_t before = 0;
  const std::vector<WindowSums> g = Windows(d.gyro.samples, t0, w, &before);
  const std::vector<WindowSums> a = Windows(d.accel.samples, t0, w, &before);
  r->samples_dropped += before;
  const bool gyro_temp = std::any_of(g.begin(), g.end(), [](const auto& v) { return v.n_temp; });
  std::size_t i = 0, j = 0;
  r->min_gyro_per_window = r->min_accel_per_window = std::numeric_limits<std::size_t>::max();
  while (i < g.size() || j < a.size()) {
    if (j >= a.size() || (i < g.size() && g[i].k < a[j].k)) {
      ++r->windows_dropped;
      r->samples_dropped += g[i++].n;
      continue;
    }
    if (i >= g.size() || a[j].k < g[i].k) {
      ++r->windows_dropped;
      r->samples_dropped += a[j++].n;
      continue;
    }
    const WindowSums& gw = g[i++];
    const WindowSums& aw = a[j++];
    const WindowSums& tw = gyro_temp ? gw : aw;
    if (tw.n_temp == 0) {
      ++r->windows_dropped;
      r->samples_dropped += gw.n + aw.n;
      continue;
    }
    (*log)[Column::kTime].push_back(t0 + (static_cast<double>(gw.k) + 0.5) * w);
    (*log)[Column::kSensorTemp].push_back(tw.temp / tw.n_temp);
    Put(log, Column::kGyroX, gw.x / gw.n, gw.y / gw.n, gw.z / gw.n);
    Put(log, Column::kAccelX, aw.x / aw.n, aw.y / aw.n, aw.z / aw.n);
    r->min_gyro_per_window = std::min<std::size_t>(r->min_gyro_per_window, gw.n);
    r->max_gyro_per_window = std::max<std::size_t>(r->max_gyro_per_window, gw.n);
    r->min_accel_per_window = std::min<std::size_t>(r->min_accel_per_window, aw.n);
    r->max_accel_per_window = std::max<std::size_t>(r->max_accel_per_window, aw.n);
  }
  if (log->rows() == 0) r->min_gyro_per_window = r->min_accel_per_window = 0;
}

// Median dt and gaps, as the text reader records them.
void TimeReport(ChamberLog* log, const ReadOptions& o) {
  const std::vector<double>& t = log->time();
  ReadReport& rep = log->report;
  rep.rows_read = rep.data_lines = t.size();
  if (t.size() < 2) return;
  std::vector<double> dt(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) dt[i - 1] = t[i] - t[i - 1];
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  rep.median_dt_s = sorted[sorted.size() / 2];
  for (std::size_t i = 0; i < dt.size(); ++i)
    if (dt[i] > o.gap_factor * rep.median_dt_s) rep.gaps.push_back({t[i], t[i + 1], i + 1, 0});
}

ChamberLog MakeLog(const std::string& path, const Source& src, const ImuData& d,
                   const ReadOptions& o, const std::string& sha256) {
  ChamberLog log;
  log.report.path = path;
  log.report.sha256 = sha256;
  FlightLogReport r = src.damage;
  r.format = std::string(ToString(src.format));
  r.imu = d.info.instance;
  r.accel_instance = d.info.accel_instance;
  r.gyro_device_id = d.info.gyro_device_id;
  r.accel_device_id = d.info.accel_device_id;
  r.imus_in_log = src.imus.size();
  r.gyro_samples = d.gyro.samples.size();
  r.accel_samples = d.accel.samples.size();
  r.nonfinite_samples = d.gyro.nonfinite + d.accel.nonfinite;
  r.out_of_order_samples = d.gyro.out_of_order + d.accel.out_of_order;
  if (d.combined || d.gyro.samples.empty() || d.accel.samples.empty())
    Direct(d, &log, &r);
  else
    Averaged(path, d, &log, &r);
  if (log.rows() == 0)
    throw InputError(path,
                     fmt::format("{}: no samples with a finite temperature", d.info.Describe()));
  for (double T : log[Column::kSensorTemp])
    if (!(T >= o.temp_min_c && T <= o.temp_max_c))
      throw InputError(path, fmt::format("{}: temperature {} degC outside [{}, {}] degC (wrong "
                                         "unit? --temp-min-c/--temp-max-c widen the range)",
                                         d.info.Describe(), T, o.temp_min_c, o.temp_max_c));
  log.metadata = src.metadata;
  log.metadata["source_format"] = r.format;
  log.metadata["imu_instance"] = std::to_string(r.imu);
  if (r.accel_instance >= 0) log.metadata["accel_instance"] = std::to_string(r.accel_instance);
  log.metadata["imus_in_log"] = std::to_string(r.imus_in_log);
  if (r.gyro_device_id) log.metadata["gyro_device_id"] = std::to_string(r.gyro_device_id);
  if (r.accel_device_id) log.metadata["accel_device_id"] = std::to_string(r.accel_device_id);
  log.report.flight_log = r;
  TimeReport(&log, o);
  return log;
}

std::string ImuList(const std::vector<ImuInfo>& imus) {
  std::string s;
  for (const auto& m : imus) s += "\n  " + m.Describe();
  return s;
}

// The instance that `sel` picks among `imus` (InputError when none or ambiguous).
int Pick(const std::string& path, const std::vector<ImuInfo>& imus, const FlightLogSelection& sel) {
  if (imus.empty())
    throw InputError(path,
                     "no IMU data in the log (no sensor_gyro / sensor_accel topic, no IMU "
                     "messages)");
  const ImuInfo* pick = nullptr;
  if (sel.imu) {
    for (const auto& m : imus)
      if (m.instance == *sel.imu) pick = &m;
    if (!pick)
      throw InputError(
          path, fmt::format("--imu {}: no such IMU; the log has:{}", *sel.imu, ImuList(imus)));
  }
  if (sel.device_id) {
    const ImuInfo* by_id = nullptr;
    for (const auto& m : imus)
      if (m.gyro_device_id == *sel.device_id || m.accel_device_id == *sel.device_id) by_id = &m;
    if (!by_id || (pick && pick != by_id))
      throw InputError(
          path, fmt::format("--device-id {}: {}; the log has:{}", *sel.device_id,
                            by_id ? "not the IMU that --imu picks" : "no such IMU", ImuList(imus)));
    pick = by_id;
  }
  if (!pick && imus.size() == 1) pick = &imus.front();
  if (!pick)
    throw InputError(path, fmt::format("{} IMUs in the log; pick one with --imu K or --device-id "
                                       "ID (fit fits every IMU when none is picked):{}",
                                       imus.size(), ImuList(imus)));
  return pick->instance;
}

}  // namespace

std::string_view ToString(FlightLogFormat f) {
  return f == FlightLogFormat::kULog ? "px4-ulog" : "ardupilot-dataflash";
}

std::optional<FlightLogFormat> DetectFlightLog(std::string_view b) {
  if (b.size() >= ulog::kMagic.size() && ulog::HasMagic(b)) return FlightLogFormat::kULog;
  if (dataflash::HasMagic(b)) return FlightLogFormat::kDataFlash;
  return std::nullopt;
}

std::optional<FlightLogFormat> DetectFlightLogFile(const std::string& path) {
  return DetectFlightLog(binary::FirstBytes(path, 16));
}

std::string ImuInfo::Describe() const {
  auto id = [](std::uint32_t v) {
    return v ? fmt::format("device_id {} = 0x{:x}", v, v) : std::string("device_id unknown");
  };
  std::string s = fmt::format("imu {} (", instance);
  if (gyro_samples) s += fmt::format("gyro {}, {} samples", id(gyro_device_id), gyro_samples);
  if (gyro_samples && accel_samples) s += "; ";
  if (accel_samples) s += fmt::format("accel {}, {} samples", id(accel_device_id), accel_samples);
  return s + ")";
}

std::vector<ImuInfo> ListImus(const std::string& path) {
  const binary::MappedFile file(path);
  return ReadSource(path, file.bytes(), {}).imus;
}

ChamberLog ReadFlightLog(const std::string& path, const ReadOptions& options) {
  const binary::MappedFile file(path);
  std::future<std::string> sha;
  if (options.compute_hash)
    sha = std::async(std::launch::async, [&] { return Sha256Hex(file.bytes()); });
  const Source src = ReadSource(path, file.bytes(), [&](const std::vector<ImuInfo>& imus) {
    return std::vector<int>{Pick(path, imus, options.flight_log)};
  });
  return MakeLog(path, src, src.data.front(), options, sha.valid() ? sha.get() : "");
}

std::vector<ChamberLog> ReadEveryImu(const std::string& path, const ReadOptions& options) {
  const binary::MappedFile file(path);
  std::future<std::string> sha;
  if (options.compute_hash)
    sha = std::async(std::launch::async, [&] { return Sha256Hex(file.bytes()); });
  const Source src = ReadSource(path, file.bytes(), [&](const std::vector<ImuInfo>& imus) {
    if (imus.empty()) Pick(path, imus, {});  // throws: no IMU
    std::vector<int> all;
    for (const auto& m : imus) all.push_back(m.instance);
    return all;
  });
  const std::string hash = sha.valid() ? sha.get() : "";
  std::vector<ChamberLog> logs;
  for (const ImuData& d : src.data) logs.push_back(MakeLog(path, src, d, options, hash));
  return logs;
}

std::string BriefFlightLogReport(const FlightLogReport& r) {
  std::string s = fmt::format("{} imu {} of {}: gyro {} / accel {} samples", r.format, r.imu,
                              r.imus_in_log, r.gyro_samples, r.accel_samples);
  if (r.window_s > 0)
    s += fmt::format(", averaged into {:.6g} s windows ({}-{} gyro, {}-{} accel samples each)",
                     r.window_s, r.min_gyro_per_window, r.max_gyro_per_window,
                     r.min_accel_per_window, r.max_accel_per_window);
  if (r.windows_dropped) s += fmt::format(", {} windows dropped", r.windows_dropped);
  if (r.samples_dropped) s += fmt::format(", {} samples dropped", r.samples_dropped);
  if (r.nonfinite_samples)
    s += fmt::format(", {} non-finite samples left out", r.nonfinite_samples);
  if (r.out_of_order_samples)
    s += fmt::format(", {} out-of-order samples left out", r.out_of_order_samples);
  if (r.skipped_bytes) s += fmt::format(", {} damaged bytes skipped", r.skipped_bytes);
  if (r.unknown_messages)
    s += fmt::format(", {} unknown or cut messages skipped", r.unknown_messages);
  if (r.truncated)
    s += fmt::format(", file cut mid-message at offset {} (read up to the cut)", r.truncated_at);
  return s;
}

nlohmann::json ToJson(const FlightLogReport& r) {
  return {{"format", r.format},
          {"imu", r.imu},
          {"accel_instance", r.accel_instance},
          {"gyro_device_id", r.gyro_device_id},
          {"accel_device_id", r.accel_device_id},
          {"imus_in_log", r.imus_in_log},
          {"gyro_samples", r.gyro_samples},
          {"accel_samples", r.accel_samples},
          {"window_s", r.window_s},
          {"gyro_per_window", {r.min_gyro_per_window, r.max_gyro_per_window}},
          {"accel_per_window", {r.min_accel_per_window, r.max_accel_per_window}},
          {"windows_dropped", r.windows_dropped},
          {"samples_dropped", r.samples_dropped},
          {"nonfinite_samples", r.nonfinite_samples},
          {"out_of_order_samples", r.out_of_order_samples},
          {"truncated", r.truncated},
          {"truncated_at", r.truncated_at},
          {"skipped_bytes", r.skipped_bytes},
          {"unknown_messages", r.unknown_messages}};
}

}  // namespace thermocal::chamber
