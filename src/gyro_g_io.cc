#include "gyro_g_io.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/SVD>

#include "chamber/text_encoding.h"
#include "model_io.h"
#include "thermal_models/basis.h"

namespace thermocal::cli {
namespace {

using json = nlohmann::json;
using chamber::JsonField;

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json Three(const std::array<double, 3>& v) { return {Num(v[0]), Num(v[1]), Num(v[2])}; }

std::array<double, 3> ThreeFrom(const JsonField& n, bool or_null = false) {
  if (n.Size() != 3) n.Fail("expected [x, y, z]");
  std::array<double, 3> v{};
  for (std::size_t i = 0; i < 3; ++i) v[i] = or_null ? n.At(i).NumberOrNull() : n.At(i).Number();
  return v;
}

json MatrixJson(const Eigen::Matrix3d& m) {
  json j = json::array();
  for (int r = 0; r < 3; ++r) j.push_back({Num(m(r, 0)), Num(m(r, 1)), Num(m(r, 2))});
  return j;
}

Eigen::Matrix3d MatrixFrom(const JsonField& n, bool or_null) {
  if (n.Size() != 3) n.Fail("expected a 3x3 matrix (three rows)");
  Eigen::Matrix3d m;
  for (std::size_t r = 0; r < 3; ++r) {
    const std::array<double, 3> row = ThreeFrom(n.At(r), or_null);
    for (std::size_t c = 0; c < 3; ++c)
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = row[c];
  }
  return m;
}

json PositionJson(const GyroGPositionRecord& p) {
  return {{"log", p.log},
          {"position", p.position},
          {"temp_c", p.temp_c},
          {"up", Three(p.up)},
          {"residual_rad_s", Three(p.residual_rad_s)},
          {"se_rad_s", Three(p.se_rad_s)}};
}

GyroGPositionRecord PositionFrom(const JsonField& n) {
  GyroGPositionRecord p;
  p.log = n["log"].Count();
  p.position = static_cast<int>(n["position"].Int(0, std::numeric_limits<int>::max()));
  p.temp_c = n["temp_c"].Number();
  p.up = ThreeFrom(n["up"]);
  p.residual_rad_s = ThreeFrom(n["residual_rad_s"], true);
  p.se_rad_s = ThreeFrom(n["se_rad_s"], true);
  return p;
}

// The quadratic terms (or their σ) per axis: [[5 values] x 3].
json QuadraticJson(const GyroGRecord& g, bool sigma) {
  if (!g.model.quadratic) return nullptr;
  json j = json::array();
  for (int i = 0; i < 3; ++i) {
    json row = json::array();
    for (int k = 0; k < 5; ++k)
      row.push_back(
          Num(sigma ? g.quadratic_sigma[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)]
                    : g.Quadratic(i, k)));
    j.push_back(row);
  }
  return j;
}

std::array<std::array<double, 5>, 3> QuadraticFrom(const JsonField& n, bool or_null) {
  if (n.Size() != 3) n.Fail("expected three rows (one per gyro axis) of 5 quadratic terms");
  std::array<std::array<double, 5>, 3> q{};
  for (std::size_t i = 0; i < 3; ++i) {
    const JsonField row = n.At(i);
    if (row.Size() != 5) row.Fail("expected 5 quadratic terms (n_x^2, n_y^2, n_x n_y, ...)");
    for (std::size_t k = 0; k < 5; ++k)
      q[i][k] = or_null ? row.At(k).NumberOrNull() : row.At(k).Number();
  }
  return q;
}

// The model from "calibrated_range_c", "zero_g_offset", "g_rad_s_per_g" and "quadratic_rad_s".
models::GyroGSensitivityModel ModelFrom(const JsonField& n) {
  models::GyroGSensitivityModel m;
  const JsonField range = n["calibrated_range_c"];
  if (range.Size() != 2) range.Fail("expected [min, max]");
  m.scale = models::TemperatureScale{range.At(0).Number(), range.At(1).Number()};
  if (!m.scale.IsValid()) range.Fail("calibrated range is empty (min >= max)");
  const JsonField off = n["zero_g_offset"];
  if (off["basis"].String() != "chebyshev")
    off["basis"].Fail("unknown basis (expected \"chebyshev\")");
  m.offset_order = static_cast<int>(off["order"].Int(0, 8));
  const JsonField coef = off["coefficients_rad_s"];
  if (coef.Size() != 3) coef.Fail("expected three rows (one per gyro axis)");
  const Eigen::Matrix3d g = MatrixFrom(n["g_rad_s_per_g"], false);
  const JsonField quad = n["quadratic_rad_s"];
  m.quadratic = !quad.IsNull();
  std::array<std::array<double, 5>, 3> q{};
  if (m.quadratic) q = QuadraticFrom(quad, false);
  for (std::size_t i = 0; i < 3; ++i) {
    const JsonField row = coef.At(i);
    if (row.Size() != static_cast<std::size_t>(m.offset_order + 1))
      row.Fail(
          fmt::format("expected {} coefficients (order {})", m.offset_order + 1, m.offset_order));
    std::vector<double>& c = m.coefficients[i];
    for (std::size_t k = 0; k < row.Size(); ++k) c.push_back(row.At(k).Number());
    for (int j = 0; j < 3; ++j) c.push_back(g(static_cast<Eigen::Index>(i), j));
    if (m.quadratic) c.insert(c.end(), q[i].begin(), q[i].end());
  }
  return m;
}

json ModelJson(const GyroGRecord& g) {
  json coef = json::array();
  for (std::size_t i = 0; i < 3; ++i) {
    json row = json::array();
    for (int k = 0; k <= g.model.offset_order; ++k)
      row.push_back(Num(g.model.coefficients[i][static_cast<std::size_t>(k)]));
    coef.push_back(row);
  }
  return {{"basis", "chebyshev"}, {"order", g.model.offset_order}, {"coefficients_rad_s", coef}};
}

}  // namespace

double GyroGRecord::Quadratic(int axis, int k) const {
  if (!model.quadratic) return 0.0;
  return model.coefficients[static_cast<std::size_t>(axis)]
                           [static_cast<std::size_t>(model.offset_order + 4 + k)];
}

Eigen::Vector3d GyroGRecord::Correction(const Eigen::Vector3d& up) const {
  Eigen::Vector3d c = model.G() * up;
  if (model.quadratic) {
    const double x = up.x(), y = up.y(), z = up.z();
    const std::array<double, 5> t = {x * x, y * y, x * y, x * z, y * z};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) c[i] += Quadratic(i, k) * t[static_cast<std::size_t>(k)];
  }
  return c;
}

double GyroGRecord::WorstCaseRadS() const {
  const Eigen::Matrix3d g = model.G();
  if (!model.quadratic) return Eigen::JacobiSVD<Eigen::Matrix3d>(g).singularValues()(0);
  // Fibonacci sphere: 2000 directions spread evenly (spacing ~0.08 rad).
  constexpr int kN = 2000;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  double worst = 0;
  for (int k = 0; k < kN; ++k) {
    const double z = 1.0 - (2.0 * k + 1.0) / kN;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d n(r * std::cos(golden * k), r * std::sin(golden * k), z);
    worst = std::max(worst, Correction(n).norm());
  }
  return worst;
}

double GyroGRecord::NoiseFloorRadS() const {
  double s = 0;
  std::size_t n = 0;
  for (const GyroGPositionRecord& p : positions)
    for (double se : p.se_rad_s) {
      s += se * se + earth_rate_floor_rad_s * earth_rate_floor_rad_s;
      ++n;
    }
  return n == 0 ? 0.0 : std::sqrt(s / static_cast<double>(n));
}

GyroGRecord MakeGyroGRecord(const models::GyroGSensitivityResult& fit, TemperatureSource source,
                            const models::GyroGSensitivityOptions& options,
                            const std::vector<models::GyroPositionObservation>& observations,
                            const std::vector<std::pair<std::size_t, int>>& where,
                            std::size_t positions_skipped) {
  GyroGRecord g;
  g.temperature_source = source;
  g.model = fit.model;
  g.g_sigma = fit.g_sigma;
  if (fit.model.quadratic)
    for (std::size_t i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) {
        const int c = fit.model.offset_order + 4 + k;
        g.quadratic_sigma[i][static_cast<std::size_t>(k)] =
            std::sqrt(std::max(0.0, fit.covariance[i](c, c)));
      }
  g.latitude_deg = options.latitude_deg;
  g.earth_rate_floor_rad_s = fit.earth_rate_floor_rad_s;
  g.chi2 = fit.chi2;
  g.dof = fit.dof;
  g.residual_rms_rad_s = fit.residual_rms_rad_s;
  g.spanning_condition = fit.spanning_condition;
  g.condition_number = fit.condition_number;
  g.temperatures = fit.temperatures;
  g.observations = observations.size();
  g.positions_skipped = positions_skipped;
  g.notes = fit.notes;
  for (std::size_t k = 0; k < observations.size(); ++k) {
    const models::GyroPositionObservation& o = observations[k];
    GyroGPositionRecord p;
    p.log = where[k].first;
    p.position = where[k].second;
    p.temp_c = o.temp_c;
    for (std::size_t i = 0; i < 3; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      p.up[i] = o.up[ii];
      p.residual_rad_s[i] = k < fit.residuals_rad_s[i].size() ? fit.residuals_rad_s[i][k] : NAN;
      p.se_rad_s[i] = o.rate_se_rad_s[ii];
    }
    g.positions.push_back(p);
  }
  return g;
}

json ToJson(const GyroGRecord& g) {
  json positions = json::array();
  for (const GyroGPositionRecord& p : g.positions) positions.push_back(PositionJson(p));
  std::array<double, 3> chi2_per_dof{};
  for (std::size_t i = 0; i < 3; ++i)
    chi2_per_dof[i] = g.dof[i] > 0 ? g.chi2[i] / g.dof[i] : std::nan("");
  json quad_names = json::array();
  for (const char* q : kGyroGQuadraticNames) quad_names.push_back(q);
  return {{"unit", "rad/s per g"},
          {"model",
           "corrected = raw - offset(T, dT/dt) - G n [- quadratic terms in n], n = K(T)(a - "
           "b(T)) / |K(T)(a - b(T))| the calibrated up direction"},
          {"temperature_source", std::string(ToString(g.temperature_source))},
          {"calibrated_range_c", {g.model.scale.t_min_c, g.model.scale.t_max_c}},
          {"fit", g.model.quadratic ? "quadratic" : "linear"},
          {"g_rad_s_per_g", MatrixJson(g.model.G())},
          {"g_sigma_rad_s_per_g", MatrixJson(g.g_sigma)},
          {"quadratic_terms", quad_names},
          {"quadratic_rad_s", QuadraticJson(g, false)},
          {"quadratic_sigma_rad_s", QuadraticJson(g, true)},
          {"zero_g_offset", ModelJson(g)},
          {"latitude_deg", g.latitude_deg ? json(*g.latitude_deg) : json(nullptr)},
          {"earth_rate_floor_rad_s", Num(g.earth_rate_floor_rad_s)},
          {"worst_case_rad_s", Num(g.WorstCaseRadS())},
          {"metrics",
           {{"chi2", Three(g.chi2)},
            {"dof", Three(g.dof)},
            {"chi2_per_dof", Three(chi2_per_dof)},
            {"residual_rms_rad_s", Three(g.residual_rms_rad_s)},
            {"noise_floor_rad_s", Num(g.NoiseFloorRadS())},
            {"spanning_condition", Num(g.spanning_condition)},
            {"condition_number", Num(g.condition_number)},
            {"temperatures", g.temperatures},
            {"observations", g.observations},
            {"positions_skipped", g.positions_skipped}}},
          {"notes", g.notes},
          {"positions", positions}};
}

GyroGRecord GyroGRecordFromJson(const JsonField& n) {
  GyroGRecord g;
  g.temperature_source =
      n["temperature_source"].Enum<TemperatureSource>({{"sensor", TemperatureSource::kSensor},
                                                       {"case", TemperatureSource::kCase},
                                                       {"chamber", TemperatureSource::kChamber},
                                                       {"lag", TemperatureSource::kLag}});
  g.model = ModelFrom(n);
  const std::string fit = n["fit"].String();
  if (fit != (g.model.quadratic ? "quadratic" : "linear"))
    n["fit"].Fail(g.model.quadratic ? "expected \"quadratic\" (quadratic_rad_s is set)"
                                    : "expected \"linear\" (quadratic_rad_s is null)");
  g.g_sigma = MatrixFrom(n["g_sigma_rad_s_per_g"], true);
  if (g.model.quadratic) g.quadratic_sigma = QuadraticFrom(n["quadratic_sigma_rad_s"], true);
  if (const JsonField lat = n["latitude_deg"]; !lat.IsNull())
    g.latitude_deg = lat.NumberIn(-90.0, 90.0);
  g.earth_rate_floor_rad_s = n["earth_rate_floor_rad_s"].NumberOrNull();
  const JsonField met = n["metrics"];
  g.chi2 = ThreeFrom(met["chi2"], true);
  g.dof = ThreeFrom(met["dof"], true);
  g.residual_rms_rad_s = ThreeFrom(met["residual_rms_rad_s"], true);
  g.spanning_condition = met["spanning_condition"].NumberOrNull();
  g.condition_number = met["condition_number"].NumberOrNull();
  g.temperatures = static_cast<int>(met["temperatures"].Int(0, 1000000));
  g.observations = met["observations"].Count();
  g.positions_skipped = met["positions_skipped"].Count();
  g.notes = n["notes"].Strings();
  const JsonField pos = n["positions"];
  for (std::size_t i = 0; i < pos.Size(); ++i) g.positions.push_back(PositionFrom(pos.At(i)));
  return g;
}

}  // namespace thermocal::cli
