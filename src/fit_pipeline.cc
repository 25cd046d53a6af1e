#include "fit_pipeline.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <optional>
#include <span>
#include <utility>

#include "chamber/input_error.h"
#include "fit_orientation.h"
#include "model_inputs.h"
#include "thermal_models/parallel.h"
#include "thermal_models/rate_probe.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

TemperatureSource DefaultSource(const std::vector<const chamber::ChamberLog*>& logs) {
  for (chamber::Column c : chamber::kTemperatureColumns) {
    bool all = true;
    for (const auto* l : logs) all = all && l->Has(c);
    if (all) return SourceOfColumn(c);
  }
  throw chamber::InputError(logs.front()->report.path,
                            "no temperature column (sensor, case or chamber) common to all logs");
}

}  // namespace

bool FitPipelineOptions::IsValid(std::string* why) const {
  if (!fit.IsValid(why)) return false;
  if (!reduction.IsValid(why)) return false;
  if (!motion.IsValid(why)) return false;
  if (!segmentation.IsValid(why)) return false;
  if (!structure_lag.IsValid(why)) return false;
  if (!map.IsValid(why)) return false;
  if (prior && !(structure_tau_s && *structure_tau_s == 0)) {
    if (why) *why = "a MAP fit with a prior needs the structure lag off";
    return false;
  }
  if (prior)
    for (chamber::Column c : channels)
      if (!prior->Find(c)) {
        if (why) *why = fmt::format("the prior has no {}", chamber::ColumnName(c));
        return false;
      }
  if (prior && channels.empty()) {
    if (why) *why = "a MAP fit with a prior needs the channels (the prior's)";
    return false;
  }
  if (!positions.IsValid(why)) return false;
  if (!trust.IsValid(why)) return false;
  if (!triad.IsValid(why)) return false;
  if (!gyro_g.IsValid(why)) return false;
  if (!gyro_rate.IsValid(why)) return false;
  if (structure_tau_s && !(*structure_tau_s >= 0 && std::isfinite(*structure_tau_s))) {
    if (why) *why = fmt::format("structure lag {} s must be >= 0", *structure_tau_s);
    return false;
  }
  for (chamber::Column c : channels)
    if (!chamber::IsSensorChannel(c)) {
      if (why) *why = fmt::format("{} is not a sensor channel", chamber::ColumnName(c));
      return false;
    }
  return true;
}

namespace {

// FitLogs' stages, in the order it runs them. Each takes what it needs and returns what the next
// ones use; `Say` is the progress callback (nothing when absent).

using Say = std::function<void(const std::string&)>;

// The temperature source: given, else the first thermometer column common to all logs; for kLag
// the lag model and every log's prediction must be given.
TemperatureSource ResolveSource(const std::vector<const chamber::ChamberLog*>& logs,
                                const FitPipelineOptions& options) {
  const TemperatureSource source = options.temperature ? *options.temperature : DefaultSource(logs);
  if (source == TemperatureSource::kLag &&
      (options.lag_temperature_c.size() != logs.size() || !options.lag))
    throw std::invalid_argument(
        "FitLogs: temperature source lag needs a lag model and the "
        "lag-predicted temperature of every log");
  return source;
}

// The channels to fit: given, else every sensor channel present in all logs; every log must have
// each of them.
std::vector<chamber::Column> ResolveChannels(const std::vector<const chamber::ChamberLog*>& logs,
                                             const FitPipelineOptions& options) {
  std::vector<chamber::Column> channels = options.channels;
  if (channels.empty()) {
    for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
      const chamber::Column c = chamber::SensorChannel(i);
      bool all = true;
      for (const auto* l : logs) all = all && l->Has(c);
      if (all) channels.push_back(c);
    }
    if (channels.empty())
      throw chamber::InputError(logs.front()->report.path,
                                "no gyro or accelerometer column common to all logs");
  }
  for (const auto* l : logs)
    for (chamber::Column c : channels)
      if (!l->Has(c))
        throw chamber::InputError(l->report.path,
                                  fmt::format("the log has no {} column", chamber::ColumnName(c)));
  return channels;
}

// Static positions of every log, with the source's column as their temperature where the log has
// it: a change of orientation is refused (or cut to the dominant one) before the heavy work.
// The static positions of every log (a streamed one's from its decimated rows). When the unit is
// turned over the logs (or the triad is asked for), a streamed log's are then found again from
// every row: the triad's and G's observations, and the positions' rows, are the whole log's.
//
// Also (AllPositions::on_source) the positions with the temperature of the source, the triad's and
// G's observations: for the lag prediction its mean, min and max over each position's rows (a
// streamed log's from every row: StreamedRows::PositionsOnLagTemperature).
struct AllPositions {
  std::vector<chamber::PositionAnalysis> found, on_source;
};

std::vector<chamber::PositionAnalysis> OnSource(const std::vector<chamber::PositionAnalysis>& found,
                                                const std::vector<bool>& from_rows,
                                                const FitPipelineOptions& options,
                                                TemperatureSource source,
                                                const std::vector<StreamedRows*>& streamed) {
  if (source != TemperatureSource::kLag) return found;
  std::vector<chamber::PositionAnalysis> out;
  for (std::size_t li = 0; li < found.size(); ++li)
    out.push_back(from_rows[li] ? streamed[li]->PositionsOnLagTemperature(found[li])
                                : PositionsWithLagTemperature(found[li],
                                                              options.lag_temperature_c.at(li)));
  return out;
}

AllPositions FindAllPositions(const std::vector<const chamber::ChamberLog*>& logs,
                              const FitPipelineOptions& options, TemperatureSource source,
                              const std::vector<StreamedRows*>& streamed, const Say& say) {
  chamber::PositionOptions po = options.positions;
  if (const auto col = TemperatureColumn(source)) po.temperature = *col;
  std::vector<chamber::PositionAnalysis> positions;
  std::vector<chamber::PositionOptions> per_log;
  for (const auto* l : logs) {
    say(fmt::format("log {}: finding static positions", l->report.path));
    chamber::PositionOptions lo = po;
    if (lo.temperature && !l->Has(*lo.temperature)) lo.temperature.reset();
    positions.push_back(chamber::FindPositions(*l, lo));
    per_log.push_back(lo);
  }
  std::vector<bool> from_rows(logs.size(), false);
  const auto done = [&] {
    AllPositions all;
    all.on_source = OnSource(positions, from_rows, options, source, streamed);
    all.found = std::move(positions);
    return all;
  };
  if (std::none_of(streamed.begin(), streamed.end(), [](auto* s) { return s; })) return done();
  std::vector<const chamber::PositionAnalysis*> ptrs;
  for (const auto& p : positions) ptrs.push_back(&p);
  if (options.orientation != OrientationPolicy::kTriad &&
      chamber::GroupOrientations(ptrs, po.angle_threshold_deg).size() < 2)
    return done();
  for (std::size_t li = 0; li < logs.size(); ++li) {
    if (!streamed[li]) continue;
    say(fmt::format("log {}: the unit is turned{}: its static positions from every row (two "
                    "more passes over the spill{})",
                    logs[li]->report.path, logs.size() > 1 ? " over the logs" : "",
                    source == TemperatureSource::kLag ? ", one for their lag temperatures" : ""));
    positions[li] = streamed[li]->Positions(per_log[li]);
    from_rows[li] = true;
  }
  return done();
}

// The model file's header: orientation, sensor identity, provenance, the dT/dt polynomial order
// and the lag model (the channels and inputs follow).
void StartModelFile(const std::vector<const chamber::ChamberLog*>& logs,
                    const FitPipelineOptions& options, const OrientationRecord& orientation,
                    const std::string& command_line, ModelFile* mf) {
  mf->orientation = orientation;
  if (SensorIdentity id = CombineIdentities(logs); !id.Empty()) mf->sensor = std::move(id);
  mf->provenance.tool_version = THERMOCAL_VERSION;
  mf->provenance.command_line = command_line;
  mf->provenance.created_utc = UtcNow();
  mf->derivative_poly_order = options.segmentation.derivative_poly_order;
  mf->lag = options.lag;
}

// The temperature source of each log (model_inputs.h): a column, or the lag prediction standing
// for the sensor temperature, smoothed, differentiated and segmented like one (as validate does).
std::vector<TemperatureSignal> TemperatureSignals(
    const std::vector<const chamber::ChamberLog*>& logs, const FitPipelineOptions& options,
    TemperatureSource source) {
  std::vector<TemperatureSignal> signals;
  for (std::size_t li = 0; li < logs.size(); ++li) {
    if (source == TemperatureSource::kLag &&
        options.lag_temperature_c[li].size() != logs[li]->rows())
      throw std::invalid_argument("FitLogs: lag temperature of a different length than the log");
    signals.push_back(TemperatureSignal::Of(
        *logs[li], source,
        source == TemperatureSource::kLag ? &options.lag_temperature_c[li] : nullptr));
  }
  return signals;
}

// Segments the temperature signal of a log with the segmentation options (on its column).
chamber::Segmentation SegmentSignal(const chamber::ChamberLog& log, const TemperatureSignal& signal,
                                    const FitPipelineOptions& options, const Say& say) {
  // A streamed log's decimated form has fewer rows than its file (StreamedRows).
  const std::size_t read = log.report.rows_read;
  say(fmt::format("log {}: {} rows{}: smoothing temperature, segmenting", log.report.path,
                  read > log.rows() ? read : log.rows(),
                  read > log.rows() ? fmt::format(" ({} block means)", log.rows()) : ""));
  chamber::SegmentationOptions so = options.segmentation;
  so.temperature = signal.column();
  return chamber::SegmentLog(signal.log(), so);
}

// The smoothing window of the model's T and dT/dt, and the segmentations computed on the way.
struct ModelWindow {
  double window_s = 0;  ///< [s]
  /// Per log, with auto_model_window: its segmentation (taken by the reduction), else nullopt.
  std::vector<std::optional<chamber::Segmentation>> segmentations;
};

// The segmentation's window, or (auto) the shortest every log's thermometer allows
// (chamber::ChooseDerivativeWindow on its typical ramp rate), with a note per log.
ModelWindow ChooseModelWindow(const std::vector<const chamber::ChamberLog*>& logs,
                              const std::vector<TemperatureSignal>& signals,
                              const std::vector<StreamedRows*>& streamed,
                              const FitPipelineOptions& options, const Say& say,
                              std::vector<std::string>* window_notes) {
  ModelWindow w;
  w.segmentations.resize(logs.size());
  w.window_s = options.segmentation.derivative_window_s;
  if (!options.auto_model_window) return w;
  w.window_s = 0;
  for (std::size_t li = 0; li < logs.size(); ++li) {
    w.segmentations[li] = SegmentSignal(*logs[li], signals[li], options, say);
    const double rate = chamber::TypicalRampRate(*w.segmentations[li]);
    const chamber::WindowChoice choice =
        streamed[li]
            ? streamed[li]->ChooseWindow(signals[li].column(), rate)
            : chamber::ChooseDerivativeWindow(signals[li].time(), signals[li].values(), rate);
    w.window_s = std::max(w.window_s, choice.window_s);
    window_notes->push_back(fmt::format("{}: dT/dt window {:.0f} s: {}", logs[li]->report.path,
                                        choice.window_s, choice.reason));
  }
  return w;
}

// The reduced observations of all logs, pooled per channel.
struct PooledObservations {
  std::vector<models::FitData> data;  ///< per channel
  std::vector<std::size_t> records;   ///< first observation of each log (the same in every channel)
  std::vector<SegmentMetrics> segment_table;
  int next_segment = 0, next_block = 0;
};

// The model inputs of one log: the segmentation's smoothing taken over when the model's window is
// the segmentation's, else smoothed again with the model's window.
ModelInputs LogInputs(const TemperatureSignal& signal, TemperatureSource source,
                      chamber::Segmentation* seg, double model_window_s,
                      const FitPipelineOptions& options) {
  // SegmentLog smoothed the signal with derivative_window_s / derivative_poly_order and
  // BreakRows of its log: when the model's window is the same, exactly what
  // SmoothModelInputs(signal, mf.derivative_window_s, mf.derivative_poly_order) computes
  // (compensate's path), so it is taken over instead of computed a second time.
  const bool same_window = model_window_s == options.segmentation.derivative_window_s;
  if (!same_window) seg->smoothed = chamber::SmoothedSignal{};  // freed before the new smoothing
  return same_window ? ModelInputsFromSmoothed(source, std::move(seg->smoothed))
                     : SmoothModelInputs(signal, model_window_s,
                                         options.segmentation.derivative_poly_order);
}

// The row spans of a log's segments (cut to the chosen orientation's rows when given), and per
// span the index of its segment.
struct LogSpans {
  std::vector<models::RowSpan> spans;
  std::vector<std::size_t> segment;
  std::size_t rows = 0;  ///< rows inside the spans
};

LogSpans SpansOf(const chamber::Segmentation& seg, const std::optional<RowRanges>& ranges) {
  LogSpans s;
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const chamber::Segment& sg = seg.segments[i];
    s.spans.push_back({sg.begin_row, sg.end_row, sg.kind});
    s.segment.push_back(i);
  }
  if (ranges) CutToRanges(*ranges, &s.spans, &s.segment);
  for (const models::RowSpan& sp : s.spans) s.rows += sp.end_row - sp.begin_row;
  return s;
}

// What one log adds to the fit: its segments in the segment table, motion rejection over every
// gyro/accelerometer column present, its reduced observations appended to each channel's, and
// its provenance record. Returns its report.
// The segment table entries of a log's spans (before its observations are reduced).
void AddSegments(std::size_t li, const chamber::Segmentation& seg, const LogSpans& spans,
                 PooledObservations* pooled) {
  for (std::size_t i = 0; i < spans.spans.size(); ++i) {
    const chamber::Segment& sg = seg.segments[spans.segment[i]];
    pooled->segment_table.push_back({li, spans.segment[i], sg.kind, 0, 0.0});
  }
}

// A log's reduced observations `part` appended to each channel's, its provenance record and its
// report. `rows`: the log's rows (of the file, for a streamed log).
FitLogReport AddObservations(const chamber::ChamberLog& log, std::size_t rows,
                             const chamber::Segmentation& seg, const LogSpans& spans,
                             const models::MotionSummary& motion,
                             const std::vector<models::FitData>& part, const Say& say,
                             PooledObservations* pooled, ModelFile* mf) {
  FitLogReport rep;
  rep.path = log.report.path;
  rep.rows = rows;
  rep.segments = seg.segments.size();
  rep.motion = motion;
  rep.rows_rejected_motion = rep.motion.rows_rejected;
  if (!pooled->data.empty()) pooled->records.push_back(pooled->data[0].size());
  for (std::size_t c = 0; c < pooled->data.size(); ++c) pooled->data[c].Append(part[c]);
  InputProvenance ip;
  ip.path = log.report.path;
  ip.sha256 = log.report.sha256;
  ip.rows_read = log.report.rows_read > 0 ? log.report.rows_read : rows;
  ip.lines_skipped = log.report.lines_skipped;
  ip.rows_rejected_motion = rep.rows_rejected_motion;
  ip.rows_used = spans.rows - rep.rows_rejected_motion;
  ip.rows_other_orientation = rows - spans.rows;
  mf->provenance.inputs.push_back(ip);
  say(fmt::format("log {}: {} segments, {} rows rejected as motion, {} observations per channel",
                  log.report.path, rep.segments, rep.rows_rejected_motion,
                  part.empty() ? 0 : part[0].size()));
  return rep;
}

FitLogReport ReduceLog(const chamber::ChamberLog& log, std::size_t li,
                       const std::vector<chamber::Column>& channels, const ModelInputs& in,
                       const chamber::Segmentation& seg, const LogSpans& spans,
                       const FitPipelineOptions& options, const Say& say,
                       PooledObservations* pooled, ModelFile* mf) {
  AddSegments(li, seg, spans, pooled);
  std::vector<std::span<const double>> all_channels;
  for (int i = 0; i < chamber::kNumSensorChannels; ++i)
    if (log.Has(chamber::SensorChannel(i)))
      all_channels.emplace_back(log[chamber::SensorChannel(i)]);
  std::vector<uint8_t> keep;
  const models::MotionSummary motion =
      models::RejectMotion(log.time(), all_channels, spans.spans, options.motion, &keep);
  std::vector<std::span<const double>> fit_channels;
  for (chamber::Column c : channels) fit_channels.emplace_back(log[c]);
  std::vector<models::FitData> part;
  models::ReduceRows(log.time(), in.temp_c, in.dtdt_c_per_s, fit_channels, spans.spans, keep,
                     options.reduction, &pooled->next_segment, &pooled->next_block, &part);
  return AddObservations(log, log.rows(), seg, spans, motion, part, say, pooled, mf);
}

// The same for a streamed log (StreamedRows: its segments mapped to its rows).
FitLogReport ReduceStreamedLog(const chamber::ChamberLog& decimated, StreamedRows& rows,
                               std::size_t li, const std::vector<chamber::Column>& channels,
                               chamber::Column temperature, double window_s,
                               const chamber::Segmentation& seg, const LogSpans& spans,
                               const GyroGRows& gyro_g, const FitPipelineOptions& options,
                               const Say& say, PooledObservations* pooled, ModelFile* mf) {
  AddSegments(li, seg, spans, pooled);
  say(fmt::format("log {}: {} rows: motion rejection and reduction as the rows stream past",
                  decimated.report.path, rows.rows()));
  std::vector<models::FitData> part;
  const models::MotionSummary motion = rows.Reduce(
      temperature, window_s, options.segmentation.derivative_poly_order, channels, spans.spans,
      options.motion, options.reduction, gyro_g, &pooled->next_segment, &pooled->next_block,
      &part);
  return AddObservations(decimated, rows.rows(), seg, spans, motion, part, say, pooled, mf);
}

// A segmentation of a streamed log's decimated form on the log's rows (the segments cover every
// decimated row once, in order, so they cover every row once).
void MapToRows(const StreamedRows& rows, chamber::Segmentation* seg) {
  seg->smoothed = chamber::SmoothedSignal{};  // of the decimated rows: not the model's
  for (chamber::Segment& s : seg->segments) {
    s.begin_row = rows.FirstRow(s.begin_row);
    s.end_row = rows.FirstRow(s.end_row);
  }
}

// One log's observations on the orientation's rows `ranges` (nullopt: every row), whole or
// streamed; with G the gyro channels' offsets are fitted on ω − C(n) (gyro_g_pipeline.h).
FitLogReport ReduceOneLog(const chamber::ChamberLog& log, StreamedRows* streamed, std::size_t li,
                          const std::vector<chamber::Column>& channels,
                          const TemperatureSignal& signal, TemperatureSource source,
                          chamber::Segmentation seg, double window_s,
                          const std::optional<RowRanges>& ranges,
                          const FitPipelineOptions& options, const Say& say,
                          PooledObservations* pooled, ModelFile* mf) {
  if (streamed) {
    MapToRows(*streamed, &seg);
    const GyroGRows without_g{mf->gyro_g ? &*mf->accel_triad : nullptr,
                              mf->gyro_g ? &*mf->gyro_g : nullptr};
    FitLogReport report =
        ReduceStreamedLog(log, *streamed, li, channels, signal.column(), window_s, seg,
                          SpansOf(seg, ranges), without_g, options, say, pooled, mf);
    streamed->Release();
    return report;
  }
  const ModelInputs in = LogInputs(signal, source, &seg, window_s, options);
  const LogSpans spans = SpansOf(seg, ranges);
  const std::optional<chamber::ChamberLog> without_g =
      mf->gyro_g ? std::optional(LogWithoutGyroG(*mf->accel_triad, *mf->gyro_g, log, in.temp_c))
                 : std::nullopt;
  return ReduceLog(without_g ? *without_g : log, li, channels, in, seg, spans, options, say,
                   pooled, mf);
}

// The structure lag: one for the unit, searched over all channels together (before the channels'
// own fits), or fixed.
std::vector<models::StructureLagFit> StructureLags(const PooledObservations& pooled,
                                                   const FitPipelineOptions& options,
                                                   const Say& say) {
  const std::size_t nc = pooled.data.size();
  std::vector<models::StructureLagFit> lags(nc);
  if (!options.structure_tau_s) {
    say(fmt::format("searching the structure lag ({} channels)", nc));
    std::vector<const models::FitData*> ptrs;
    for (const auto& d : pooled.data) ptrs.push_back(&d);
    return models::FitStructureLag(ptrs, pooled.records, options.fit, options.structure_lag,
                                   models::DefaultThreads());
  }
  for (auto& l : lags) {
    l.tau_s = *options.structure_tau_s;
    l.kept = l.tau_s > 0;
    l.reason = l.kept ? fmt::format("structure lag fixed at {} s", l.tau_s) : std::string();
  }
  return lags;
}

// The MAP fit of `channel` in the model's "prior" block (prior_record.h) and its selection note.
void RecordPrior(const PriorFile& prior, const models::MapFitOptions& map, chamber::Column channel,
                 const models::MapFitResult& fit, ChannelModel* cm, FitPipelineResult* result) {
  if (!result->model.prior) {
    PriorRecord r;
    r.path = prior.source_path;
    r.sha256 = prior.source_sha256;
    r.units = prior.units.size();
    for (const PriorUnit& u : prior.units) r.unit_names.push_back(u.name);
    r.range_c = {prior.range.t_min_c, prior.range.t_max_c};
    r.range_tolerance_c = map.range_tolerance_c;
    result->model.prior = std::move(r);
  }
  PriorChannelRecord rec;
  rec.channel = channel;
  for (int k = 0; k < cm->model.layout().size(); ++k)
    rec.names.push_back(cm->model.layout().Name(k));
  rec.prior_weight = fit.prior_weight;
  rec.sample_sigma = fit.sample_sigma;
  rec.noise_iterations = fit.noise_iterations;
  result->model.prior->channels.push_back(std::move(rec));
  cm->excluded.push_back(fmt::format(
      "terms fixed by the population prior (fit --prior): {} on [{:.2f}, {:.2f}] degC, MAP fit",
      cm->model.terms().Label(), prior.range.t_min_c, prior.range.t_max_c));
}

// The channels are fitted independently, by up to DefaultThreads() worker threads taking them in
// order (models::ParallelForOrdered). Progress and results stay those of the sequential run: the
// calling thread reports "fitting ..." and takes the results (or the first error) channel by
// channel in order; the progress callback is only ever called from it.
void FitChannels(const std::vector<chamber::Column>& channels, TemperatureSource source,
                 const PooledObservations& pooled, const std::vector<models::StructureLagFit>& lags,
                 const FitPipelineOptions& options, const Say& say, FitPipelineResult* result) {
  const std::size_t nc = channels.size();
  const std::vector<models::FitData>& data = pooled.data;
  std::vector<models::OffsetFitResult> fits(nc);
  std::vector<models::MapFitResult> maps(nc);
  std::vector<std::optional<models::RateProbe>> probes(nc);
  std::vector<std::string> probe_notes(nc);
  auto fit_channel = [&](std::size_t c) {  // on a worker thread
    try {
      if (options.prior) {
        maps[c] = models::FitOffsetMap(data[c], options.prior->Find(channels[c])->prior,
                                       options.fit, options.map);
        fits[c] = maps[c].fit;
      } else if (lags[c].kept)
        fits[c] = models::FitOffset(
            models::WithStructureLag(data[c], pooled.records, lags[c].tau_s), options.fit);
      else
        fits[c] = models::FitOffset(data[c], options.fit);
    } catch (const models::FitError& e) {
      throw models::FitError(e.kind(),
                             fmt::format("{}: {}", chamber::ColumnName(channels[c]), e.what()));
    }
    try {  // a fleet statistic: the channel's model stands without it
      probes[c] = models::ProbeRate(data[c], fits[c].summary.terms, options.fit);
    } catch (const models::FitError& e) {
      probe_notes[c] = fmt::format("no dT/dt rate probe: {}", e.what());
    }
  };
  auto say_fitting = [&](std::size_t c) {
    say(fmt::format("fitting {} ({} observations)", chamber::ColumnName(channels[c]),
                    data[c].size()));
  };
  auto take = [&](std::size_t c) {  // on the calling thread, in channel order
    const models::OffsetFitResult& fit = fits[c];
    ChannelModel cm =
        MakeChannelModel(channels[c], source, fit, pooled.segment_table, options.trust);
    cm.structure_tau_s = lags[c].kept ? lags[c].tau_s : 0.0;
    cm.structure_lag_note = lags[c].reason;
    cm.structure_lag_trials = lags[c].trials;
    cm.loss = options.fit.loss;
    cm.weighting = options.fit.weighting;
    cm.rate_probe = probes[c];
    cm.rate_probe_note = probe_notes[c];
    if (options.prior) RecordPrior(*options.prior, options.map, channels[c], maps[c], &cm, result);
    result->model.channels.push_back(std::move(cm));
    result->summaries.push_back(fit.summary);
    if (c + 1 < nc) say_fitting(c + 1);
  };
  if (nc > 0) say_fitting(0);
  models::ParallelForOrdered(nc, models::DefaultThreads(), fit_channel, take);
}

// The accelerometer triad (triad_pipeline.h) from every static position, or the refusal: under
// kAuto an InputError with the turned-unit message and the triad's reason, under kTriad the
// triad's FitError.
TriadRecord FitTriadOrRefuse(const std::vector<const chamber::ChamberLog*>& logs,
                             const std::vector<chamber::PositionAnalysis>& on_source,
                             TemperatureSource source, const FitPipelineOptions& options,
                             const OrientationChoice& orientation, bool has_accelerometer,
                             const Say& say) {
  const bool asked = options.orientation == OrientationPolicy::kTriad;
  if (!has_accelerometer)
    throw chamber::InputError(logs.front()->report.path,
                              "the accelerometer triad needs accel_x, accel_y and accel_z among "
                              "the fitted channels");
  try {
    return FitAccelTriad(logs, on_source, source, options.triad, say);
  } catch (const models::FitError& e) {
    if (asked) throw models::FitError(e.kind(), fmt::format("accelerometer triad: {}", e.what()));
    throw chamber::InputError(
        logs.front()->report.path,
        fmt::format("{}; the accelerometer triad from all positions (scale factors, "
                    "non-orthogonality and offsets against temperature) was tried and refused: {}",
                    orientation.refusal, e.what()));
  }
}

// The gyro scale from rate-table steps (gyro_rate_pipeline.h) when the table's rates are given,
// after the gyros' offset models (the scale applies to the gyro minus its offset); otherwise a
// hint when the logs have rate steps.
// The rate steps of each streamed log from every row (two passes over its spill, before its
// reduction releases it), with FitGyroScale's step options, when the table's rates are given and
// the source is a thermometer (else FitGyroScale refuses); nullopt for the others.
std::vector<std::optional<chamber::RateStepAnalysis>> StreamedRateSteps(
    const std::vector<const chamber::ChamberLog*>& logs,
    const std::vector<StreamedRows*>& streamed, TemperatureSource source,
    const FitPipelineOptions& options, const Say& say) {
  std::vector<std::optional<chamber::RateStepAnalysis>> steps(logs.size());
  const std::optional<chamber::Column> column = TemperatureColumn(source);
  if (options.gyro_rate.table_rates_dps.empty() || !column) return steps;
  chamber::RateStepOptions o = options.gyro_rate.steps;
  o.temperature = *column;  // FitGyroScale's
  for (std::size_t li = 0; li < logs.size(); ++li) {
    if (!streamed[li]) continue;
    say(fmt::format("log {}: rate-table steps from every row (two more passes over the spill)",
                    logs[li]->report.path));
    steps[li] = streamed[li]->RateSteps(o);
  }
  return steps;
}

void GyroScaleStep(const std::vector<const chamber::ChamberLog*>& logs,
                   std::vector<std::optional<chamber::RateStepAnalysis>> streamed_steps,
                   TemperatureSource source, const FitPipelineOptions& options, const Say& say,
                   ModelFile* mf) {
  if (options.gyro_rate.table_rates_dps.empty()) {
    if (const std::size_t n = CountRateSteps(logs, options.gyro_rate.steps); n > 0)
      say(
          fmt::format("{} rate-table steps found: --rate-table-dps (the table's rates, deg/s) "
                      "fits the gyro scale factors and misalignment from them",
                      n));
    return;
  }
  for (const chamber::Column c :
       {chamber::Column::kGyroX, chamber::Column::kGyroY, chamber::Column::kGyroZ})
    if (!mf->Find(c))
      throw chamber::InputError(logs.front()->report.path,
                                fmt::format("--rate-table-dps: the gyro scale needs the three "
                                            "gyro channels fitted; {} is not",
                                            chamber::ColumnName(c)));
  // A streamed log's steps from every row (StreamedRateSteps), not its block means.
  mf->gyro_scale = FitGyroScale(logs, source, options.gyro_rate, say,
                                [&](std::size_t li, const chamber::RateStepOptions& o) {
                                  if (streamed_steps[li]) return std::move(*streamed_steps[li]);
                                  return chamber::FindRateSteps(*logs[li], o);
                                });
}

}  // namespace

FitPipelineResult FitLogs(const std::vector<const chamber::ChamberLog*>& logs,
                          const FitPipelineOptions& options, const std::string& command_line,
                          const std::function<void(const std::string&)>& progress,
                          const std::vector<StreamedRows*>& streamed_in) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (logs.empty()) throw std::invalid_argument("FitLogs: no log");
  const Say say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  const TemperatureSource source = ResolveSource(logs, options);
  std::vector<chamber::Column> channels = ResolveChannels(logs, options);
  std::vector<StreamedRows*> streamed = streamed_in;
  streamed.resize(logs.size(), nullptr);
  const auto fitted = [&](chamber::Column c) {
    return std::find(channels.begin(), channels.end(), c) != channels.end();
  };
  const bool has_accelerometer = fitted(chamber::Column::kAccelX) &&
                                 fitted(chamber::Column::kAccelY) &&
                                 fitted(chamber::Column::kAccelZ);

  FitPipelineResult result;
  ModelFile& mf = result.model;
  AllPositions positions = FindAllPositions(logs, options, source, streamed, say);
  result.positions = std::move(positions.found);
  std::vector<std::optional<chamber::RateStepAnalysis>> rate_steps =
      StreamedRateSteps(logs, streamed, source, options, say);
  const OrientationChoice orientation =
      ChooseOrientation(logs, result.positions, options, has_accelerometer);
  StartModelFile(logs, options, orientation.record, command_line, &mf);
  if (orientation.triad) {
    mf.accel_triad = FitTriadOrRefuse(logs, positions.on_source, source, options, orientation,
                                      has_accelerometer, say);
    std::erase_if(channels, [](chamber::Column c) { return !chamber::IsGyro(c); });
  }
  GyroGFitOutcome gyro_g =
      FitGyroG(logs, positions.on_source, source, mf.accel_triad ? &*mf.accel_triad : nullptr,
               fitted(chamber::Column::kGyroX) && fitted(chamber::Column::kGyroY) &&
                   fitted(chamber::Column::kGyroZ),
               options.gyro_g, say);
  mf.gyro_g = std::move(gyro_g.record);
  mf.gyro_g_note = std::move(gyro_g.note);

  const std::vector<TemperatureSignal> signals = TemperatureSignals(logs, options, source);
  ModelWindow window =
      ChooseModelWindow(logs, signals, streamed, options, say, &result.window_notes);
  mf.derivative_window_s = window.window_s;
  PooledObservations pooled;
  pooled.data.resize(channels.size());
  for (std::size_t li = 0; li < logs.size(); ++li) {
    std::optional<chamber::Segmentation>& pre = window.segmentations[li];
    chamber::Segmentation seg =
        pre ? std::move(*pre) : SegmentSignal(*logs[li], signals[li], options, say);
    pre.reset();
    result.logs.push_back(ReduceOneLog(*logs[li], streamed[li], li, channels, signals[li], source,
                                       std::move(seg), window.window_s, orientation.ranges[li],
                                       options, say, &pooled, &mf));
  }
  if (channels.empty()) return result;  // the triad only (a log without gyros)
  const std::vector<models::StructureLagFit> lags = StructureLags(pooled, options, say);
  FitChannels(channels, source, pooled, lags, options, say, &result);
  GyroScaleStep(logs, std::move(rate_steps), source, options, say, &mf);
  return result;
}

}  // namespace thermocal::cli
