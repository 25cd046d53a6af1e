#include "chamber/flight_log_writer.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string_view>

#include "binary_util.h"

namespace thermocal::chamber {
namespace {

using binary::Append;

void CheckLog(const ChamberLog& log) {
  if (!log.Has(Column::kSensorTemp))
    throw std::invalid_argument("flight-log writer: the log has no sensor_temp_c");
  for (int i = 0; i < kNumSensorChannels; ++i)
    if (!log.Has(SensorChannel(i)))
      throw std::invalid_argument("flight-log writer: the log lacks " +
                                  std::string(ColumnName(SensorChannel(i))));
  if (log.rows() == 0) throw std::invalid_argument("flight-log writer: the log has no rows");
  if (log.time().front() < 0)
    throw std::invalid_argument("flight-log writer: negative times cannot be µs timestamps");
}

std::uint64_t Micros(double t_s) { return static_cast<std::uint64_t>(std::llround(t_s * 1e6)); }

void CheckImus(const std::vector<FlightLogImu>& imus, const char* who) {
  if (imus.empty()) throw std::invalid_argument(std::string(who) + ": no IMU to write");
  for (std::size_t i = 0; i < imus.size(); ++i) {
    if (!imus[i].log) throw std::invalid_argument(std::string(who) + ": an IMU without a log");
    CheckLog(*imus[i].log);
    if (imus[i].imu < 0 || imus[i].imu > 255)
      throw std::invalid_argument(std::string(who) + ": imu in [0, 255]");
    for (std::size_t j = 0; j < i; ++j)
      if (imus[j].imu == imus[i].imu)
        throw std::invalid_argument(fmt::format("{}: imu {} given twice", who, imus[i].imu));
  }
}

// Every sample of every IMU, in time order (stable: ties in the order of `imus`).
struct SampleRef {
  double t_s;
  std::size_t imu, row;
};
std::vector<SampleRef> TimeOrder(const std::vector<FlightLogImu>& imus) {
  std::vector<SampleRef> order;
  for (std::size_t k = 0; k < imus.size(); ++k)
    for (std::size_t r = 0; r < imus[k].log->rows(); ++r)
      order.push_back({imus[k].log->time()[r], k, r});
  std::stable_sort(order.begin(), order.end(),
                   [](const SampleRef& a, const SampleRef& b) { return a.t_s < b.t_s; });
  return order;
}

double StartTime(const std::vector<FlightLogImu>& imus) {
  double t0 = imus.front().log->time().front();
  for (const FlightLogImu& m : imus) t0 = std::min(t0, m.log->time().front());
  return t0;
}

std::vector<FlightLogImu> OneImu(const ChamberLog& log, const FlightLogWriteOptions& o) {
  return {{&log, o.gyro_device_id, o.accel_device_id, o.imu}};
}

// ---- ULog ----

void ULogMessage(std::string* out, char type, std::string_view body) {
  Append<std::uint16_t>(out, static_cast<std::uint16_t>(body.size()));
  out->push_back(type);
  out->append(body);
}

std::string KeyValue(std::string_view key, std::string_view value) {
  std::string b;
  b.push_back(static_cast<char>(key.size()));
  b.append(key);
  b.append(value);
  return b;
}

template <typename T>
std::string Bytes(T v) {
  std::string s;
  Append<T>(&s, v);
  return s;
}

constexpr std::string_view kGyroFormat =
    "sensor_gyro:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float "
    "y;float z;float temperature;uint32_t error_count;uint8_t samples;uint8_t[7] _padding0;";
constexpr std::string_view kAccelFormat =
    "sensor_accel:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float "
    "y;float z;float temperature;uint32_t error_count;uint8_t[3] clip_counter;uint8_t "
    "samples;uint8_t[4] _padding0;";

// A sensor_gyro / sensor_accel data message, trailing padding left out.
void ULogSample(std::string* out, std::uint16_t msg_id, bool accel, std::uint64_t t_us,
                std::uint32_t device_id, const float v[3], float temp) {
  std::string b;
  Append<std::uint16_t>(&b, msg_id);
  Append<std::uint64_t>(&b, t_us + 150);  // published a little after sampling
  Append<std::uint64_t>(&b, t_us);
  Append<std::uint32_t>(&b, device_id);
  for (int i = 0; i < 3; ++i) Append<float>(&b, v[i]);
  Append<float>(&b, temp);
  Append<std::uint32_t>(&b, 0);  // error_count
  if (accel) b.append(3, '\0');  // clip_counter
  b.push_back(1);                // samples
  ULogMessage(out, 'D', b);
}

}  // namespace

std::string WriteULog(const ChamberLog& log, const FlightLogWriteOptions& o) {
  return WriteULog(OneImu(log, o), o);
}

std::string WriteULog(const std::vector<FlightLogImu>& imus, const FlightLogWriteOptions& o) {
  CheckImus(imus, "WriteULog");
  if (o.accel_every < 1) throw std::invalid_argument("WriteULog: accel_every must be >= 1");
  const double t0 = StartTime(imus);
  std::string out;
  out.append("ULog\x01\x12\x35", 7);
  out.push_back(1);  // version
  Append<std::uint64_t>(&out, Micros(t0));
  ULogMessage(&out, 'B', std::string(40, '\0'));
  ULogMessage(&out, 'F', kGyroFormat);
  ULogMessage(&out, 'F', kAccelFormat);
  ULogMessage(&out, 'I', KeyValue("char[18] sys_name", "thermocal simulate"));
  ULogMessage(&out, 'I', KeyValue("uint32_t ver_sw_release", Bytes<std::uint32_t>(0)));
  auto int_param = [&out](const std::string& name, std::int32_t v) {
    ULogMessage(&out, 'P', KeyValue("int32_t " + name, Bytes<std::int32_t>(v)));
  };
  for (const FlightLogImu& m : imus) {
    int_param(fmt::format("CAL_GYRO{}_ID", m.imu), static_cast<std::int32_t>(m.gyro_device_id));
    int_param(fmt::format("CAL_ACC{}_ID", m.imu), static_cast<std::int32_t>(m.accel_device_id));
  }
  const bool on_at_start = o.compensation_enabled && !o.compensation_switched_on_s;
  int_param("TC_G_ENABLE", on_at_start ? 1 : 0);
  int_param("TC_A_ENABLE", on_at_start ? 1 : 0);
  ULogMessage(&out, 'P', KeyValue("float SENS_IMU_TEMP", Bytes<float>(0.0f)));
  // msg_id 2k: sensor_gyro instance imu k, 2k+1: its sensor_accel.
  for (std::size_t k = 0; k < imus.size(); ++k) {
    const auto multi = static_cast<char>(imus[k].imu);
    const auto id = static_cast<std::uint16_t>(2 * k);
    ULogMessage(&out, 'A', std::string(1, multi) + Bytes<std::uint16_t>(id) + "sensor_gyro");
    ULogMessage(&out, 'A', std::string(1, multi) + Bytes<std::uint16_t>(id + 1) + "sensor_accel");
  }
  {
    std::string l;
    l.push_back('6');  // info
    Append<std::uint64_t>(&l, Micros(t0));
    l.append("thermocal simulate: chamber run");
    ULogMessage(&out, 'L', l);
  }
  bool switched = !o.compensation_switched_on_s;
  std::size_t n = 0;
  for (const SampleRef& s : TimeOrder(imus)) {
    if (!switched && s.t_s >= *o.compensation_switched_on_s) {
      int_param("TC_G_ENABLE", 1);
      int_param("TC_A_ENABLE", 1);
      switched = true;
    }
    const FlightLogImu& m = imus[s.imu];
    const ChamberLog& log = *m.log;
    const std::size_t r = s.row;
    const std::uint64_t us = Micros(s.t_s);
    const auto T = static_cast<float>(log[Column::kSensorTemp][r]);
    const float g[3] = {static_cast<float>(log[Column::kGyroX][r]),
                        static_cast<float>(log[Column::kGyroY][r]),
                        static_cast<float>(log[Column::kGyroZ][r])};
    const auto id = static_cast<std::uint16_t>(2 * s.imu);
    ULogSample(&out, id, false, us, m.gyro_device_id, g, T);
    if (r % static_cast<std::size_t>(o.accel_every) == 0) {
      const float a[3] = {static_cast<float>(log[Column::kAccelX][r]),
                          static_cast<float>(log[Column::kAccelY][r]),
                          static_cast<float>(log[Column::kAccelZ][r])};
      ULogSample(&out, id + 1, true, us, m.accel_device_id, a, T);
    }
    if (++n % 1000 == 0) ULogMessage(&out, 'S', std::string("\x2F\x73\x13\x20\x25\x0C\xBB\x12", 8));
  }
  return out;
}

namespace {

// ---- DataFlash ----

void Fixed(std::string* out, std::string_view s, std::size_t n) {
  std::string f(n, '\0');
  std::memcpy(f.data(), s.data(), std::min(n, s.size()));
  out->append(f);
}

void Header(std::string* out, std::uint8_t type) {
  out->push_back(static_cast<char>(0xA3));
  out->push_back(static_cast<char>(0x95));
  out->push_back(static_cast<char>(type));
}

void Fmt(std::string* out, std::uint8_t type, std::uint8_t length, std::string_view name,
         std::string_view format, std::string_view labels) {
  Header(out, 128);
  out->push_back(static_cast<char>(type));
  out->push_back(static_cast<char>(length));
  Fixed(out, name, 4);
  Fixed(out, format, 16);
  Fixed(out, labels, 64);
}

constexpr std::uint8_t kParm = 64, kUnit = 177, kMult = 178, kFmtu = 179, kImu = 163;

void Parm(std::string* out, std::string_view name, float value, std::uint64_t t_us = 0) {
  Header(out, kParm);
  Append<std::uint64_t>(out, t_us);
  Fixed(out, name, 16);
  Append<float>(out, value);
  Append<float>(out, value);  // Default
}

}  // namespace

std::string WriteDataFlash(const ChamberLog& log, const FlightLogWriteOptions& o) {
  return WriteDataFlash(OneImu(log, o), o);
}

std::string WriteDataFlash(const std::vector<FlightLogImu>& imus, const FlightLogWriteOptions& o) {
  CheckImus(imus, "WriteDataFlash");
  std::string out;
  Fmt(&out, 128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
  Fmt(&out, kParm, 35, "PARM", "QNff", "TimeUS,Name,Value,Default");
  Fmt(&out, kUnit, 76, "UNIT", "QbZ", "TimeUS,Id,Label");
  Fmt(&out, kMult, 20, "MULT", "Qbd", "TimeUS,Id,Mult");
  Fmt(&out, kFmtu, 44, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds");
  Fmt(&out, kImu, 54, "IMU", "QBffffffIIfBBHH",
      "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz");
  const std::pair<char, std::string_view> units[] = {
      {'s', "s"},    {'#', "instance"}, {'E', "rad/s"}, {'o', "m/s/s"},
      {'O', "degC"}, {'-', ""},         {'z', "Hz"}};
  for (const auto& [id, label] : units) {
    Header(&out, kUnit);
    Append<std::uint64_t>(&out, 0);
    out.push_back(id);
    Fixed(&out, label, 64);
  }
  const std::pair<char, double> mults[] = {{'F', 1e-6}, {'0', 1.0}, {'-', 0.0}};
  for (const auto& [id, m] : mults) {
    Header(&out, kMult);
    Append<std::uint64_t>(&out, 0);
    out.push_back(id);
    Append<double>(&out, m);
  }
  Header(&out, kFmtu);
  Append<std::uint64_t>(&out, 0);
  out.push_back(static_cast<char>(kImu));
  Fixed(&out, "s#EEEooo--O--zz", 16);
  Fixed(&out, "F-000000--0----", 16);
  // ArduPilot numbers the second IMU's parameters 2: INS_GYR2_ID, INS_TCAL2_ENABLE.
  const bool on_at_start = o.compensation_enabled && !o.compensation_switched_on_s;
  auto suffix = [](int imu) { return imu == 0 ? std::string() : std::to_string(imu + 1); };
  for (const FlightLogImu& m : imus) {
    Parm(&out, "INS_GYR" + suffix(m.imu) + "_ID", static_cast<float>(m.gyro_device_id));
    Parm(&out, "INS_ACC" + suffix(m.imu) + "_ID", static_cast<float>(m.accel_device_id));
    Parm(&out, fmt::format("INS_TCAL{}_ENABLE", m.imu + 1), on_at_start ? 1.0f : 0.0f);
  }
  auto rate = [](const ChamberLog& log) {
    return log.rows() > 1 ? (log.rows() - 1) / (log.time().back() - log.time().front()) : 1.0;
  };
  bool switched = !o.compensation_switched_on_s;
  for (const SampleRef& s : TimeOrder(imus)) {
    const FlightLogImu& m = imus[s.imu];
    const ChamberLog& log = *m.log;
    const std::size_t r = s.row;
    const std::uint64_t us = Micros(s.t_s);
    if (!switched && s.t_s >= *o.compensation_switched_on_s) {
      for (const FlightLogImu& k : imus)
        Parm(&out, fmt::format("INS_TCAL{}_ENABLE", k.imu + 1), 1.0f, us);
      switched = true;
    }
    Header(&out, kImu);
    Append<std::uint64_t>(&out, us);
    out.push_back(static_cast<char>(m.imu));
    for (int c = 0; c < kNumSensorChannels; ++c)
      Append<float>(&out, static_cast<float>(log[SensorChannel(c)][r]));
    Append<std::uint32_t>(&out, 0);
    Append<std::uint32_t>(&out, 0);
    Append<float>(&out, static_cast<float>(log[Column::kSensorTemp][r]));
    out.push_back(1);
    out.push_back(1);
    const auto hz = static_cast<std::uint16_t>(std::lround(rate(log)));
    Append<std::uint16_t>(&out, hz);
    Append<std::uint16_t>(&out, hz);
  }
  return out;
}

}  // namespace thermocal::chamber
