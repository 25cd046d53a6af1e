#pragma once
/// \file compensate_stream.h
/// \brief `thermocal compensate` of a whole log, or of a regular file parsed once and replayed,
/// the corrected rows written as they are replayed (issue 14): the same CSV, byte for byte, and
/// the same summary.
///
/// The streamed path (CompensateFileStreamed): the parse (log_passes.h SurveyLog) keeps only the
/// report (the gaps: the smoothing windows stop at them), the columns and the metadata, and spills
/// the rows (chamber/log_spill.h); the replay
/// hands each chunk of rows to the smoothing of every temperature source the model uses
/// (log_passes.h SmoothingAhead, on the replay's read-ahead thread: the values of
/// chamber::SmoothDerivative, bit for bit) and,
/// for the channels with a structure lag, to models::StructureLagFilter; the rows whose inputs
/// are complete are compensated by Compensate (compensate.h, the same per-row code, the inputs
/// handed in through LogModelInputs::Provide) and written (chamber::CanonicalCsvWriter) to the
/// temporary of a chamber::OutputFile, renamed onto the target only when the read and the replay
/// succeeded. Memory: about one smoothing window of rows
/// (model.json derivative_window_s) and a chunk, whatever the length of the log.
///
/// A stage on the lag-predicted temperature (temperature_source "lag"): one more replay first, of
/// the time and the drive column, runs the lag model once on the drive's block means
/// (lag_log_rows.h PredictLagOfSurvey), and the compensating pass smooths the prediction at its
/// rows beside the columns (SmoothingAhead's lag signal): the whole log's doubles. Only a lag
/// model without decimation (decimate_s 0: its chain runs at every row) is compensated whole
/// (CanStreamCompensation), as are logs whose gaps a streamed read cannot list
/// (chamber::UnlistedGapsError); a pipe is copied into a regular file first (log_passes.h
/// LogInput).
///
/// The summary's sigma (population standard deviation of each compensated channel before and
/// after) is accumulated in one pass on both paths (SigmaSum: sums about the first value).

#include <cstddef>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "chamber/derivative.h"
#include "chamber/log.h"
#include "chamber/reader.h"
#include "chamber/writer.h"
#include "compensate.h"
#include "log_passes.h"
#include "model_inputs.h"
#include "model_io.h"
#include "thermal_models/structure_lag.h"

namespace thermocal::cli {

/// The population standard deviation of values added in pieces: sums of (x - x0) and (x - x0)^2
/// about the first value x0 (no cancellation for a signal whose spread is small against its
/// level), in row order: the same double for the same rows however they are cut.
class SigmaSum {
 public:
  void Add(std::span<const double> x);
  double Sigma() const;  ///< 0 for no values

 private:
  std::size_t n_ = 0;
  double x0_ = 0.0, s1_ = 0.0, s2_ = 0.0;
};

/// What `thermocal compensate` prints about a log.
struct CompensateSummary {
  std::size_t rows = 0, rows_clamped = 0, rows_without_up = 0;
  std::vector<chamber::Column> compensated, not_in_log, not_fitted;  ///< as CompensationResult
  std::vector<SigmaSum> raw, corrected;  ///< per compensated channel, before and after
  /// Accumulates the compensation `r` of the rows `raw_rows` (the next rows of the log).
  void Add(const chamber::ChamberLog& raw_rows, const CompensationResult& r);
};

/// The smoothed sources and structure lags Compensate asks LogModelInputs for on a log with a
/// survey's columns (a source whose column is absent is left to Compensate: it throws the error).
struct NeededInputs {
  std::vector<TemperatureSource> sources;
  std::vector<std::pair<TemperatureSource, double>> lags;  ///< (source, structure tau)
};

/// The compensation of a streamed pass's rows (compensate's pass 2, validate's last pass: see the
/// file comment): each chunk to the smoothings and structure lags, and every block of rows whose
/// inputs are complete compensated by Compensate and handed to the sink with the model inputs on
/// it (LogModelInputs::Smoothed of every source a fitted channel in the log uses). Rows that are
/// not the survey's (only a bug: the replay hands on the survey's rows) throw std::logic_error.
class CompensationStream : public chamber::RowConsumer {
 public:
  /// `block` holds every column of the rows [first_row, first_row + block.rows()).
  using Sink = std::function<void(const chamber::ChamberLog& block, std::size_t first_row,
                                  LogModelInputs& inputs, const CompensationResult& r)>;
  /// `model`, `options` and `survey` must outlive the stream; `options` without a lag temperature.
  /// A source on the lag-predicted temperature is predicted with `lag` when given (it must
  /// outlive the stream), else with a prediction of its own (one replay of the drive first:
  /// PredictLagOfSurvey).
  CompensationStream(const ModelFile& model, const CompensateOptions& options,
                     const LogSurvey& survey, Sink sink,
                     const models::LagPrediction* lag = nullptr);
  ~CompensationStream() override;
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override;
  /// After the read: the last rows (every smoothing is complete).
  void Finish();
  /// The smoothing of the temperature sources, to be handed each piece first (ReplayLog's
  /// `ahead`: on the read-ahead thread, beside the compensation).
  chamber::RowConsumer* ahead() { return &smoothing_; }

 private:
  [[noreturn]] static void Changed();
  chamber::ChamberLog TakeRows(std::size_t rows);  // the first `rows` pending rows, moved out
  void Process();

  const ModelFile& model_;
  const CompensateOptions& options_;
  const LogSurvey& survey_;
  Sink sink_;
  NeededInputs needs_;
  std::unique_ptr<models::LagPrediction> own_lag_;  // a source on the lag-predicted temperature,
  const models::LagPrediction* lag_;                // ... its prediction (given, or own_lag_)
  SmoothingAhead smoothing_;  // of needs_.sources (the lag prediction last)
  SmoothedBacklog smoothed_;  // per source, the smoothed rows not yet compensated
  std::vector<std::unique_ptr<models::StructureLagFilter>> lags_;  // one per needs_.lags
  chamber::ChamberLog pending_;                                    // rows read, not yet compensated
  std::size_t done_ = 0;                                           // rows handed to the sink
};

/// The output CSV's options: 10 significant digits and the temp_clamped column (no values).
chamber::CsvWriteOptions CompensatedCsvOptions();

/// False when a stage of `model` uses the lag-predicted temperature of a lag model without
/// decimation (decimate_s 0: its chain runs at every row; see the file comment).
bool CanStreamCompensation(const ModelFile& model);
/// Whether a stage of `model` (a channel, the triad, the gyro scale) uses the lag-predicted
/// temperature.
bool ModelUsesLag(const ModelFile& model);

/// Compensates a log read whole and writes the CSV to `out_path` (chamber::OutputFile).
/// Throws chamber::InputError as Compensate, and when the log has none of the model's channels
/// (nothing is written then).
CompensateSummary CompensateWholeLog(const ModelFile& model, const chamber::ChamberLog& log,
                                     const CompensateOptions& options, const std::string& out_path);

/// The same for the regular file `path` parsed once and replayed (see the file comment);
/// `model` must CanStreamCompensation and `options` have no lag temperature. `read_log`, when
/// given, receives the log without rows (metadata, report) for the read notes. Throws
/// chamber::InputError as ReadLog and CompensateWholeLog (nothing is written then), and
/// chamber::UnlistedGapsError when the gaps cannot be listed from a streamed read.
CompensateSummary CompensateFileStreamed(const ModelFile& model, const std::string& path,
                                         const chamber::ReadOptions& read,
                                         const CompensateOptions& options,
                                         const std::string& out_path,
                                         chamber::ChamberLog* read_log = nullptr);

}  // namespace thermocal::cli
