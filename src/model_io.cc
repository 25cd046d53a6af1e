#include "model_io.h"

#include <fmt/core.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "chamber/input_error.h"
#include "chamber/json_fields.h"
#include "chamber/output_file.h"
#include "chamber/segmentation.h"
#include "chamber/text_encoding.h"
#include "thermal_models/hysteresis.h"

namespace thermocal::cli {
namespace {

using json = nlohmann::json;
using chamber::InputError;

// JSON has no NaN: non-finite numbers are written as null and read back as NaN.
json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json TermsJson(const models::OffsetTerms& t) {
  return {{"poly_order", t.poly_order},
          {"dtdt_order", t.dtdt_order},
          {"rbf_count", t.rbf_count},
          {"drift", t.drift}};
}

json RateProbeJson(const std::optional<models::RateProbe>& p) {
  if (!p) return nullptr;
  return {{"terms", TermsJson(p->terms)},
          {"coefficient", Num(p->coefficient)},
          {"standard_error", Num(p->standard_error)}};
}

json ChannelJson(const ChannelModel& c) {
  const models::OffsetModel& m = c.model;
  json names = json::array(), values = json::array();
  for (int i = 0; i < m.layout().size(); ++i) {
    names.push_back(m.layout().Name(i));
    values.push_back(Num(m.parameter(i)));
  }
  json cov = nullptr;
  if (m.has_covariance()) {
    cov = json::array();
    for (Eigen::Index r = 0; r < m.covariance().rows(); ++r) {
      json row = json::array();
      for (Eigen::Index k = 0; k < m.covariance().cols(); ++k)
        row.push_back(Num(m.covariance()(r, k)));
      cov.push_back(row);
    }
  }
  json segs = json::array();
  for (const SegmentMetrics& s : c.segments)
    segs.push_back({{"log", s.log},
                    {"index", s.index},
                    {"kind", models::BranchName(s.kind)},
                    {"samples", s.samples},
                    {"residual_rms", Num(s.residual_rms)}});
  json cands = json::array();
  for (const SelectionRecord& s : c.candidates)
    cands.push_back({{"label", s.terms.Label()},
                     {"terms", TermsJson(s.terms)},
                     {"cv_rms", Num(s.cv_rms)},
                     {"chosen", s.chosen},
                     {"note", s.note}});
  json lag_trials = json::array();
  for (const models::StructureLagTrial& t : c.structure_lag_trials)
    lag_trials.push_back({{"tau_s", Num(t.tau_s)}, {"cv_rms", Num(t.cv_rms)}, {"terms", t.terms}});
  return {{"unit", std::string(chamber::ColumnUnit(c.channel))},
          {"structure_lag",
           {{"tau_s", c.structure_tau_s}, {"note", c.structure_lag_note}, {"trials", lag_trials}}},
          {"temperature_source", std::string(ToString(c.temperature_source))},
          {"calibrated_range_c", {m.scale().t_min_c, m.scale().t_max_c}},
          {"reference_temp_c", c.reference_temp_c},
          {"time_origin_s", m.time_origin_s()},
          {"terms", TermsJson(m.terms())},
          {"basis", "chebyshev"},
          {"parameters", {{"names", names}, {"values", values}}},
          {"covariance", cov},
          {"metrics",
           {{"sigma_before", Num(c.sigma_before)},
            {"sigma_after", Num(c.sigma_after)},
            {"residual_rms", Num(c.residual_rms)},
            {"noise_sigma", Num(c.noise_sigma)},
            {"condition_number", Num(c.condition_number)},
            {"observations", c.observations},
            {"samples", c.samples},
            {"segments", segs}}},
          {"fit",
           {{"loss", models::ToString(c.loss)},
            {"weighting", models::ToString(c.weighting)},
            {"ceres_termination", c.ceres_termination},
            {"ceres_iterations", c.ceres_iterations}}},
          {"selection", {{"candidates", cands}, {"excluded", c.excluded}}},
          {"trust", std::string(models::ToString(c.trust))},
          {"trust_reasons", c.trust_reasons},
          {"warnings", c.warnings},
          {"rate_probe", RateProbeJson(c.rate_probe)},
          {"rate_probe_note", c.rate_probe_note}};
}

json OrientationJson(const std::optional<OrientationRecord>& o) {
  if (!o) return nullptr;
  return {
      {"policy", std::string(ToString(o->policy))},
      {"detected", o->detected},
      {"positions", o->positions},
      {"orientations", o->orientations},
      {"positions_used", o->positions_used},
      {"gravity_direction",
       {Num(o->gravity_direction[0]), Num(o->gravity_direction[1]), Num(o->gravity_direction[2])}},
      {"label", o->label},
      {"rows_left_out", o->rows_left_out},
      {"note", o->note}};
}

// Reading: chamber::JsonField, whose errors name the file, the JSON pointer and the line:column.
using chamber::JsonField;

OrientationRecord OrientationFrom(const JsonField& n) {
  OrientationRecord o;
  const std::string policy = n["policy"].String();
  const auto p = OrientationPolicyFromString(policy);
  if (!p)
    n["policy"].Fail("unknown policy \"" + chamber::ValidUtf8(policy) +
                     "\" (expected single, dominant or triad)");
  if (*p == OrientationPolicy::kAuto) n["policy"].Fail("\"auto\" is not a policy that was applied");
  o.policy = *p;
  o.detected = n["detected"].Bool();
  o.positions = n["positions"].Count();
  o.orientations = n["orientations"].Count();
  o.positions_used = n["positions_used"].Count();
  const JsonField g = n["gravity_direction"];
  if (!g.IsArray() || g.Size() != 3) g.Fail("expected [x, y, z]");
  for (std::size_t i = 0; i < 3; ++i)
    o.gravity_direction[i] = g.At(i).NumberOrNull();  // null: no triad
  o.label = n["label"].String();
  o.rows_left_out = n["rows_left_out"].Count();
  o.note = n["note"].String();
  return o;
}

/// An integer that must fit an int (the field's own rule is checked by the caller).
int IntField(const JsonField& f) {
  return static_cast<int>(f.Int(std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}

models::OffsetTerms TermsFrom(const JsonField& n) {
  models::OffsetTerms t;
  t.poly_order = IntField(n["poly_order"]);
  t.dtdt_order = IntField(n["dtdt_order"]);
  t.rbf_count = IntField(n["rbf_count"]);
  t.drift = n["drift"].Bool();
  std::string why;
  if (!t.IsValid(&why)) n.Fail(why);
  return t;
}

// The parameter values of `model`'s layout, each under its expected name; RBF widths > 0.
std::vector<double> ParametersFrom(const JsonField& params, const models::OffsetModel& model,
                                   const models::OffsetTerms& terms) {
  const JsonField names = params["names"], values = params["values"];
  const std::size_t np = static_cast<std::size_t>(model.layout().size());
  if (names.Size() != np || values.Size() != np)
    params.Fail(fmt::format("expected {} parameters for terms {}, found {} names and {} values", np,
                            terms.Label(), names.Size(), values.Size()));
  std::vector<double> p(np);
  for (std::size_t i = 0; i < np; ++i) {
    const std::string expect = model.layout().Name(static_cast<int>(i));
    if (names.At(i).String() != expect)
      names.At(i).Fail(fmt::format("expected parameter name \"{}\"", expect));
    p[i] = values.At(i).Number();
  }
  for (int i = 0; i < terms.rbf_count; ++i)
    if (!(p[model.layout().RbfWidth(i)] > 0))
      values.At(static_cast<std::size_t>(model.layout().RbfWidth(i))).Fail("RBF width must be > 0");
  return p;
}

// An np x np matrix (the parameters' covariance).
Eigen::MatrixXd CovarianceFrom(const JsonField& cov, std::size_t np) {
  if (cov.Size() != np) cov.Fail(fmt::format("expected a {}x{} matrix", np, np));
  Eigen::MatrixXd m(np, np);
  for (std::size_t r = 0; r < np; ++r) {
    const JsonField row = cov.At(r);
    if (row.Size() != np) row.Fail(fmt::format("expected {} values", np));
    for (std::size_t k = 0; k < np; ++k) m(r, k) = row.At(k).Number();
  }
  return m;
}

// The offset model: calibrated range and reference temperature (into c->reference_temp_c), time
// origin, terms, basis, parameters and their covariance (null: none).
models::OffsetModel OffsetModelFrom(const JsonField& n, ChannelModel* c) {
  const JsonField range = n["calibrated_range_c"];
  if (range.Size() != 2) range.Fail("expected [min, max]");
  models::TemperatureScale scale{range.At(0).Number(), range.At(1).Number()};
  if (!scale.IsValid()) range.Fail("calibrated range is empty (min >= max)");
  c->reference_temp_c = n["reference_temp_c"].Number();
  const double t0 = n["time_origin_s"].Number();
  const models::OffsetTerms terms = TermsFrom(n["terms"]);
  if (n["basis"].String() != "chebyshev") n["basis"].Fail("unknown basis (expected \"chebyshev\")");
  models::OffsetModel model(terms, scale, t0);
  model.set_parameters(ParametersFrom(n["parameters"], model, terms));
  const JsonField cov = n["covariance"];
  if (!cov.IsNull())
    model.set_covariance(CovarianceFrom(cov, static_cast<std::size_t>(model.layout().size())));
  return model;
}

// A segment's kind ("heating", "cooling", "soak").
models::Branch SegmentKindFrom(const JsonField& f) {
  const std::string kind = f.String();
  const auto k = chamber::SegmentKindFromString(kind);
  if (!k)
    f.Fail("unknown segment kind \"" + chamber::ValidUtf8(kind) +
           "\" (expected heating, cooling or soak)");
  return *k;
}

// "metrics": the fit's figures and its per-segment residuals.
void MetricsFrom(const JsonField& met, ChannelModel* c) {
  c->sigma_before = met["sigma_before"].NumberOrNull();
  c->sigma_after = met["sigma_after"].NumberOrNull();
  c->residual_rms = met["residual_rms"].NumberOrNull();
  c->noise_sigma = met["noise_sigma"].NumberOrNull();
  c->condition_number = met["condition_number"].NumberOrNull();
  c->observations = met["observations"].Count();
  c->samples = met["samples"].Count();
  const JsonField segs = met["segments"];
  for (std::size_t i = 0; i < segs.Size(); ++i) {
    const JsonField s = segs.At(i);
    c->segments.push_back({s["log"].Count(), s["index"].Count(), SegmentKindFrom(s["kind"]),
                           s["samples"].Count(), s["residual_rms"].NumberOrNull()});
  }
}

// "fit" (loss, weighting, the solver's termination) and "selection" (candidates, exclusions).
void FitAndSelectionFrom(const JsonField& n, ChannelModel* c) {
  const JsonField fit = n["fit"];
  const std::string loss = fit["loss"].String();
  const auto l = models::RobustLossFromString(loss);
  if (!l)
    fit["loss"].Fail("unknown loss \"" + chamber::ValidUtf8(loss) +
                     "\" (expected none, huber or cauchy)");
  c->loss = *l;
  const std::string weighting = fit["weighting"].String();
  const auto w = models::WeightingFromString(weighting);
  if (!w)
    fit["weighting"].Fail("unknown weighting \"" + chamber::ValidUtf8(weighting) +
                          "\" (expected temperature or time)");
  c->weighting = *w;
  c->ceres_termination = fit["ceres_termination"].String();
  c->ceres_iterations = static_cast<int>(fit["ceres_iterations"].Int(0, INT32_MAX));
  const JsonField sel = n["selection"];
  const JsonField cands = sel["candidates"];
  for (std::size_t i = 0; i < cands.Size(); ++i) {
    const JsonField s = cands.At(i);
    c->candidates.push_back({TermsFrom(s["terms"]), s["cv_rms"].NumberOrNull(), s["chosen"].Bool(),
                             s["note"].String()});
  }
  c->excluded = sel["excluded"].Strings();
}

// Optional "trust": files written before the trust existed are assessed from their metrics,
// exactly as fit assesses a new model (thermal_models/trust.h).
void TrustFrom(const JsonField& n, ChannelModel* c) {
  if (const auto tj = n.Find("trust")) {
    const std::string t = tj->String();
    const auto trust = models::TrustFromString(t);
    if (!trust) tj->Fail("unknown trust \"" + chamber::ValidUtf8(t) + "\" (expected good or poor)");
    c->trust = *trust;
    if (const auto r = n.Find("trust_reasons")) c->trust_reasons = r->Strings();
  } else {
    const models::TrustAssessment a =
        models::AssessTrust(c->sigma_before, c->sigma_after, c->residual_rms, c->noise_sigma);
    c->trust = a.trust;
    c->trust_reasons = a.reasons;
  }
}

// Optional "structure_lag": files without it have no lag.
void StructureLagFrom(const JsonField& n, ChannelModel* c) {
  const auto sl = n.Find("structure_lag");
  if (!sl) return;
  c->structure_tau_s = (*sl)["tau_s"].Number();
  if (!(c->structure_tau_s >= 0)) (*sl)["tau_s"].Fail("must be >= 0 (0 = no structure lag)");
  c->structure_lag_note = sl->StringOr("note", "");
  if (const auto tr = sl->Find("trials")) {
    for (std::size_t i = 0; i < tr->Size(); ++i) {
      const JsonField t = tr->At(i);
      c->structure_lag_trials.push_back(
          {t["tau_s"].NumberOrNull(), t["cv_rms"].NumberOrNull(), t["terms"].String()});
    }
  }
}

// Optional "rate_probe" (thermal_models/rate_probe.h) and its note: files written before the
// probe existed have neither.
void RateProbeFrom(const JsonField& n, ChannelModel* c) {
  c->rate_probe_note = n.StringOr("rate_probe_note", "");
  const auto p = n.Find("rate_probe");
  if (!p || p->IsNull()) return;
  models::RateProbe r;
  r.terms = TermsFrom((*p)["terms"]);
  if (r.terms.dtdt_order != 0)
    (*p)["terms"]["dtdt_order"].Fail("must be 0 (a constant dT/dt coefficient)");
  r.coefficient = (*p)["coefficient"].Number();
  r.standard_error = (*p)["standard_error"].Number();
  if (!(r.standard_error > 0)) (*p)["standard_error"].Fail("must be > 0");
  c->rate_probe = r;
}

ChannelModel ChannelFrom(const JsonField& n, chamber::Column col) {
  ChannelModel c;
  c.channel = col;
  c.temperature_source =
      n["temperature_source"].Enum<TemperatureSource>({{"sensor", TemperatureSource::kSensor},
                                                       {"case", TemperatureSource::kCase},
                                                       {"chamber", TemperatureSource::kChamber},
                                                       {"lag", TemperatureSource::kLag}});
  c.model = OffsetModelFrom(n, &c);
  MetricsFrom(n["metrics"], &c);
  FitAndSelectionFrom(n, &c);
  TrustFrom(n, &c);
  if (const auto w = n.Find("warnings")) c.warnings = w->Strings();
  StructureLagFrom(n, &c);
  RateProbeFrom(n, &c);
  return c;
}

// model.json's "triad" block (version 2): the accelerometer triad, the gyro g-sensitivity and
// its note, the gyro scale; each optional except that a block without "gyro_scale" must hold the
// accelerometer (files written before the g-sensitivity existed have neither of its keys).
void ReadTriadBlock(const JsonField& t, ModelFile* m) {
  if (t.Has("accelerometer") || !t.Has("gyro_scale"))
    m->accel_triad = TriadRecordFromJson(t["accelerometer"]);
  if (const auto g = t.Find("gyro_g_sensitivity"); g && !g->IsNull())
    m->gyro_g = GyroGRecordFromJson(*g);
  if (const auto note = t.Find("gyro_g_sensitivity_note")) m->gyro_g_note = note->String();
  if (const auto g = t.Find("gyro_scale")) m->gyro_scale = GyroScaleRecordFromJson(*g);
}

}  // namespace

ModelFile ModelFileFromJson(const JsonField& root) {
  // Version 1 (no triad) is read as it was written; version 2 adds the optional "triad" block.
  const auto version_field = root.IsObject() ? root.Find("version") : std::nullopt;
  const bool old_version =
      version_field && version_field->IsNumber() && version_field->json() == kModelOldestVersion;
  chamber::CheckFormat(root, kModelFormat, old_version ? kModelOldestVersion : kModelVersion);
  ModelFile m;
  const JsonField prov = root["provenance"];
  m.provenance.tool_version = prov["tool_version"].String();
  m.provenance.command_line = prov["command_line"].String();
  m.provenance.created_utc = prov["created_utc"].String();
  const JsonField inputs = prov["inputs"];
  for (std::size_t i = 0; i < inputs.Size(); ++i) {
    const JsonField in = inputs.At(i);
    m.provenance.inputs.push_back({in["path"].String(), in["sha256"].String(),
                                   in["rows_read"].Count(), in["lines_skipped"].Count(),
                                   in["rows_used"].Count(), in["rows_rejected_motion"].Count(),
                                   in.Has("rows_other_orientation")  // optional (older files)
                                       ? in["rows_other_orientation"].Count()
                                       : 0});
  }
  if (const auto o = root.Find("orientation"); o && !o->IsNull())
    m.orientation = OrientationFrom(*o);
  if (const auto s = root.Find("sensor"); s && !s->IsNull()) m.sensor = SensorIdentityFromJson(*s);
  if (const auto p = root.Find("prior"); p && !p->IsNull()) m.prior = PriorRecordFromJson(*p);
  const JsonField der = root["derivative"];
  m.derivative_window_s = der["window_s"].Number();
  if (!(m.derivative_window_s > 0)) der["window_s"].Fail("must be > 0");
  m.derivative_poly_order = static_cast<int>(der["poly_order"].Int(1, 2));
  const JsonField lag = root["lag"];
  if (!lag.IsNull()) {
    LagReference l;
    l.path = lag["path"].String();
    l.sha256 = lag["sha256"].String();
    l.model = LagDocumentFromJson(lag["model"]);
    m.lag = std::move(l);
  }
  const JsonField channels = root["channels"];
  if (!channels.IsObject()) channels.Fail("expected an object keyed by channel name");
  if (!old_version)
    if (const auto t = root.Find("triad"); t && !t->IsNull()) ReadTriadBlock(*t, &m);
  if (channels.Keys().empty() && !m.accel_triad) channels.Fail("no fitted channel");
  for (const std::string& key : channels.Keys()) {
    const auto col = chamber::ColumnFromName(key);
    if (!col || !chamber::IsSensorChannel(*col))
      channels[key].Fail(
          fmt::format("\"{}\" is not a sensor channel name (gyro_x_rad_s ... accel_z_m_s2)",
                      chamber::ValidUtf8(key)));
  }
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    const chamber::Column col = chamber::SensorChannel(i);
    const std::string name(chamber::ColumnName(col));
    if (const auto ch = channels.Find(name)) {
      m.channels.push_back(ChannelFrom(*ch, col));
      if (m.channels.back().temperature_source == TemperatureSource::kLag && !m.lag)
        (*ch)["temperature_source"].Fail("source \"lag\" needs the top-level \"lag\" block");
      if (m.accel_triad && !chamber::IsGyro(col))
        (*ch).Fail(
            "an accelerometer offset model beside the triad (the triad's b(T) is the offset)");
    }
  }
  if (m.gyro_scale)
    for (const chamber::Column c :
         {chamber::Column::kGyroX, chamber::Column::kGyroY, chamber::Column::kGyroZ})
      if (!m.Find(c))
        root["triad"]["gyro_scale"].Fail(
            fmt::format("the gyro scale needs the three gyro offset models; {} has none",
                        chamber::ColumnName(c)));
  if (m.accel_triad && m.accel_triad->temperature_source == TemperatureSource::kLag && !m.lag)
    root["triad"]["accelerometer"]["temperature_source"].Fail(
        "source \"lag\" needs the top-level \"lag\" block");
  if (m.gyro_g && m.gyro_g->temperature_source == TemperatureSource::kLag && !m.lag)
    root["triad"]["gyro_g_sensitivity"]["temperature_source"].Fail(
        "source \"lag\" needs the top-level \"lag\" block");
  return m;
}

ModelFile ModelFileFromJson(const json& j, const std::string& file) {
  const chamber::JsonSource source{file, {}};
  return ModelFileFromJson(JsonField(j, source));
}

std::string_view ToString(TemperatureSource s) {
  switch (s) {
    case TemperatureSource::kSensor:
      return "sensor";
    case TemperatureSource::kCase:
      return "case";
    case TemperatureSource::kChamber:
      return "chamber";
    case TemperatureSource::kLag:
      return "lag";
  }
  return "sensor";
}

std::optional<TemperatureSource> TemperatureSourceFromString(std::string_view s) {
  for (TemperatureSource t : {TemperatureSource::kSensor, TemperatureSource::kCase,
                              TemperatureSource::kChamber, TemperatureSource::kLag})
    if (ToString(t) == s) return t;
  return std::nullopt;
}

std::optional<chamber::Column> TemperatureColumn(TemperatureSource s) {
  switch (s) {
    case TemperatureSource::kSensor:
      return chamber::Column::kSensorTemp;
    case TemperatureSource::kCase:
      return chamber::Column::kCaseTemp;
    case TemperatureSource::kChamber:
      return chamber::Column::kChamberTemp;
    case TemperatureSource::kLag:
      break;
  }
  return std::nullopt;
}

TemperatureSource SourceOfColumn(chamber::Column c) {
  switch (c) {
    case chamber::Column::kCaseTemp:
      return TemperatureSource::kCase;
    case chamber::Column::kChamberTemp:
      return TemperatureSource::kChamber;
    default:
      return TemperatureSource::kSensor;
  }
}

std::string_view ToString(OrientationPolicy p) {
  switch (p) {
    case OrientationPolicy::kDominant:
      return "dominant";
    case OrientationPolicy::kTriad:
      return "triad";
    case OrientationPolicy::kAuto:
      return "auto";
    case OrientationPolicy::kSingle:
      break;
  }
  return "single";
}

std::optional<OrientationPolicy> OrientationPolicyFromString(std::string_view s) {
  for (OrientationPolicy p : {OrientationPolicy::kSingle, OrientationPolicy::kDominant,
                              OrientationPolicy::kTriad, OrientationPolicy::kAuto})
    if (ToString(p) == s) return p;
  return std::nullopt;
}

const ChannelModel* ModelFile::Find(chamber::Column c) const {
  for (const ChannelModel& m : channels)
    if (m.channel == c) return &m;
  return nullptr;
}

namespace {

// "triad": the accelerometer, the gyro's g-sensitivity (null when not fitted) and why not.
json TriadJson(const ModelFile& m) {
  if (!m.accel_triad) return nullptr;
  json t = {{"accelerometer", ToJson(*m.accel_triad)},
            {"gyro_g_sensitivity", m.gyro_g ? ToJson(*m.gyro_g) : json(nullptr)}};
  if (!m.gyro_g_note.empty()) t["gyro_g_sensitivity_note"] = chamber::ValidUtf8(m.gyro_g_note);
  return t;
}

}  // namespace

json ToJson(const ModelFile& m) {
  json inputs = json::array();
  for (const InputProvenance& i : m.provenance.inputs)
    inputs.push_back({{"path", chamber::ValidUtf8(i.path)},
                      {"sha256", i.sha256},
                      {"rows_read", i.rows_read},
                      {"lines_skipped", i.lines_skipped},
                      {"rows_used", i.rows_used},
                      {"rows_rejected_motion", i.rows_rejected_motion},
                      {"rows_other_orientation", i.rows_other_orientation}});
  json lag = nullptr;
  if (m.lag)
    lag = {{"path", chamber::ValidUtf8(m.lag->path)},
           {"sha256", m.lag->sha256},
           {"model", ToJson(m.lag->model)}};
  json channels = json::object();
  for (const ChannelModel& c : m.channels)
    channels[std::string(chamber::ColumnName(c.channel))] = ChannelJson(c);
  json j = {{"format", std::string(kModelFormat)},
            {"version", kModelVersion},
            {"provenance",
             {{"tool_version", chamber::ValidUtf8(m.provenance.tool_version)},
              {"command_line", chamber::ValidUtf8(m.provenance.command_line)},
              {"created_utc", m.provenance.created_utc},
              {"inputs", inputs}}},
            {"derivative",
             {{"window_s", m.derivative_window_s}, {"poly_order", m.derivative_poly_order}}},
            {"lag", lag},
            {"orientation", OrientationJson(m.orientation)},
            {"channels", channels},
            {"triad", TriadJson(m)}};
  if (m.sensor && !m.sensor->Empty()) j["sensor"] = ToJson(*m.sensor);
  if (m.prior) j["prior"] = ToJson(*m.prior);
  if (m.gyro_scale) {  // beside the accelerometer's, in the triad block
    if (j["triad"].is_null()) j["triad"] = json::object();
    j["triad"]["gyro_scale"] = ToJson(*m.gyro_scale);
  }
  return j;
}

void WriteModelFile(const std::string& path, const ModelFile& m) {
  chamber::WriteOutputFile(path, chamber::DumpJson(ToJson(m), 2) + "\n");
}

ModelFile ReadModelFile(const std::string& path, std::string* sha256) {
  const chamber::JsonDocument doc = chamber::JsonDocument::Load(path, "thermocal model file");
  if (sha256) *sha256 = doc.sha256();
  return ModelFileFromJson(doc.Root());
}

ChannelModel MakeChannelModel(chamber::Column channel, TemperatureSource source,
                              const models::OffsetFitResult& fit,
                              const std::vector<SegmentMetrics>& segment_table,
                              const models::TrustOptions& trust_options) {
  ChannelModel c;
  c.channel = channel;
  c.temperature_source = source;
  c.model = fit.model;
  c.reference_temp_c = fit.model.scale().mid_c();
  const models::OffsetFitSummary& s = fit.summary;
  c.sigma_before = s.sigma_before;
  c.sigma_after = s.sigma_after;
  c.residual_rms = s.residual_rms;
  c.noise_sigma = s.noise_sigma;
  c.condition_number = s.condition_number;
  c.observations = s.observations;
  c.samples = s.samples;
  for (const models::SegmentResidual& r : s.segments) {
    SegmentMetrics m;
    if (r.segment >= 0 && static_cast<std::size_t>(r.segment) < segment_table.size())
      m = segment_table[static_cast<std::size_t>(r.segment)];
    m.samples = r.samples;
    m.residual_rms = r.residual_rms;
    c.segments.push_back(m);
  }
  c.ceres_termination = s.ceres_termination;
  c.ceres_iterations = s.ceres_iterations;
  for (const models::SelectionCandidate& k : s.candidates)
    c.candidates.push_back({k.terms, k.cv_rms, k.chosen, k.note});
  for (const models::Exclusion& e : s.excluded) c.excluded.push_back(e.message);
  c.warnings = s.warnings;
  const models::TrustAssessment trust = models::AssessTrust(
      s.sigma_before, s.sigma_after, s.residual_rms, s.noise_sigma, trust_options);
  c.trust = trust.trust;
  c.trust_reasons = trust.reasons;
  return c;
}

std::string UtcNow() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace thermocal::cli
