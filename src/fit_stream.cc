#include "fit_stream.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <utility>

#include "chamber/gap_candidates.h"
#include "chamber/input_error.h"
#include "chamber/log_spill.h"
#include "chamber/positions.h"
#include "chamber/rate_steps.h"
#include "fit_prior.h"
#include "gyro_g_pipeline.h"
#include "lag_io.h"
#include "lag_log_rows.h"
#include "thermal_models/motion_reduction_stream.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::cli {
namespace {

// The replays (log_passes.h) hand on the survey's rows: anything else is a bug.
[[noreturn]] void Changed(const std::string& path) {
  throw std::logic_error(fmt::format("fit of {}: the replayed rows are not the survey's", path));
}

// The columns of a chunk are those a pass asked for (ReplayLog's `only`), with every row.
void CheckColumns(const chamber::ChamberLog& chunk, const std::vector<chamber::Column>& columns,
                  const LogSurvey& survey) {
  for (chamber::Column c : columns)
    if (chunk[c].size() != chunk.rows() || chunk.rows() == 0) Changed(survey.log.report.path);
}

// The parse's second consumer (after the survey): the block means of every column, the window
// statistics of the temperature columns, every column's totals. A block is the rows less than
// block_s after its first row; one also starts after every step that may be a gap: the read's
// gap candidates (chamber/gap_candidates.h, asked step for step as the read asks it), among which
// are all the gaps of a streamed read that succeeds, so no block spans a gap (checked at the end:
// FitFileRows). A candidate that is not a gap only cuts a block short.
class Decimate : public chamber::RowConsumer {
 public:
  struct Outputs {
    chamber::ChamberLog* log;
    std::vector<std::size_t>* first_row;
    std::vector<double>* block_time_s;
    std::array<ColumnTotals, chamber::kNumColumns>* totals;
    std::array<std::unique_ptr<chamber::WindowStats>, chamber::kNumColumns>* stats;
  };

  Decimate(const std::string& path, double block_s, double gap_factor, const Outputs& out)
      : path_(path),
        block_s_(block_s),
        candidates_(gap_factor),
        out_(out.log),
        first_row_(out.first_row),
        block_time_s_(out.block_time_s),
        totals_(out.totals),
        stats_(out.stats) {}

  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    if (first_row != rows_) Changed(path_);
    if (first_row == 0) {
      for (int c = 0; c < chamber::kNumColumns; ++c)
        if (!chunk.columns[c].empty()) present_.push_back(c);
      for (chamber::Column c : chamber::kTemperatureColumns)
        if (chunk.Has(c)) (*stats_)[static_cast<int>(c)] = std::make_unique<chamber::WindowStats>();
    }
    const std::vector<double>& t = chunk.time();
    // The time column first: where blocks start, and the last time of the block before each.
    starts_.clear();
    ends_s_.clear();
    for (std::size_t k = 0; k < t.size(); ++k) {
      const std::size_t q = first_row + k;
      const bool candidate = q > 0 && candidates_.Add(t[k] - t_last_);
      if (q == 0 || candidate || !(t[k] - t_first_ < block_s_)) {
        starts_.push_back(k);
        ends_s_.push_back(t_last_);
        t_first_ = t[k];
      }
      if (q > 0 && t[k] > t_last_) steps_.Add(t[k] - t_last_);  // t_last_: the previous row's
      t_last_ = t[k];
    }
    // Then every column over the rows between those starts (each column's sums in row order, as
    // row by row: the same doubles).
    std::size_t a = 0;
    for (std::size_t j = 0; j <= starts_.size(); ++j) {
      const std::size_t b = j < starts_.size() ? starts_[j] : t.size();
      for (std::size_t i = 0; i < present_.size() && a < b; ++i) {  // no block before the first
        const double* x = chunk.columns[present_[i]].data();
        double s = sum_[i];
        const double ref = ref_[i];
        for (std::size_t k = a; k < b; ++k) s += x[k] - ref;
        sum_[i] = s;
      }
      n_ += b - a;
      if (j < starts_.size()) {
        Flush(ends_s_[j]);
        Start(chunk, b, first_row + b);
      }
      a = b;
    }
    for (std::size_t i = 0; i < present_.size(); ++i) {
      const std::vector<double>& x = chunk.columns[present_[i]];
      ColumnTotals& tot = (*totals_)[present_[i]];
      std::size_t k = 0;
      if (first_row == 0 && !x.empty()) {
        tot.min = tot.max = x[0];
        tot.sum += x[0];
        k = 1;
      }
      double lo = tot.min, hi = tot.max, sum = tot.sum;
      for (; k < x.size(); ++k) {
        // std::minmax_element's picks (the first least, the last greatest: -0.0 or 0.0 alike).
        if (x[k] < lo) lo = x[k];
        if (!(x[k] < hi)) hi = x[k];
        sum += x[k];
      }
      tot.min = lo;
      tot.max = hi;
      tot.sum = sum;
    }
    for (chamber::Column c : chamber::kTemperatureColumns)
      if (auto& s = (*stats_)[static_cast<int>(c)]) s->Add(t, chunk[c]);
    rows_ += t.size();
  }

  void Finish() { Flush(t_last_); }
  double MedianPositiveStep() const { return steps_.Median(); }

 private:
  // A block starts at row k of the chunk (row q of the log).
  void Start(const chamber::ChamberLog& chunk, std::size_t k, std::size_t q) {
    first_row_->push_back(q);
    block_time_s_->push_back(chunk.time()[k]);
    ref_.resize(present_.size());
    sum_.assign(present_.size(), 0.0);
    for (std::size_t i = 0; i < present_.size(); ++i) ref_[i] = chunk.columns[present_[i]][k];
  }

  // The block so far ends, its last row at last_s.
  void Flush(double last_s) {
    if (n_ == 0) return;
    block_time_s_->push_back(last_s);
    const double n = static_cast<double>(n_);
    for (std::size_t i = 0; i < present_.size(); ++i)
      out_->columns[present_[i]].push_back(n_ == 1 ? ref_[i] : ref_[i] + sum_[i] / n);
    n_ = 0;
  }

  const std::string& path_;
  double block_s_;
  chamber::GapCandidates candidates_;
  chamber::ChamberLog* out_;
  std::vector<std::size_t>* first_row_;
  std::vector<double>* block_time_s_;
  std::array<ColumnTotals, chamber::kNumColumns>* totals_;
  std::array<std::unique_ptr<chamber::WindowStats>, chamber::kNumColumns>* stats_;
  std::vector<int> present_;
  std::vector<double> ref_, sum_;    // per present column: the block's first value, sum about it
  std::vector<std::size_t> starts_;  // the chunk's rows that start a block
  std::vector<double> ends_s_;       // per start, the time of the row before it
  std::size_t n_ = 0, rows_ = 0;
  double t_first_ = 0.0, t_last_ = 0.0;
  models::CountedMedian steps_;  // the positive time steps
};

// The first motion pass's deviations in an unnamed temporary file (chamber::SpillFile: 4 bytes
// per checked row and motion channel), read back by the later passes.
class FileDeviations : public models::DeviationStore {
 public:
  explicit FileDeviations(const std::string& path) : file_("the motion deviations of " + path) {}
  void Append(std::span<const float> d) override { file_.Append(d.data(), d.size_bytes()); }
  void ReadNext(std::span<float> d) override {
    file_.ReadAt(next_, d.data(), d.size_bytes());
    next_ += d.size_bytes();
  }
  void Rewind() override { next_ = 0; }

 private:
  chamber::SpillFile file_;
  std::uint64_t next_ = 0;
};

// The motion channels of a log: every gyro/accelerometer column present (FitLogs's order).
std::vector<chamber::Column> MotionColumns(const LogSurvey& s) {
  std::vector<chamber::Column> cols;
  for (int i = 0; i < chamber::kNumSensorChannels; ++i)
    if (s.Has(chamber::SensorChannel(i))) cols.push_back(chamber::SensorChannel(i));
  return cols;
}

// A pass of motion rejection only: the time and the motion columns.
class MotionPass : public chamber::RowConsumer {
 public:
  MotionPass(models::MotionReductionStream& stream, const std::vector<chamber::Column>& motion,
             const LogSurvey& survey)
      : stream_(stream), motion_(motion), survey_(survey) {
    columns_.push_back(chamber::Column::kTime);
    columns_.insert(columns_.end(), motion.begin(), motion.end());
  }
  /// The columns it reads (ReplayLog's `only`).
  const std::vector<chamber::Column>& columns() const { return columns_; }
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    CheckColumns(chunk, columns_, survey_);
    models::FitRowsChunk c;
    c.time_s = chunk.time();
    for (chamber::Column m : motion_) c.motion.emplace_back(chunk[m]);
    c.first_row = first_row;
    stream_.Add(c);
  }

 private:
  models::MotionReductionStream& stream_;
  const std::vector<chamber::Column>& motion_;
  const LogSurvey& survey_;
  std::vector<chamber::Column> columns_;
};

// The index in `motion` of each of `columns` (each among them).
std::vector<std::size_t> IndexIn(const std::vector<chamber::Column>& motion,
                                 const std::vector<chamber::Column>& columns) {
  std::vector<std::size_t> at;
  for (chamber::Column c : columns)
    at.push_back(static_cast<std::size_t>(std::find(motion.begin(), motion.end(), c) -
                                          motion.begin()));
  return at;
}

// Ahead of a pass (ReplayLog's `ahead`, on the read-ahead thread): each piece's sensor
// temperature is the lag prediction at its rows (from their times: the chain ran on the drive's
// block means).
class LagAhead : public chamber::RowConsumer {
 public:
  explicit LagAhead(const models::LagPrediction& lag) : cursor_(lag.Begin()) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    std::vector<double>& pred = chunk[chamber::Column::kSensorTemp];
    pred.resize(chunk.rows());
    cursor_.Predict(chunk.time(), first_row, pred);
  }

 private:
  models::LagPrediction::Cursor cursor_;
};

// The prediction at every row (LagAhead before it): its window statistics and its means over the
// decimated form's blocks (the parse's Decimate means: the same sums in the same order).
class LagMeansPass : public chamber::RowConsumer {
 public:
  LagMeansPass(const std::vector<std::size_t>& first_row, chamber::WindowStats& stats,
               ColumnTotals& totals)
      : first_row_(first_row), stats_(stats), totals_(totals) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    const std::vector<double>& x = chunk[chamber::Column::kSensorTemp];
    stats_.Add(chunk.time(), x);
    for (std::size_t k = 0; k < x.size(); ++k) {
      const std::size_t q = first_row + k;
      if (q == 0) totals_.min = totals_.max = x[k];
      if (x[k] < totals_.min) totals_.min = x[k];  // Decimate's totals' picks
      if (!(x[k] < totals_.max)) totals_.max = x[k];
      totals_.sum += x[k];
      if (q == first_row_[block_]) {  // a block starts: the one before ends
        Flush();
        ref_ = x[k];
      }
      sum_ += x[k] - ref_;
      ++n_;
      if (q + 1 == first_row_[block_ + 1]) ++block_;
    }
  }
  std::vector<double> Finish() {
    Flush();
    return std::move(means_);
  }

 private:
  void Flush() {
    if (n_ > 0) means_.push_back(n_ == 1 ? ref_ : ref_ + sum_ / static_cast<double>(n_));
    n_ = 0;
    sum_ = 0.0;
  }
  const std::vector<std::size_t>& first_row_;  // per block, then the rows
  chamber::WindowStats& stats_;
  ColumnTotals& totals_;
  std::vector<double> means_;
  std::size_t block_ = 0, n_ = 0;
  double ref_ = 0.0, sum_ = 0.0;
};

// The reduction pass, or with G any pass (`reduce` false: a motion pass): the rows held until
// their smoothed temperature (SmoothingAhead, its `ahead()` stage for ReplayLog) is out, then,
// with G, the gyro rows corrected at that temperature (SubtractGyroG), and handed on.
class ReductionPass : public chamber::RowConsumer {
 public:
  ReductionPass(models::MotionReductionStream& stream, const std::vector<chamber::Column>& motion,
                const std::vector<chamber::Column>& channels, chamber::Column temperature,
                const chamber::DerivativeOptions& d, const LogSurvey& survey,
                const GyroGRows& gyro_g, bool reduce, const models::LagPrediction* lag)
      : stream_(stream),
        motion_(motion),
        survey_(survey),
        gyro_g_(gyro_g),
        reduce_(reduce),
        smoothing_(lag ? std::vector<chamber::Column>{} : std::vector<chamber::Column>{temperature},
                   survey.rows(), d, lag),
        pending_(motion.size()),
        channels_at_(IndexIn(motion, channels)) {
    columns_.push_back(chamber::Column::kTime);
    columns_.insert(columns_.end(), motion.begin(), motion.end());
    if (!lag) columns_.push_back(temperature);  // else the prediction is smoothed (no column)
    if (gyro_g_.Active()) {
      using chamber::Column;
      accel_at_ = IndexIn(motion, {Column::kAccelX, Column::kAccelY, Column::kAccelZ});
      gyro_at_ = IndexIn(motion, {Column::kGyroX, Column::kGyroY, Column::kGyroZ});
      for (std::size_t i = 0; i < 3; ++i)
        if (accel_at_[i] == motion.size())  // FitLogs fits G only with the accelerometer triad
          throw std::logic_error("ReductionPass: G without an accelerometer axis");
    }
  }
  /// The columns it reads (ReplayLog's `only`).
  const std::vector<chamber::Column>& columns() const { return columns_; }
  /// The stage to hand each piece first (ReplayLog's `ahead`).
  chamber::RowConsumer* ahead() { return &smoothing_; }

  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    CheckColumns(chunk, columns_, survey_);
    if (first_row != added_) Changed(survey_.log.report.path);
    added_ += chunk.rows();
    smoothing_.Take(first_row, &smoothed_.signals);
    time_.insert(time_.end(), chunk.time().begin(), chunk.time().end());
    for (std::size_t m = 0; m < motion_.size(); ++m)
      pending_[m].insert(pending_[m].end(), chunk[motion_[m]].begin(), chunk[motion_[m]].end());
    Process();
  }

  /// After the read: the last rows.
  void Finish() {
    Process();
    if (time_.size() != head_ || smoothed_.Ready() != 0 || added_ != survey_.rows())
      Changed(survey_.log.report.path);
  }

 private:
  void Process() {
    const std::size_t ready = std::min(time_.size() - head_, smoothed_.Ready());
    if (ready == 0) return;
    if (gyro_g_.Active()) {
      std::array<std::span<const double>, 3> accel;
      std::array<std::span<double>, 3> gyro;
      for (std::size_t i = 0; i < 3; ++i) {
        accel[i] = std::span<const double>(pending_[accel_at_[i]]).subspan(head_, ready);
        if (gyro_at_[i] < motion_.size())
          gyro[i] = std::span<double>(pending_[gyro_at_[i]]).subspan(head_, ready);
      }
      SubtractGyroG(*gyro_g_.triad, *gyro_g_.g, accel, smoothed_.Value(0, ready), gyro);
    }
    models::FitRowsChunk c;
    c.first_row = done_;
    c.time_s = std::span<const double>(time_).subspan(head_, ready);
    for (const auto& p : pending_)
      c.motion.emplace_back(std::span<const double>(p).subspan(head_, ready));
    if (reduce_) {
      c.temp_c = smoothed_.Value(0, ready);
      c.dtdt_c_per_s = smoothed_.Derivative(0, ready);
      for (const std::size_t at : channels_at_) c.channels.push_back(c.motion[at]);
    }
    stream_.Add(c);
    done_ += ready;
    head_ += ready;
    // The rows handed on are dropped once they are the larger part (each row moved once or so).
    if (head_ >= time_.size() - head_) {
      const auto n = static_cast<std::ptrdiff_t>(head_);
      time_.erase(time_.begin(), time_.begin() + n);
      for (auto& p : pending_) p.erase(p.begin(), p.begin() + n);
      head_ = 0;
    }
    smoothed_.Drop(ready);
  }

  models::MotionReductionStream& stream_;
  const std::vector<chamber::Column>& motion_;
  const LogSurvey& survey_;
  GyroGRows gyro_g_;
  bool reduce_ = true;
  std::vector<std::size_t> accel_at_, gyro_at_;  // with G: indices in motion_ (gyro: size if absent)
  SmoothingAhead smoothing_;
  std::vector<double> time_;                  // rows read; those from head_ not yet handed on
  std::vector<std::vector<double>> pending_;  // per motion column, the same rows
  std::vector<std::size_t> channels_at_;      // per fitted channel, its index in motion_
  std::size_t head_ = 0;
  SmoothedBacklog smoothed_{1};  // the temperature's smoothed rows not yet handed on
  std::size_t added_ = 0, done_ = 0;
  std::vector<chamber::Column> columns_;
};

}  // namespace

FitFileRows::FitFileRows(const std::string& path, const chamber::ReadOptions& read, double block_s,
                         SurveyKeeps keeps) {
  Decimate decimate(path, block_s, read.gap_factor,
                    {&decimated_, &first_row_, &block_time_s_, &totals_, &window_stats_});
  survey_ = SurveyLog(path, read, &decimate, keeps);
  decimate.Finish();
  decimated_.metadata = survey_.log.metadata;
  decimated_.report = survey_.log.report;
  median_positive_step_s_ = decimate.MedianPositiveStep();
  // The gaps on the decimated rows: every break row begins a block (Decimate).
  for (chamber::TimeGap& g : decimated_.report.gaps) {
    const auto it = std::lower_bound(first_row_.begin(), first_row_.end(), g.row);
    if (g.row > 0 && g.row < rows() && (it == first_row_.end() || *it != g.row))
      throw std::logic_error(
          fmt::format("fit of {}: the gap at row {} is inside a block", path, g.row));
    g.row = static_cast<std::size_t>(it - first_row_.begin());
  }
  first_row_.push_back(rows());
}

FitFileRows::~FitFileRows() = default;

std::size_t FitFileRows::FirstRow(std::size_t decimated_row) const {
  return first_row_.at(decimated_row);
}

chamber::WindowChoice FitFileRows::ChooseWindow(chamber::Column temperature,
                                                double ramp_rate_c_per_s) {
  const auto& s = lag_stats_ && temperature == chamber::Column::kSensorTemp
                      ? lag_stats_
                      : window_stats_[static_cast<int>(temperature)];
  if (!s) throw std::invalid_argument("FitFileRows: no such temperature column");
  return s->Choose(ramp_rate_c_per_s);
}

std::vector<double> FitFileRows::UseLagTemperature(const LagDocument& lag) {
  lag_ = PredictLagOfSurvey(survey_, lag);
  lag_stats_ = std::make_unique<chamber::WindowStats>();
  lag_totals_ = ColumnTotals{};
  LagMeansPass means(first_row_, *lag_stats_, lag_totals_);
  LagAhead predict(*lag_);
  const std::vector<chamber::Column> time_only{chamber::Column::kTime};
  ReplayLog(survey_, means, &time_only, &predict);
  std::vector<double> block_means = means.Finish();
  lag_decimated_ = chamber::ChamberLog{};
  lag_decimated_[chamber::Column::kTime] = decimated_.time();
  lag_decimated_[chamber::Column::kSensorTemp] = block_means;
  lag_decimated_.report = decimated_.report;
  return block_means;
}

// A stream of two passes (chamber::PositionStream, chamber::RateStepStream) over the spill: the
// blocks pass, then, when it asks for it, the statistics pass; its result.
template <class Stream>
auto TwoPasses(Stream& s, const LogSurvey& survey) {
  class Pass : public chamber::RowConsumer {
   public:
    Pass(Stream& s, bool statistics) : s_(s), statistics_(statistics) {}
    void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
      if (statistics_)
        s_.AddStatistics(chunk, first_row);
      else
        s_.AddBlocks(chunk, first_row);
    }

   private:
    Stream& s_;
    bool statistics_;
  };
  const std::vector<chamber::Column> columns = s.Columns();
  if (columns.empty()) return s.Finish();  // nothing to look at (no triad, not the three gyros)
  Pass blocks(s, false);
  ReplayLog(survey, blocks, &columns);
  if (s.NeedsStatistics()) {
    Pass statistics(s, true);
    ReplayLog(survey, statistics, &columns);
  }
  return s.Finish();
}

chamber::PositionAnalysis FitFileRows::Positions(const chamber::PositionOptions& options) {
  chamber::PositionStream s(options, rows(), survey_.breaks, survey_.has);
  return TwoPasses(s, survey_);
}

chamber::PositionAnalysis FitFileRows::PositionsOnLagTemperature(
    const chamber::PositionAnalysis& positions) {
  if (!lag_) throw std::logic_error("FitFileRows: the lag prediction was not made");
  class Temperatures : public chamber::RowConsumer {
   public:
    explicit Temperatures(PositionTemperatures& p) : p_(p) {}
    void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
      p_.Add(chunk[chamber::Column::kSensorTemp], first_row);
    }

   private:
    PositionTemperatures& p_;
  };
  PositionTemperatures p(positions);
  Temperatures consumer(p);
  LagAhead predict(*lag_);
  const std::vector<chamber::Column> time_only{chamber::Column::kTime};
  ReplayLog(survey_, consumer, &time_only, &predict);
  return p.Finish();
}

chamber::RateStepAnalysis FitFileRows::RateSteps(const chamber::RateStepOptions& options) {
  chamber::RateStepStream s(options, rows(), survey_.breaks, survey_.has,
                            survey_.log.report.median_dt_s);
  return TwoPasses(s, survey_);
}

models::MotionSummary FitFileRows::Reduce(
    chamber::Column temperature, double window_s, int poly_order,
    const std::vector<chamber::Column>& channels, const std::vector<models::RowSpan>& spans,
    const models::MotionOptions& motion, const models::ReductionOptions& reduction,
    const GyroGRows& gyro_g, int* next_segment, int* next_block,
    std::vector<models::FitData>* out) {
  const std::vector<chamber::Column> motion_cols = MotionColumns(survey_);
  for (chamber::Column c : channels)
    if (std::find(motion_cols.begin(), motion_cols.end(), c) == motion_cols.end())
      throw std::invalid_argument("FitFileRows: a fitted channel the log does not have");
  const models::LagPrediction* lag =
      lag_ && temperature == chamber::Column::kSensorTemp ? lag_.get() : nullptr;
  if (!lag && !survey_.Has(temperature))
    throw std::invalid_argument("FitFileRows: no such temperature column");
  FileDeviations deviations(survey_.log.report.path);
  models::MotionReductionStream stream(rows(), spans, motion_cols.size(), channels.size(), motion,
                                       reduction, *next_segment, *next_block, &deviations);
  chamber::DerivativeOptions d;
  d.window_s = window_s;
  d.poly_order = poly_order;
  d.break_rows = survey_.breaks;
  while (stream.pass() < stream.passes()) {
    if (stream.ReductionPass() || gyro_g.Active()) {
      ReductionPass pass(stream, motion_cols, channels, temperature, d, survey_, gyro_g,
                         stream.ReductionPass(), lag);
      ReplayLog(survey_, pass, &pass.columns(), pass.ahead());
      pass.Finish();
    } else {
      MotionPass pass(stream, motion_cols, survey_);
      ReplayLog(survey_, pass, &pass.columns());
    }
    stream.EndPass();
  }
  stream.Finish(next_segment, next_block, out);
  return stream.motion();
}

namespace {

// The options with the lag-predicted temperature of every log: a streamed one's block means
// (FitFileRows::UseLagTemperature), a whole one's rows (PredictSensorTemperature). Throws
// WholeLogNeeded for a lag model without decimation when a log is streamed.
FitPipelineOptions WithLagTemperatures(const std::vector<FitFileInput>& files,
                                       const std::vector<std::unique_ptr<FitFileRows>>& rows,
                                       const std::vector<chamber::ChamberLog>& whole,
                                       const FitPipelineOptions& options,
                                       const std::function<void(const std::string&)>& progress) {
  const LagDocument& lag = options.lag->model;
  FitPipelineOptions o = options;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (rows[i] && lag.model.decimate_s == 0.0)
      throw WholeLogNeeded(
          "the lag model has no decimation (decimate_s 0): its chain runs at every row");
    if (progress)
      progress(fmt::format("predicting the sensor temperature of {} from its {} temperature{}",
                           files[i].path, LagDriveName(lag.drive),
                           rows[i] ? " (two more passes over the spill)" : ""));
    o.lag_temperature_c.push_back(rows[i] ? rows[i]->UseLagTemperature(lag)
                                          : PredictSensorTemperature(lag, whole[i]));
  }
  return o;
}

}  // namespace

FitPipelineResult FitFiles(const std::vector<FitFileInput>& files,
                           const FitPipelineOptions& options, const std::string& command_line,
                           const std::function<void(const std::string&)>& progress,
                           std::vector<chamber::ChamberLog>* read_logs,
                           std::vector<chamber::ChamberLog>* whole_logs) {
  std::vector<std::unique_ptr<FitFileRows>> rows(files.size());
  std::vector<chamber::ChamberLog> whole(files.size());
  std::vector<const chamber::ChamberLog*> logs;
  std::vector<StreamedRows*> streamed;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const FitFileInput& f = files[i];
    if (f.streamed) {
      rows[i] = std::make_unique<FitFileRows>(f.path, f.read);
      logs.push_back(&rows[i]->decimated());
    } else {
      whole[i] = chamber::ReadLog(f.path, f.read);
      logs.push_back(&whole[i]);
    }
    streamed.push_back(rows[i].get());
  }
  if (read_logs) {
    read_logs->clear();
    for (std::size_t i = 0; i < files.size(); ++i) {
      chamber::ChamberLog notes;  // the metadata and report, no rows
      const chamber::ChamberLog& from = rows[i] ? rows[i]->log() : whole[i];
      notes.metadata = from.metadata;
      notes.metadata_at = from.metadata_at;
      notes.report = from.report;
      read_logs->push_back(std::move(notes));
    }
  }
  CheckLogsAgainstPrior(logs, options);
  try {
    if (options.temperature && *options.temperature == TemperatureSource::kLag && options.lag &&
        options.lag_temperature_c.empty())
      return FitLogs(logs, WithLagTemperatures(files, rows, whole, options, progress),
                     command_line, progress, streamed);
    return FitLogs(logs, options, command_line, progress, streamed);
  } catch (const WholeLogNeeded&) {
    if (whole_logs) {
      whole_logs->clear();
      for (std::size_t i = 0; i < files.size(); ++i)
        whole_logs->push_back(rows[i] ? WholeLogFromSpill(rows[i]->survey()) : std::move(whole[i]));
    }
    throw;
  }
}

FitPipelineResult FitFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                  const FitPipelineOptions& options,
                                  const std::string& command_line,
                                  const std::function<void(const std::string&)>& progress,
                                  chamber::ChamberLog* read_log) {
  std::vector<chamber::ChamberLog> read_logs;
  FitPipelineResult r = FitFiles({{path, read, true}}, options, command_line, progress,
                                 read_log ? &read_logs : nullptr);
  if (read_log) *read_log = std::move(read_logs.front());
  return r;
}

}  // namespace thermocal::cli
