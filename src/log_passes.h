#pragma once
// A regular file read in several streamed passes (issue 14: `thermocal fit`, `check`, `lag`,
// `compensate`): the first pass (SurveyLog) parses it once into a spill (chamber/log_spill.h)
// and keeps no rows, only the report (the gaps, so the break rows), the columns present and the
// first and last time; each later pass (ReplayLog) hands the spilled rows to a consumer: the
// same doubles as the parse, from one parse, so every pass sees the rows the SHA-256 was taken
// of. A stream is first copied into a temporary file (LogInput) and then read as a regular
// file; flight-controller logs are read whole by their commands.
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <memory>
#include <mutex>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "chamber/log_spill.h"
#include "chamber/reader.h"
#include "thermal_models/lag_rows.h"

namespace thermocal::cli {

/// How `fit`, `check`, `segment` and `validate` read a log (--read): streamed passes with memory
/// independent of its rows (one parse, the later passes replay its spill), or whole (every column
/// in memory, about 1.1 bytes per byte of CSV; the positions and segments from every row, not
/// from block means: the reference the streamed path is tested against, and the read of what
/// cannot stream: flight-controller logs, and the fits and models that need every row), or auto
/// (the default): streamed wherever streamed is, whatever the file's size (issue 14: one path);
/// it differs from streamed only in that streamed says so when an input is read whole anyway.
enum class LogRead { kAuto, kStreamed, kWhole };

std::string_view ToString(LogRead r);

/// Whether `path` is read in streamed passes under `mode`: never for whole; for streamed and auto,
/// when it is a regular file and not a flight-controller log (a stream cannot be read again:
/// LogInput copies it into a regular file first).
bool StreamsFile(LogRead mode, const std::string& path);

/// A log named on the command line, as fit, check and validate open it. A regular file (or a
/// flight-controller log) is read where it is. A stream (a pipe, a FIFO, standard input from a
/// pipe), unless `mode` is whole, is first copied to its end into an unnamed temporary file in
/// the spill directory (chamber::StagedStream), then read from there as a regular file of its
/// size: --read auto decides by that size, the passes and the parallel parse are a file's, and a
/// fallback to the whole read reads the copy (the stream cannot be read again). Under whole, a
/// stream is read once, serially, as before. read() is the caller's options with
/// ReadOptions::name set to the name given, so the report, the messages and the SHA-256 are the
/// stream's.
class LogInput {
 public:
  /// `progress` gets one line before a copy and one per 256 MiB copied. Throws
  /// chamber::InputError (the stream cannot be read) and std::runtime_error (the copy cannot be
  /// written: chamber::StagedStream).
  LogInput(const std::string& path, LogRead mode, const chamber::ReadOptions& read,
           const std::function<void(const std::string&)>& progress = {});
  /// What to open (the copy of a staged stream).
  const std::string& path() const { return path_; }
  /// What it is called: the path given.
  const std::string& name() const { return name_; }
  const chamber::ReadOptions& read() const { return read_; }
  bool staged() const { return staged_ != nullptr; }

 private:
  std::string name_, path_;
  chamber::ReadOptions read_;
  std::shared_ptr<const chamber::StagedStream> staged_;
};

struct LogSurvey {
  chamber::ChamberLog log;  ///< metadata and final report; no rows
  std::array<bool, chamber::kNumColumns> has{};
  double first_s = 0.0, last_s = 0.0;
  std::vector<std::size_t> breaks;                   ///< chamber::BreakRows of the whole log
  std::shared_ptr<const chamber::SpilledLog> spill;  ///< the rows, for ReplayLog

  std::size_t rows() const { return log.report.rows_read; }
  bool Has(chamber::Column c) const { return has[static_cast<int>(c)]; }
};

/// Whether the survey keeps the rows for later passes (kRows: a spill, LogSurvey::spill) or is
/// the only pass (kNone: no spill is written; a command that needs nothing but what its first
/// pass gathers, as check and segment: no temporary file of the rows' size, no writes).
enum class SurveyKeeps { kRows, kNone };

/// The first pass: the parse (throws chamber::InputError as chamber::StreamLog, and
/// std::runtime_error when the spill cannot be written: chamber::SpilledLog::Read).
/// `first_pass`, when given, also receives every chunk as parsed (a StreamLog consumer's view:
/// what it made of the rows is provisional until SurveyLog returns).
LogSurvey SurveyLog(const std::string& path, const chamber::ReadOptions& options,
                    chamber::RowConsumer* first_pass = nullptr,
                    SurveyKeeps keeps = SurveyKeeps::kRows);

/// A later pass: every row, in order, from the survey's spill; with `only`, only those columns;
/// with `ahead`, a stage handed each piece first on the read-ahead thread
/// (chamber::SpilledLog::Replay). std::logic_error for a survey that kept no rows.
void ReplayLog(const LogSurvey& survey, chamber::RowConsumer& consumer,
               const std::vector<chamber::Column>* only = nullptr,
               chamber::RowConsumer* ahead = nullptr);

/// The smoothing of some columns of a replayed pass (a chamber::SmoothDerivativeStream per column:
/// the values of chamber::SmoothDerivative, bit for bit) as a stage ahead of the pass (ReplayLog's
/// `ahead`): it smooths piece i + 1 on the read-ahead thread while the pass has piece i. The
/// pass, when it has the piece that begins at row `first_row`, takes what the smoothings gave out
/// after that piece (Take): the same cuts as smoothing on the pass's own thread, whatever the
/// timing. std::logic_error for rows that are not the survey's, or pieces taken out of order.
///
/// With `lag`, one more signal follows the columns' (index columns.size()): the lag-predicted
/// temperature at the piece's rows (a models::LagPrediction::Cursor, from the rows' times: no
/// column), smoothed the same way, as the whole log's TemperatureSignal of the prediction is.
class SmoothingAhead : public chamber::RowConsumer {
 public:
  /// `lag`, when given, must outlive this object.
  SmoothingAhead(std::vector<chamber::Column> columns, std::size_t rows,
                 const chamber::DerivativeOptions& options,
                 const models::LagPrediction* lag = nullptr);
  /// On the read-ahead thread (or, without one, on the pass's before its own Rows).
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override;
  /// Appends to (*to)[k] the rows of signal k (columns[k], then the lag prediction) smoothed
  /// after the piece at `first_row` went in (to is resized to the signals).
  void Take(std::size_t first_row, std::vector<chamber::SmoothedSignal>* to);

 private:
  struct Piece {
    std::size_t first_row = 0;
    std::vector<chamber::SmoothedSignal> out;  // per column
  };
  std::vector<chamber::Column> columns_;
  std::vector<chamber::SmoothDerivativeStream> smoothers_;  // per signal
  std::optional<models::LagPrediction::Cursor> lag_;
  std::vector<double> lag_c_;  // the piece's prediction
  std::size_t rows_ = 0, added_ = 0;
  std::mutex mutex_;
  std::deque<Piece> pieces_;  // smoothed, not yet taken (mutex_)
};

/// The smoothed rows a pass took from its SmoothingAhead and has not handed on yet: per column,
/// the rows from `head` on. Drop(n) hands the next n on, and drops the rows handed on once they
/// are the larger part (each row moved once or so).
struct SmoothedBacklog {
  explicit SmoothedBacklog(std::size_t columns) : signals(columns) {}
  /// Rows not yet handed on (those of column 0: every column has as many).
  std::size_t Ready() const { return signals.empty() ? 0 : signals[0].value.size() - head; }
  /// The next n rows of column k.
  std::span<const double> Value(std::size_t k, std::size_t n) const {
    return std::span<const double>(signals[k].value).subspan(head, n);
  }
  std::span<const double> Derivative(std::size_t k, std::size_t n) const {
    return std::span<const double>(signals[k].derivative).subspan(head, n);
  }
  void Drop(std::size_t n);

  std::vector<chamber::SmoothedSignal> signals;  ///< SmoothingAhead::Take appends here
  std::size_t head = 0;
};

/// The whole log from the survey's spill: its metadata and report and every row of every column,
/// the doubles the one parse gave (chamber::ReadLog's log of the same bytes), without a second
/// parse: what a streamed command that finds it needs every row (a turned unit) goes on with.
/// std::logic_error for a survey that kept no rows; std::runtime_error when the spill cannot be
/// read back.
chamber::ChamberLog WholeLogFromSpill(const LogSurvey& survey);

}  // namespace thermocal::cli
