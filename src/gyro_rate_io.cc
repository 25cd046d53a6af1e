#include "gyro_rate_io.h"

#include <fmt/core.h>

#include <Eigen/Dense>

#include <algorithm>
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

json Num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json MatrixJson(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(Num(m(r, c)));
    rows.push_back(row);
  }
  return rows;
}

Eigen::MatrixXd SquareFrom(const JsonField& f, std::size_t n) {
  if (f.Size() != n) f.Fail(fmt::format("expected a {}x{} matrix", n, n));
  Eigen::MatrixXd m(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  for (std::size_t r = 0; r < n; ++r) {
    const JsonField row = f.At(r);
    if (row.Size() != n) row.Fail(fmt::format("expected {} values", n));
    for (std::size_t c = 0; c < n; ++c)
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = row.At(c).Number();
  }
  return m;
}

std::array<double, 3> ThreeFrom(const JsonField& f) {
  if (f.Size() != 3) f.Fail("expected 3 values (x, y, z)");
  return {f.At(0).NumberOrNull(), f.At(1).NumberOrNull(), f.At(2).NumberOrNull()};
}

}  // namespace

Eigen::Matrix3d GyroScaleRecord::SSigma(double temp_c) const {
  const int n = model.order + 1;
  Eigen::VectorXd t(n);
  models::ChebyshevValues(model.X(temp_c), n, t.data());
  Eigen::Matrix3d s;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      s(i, j) = covariance[i].size() == 0
                    ? std::numeric_limits<double>::quiet_NaN()
                    : std::sqrt(std::max(0.0, t.dot(covariance[i].block(j * n, j * n, n, n) * t)));
  return s;
}

GyroScaleRecord MakeGyroScaleRecord(const models::GyroRateFitResult& fit, TemperatureSource source,
                                    const std::vector<double>& rates_dps, double rate_tolerance,
                                    std::size_t steps, std::size_t steps_skipped) {
  GyroScaleRecord g;
  g.temperature_source = source;
  g.model = fit.model;
  const Eigen::Index ns = 3 * (fit.model.order + 1);
  for (int i = 0; i < 3; ++i) g.covariance[i] = fit.covariance[i].topLeftCorner(ns, ns);
  g.offset_order = fit.offset_order;
  g.faces = fit.faces;
  g.temperatures = fit.temperatures;
  g.table_rates_dps = rates_dps;
  g.rate_tolerance = rate_tolerance;
  g.steps = steps;
  g.steps_skipped = steps_skipped;
  g.chi2 = fit.chi2;
  g.dof = fit.dof;
  g.residual_rms_rad_s = fit.residual_rms_rad_s;
  g.axes_condition = fit.axes_condition;
  g.condition_number = fit.condition_number;
  g.notes = fit.notes;
  return g;
}

json ToJson(const GyroScaleRecord& g) {
  json coefficients = json::array();
  for (const auto& c : g.model.coefficients) coefficients.push_back(c);
  json cov = json::array();
  for (const auto& c : g.covariance) cov.push_back(MatrixJson(c));
  json notes = json::array();
  for (const std::string& n : g.notes) notes.push_back(chamber::ValidUtf8(n));
  return {{"model",
           "corrected gyro = S(T)^-1 (gyro - offset(T)); S row-major, relative to the "
           "rate table's fixture axes"},
          {"temperature_source", ToString(g.temperature_source)},
          {"temp_range_c", {g.model.scale.t_min_c, g.model.scale.t_max_c}},
          {"order", g.model.order},
          {"s_row_major_chebyshev", coefficients},
          {"covariance_per_row", cov},
          {"rate_table", {{"rates_dps", g.table_rates_dps}, {"rate_tolerance", g.rate_tolerance}}},
          {"metrics",
           {{"steps", g.steps},
            {"steps_skipped", g.steps_skipped},
            {"faces", g.faces},
            {"temperatures", g.temperatures},
            {"offset_order", g.offset_order},
            {"chi2", {Num(g.chi2[0]), Num(g.chi2[1]), Num(g.chi2[2])}},
            {"dof", {Num(g.dof[0]), Num(g.dof[1]), Num(g.dof[2])}},
            {"residual_rms_rad_s",
             {Num(g.residual_rms_rad_s[0]), Num(g.residual_rms_rad_s[1]),
              Num(g.residual_rms_rad_s[2])}},
            {"axes_condition", Num(g.axes_condition)},
            {"condition_number", Num(g.condition_number)}}},
          {"notes", notes}};
}

GyroScaleRecord GyroScaleRecordFromJson(const JsonField& n) {
  n.OnlyKeys({"model", "temperature_source", "temp_range_c", "order", "s_row_major_chebyshev",
              "covariance_per_row", "rate_table", "metrics", "notes"});
  GyroScaleRecord g;
  g.temperature_source =
      n["temperature_source"].Enum<TemperatureSource>({{"sensor", TemperatureSource::kSensor},
                                                       {"case", TemperatureSource::kCase},
                                                       {"chamber", TemperatureSource::kChamber},
                                                       {"lag", TemperatureSource::kLag}});
  const JsonField range = n["temp_range_c"];
  if (range.Size() != 2) range.Fail("expected [min, max]");
  g.model.scale = {range.At(0).NumberIn(-100.0, 200.0), range.At(1).NumberIn(-100.0, 200.0)};
  if (!(g.model.scale.t_max_c > g.model.scale.t_min_c)) range.Fail("expected min < max");
  g.model.order = static_cast<int>(n["order"].Int(0, 6));
  const auto nc = static_cast<std::size_t>(g.model.order) + 1;
  const JsonField s = n["s_row_major_chebyshev"];
  if (s.Size() != 9) s.Fail("expected the 9 entries of S, row-major");
  for (std::size_t k = 0; k < 9; ++k) {
    g.model.coefficients[k] = s.At(k).Numbers();
    if (g.model.coefficients[k].size() != nc)
      s.At(k).Fail(fmt::format("expected {} Chebyshev coefficients (order {})", nc, g.model.order));
  }
  if (!(std::abs(g.model.S(g.model.scale.t_min_c).determinant()) > 1e-6) ||
      !(std::abs(g.model.S(g.model.scale.t_max_c).determinant()) > 1e-6))
    s.Fail("S is singular: not a gyro scale matrix");
  const JsonField cov = n["covariance_per_row"];
  if (!cov.IsNull()) {
    if (cov.Size() != 3) cov.Fail("expected one matrix per gyro axis");
    for (std::size_t i = 0; i < 3; ++i) g.covariance[i] = SquareFrom(cov.At(i), 3 * nc);
  }
  const JsonField table = n["rate_table"];
  g.table_rates_dps = table["rates_dps"].Numbers();
  g.rate_tolerance = table["rate_tolerance"].Number();
  const JsonField met = n["metrics"];
  g.steps = met["steps"].Count();
  g.steps_skipped = met["steps_skipped"].Count();
  g.faces = static_cast<int>(met["faces"].Int(0, 1000000));
  g.temperatures = static_cast<int>(met["temperatures"].Int(0, 1000000));
  g.offset_order = static_cast<int>(met["offset_order"].Int(0, 6));
  g.chi2 = ThreeFrom(met["chi2"]);
  g.dof = ThreeFrom(met["dof"]);
  g.residual_rms_rad_s = ThreeFrom(met["residual_rms_rad_s"]);
  g.axes_condition = met["axes_condition"].NumberOrNull();
  g.condition_number = met["condition_number"].NumberOrNull();
  g.notes = n["notes"].Strings();
  return g;
}

double WorstUncorrectedScaleError(const GyroScaleRecord& g) {
  double worst = 0;
  const int nt = 41;
  for (int i = 0; i < nt; ++i) {
    const double t =
        g.model.scale.t_min_c + (g.model.scale.t_max_c - g.model.scale.t_min_c) * i / (nt - 1);
    const Eigen::Matrix3d e = g.model.S(t) - Eigen::Matrix3d::Identity();
    worst = std::max(worst, Eigen::JacobiSVD<Eigen::Matrix3d>(e).singularValues()(0));
  }
  return worst;
}

std::string GyroScaleNotCarriedWarning(const GyroScaleRecord& g, const std::string& what) {
  const double worst = WorstUncorrectedScaleError(g);
  double top = 0;
  for (double r : g.table_rates_dps) top = std::max(top, r);
  return fmt::format(
      "the model's gyro scale factors and misalignment against temperature (triad.gyro_scale) "
      "are not in {}: uncorrected they leave up to {:.3g} % of the rate ({:.3g} deg/s at "
      "{:.4g} deg/s)",
      what, 100.0 * worst, worst * top, top);
}

std::string GyroScaleSummaryLine(const GyroScaleRecord& g) {
  const double mid = 0.5 * (g.model.scale.t_min_c + g.model.scale.t_max_c);
  const Eigen::Matrix3d s = g.model.S(mid), sigma = g.SSigma(mid);
  double mis = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) mis = std::max(mis, std::abs(s(i, j)));
  return fmt::format(
      "gyro scale: {} rate steps at {} temperatures on {} faces, order {}; S at {:.1f} degC "
      "diagonal {:.6f} / {:.6f} / {:.6f} (sigma {:.2g}), misalignment max {:.2f} mrad",
      g.steps, g.temperatures, g.faces, g.model.order, mid, s(0, 0), s(1, 1), s(2, 2),
      sigma.diagonal().maxCoeff(), 1e3 * mis);
}

}  // namespace thermocal::cli
