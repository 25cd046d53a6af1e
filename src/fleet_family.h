#pragma once
/// \file fleet_family.h
/// \brief Which units of a batch are out of family: the units' model.json files sampled on each
/// channel's common temperature grid and scored by thermal_models/fleet_outliers.h (docs/batch.md
/// "Out of family"). Computed from all units' recorded outputs at the time fleet.json is written,
/// so one run and merged shards give the same flags.

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "model_io.h"
#include "thermal_models/fleet_outliers.h"

namespace thermocal::cli {

inline constexpr std::size_t kFleetGridPoints = 41;  ///< points of a channel's common grid
inline constexpr double kMinCommonSpanC = 5.0;       ///< narrower overlap: channel not assessed

/// One channel over the units that fitted it.
struct FleetFamilyChannel {
  chamber::Column channel = chamber::Column::kGyroX;
  std::vector<std::size_t> units;  ///< indices into FleetFamily::units, in order
  models::FleetChannelInput input;
  /// The rate feature is every unit's dT/dt rate probe (thermal_models/rate_probe.h); false: the
  /// chosen models' dT/dt coefficients (some unit's model.json predates the probe).
  bool rate_probes = false;
  models::FleetChannelResult result;
};

struct FleetFamilyUnit {
  std::string unit;
  std::optional<bool> out_of_family;  ///< nullopt: not assessed (see reasons)
  std::vector<std::string> reasons;   ///< why out of family, or why not assessed
  /// Per channel, each feature's robust z ({"gyro_x_rad_s": {"level": 0.3, ...}}); null when
  /// not assessed.
  nlohmann::json scores;
};

struct FleetFamily {
  bool assessed = false;
  std::string note;  ///< why not assessed ("" when assessed)
  std::size_t units_assessed = 0;
  double false_alarm = models::kDefaultFalseAlarm;  ///< per feature (OutlierThreshold's level)
  double threshold = 0;                ///< models::OutlierThreshold(units_assessed, false_alarm)
  std::vector<FleetFamilyUnit> units;  ///< every unit, in the order given
  std::vector<FleetFamilyChannel> channels;
  std::vector<std::string> channel_notes;  ///< channels not assessed, and why
};

/// `models[i]` is unit i's model (nullopt: no model, e.g. the unit ended in an error).
/// `false_alarm`: the thresholds' level (models::OutlierThreshold).
FleetFamily AssessFamily(const std::vector<std::string>& units,
                         const std::vector<std::optional<ModelFile>>& models,
                         double false_alarm = models::kDefaultFalseAlarm);

/// fleet.json's "out_of_family" object: rule, threshold, units assessed, per channel the common
/// range and each feature's median and scale.
nlohmann::json FamilyJson(const FleetFamily& family);

}  // namespace thermocal::cli
