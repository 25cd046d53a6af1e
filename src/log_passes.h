#pragma once
// A regular file read in several streamed passes (issue 14: `thermocal lag`, `compensate`): the
// first pass (SurveyLog) keeps no rows, only the report (the gaps, so the break rows), the columns
// present and the first and last time; each later pass (StreamLogAgain) hands the rows to a
// consumer and checks that the file still has the same SHA-256 and rows. Pipes cannot be read
// again: their commands read them whole.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/log.h"
#include "chamber/reader.h"

namespace thermocal::cli {

/// How `fit` and `check` read a log (--read): streamed passes with memory independent of its rows,
/// or whole (every column in memory, about 1.1 bytes per byte of CSV, and faster: about 2.4 times
/// for fit on a long high-rate log, docs/performance.md "Streaming"), or auto.
enum class LogRead { kAuto, kStreamed, kWhole };

std::string_view ToString(LogRead r);

/// --read auto streams a file of at least this size (a whole read would take ~2.2 GB).
inline constexpr std::uintmax_t kStreamFromBytes = std::uintmax_t{2} << 30;

/// Whether `path` is read in streamed passes under `mode`: never for whole; for streamed, when it
/// is a regular file and not a flight-controller log (pipes cannot be read again); for auto, when
/// moreover it holds at least kStreamFromBytes.
bool StreamsFile(LogRead mode, const std::string& path);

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
