// The validation of `thermocal validate` (validator.h). AddLog: compensate -> what the model
// sees per temperature source (smoothed temperature and branches) -> per channel the analyses and
// metrics of the compensated and raw signals -> plot series. Finish: per channel the metrics over
// the logs (the table of metrics.h) -> repeatability -> verdicts.
#include "validator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "chamber/input_error.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "lag_io.h"
#include "model_inputs.h"
#include "validate_plot.h"

namespace thermocal::cli {
using chamber::Column;
using chamber::InputError;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// What the model sees on one temperature source of a log: its smoothed temperature (the bins
/// and the plots) and its segmentation into branches.
struct SourceData {
  const ModelInputs* inputs = nullptr;
  std::vector<models::Branch> branch;  ///< per row
  std::vector<RowRange> soaks;         ///< rows of the soak segments
  std::size_t segments = 0;
  std::size_t heating = 0, cooling = 0, soak = 0;  ///< rows
};

SourceData SegmentSource(LogModelInputs& model_inputs, TemperatureSource source,
                         const chamber::ChamberLog& log,
                         const chamber::SegmentationOptions& segmentation) {
  const TemperatureSignal& signal = model_inputs.Signal(source);
  SourceData d;
  d.inputs = &model_inputs.Smoothed(source);
  chamber::SegmentationOptions so = segmentation;
  so.temperature = signal.column();
  const chamber::Segmentation seg = chamber::SegmentLog(signal.log(), so);
  d.segments = seg.segments.size();
  d.branch.assign(log.rows(), models::Branch::kSoak);
  for (const chamber::Segment& s : seg.segments) {
    const models::Branch b = s.kind;
    if (b == models::Branch::kSoak)
      d.soaks.emplace_back(s.begin_row, std::min(s.end_row, log.rows()));
    for (std::size_t r = s.begin_row; r < s.end_row && r < log.rows(); ++r) d.branch[r] = b;
    (b == models::Branch::kHeating   ? d.heating
     : b == models::Branch::kCooling ? d.cooling
                                     : d.soak) += s.samples();
  }
  return d;
}

/// The log's summary counts of the first temperature source used.
void SummariseSource(const SourceData& src, LogSummary* summary) {
  summary->heating_rows = src.heating;
  summary->cooling_rows = src.cooling;
  summary->soak_rows = src.soak;
  summary->segments = src.segments;
  const auto [lo, hi] = std::minmax_element(src.inputs->temp_c.begin(), src.inputs->temp_c.end());
  summary->temp_min_c = *lo;
  summary->temp_max_c = *hi;
}

/// The rows a channel is analysed on: the source's temperature, branches and soaks and the time,
/// all rows or a subset (StaticRows).
struct AnalysisRows {
  const std::vector<double>* temp_c = nullptr;
  const std::vector<models::Branch>* branch = nullptr;
  const std::vector<double>* time = nullptr;
  const std::vector<RowRange>* soaks = nullptr;
};

/// One channel on one log: the analyses of the compensated residual and of the centred raw
/// signal, their metrics and the plot series.
ChannelLogResult AnalyseChannel(const std::vector<double>& corrected,
                                const std::vector<double>& raw_in, const AnalysisRows& rows,
                                std::size_t log_index, const ValidateOptions& o) {
  double centre = 0.0;
  for (double x : raw_in) centre += x;
  centre /= static_cast<double>(raw_in.size());
  std::vector<double> raw(raw_in.size());
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = raw_in[i] - centre;

  const std::vector<double>& temp_c = *rows.temp_c;
  const std::vector<double>& time = *rows.time;
  ChannelLogResult r;
  r.log = log_index;
  r.raw_centre = centre;
  r.compensated = models::AnalyseHysteresis(corrected, temp_c, *rows.branch, time, o.hysteresis);
  r.raw = models::AnalyseHysteresis(raw, temp_c, *rows.branch, time, o.hysteresis,
                                    r.compensated.floor.noise_sigma);
  r.values = LogMetricValues(r.compensated, r.raw);
  r.allan = AnalyseSoakAllan(corrected, time, *rows.soaks, o.allan);
  if (o.plots) {
    PlotRanges ranges;
    std::tie(ranges.time_lo_s, ranges.time_hi_s) = FiniteRange(time);
    std::tie(ranges.temp_lo_c, ranges.temp_hi_c) = FiniteRange(temp_c);
    PlotSeriesBuilder plot(ranges, raw.size(), o);
    plot.Add(time, temp_c, raw, corrected, *rows.branch);
    r.plot = plot.Finish();
  }
  return r;
}

/// A turned unit's static rows (chamber/positions.h): the rows of its positions, in order. The
/// channels of a triad model were fitted there (the turns between positions are rotation the
/// gyros read and the motion rejection of fit left out), so validate judges them there too.
struct StaticRows {
  std::vector<std::size_t> rows;
  std::vector<double> temp_c, time;
  std::vector<models::Branch> branch;
  std::vector<RowRange> soaks;  ///< the source's soaks in the indices of `rows`

  std::vector<double> Of(const std::vector<double>& v) const {
    std::vector<double> out;
    out.reserve(rows.size());
    for (std::size_t r : rows) out.push_back(v[r]);
    return out;
  }
  AnalysisRows View() const { return {&temp_c, &branch, &time, &soaks}; }
};

StaticRows SelectStaticRows(const chamber::PositionAnalysis& pos, const SourceData& src,
                            const std::vector<double>& time) {
  StaticRows s;
  for (const chamber::Position& p : pos.positions)
    for (std::size_t r = p.begin_row; r < p.end_row && r < time.size(); ++r) s.rows.push_back(r);
  s.temp_c = s.Of(src.inputs->temp_c);
  s.time = s.Of(time);
  for (std::size_t r : s.rows) s.branch.push_back(src.branch[r]);
  for (const RowRange& soak : src.soaks) {
    const auto b = std::lower_bound(s.rows.begin(), s.rows.end(), soak.first);
    const auto e = std::lower_bound(s.rows.begin(), s.rows.end(), soak.second);
    if (b < e) s.soaks.emplace_back(b - s.rows.begin(), e - s.rows.begin());
  }
  return s;
}

/// The channel's per-log metrics: the worst over its logs (MetricDef::worse), with that log.
void WorstOverLogs(ChannelResult* cr) {
  for (const MetricDef& m : kMetrics) {
    if (!m.computed.PerLog()) continue;
    const std::string key(m.key);
    double worst = kNaN;
    std::size_t from = cr->logs.front().log;
    for (const ChannelLogResult& l : cr->logs) {
      const double v = l.values.at(key);
      if (!std::isfinite(v)) continue;
      if (std::isnan(worst) || IsWorse(m, v, worst)) {
        worst = v;
        from = l.log;
      }
    }
    cr->values[key] = worst;
    cr->worst_log[key] = from;
  }
}

/// Repeatability over the channel's logs (>= 2) and the metrics read from it (NaN otherwise).
void RepeatabilityOverLogs(ChannelResult* cr) {
  if (cr->logs.size() >= 2) {
    std::vector<const models::HysteresisAnalysis*> runs;
    for (const ChannelLogResult& l : cr->logs) runs.push_back(&l.compensated);
    cr->repeatability = models::AnalyseRepeatability(runs);
  }
  for (const MetricDef& m : kMetrics)
    if (m.computed.source == MetricSource::kRepeatability)
      cr->values[std::string(m.key)] =
          cr->repeatability ? *cr->repeatability.*m.computed.repeatability : kNaN;
}

/// The model's trust as metrics (1 good, 0 poor).
void ModelTrustValues(const ChannelModel& cm, ChannelResult* cr) {
  cr->trust = cm.trust;
  cr->trust_reasons = cm.trust_reasons;
  for (const MetricDef& m : kMetrics)
    if (m.computed.source == MetricSource::kModelTrust)
      cr->values[std::string(m.key)] = cm.trust == models::Trust::kGood ? 1.0 : 0.0;
}

/// The spec's limits of the channel, its checks (a failed trust check gives the reasons) and
/// verdict.
void JudgeChannel(const Spec* spec, std::size_t runs, ChannelResult* cr) {
  if (spec) cr->limits = spec->For(cr->channel);
  cr->verdict = EvaluateLimits(cr->limits, cr->values, runs, &cr->checks);
  for (LimitCheck& k : cr->checks) {
    const MetricDef* m = FindMetric(k.metric);
    if (m && m->computed.source == MetricSource::kModelTrust && !k.passed)
      for (const std::string& r : cr->trust_reasons) k.note += "; " + r;
  }
}

}  // namespace

bool ValidateOptions::IsValid(std::string* why) const {
  if (!hysteresis.IsValid(why)) return false;
  if (!segmentation.IsValid(why)) return false;
  if (!allan.IsValid(why)) return false;
  if (plot_columns < 10) {
    if (why) *why = "plot_columns = " + std::to_string(plot_columns) + ": must be >= 10";
    return false;
  }
  if (stream_sample_cap < 16) {
    if (why) *why = "stream_sample_cap = " + std::to_string(stream_sample_cap) + ": must be >= 16";
    return false;
  }
  if (plot_blocks < 10) {
    if (why) *why = "plot_blocks = " + std::to_string(plot_blocks) + ": must be >= 10";
    return false;
  }
  return true;
}

Validator::Validator(const ModelFile& model, const ValidateOptions& options)
    : model_(model), options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("validate options: " + why);
  if (model_.channels.empty() && !model_.accel_triad)
    throw std::invalid_argument("the model has no fitted channel");
}

void Validator::AddLog(const chamber::ChamberLog& log) {
  const std::string& path = log.report.path;
  if (log.rows() < 2) throw InputError(path, "at least 2 rows are needed to validate");
  // Compensate the sensor channels (lag temperature from model.json unless given: lag_io.h).
  CompensateOptions copt = options_.compensate;
  copt.sensor_channels_only = true;
  if (!copt.lag_temperature_c)
    copt.lag_temperature_c = ModelLagTemperature(model_, "model.json", log);
  const CompensationResult comp = Compensate(model_, log, copt);
  if (comp.compensated.empty())
    throw InputError(path, "none of the model's fitted channels is in this log");

  LogSummary summary;
  summary.read_report = chamber::ToJson(log.report);
  summary.rows = log.rows();
  summary.rows_clamped = comp.rows_clamped;
  summary.not_in_log = comp.not_in_log;
  const std::size_t log_index = logs_.size();

  // What the model sees (model_inputs.h): per source the smoothed temperature and its
  // segmentation, each computed once.
  LogModelInputs model_inputs(log, model_.derivative_window_s, model_.derivative_poly_order,
                              copt.lag_temperature_c ? &*copt.lag_temperature_c : nullptr);
  std::map<TemperatureSource, SourceData> sources;
  auto source_of = [&](TemperatureSource s) -> const SourceData& {
    if (auto it = sources.find(s); it != sources.end()) return it->second;
    return sources.emplace(s, SegmentSource(model_inputs, s, log, options_.segmentation))
        .first->second;
  };

  // A turned unit (a triad model): its channels on the static rows only (StaticRows).
  std::optional<chamber::PositionAnalysis> positions;
  if (model_.accel_triad && log.Has(Column::kAccelX) && log.Has(Column::kAccelY) &&
      log.Has(Column::kAccelZ))
    positions = chamber::FindPositions(log, chamber::PositionOptions{});
  std::map<TemperatureSource, StaticRows> static_rows;

  // Per channel: analyses, metrics, plot series.
  bool first = true;
  for (Column ch : comp.compensated) {
    const ChannelModel* cm = model_.Find(ch);
    if (!cm) continue;
    const SourceData& src = source_of(cm->temperature_source);
    if (first) SummariseSource(src, &summary);
    first = false;
    if (!positions) {
      per_channel_[ch].push_back(AnalyseChannel(
          comp.corrected[ch], log[ch], {&src.inputs->temp_c, &src.branch, &log.time(), &src.soaks},
          log_index, options_));
      continue;
    }
    auto it = static_rows.find(cm->temperature_source);
    if (it == static_rows.end())
      it =
          static_rows.emplace(cm->temperature_source, SelectStaticRows(*positions, src, log.time()))
              .first;
    const StaticRows& sr = it->second;
    summary.rows_not_static = log.rows() - sr.rows.size();
    if (sr.rows.size() < 2)
      throw InputError(path,
                       "the model has the accelerometer triad (a turned unit) but this log "
                       "has no static position to validate its channels on");
    per_channel_[ch].push_back(
        AnalyseChannel(sr.Of(comp.corrected[ch]), sr.Of(log[ch]), sr.View(), log_index, options_));
  }
  if (positions) {
    const std::vector<double>& temp_c =
        model_inputs.Smoothed(model_.accel_triad->temperature_source).temp_c;
    const bool gyros = HasGyros(log) && HasGyros(comp.corrected);
    AddPositionChecks(*positions,
                      SumPositions(*positions, temp_c, gyros ? GyroSpans(log) : GyroColumns{},
                                   gyros ? GyroSpans(comp.corrected) : GyroColumns{}),
                      gyros, log_index);
  }
  logs_.push_back(std::move(summary));
}

void Validator::AddPositionChecks(const chamber::PositionAnalysis& positions,
                                  const std::vector<PositionRowSums>& sums, bool gyros,
                                  std::size_t log_index) {
  if (!triad_) triad_.emplace();
  CheckTriadLog(*model_.accel_triad, positions, sums, log_index, &*triad_);
  if (gyros) {
    if (!gyro_) gyro_.emplace();
    CheckGyroLog(model_, positions, sums, log_index, &*gyro_);
  }
}

ValidationResult Validator::Finish(const Spec* spec) const {
  if (logs_.empty()) throw InputError("validate", "no log was given");
  ValidationResult out;
  out.logs = logs_;
  out.has_spec = spec != nullptr;
  std::vector<Verdict> verdicts;
  for (const ChannelModel& cm : model_.channels) {
    auto it = per_channel_.find(cm.channel);
    if (it == per_channel_.end()) continue;
    ChannelResult cr;
    cr.channel = cm.channel;
    cr.source = cm.temperature_source;
    cr.logs = it->second;
    ModelTrustValues(cm, &cr);
    WorstOverLogs(&cr);
    RepeatabilityOverLogs(&cr);
    JudgeChannel(spec, cr.logs.size(), &cr);
    verdicts.push_back(cr.verdict);
    out.channels.push_back(std::move(cr));
  }
  if (triad_) {
    out.triad = triad_;
    Summarise(&*out.triad);
  }
  if (gyro_) {
    out.gyro = gyro_;
    Summarise(&*out.gyro);
  }
  out.triad_values =
      TriadMetricValues(out.triad ? &*out.triad : nullptr, out.gyro ? &*out.gyro : nullptr);
  if (spec && !spec->triad.empty()) {
    out.triad_verdict = EvaluateTriadLimits(spec->triad, out.triad_values, &out.triad_checks);
    verdicts.push_back(out.triad_verdict);
  }
  out.overall = CombineVerdicts(verdicts);
  return out;
}

}  // namespace thermocal::cli
