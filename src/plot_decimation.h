#pragma once
/// \file plot_decimation.h
/// \brief Min/max decimation of what report.html draws (issue 13, item 5): the x range split
/// into `columns` equal columns (pixel columns of the plot, a few per pixel), and per column only
/// the rows of the smallest and of the largest y kept, so that spikes and the noise envelope stay
/// visible while the SVG holds at most 2 x columns points per series. report.json keeps the exact
/// numbers; this is for drawing only.
///
/// Column of a row: c = floor((x - x_lo) / (x_hi - x_lo) x columns), clamped to [0, columns - 1]
/// (x = x_hi in the last column; all rows in column 0 when x_hi <= x_lo). Rows whose x or y is
/// not finite, or outside [x_lo, x_hi], are not drawn. Within a column the kept rows are in row
/// order (so that a time series drawn as a line goes through its extremes in time order); one row
/// when the minimum and the maximum are the same row.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace thermocal::cli {

struct Decimated {
  std::vector<std::size_t> rows;     ///< kept rows, by column, then row order
  std::vector<std::size_t> columns;  ///< the column of each kept row
  std::vector<double> x, y;          ///< the kept rows' x and y
};

/// MinMaxDecimate of rows given one at a time (a log streamed: validate_stream.h), the rows
/// numbered by the caller in increasing order: the same rows kept as MinMaxDecimate of them all.
class MinMaxDecimator {
 public:
  /// Throws std::invalid_argument when columns is 0.
  MinMaxDecimator(double x_lo, double x_hi, std::size_t columns);
  /// Row `row` (not drawn when x or y is not finite or x is outside [x_lo, x_hi]).
  void Add(std::size_t row, double x, double y) {
    if (!std::isfinite(x) || !std::isfinite(y) || x < x_lo_ || x > x_hi_) return;
    // floor((x - x_lo) * scale), clamped to [0, columns - 1]: x >= x_lo, so f >= 0 (or NaN for a
    // NaN bound: column 0) and the conversion's truncation is the floor.
    const double f = (x - x_lo_) * scale_;
    const std::size_t c = f >= 1.0 ? std::min(columns_ - 1, static_cast<std::size_t>(f)) : 0;
    Kept& k = kept_[c];
    if (!k.any || y < k.lo.y) k.lo = {row, x, y};
    if (!k.any || y > k.hi.y) k.hi = {row, x, y};
    k.any = true;
  }
  Decimated Finish() const;

 private:
  struct Point {
    std::size_t row = 0;
    double x = 0.0, y = 0.0;
  };
  struct Kept {
    bool any = false;
    Point lo, hi;
  };
  double x_lo_, x_hi_, scale_;
  std::size_t columns_;
  std::vector<Kept> kept_;
};

/// The min/max decimation of (x, y) (see the file comment). `include`, when not empty, has one
/// flag per row: only rows with a non-zero flag take part. Throws std::invalid_argument when
/// columns is 0 or the sizes differ.
Decimated MinMaxDecimate(std::span<const double> x, std::span<const double> y, double x_lo,
                         double x_hi, std::size_t columns,
                         std::span<const std::uint8_t> include = {});

}  // namespace thermocal::cli
