#pragma once
/// \file validate_plot.h
/// \brief The plot series of one channel and log for validate's report.html (validator.h
/// PlotSeries), built from rows given in consecutive pieces: a log read whole is one piece, a
/// streamed log (validate_stream.h) many, with the same result for the same rows and x ranges.
///
/// Drawn series: per plot and branch a MinMaxDecimator (plot_decimation.h) over the given x range
/// (the whole path: the range of all rows' x); block means: consecutive blocks of
/// ceil(rows / plot_blocks) rows, summed in row order.

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "plot_decimation.h"
#include "thermal_models/offset_fit.h"
#include "validator.h"

namespace thermocal::cli {

/// The x ranges the plots are decimated over.
struct PlotRanges {
  double time_lo_s = 0.0, time_hi_s = 0.0;
  double temp_lo_c = 0.0, temp_hi_c = 0.0;
};

/// The [lo, hi] of the finite values of `x` (lo > hi when there is none).
std::pair<double, double> FiniteRange(std::span<const double> x);

class PlotSeriesBuilder {
 public:
  /// `rows`: all the rows that will be added (the block length is computed from it).
  PlotSeriesBuilder(const PlotRanges& ranges, std::size_t rows, const ValidateOptions& options);
  /// The next rows: time, temperature, raw (centred) and compensated signals and branches.
  void Add(std::span<const double> time_s, std::span<const double> temp_c,
           std::span<const double> raw, std::span<const double> corrected,
           std::span<const models::Branch> branch);
  PlotSeries Finish();

 private:
  void FlushBlock();
  std::array<MinMaxDecimator, 9> drawn_;  // raw vs temp, compensated vs temp, vs time; x branch
  std::array<bool, 3> drawable_{};        // per plot: its x range is not empty
  std::size_t block_ = 1, in_block_ = 0, rows_ = 0;
  double sum_t_ = 0.0, sum_temp_ = 0.0, sum_comp_ = 0.0;
  PlotSeries out_;
};

}  // namespace thermocal::cli
