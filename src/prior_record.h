#pragma once
/// \file prior_record.h
/// \brief model.json's optional "prior" block: which population prior a MAP fit (`fit --prior`)
/// used and how much it contributed per parameter (docs/prior.md). Readers that do not know the
/// block need not: the channels of a MAP model are ordinary channel models.
///
/// \code
/// "prior": { "path", "sha256", "units": 10, "unit_names": [...],
///            "range_c": [lo, hi], "range_tolerance_c": 1.0,
///            "channels": { "gyro_x_rad_s": { "names": ["a0", ..., "d0"],
///                                            "prior_weight": [0.02, ...],
///                                            "sample_sigma": 1.0e-3,
///                                            "noise_iterations": 3 } } }
/// \endcode
/// prior_weight pi_k = posterior variance / prior variance of parameter k, in [0, 1]
/// (thermal_models/population_prior.h): 0 = the data alone, 1 = the prior alone.

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"

namespace thermocal::cli {

struct PriorChannelRecord {
  chamber::Column channel = chamber::Column::kGyroX;
  std::vector<std::string> names;    ///< parameter names (layout order)
  std::vector<double> prior_weight;  ///< pi_k, same order
  double sample_sigma = 0;           ///< per-sample noise the MAP fit used [unit]
  int noise_iterations = 0;
};

struct PriorRecord {
  std::string path, sha256;  ///< the prior.json used
  std::size_t units = 0;
  std::vector<std::string> unit_names;
  std::array<double, 2> range_c = {0, 0};
  double range_tolerance_c = 0;
  std::vector<PriorChannelRecord> channels;  ///< canonical channel order
};

nlohmann::json ToJson(const PriorRecord& r);
/// Throws chamber::InputError (file:line:column, JSON pointer) for a malformed block.
PriorRecord PriorRecordFromJson(const chamber::JsonField& j);

}  // namespace thermocal::cli
