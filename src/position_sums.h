#pragma once
/// \file position_sums.h
/// \brief Private to validate (triad_validate.h, gyro_validate.h): per static position of a log
/// (chamber/positions.h), the sums over its rows [begin_row, end_row) that the triad and gyro
/// checks need, from rows handed in pieces in order (a log read whole: one piece; a streamed one:
/// validate_stream.h), added in row order so both give the same doubles.
#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"

namespace thermocal::cli {

/// The three gyro columns of a log (x, y, z), or none (empty spans).
using GyroColumns = std::array<std::span<const double>, 3>;
bool HasGyros(const chamber::ChamberLog& log);  ///< gyro_x, gyro_y and gyro_z
GyroColumns GyroSpans(const chamber::ChamberLog& log);

struct PositionRowSums {
  std::size_t rows = 0;  ///< rows added (end_row − begin_row once the log is complete)
  double temp_sum = 0.0, temp_lo = 0.0, temp_hi = 0.0;  ///< the triad's model temperature
  std::array<double, 3> gyro_correction{};              ///< per axis, Σ raw − compensated
};

/// The sums of every position of `a`, filled by Add.
class PositionRowSummer {
 public:
  explicit PositionRowSummer(const chamber::PositionAnalysis& a);
  /// Rows [first_row, first_row + temp_c.size()) in order: the triad's model temperature and, when
  /// the log has them, the three gyros raw and compensated (empty spans: no gyro sums).
  void Add(std::size_t first_row, std::span<const double> temp_c,
           const GyroColumns& gyro_raw = {},
           const GyroColumns& gyro_compensated = {});
  const std::vector<PositionRowSums>& sums() const { return sums_; }

 private:
  std::vector<std::pair<std::size_t, std::size_t>> ranges_;  // per position [begin_row, end_row)
  std::vector<PositionRowSums> sums_;
  std::size_t next_ = 0;  // the first position not complete
};

/// The sums over a log read whole (`temp_c` per row; gyro columns empty when absent).
std::vector<PositionRowSums> SumPositions(const chamber::PositionAnalysis& a,
                                          std::span<const double> temp_c,
                                          const GyroColumns& gyro_raw,
                                          const GyroColumns& gyro_comp);

}  // namespace thermocal::cli
