#pragma once
/// \file triad_pipeline.h
/// \brief The accelerometer triad step of `fit` (issue 11): the static positions of every log
/// (chamber/positions.h) as observations of models::FitTriad (thermal_models/triad_fit.h), the
/// result as model.json's triad record (triad_io.h).
///
/// Each position's temperature is the mean of the fit's temperature source over its static rows
/// (the source column, or the lag-predicted sensor temperature over the position's rows): at a
/// soak the smoothed input compensate computes (model_inputs.h) equals it to far below the
/// thermometer's noise. Positions whose temperature moves by more than max_temp_span_c (a dwell
/// during a ramp or while the unit settles: its mean mixes temperatures) are left out and counted.
/// The observations of all logs are pooled (one unit; soaks are grouped by temperature over all).

#include <functional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "model_io.h"
#include "thermal_models/triad_fit.h"
#include "triad_io.h"

namespace thermocal::cli {

struct TriadPipelineOptions {
  models::TriadFitOptions fit;
  double max_temp_span_c = 0.5;  ///< a position's temperature may move by this at most [degC]
  bool IsValid(std::string* why) const;
};

/// The positions with their temperature taken from the lag prediction `temp_c` (per row of the
/// log): mean, min and max over each position's row range. Throws std::invalid_argument when
/// `temp_c` is shorter than a position's rows.
chamber::PositionAnalysis PositionsWithLagTemperature(const chamber::PositionAnalysis& a,
                                                      const std::vector<double>& temp_c);

/// Throws models::FitError (refusals with the reason: positions that do not span, one temperature
/// only, too few positions) and std::invalid_argument (options, lag temperatures of another
/// length than their log).
TriadRecord FitAccelTriad(const std::vector<const chamber::ChamberLog*>& logs,
                          const std::vector<chamber::PositionAnalysis>& positions,
                          TemperatureSource source,
                          const std::vector<std::vector<double>>& lag_temperature_c,
                          const TriadPipelineOptions& options,
                          const std::function<void(const std::string&)>& say);

/// "accelerometer triad: 48 positions in 4 soaks (4 spanning), scale 1/1/1, non-orth 0/0/0,
/// offset 2/2/2; |a| - g RMS 0.51 mm/s^2 (noise floor 0.46), condition 3.1e+02"
std::string TriadSummaryLine(const TriadRecord& t);

}  // namespace thermocal::cli
