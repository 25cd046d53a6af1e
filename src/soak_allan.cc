// The Allan deviation of a log's soaks (soak_allan.h): tau0 = the median time step, the soaks cut
// into contiguous pieces, short pieces counted and skipped, models::AnalyseAllan on the rest.
#include "soak_allan.h"

#include <cmath>
#include <stdexcept>

#include "thermal_models/robust_stats.h"

namespace thermocal::cli {

bool SoakAllanOptions::IsValid(std::string* why) const {
  if (min_samples < 2) {
    if (why) *why = "min_samples = " + std::to_string(min_samples) + ": must be >= 2";
    return false;
  }
  if (!(gap_factor > 1.0) || !std::isfinite(gap_factor)) {
    if (why) *why = "gap_factor = " + std::to_string(gap_factor) + ": must be finite and > 1";
    return false;
  }
  return allan.IsValid(why);
}

std::vector<RowRange> ContiguousPieces(std::span<const double> residual,
                                       std::span<const double> time_s,
                                       std::span<const RowRange> soaks, double tau0_s,
                                       double gap_factor, SoakAllan* out) {
  std::vector<RowRange> pieces;
  const double max_step = gap_factor * tau0_s;
  for (const RowRange& s : soaks) {
    const std::size_t end = std::min(s.second, residual.size());
    std::size_t begin = s.first;
    for (std::size_t r = s.first; r < end; ++r) {
      if (!std::isfinite(residual[r])) {  // left out: the piece ends before it
        ++out->non_finite;
        if (r > begin) pieces.emplace_back(begin, r);
        begin = r + 1;
        continue;
      }
      if (r > begin && !(time_s[r] - time_s[r - 1] <= max_step)) {
        ++out->gap_cuts;
        pieces.emplace_back(begin, r);
        begin = r;
      }
    }
    if (end > begin) pieces.emplace_back(begin, end);
  }
  return pieces;
}

namespace {

/// The median positive time step of the log (NaN when there is none).
double MedianStep(std::span<const double> time_s) {
  std::vector<double> dt;
  dt.reserve(time_s.size());
  for (std::size_t i = 1; i < time_s.size(); ++i)
    if (const double d = time_s[i] - time_s[i - 1]; d > 0 && std::isfinite(d)) dt.push_back(d);
  return models::MedianInPlace(dt);
}

}  // namespace

SoakAllan AnalyseSoakAllan(std::span<const double> residual, std::span<const double> time_s,
                           std::span<const RowRange> soaks, const SoakAllanOptions& options,
                           std::optional<double> tau0_s) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("soak Allan options: " + why);
  if (residual.size() != time_s.size())
    throw std::invalid_argument("soak Allan: " + std::to_string(residual.size()) +
                                " residuals for " + std::to_string(time_s.size()) + " times");
  SoakAllan out;
  out.soaks = soaks.size();
  out.tau0_s = tau0_s ? *tau0_s : MedianStep(time_s);
  if (soaks.empty()) {
    out.reason = "no soak segment in this log (the Allan deviation is computed on the soaks)";
    return out;
  }
  if (!std::isfinite(out.tau0_s)) {
    out.reason = "no positive time step: the sample period is unknown";
    return out;
  }
  const std::vector<RowRange> pieces =
      ContiguousPieces(residual, time_s, soaks, out.tau0_s, options.gap_factor, &out);
  out.pieces = pieces.size();
  std::vector<std::span<const double>> used;
  for (const RowRange& p : pieces) {
    const std::size_t n = p.second - p.first;
    if (n < options.min_samples) {
      ++out.pieces_short;
      out.samples_short += n;
      continue;
    }
    used.push_back(residual.subspan(p.first, n));
    out.samples_used += n;
  }
  out.pieces_used = used.size();
  if (used.empty()) {
    out.reason = std::to_string(out.pieces) + " contiguous soak piece" +
                 (out.pieces == 1 ? "" : "s") + " (" + std::to_string(out.soaks) + " soak" +
                 (out.soaks == 1 ? "" : "s") + "), all shorter than " +
                 std::to_string(options.min_samples) + " samples";
    return out;
  }
  out.result = models::AnalyseAllan(used, out.tau0_s, options.allan);
  return out;
}

}  // namespace thermocal::cli
