#pragma once
/// \file fit_prior.h
/// \brief `fit --prior prior.json` (docs/prior.md): the options it sets and refuses, the checks
/// against the logs, and the report of the prior's contribution.

#include <cstdio>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "fit_pipeline.h"

namespace thermocal::cli {

/// What fit's command line said beyond --prior (each true when the user gave it).
struct FitPriorConflicts {
  bool terms = false;          ///< --order, --dtdt-order, --rbf, --drift not auto
  bool structure_lag = false;  ///< --structure-lag-s neither auto nor off
  bool robust_loss = false;    ///< --loss not none
};

/// Reads the prior into `o` (InputError with file:line:column for a bad file), sets the channels
/// (the prior's when none were named), the temperature source (the prior's when none was given)
/// and the structure lag off. std::invalid_argument when `conflicts` has options the prior
/// replaces.
void UsePrior(const std::string& path, const FitPriorConflicts& conflicts, FitPipelineOptions* o);

/// InputError naming the prior unless the logs are of its sensor type and the fit's channels and
/// temperature source are the prior's (CheckPriorMatches).
void CheckLogsAgainstPrior(const std::vector<const chamber::ChamberLog*>& logs,
                           const FitPipelineOptions& o);

/// One line per channel on `out`: the effective prior weight of each parameter.
void PrintPriorContribution(const ModelFile& m, FILE* out);

}  // namespace thermocal::cli
