#include "thermal_models/lag_rows.h"

#include <fmt/core.h>

#include <cmath>
#include <stdexcept>
#include <utility>

// Decimator: Decimate() (lag_model.cc) in chunks. The fit over LagRows is lag_fit.cc.

namespace thermocal::models {

Decimator::Decimator(double block_s, std::vector<std::size_t> break_rows, bool with_sensor)
    : block_s_(block_s), breaks_(std::move(break_rows)), with_sensor_(with_sensor) {
  if (!(block_s >= 0.0 && std::isfinite(block_s)))
    throw std::invalid_argument(
        fmt::format("decimation block {} s must be finite and >= 0", block_s));
  out_.series.break_rows.reserve(breaks_.size());
}

void Decimator::Flush() {
  if (count_ == 0) return;
  LagSeries& s = out_.series;
  const double c = static_cast<double>(count_);
  // Sums relative to the stretch start keep long absolute times (epochs) exact enough.
  s.time_s.push_back(stretch_t0_ + sum_t_ / c);
  s.drive_c.push_back(sum_d_ / c);
  if (with_sensor_) s.sensor_c.push_back(sum_y_ / c);
  sum_t_ = sum_d_ = sum_y_ = 0.0;
  count_ = 0;
}

void Decimator::Add(const LagChunk& rows) {
  LagSeries& s = out_.series;
  const std::size_t n = rows.time_s.size();
  for (std::size_t k = 0; k < n; ++k, ++row_) {
    const std::size_t j = row_;
    const double t = rows.time_s[k];
    const bool is_break = next_break_ < breaks_.size() && breaks_[next_break_] == j;
    if (j == 0 || is_break) {
      out_.stretch_first_s.push_back(t);
      out_.stretch_last_s.push_back(t);
    }
    out_.stretch_last_s.back() = t;
    if (block_s_ == 0.0) {  // no decimation: the series itself
      s.time_s.push_back(t);
      s.drive_c.push_back(rows.drive_c[k]);
      if (with_sensor_) s.sensor_c.push_back(rows.sensor_c[k]);
      if (is_break) {
        ++next_break_;
        s.break_rows.push_back(j);
      }
      out_.first_row.push_back(j);
      continue;
    }
    if (j == 0) stretch_t0_ = t;
    if (is_break) {
      Flush();
      ++next_break_;
      stretch_t0_ = t;
      block_ = -1.0;
      s.break_rows.push_back(s.time_s.size());
    }
    // Block numbers stay doubles: a long stretch over a short block must not overflow an
    // integer cast (block_s is range-checked too: kMinDecimateS).
    const double b = std::floor((t - stretch_t0_) / block_s_);
    if (b != block_) {
      Flush();
      block_ = b;
      out_.first_row.push_back(j);
    }
    sum_t_ += t - stretch_t0_;
    sum_d_ += rows.drive_c[k];
    if (with_sensor_) sum_y_ += rows.sensor_c[k];
    ++count_;
  }
}

DecimatedSeries Decimator::Finish() {
  Flush();
  out_.first_row.push_back(row_);
  return std::move(out_);
}

}  // namespace thermocal::models
