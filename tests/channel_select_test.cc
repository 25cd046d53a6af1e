// channel_select.h (the one parser of channel names on the command line) and enum_option.h (enum
// options whose choices come from one name table): accepted and refused spellings, the order and
// duplicates, and --help listing the choices.
#include "channel_select.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "cli_test_util.h"
#include "enum_option.h"
#include "lut_output.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using testing::RunThermocal;
using testing::TempDir;

TEST(ChannelSelect, AcceptedSpellings) {
  EXPECT_EQ(ChannelsNamed("gyro"),
            (std::vector<Column>{Column::kGyroX, Column::kGyroY, Column::kGyroZ}));
  EXPECT_EQ(ChannelsNamed("accel"),
            (std::vector<Column>{Column::kAccelX, Column::kAccelY, Column::kAccelZ}));
  EXPECT_EQ(ChannelsNamed("gyro_y_rad_s"), std::vector<Column>{Column::kGyroY});
  EXPECT_EQ(ChannelsNamed("gyro_y"), std::vector<Column>{Column::kGyroY});
  EXPECT_EQ(ChannelsNamed("accel_z_m_s2"), std::vector<Column>{Column::kAccelZ});
  EXPECT_EQ(ChannelsNamed("accel_z"), std::vector<Column>{Column::kAccelZ});
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const Column c = chamber::SensorChannel(i);
    EXPECT_EQ(ChannelFromName(chamber::ColumnName(c)), c);
    EXPECT_EQ(SensorOf(c) == Sensor::kGyro, chamber::IsGyro(c));
  }
}

TEST(ChannelSelect, RefusedSpellings) {
  for (const char* bad : {"", "gyro_w", "gyro_w_rad_s", "sensor_temp_c", "time_s", "GYRO", "gyr",
                          "gyro_", "gyro_x_", "accel_x_m", "gyros", "x"})
    EXPECT_TRUE(ChannelsNamed(bad).empty()) << bad;
  try {
    ParseChannelNames({"gyro_x", "sensor_temp_c"}, "--channels");
    FAIL() << "a temperature is not a sensor channel";
  } catch (const chamber::InputError& e) {
    EXPECT_EQ(e.file(), "--channels");
    EXPECT_NE(std::string(e.what()).find("'sensor_temp_c': not a sensor channel"),
              std::string::npos)
        << e.what();
  }
}

TEST(ChannelSelect, OrderGivenDuplicatesDroppedCanonicalOnRequest) {
  const std::vector<Column> got =
      ParseChannelNames({"accel_y", "gyro", "gyro_x_rad_s", "accel_y_m_s2"}, "--channels");
  EXPECT_EQ(got,
            (std::vector<Column>{Column::kAccelY, Column::kGyroX, Column::kGyroY, Column::kGyroZ}));
  EXPECT_EQ(CanonicalOrder(got),
            (std::vector<Column>{Column::kGyroX, Column::kGyroY, Column::kGyroZ, Column::kAccelY}));
}

TEST(ChannelSelect, PerChannelValuesTakeTheSameNames) {
  const std::vector<Column> ch = {Column::kGyroX, Column::kGyroY, Column::kAccelX};
  const auto v = ParsePerChannelValues({"1", "gyro=2", "gyro_y=3%"}, ch, "--warn-error", {});
  EXPECT_DOUBLE_EQ(v[0].value, 2.0);
  EXPECT_TRUE(v[1].relative);
  EXPECT_DOUBLE_EQ(v[1].value, 0.03);
  EXPECT_DOUBLE_EQ(v[2].value, 1.0);
  EXPECT_THROW(ParsePerChannelValues({"gyro_w=1"}, ch, "--warn-error", {}), chamber::InputError);
}

TEST(EnumOption, ParsesNamesRefusesOthersAndListsTheChoices) {
  CLI::App app;
  LutFormat format = LutFormat::kCsv;
  AddEnumOption(&app, "--format", &format, "Output format",
                EnumNames<LutFormat>{LutFormat::kCsv, LutFormat::kJson, LutFormat::kCHeader});
  app.parse(std::vector<std::string>{"c-header", "--format"});  // CLI11 takes them reversed
  EXPECT_EQ(format, LutFormat::kCHeader);
  EXPECT_NE(app.help().find("{csv,json,c-header}"), std::string::npos) << app.help();
  EXPECT_NE(app.help().find("{csv,json,c-header}=csv"), std::string::npos) << app.help();
  // Neither an unknown name nor the enum's integer (which CLI::CheckedTransformer would take).
  for (const char* bad : {"xml", "1", "CSV"}) {
    try {
      app.parse(std::vector<std::string>{bad, "--format"});
      FAIL() << bad;
    } catch (const CLI::ValidationError& e) {
      EXPECT_NE(std::string(e.what()).find("expected csv, json or c-header"), std::string::npos)
          << e.what();
    }
  }
}

TEST(EnumOption, TheCommandsListTheirChoices) {
  TempDir dir("enum_option");
  struct Case {
    const char* command;
    std::vector<const char*> lists;
  };
  const std::vector<Case> cases = {
      {"lut --help", {"{csv,json,c-header}", "{float,int16,int32}"}},
      {"export --help", {"{px4,ardupilot}", "{gyro,accel}"}},
      {"fit --help",
       {"{sensor,case,chamber,lag}", "{none,huber,cauchy}", "{temperature,time}",
        "{auto,triad,single,dominant}", "{error,skip}"}},
      {"lag --help", {"{steady-state,fitted}", "{interpolate,hold}", "{error,skip}"}},
  };
  for (const Case& c : cases) {
    const auto r = RunThermocal(c.command, dir);
    EXPECT_EQ(r.exit_code, 0) << c.command << r.err;
    for (const char* l : c.lists) EXPECT_NE(r.out.find(l), std::string::npos) << c.command << l;
  }
  const auto bad = RunThermocal("export model.json --format inav --out x.params", dir);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("'inav': expected px4 or ardupilot"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace thermocal::cli
