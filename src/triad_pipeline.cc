#include "triad_pipeline.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace thermocal::cli {

bool TriadPipelineOptions::IsValid(std::string* why) const {
  if (!fit.IsValid(why)) return false;
  if (!(max_temp_span_c > 0) || !std::isfinite(max_temp_span_c)) {
    if (why) *why = fmt::format("triad: max_temp_span_c {} must be > 0", max_temp_span_c);
    return false;
  }
  return true;
}

chamber::PositionAnalysis PositionsWithLagTemperature(const chamber::PositionAnalysis& a,
                                                      const std::vector<double>& temp_c) {
  chamber::PositionAnalysis out = a;
  for (chamber::Position& p : out.positions) {
    if (p.end_row > temp_c.size() || p.begin_row >= p.end_row)
      throw std::invalid_argument("lag temperature shorter than the log");
    double s = 0, lo = temp_c[p.begin_row], hi = lo;
    for (std::size_t r = p.begin_row; r < p.end_row; ++r) {
      s += temp_c[r];
      lo = std::min(lo, temp_c[r]);
      hi = std::max(hi, temp_c[r]);
    }
    p.temp_mean_c = s / static_cast<double>(p.end_row - p.begin_row);
    p.temp_min_c = lo;
    p.temp_max_c = hi;
  }
  return out;
}

TriadRecord FitAccelTriad(const std::vector<const chamber::ChamberLog*>& logs,
                          const std::vector<chamber::PositionAnalysis>& positions,
                          TemperatureSource source,
                          const std::vector<std::vector<double>>& lag_temperature_c,
                          const TriadPipelineOptions& options,
                          const std::function<void(const std::string&)>& say) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (positions.size() != logs.size())
    throw std::invalid_argument("FitAccelTriad: one position analysis per log");
  std::vector<models::TriadObservation> obs;
  std::vector<std::pair<std::size_t, int>> where;
  std::size_t skipped = 0;
  for (std::size_t li = 0; li < logs.size(); ++li) {
    std::size_t skipped_here = 0;
    const std::vector<models::TriadObservation> part =
        source == TemperatureSource::kLag
            ? chamber::TriadObservations(
                  PositionsWithLagTemperature(positions[li], lag_temperature_c.at(li)),
                  options.max_temp_span_c, &skipped_here)
            : chamber::TriadObservations(positions[li], options.max_temp_span_c, &skipped_here);
    skipped += skipped_here;
    for (const models::TriadObservation& o : part) {
      obs.push_back(o);
      where.emplace_back(li, o.id);
    }
  }
  if (say)
    say(
        fmt::format("fitting the accelerometer triad: {} static positions ({} left out: their "
                    "temperature moves by more than {} degC)",
                    obs.size(), skipped, options.max_temp_span_c));
  const models::TriadFitResult fit = models::FitTriad(obs, options.fit);
  TriadRecord t = MakeTriadRecord(fit, source, options.fit, obs, where, skipped);
  if (say) say(TriadSummaryLine(t));
  return t;
}

std::string TriadSummaryLine(const TriadRecord& t) {
  return fmt::format(
      "accelerometer triad: {} positions in {} soaks ({} spanning), orders {}; |a| - g RMS "
      "{:.3g} mm/s^2 (noise floor {:.3g}), condition {:.3g}",
      t.observations, t.soaks.size(), t.spanning_soaks, t.model.layout.ToString(),
      1e3 * t.residual_rms_m_s2, 1e3 * t.NoiseFloorM_S2(), t.condition_number);
}

}  // namespace thermocal::cli
