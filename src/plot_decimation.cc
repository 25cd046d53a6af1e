// Min/max decimation for the plots of report.html (plot_decimation.h): one pass over the rows
// (MinMaxDecimator) keeps per column the row of the smallest and of the largest y.
#include "plot_decimation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace thermocal::cli {

MinMaxDecimator::MinMaxDecimator(double x_lo, double x_hi, std::size_t columns)
    : x_lo_(x_lo), x_hi_(x_hi), scale_(0.0), columns_(columns) {
  if (columns == 0) throw std::invalid_argument("MinMaxDecimate: columns must be >= 1");
  const double span = x_hi - x_lo;
  scale_ = span > 0 ? static_cast<double>(columns) / span : 0.0;
  kept_.resize(columns);
}

Decimated MinMaxDecimator::Finish() const {
  Decimated d;
  for (std::size_t c = 0; c < columns_; ++c) {
    const Kept& k = kept_[c];
    if (!k.any) continue;
    const bool lo_first = k.lo.row <= k.hi.row;
    const Point& a = lo_first ? k.lo : k.hi;
    const Point& b = lo_first ? k.hi : k.lo;
    for (const Point* p : {&a, &b}) {
      if (p == &b && b.row == a.row) break;
      d.rows.push_back(p->row);
      d.columns.push_back(c);
      d.x.push_back(p->x);
      d.y.push_back(p->y);
    }
  }
  return d;
}

Decimated MinMaxDecimate(std::span<const double> x, std::span<const double> y, double x_lo,
                         double x_hi, std::size_t columns, std::span<const std::uint8_t> include) {
  MinMaxDecimator decimator(x_lo, x_hi, columns);
  if (x.size() != y.size() || (!include.empty() && include.size() != x.size()))
    throw std::invalid_argument("MinMaxDecimate: x, y and include sizes differ (" +
                                std::to_string(x.size()) + ", " + std::to_string(y.size()) + ", " +
                                std::to_string(include.size()) + ")");
  for (std::size_t i = 0; i < x.size(); ++i)
    if (include.empty() || include[i] != 0) decimator.Add(i, x[i], y[i]);
  return decimator.Finish();
}

}  // namespace thermocal::cli
