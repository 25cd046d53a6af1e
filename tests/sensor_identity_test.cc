// The sensor a model belongs to (src/sensor_identity.h): read from a log's metadata, combined
// over logs, kept in model.json, written by export (PX4 TC_G<n>_ID / TC_A<n>_ID and n, ArduPilot
// INS_TCAL<n>), and the warning for data recorded with the firmware's compensation on. The CLI
// tests use simulated flight logs written with known device ids and instances (issue 13 item 3).
#include "sensor_identity.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "chamber/flight_log_writer.h"
#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/simulator.h"
#include "cli_test_util.h"
#include "model_io.h"
#include "profile_test_util.h"

namespace thermocal::cli {
namespace {

using chamber::ChamberLog;
using thermocal::testing::RunThermocal;
using thermocal::testing::Slurp;
using thermocal::testing::TempDir;

ChamberLog WithMetadata(std::map<std::string, std::string> m, const std::string& path = "a.csv") {
  ChamberLog log;
  log.report.path = path;
  log.metadata = std::move(m);
  return log;
}

TEST(SensorIdentity, FromMetadata) {
  const SensorIdentity id = SensorIdentityFromLog(WithMetadata({{"source_format", "px4-ulog"},
                                                                {"imu_instance", "1"},
                                                                {"accel_instance", "2"},
                                                                {"gyro_device_id", "2424842"},
                                                                {"accel_device_id", "0x2f0022"}}));
  EXPECT_EQ(id.source_format, "px4-ulog");
  EXPECT_EQ(id.imu_instance, 1);
  EXPECT_EQ(id.accel_instance, 2);
  EXPECT_EQ(id.gyro_device_id, 2424842u);
  EXPECT_EQ(id.accel_device_id, 0x2F0022u);
  EXPECT_TRUE(id.compensation_on.empty());
  // Without an accelerometer instance, the accelerometer is the IMU's; id 0 means unknown.
  const SensorIdentity b =
      SensorIdentityFromLog(WithMetadata({{"imu_instance", "3"}, {"gyro_device_id", "0"}}));
  EXPECT_EQ(b.accel_instance, 3);
  EXPECT_FALSE(b.gyro_device_id.has_value());
  EXPECT_TRUE(SensorIdentityFromLog(WithMetadata({{"operator", "J"}})).Empty());
}

TEST(SensorIdentity, MalformedValuesNameTheKey) {
  for (const auto& [k, v] : std::map<std::string, std::string>{{"gyro_device_id", "abc"},
                                                               {"accel_device_id", "4294967296"},
                                                               {"imu_instance", "256"},
                                                               {"imu_instance", "-1"}}) {
    try {
      (void)SensorIdentityFromLog(WithMetadata({{k, v}}));
      ADD_FAILURE() << k << " = " << v << " accepted";
    } catch (const chamber::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("a.csv"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(k), std::string::npos) << e.what();
    }
  }
}

TEST(SensorIdentity, CompensationOnIsFoundForEachFlightStack) {
  auto on = [](std::map<std::string, std::string> m) {
    return SensorIdentityFromLog(WithMetadata(std::move(m))).compensation_on;
  };
  EXPECT_EQ(on({{"param.TC_G_ENABLE", "1"}, {"param.TC_A_ENABLE", "0"}}),
            std::vector<std::string>{"TC_G_ENABLE = 1"});
  EXPECT_EQ(on({{"param.TC_G_ENABLE", "1"}, {"param.TC_A_ENABLE", "1"}}).size(), 2u);
  // ArduPilot: the IMU read decides which INS_TCALn counts; 2 (learn) does not compensate.
  EXPECT_EQ(on({{"imu_instance", "1"}, {"param.INS_TCAL2_ENABLE", "1"}}),
            std::vector<std::string>{"INS_TCAL2_ENABLE = 1"});
  EXPECT_TRUE(on({{"imu_instance", "0"}, {"param.INS_TCAL2_ENABLE", "1"}}).empty());
  EXPECT_TRUE(on({{"param.INS_TCAL1_ENABLE", "2"}}).empty());
  EXPECT_TRUE(on({{"param.TC_G_ENABLE", "0"}}).empty());
  const SensorIdentity id = SensorIdentityFromLog(WithMetadata({{"param.TC_A_ENABLE", "1"}}));
  const std::string w = DoubleCompensationWarning(id, "run.ulg");
  EXPECT_NE(w.find("run.ulg"), std::string::npos);
  EXPECT_NE(w.find("TC_A_ENABLE = 1"), std::string::npos);
  EXPECT_NE(w.find("already compensated"), std::string::npos);
  EXPECT_EQ(DoubleCompensationWarning(SensorIdentity{}, "x"), "");
}

TEST(SensorIdentity, LogsOfOneFitMustAgree) {
  const ChamberLog a = WithMetadata({{"gyro_device_id", "5"}, {"param.TC_G_ENABLE", "1"}}, "a");
  const ChamberLog b = WithMetadata({{"gyro_device_id", "5"}, {"param.TC_A_ENABLE", "1"}}, "b");
  const ChamberLog c = WithMetadata({{"gyro_device_id", "6"}}, "c");
  const SensorIdentity ab = CombineIdentities({&a, &b});
  EXPECT_EQ(ab.gyro_device_id, 5u);
  EXPECT_EQ(ab.compensation_on.size(), 2u);  // the union
  try {
    (void)CombineIdentities({&a, &c});
    ADD_FAILURE() << "different device ids combined";
  } catch (const chamber::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("gyro device id (6) differs from that of a (5)"), std::string::npos) << m;
  }
}

TEST(SensorIdentity, JsonRoundTrip) {
  SensorIdentity id;
  id.source_format = "ardupilot-dataflash";
  id.imu_instance = 2;
  id.accel_instance = 2;
  id.gyro_device_id = 4294967295u;  // the largest 32-bit id survives
  id.compensation_on = {"INS_TCAL3_ENABLE = 1"};
  const chamber::JsonDocument doc = chamber::JsonDocument::Parse(ToJson(id).dump(), "sensor.json");
  const SensorIdentity back = SensorIdentityFromJson(doc.Root());
  EXPECT_EQ(ToJson(back), ToJson(id));
  EXPECT_FALSE(back.accel_device_id.has_value());
  const chamber::JsonDocument bad =
      chamber::JsonDocument::Parse(R"({"imu_instance": 300})", "sensor.json");
  EXPECT_THROW((void)SensorIdentityFromJson(bad.Root()), chamber::InputError);
}

// --- Through the binary: simulated flight logs with known ids and instances. ---------------

chamber::SimulationResult SimulatedRun() {
  chamber::SensorDescription s;
  s.name = "id-test";
  for (int c = 0; c < 6; ++c) {
    chamber::ChannelSpec ch;
    ch.reference_c = 25;
    ch.offset_coefficients = {c < 3 ? 1e-3 * (c + 1) : 9.80665 * (c == 5) + 0.01 * c,
                              c < 3 ? 4e-5 : 2e-4};
    ch.noise_sigma = c < 3 ? 1e-3 : 5e-3;
    s.channels[c] = ch;
  }
  // 0 degC for 10 min, to 50 degC at 1 degC/min, 10 min there.
  const chamber::Profile p = thermocal::testing::ProfileFromSteps(0, {{10, 0}, {50, 1.0}, {10, 0}});
  chamber::SimulationOptions o;
  o.rate_hz = 0.5;
  o.seed = 4;
  return chamber::Simulate(p, s, o);
}

// The parameters of a QGroundControl file ("1 1 NAME VALUE TYPE") or a .parm ("NAME,VALUE").
std::map<std::string, std::string> Params(const std::string& text) {
  std::map<std::string, std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream f(line);
    if (line.find(',') != std::string::npos) {
      const auto comma = line.find(',');
      out[line.substr(0, comma)] = line.substr(comma + 1);
    } else {
      std::string a, b, name, value;
      f >> a >> b >> name >> value;
      out[name] = value;
    }
  }
  return out;
}

TEST(SensorIdentityCli, Px4ExportTakesTheLogsIdsAndInstances) {
  TempDir dir("identity-px4");
  chamber::FlightLogWriteOptions w;
  w.imu = 2;
  w.gyro_device_id = 2424842;   // 0x25000a
  w.accel_device_id = 3670050;  // 0x380022: another chip
  std::ofstream(dir / "run.ulg", std::ios::binary) << chamber::WriteULog(SimulatedRun().log, w);
  const auto fit = RunThermocal("fit " + (dir / "run.ulg") + " --out " + (dir / "m.json"), dir);
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const ModelFile m = ReadModelFile(dir / "m.json");
  ASSERT_TRUE(m.sensor.has_value());
  EXPECT_EQ(m.sensor->source_format, "px4-ulog");
  EXPECT_EQ(m.sensor->imu_instance, 2);
  EXPECT_EQ(m.sensor->gyro_device_id, 2424842u);
  EXPECT_EQ(m.sensor->accel_device_id, 3670050u);
  EXPECT_TRUE(m.sensor->compensation_on.empty());
  EXPECT_EQ(fit.err.find("already compensated"), std::string::npos) << fit.err;

  const auto ex = RunThermocal(
      "export " + (dir / "m.json") + " --format px4 --out " + (dir / "tc.params"), dir);
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  auto p = Params(Slurp(dir / "tc.params"));
  EXPECT_EQ(p["TC_G2_ID"], "2424842");
  EXPECT_EQ(p["TC_A2_ID"], "3670050");
  EXPECT_EQ(p.count("TC_G0_ID"), 0u);
  EXPECT_EQ(ex.err.find("ID = 0"), std::string::npos) << ex.err;
  EXPECT_NE(ex.out.find("from the model's log"), std::string::npos) << ex.out;

  // The options still override.
  const auto over =
      RunThermocal("export " + (dir / "m.json") +
                       " --format px4 --instance 0 --gyro-device-id 7 --out " + (dir / "o.params"),
                   dir);
  ASSERT_EQ(over.exit_code, 0) << over.err;
  p = Params(Slurp(dir / "o.params"));
  EXPECT_EQ(p["TC_G0_ID"], "7");
  EXPECT_EQ(p["TC_A0_ID"], "3670050");
}

TEST(SensorIdentityCli, ArduPilotExportUsesTheImuInstance) {
  TempDir dir("identity-ap");
  chamber::FlightLogWriteOptions w;
  w.imu = 1;
  std::ofstream(dir / "run.bin", std::ios::binary)
      << chamber::WriteDataFlash(SimulatedRun().log, w);
  ASSERT_EQ(RunThermocal("fit " + (dir / "run.bin") + " --out " + (dir / "m.json"), dir).exit_code,
            0);
  const auto ex = RunThermocal(
      "export " + (dir / "m.json") + " --format ardupilot --out " + (dir / "t.parm"), dir);
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  const auto p = Params(Slurp(dir / "t.parm"));
  EXPECT_EQ(p.count("INS_TCAL2_ENABLE"), 1u);
  EXPECT_EQ(p.count("INS_TCAL1_ENABLE"), 0u);
  // An IMU instance beyond the firmware's slots is refused, naming the model.
  ModelFile m = ReadModelFile(dir / "m.json");
  m.sensor->imu_instance = 5;
  WriteModelFile(dir / "m5.json", m);
  const auto far = RunThermocal(
      "export " + (dir / "m5.json") + " --format ardupilot --out " + (dir / "f.parm"), dir);
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_NE(far.err.find("INS_TCALn instances are 1..3"), std::string::npos) << far.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "f.parm"));
}

TEST(SensorIdentityCli, CompensatedLogsAreWarnedAboutEverywhere) {
  TempDir dir("identity-twice");
  chamber::FlightLogWriteOptions w;
  w.compensation_enabled = true;
  const chamber::SimulationResult sim = SimulatedRun();
  std::ofstream(dir / "run.ulg", std::ios::binary) << chamber::WriteULog(sim.log, w);
  std::ofstream(dir / "run.bin", std::ios::binary) << chamber::WriteDataFlash(sim.log, w);
  for (const std::string name : {"run.ulg", "run.bin"}) {
    const auto check = RunThermocal("check " + (dir / name) + " --json", dir);
    ASSERT_EQ(check.exit_code, 0) << check.err;
    EXPECT_NE(check.err.find("already compensated"), std::string::npos) << check.err;
    const auto j = nlohmann::json::parse(check.out);
    const auto& log = j.at("logs").at(0);
    EXPECT_FALSE(log.at("sensor").at("compensation_on").empty()) << log.at("metadata").dump();
    const auto fit = RunThermocal("fit " + (dir / name) + " --out " + (dir / "m.json"), dir);
    ASSERT_EQ(fit.exit_code, 0) << fit.err;
    EXPECT_NE(fit.err.find("already compensated"), std::string::npos) << fit.err;
    const ModelFile m = ReadModelFile(dir / "m.json");
    ASSERT_TRUE(m.sensor.has_value());
    const std::vector<std::string> want =
        name == "run.ulg" ? std::vector<std::string>{"TC_G_ENABLE = 1", "TC_A_ENABLE = 1"}
                          : std::vector<std::string>{"INS_TCAL1_ENABLE = 1"};
    EXPECT_EQ(m.sensor->compensation_on, want);
    const auto ex = RunThermocal(
        "export " + (dir / "m.json") + " --format px4 --out " + (dir / "t.params"), dir);
    EXPECT_EQ(ex.exit_code, 0) << ex.err;
    EXPECT_NE(ex.err.find("already compensated"), std::string::npos) << ex.err;
  }
}

// Compensation switched on in the middle of the run (a ULog 'P' in the data section, a later
// DataFlash PARM): the log starts with the parameters at 0, so only the change shows it. check
// lists the change with its time and warns; the model keeps it in sensor.compensation_on.
TEST(SensorIdentityCli, CompensationSwitchedOnMidLogIsWarnedAbout) {
  TempDir dir("identity-midlog");
  const chamber::SimulationResult sim = SimulatedRun();
  chamber::FlightLogWriteOptions w;
  w.compensation_switched_on_s = 1200.0;  // the run is 70 min long: 20 min in
  w.imu = 1;
  std::ofstream(dir / "run.ulg", std::ios::binary) << chamber::WriteULog(sim.log, w);
  std::ofstream(dir / "run.bin", std::ios::binary) << chamber::WriteDataFlash(sim.log, w);
  for (const std::string name : {"run.ulg", "run.bin"}) {
    const bool ulog = name == "run.ulg";
    const std::string param = ulog ? "TC_G_ENABLE" : "INS_TCAL2_ENABLE";
    const auto text = RunThermocal("check " + (dir / name), dir);
    ASSERT_EQ(text.exit_code, 0) << text.err;
    // DataFlash's PARM carries its time; ULog's 'P' does not, and takes that of the data message
    // before it (the 0.5 Hz sample at 1198 s).
    const std::string at = ulog ? "1 at t = 1198.0 s" : "1 at t = 1200.0 s";
    EXPECT_NE(text.out.find("param_change." + param + ": " + at), std::string::npos) << text.out;
    EXPECT_NE(text.err.find(param + " switched to " + at), std::string::npos) << text.err;
    EXPECT_NE(text.err.find("already compensated"), std::string::npos) << text.err;
    const auto check = RunThermocal("check " + (dir / name) + " --json", dir);
    ASSERT_EQ(check.exit_code, 0) << check.err;
    const auto log = nlohmann::json::parse(check.out).at("logs").at(0);
    EXPECT_EQ(log.at("metadata").at("param." + param), "0");  // off at the start
    const std::vector<std::string> want =
        ulog ? std::vector<std::string>{"TC_G_ENABLE switched to 1 at t = 1198.0 s",
                                        "TC_A_ENABLE switched to 1 at t = 1198.0 s"}
             : std::vector<std::string>{"INS_TCAL2_ENABLE switched to 1 at t = 1200.0 s"};
    EXPECT_EQ(log.at("sensor").at("compensation_on").get<std::vector<std::string>>(), want);
  }
  // Without the switch nothing is reported.
  std::ofstream(dir / "off.ulg", std::ios::binary) << chamber::WriteULog(sim.log);
  const auto off = RunThermocal("check " + (dir / "off.ulg"), dir);
  ASSERT_EQ(off.exit_code, 0) << off.err;
  EXPECT_EQ(off.out.find("param_change."), std::string::npos) << off.out;
  EXPECT_EQ(off.err.find("already compensated"), std::string::npos) << off.err;
}

TEST(SensorIdentityCli, ARealPx4LogWithTheCompensationOff) {
  const std::string real =
      THERMOCAL_SOURCE_DIR "/../shared/real-data/px4-ulog/sample_log_small.ulg";
  if (!std::filesystem::exists(real)) GTEST_SKIP() << real << " is absent";
  TempDir dir("identity-real");
  const auto check = RunThermocal("check " + real + " --imu 0 --json", dir);
  ASSERT_EQ(check.exit_code, 0) << check.err;
  const auto log = nlohmann::json::parse(check.out).at("logs").at(0);
  // The log's own parameters: TC_G_ENABLE = TC_A_ENABLE = 0, so no warning; device ids as the
  // log has them (0x25000a for IMU 0's gyro and accel: one chip).
  EXPECT_EQ(log.at("metadata").at("param.TC_G_ENABLE"), "0");
  EXPECT_TRUE(log.at("sensor").at("compensation_on").empty());
  EXPECT_EQ(log.at("sensor").at("gyro_device_id"), 2424842);
  EXPECT_EQ(log.at("sensor").at("accel_device_id"), 2424842);
  EXPECT_EQ(log.at("double_compensation_warning"), "");
  EXPECT_EQ(check.err.find("already compensated"), std::string::npos) << check.err;
}

TEST(SensorIdentityCli, CsvMetadataCarriesTheIds) {
  TempDir dir("identity-csv");
  const chamber::SimulationResult sim = SimulatedRun();
  std::ostringstream csv;
  csv << "# gyro_device_id: 0x25000a\n# imu_instance: 1\n"
      << "time_s,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n";
  for (std::size_t r = 0; r < sim.log.rows(); ++r)
    csv << sim.log.time()[r] << ',' << sim.log[chamber::Column::kSensorTemp][r] << ','
        << sim.log[chamber::Column::kGyroX][r] << ',' << sim.log[chamber::Column::kGyroY][r] << ','
        << sim.log[chamber::Column::kGyroZ][r] << '\n';
  std::ofstream(dir / "run.csv") << csv.str();
  ASSERT_EQ(RunThermocal("fit " + (dir / "run.csv") + " --out " + (dir / "m.json"), dir).exit_code,
            0);
  const auto ex =
      RunThermocal("export " + (dir / "m.json") + " --format px4 --out " + (dir / "t.params"), dir);
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  EXPECT_EQ(Params(Slurp(dir / "t.params"))["TC_G1_ID"], std::to_string(0x25000a));
}

// A bad id in a CSV log's metadata is named at its line and column (the value's first byte).
TEST(SensorIdentityCli, AMalformedIdInCsvMetadataNamesItsLineAndColumn) {
  TempDir dir("identity-bad-id");
  std::ofstream(dir / "run.csv") << "# unit: 7\n# gyro_device_id: 0xZZ\n"
                                    "time_s,sensor_temp_c,gyro_x_rad_s\n0,25,0.001\n1,25,0.001\n";
  const auto r = RunThermocal("check " + (dir / "run.csv"), dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("run.csv:2:19: metadata gyro_device_id = '0xZZ': not a device id"),
            std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace thermocal::cli
