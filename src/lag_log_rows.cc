#include "lag_log_rows.h"

#include <fmt/core.h>

#include <algorithm>

#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

/// The columns present and the first and last time.
class Survey : public chamber::RowConsumer {
 public:
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    if (first_row == 0) {
      first_s = chunk.time().front();
      for (int c = 0; c < chamber::kNumColumns; ++c) has[c] = !chunk.columns[c].empty();
    }
    last_s = chunk.time().back();
  }
  std::array<bool, chamber::kNumColumns> has{};
  double first_s = 0.0, last_s = 0.0;
};

/// Hands the time, drive and sensor columns of each chunk on.
class Forward : public chamber::RowConsumer {
 public:
  Forward(chamber::Column drive, const std::function<void(const models::LagChunk&)>& f)
      : drive_(drive), f_(f) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    f_(models::LagChunk{chunk.time(), chunk[drive_], chunk[chamber::Column::kSensorTemp],
                        first_row});
  }

 private:
  chamber::Column drive_;
  const std::function<void(const models::LagChunk&)>& f_;
};

}  // namespace

LogLagRows::LogLagRows(const std::string& path, const chamber::ReadOptions& options)
    : path_(path), options_(options) {
  Survey survey;
  log_ = chamber::StreamLog(path, options, survey);
  has_ = survey.has;
  first_s_ = survey.first_s;
  last_s_ = survey.last_s;
  // chamber::BreakRows of the whole log: the first row after each gap, inside the log.
  for (const chamber::TimeGap& g : log_.report.gaps)
    if (g.row > 0 && g.row < rows()) breaks_.push_back(g.row);
  std::sort(breaks_.begin(), breaks_.end());
  breaks_.erase(std::unique(breaks_.begin(), breaks_.end()), breaks_.end());
}

void LogLagRows::SetDrive(chamber::Column drive) {
  const std::string& path = log_.report.path;
  if (!Has(drive))
    throw chamber::InputError(path, fmt::format("the lag model is driven by {} but the log has "
                                                "no such column",
                                                chamber::ColumnName(drive)));
  if (!Has(chamber::Column::kSensorTemp))
    throw chamber::InputError(path, fmt::format("fitting the lag needs the measured {} column",
                                                chamber::ColumnName(chamber::Column::kSensorTemp)));
  if (rows() < 2)
    throw chamber::InputError(path, fmt::format("{} rows: a lag needs at least 2", rows()));
  drive_ = drive;
}

void LogLagRows::Visit(const std::function<void(const models::LagChunk&)>& chunk) const {
  Forward forward(drive_, chunk);
  const chamber::ChamberLog again = chamber::StreamLog(path_, options_, forward);
  if (again.report.sha256 != log_.report.sha256 || again.report.rows_read != rows())
    throw chamber::InputError(path_,
                              "the file changed while it was being read (the lag fit "
                              "reads it more than once)");
}

}  // namespace thermocal::cli
