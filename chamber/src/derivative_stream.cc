// SmoothDerivative over rows handed in pieces (derivative.h SmoothDerivativeStream): the pieces
// between re-anchoring rows are smoothed by the same code as the whole-signal run.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "chamber/derivative.h"
#include "smooth_stretch.h"

namespace thermocal::chamber {

SmoothDerivativeStream::SmoothDerivativeStream(std::size_t rows, const DerivativeOptions& options)
    : rows_(rows), h_(0.5 * options.window_s), order_(options.poly_order) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("DerivativeOptions: " + why);
  for (std::size_t b : options.break_rows)
    if (b > 0 && b < rows) breaks_.push_back(b);
  std::sort(breaks_.begin(), breaks_.end());
  breaks_.erase(std::unique(breaks_.begin(), breaks_.end()), breaks_.end());
}

std::size_t SmoothDerivativeStream::StretchBegin(std::size_t row) const {
  const auto it = std::upper_bound(breaks_.begin(), breaks_.end(), row);
  return it == breaks_.begin() ? 0 : *(it - 1);
}

std::size_t SmoothDerivativeStream::StretchEnd(std::size_t row) const {
  const auto it = std::upper_bound(breaks_.begin(), breaks_.end(), row);
  return it == breaks_.end() ? rows_ : *it;
}

void SmoothDerivativeStream::Add(std::span<const double> time_s, std::span<const double> value) {
  if (time_s.size() != value.size())
    throw std::invalid_argument("SmoothDerivative: " + std::to_string(time_s.size()) +
                                " times but " + std::to_string(value.size()) + " values");
  const std::size_t first = base_ + t_.size();
  if (time_s.size() > rows_ - first)
    throw std::invalid_argument("SmoothDerivativeStream: more rows than the " +
                                std::to_string(rows_) + " announced");
  for (std::size_t k = 0; k < time_s.size(); ++k) {
    const std::size_t row = first + k;
    const double t = time_s[k];
    if (!std::isfinite(t) || !std::isfinite(value[k]))
      throw std::invalid_argument("SmoothDerivative: non-finite time or value at row " +
                                  std::to_string(row));
    if (row > 0 && t < last_t_)
      throw std::invalid_argument("SmoothDerivative: time decreases at row " + std::to_string(row));
    // The anchor of the run over the stretch (RebuildRows in derivative.cc): it depends on t only.
    if (row == 0 || (next_break_ < breaks_.size() && breaks_[next_break_] == row)) {
      if (row > 0) ++next_break_;
      anchor_ = t;
    } else if (std::abs(t - anchor_) > h_) {
      anchor_ = t;
      rebuilds_.push_back(row);
    }
    last_t_ = t;
    t_.push_back(t);
    y_.push_back(value[k]);
  }
  Advance();
}

void SmoothDerivativeStream::Advance() {
  const std::size_t added = base_ + t_.size();
  while (from_ < added) {
    const std::size_t begin = StretchBegin(from_), end = StretchEnd(from_);
    std::size_t to = 0;
    if (added >= end) {
      to = end;
    } else {
      // The last re-anchoring row r of this stretch whose previous row's window is complete (a
      // row more than h after it has arrived): rows [from_, r) can be smoothed.
      const double last = t_.back();
      for (std::size_t r : rebuilds_) {
        if (r <= from_) continue;
        if (r >= end || !(last - t_[r - 1 - base_] > h_)) break;
        to = r;
      }
      if (to == 0) return;
    }
    Smooth(begin, end, to);
    from_ = to;
    rebuilds_.erase(rebuilds_.begin(), std::upper_bound(rebuilds_.begin(), rebuilds_.end(), from_));
    Trim();
  }
}

void SmoothDerivativeStream::Smooth(std::size_t begin, std::size_t end, std::size_t to) {
  const std::size_t added = base_ + t_.size();
  // A stretch begun before the buffer: the buffer holds the window of from_ and the row before
  // it (Trim), all that SmoothStretch reads of it from a re-anchoring row.
  const std::size_t b = begin >= base_ ? begin - base_ : 0;
  const std::size_t e = std::min(end, added) - base_;
  const std::size_t f = from_ - base_, l = to - base_;
  scratch_.value.resize(t_.size());
  scratch_.derivative.resize(t_.size());
  detail::SmoothStretch(t_, y_, b, e, f, l, h_, order_, scratch_);
  value_.insert(value_.end(), scratch_.value.begin() + static_cast<std::ptrdiff_t>(f),
                scratch_.value.begin() + static_cast<std::ptrdiff_t>(l));
  derivative_.insert(derivative_.end(),
                     scratch_.derivative.begin() + static_cast<std::ptrdiff_t>(f),
                     scratch_.derivative.begin() + static_cast<std::ptrdiff_t>(l));
}

void SmoothDerivativeStream::Trim() {
  const std::size_t added = base_ + t_.size();
  std::size_t keep = from_;
  if (from_ < added) {
    // Keep the window of from_ (rows within h before it) and the row before it, within the
    // stretch: SmoothStretch finds the window's start among them.
    const std::size_t begin = std::max(StretchBegin(from_), base_);
    const double tf = t_[from_ - base_];
    const auto first = t_.begin() + static_cast<std::ptrdiff_t>(begin - base_);
    const auto lo =
        std::partition_point(first, t_.begin() + static_cast<std::ptrdiff_t>(from_ - base_),
                             [&](double tj) { return tf - tj > h_; });
    keep = lo == first ? begin : static_cast<std::size_t>(lo - t_.begin()) + base_ - 1;
  }
  const auto n = static_cast<std::ptrdiff_t>(std::min(keep, added) - base_);
  t_.erase(t_.begin(), t_.begin() + n);
  y_.erase(y_.begin(), y_.begin() + n);
  base_ += static_cast<std::size_t>(n);
}

void SmoothDerivativeStream::Take(std::size_t count, SmoothedSignal* out) {
  if (count > value_.size())
    throw std::invalid_argument("SmoothDerivativeStream: more rows taken than smoothed");
  const auto n = static_cast<std::ptrdiff_t>(count);
  out->value.assign(value_.begin(), value_.begin() + n);
  out->derivative.assign(derivative_.begin(), derivative_.begin() + n);
  value_.erase(value_.begin(), value_.begin() + n);
  derivative_.erase(derivative_.begin(), derivative_.begin() + n);
}

}  // namespace thermocal::chamber
