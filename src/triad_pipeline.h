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
#include <span>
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

/// PositionsWithLagTemperature over a temperature handed in pieces (a streamed log's lag
/// prediction, pass after pass: fit_stream.h): Add the rows in order, then Finish. The same sums
/// in the same order, so the same doubles.
class PositionTemperatures {
 public:
  explicit PositionTemperatures(chamber::PositionAnalysis a);
  /// Rows [first_row, first_row + temp_c.size()), in order from row 0 (std::logic_error else).
  void Add(std::span<const double> temp_c, std::size_t first_row);
  /// Throws std::invalid_argument when the rows added end before a position's.
  chamber::PositionAnalysis Finish();

 private:
  chamber::PositionAnalysis a_;
  std::size_t next_ = 0, row_ = 0;  // the position at hand, the rows added
  double sum_ = 0.0, lo_ = 0.0, hi_ = 0.0;
};

/// The positions with their temperature taken from the lag prediction `temp_c` (per row of the
/// log): mean, min and max over each position's row range. Throws std::invalid_argument when
/// `temp_c` is shorter than a position's rows.
chamber::PositionAnalysis PositionsWithLagTemperature(const chamber::PositionAnalysis& a,
                                                      const std::vector<double>& temp_c);

/// `positions`: per log, with the temperature of `source` (for the lag prediction:
/// PositionsWithLagTemperature). Throws models::FitError (refusals with the reason: positions
/// that do not span, one temperature only, too few positions) and std::invalid_argument
/// (options).
TriadRecord FitAccelTriad(const std::vector<const chamber::ChamberLog*>& logs,
                          const std::vector<chamber::PositionAnalysis>& positions,
                          TemperatureSource source, const TriadPipelineOptions& options,
                          const std::function<void(const std::string&)>& say);

/// "accelerometer triad: 48 positions in 4 soaks (4 spanning), scale 1/1/1, non-orth 0/0/0,
/// offset 2/2/2; |a| - g RMS 0.51 mm/s^2 (noise floor 0.46), condition 3.1e+02"
std::string TriadSummaryLine(const TriadRecord& t);

}  // namespace thermocal::cli
