#pragma once
/// \file gyro_rate_pipeline.h
/// \brief The gyro scale step of `fit --rate-table-dps` (issue 11 item 4): the rate-table steps
/// of every log (chamber/rate_steps.h) with their commanded rates, as observations of
/// models::FitGyroRates (thermal_models/gyro_rate_fit.h), the result as model.json's
/// triad.gyro_scale record (gyro_rate_io.h).
///
/// Each step's temperature is the mean of the fit's temperature source over its rows (a
/// thermometer column; the lag-predicted temperature is refused: the steps are at soaks, where
/// the thermometer is the sensor's temperature). Steps from all logs are pooled (one unit, one
/// fixture); faces are numbered per log (a log's first face is its own reference), so that two
/// logs' offsets need not agree.

#include <functional>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/rate_steps.h"
#include "gyro_rate_io.h"
#include "thermal_models/gyro_rate_fit.h"

namespace thermocal::cli {

enum class TemperatureSource;

struct GyroRatePipelineOptions {
  std::vector<double> table_rates_dps;  ///< the table's rate magnitudes; empty: no gyro scale fit
  double rate_tolerance = 0.02;         ///< a step's measured rate within this of a listed one
  double max_temp_span_c = 0.5;         ///< a step's temperature may move by this at most [degC]
  chamber::RateStepOptions steps;
  models::GyroRateFitOptions fit;
  bool IsValid(std::string* why) const;
};

/// The rate steps of log `log` (its index in FitGyroScale's logs) with `options`: by default
/// chamber::FindRateSteps of the log; a streamed log's from every row (StreamedRows::RateSteps).
using RateStepFinder =
    std::function<chamber::RateStepAnalysis(std::size_t log, const chamber::RateStepOptions&)>;

/// Throws chamber::InputError (a step whose rate matches no listed rate, no rate step in the
/// logs, a lag temperature source), models::FitError (the fit's refusals) and
/// std::invalid_argument (options).
GyroScaleRecord FitGyroScale(const std::vector<const chamber::ChamberLog*>& logs,
                             TemperatureSource source, const GyroRatePipelineOptions& options,
                             const std::function<void(const std::string&)>& say,
                             const RateStepFinder& find = {});

/// The number of rate steps in the logs (for the hint that --rate-table-dps would fit them).
std::size_t CountRateSteps(const std::vector<const chamber::ChamberLog*>& logs,
                           const chamber::RateStepOptions& options);

}  // namespace thermocal::cli
