#pragma once
/// \file lag_rows.h
/// \brief The rows of a lag-fit log read in chunks, so that the fit's memory does not grow with
/// the rows (issue 14): block means built as the rows pass, and the prediction over every row
/// computed in a later pass over the same rows.
///
/// FitLag (lag_fit.h) needs the rows of a log three ways: block means at a few block lengths
/// (the fitted blocks, the grid search's and the coarse stage's), the duration, and after the fit
/// the prediction at every row (LagLogFit::row_rms_c). A LagRows visits the rows in order, in
/// chunks, as many times as asked: from memory (SeriesRows) or by reading a file again (the CLI's
/// chamber::StreamLog source). Decimator is Decimate() fed in chunks: the same sums in the same
/// order, so the same bits; Decimate() is a Decimator fed one chunk.

#include <cstddef>
#include <functional>
#include <span>
#include <vector>

#include "thermal_models/lag_fit.h"

namespace thermocal::models {

/// Consecutive rows of a log: rows [first_row, first_row + time_s.size()).
struct LagChunk {
  std::span<const double> time_s, drive_c, sensor_c;  ///< sensor_c empty: no sensor
  std::size_t first_row = 0;
};

/// The rows of one log, visited in order as many times as asked.
class LagRows {
 public:
  virtual ~LagRows() = default;
  virtual std::size_t rows() const = 0;
  virtual double first_time_s() const = 0;
  virtual double last_time_s() const = 0;
  /// First row after each recorded time gap, sorted, in (0, rows()).
  virtual const std::vector<std::size_t>& break_rows() const = 0;
  /// Calls `chunk` with every row once, in order. Throws what the source throws.
  virtual void Visit(const std::function<void(const LagChunk&)>& chunk) const = 0;
  /// The series when it is in memory (needed only by a fit without decimation), else null.
  virtual const LagSeries* series() const { return nullptr; }
};

/// A LagSeries in memory as LagRows (one chunk).
class SeriesRows : public LagRows {
 public:
  explicit SeriesRows(const LagSeries& s) : s_(s) {}
  std::size_t rows() const override { return s_.time_s.size(); }
  double first_time_s() const override { return s_.time_s.front(); }
  double last_time_s() const override { return s_.time_s.back(); }
  const std::vector<std::size_t>& break_rows() const override { return s_.break_rows; }
  void Visit(const std::function<void(const LagChunk&)>& chunk) const override {
    chunk(LagChunk{s_.time_s, s_.drive_c, s_.sensor_c, 0});
  }
  const LagSeries* series() const override { return &s_; }

 private:
  const LagSeries& s_;
};

/// Decimate() in chunks: Add the rows in order, then Finish. The breaks are the series'.
class Decimator {
 public:
  /// Throws std::invalid_argument for a block that is not finite and >= 0.
  Decimator(double block_s, std::vector<std::size_t> break_rows, bool with_sensor);
  void Add(const LagChunk& rows);
  DecimatedSeries Finish();

 private:
  void Flush();
  double block_s_;
  std::vector<std::size_t> breaks_;
  bool with_sensor_;
  DecimatedSeries out_;
  std::size_t row_ = 0, next_break_ = 0, count_ = 0;
  double stretch_t0_ = 0.0, block_ = -1.0, sum_t_ = 0.0, sum_d_ = 0.0, sum_y_ = 0.0;
};

/// The lag model's prediction at the rows of a log visited in chunks, pass after pass, without
/// keeping them (issue 14: fit, compensate and validate on the lag-predicted temperature): the
/// chain is run once (CVODES) on the block means of the drive (`blocks`: Decimate of the rows, or
/// a Decimator fed them, at the model's decimate_s), and each pass over the rows takes a Cursor
/// that interpolates the prediction to its rows in order. PredictLag is this over the series in
/// one chunk: the same doubles, whatever the chunks. Memory: the blocks (2 doubles per block),
/// not the rows.
class LagPrediction {
 public:
  /// `break_rows`: the rows' (those the blocks were made with); `initial_c` empty: the steady
  /// state at the first drive value, else one temperature per node. Throws std::invalid_argument
  /// (an invalid model or initial state; decimate_s == 0: the chain at every row needs the rows
  /// in memory, PredictLag) and SundialsError (the integration failed).
  LagPrediction(const LagModel& model, const DecimatedSeries& blocks,
                std::vector<std::size_t> break_rows, std::vector<double> initial_c = {},
                const ThermalChainOptions& chain = {}, ThermalChainSummary* summary = nullptr);

  /// One pass over the rows, from row 0, in order.
  class Cursor {
   public:
    /// The prediction at rows [first_row, first_row + time_s.size()) into `out` (same size).
    /// Throws std::logic_error for rows out of order, std::runtime_error naming the first row
    /// whose prediction is not finite.
    void Predict(std::span<const double> time_s, std::size_t first_row, std::span<double> out);

   private:
    friend class LagPrediction;
    explicit Cursor(const LagPrediction& p) : p_(&p) {}
    double At(std::size_t j, double t);
    const LagPrediction* p_;
    std::size_t row_ = 0, next_break_ = 0, stretch_ = 0, k_ = 0, k1_ = 0;
  };
  Cursor Begin() const { return Cursor(*this); }

 private:
  std::vector<double> knot_s_;              // the chain's knots: times [s]
  std::vector<double> knot_c_;              // ... and the last node's temperature there [degC]
  std::vector<std::size_t> stretch_begin_;  // first knot of each stretch (+ one past the end)
  std::vector<std::size_t> breaks_;         // the rows' break rows
  double single_c_ = 0.0;                   // the prediction when there is a single knot
};

/// FitLag over logs given as LagRows (the same fit, the same numbers as from the series in
/// memory): each log is visited twice, once for its block means and once for the prediction at
/// every row. A fit with decimate_s == 0 needs the series in memory (LagRows::series).
LagFitResult FitLag(const std::vector<const LagRows*>& logs, const LagFitOptions& options);

}  // namespace thermocal::models
