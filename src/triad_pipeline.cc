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

PositionTemperatures::PositionTemperatures(chamber::PositionAnalysis a) : a_(std::move(a)) {
  for (const chamber::Position& p : a_.positions)
    if (p.begin_row >= p.end_row) throw std::invalid_argument("a position without rows");
}

void PositionTemperatures::Add(std::span<const double> temp_c, std::size_t first_row) {
  if (first_row != row_) throw std::logic_error("PositionTemperatures: rows out of order");
  std::vector<chamber::Position>& ps = a_.positions;
  for (std::size_t k = 0; k < temp_c.size() && next_ < ps.size(); ++k) {
    const std::size_t r = first_row + k;
    chamber::Position& p = ps[next_];
    if (r < p.begin_row) continue;
    const double t = temp_c[k];
    if (r == p.begin_row) {
      sum_ = 0;
      lo_ = hi_ = t;
    }
    sum_ += t;
    lo_ = std::min(lo_, t);
    hi_ = std::max(hi_, t);
    if (r + 1 == p.end_row) {
      p.temp_mean_c = sum_ / static_cast<double>(p.end_row - p.begin_row);
      p.temp_min_c = lo_;
      p.temp_max_c = hi_;
      ++next_;
    }
  }
  row_ += temp_c.size();
}

chamber::PositionAnalysis PositionTemperatures::Finish() {
  if (next_ != a_.positions.size())
    throw std::invalid_argument("lag temperature shorter than the log");
  return std::move(a_);
}

chamber::PositionAnalysis PositionsWithLagTemperature(const chamber::PositionAnalysis& a,
                                                      const std::vector<double>& temp_c) {
  PositionTemperatures p(a);
  p.Add(temp_c, 0);
  return p.Finish();
}

TriadRecord FitAccelTriad(const std::vector<const chamber::ChamberLog*>& logs,
                          const std::vector<chamber::PositionAnalysis>& positions,
                          TemperatureSource source, const TriadPipelineOptions& options,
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
        chamber::TriadObservations(positions[li], options.max_temp_span_c, &skipped_here);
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
