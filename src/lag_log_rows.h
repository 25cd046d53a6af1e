#pragma once
// The rows of a chamber log for the lag fit without keeping them (issue 14): the log is parsed
// once (log_passes.h SurveyLog: its report, so the gaps and the break rows, the columns it has,
// and its rows spilled: chamber/log_spill.h), and the spill is replayed each time the fit visits
// its rows (models::LagRows: for the block means, then for the prediction at every row).
// `thermocal lag` copies a pipe into a regular file first (log_passes.h LogInput).
#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/reader.h"
#include "lag_document.h"
#include "log_passes.h"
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
  const chamber::ChamberLog& log() const { return survey_.log; }
  bool Has(chamber::Column c) const { return survey_.Has(c); }

  std::size_t rows() const override { return survey_.rows(); }
  double first_time_s() const override { return survey_.first_s; }
  double last_time_s() const override { return survey_.last_s; }
  const std::vector<std::size_t>& break_rows() const override { return survey_.breaks; }
  void Visit(const std::function<void(const models::LagChunk&)>& chunk) const override;

 private:
  LogSurvey survey_;
  chamber::Column drive_ = chamber::Column::kCaseTemp;
};

/// The lag model's prediction at the rows of a surveyed log (models::LagPrediction: one replay of
/// its time and `lag.drive` columns for the block means; the passes that follow take a Cursor):
/// what fit, compensate and validate stream the lag-predicted temperature with. Throws
/// chamber::InputError (the log has no drive column, fewer than 2 rows: LagSeriesFromLog's
/// messages), std::invalid_argument (a model without decimation: its chain runs at every row, the
/// whole log's PredictSensorTemperature) and models::SundialsError.
std::unique_ptr<models::LagPrediction> PredictLagOfSurvey(const LogSurvey& survey,
                                                          const LagDocument& lag);

}  // namespace thermocal::cli
