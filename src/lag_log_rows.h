#pragma once
// The rows of a chamber log for the lag fit without keeping them (issue 14): the log is read
// through chamber::StreamLog once for its report (gaps, so the break rows, and the columns it
// has) and then again each time the fit visits its rows (models::LagRows: for the block means,
// then for the prediction at every row). Each visit checks that the file still has the same
// SHA-256 and rows. Only a regular file can be read again: `thermocal lag` reads pipes whole.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/reader.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::cli {

class LogLagRows : public models::LagRows {
 public:
  /// Reads the log once (throws chamber::InputError as ReadLog). Nothing is kept of its rows.
  LogLagRows(const std::string& path, const chamber::ReadOptions& options);

  /// The drive column to use; checks that it and the sensor temperature are present, and that
  /// there are 2 rows (the messages of LagSeriesFromLog). Before Visit.
  void SetDrive(chamber::Column drive);

  /// Metadata and report; no rows.
  const chamber::ChamberLog& log() const { return log_; }
  bool Has(chamber::Column c) const { return has_[static_cast<int>(c)]; }

  std::size_t rows() const override { return log_.report.rows_read; }
  double first_time_s() const override { return first_s_; }
  double last_time_s() const override { return last_s_; }
  const std::vector<std::size_t>& break_rows() const override { return breaks_; }
  void Visit(const std::function<void(const models::LagChunk&)>& chunk) const override;

 private:
  std::string path_;
  chamber::ReadOptions options_;
  chamber::ChamberLog log_;
  std::array<bool, chamber::kNumColumns> has_{};
  double first_s_ = 0.0, last_s_ = 0.0;
  std::vector<std::size_t> breaks_;
  chamber::Column drive_ = chamber::Column::kCaseTemp;
};

}  // namespace thermocal::cli
