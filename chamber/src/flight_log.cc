// Flight-controller logs as chamber logs (flight_log.h): from the IMU samples of a ULog or
// DataFlash file (flight_log_source.h), the common time base (direct rows, or gyro and accel
// averaged into common windows), the ChamberLog with its report and metadata, and the selection
// of one IMU.
#include "chamber/flight_log.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <limits>

#include "binary_util.h"
#include "chamber/dataflash.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "chamber/text_encoding.h"
#include "chamber/ulog.h"
#include "flight_log_source.h"

namespace thermocal::chamber {
namespace {

using detail::ImuData;
using detail::Sample;
using detail::Source;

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
  return detail::ReadFlightLogSource(path, file.bytes(), {}).imus;
}

ChamberLog ReadFlightLog(const std::string& path, const ReadOptions& options) {
  const std::string& name = options.name.empty() ? path : options.name;
  const binary::MappedFile file(path);
  std::future<std::string> sha;
  if (options.compute_hash)
    sha = std::async(std::launch::async, [&] { return Sha256Hex(file.bytes()); });
  const Source src =
      detail::ReadFlightLogSource(name, file.bytes(), [&](const std::vector<ImuInfo>& imus) {
        return std::vector<int>{Pick(name, imus, options.flight_log)};
      });
  return MakeLog(name, src, src.data.front(), options, sha.valid() ? sha.get() : "");
}

std::vector<ChamberLog> ReadEveryImu(const std::string& path, const ReadOptions& options) {
  const std::string& name = options.name.empty() ? path : options.name;
  const binary::MappedFile file(path);
  std::future<std::string> sha;
  if (options.compute_hash)
    sha = std::async(std::launch::async, [&] { return Sha256Hex(file.bytes()); });
  const Source src =
      detail::ReadFlightLogSource(name, file.bytes(), [&](const std::vector<ImuInfo>& imus) {
        if (imus.empty()) Pick(name, imus, {});  // throws: no IMU
        std::vector<int> all;
        for (const auto& m : imus) all.push_back(m.instance);
        return all;
      });
  const std::string hash = sha.valid() ? sha.get() : "";
  std::vector<ChamberLog> logs;
  for (const ImuData& d : src.data) logs.push_back(MakeLog(name, src, d, options, hash));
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
