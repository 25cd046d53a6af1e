// Bad JSON files, document by document (issue 9, items 12, 14, 15; the catalogue in
// docs/reliability.md "Bad JSON files"): a number out of the range of a double, integers that
// would wrap, counts that would underflow, decimation blocks that would overflow a cast, in a
// column map, model.json, lag.json, a spec, a profile and a sensor description. Each is one
// InputError naming the file, the line:column and the JSON pointer; nothing else escapes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "chamber/column_map.h"
#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/profile.h"
#include "chamber/simulator.h"
#include "lag_io.h"
#include "model_io.h"
#include "validate.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::InputError;

class JsonDocuments : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("thermocal_json_documents_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string p = (dir_ / name).string();
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  /// `read(path)` must throw one InputError at line:column whose message has `what`.
  void Expect(const std::function<void()>& read, std::size_t line, std::size_t column,
              const std::string& what) {
    try {
      read();
      ADD_FAILURE() << "no error; expected: " << what;
    } catch (const InputError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(e.column(), column) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
          << "expected '" << what << "' in: " << e.what();
    }
  }
  fs::path dir_;
};

/// A small valid model.json (one channel, poly2), pretty-printed: one field per line.
std::string ModelText() {
  ModelFile m;
  m.provenance = {"test",
                  "thermocal fit a.csv",
                  "2026-01-01T00:00:00Z",
                  {{"a.csv", std::string(64, '0'), 100, 0, 100, 0}}};
  ChannelModel c;
  c.channel = chamber::Column::kGyroX;
  models::OffsetTerms t;
  t.poly_order = 2;
  c.model = models::OffsetModel(t, {-40.0, 85.0}, 0.0);
  c.model.set_parameters({1e-3, 2e-4, 3e-5});
  c.candidates.push_back({t, 1e-4, true, ""});
  c.segments.push_back({0, 0, models::Branch::kHeating, 100, 1e-4});
  m.channels.push_back(c);
  return chamber::DumpJson(ToJson(m), 2);
}

/// Replaces the first `from` in `text` by `to` (the test fails when it is not there).
std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

/// Replaces the last `from` in `text` by `to`.
std::string ReplaceLast(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.rfind(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

/// 1-based line of the first `needle` in `text`.
std::size_t LineOf(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + at, '\n'));
}

TEST_F(JsonDocuments, ModelFile) {
  const std::string good = ModelText();
  EXPECT_NO_THROW(ReadModelFile(Write("good.json", good)));
  const auto read = [&](const std::string& text) {
    return [this, text] { ReadModelFile(Write("model.json", text)); };
  };
  // 1e309: the library's out_of_range.406, here an InputError at the number.
  std::string bad = Replace(good, "\"window_s\": 300.0", "\"window_s\": 1e309");
  Expect(read(bad), LineOf(bad, "1e309"), 17,
         "not valid JSON (a thermocal model file): number '1e309' is out of the range of a "
         "double");
  // poly_order 4294967300 was read as 4 (the channel's terms: the last "poly_order").
  bad = ReplaceLast(good, "\"poly_order\": 2", "\"poly_order\": 4294967300");
  Expect(read(bad), LineOf(bad, "4294967300"), 23,
         "/channels/gyro_x_rad_s/terms/poly_order: 4294967300 is out of range");
  // version 4294967297 was read as 1 (the low 32 bits).
  bad = Replace(good, "\"version\": 2", "\"version\": 4294967297");
  Expect(read(bad), LineOf(bad, "4294967297"), 14, "/version: unsupported version 4294967297");
  bad = Replace(good, "\"observations\": 0", "\"observations\": -1");
  Expect(read(bad), LineOf(bad, "-1"), 25,
         "/channels/gyro_x_rad_s/metrics/observations: -1 is out of range [0, "
         "9223372036854775807]");
  bad = Replace(good, "\"temperature_source\": \"sensor\"", "\"temperature_source\": \"die\"");
  Expect(read(bad), LineOf(bad, "\"die\""), 29,
         "expected one of \"sensor\", \"case\", \"chamber\", \"lag\", got \"die\"");
  // The fit's loss and weighting and a segment's kind: names of their enums, as fit writes them.
  const auto column_of = [](const std::string& text, const std::string& needle) {
    const auto at = text.find(needle);
    return at - text.rfind('\n', at);
  };
  bad = Replace(good, "\"loss\": \"none\"", "\"loss\": \"l2\"");
  Expect(read(bad), LineOf(bad, "\"l2\""), column_of(bad, "\"l2\""),
         "/channels/gyro_x_rad_s/fit/loss: unknown loss \"l2\" (expected none, huber or cauchy)");
  bad = Replace(good, "\"weighting\": \"temperature\"", "\"weighting\": \"equal\"");
  Expect(read(bad), LineOf(bad, "\"equal\""), column_of(bad, "\"equal\""),
         "/channels/gyro_x_rad_s/fit/weighting: unknown weighting \"equal\" (expected "
         "temperature or time)");
  bad = Replace(good, "\"kind\": \"heating\"", "\"kind\": \"ramp\"");
  Expect(read(bad), LineOf(bad, "\"ramp\""), column_of(bad, "\"ramp\""),
         "/channels/gyro_x_rad_s/metrics/segments/0/kind: unknown segment kind \"ramp\" (expected "
         "heating, cooling or soak)");
  // A 20 MiB file is not read (a wrong argument, not a model).
  const std::string big = Write("big.json", "");
  fs::resize_file(big, 20 << 20);
  Expect([&] { ReadModelFile(big); }, 0, 0, "larger than 16 MiB, the limit for a thermocal model");
}

TEST_F(JsonDocuments, LagFile) {
  LagDocument d;
  d.model.tau_s = {100.0};
  d.names = {"tau_0_s", "self_heating_c"};
  d.values = {100.0, 0.5};
  d.std_errors = {1.0, 0.01};
  d.covariance = {{1.0, 0.0}, {0.0, 1e-4}};
  LagLogRecord r;
  r.path = "a.csv";
  r.rows = 1000;
  r.blocks = 100;
  d.logs.push_back(r);
  const std::string good = chamber::DumpJson(ToJson(d), 2);
  EXPECT_NO_THROW(ReadLagFile(Write("good.json", good)));
  const auto read = [&](const std::string& text) {
    return [this, text] { ReadLagFile(Write("lag.json", text)); };
  };
  // rows -1 was SIZE_MAX.
  std::string bad = Replace(good, "\"rows\": 1000", "\"rows\": -1");
  Expect(read(bad), LineOf(bad, "\"rows\": -1"), 17, "/metrics/logs/0/rows: -1 is out of range");
  // block_s 1e-300 overflowed the float-to-integer cast of the decimation (lag_fit.cc:121).
  bad = Replace(good, "\"block_s\": 10.0", "\"block_s\": 1e-300");
  Expect(read(bad), LineOf(bad, "1e-300"), 16,
         "/decimation/block_s: must be 0 (no decimation) or in [0.001, 86400] s, got 1e-300");
  bad = Replace(good, "\"self_heating_c\": 0.0", "\"self_heating_c\": -1e999");
  Expect(read(bad), LineOf(bad, "-1e999"), 23, "number '-1e999' is out of the range of a double");
  // The fit refuses the same block length as an option (lag --decimate-s 1e-300).
  models::LagFitOptions o;
  o.decimate_s = 1e-300;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("decimate_s = 1e-300 must be 0 (none) or in [0.001, 86400] s"),
            std::string::npos)
      << why;
}

// model.json's embedded lag block is a lag document, read and checked with the model file (it
// was kept as raw JSON and parsed only when compensate or validate predicted from it).
TEST_F(JsonDocuments, ModelFileEmbeddedLag) {
  LagDocument d;
  d.model.tau_s = {250.0};
  d.model.self_heating_c = 0.25;
  d.names = {"tau_0_s", "self_heating_c"};
  d.values = {250.0, 0.25};
  d.std_errors = {2.0, 0.01};
  d.covariance = {{4.0, 0.0}, {0.0, 1e-4}};
  ModelFile m = ReadModelFile(Write("plain.json", ModelText()));
  m.lag = LagReference{"lag.json", std::string(64, 'a'), d};
  m.channels.at(0).temperature_source = TemperatureSource::kLag;
  const std::string good = chamber::DumpJson(ToJson(m), 2);
  const ModelFile back = ReadModelFile(Write("good.json", good));
  ASSERT_TRUE(back.lag.has_value());
  EXPECT_EQ(back.lag->path, "lag.json");
  EXPECT_EQ(back.lag->model.model.tau_s, std::vector<double>{250.0});
  EXPECT_EQ(back.lag->model.model.self_heating_c, 0.25);
  EXPECT_EQ(chamber::DumpJson(ToJson(back), 2), good);  // written back byte for byte
  const auto read = [&](const std::string& text) {
    return [this, text] { ReadModelFile(Write("model.json", text)); };
  };
  const std::string bad = Replace(good, "250.0\n", "-250.0\n");
  Expect(read(bad), LineOf(bad, "-250.0"), 11,
         "/lag/model/model/tau_s/0: time constant -250 must be > 0");
}

TEST_F(JsonDocuments, SpecColumnMapProfileSensor) {
  // A spec with version 4294967297 once gave "overall verdict: pass".
  Expect(
      [&] {
        ReadSpecFile(Write("s.json", R"({"format": "thermocal.spec", "version": 4294967297})"));
      },
      1, 41, "/version: unsupported version 4294967297");
  Expect(
      [&] {
        ReadSpecFile(Write("s.json",
                           "{\"format\": \"thermocal.spec\", \"version\": 1,\n"
                           " \"defaults\": {\"all\": {\"hysteresis_max\": 1e309}}}"));
      },
      2, 41, "number '1e309' is out of the range of a double");
  Expect(
      [&] {
        ReadSpecFile(Write("s.json", R"({"format": "thermocal.spec", "version": 1,
  "channels": {"gyro_x_rad_s": {"hysteresis": 1}}})"));
      },
      2, 47, "/channels/gyro_x_rad_s/hysteresis: unknown metric");
  // Column maps.
  Expect(
      [&] {
        chamber::LoadColumnMap(
            Write("m.json", R"({"version": 4294967297, "columns": {"sensor_temp_c": 0}})"));
      },
      1, 13, "/version: only version 1 is known, got 4294967297");
  Expect(
      [&] {
        chamber::LoadColumnMap(
            Write("m.json", R"({"rate_hz": 1e309, "columns": {"sensor_temp_c": 0}})"));
      },
      1, 13, "number '1e309' is out of the range of a double");
  Expect(
      [&] {
        chamber::LoadColumnMap(
            Write("m.json", R"({"skip_lines": -1, "columns": {"sensor_temp_c": 0}})"));
      },
      1, 16, "/skip_lines: -1 is out of range");
  Expect(
      [&] {
        chamber::LoadColumnMap(
            Write("m.json", R"({"columns": {"sensor_temp_c": 18446744073709551616}})"));
      },
      1, 31, "/columns/sensor_temp_c: expected a 0-based index (an integer >= 0)");
  // Profiles and sensor descriptions.
  const std::string prof = R"({"format": "thermocal.profile", "version": 1, "start_c": 20,
  "steps": [{"soak": 1e300}]})";
  Expect([&] { chamber::LoadProfile(Write("p.json", prof)); }, 2, 22,
         "/steps/0/soak: 1e+300 is out of range [0, 527040]");
  Expect(
      [&] {
        chamber::LoadProfile(Write("p.json", R"({"format": "thermocal.profile", "version": 1,
  "start_c": 20, "steps": [{"ramp": 30, "rate_c_per_min": 1e-300}]})"));
      },
      2, 59, "the ramp from 20 to 30 degC would last 1e+301 minutes");
  Expect(
      [&] {
        chamber::LoadSensor(Write("s.json", R"({"format": "thermocal.sensor", "version": 1,
  "thermal": {"case_tau_s": 1e309}, "thermometers": {"sensor": {}}, "channels": {"gyro_x_rad_s": {}}})"));
      },
      2, 29, "number '1e309' is out of the range of a double");
}

}  // namespace
}  // namespace thermocal::cli
