#pragma once
/// \file check_summary.h
/// \brief What `thermocal check` reports of one log (cmd_check.cc prints it as text or JSON),
/// from the log read whole or streamed (issue 14: a multi-day 1 kHz log does not fit in memory).
///
/// Streamed (SummariseFileStreamed): FitFileRows's one parse (fit_stream.h), without a spill of
/// the rows (SurveyKeeps::kNone: nothing is replayed). The read report,
/// metadata, sensor identity, rows, time start and end and every column's min, max and mean are
/// those of the whole read, to the bit (the sums accumulated in row order). The static positions
/// are found on the decimated rows (1 s block means; a log at 1 Hz or slower is its own
/// decimated form, so they are identical there) and mapped to the original rows: begin/end rows
/// and start/end times are those of their blocks' first/last rows, the row counts those of their
/// blocks (within a block's rows of the whole read's), static_s = rows x the median sample period;
/// their means agree, but their sigma and noise are those of 1 s means (smaller on a faster log).
#include <array>
#include <map>
#include <string>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "sensor_identity.h"

namespace thermocal::cli {

class FitFileRows;

struct ColumnStats {
  double min = 0.0, max = 0.0, mean = 0.0;
};

struct CheckSummary {
  chamber::ReadReport report;
  std::map<std::string, std::string> metadata;
  std::size_t rows = 0;
  std::array<bool, chamber::kNumColumns> has{};
  std::array<ColumnStats, chamber::kNumColumns> stats{};  ///< per column present
  double time_start_s = 0.0, time_end_s = 0.0;
  SensorIdentity sensor;
  chamber::PositionAnalysis positions;
  bool streamed = false;

  bool Has(chamber::Column c) const { return has[static_cast<int>(c)]; }
  const ColumnStats& Stats(chamber::Column c) const { return stats[static_cast<int>(c)]; }
};

/// The summary of a log read whole.
CheckSummary SummariseLog(const chamber::ChamberLog& log, const chamber::PositionOptions& po);

/// The summary of the regular file `path` read in streamed passes (see the file comment);
/// `read_log`, when given, receives the log without rows (metadata, report) for the read notes.
/// Throws chamber::InputError as chamber::StreamLog (chamber::UnlistedGapsError when the gaps
/// cannot be listed from a streamed read: read it whole).
CheckSummary SummariseFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                   const chamber::PositionOptions& po,
                                   chamber::ChamberLog* read_log = nullptr);

/// The static positions of a streamed log: chamber::FindPositions on its 1 s block means, mapped
/// to its rows as the file comment says (`period_s` the log's median sample period). segment
/// finds its positions so too.
chamber::PositionAnalysis FindPositionsStreamed(const FitFileRows& rows, double period_s,
                                                const chamber::PositionOptions& po);

}  // namespace thermocal::cli
