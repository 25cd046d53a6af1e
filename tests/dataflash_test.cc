// The ArduPilot DataFlash reader (chamber/dataflash.h) and its conversion to chamber logs: the
// first 80 kB of a real log (../shared/real-data/ardupilot-dataflash: formats, units, parameters,
// two IMU instances, temperatures, message counts cross-checked by an independent scan, the cut
// at the end read up to the cut), a written log read back exactly, and cut or damaged files.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "chamber/dataflash.h"
#include "chamber/flight_log.h"
#include "chamber/flight_log_writer.h"
#include "chamber/input_error.h"
#include "chamber/reader.h"
#include "cli_test_util.h"

namespace thermocal::chamber {
namespace {

using namespace std::string_literals;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

const std::string kReal =
    THERMOCAL_SOURCE_DIR "/../shared/real-data/ardupilot-dataflash/backend_log_80k.bin";

// Independent of the reader: message lengths from the FMT messages only, IMU messages counted
// per instance byte (the field after TimeUS).
struct Scan {
  std::map<int, std::size_t> imu_per_instance;
  std::size_t messages = 0, end = 0;
};
Scan ScanLog(const std::string& b) {
  Scan s;
  std::map<int, std::pair<int, std::string>> fmt;  // type -> length, name
  std::size_t pos = 0;
  while (pos + 3 <= b.size() && static_cast<unsigned char>(b[pos]) == 0xA3) {
    const int type = static_cast<unsigned char>(b[pos + 2]);
    if (type == 128)
      fmt[static_cast<unsigned char>(b[pos + 3])] = {static_cast<unsigned char>(b[pos + 4]),
                                                     std::string(b.data() + pos + 5, 3)};
    const int len = type == 128 ? 89 : fmt.at(type).first;
    if (pos + len > b.size()) break;
    if (type != 128 && fmt.at(type).second == "IMU")
      ++s.imu_per_instance[static_cast<unsigned char>(b[pos + 3 + 8])];
    ++s.messages;
    pos += static_cast<std::size_t>(len);
  }
  s.end = pos;
  return s;
}

TEST(DataFlashReal, FormatsParametersAndImus) {
  if (!std::filesystem::exists(kReal)) GTEST_SKIP() << kReal << " is absent";
  const std::string bytes = Slurp(kReal);
  const dataflash::File f = dataflash::Parse(bytes, kReal, {});
  const Scan scan = ScanLog(bytes);
  EXPECT_EQ(f.messages, scan.messages);
  EXPECT_EQ(f.skipped_bytes, 0u);
  const dataflash::Format* imu = f.Find("IMU");
  ASSERT_NE(imu, nullptr);
  EXPECT_EQ(imu->format, "QBffffffIIfBBHH");
  EXPECT_EQ(imu->length, 54u);
  EXPECT_EQ(imu->labels.at(10), "T");
  EXPECT_EQ(imu->messages, scan.imu_per_instance.at(0) + scan.imu_per_instance.at(1));
  ASSERT_EQ(imu->units.size(), imu->format.size());  // from FMTU
  EXPECT_EQ(f.units.at(imu->units[2]), "rad/s");
  EXPECT_EQ(f.units.at(imu->units[10]), "degC");
  EXPECT_EQ(f.Find("PARM")->format, "QNff");
  EXPECT_GT(f.parameters.size(), 500u);
  // The file is the first 80 kB of a log: either it ends on a message boundary or the reader
  // says where the last message was cut; the independent scan agrees.
  EXPECT_EQ(f.truncated, scan.end < bytes.size());
  if (f.truncated) {
    EXPECT_EQ(f.truncated_at, scan.end);
  }

  const std::vector<ImuInfo> imus = ListImus(kReal);
  ASSERT_EQ(imus.size(), 2u);
  EXPECT_EQ(imus[0].gyro_samples, scan.imu_per_instance.at(0));
  EXPECT_EQ(imus[1].gyro_samples, scan.imu_per_instance.at(1));
  EXPECT_EQ(imus[0].gyro_device_id, static_cast<std::uint32_t>(f.parameters.at("INS_GYR_ID")));
  EXPECT_EQ(imus[1].accel_device_id, static_cast<std::uint32_t>(f.parameters.at("INS_ACC2_ID")));

  EXPECT_THROW(ReadLog(kReal, ReadOptions{}), InputError);  // two IMUs, none picked
  ReadOptions o;
  o.flight_log.imu = 0;
  const ChamberLog log = ReadLog(kReal, o);
  EXPECT_EQ(log.rows(), scan.imu_per_instance.at(0));
  // First IMU 0 message (read with an independent script): GyrX 0.0053447, AccZ -9.76368,
  // T 37.3058 degC.
  EXPECT_NEAR(log[Column::kGyroX][0], 0.0053447, 1e-6);
  EXPECT_NEAR(log[Column::kAccelZ][0], -9.76368, 1e-4);
  EXPECT_NEAR(log[Column::kSensorTemp][0], 37.3058, 1e-3);
  EXPECT_EQ(log.report.flight_log->format, "ardupilot-dataflash");
  EXPECT_EQ(log.report.flight_log->window_s, 0.0);  // gyro and accel share the messages
  EXPECT_TRUE(log.metadata.count("param.INS_TCAL1_ENABLE") ||
              log.metadata.count("param.INS_GYR_ID"));
}

TEST(DataFlashReal, CutShorterStillReadsUpToTheCut) {
  if (!std::filesystem::exists(kReal)) GTEST_SKIP() << kReal << " is absent";
  const std::string bytes = Slurp(kReal);
  const Scan scan = ScanLog(bytes);
  TempDir dir("df-real");
  const std::string path = dir / "cut.bin";
  const std::size_t n = scan.end - 20;  // inside the last whole message
  std::ofstream(path, std::ios::binary) << bytes.substr(0, n);
  ReadOptions o;
  o.flight_log.imu = 1;
  const ChamberLog log = ReadLog(path, o);
  EXPECT_TRUE(log.report.flight_log->truncated);
  EXPECT_LT(log.report.flight_log->truncated_at, n);
  EXPECT_GE(log.report.flight_log->truncated_at + 89, n);
}

ChamberLog Synthetic(std::size_t rows) {
  ChamberLog log;
  for (std::size_t r = 0; r < rows; ++r) {
    log[Column::kTime].push_back(10.0 + 0.1 * static_cast<double>(r));
    log[Column::kSensorTemp].push_back(-5.0 + 0.03 * static_cast<double>(r));
    for (int c = 0; c < kNumSensorChannels; ++c)
      log[SensorChannel(c)].push_back(0.002 * (c + 1) - 0.1 * static_cast<double>(r % 3));
  }
  return log;
}

TEST(DataFlashWritten, ReadBackExactly) {
  TempDir dir("df");
  const ChamberLog in = Synthetic(50);
  FlightLogWriteOptions w;
  w.imu = 2;
  w.gyro_device_id = 12345;
  const std::string path = dir / "sim.log";  // detected by its magic, not its name
  std::ofstream(path, std::ios::binary) << WriteDataFlash(in, w);
  const dataflash::File f = dataflash::Parse(Slurp(path), path, {});
  EXPECT_EQ(f.units.at('O'), "degC");
  EXPECT_DOUBLE_EQ(f.multipliers.at('F'), 1e-6);
  const ChamberLog log = ReadLog(path, ReadOptions{});
  ASSERT_EQ(log.rows(), 50u);
  EXPECT_EQ(log.report.flight_log->imu, 2);
  EXPECT_EQ(log.report.flight_log->gyro_device_id, 12345u);  // INS_GYR3_ID for I = 2
  for (std::size_t r = 0; r < 50; ++r) {
    EXPECT_NEAR(log.time()[r], in.time()[r], 1e-9);
    for (int c = 0; c < kNumSensorChannels; ++c)
      EXPECT_EQ(log[SensorChannel(c)][r], static_cast<float>(in[SensorChannel(c)][r]));
    EXPECT_EQ(log[Column::kSensorTemp][r], static_cast<float>(in[Column::kSensorTemp][r]));
  }
  EXPECT_EQ(log.metadata.at("param.INS_GYR3_ID"), "12345");
  EXPECT_EQ(log.metadata.count("param.INS_GYR_ID"), 0u);
}

// Older ArduPilot logs name the IMUs' messages IMU, IMU2, IMU3 and have no instance field I.
// Built here byte by byte (not by the project's writer): FMT messages, a PARM with the third
// IMU's gyro id, then interleaved IMU / IMU3 samples.
void PutFmt(std::string* b, std::uint8_t type, std::uint8_t length, const std::string& name,
            const std::string& format, const std::string& labels) {
  *b += "\xA3\x95\x80"s;
  b->push_back(static_cast<char>(type));
  b->push_back(static_cast<char>(length));
  auto fixed = [b](const std::string& v, std::size_t n) {
    *b += v + std::string(n - v.size(), '\0');
  };
  fixed(name, 4);
  fixed(format, 16);
  fixed(labels, 64);
}
template <typename T>
void PutLe(std::string* b, T v) {
  char raw[sizeof(T)];
  std::memcpy(raw, &v, sizeof(T));
  b->append(raw, sizeof(T));
}

TEST(DataFlashWritten, OldStyleImuMessageNamesAreInstances) {
  std::string b;
  PutFmt(&b, 128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
  PutFmt(&b, 64, 31, "PARM", "QNf", "TimeUS,Name,Value");
  const std::string imu_format = "Qffffff", imu_labels = "TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ";
  const std::string with_t = imu_format + "f", labels_t = imu_labels + ",T";
  PutFmt(&b, 163, 3 + 8 + 7 * 4, "IMU", with_t, labels_t);
  PutFmt(&b, 165, 3 + 8 + 7 * 4, "IMU3", with_t, labels_t);
  b += "\xA3\x95\x40"s;
  PutLe<std::uint64_t>(&b, 0);
  b += "INS_GYR3_ID"s + std::string(5, '\0');
  PutLe<float>(&b, 4242.0f);
  for (int k = 0; k < 20; ++k) {
    for (const std::uint8_t type : {163, 165}) {
      b += "\xA3\x95"s;
      b.push_back(static_cast<char>(type));
      PutLe<std::uint64_t>(&b, 1000000u + 10000u * k);  // 100 Hz, from t = 1 s
      const float base = type == 163 ? 0.0f : 100.0f;
      for (int c = 0; c < 6; ++c) PutLe<float>(&b, base + static_cast<float>(c + k));
      PutLe<float>(&b, type == 163 ? 30.0f : 40.0f);  // T
    }
  }
  TempDir dir("df-old");
  const std::string path = dir / "old.bin";
  std::ofstream(path, std::ios::binary) << b;
  const std::vector<ImuInfo> imus = ListImus(path);
  ASSERT_EQ(imus.size(), 2u);
  EXPECT_EQ(imus[0].instance, 0);
  EXPECT_EQ(imus[1].instance, 2);  // IMU3 = instance 2
  ReadOptions o;
  o.flight_log.imu = 2;
  const ChamberLog log = ReadLog(path, o);
  ASSERT_EQ(log.rows(), 20u);
  EXPECT_NEAR(log.time()[3], 1.03, 1e-9);
  EXPECT_EQ(log[Column::kGyroX][3], 103.0f);
  EXPECT_EQ(log[Column::kAccelZ][3], 108.0f);
  EXPECT_EQ(log[Column::kSensorTemp][3], 40.0f);
  EXPECT_EQ(log.report.flight_log->gyro_device_id, 4242u);
}

TEST(DataFlashWritten, CutAndDamagedFiles) {
  TempDir dir("df-cut");
  const std::string full = WriteDataFlash(Synthetic(30));
  const std::string path = dir / "cut.bin";
  std::size_t truncated = 0, errors = 0;
  for (std::size_t n = 0; n < full.size(); n += 7) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << full.substr(0, n);
    try {
      const ChamberLog log = ReadLog(path, ReadOptions{});
      EXPECT_LE(log.rows(), 30u);
      if (log.report.flight_log->truncated) ++truncated;
    } catch (const InputError&) {
      ++errors;
    }
  }
  EXPECT_GT(truncated, 100u);
  EXPECT_GT(errors, 5u);
  // Garbage in the middle: skipped up to the next message and counted.
  std::string bad = full;
  const std::size_t at = full.size() - 10 * 54;  // over the header of the 10th-last message
  for (std::size_t i = 0; i < 30; ++i) bad[at + i] = 'x';
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bad;
  const ChamberLog log = ReadLog(path, ReadOptions{});
  EXPECT_GT(log.report.flight_log->skipped_bytes, 0u);
  EXPECT_EQ(log.rows(), 29u);
  for (std::size_t i = 0; i < full.size(); i += 13) {
    std::string b = full;
    b[i] = static_cast<char>(b[i] ^ 0x33);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << b;
    try {
      ReadLog(path, ReadOptions{});
    } catch (const InputError&) {
    }
  }
}

}  // namespace
}  // namespace thermocal::chamber
