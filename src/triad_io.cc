#include "triad_io.h"

#include <fmt/core.h>

#include <cmath>
#include <limits>
#include <utility>

#include "chamber/text_encoding.h"
#include "model_io.h"
#include "thermal_models/basis.h"

namespace thermocal::cli {
namespace {

using json = nlohmann::json;
using chamber::JsonField;
using models::kNumTriadParameters;
using models::TriadParameter;

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

TriadParameter Param(int p) { return static_cast<TriadParameter>(p); }

// {"scale_x": v, ...} of nine values.
json NineJson(const std::array<double, kNumTriadParameters>& v) {
  json j = json::object();
  for (int p = 0; p < kNumTriadParameters; ++p)
    j[std::string(models::ToString(Param(p)))] = Num(v[static_cast<std::size_t>(p)]);
  return j;
}

std::array<double, kNumTriadParameters> NineFrom(const JsonField& n) {
  std::array<double, kNumTriadParameters> v{};
  for (int p = 0; p < kNumTriadParameters; ++p)
    v[static_cast<std::size_t>(p)] = n[std::string(models::ToString(Param(p)))].NumberOrNull();
  return v;
}

json SoakJson(const TriadSoakRecord& s) {
  return {{"temp_c", s.temp_c},
          {"temp_range_c", {s.temp_min_c, s.temp_max_c}},
          {"positions", s.positions},
          {"condition", Num(s.condition)},
          {"spans", s.spans},
          {"note", chamber::ValidUtf8(s.note)},
          {"estimate", s.estimated ? NineJson(s.estimate) : json(nullptr)},
          {"sigma", s.estimated ? NineJson(s.sigma) : json(nullptr)},
          {"residual_rms_m_s2", Num(s.residual_rms_m_s2)}};
}

TriadSoakRecord SoakFrom(const JsonField& n) {
  TriadSoakRecord s;
  s.temp_c = n["temp_c"].Number();
  const JsonField r = n["temp_range_c"];
  if (r.Size() != 2) r.Fail("expected [min, max]");
  s.temp_min_c = r.At(0).Number();
  s.temp_max_c = r.At(1).Number();
  s.positions = n["positions"].Count();
  s.condition = n["condition"].NumberOrNull();
  s.spans = n["spans"].Bool();
  s.note = n["note"].String();
  if (!n["estimate"].IsNull()) {
    s.estimated = true;
    s.estimate = NineFrom(n["estimate"]);
    s.sigma = NineFrom(n["sigma"]);
  }
  s.residual_rms_m_s2 = n["residual_rms_m_s2"].NumberOrNull();
  return s;
}

json PositionJson(const TriadPositionRecord& p) {
  return {{"log", p.log},
          {"position", p.position},
          {"temp_c", p.temp_c},
          {"up", {p.up[0], p.up[1], p.up[2]}},
          {"residual_m_s2", Num(p.residual_m_s2)},
          {"sigma_m_s2", Num(p.sigma_m_s2)}};
}

TriadPositionRecord PositionFrom(const JsonField& n) {
  TriadPositionRecord p;
  p.log = n["log"].Count();
  p.position = static_cast<int>(n["position"].Int(0, std::numeric_limits<int>::max()));
  p.temp_c = n["temp_c"].Number();
  const JsonField up = n["up"];
  if (up.Size() != 3) up.Fail("expected [x, y, z]");
  for (std::size_t i = 0; i < 3; ++i) p.up[i] = up.At(i).Number();
  p.residual_m_s2 = n["residual_m_s2"].NumberOrNull();
  p.sigma_m_s2 = n["sigma_m_s2"].NumberOrNull();
  return p;
}

// "parameters": {"scale_x": {"order": n, "coefficients": [...]}, ...} in layout order.
json ParametersJson(const models::TriadModel& m, const TriadRecord& t) {
  json j = json::object();
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const int o = m.layout.Offset(p);
    json c = json::array();
    for (int k = 0; k < m.layout.Count(p); ++k)
      c.push_back(Num(m.coefficients[static_cast<std::size_t>(o + k)]));
    j[std::string(models::ToString(Param(p)))] = {
        {"order", m.layout.order[static_cast<std::size_t>(p)]},
        {"coefficients", c},
        {"value_at_reference", Num(m.ParameterAt(Param(p), t.reference_temp_c))},
        {"sigma_at_reference", Num(t.ParameterSigma(Param(p), t.reference_temp_c))}};
  }
  return j;
}

models::TriadModel ModelFrom(const JsonField& n) {
  models::TriadModel m;
  const JsonField range = n["calibrated_range_c"];
  if (range.Size() != 2) range.Fail("expected [min, max]");
  m.scale = models::TemperatureScale{range.At(0).Number(), range.At(1).Number()};
  if (!m.scale.IsValid()) range.Fail("calibrated range is empty (min >= max)");
  if (n["basis"].String() != "chebyshev") n["basis"].Fail("unknown basis (expected \"chebyshev\")");
  const JsonField params = n["parameters"];
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const JsonField q = params[std::string(models::ToString(Param(p)))];
    const int order = static_cast<int>(q["order"].Int(0, models::kMaxTriadOrder));
    m.layout.order[static_cast<std::size_t>(p)] = order;
    const JsonField c = q["coefficients"];
    if (c.Size() != static_cast<std::size_t>(order + 1))
      c.Fail(fmt::format("expected {} coefficients (order {})", order + 1, order));
    for (std::size_t k = 0; k < c.Size(); ++k) m.coefficients.push_back(c.At(k).Number());
  }
  for (int i = 0; i < 3; ++i)
    if (!(m.ParameterAt(Param(i), m.scale.mid_c()) > 0))
      params[std::string(models::ToString(Param(i)))].Fail("scale factor must be > 0");
  return m;
}

}  // namespace

double TriadRecord::ParameterSigma(TriadParameter p, double temp_c) const {
  if (covariance.rows() != model.layout.Size()) return std::numeric_limits<double>::quiet_NaN();
  const int n = model.layout.Count(static_cast<int>(p));
  const int o = model.layout.Offset(static_cast<int>(p));
  Eigen::VectorXd t(n);
  models::ChebyshevValues(model.X(temp_c), n, t.data());
  return std::sqrt(std::max(0.0, t.dot(covariance.block(o, o, n, n) * t)));
}

double TriadRecord::NoiseFloorM_S2() const {
  double s = 0;
  for (const TriadPositionRecord& p : positions) s += p.sigma_m_s2 * p.sigma_m_s2;
  return positions.empty() ? 0.0 : std::sqrt(s / static_cast<double>(positions.size()));
}

TriadRecord MakeTriadRecord(const models::TriadFitResult& fit, TemperatureSource source,
                            const models::TriadFitOptions& options,
                            const std::vector<models::TriadObservation>& observations,
                            const std::vector<std::pair<std::size_t, int>>& where,
                            std::size_t positions_skipped) {
  TriadRecord t;
  const models::TriadFitSummary& s = fit.summary;
  t.temperature_source = source;
  t.model = fit.model;
  t.covariance = fit.covariance;
  t.gravity_m_s2 = options.gravity_m_s2;
  t.reference_temp_c = fit.model.scale.mid_c();
  t.condition_number = s.condition_number;
  t.residual_rms_m_s2 = s.residual_rms_m_s2;
  t.chi2 = s.chi2;
  t.dof = s.dof;
  t.variance_factor = s.variance_factor;
  t.outlier_fraction = s.outlier_fraction;
  t.observations = s.observations;
  t.positions_skipped = positions_skipped;
  t.spanning_soaks = s.spanning_soaks;
  t.loss = options.loss;
  t.loss_scale = options.loss_scale;
  t.ceres_termination = s.ceres_termination;
  t.ceres_iterations = s.ceres_iterations;
  t.notes = s.notes;
  for (const models::TriadSoak& k : s.soaks)
    t.soaks.push_back({k.temp_c, k.temp_min_c, k.temp_max_c, k.observations.size(), k.condition,
                       k.spans, k.note, k.estimated, k.estimate, k.sigma, k.residual_rms_m_s2});
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const models::TriadObservation& o = observations[i];
    const Eigen::Vector3d u = o.accel_m_s2.normalized();
    t.positions.push_back({where[i].first,
                           where[i].second,
                           o.temp_c,
                           {u.x(), u.y(), u.z()},
                           i < s.residuals_m_s2.size() ? s.residuals_m_s2[i] : NAN,
                           o.sigma_m_s2});
  }
  return t;
}

json ToJson(const TriadRecord& t) {
  json cov = nullptr;
  if (t.covariance.size() > 0) {
    cov = json::array();
    for (Eigen::Index r = 0; r < t.covariance.rows(); ++r) {
      json row = json::array();
      for (Eigen::Index k = 0; k < t.covariance.cols(); ++k) row.push_back(Num(t.covariance(r, k)));
      cov.push_back(row);
    }
  }
  json soaks = json::array(), positions = json::array();
  for (const TriadSoakRecord& s : t.soaks) soaks.push_back(SoakJson(s));
  for (const TriadPositionRecord& p : t.positions) positions.push_back(PositionJson(p));
  return {{"unit", "m/s^2"},
          {"model", "corrected = K(T) (raw - b(T)), K upper-triangular"},
          {"temperature_source", std::string(ToString(t.temperature_source))},
          {"calibrated_range_c", {t.model.scale.t_min_c, t.model.scale.t_max_c}},
          {"reference_temp_c", t.reference_temp_c},
          {"gravity_m_s2", t.gravity_m_s2},
          {"basis", "chebyshev"},
          {"parameters", ParametersJson(t.model, t)},
          {"covariance", cov},
          {"metrics",
           {{"condition_number", Num(t.condition_number)},
            {"residual_rms_m_s2", Num(t.residual_rms_m_s2)},
            {"noise_floor_m_s2", Num(t.NoiseFloorM_S2())},
            {"chi2", Num(t.chi2)},
            {"dof", Num(t.dof)},
            {"variance_factor", Num(t.variance_factor)},
            {"outlier_fraction", Num(t.outlier_fraction)},
            {"observations", t.observations},
            {"positions_skipped", t.positions_skipped},
            {"spanning_soaks", t.spanning_soaks}}},
          {"fit",
           {{"loss", models::ToString(t.loss)},
            {"loss_scale", t.loss_scale},
            {"ceres_termination", t.ceres_termination},
            {"ceres_iterations", t.ceres_iterations}}},
          {"notes", t.notes},
          {"soaks", soaks},
          {"positions", positions}};
}

TriadRecord TriadRecordFromJson(const JsonField& n) {
  TriadRecord t;
  t.temperature_source =
      n["temperature_source"].Enum<TemperatureSource>({{"sensor", TemperatureSource::kSensor},
                                                       {"case", TemperatureSource::kCase},
                                                       {"chamber", TemperatureSource::kChamber},
                                                       {"lag", TemperatureSource::kLag}});
  t.model = ModelFrom(n);
  t.reference_temp_c = n["reference_temp_c"].Number();
  t.gravity_m_s2 = n["gravity_m_s2"].Number();
  if (!(t.gravity_m_s2 >= 9.7 && t.gravity_m_s2 <= 9.9))
    n["gravity_m_s2"].Fail("local gravity must be in 9.7 .. 9.9 m/s^2");
  if (const JsonField cov = n["covariance"]; !cov.IsNull()) {
    const auto np = static_cast<std::size_t>(t.model.layout.Size());
    if (cov.Size() != np) cov.Fail(fmt::format("expected a {}x{} matrix", np, np));
    t.covariance.resize(static_cast<Eigen::Index>(np), static_cast<Eigen::Index>(np));
    for (std::size_t r = 0; r < np; ++r) {
      const JsonField row = cov.At(r);
      if (row.Size() != np) row.Fail(fmt::format("expected {} values", np));
      for (std::size_t k = 0; k < np; ++k)
        t.covariance(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(k)) =
            row.At(k).Number();
    }
  }
  const JsonField met = n["metrics"];
  t.condition_number = met["condition_number"].NumberOrNull();
  t.residual_rms_m_s2 = met["residual_rms_m_s2"].NumberOrNull();
  t.chi2 = met["chi2"].NumberOrNull();
  t.dof = met["dof"].NumberOrNull();
  t.variance_factor = met["variance_factor"].NumberOrNull();
  t.outlier_fraction = met["outlier_fraction"].NumberOrNull();
  t.observations = met["observations"].Count();
  t.positions_skipped = met["positions_skipped"].Count();
  t.spanning_soaks = static_cast<int>(met["spanning_soaks"].Int(0, 1000000));
  const JsonField fit = n["fit"];
  const std::string loss = fit["loss"].String();
  const auto l = models::RobustLossFromString(loss);
  if (!l)
    fit["loss"].Fail("unknown loss \"" + chamber::ValidUtf8(loss) +
                     "\" (expected none, huber or cauchy)");
  t.loss = *l;
  t.loss_scale = fit["loss_scale"].Number();
  t.ceres_termination = fit["ceres_termination"].String();
  t.ceres_iterations = static_cast<int>(fit["ceres_iterations"].Int(0, INT32_MAX));
  t.notes = n["notes"].Strings();
  const JsonField soaks = n["soaks"];
  for (std::size_t i = 0; i < soaks.Size(); ++i) t.soaks.push_back(SoakFrom(soaks.At(i)));
  const JsonField pos = n["positions"];
  for (std::size_t i = 0; i < pos.Size(); ++i) t.positions.push_back(PositionFrom(pos.At(i)));
  return t;
}

}  // namespace thermocal::cli
