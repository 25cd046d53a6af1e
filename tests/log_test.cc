// Canonical column names round-trip; the default temperature preference is sensor > case > chamber.
#include "chamber/log.h"

#include <gtest/gtest.h>

namespace thermocal::chamber {

TEST(ChamberLog, ColumnNamesRoundTrip) {
  for (int i = 0; i < kNumColumns; ++i) {
    const auto c = static_cast<Column>(i);
    const auto back = ColumnFromName(ColumnName(c));
    ASSERT_TRUE(back.has_value()) << ColumnName(c);
    EXPECT_EQ(*back, c);
  }
  EXPECT_FALSE(ColumnFromName("gyro_x_deg_s").has_value());
}

TEST(ChamberLog, DefaultTemperaturePreference) {
  ChamberLog log;
  EXPECT_FALSE(log.DefaultTemperature().has_value());
  log[Column::kChamberTemp] = {20.0};
  EXPECT_EQ(*log.DefaultTemperature(), Column::kChamberTemp);
  log[Column::kCaseTemp] = {20.0};
  EXPECT_EQ(*log.DefaultTemperature(), Column::kCaseTemp);
  log[Column::kSensorTemp] = {20.0};
  EXPECT_EQ(*log.DefaultTemperature(), Column::kSensorTemp);
}

}  // namespace thermocal::chamber
