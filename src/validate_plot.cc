// validate's plot series built from pieces of rows (validate_plot.h).
#include "validate_plot.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace thermocal::cli {
std::pair<double, double> FiniteRange(std::span<const double> x) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : x)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  return {lo, hi};
}

PlotSeriesBuilder::PlotSeriesBuilder(const PlotRanges& r, std::size_t rows,
                                     const ValidateOptions& o)
    // the halves of the offset plot get 3/4 of the columns (ValidateOptions::plot_columns)
    : drawn_{MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.temp_lo_c, r.temp_hi_c, o.plot_columns * 3 / 4),
             MinMaxDecimator(r.time_lo_s, r.time_hi_s, o.plot_columns),
             MinMaxDecimator(r.time_lo_s, r.time_hi_s, o.plot_columns),
             MinMaxDecimator(r.time_lo_s, r.time_hi_s, o.plot_columns)},
      block_(std::max<std::size_t>(1, (rows + o.plot_blocks - 1) / o.plot_blocks)) {
  drawable_ = {r.temp_lo_c <= r.temp_hi_c, r.temp_lo_c <= r.temp_hi_c, r.time_lo_s <= r.time_hi_s};
}

void PlotSeriesBuilder::Add(std::span<const double> t, std::span<const double> temp_c,
                            std::span<const double> raw, std::span<const double> corrected,
                            std::span<const models::Branch> branch) {
  for (std::size_t i = 0; i < t.size(); ++i, ++rows_) {
    if (rows_ == 0) out_.time0_s = t[i];
    const std::size_t slot = BranchSlot(branch[i]);
    drawn_[slot].Add(rows_, temp_c[i], raw[i]);
    drawn_[3 + slot].Add(rows_, temp_c[i], corrected[i]);
    drawn_[6 + slot].Add(rows_, t[i], corrected[i]);
    sum_t_ += t[i];
    sum_temp_ += temp_c[i];
    sum_comp_ += corrected[i];
    if (++in_block_ == block_) FlushBlock();
  }
}

void PlotSeriesBuilder::FlushBlock() {
  if (in_block_ == 0) return;
  const double k = static_cast<double>(in_block_);
  out_.block_time_s.push_back(sum_t_ / k);
  out_.block_temp_c.push_back(sum_temp_ / k);
  out_.block_compensated.push_back(sum_comp_ / k);
  sum_t_ = sum_temp_ = sum_comp_ = 0.0;
  in_block_ = 0;
}

PlotSeries PlotSeriesBuilder::Finish() {
  FlushBlock();
  std::array<std::array<DrawnSeries, 3>*, 3> plots = {&out_.raw_vs_temp, &out_.compensated_vs_temp,
                                                      &out_.compensated_vs_time};
  for (std::size_t p = 0; p < 3; ++p) {
    if (!drawable_[p]) continue;
    for (std::size_t slot = 0; slot < 3; ++slot) {
      Decimated d = drawn_[3 * p + slot].Finish();
      DrawnSeries& s = (*plots[p])[slot];
      s.column = std::move(d.columns);
      s.x = std::move(d.x);
      s.y = std::move(d.y);
    }
  }
  return std::move(out_);
}

}  // namespace thermocal::cli
