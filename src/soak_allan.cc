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

SoakAllanStream::SoakAllanStream(const SoakAllanOptions& options, double tau0_s)
    : options_(options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("soak Allan options: " + why);
  out_.tau0_s = tau0_s;
  if (std::isfinite(tau0_s) && tau0_s > 0) allan_.emplace(tau0_s, options.allan);
}

void SoakAllanStream::BeginSoak() {
  ++out_.soaks;
  piece_.clear();
}

void SoakAllanStream::Add(double time_s, double y) {
  if (!allan_) return;      // no sample period: nothing is cut or analysed (Finish says why)
  if (!std::isfinite(y)) {  // left out: the piece ends before it
    ++out_.non_finite;
    ClosePiece();
    return;
  }
  if (!piece_.empty() && !(time_s - last_time_s_ <= options_.gap_factor * out_.tau0_s)) {
    ++out_.gap_cuts;
    ClosePiece();
  }
  piece_.push_back(y);
  last_time_s_ = time_s;
}

void SoakAllanStream::EndSoak() { ClosePiece(); }

void SoakAllanStream::ClosePiece() {
  if (piece_.empty()) return;
  const std::size_t n = piece_.size();
  ++out_.pieces;
  if (n < options_.min_samples) {
    ++out_.pieces_short;
    out_.samples_short += n;
  } else {
    allan_->AddSegment(piece_);
    ++out_.pieces_used;
    out_.samples_used += n;
  }
  piece_.clear();
}

SoakAllan SoakAllanStream::Finish() {
  ClosePiece();
  SoakAllan out = out_;
  if (out.soaks == 0) {
    out.reason = "no soak segment in this log (the Allan deviation is computed on the soaks)";
    return out;
  }
  if (!allan_) {
    out.reason = "no positive time step: the sample period is unknown";
    return out;
  }
  if (out.pieces_used == 0) {
    out.reason = std::to_string(out.pieces) + " contiguous soak piece" +
                 (out.pieces == 1 ? "" : "s") + " (" + std::to_string(out.soaks) + " soak" +
                 (out.soaks == 1 ? "" : "s") + "), all shorter than " +
                 std::to_string(options_.min_samples) + " samples";
    return out;
  }
  out.result = allan_->Finish();
  return out;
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
  SoakAllanStream stream(options, tau0_s ? *tau0_s : MedianStep(time_s));
  for (const RowRange& s : soaks) {
    stream.BeginSoak();
    for (std::size_t r = s.first; r < std::min(s.second, residual.size()); ++r)
      stream.Add(time_s[r], residual[r]);
    stream.EndSoak();
  }
  return stream.Finish();
}

}  // namespace thermocal::cli
