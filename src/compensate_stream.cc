#include "compensate_stream.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <utility>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "chamber/output_file.h"
#include "lag_log_rows.h"
#include "log_passes.h"
#include "model_inputs.h"
#include "thermal_models/structure_lag.h"

namespace thermocal::cli {
namespace {

void RequireSomeChannel(const CompensationResult& r, const std::string& path) {
  if (r.compensated.empty())
    throw chamber::InputError(path, "the log has none of the channels the model fits");
}

chamber::ExtraColumn ClampedColumn(const CompensationResult& r) {
  return {kClampedColumn, std::vector<double>(r.clamped.begin(), r.clamped.end())};
}

NeededInputs FindNeededInputs(const ModelFile& model, const LogSurvey& s) {
  NeededInputs n;
  auto has_source = [&](TemperatureSource src) {
    // The lag prediction needs the drive column (PredictLagOfSurvey says so when it is absent).
    if (src == TemperatureSource::kLag) return model.lag.has_value();
    const std::optional<chamber::Column> c = TemperatureColumn(src);
    return c && s.Has(*c);
  };
  auto add = [&](TemperatureSource src) {
    if (has_source(src) && std::find(n.sources.begin(), n.sources.end(), src) == n.sources.end())
      n.sources.push_back(src);
  };
  for (const ChannelModel& c : model.channels) {
    if (!s.Has(c.channel)) continue;
    add(c.temperature_source);
    const auto key = std::make_pair(c.temperature_source, c.structure_tau_s);
    if (c.structure_tau_s > 0 && has_source(c.temperature_source) &&
        std::find(n.lags.begin(), n.lags.end(), key) == n.lags.end())
      n.lags.push_back(key);
  }
  using chamber::Column;
  const bool accel = s.Has(Column::kAccelX) && s.Has(Column::kAccelY) && s.Has(Column::kAccelZ);
  if (model.accel_triad && (accel || model.gyro_g)) add(model.accel_triad->temperature_source);
  if (model.gyro_scale) {
    bool gyros = true;
    for (Column g : {Column::kGyroX, Column::kGyroY, Column::kGyroZ})
      gyros = gyros && model.Find(g) && s.Has(g);
    if (gyros) add(model.gyro_scale->temperature_source);
  }
  // The lag prediction last: SmoothingAhead's signal after the columns'.
  std::stable_partition(n.sources.begin(), n.sources.end(),
                        [](TemperatureSource src) { return src != TemperatureSource::kLag; });
  return n;
}

// The temperature column of each source but the lag prediction (FindNeededInputs lists those the
// log has, the lag prediction last).
std::vector<chamber::Column> SourceColumns(const NeededInputs& needs) {
  std::vector<chamber::Column> columns;
  for (TemperatureSource s : needs.sources)
    if (s != TemperatureSource::kLag) columns.push_back(*TemperatureColumn(s));
  return columns;
}

// The lag model's prediction when a needed source is the lag-predicted temperature (one replay of
// the drive: PredictLagOfSurvey), else null.
bool NeedsLag(const NeededInputs& needs) {
  return std::find(needs.sources.begin(), needs.sources.end(), TemperatureSource::kLag) !=
         needs.sources.end();
}

std::unique_ptr<models::LagPrediction> NeededLag(const ModelFile& model, const NeededInputs& needs,
                                                 const LogSurvey& survey) {
  if (!NeedsLag(needs)) return nullptr;
  return PredictLagOfSurvey(survey, model.lag->model);
}

// The model's smoothing of T and dT/dt, stopping at the survey's breaks.
chamber::DerivativeOptions DerivativeOptionsOf(const ModelFile& model, const LogSurvey& survey) {
  chamber::DerivativeOptions d;
  d.window_s = model.derivative_window_s;
  d.poly_order = model.derivative_poly_order;
  d.break_rows = survey.breaks;
  return d;
}

/// Pass 2 of compensate: the compensated rows written and summarised.
class CompensatePass : public chamber::RowConsumer {
 public:
  CompensatePass(const ModelFile& model, const CompensateOptions& options, const LogSurvey& survey,
                 chamber::CanonicalCsvWriter& writer, CompensateSummary& summary)
      : stream_(model, options, survey,
                [&](const chamber::ChamberLog& block, std::size_t, LogModelInputs&,
                    const CompensationResult& r) {
                  RequireSomeChannel(r, survey.log.report.path);
                  summary.Add(block, r);
                  writer.Write(r.corrected, {ClampedColumn(r)});
                }) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    stream_.Rows(chunk, first_row);
  }
  void Finish() { stream_.Finish(); }
  chamber::RowConsumer* ahead() { return stream_.ahead(); }

 private:
  CompensationStream stream_;
};

}  // namespace

void SigmaSum::Add(std::span<const double> x) {
  for (double v : x) {
    if (n_ == 0) x0_ = v;
    const double d = v - x0_;
    s1_ += d;
    s2_ += d * d;
    ++n_;
  }
}

double SigmaSum::Sigma() const {
  if (n_ == 0) return 0.0;
  const double n = static_cast<double>(n_), m = s1_ / n;
  return std::sqrt(std::max(0.0, s2_ / n - m * m));
}

void CompensateSummary::Add(const chamber::ChamberLog& raw_rows, const CompensationResult& r) {
  if (rows == 0) {
    compensated = r.compensated;
    not_in_log = r.not_in_log;
    not_fitted = r.not_fitted;
    raw.resize(compensated.size());
    corrected.resize(compensated.size());
  }
  rows += raw_rows.rows();
  rows_clamped += r.rows_clamped;
  rows_without_up += r.rows_without_up;
  for (std::size_t k = 0; k < compensated.size(); ++k) {
    raw[k].Add(raw_rows[compensated[k]]);
    corrected[k].Add(r.corrected[compensated[k]]);
  }
}

chamber::CsvWriteOptions CompensatedCsvOptions() {
  chamber::CsvWriteOptions w;
  w.extra_columns.push_back({kClampedColumn, {}});
  w.value_digits = 10;
  return w;
}

bool CanStreamCompensation(const ModelFile& model) {
  return !(model.lag && model.lag->model.model.decimate_s == 0.0 && ModelUsesLag(model));
}

bool ModelUsesLag(const ModelFile& model) {
  for (const ChannelModel& c : model.channels)
    if (c.temperature_source == TemperatureSource::kLag) return true;
  if (model.accel_triad && model.accel_triad->temperature_source == TemperatureSource::kLag)
    return true;
  return model.gyro_scale && model.gyro_scale->temperature_source == TemperatureSource::kLag;
}

CompensationStream::CompensationStream(const ModelFile& model, const CompensateOptions& options,
                                       const LogSurvey& survey, Sink sink,
                                       const models::LagPrediction* lag)
    : model_(model),
      options_(options),
      survey_(survey),
      sink_(std::move(sink)),
      needs_(FindNeededInputs(model, survey)),
      own_lag_(lag ? nullptr : NeededLag(model, needs_, survey)),
      lag_(NeedsLag(needs_) ? (lag ? lag : own_lag_.get()) : nullptr),
      smoothing_(SourceColumns(needs_), survey.rows(), DerivativeOptionsOf(model, survey), lag_),
      smoothed_(needs_.sources.size()) {
  lags_.resize(needs_.lags.size());
}

CompensationStream::~CompensationStream() = default;

void CompensationStream::Rows(chamber::ChamberLog& chunk, std::size_t first_row) {
  if (first_row + chunk.rows() > survey_.rows()) Changed();
  for (int c = 0; c < chamber::kNumColumns; ++c) {
    if (chunk.columns[c].empty() != !survey_.has[c]) Changed();
    std::vector<double>& p = pending_.columns[c];
    p.insert(p.end(), chunk.columns[c].begin(), chunk.columns[c].end());
  }
  smoothing_.Take(first_row, &smoothed_.signals);
  Process();
}

void CompensationStream::Finish() {
  Process();
  if (done_ != survey_.rows() || pending_.rows() != 0) Changed();
  if (smoothed_.Ready() != 0) Changed();
}

void CompensationStream::Changed() {
  // The replay (log_passes.h) hands on the survey's rows: anything else is a bug.
  throw std::logic_error("CompensationStream: the replayed rows are not the survey's");
}

chamber::ChamberLog CompensationStream::TakeRows(std::size_t rows) {
  chamber::ChamberLog block;
  block.report.path = survey_.log.report.path;
  for (int c = 0; c < chamber::kNumColumns; ++c) {
    std::vector<double>& p = pending_.columns[c];
    if (p.empty()) continue;
    const auto n = static_cast<std::ptrdiff_t>(rows);
    block.columns[c].assign(p.begin(), p.begin() + n);
    p.erase(p.begin(), p.begin() + n);
  }
  return block;
}

void CompensationStream::Process() {
  std::size_t ready = pending_.rows();
  if (!needs_.sources.empty()) ready = std::min(ready, smoothed_.Ready());
  if (ready == 0) return;
  const chamber::ChamberLog block = TakeRows(ready);
  LogModelInputs inputs(block, model_.derivative_window_s, model_.derivative_poly_order);
  for (std::size_t i = 0; i < needs_.sources.size(); ++i) {
    chamber::SmoothedSignal s;
    const std::span<const double> v = smoothed_.Value(i, ready), d = smoothed_.Derivative(i, ready);
    s.value.assign(v.begin(), v.end());
    s.derivative.assign(d.begin(), d.end());
    inputs.Provide(needs_.sources[i], ModelInputsFromSmoothed(needs_.sources[i], std::move(s)));
  }
  smoothed_.Drop(ready);
  for (std::size_t i = 0; i < lags_.size(); ++i) {
    const auto [source, tau] = needs_.lags[i];
    const ModelInputs& in = inputs.Smoothed(source);
    // model_inputs.h WithStructureLag over the whole log, in pieces.
    if (!lags_[i]) lags_[i] = std::make_unique<models::StructureLagFilter>(tau, in.dtdt_c_per_s[0]);
    ModelInputs out;
    out.source = source;
    out.temp_c.resize(ready);
    out.dtdt_c_per_s.resize(ready);
    lags_[i]->Run(block.time(), in.temp_c, out.temp_c, out.dtdt_c_per_s);
    inputs.ProvideLagged(source, tau, std::move(out));
  }
  const CompensationResult r = Compensate(model_, block, options_, inputs);
  sink_(block, done_, inputs, r);
  done_ += ready;
}

CompensateSummary CompensateWholeLog(const ModelFile& model, const chamber::ChamberLog& log,
                                     const CompensateOptions& options,
                                     const std::string& out_path) {
  const CompensationResult r = Compensate(model, log, options);
  RequireSomeChannel(r, log.report.path);
  CompensateSummary summary;
  summary.Add(log, r);
  chamber::CsvWriteOptions w = CompensatedCsvOptions();
  w.extra_columns[0] = ClampedColumn(r);
  chamber::WriteCanonicalCsvFile(out_path, r.corrected, w);
  return summary;
}

CompensateSummary CompensateFileStreamed(const ModelFile& model, const std::string& path,
                                         const chamber::ReadOptions& read,
                                         const CompensateOptions& options,
                                         const std::string& out_path,
                                         chamber::ChamberLog* read_log) {
  const LogSurvey survey = SurveyLog(path, read);
  if (read_log) *read_log = survey.log;
  chamber::ChamberLog layout;  // the header: the log's metadata and columns
  layout.metadata = survey.log.metadata;
  for (int c = 0; c < chamber::kNumColumns; ++c)
    if (survey.has[c]) layout.columns[c] = {0.0};
  chamber::OutputFile file(out_path);
  chamber::CanonicalCsvWriter writer(file.stream(), layout, CompensatedCsvOptions());
  CompensateSummary summary;
  CompensatePass pass(model, options, survey, writer, summary);
  ReplayLog(survey, pass, nullptr, pass.ahead());
  pass.Finish();
  writer.Flush();
  file.Commit();
  return summary;
}

}  // namespace thermocal::cli
