#pragma once
/// \file fleet_prior.h
/// \brief The population prior of `thermocal fleet` from its INPUT arguments (model files, unit
/// directories, batch output directories), shared by `thermocal fleet` and
/// `thermocal batch --prior-out` so that both learn the same prior from the same units
/// (docs/prior.md).

#include <string>
#include <vector>

#include "prior_io.h"

namespace thermocal::cli {

/// What LearnFleetPrior read and learned.
struct FleetPrior {
  PriorFile prior;
  std::vector<FleetUnit> units;      ///< the units, in the order of the arguments (a batch
                                     ///< directory's units by name)
  std::vector<std::string> skipped;  ///< batch subdirectories without model.json
};

/// The model files `inputs` name: a model file (the unit is named after its directory when the
/// file is called model.json, else after the file's stem), a unit directory holding model.json,
/// or a batch output directory whose subdirectories DIR/<unit>/model.json are the units (sorted by
/// name; hidden ones, a batch's temporaries, are not units; those without model.json are
/// skipped and listed). Then each model file read and the prior learned (LearnPrior). Throws
/// chamber::InputError (no such input, an empty directory, two units of one name, a bad model
/// file, units not of one type) and models::FitError (LearnPrior).
FleetPrior LearnFleetPrior(const std::vector<std::string>& inputs, const FleetOptions& options);

/// `--dtdt-order` of fleet (and `--prior-dtdt-order` of batch, named `option`): 0, 1, 2 or off
/// (-1). Throws std::invalid_argument naming the option otherwise.
int ParsePriorDtdtOrder(const std::string& text, const std::string& option);

/// The readable summary `thermocal fleet` prints: units, sensor type, range, basis, per channel
/// the shrinkage and the standard deviations, and where the prior was written.
std::string FleetPriorSummary(const FleetPrior& p, const std::string& out);

}  // namespace thermocal::cli
