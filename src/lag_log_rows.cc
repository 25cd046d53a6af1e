#include "lag_log_rows.h"

#include <fmt/core.h>

#include <stdexcept>
#include <utility>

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

namespace {

// The drive's block means over every row (models::Decimator).
class DriveBlocks : public chamber::RowConsumer {
 public:
  DriveBlocks(models::Decimator& d, chamber::Column drive) : d_(d), drive_(drive) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    d_.Add(models::LagChunk{chunk.time(), chunk[drive_], {}, first_row});
  }

 private:
  models::Decimator& d_;
  chamber::Column drive_;
};

}  // namespace

std::unique_ptr<models::LagPrediction> PredictLagOfSurvey(const LogSurvey& survey,
                                                          const LagDocument& lag) {
  const std::string& path = survey.log.report.path;
  if (!survey.Has(lag.drive))
    throw chamber::InputError(path, fmt::format("the lag model is driven by {} but the log has "
                                                "no such column",
                                                chamber::ColumnName(lag.drive)));
  if (survey.rows() < 2)
    throw chamber::InputError(path,
                              fmt::format("{} rows: a lag needs at least 2", survey.rows()));
  if (lag.model.decimate_s == 0.0)
    throw std::invalid_argument("lag prediction without decimation needs the rows");
  // The breaks inside the log (LagSeriesFromLog's).
  std::vector<std::size_t> breaks;
  for (std::size_t r : survey.breaks)
    if (r > 0 && r < survey.rows()) breaks.push_back(r);
  models::Decimator decimator(lag.model.decimate_s, breaks, false);
  DriveBlocks blocks(decimator, lag.drive);
  const std::vector<chamber::Column> columns{chamber::Column::kTime, lag.drive};
  ReplayLog(survey, blocks, &columns);
  return std::make_unique<models::LagPrediction>(lag.model, decimator.Finish(), std::move(breaks),
                                                 std::vector<double>{}, lag.ChainOptions());
}

}  // namespace thermocal::cli
