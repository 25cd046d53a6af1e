#pragma once
/// \file motion_reduction_stream.h
/// \brief RejectMotion (motion.h) followed by ReduceRows (reduction.h) over rows that stream past
/// in chunks, in a few passes over the same rows (issue 14: a fit whose memory does not grow with
/// the rows): the same decisions, the same observations, bit for bit.
///
/// RejectMotion's robust sigma of a channel is the median of its deviations over every checked
/// row, so no row can be flagged before the last row was seen. Its exact value comes from
/// histograms of the deviations' float bit patterns (non-negative floats order like their bits):
/// pass 1 counts the upper 22 bits (a page of 2^13 bins per exponent, made when a deviation first
/// falls in it: a few dozen pages for a real channel, the few in use within L2) and picks the bin
/// of the median. That bin bounds the median to 2^-13 of itself, so the threshold
/// (threshold_sigma robust sigmas) to an interval as narrow. Pass 2 computes the deviations again
/// (the same floats: the same window code, motion_window.h), counts the lower 10 bits of those in
/// the median's bin (the median's bits, the
/// same float SpanMedian selects), flags the rows beyond the interval, keeps those below it, and
/// reduces as ReduceRows does (the same sums in the same order). Only when a row's deviation fell
/// inside the interval (or the median's bin is that of 0) is its decision open until the end of
/// pass 2: then a third pass flags with the exact threshold and reduces again. Without motion
/// rejection (disabled, no motion channel, no checked row) one pass reduces.
///
/// Memory: one motion window (MotionOptions::window_s) of rows of the motion channels and of the
/// reduction's inputs, one reduction window of the fitted channels, 32 KiB per histogram page
/// (pass 1), and the observations; not the rows of the log.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/motion.h"
#include "thermal_models/reduction.h"

namespace thermocal::models {

/// Rows [first_row, first_row + time_s.size()) of a log. temp_c, dtdt_c_per_s and channels are
/// read in the reduction pass only (MotionReductionStream::ReductionPass), and may be empty in
/// the others.
struct FitRowsChunk {
  std::span<const double> time_s;
  std::vector<std::span<const double>> motion;    ///< RejectMotion's channels
  std::span<const double> temp_c, dtdt_c_per_s;   ///< ReduceRows's temperature and dT/dt
  std::vector<std::span<const double>> channels;  ///< ReduceRows's channels
  std::size_t first_row = 0;
};

/// Where the first pass of a MotionReductionStream keeps the deviations for the later ones (the
/// caller's storage: a file, memory), which then read them back instead of computing the
/// windows' medians again: the same floats. They are appended window after window, channel after
/// channel, and read back in that order once per later pass, Rewind() before each.
class DeviationStore {
 public:
  virtual ~DeviationStore() = default;
  virtual void Append(std::span<const float> deviations) = 0;
  virtual void ReadNext(std::span<float> deviations) = 0;
  virtual void Rewind() = 0;
};

class MotionReductionStream {
 public:
  /// A log of `rows` rows; `spans` (sorted, disjoint, inside the rows), the options and the ids
  /// the observations continue from as for RejectMotion and ReduceRows; `store`, when given,
  /// keeps the first pass's deviations for the later passes (it must outlive the stream).
  /// Throws std::invalid_argument for invalid options or spans.
  MotionReductionStream(std::size_t rows, std::vector<RowSpan> spans, std::size_t motion_channels,
                        std::size_t fit_channels, const MotionOptions& motion,
                        const ReductionOptions& reduction, int first_segment_id, int first_block_id,
                        DeviationStore* store = nullptr);
  ~MotionReductionStream();
  MotionReductionStream(const MotionReductionStream&) = delete;
  MotionReductionStream& operator=(const MotionReductionStream&) = delete;

  /// The passes over the rows needed (2 with motion rejection, 3 when pass 2 left a decision
  /// open: known at its end; else 1) and the pass under way (0-based; == passes() when done).
  int passes() const { return passes_; }
  int pass() const { return pass_; }
  /// True when the pass under way reads temp_c, dtdt_c_per_s and channels (the last).
  bool ReductionPass() const { return pass_ == passes_ - 1; }

  /// The next rows of the pass under way. Throws std::invalid_argument for rows out of order,
  /// mismatched sizes or more rows than announced.
  void Add(const FitRowsChunk& chunk);
  /// After every row of a pass was added (throws std::invalid_argument when some were not).
  void EndPass();

  /// After the last pass: RejectMotion's summary, and ReduceRows's observations appended to
  /// out[c] (one per fitted channel), the ids continued in *next_segment_id, *next_block_id.
  const MotionSummary& motion() const { return summary_; }
  void Finish(int* next_segment_id, int* next_block_id, std::vector<FitData>* out);

 private:
  class Reducer;
  struct Scratch;  // per motion channel: the window code's buffers
  // Rows k.. of the chunk up to the end of the run they begin (rows outside the spans, or rows
  // of one motion window); returns the row after it.
  std::size_t AddMotionRun(const FitRowsChunk& chunk, std::size_t k);
  void CloseWindow();
  void Forward(const std::vector<std::uint8_t>& flags);

  std::size_t rows_, next_row_ = 0;
  std::vector<RowSpan> spans_;
  std::size_t nm_, nf_;
  MotionOptions motion_options_;
  ReductionOptions reduction_;
  int first_segment_id_, first_block_id_;
  int passes_ = 1, pass_ = 0;
  MotionSummary summary_;
  // The motion window under way: its rows' times and motion channel values, and (reduction
  // pass) their reduction inputs; span_ is the span of the next row.
  std::size_t span_ = 0, window_first_ = 0;
  std::vector<double> wt_;
  std::vector<std::vector<double>> wx_;
  std::vector<double> rtemp_, rdtdt_;
  std::vector<std::vector<double>> rx_;
  std::vector<std::vector<float>> dev_;  // per channel: the window's deviations
  // Per channel: pass 1's pages of 2^13 bins of the upper 22 bits (empty: no deviation there).
  std::vector<std::vector<std::vector<std::uint32_t>>> pages_;
  std::vector<std::vector<std::uint64_t>> low_;  // per channel: pass 2's 1024 bins, lower 10 bits
  std::vector<std::uint32_t> high_;              // per channel: the median's upper 22 bits
  std::vector<std::uint64_t> below_;             // per channel: the rows below that bin
  // Per channel, the flag thresholds: pass 2's interval [lo, hi] (NaN: the median's bin is that
  // of 0, nothing flagged in pass 2), then the exact one (NaN: no flagging).
  std::vector<float> threshold_lo_, threshold_hi_, threshold_;
  std::size_t undecided_ = 0;  // pass 2: rows whose decision the interval left open
  std::unique_ptr<Scratch> scratch_;
  DeviationStore* store_ = nullptr;
  std::unique_ptr<Reducer> reducer_;  // made for the reduction pass
};

}  // namespace thermocal::models
