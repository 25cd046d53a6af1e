// Validator::AddFile: validate of a regular file in streamed passes (validate_stream.h).
#include "validate_stream.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <string_view>
#include <tuple>
#include <utility>

#include "chamber/input_error.h"
#include "chamber/segmentation.h"
#include "compensate_stream.h"
#include "fit_pipeline.h"
#include "fit_stream.h"
#include "log_passes.h"
#include "position_sums.h"
#include "thermal_models/parallel.h"
#include "validate_plot.h"
#include "validator.h"

namespace thermocal::cli {
using chamber::Column;
using chamber::InputError;

namespace {

/// One temperature source on the streamed log: its segments in rows, the branch of each row as
/// the rows come and the soak segment it is in.
struct StreamedSource {
  static constexpr std::size_t kNoSoak = static_cast<std::size_t>(-1);
  struct Range {
    std::size_t begin = 0, end = 0;
    models::Branch kind = models::Branch::kSoak;
  };
  std::vector<Range> segments;
  std::size_t heating = 0, cooling = 0, soak = 0;  ///< rows
  std::size_t cursor = 0;                          // the segment of the current row
  std::vector<models::Branch> branch;              // of the current block's rows
  std::vector<std::size_t> soak_segment;           // of the current block's rows, or kNoSoak

  /// The branches and soak segments of rows [first, first + n) (after the previous block's).
  void Label(std::size_t first, std::size_t n) {
    branch.assign(n, models::Branch::kSoak);
    soak_segment.assign(n, kNoSoak);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t q = first + i;
      while (cursor < segments.size() && q >= segments[cursor].end) ++cursor;
      if (cursor == segments.size() || q < segments[cursor].begin) continue;
      branch[i] = segments[cursor].kind;
      if (branch[i] == models::Branch::kSoak) soak_segment[i] = cursor;
    }
  }
};

StreamedSource SegmentStreamed(const FitFileRows& rows, TemperatureSource source,
                               const chamber::SegmentationOptions& segmentation) {
  // The lag-predicted temperature: its block means (FitFileRows::UseLagTemperature).
  const bool lag = source == TemperatureSource::kLag;
  if (lag && !rows.lag_decimated())
    throw std::logic_error("validate: the lag prediction was not made");
  const chamber::ChamberLog& decimated = lag ? *rows.lag_decimated() : rows.decimated();
  const Column column = lag ? Column::kSensorTemp : *TemperatureColumn(source);
  RequireModelInputColumn(decimated, column);
  chamber::SegmentationOptions so = segmentation;
  so.temperature = column;
  const chamber::Segmentation seg = chamber::SegmentLog(decimated, so);
  StreamedSource s;
  for (const chamber::Segment& g : seg.segments) {
    const std::size_t begin = rows.FirstRow(std::min(g.begin_row, decimated.rows()));
    const std::size_t end = rows.FirstRow(std::min(g.end_row, decimated.rows()));
    s.segments.push_back({begin, end, g.kind});
    (g.kind == models::Branch::kHeating   ? s.heating
     : g.kind == models::Branch::kCooling ? s.cooling
                                          : s.soak) += end - begin;
  }
  return s;
}

/// One channel on the streamed log: what its analyses accumulate.
struct StreamedChannel {
  StreamedChannel(const ValidateOptions& o, double raw_centre, const PlotRanges& ranges,
                  std::size_t rows, double tau0_s)
      : centre(raw_centre),
        compensated(o.hysteresis, {o.stream_sample_cap, true, false}),
        raw(o.hysteresis, {o.stream_sample_cap, false, false}),
        allan(o.allan, tau0_s) {
    if (o.plots) plot.emplace(ranges, rows, o);
  }
  double centre;
  models::HysteresisAccumulator compensated, raw;
  std::optional<PlotSeriesBuilder> plot;  // with ValidateOptions::plots
  SoakAllanStream allan;
  std::size_t open_soak = StreamedSource::kNoSoak;  // the soak segment of the last row
  std::vector<double> raw_block;                    // the current block's centred raw signal
  // With static rows: the block's static rows of the temperature and the compensated signal,
  // their branches and soak segments.
  std::vector<std::vector<double>> picked;
  std::vector<models::Branch> branch;
  std::vector<std::size_t> soak;
};

/// The model channels the survey's log has, in the model's order, and their sources.
std::vector<const ChannelModel*> ChannelsInLog(const ModelFile& model, const LogSurvey& survey) {
  std::vector<const ChannelModel*> out;
  for (const ChannelModel& c : model.channels)
    if (survey.Has(c.channel)) out.push_back(&c);
  return out;
}

/// A turned unit's static rows (a triad model: validator.cc StaticRows): its positions' row
/// ranges, and per channel the mean of the raw signal over them (the centre of its analysis).
struct StaticRanges {
  std::vector<std::pair<std::size_t, std::size_t>> ranges;  // [begin_row, end_row), in order
  std::size_t rows = 0;
  std::map<Column, double> centre;
};

/// The sums over the static rows of each of `channels` (in row order, as the whole path's mean).
class StaticSums : public chamber::RowConsumer {
 public:
  StaticSums(const StaticRanges& s, const std::vector<Column>& channels)
      : s_(s), channels_(channels), sums_(channels.size(), 0.0) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    const std::size_t end = first_row + chunk.rows();
    for (Column c : channels_)
      if (chunk[c].size() != chunk.rows())
        throw std::logic_error("StaticSums: a piece without its column");
    while (next_ < s_.ranges.size() && s_.ranges[next_].second <= first_row) ++next_;
    for (std::size_t k = next_; k < s_.ranges.size() && s_.ranges[k].first < end; ++k) {
      const std::size_t lo = std::max(s_.ranges[k].first, first_row);
      const std::size_t hi = std::min(s_.ranges[k].second, end);
      for (std::size_t c = 0; c < channels_.size(); ++c) {
        const std::vector<double>& x = chunk[channels_[c]];
        for (std::size_t r = lo; r < hi; ++r) sums_[c] += x[r - first_row];
      }
    }
  }
  double Sum(std::size_t c) const { return sums_[c]; }

 private:
  const StaticRanges& s_;
  const std::vector<Column>& channels_;
  std::vector<double> sums_;
  std::size_t next_ = 0;
};

/// The static rows of `positions` and the channels' centres over them (one more replay).
StaticRanges FindStaticRanges(const chamber::PositionAnalysis& positions, const FitFileRows& rows,
                              const std::vector<Column>& channels) {
  StaticRanges s;
  for (const chamber::Position& p : positions.positions) {
    s.ranges.emplace_back(p.begin_row, std::min(p.end_row, rows.rows()));
    s.rows += s.ranges.back().second - s.ranges.back().first;
  }
  if (s.rows < 2)
    throw InputError(rows.log().report.path,
                     "the model has the accelerometer triad (a turned unit) but this log "
                     "has no static position to validate its channels on");
  StaticSums sums(s, channels);
  std::vector<Column> read = {Column::kTime};  // a piece's rows are its times'
  read.insert(read.end(), channels.begin(), channels.end());
  ReplayLog(rows.survey(), sums, &read);
  for (std::size_t c = 0; c < channels.size(); ++c)
    s.centre[channels[c]] = sums.Sum(c) / static_cast<double>(s.rows);
  return s;
}

/// The last pass's state and the sink that feeds it. With `static_rows`, the channels are judged
/// on those rows only.
class ValidatePass {
 public:
  ValidatePass(const ModelFile& model, const ValidateOptions& o, const FitFileRows& rows,
               const StaticRanges* static_rows = nullptr, PositionRowSummer* summer = nullptr)
      : model_(model), rows_(rows), static_(static_rows), summer_(summer) {
    for (const ChannelModel* c : ChannelsInLog(model, rows.survey()))
      if (!sources_.count(c->temperature_source))
        sources_.emplace(c->temperature_source,
                         SegmentStreamed(rows, c->temperature_source, o.segmentation));
    const double n = static_cast<double>(rows.rows());
    ranges_.time_lo_s = rows.totals(Column::kTime).min;
    ranges_.time_hi_s = rows.totals(Column::kTime).max;
    for (const ChannelModel* c : ChannelsInLog(model, rows.survey())) {
      const ColumnTotals& temp = c->temperature_source == TemperatureSource::kLag
                                     ? rows.lag_totals()
                                     : rows.totals(*TemperatureColumn(c->temperature_source));
      PlotRanges r = ranges_;
      r.temp_lo_c = temp.min;
      r.temp_hi_c = temp.max;
      const double centre = static_ ? static_->centre.at(c->channel)
                                    : rows.totals(c->channel).sum / n;
      channels_.emplace(std::piecewise_construct, std::forward_as_tuple(c->channel),
                        std::forward_as_tuple(o, centre, r, static_ ? static_->rows : rows.rows(),
                                              rows.median_positive_step_s()));
    }
  }

  void Block(const chamber::ChamberLog& block, std::size_t first_row, LogModelInputs& inputs,
             const CompensationResult& r) {
    if (r.compensated.empty())
      throw InputError(rows_.log().report.path,
                       "none of the model's fitted channels is in this log");
    if (first_row == 0) {
      compensated_ = r.compensated;
      not_in_log_ = r.not_in_log;
    }
    rows_clamped_ += r.rows_clamped;
    const std::vector<double>& t = block.time();
    if (summer_) {  // the triad and gyro checks' sums (validator.cc: the same rows, in order)
      const bool gyros = HasGyros(block) && HasGyros(r.corrected);
      gyro_sums_ = (first_row == 0 || gyro_sums_) && gyros;
      summer_->Add(first_row, inputs.Smoothed(model_.accel_triad->temperature_source).temp_c,
                   gyros ? GyroSpans(block) : GyroColumns{},
                   gyros ? GyroSpans(r.corrected) : GyroColumns{});
    }
    for (auto& [source, s] : sources_) s.Label(first_row, block.rows());
    // The channels side by side (each touches only its own accumulators: the same results on
    // any number of threads); their inputs looked up first, on this thread.
    std::vector<Work> work;
    for (Column ch : compensated_) {
      const ChannelModel* cm = model_.Find(ch);
      if (!cm) continue;
      work.push_back({&channels_.at(ch), &sources_.at(cm->temperature_source),
                      &inputs.Smoothed(cm->temperature_source).temp_c, &r.corrected[ch],
                      &block[ch]});
    }
    if (!work.empty()) Range(*work.front().temp);
    if (static_) {
      StaticBlock(first_row, t, work);
      return;
    }
    models::ParallelFor(work.size(), 0, [&](std::size_t k) {
      const Work& w = work[k];
      StreamedChannel& c = *w.c;
      c.raw_block.resize(t.size());
      for (std::size_t i = 0; i < t.size(); ++i) c.raw_block[i] = (*w.raw)[i] - c.centre;
      models::HysteresisAccumulator::AddPair(c.compensated, *w.corrected, c.raw, c.raw_block,
                                             *w.temp, w.src->branch, t);
      if (c.plot) c.plot->Add(t, *w.temp, c.raw_block, *w.corrected, w.src->branch);
      Soaks(t, w.src->soak_segment, *w.corrected, &c);
    });
  }

  /// With a summer: whether it summed the gyros of every row (CheckGyroLog may use its sums).
  bool GyroSums() const { return gyro_sums_; }

  /// The log's summary and the channels' results (with static rows: rows_not_static too).
  void Finish(std::size_t log_index, LogSummary* summary,
              std::map<Column, std::vector<ChannelLogResult>>* per_channel) {
    const double step = rows_.median_positive_step_s();
    const double period = std::isnan(step) ? 0.0 : step;  // SamplePeriod's 0 without a step
    summary->rows = rows_.rows();
    if (static_) summary->rows_not_static = rows_.rows() - static_->rows;
    summary->rows_clamped = rows_clamped_;
    summary->not_in_log = not_in_log_;
    summary->temp_min_c = temp_min_;
    summary->temp_max_c = temp_max_;
    std::vector<Column> fitted;
    for (Column ch : compensated_) {
      const ChannelModel* cm = model_.Find(ch);
      if (!cm) continue;
      if (fitted.empty()) {
        const StreamedSource& src = sources_.at(cm->temperature_source);
        summary->heating_rows = src.heating;
        summary->cooling_rows = src.cooling;
        summary->soak_rows = src.soak;
        summary->segments = src.segments.size();
      }
      fitted.push_back(ch);
    }
    // The channels' estimates (the noise samples' medians, the Allan sums: ~40 ms a channel on
    // the 24 h log) on both cores: each channel's own accumulators, taken in order after.
    std::vector<ChannelLogResult> results(fitted.size());
    models::ParallelFor(fitted.size(), 0, [&](std::size_t k) {
      StreamedChannel& c = channels_.at(fitted[k]);
      ChannelLogResult& r = results[k];
      r.log = log_index;
      r.raw_centre = c.centre;
      r.compensated = c.compensated.Finish(std::nullopt, period);
      r.raw = c.raw.Finish(r.compensated.floor.noise_sigma, period);
      r.values = LogMetricValues(r.compensated, r.raw);
      r.allan = c.allan.Finish();
      if (c.plot) r.plot = c.plot->Finish();
    });
    for (std::size_t k = 0; k < fitted.size(); ++k)
      (*per_channel)[fitted[k]].push_back(std::move(results[k]));
  }

 private:
  struct Work {
    StreamedChannel* c;
    const StreamedSource* src;
    const std::vector<double>*temp, *corrected, *raw;
  };

  // The block's rows inside the static ranges to the channels (as Block does with every row).
  void StaticBlock(std::size_t first_row, const std::vector<double>& t,
                   const std::vector<Work>& work) {
    const std::size_t end = first_row + t.size();
    pick_.clear();
    while (next_range_ < static_->ranges.size() &&
           static_->ranges[next_range_].second <= first_row)
      ++next_range_;
    for (std::size_t k = next_range_; k < static_->ranges.size(); ++k) {
      const auto [b, e] = static_->ranges[k];
      if (b >= end) break;
      for (std::size_t r = std::max(b, first_row); r < std::min(e, end); ++r)
        pick_.push_back(r - first_row);
    }
    if (pick_.empty()) return;
    const auto picked = [&](const std::vector<double>& v, std::vector<double>* out) {
      out->resize(pick_.size());
      for (std::size_t i = 0; i < pick_.size(); ++i) (*out)[i] = v[pick_[i]];
    };
    picked(t, &t_static_);
    models::ParallelFor(work.size(), 0, [&](std::size_t k) {
      const Work& w = work[k];
      StreamedChannel& c = *w.c;
      c.picked.resize(3);
      std::vector<double>&temp = c.picked[0], &corrected = c.picked[1];
      picked(*w.temp, &temp);
      picked(*w.corrected, &corrected);
      c.raw_block.resize(pick_.size());
      for (std::size_t i = 0; i < pick_.size(); ++i)
        c.raw_block[i] = (*w.raw)[pick_[i]] - c.centre;
      c.branch.resize(pick_.size());
      c.soak.resize(pick_.size());
      for (std::size_t i = 0; i < pick_.size(); ++i) {
        c.branch[i] = w.src->branch[pick_[i]];
        c.soak[i] = w.src->soak_segment[pick_[i]];
      }
      models::HysteresisAccumulator::AddPair(c.compensated, corrected, c.raw, c.raw_block, temp,
                                             c.branch, t_static_);
      if (c.plot) c.plot->Add(t_static_, temp, c.raw_block, corrected, c.branch);
      Soaks(t_static_, c.soak, corrected, &c);
    });
  }

  // The rows' soak segments (`soak`, per row) to the channel's soak Allan, soak segment by soak
  // segment.
  static void Soaks(const std::vector<double>& t, const std::vector<std::size_t>& soak_segment,
                    const std::vector<double>& corrected, StreamedChannel* c) {
    for (std::size_t i = 0; i < t.size(); ++i) {
      const std::size_t soak = soak_segment[i];
      if (soak != c->open_soak) {
        if (c->open_soak != StreamedSource::kNoSoak) c->allan.EndSoak();
        if (soak != StreamedSource::kNoSoak) c->allan.BeginSoak();
        c->open_soak = soak;
      }
      if (soak != StreamedSource::kNoSoak) c->allan.Add(t[i], corrected[i]);
    }
  }

  // The first source's smoothed temperature range (SummariseSource's picks).
  void Range(const std::vector<double>& temp) {
    for (double x : temp) {
      if (!any_temp_ || x < temp_min_) temp_min_ = x;
      if (!any_temp_ || !(x < temp_max_)) temp_max_ = x;
      any_temp_ = true;
    }
  }

  const ModelFile& model_;
  const FitFileRows& rows_;
  const StaticRanges* static_ = nullptr;
  PositionRowSummer* summer_ = nullptr;
  bool gyro_sums_ = false;           // every block had the three gyros raw and compensated
  std::size_t next_range_ = 0;       // the first static range not behind the block
  std::vector<std::size_t> pick_;    // the block's static rows (indices in the block)
  std::vector<double> t_static_;     // their times
  PlotRanges ranges_;
  std::map<TemperatureSource, StreamedSource> sources_;
  std::map<Column, StreamedChannel> channels_;
  std::vector<Column> compensated_, not_in_log_;
  std::size_t rows_clamped_ = 0;
  double temp_min_ = 0.0, temp_max_ = 0.0;
  bool any_temp_ = false;
};

}  // namespace

void Validator::AddFile(const std::string& path, const chamber::ReadOptions& read,
                        chamber::ChamberLog* read_log) {
  if (!CanStreamCompensation(model_))
    throw WholeLogNeeded(
        "the lag model has no decimation (decimate_s 0): its chain runs at every row");
  if (options_.compensate.lag_temperature_c)
    throw WholeLogNeeded("a lag-predicted temperature was given");
  FitFileRows rows(path, read);
  if (rows.rows() < 2)
    throw InputError(rows.log().report.path, "at least 2 rows are needed to validate");
  const std::vector<const ChannelModel*> in_log = ChannelsInLog(model_, rows.survey());
  if (in_log.empty())
    throw InputError(rows.log().report.path, "none of the model's fitted channels is in this log");
  // A stage on the lag-predicted temperature: the lag model run once on the drive's block means,
  // the prediction's block means and totals (two replays); the compensating pass predicts its rows.
  if (ModelUsesLag(model_)) rows.UseLagTemperature(model_.lag->model);
  // A turned unit (a triad model): its positions from every row (two replays: the whole log's),
  // its channels judged on their rows (one more replay for the raw signals' centres there).
  const LogSurvey& sv = rows.survey();
  std::optional<chamber::PositionAnalysis> positions;
  std::optional<StaticRanges> static_rows;
  std::optional<PositionRowSummer> summer;
  if (model_.accel_triad && sv.Has(Column::kAccelX) && sv.Has(Column::kAccelY) &&
      sv.Has(Column::kAccelZ)) {
    positions = rows.Positions(chamber::PositionOptions{});
    std::vector<Column> channels;
    for (const ChannelModel* c : in_log) channels.push_back(c->channel);
    static_rows = FindStaticRanges(*positions, rows, channels);
    summer.emplace(*positions);
  }
  CompensateOptions copt = options_.compensate;
  copt.sensor_channels_only = true;
  ValidatePass pass(model_, options_, rows, static_rows ? &*static_rows : nullptr,
                    summer ? &*summer : nullptr);
  CompensationStream stream(
      model_, copt, rows.survey(),
      [&](const chamber::ChamberLog& block, std::size_t first_row, LogModelInputs& inputs,
          const CompensationResult& r) { pass.Block(block, first_row, inputs, r); },
      rows.lag());
  ReplayLog(rows.survey(), stream, nullptr, stream.ahead());
  stream.Finish();
  LogSummary summary;
  summary.read_report = chamber::ToJson(rows.log().report);
  pass.Finish(logs_.size(), &summary, &per_channel_);
  if (positions) AddPositionChecks(*positions, summer->sums(), pass.GyroSums(), logs_.size());
  logs_.push_back(std::move(summary));
  if (read_log) *read_log = rows.log();
}

}  // namespace thermocal::cli
