#include "gyro_rate_pipeline.h"

#include <fmt/core.h>

#include <cmath>

#include "chamber/input_error.h"
#include "model_io.h"

namespace thermocal::cli {

bool GyroRatePipelineOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  for (double r : table_rates_dps)
    if (!(std::isfinite(r) && r > 0))
      return fail(fmt::format("--rate-table-dps: a rate must be > 0 deg/s, not {}", r));
  if (!(rate_tolerance > 0 && rate_tolerance < 0.5))
    return fail(fmt::format("--rate-tolerance {} must be in (0, 0.5)", rate_tolerance));
  if (!(max_temp_span_c > 0)) return fail("max_temp_span_c must be > 0");
  return steps.IsValid(why) && fit.IsValid(why);
}

std::size_t CountRateSteps(const std::vector<const chamber::ChamberLog*>& logs,
                           const chamber::RateStepOptions& options) {
  std::size_t n = 0;
  for (const chamber::ChamberLog* log : logs) n += FindRateSteps(*log, options).steps.size();
  return n;
}

GyroScaleRecord FitGyroScale(const std::vector<const chamber::ChamberLog*>& logs,
                             TemperatureSource source, const GyroRatePipelineOptions& options,
                             const std::function<void(const std::string&)>& say,
                             const RateStepFinder& find) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  const std::optional<chamber::Column> column = TemperatureColumn(source);
  if (!column)
    throw chamber::InputError(logs.front()->report.path,
                              "the gyro scale from rate-table steps needs a thermometer as the "
                              "temperature source (not the lag prediction)");
  chamber::RateStepOptions step_options = options.steps;
  step_options.temperature = *column;
  std::vector<models::GyroRateObservation> obs;
  std::size_t steps = 0, skipped = 0;
  int face_base = 0;
  for (std::size_t li = 0; li < logs.size(); ++li) {
    const chamber::ChamberLog* log = logs[li];
    chamber::RateStepAnalysis a =
        find ? find(li, step_options) : FindRateSteps(*log, step_options);
    say(fmt::format("{}: {}", log->report.path, a.Summary()));
    AssignCommandedRates(options.table_rates_dps, options.rate_tolerance, log->report.path, &a);
    std::size_t left_out = 0;
    std::vector<models::GyroRateObservation> o =
        GyroRateObservations(a, options.max_temp_span_c, 10.0, &left_out);
    int faces = 0;
    for (models::GyroRateObservation& x : o) {
      faces = std::max(faces, x.face + 1);
      x.face += face_base;
    }
    face_base += faces;
    steps += a.steps.size();
    skipped += left_out;
    obs.insert(obs.end(), o.begin(), o.end());
  }
  if (obs.empty())
    throw chamber::InputError(
        logs.front()->report.path,
        fmt::format("--rate-table-dps was given but the log{} hold{} no usable rate step ({} "
                    "found, {} left out: off-axis or temperature moving)",
                    logs.size() > 1 ? "s" : "", logs.size() > 1 ? "" : "s", steps, skipped));
  const models::GyroRateFitResult fit = models::FitGyroRates(obs, options.fit);
  return MakeGyroScaleRecord(fit, source, options.table_rates_dps, options.rate_tolerance,
                             obs.size(), skipped);
}

}  // namespace thermocal::cli
