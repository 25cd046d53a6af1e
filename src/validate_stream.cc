// Validator::AddFile: validate of a regular file in streamed passes (validate_stream.h).
#include "validate_stream.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string_view>
#include <tuple>
#include <utility>

#include "chamber/input_error.h"
#include "chamber/segmentation.h"
#include "compensate_stream.h"
#include "fit_pipeline.h"
#include "fit_stream.h"
#include "log_passes.h"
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
  const chamber::ChamberLog& decimated = rows.decimated();
  const Column column = *TemperatureColumn(source);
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
};

/// The model channels the survey's log has, in the model's order, and their sources.
std::vector<const ChannelModel*> ChannelsInLog(const ModelFile& model, const LogSurvey& survey) {
  std::vector<const ChannelModel*> out;
  for (const ChannelModel& c : model.channels)
    if (survey.Has(c.channel)) out.push_back(&c);
  return out;
}

/// The last pass's state and the sink that feeds it.
class ValidatePass {
 public:
  ValidatePass(const ModelFile& model, const ValidateOptions& o, const FitFileRows& rows)
      : model_(model), rows_(rows) {
    for (const ChannelModel* c : ChannelsInLog(model, rows.survey()))
      if (!sources_.count(c->temperature_source))
        sources_.emplace(c->temperature_source,
                         SegmentStreamed(rows, c->temperature_source, o.segmentation));
    const double n = static_cast<double>(rows.rows());
    ranges_.time_lo_s = rows.totals(Column::kTime).min;
    ranges_.time_hi_s = rows.totals(Column::kTime).max;
    for (const ChannelModel* c : ChannelsInLog(model, rows.survey())) {
      const ColumnTotals& temp = rows.totals(*TemperatureColumn(c->temperature_source));
      PlotRanges r = ranges_;
      r.temp_lo_c = temp.min;
      r.temp_hi_c = temp.max;
      channels_.emplace(std::piecewise_construct, std::forward_as_tuple(c->channel),
                        std::forward_as_tuple(o, rows.totals(c->channel).sum / n, r, rows.rows(),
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
    for (auto& [source, s] : sources_) s.Label(first_row, block.rows());
    // The channels side by side (each touches only its own accumulators: the same results on
    // any number of threads); their inputs looked up first, on this thread.
    struct Work {
      StreamedChannel* c;
      const StreamedSource* src;
      const std::vector<double>*temp, *corrected, *raw;
    };
    std::vector<Work> work;
    for (Column ch : compensated_) {
      const ChannelModel* cm = model_.Find(ch);
      if (!cm) continue;
      work.push_back({&channels_.at(ch), &sources_.at(cm->temperature_source),
                      &inputs.Smoothed(cm->temperature_source).temp_c, &r.corrected[ch],
                      &block[ch]});
    }
    if (!work.empty()) Range(*work.front().temp);
    models::ParallelFor(work.size(), 0, [&](std::size_t k) {
      const Work& w = work[k];
      StreamedChannel& c = *w.c;
      c.raw_block.resize(t.size());
      for (std::size_t i = 0; i < t.size(); ++i) c.raw_block[i] = (*w.raw)[i] - c.centre;
      models::HysteresisAccumulator::AddPair(c.compensated, *w.corrected, c.raw, c.raw_block,
                                             *w.temp, w.src->branch, t);
      if (c.plot) c.plot->Add(t, *w.temp, c.raw_block, *w.corrected, w.src->branch);
      Soaks(*w.src, t, *w.corrected, &c);
    });
  }

  /// The log's summary and the channels' results.
  void Finish(std::size_t log_index, LogSummary* summary,
              std::map<Column, std::vector<ChannelLogResult>>* per_channel) {
    const double step = rows_.median_positive_step_s();
    const double period = std::isnan(step) ? 0.0 : step;  // SamplePeriod's 0 without a step
    summary->rows = rows_.rows();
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
  // The block's soak rows to the channel's soak Allan, soak segment by soak segment.
  static void Soaks(const StreamedSource& src, const std::vector<double>& t,
                    const std::vector<double>& corrected, StreamedChannel* c) {
    for (std::size_t i = 0; i < t.size(); ++i) {
      const std::size_t soak = src.soak_segment[i];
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
    throw WholeLogNeeded("the lag-predicted temperature integrates the lag model over every row");
  if (model_.accel_triad)
    throw WholeLogNeeded("the accelerometer triad (static positions, triad and gyro checks)");
  if (options_.compensate.lag_temperature_c)
    throw WholeLogNeeded("a lag-predicted temperature was given");
  const FitFileRows rows(path, read);
  if (rows.rows() < 2)
    throw InputError(rows.log().report.path, "at least 2 rows are needed to validate");
  if (ChannelsInLog(model_, rows.survey()).empty())
    throw InputError(rows.log().report.path, "none of the model's fitted channels is in this log");
  CompensateOptions copt = options_.compensate;
  copt.sensor_channels_only = true;
  ValidatePass pass(model_, options_, rows);
  CompensationStream stream(
      model_, copt, rows.survey(),
      [&](const chamber::ChamberLog& block, std::size_t first_row, LogModelInputs& inputs,
          const CompensationResult& r) { pass.Block(block, first_row, inputs, r); });
  ReplayLog(rows.survey(), stream, nullptr, stream.ahead());
  stream.Finish();
  LogSummary summary;
  summary.read_report = chamber::ToJson(rows.log().report);
  pass.Finish(logs_.size(), &summary, &per_channel_);
  logs_.push_back(std::move(summary));
  if (read_log) *read_log = rows.log();
}

}  // namespace thermocal::cli
