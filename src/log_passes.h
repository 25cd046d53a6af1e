#pragma once
// A regular file read in several streamed passes (issue 14: `thermocal lag`, `compensate`): the
// first pass (SurveyLog) keeps no rows, only the report (the gaps, so the break rows), the columns
// present and the first and last time; each later pass (StreamLogAgain) hands the rows to a
// consumer and checks that the file still has the same SHA-256 and rows. Pipes cannot be read
// again: their commands read them whole.
#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/log.h"
#include "chamber/reader.h"

namespace thermocal::cli {

struct LogSurvey {
  chamber::ChamberLog log;  ///< metadata and final report; no rows
  std::array<bool, chamber::kNumColumns> has{};
  double first_s = 0.0, last_s = 0.0;
  std::vector<std::size_t> breaks;  ///< chamber::BreakRows of the whole log

  std::size_t rows() const { return log.report.rows_read; }
  bool Has(chamber::Column c) const { return has[static_cast<int>(c)]; }
};

/// The first pass (throws chamber::InputError as chamber::StreamLog).
LogSurvey SurveyLog(const std::string& path, const chamber::ReadOptions& options);

/// A later pass; throws chamber::InputError "the file changed while it was being read (<why>)"
/// when its SHA-256 or rows differ from the survey's (after the consumer got the rows: its output
/// is provisional, as for any StreamLog).
void StreamLogAgain(const LogSurvey& survey, const std::string& path,
                    const chamber::ReadOptions& options, chamber::RowConsumer& consumer,
                    std::string_view why);

}  // namespace thermocal::cli
