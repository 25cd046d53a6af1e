// Per-position row sums for validate's triad and gyro checks (position_sums.h).
#include "position_sums.h"

#include <algorithm>

namespace thermocal::cli {

bool HasGyros(const chamber::ChamberLog& log) {
  using chamber::Column;
  return log.Has(Column::kGyroX) && log.Has(Column::kGyroY) && log.Has(Column::kGyroZ);
}

GyroColumns GyroSpans(const chamber::ChamberLog& log) {
  using chamber::Column;
  return {log[Column::kGyroX], log[Column::kGyroY], log[Column::kGyroZ]};
}

PositionRowSummer::PositionRowSummer(const chamber::PositionAnalysis& a)
    : sums_(a.positions.size()) {
  for (const chamber::Position& p : a.positions) ranges_.emplace_back(p.begin_row, p.end_row);
}

void PositionRowSummer::Add(std::size_t first_row, std::span<const double> temp_c,
                            const GyroColumns& gyro_raw,
                            const GyroColumns& gyro_compensated) {
  const std::size_t end = first_row + temp_c.size();
  bool gyros = true;
  for (std::size_t i = 0; i < 3; ++i)
    gyros = gyros && gyro_raw[i].size() == temp_c.size() &&
            gyro_compensated[i].size() == temp_c.size();
  // Positions are in time order and disjoint: from the first one not yet complete.
  for (std::size_t k = next_; k < ranges_.size() && ranges_[k].first < end; ++k) {
    const auto [b, e] = ranges_[k];
    const std::size_t lo = std::max(b, first_row), hi = std::min(e, end);
    PositionRowSums& s = sums_[k];
    for (std::size_t r = lo; r < hi; ++r) {
      const double t = temp_c[r - first_row];
      if (s.rows == 0) s.temp_lo = s.temp_hi = t;
      s.temp_sum += t;
      s.temp_lo = std::min(s.temp_lo, t);
      s.temp_hi = std::max(s.temp_hi, t);
      ++s.rows;
    }
    if (gyros)
      for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t r = lo; r < hi; ++r)
          s.gyro_correction[i] += gyro_raw[i][r - first_row] - gyro_compensated[i][r - first_row];
    if (e <= end && k == next_) ++next_;
  }
}

std::vector<PositionRowSums> SumPositions(const chamber::PositionAnalysis& a,
                                          std::span<const double> temp_c,
                                          const GyroColumns& gyro_raw,
                                          const GyroColumns& gyro_comp) {
  PositionRowSummer s(a);
  s.Add(0, temp_c, gyro_raw, gyro_comp);
  return s.sums();
}

}  // namespace thermocal::cli
