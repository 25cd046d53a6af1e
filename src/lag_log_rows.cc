#include "lag_log_rows.h"

#include <fmt/core.h>

#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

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
    : survey_(SurveyLog(path, options)) {}

void LogLagRows::SetDrive(chamber::Column drive) {
  const std::string& path = survey_.log.report.path;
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
  ReplayLog(survey_, forward);
}

}  // namespace thermocal::cli
