#include "triad_validate.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "triad_metrics.h"

namespace thermocal::cli {
namespace {

constexpr double kMaxTempSpanC = 0.5;  // as the fit (triad_pipeline.h)
constexpr double kMinPairGapC = 2.0;   // as the fit's soak gap (triad_fit.h)
// Raw directions further apart than this are not one placement of the unit: the calibration
// turns a vector by |K - I| at most (a few mrad for MEMS: 0.2 % scale, 2 mrad non-orthogonality).
constexpr double kMaxRawPairAngleMrad = 20.0;

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? std::nan("") : std::sqrt(s / static_cast<double>(v.size()));
}

double AngleMrad(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return 1e3 * std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

void CheckTriadLog(const TriadRecord& t, const chamber::PositionAnalysis& a,
                   const std::vector<PositionRowSums>& sums, std::size_t log_index,
                   TriadValidation* out) {
  if (sums.size() != a.positions.size())
    throw std::invalid_argument("CheckTriadLog: one row sum per position");
  out->gravity_m_s2 = t.gravity_m_s2;
  const std::size_t first = out->positions.size();
  for (std::size_t k = 0; k < a.positions.size(); ++k) {
    const chamber::Position& p = a.positions[k];
    if (sums[k].rows != p.end_row - p.begin_row || p.rows == 0) continue;
    const double s = sums[k].temp_sum, lo = sums[k].temp_lo, hi = sums[k].temp_hi;
    const Eigen::Vector3d raw(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]);
    const Eigen::Vector3d noise(p.accel_noise[0], p.accel_noise[1], p.accel_noise[2]);
    if (hi - lo > kMaxTempSpanC || !noise.allFinite() || !raw.allFinite()) {
      ++out->positions_skipped;
      continue;
    }
    TriadPositionCheck c;
    c.log = log_index;
    c.position = p.id;
    c.orientation = p.orientation;
    c.temp_c = s / static_cast<double>(p.end_row - p.begin_row);
    c.up = p.gravity_direction;
    const Eigen::Vector3d f = t.model.Correct(c.temp_c, raw);
    c.norm_error_m_s2 = f.norm() - t.gravity_m_s2;
    c.raw_norm_error_m_s2 = raw.norm() - t.gravity_m_s2;
    c.sigma_m_s2 = models::TriadSigma(noise, raw.normalized(), p.rows);
    c.corrected = {f.x(), f.y(), f.z()};
    c.sigma_across_m_s2 = noise.norm() / std::sqrt(3.0 * static_cast<double>(p.rows));
    out->positions.push_back(c);
  }
  // Pairs: same orientation, soaks apart.
  for (std::size_t i = first; i < out->positions.size(); ++i)
    for (std::size_t j = i + 1; j < out->positions.size(); ++j) {
      const TriadPositionCheck& x = out->positions[i];
      const TriadPositionCheck& y = out->positions[j];
      if (x.orientation != y.orientation || std::abs(x.temp_c - y.temp_c) <= kMinPairGapC) continue;
      const auto& px = a.positions[static_cast<std::size_t>(x.position)];
      const auto& py = a.positions[static_cast<std::size_t>(y.position)];
      const Eigen::Vector3d rx(px.accel_mean[0], px.accel_mean[1], px.accel_mean[2]);
      const Eigen::Vector3d ry(py.accel_mean[0], py.accel_mean[1], py.accel_mean[2]);
      const double raw_angle =
          AngleMrad(rx - t.model.Offset(x.temp_c), ry - t.model.Offset(y.temp_c));
      if (raw_angle > kMaxRawPairAngleMrad) {
        ++out->pairs_other_placement;
        continue;
      }
      TriadPairCheck pc;
      pc.log = log_index;
      pc.position_a = x.position;
      pc.position_b = y.position;
      pc.temp_a_c = x.temp_c;
      pc.temp_b_c = y.temp_c;
      pc.angle_mrad = AngleMrad(Eigen::Vector3d(x.corrected[0], x.corrected[1], x.corrected[2]),
                                Eigen::Vector3d(y.corrected[0], y.corrected[1], y.corrected[2]));
      pc.raw_angle_mrad = raw_angle;
      pc.sigma_mrad = 1e3 * std::hypot(x.sigma_across_m_s2, y.sigma_across_m_s2) / t.gravity_m_s2;
      out->pairs.push_back(pc);
    }
}

void Summarise(TriadValidation* v) {
  std::vector<double> e, raw, floor, ang, angf;
  v->norm_error_max_m_s2 = 0;
  for (const TriadPositionCheck& p : v->positions) {
    e.push_back(p.norm_error_m_s2);
    raw.push_back(p.raw_norm_error_m_s2);
    floor.push_back(p.sigma_m_s2);
    v->norm_error_max_m_s2 = std::max(v->norm_error_max_m_s2, std::abs(p.norm_error_m_s2));
  }
  v->angle_error_max_mrad = 0;
  for (const TriadPairCheck& p : v->pairs) {
    ang.push_back(p.angle_mrad);
    angf.push_back(p.sigma_mrad);
    v->angle_error_max_mrad = std::max(v->angle_error_max_mrad, p.angle_mrad);
  }
  v->norm_error_rms_m_s2 = Rms(e);
  v->raw_norm_error_rms_m_s2 = Rms(raw);
  v->noise_floor_rms_m_s2 = Rms(floor);
  v->floor_ratio = v->norm_error_rms_m_s2 / v->noise_floor_rms_m_s2;
  v->angle_error_rms_mrad = Rms(ang);
  v->angle_floor_rms_mrad = Rms(angf);
  if (v->pairs.empty()) v->angle_error_max_mrad = std::nan("");
  if (v->positions.empty()) v->norm_error_max_m_s2 = std::nan("");
}

MetricValues TriadMetricValues(const TriadValidation* v, const GyroValidation* g) {
  MetricValues out;
  const double nan = std::nan("");
  for (const TriadMetricDef& m : kTriadMetrics) out[TriadMetricName(m)] = nan;
  if (g && !g->positions.empty()) {
    const double rms = g->residual_rms_rad_s;
    out["gyro.residual_rms_rad_s"] = rms;
    out["gyro.residual_max_rad_s"] = g->residual_max_rad_s;
    out["gyro.floor_ratio"] = g->floor_ratio;
    out["gyro.improvement"] = rms > 0 ? g->raw_residual_rms_rad_s / rms : nan;
    out["gyro.g_improvement"] = rms > 0 ? g->residual_without_g_rms_rad_s / rms : nan;
  }
  if (!v) return out;
  const bool any = !v->positions.empty(), pairs = !v->pairs.empty();
  out["accelerometer.norm_error_rms_m_s2"] = any ? v->norm_error_rms_m_s2 : nan;
  out["accelerometer.norm_error_max_m_s2"] = any ? v->norm_error_max_m_s2 : nan;
  out["accelerometer.floor_ratio"] = any ? v->floor_ratio : nan;
  out["accelerometer.improvement"] =
      any && v->norm_error_rms_m_s2 > 0 ? v->raw_norm_error_rms_m_s2 / v->norm_error_rms_m_s2 : nan;
  out["accelerometer.angle_error_rms_mrad"] = pairs ? v->angle_error_rms_mrad : nan;
  out["accelerometer.angle_error_max_mrad"] = pairs ? v->angle_error_max_mrad : nan;
  return out;
}

nlohmann::json ToJson(const TriadValidation& v) {
  auto num = [](double x) {
    return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
  };
  nlohmann::json pos = nlohmann::json::array(), pairs = nlohmann::json::array();
  for (const TriadPositionCheck& p : v.positions)
    pos.push_back({{"log", p.log},
                   {"position", p.position},
                   {"orientation", p.orientation},
                   {"temp_c", num(p.temp_c)},
                   {"up", {p.up[0], p.up[1], p.up[2]}},
                   {"norm_error_m_s2", num(p.norm_error_m_s2)},
                   {"raw_norm_error_m_s2", num(p.raw_norm_error_m_s2)},
                   {"sigma_m_s2", num(p.sigma_m_s2)}});
  for (const TriadPairCheck& p : v.pairs)
    pairs.push_back({{"log", p.log},
                     {"positions", {p.position_a, p.position_b}},
                     {"temp_c", {num(p.temp_a_c), num(p.temp_b_c)}},
                     {"angle_mrad", num(p.angle_mrad)},
                     {"raw_angle_mrad", num(p.raw_angle_mrad)},
                     {"sigma_mrad", num(p.sigma_mrad)}});
  return {{"gravity_m_s2", v.gravity_m_s2},
          {"norm_error_rms_m_s2", num(v.norm_error_rms_m_s2)},
          {"norm_error_max_m_s2", num(v.norm_error_max_m_s2)},
          {"raw_norm_error_rms_m_s2", num(v.raw_norm_error_rms_m_s2)},
          {"noise_floor_rms_m_s2", num(v.noise_floor_rms_m_s2)},
          {"floor_ratio", num(v.floor_ratio)},
          {"angle_error_rms_mrad", num(v.angle_error_rms_mrad)},
          {"angle_error_max_mrad", num(v.angle_error_max_mrad)},
          {"angle_floor_rms_mrad", num(v.angle_floor_rms_mrad)},
          {"positions_skipped", v.positions_skipped},
          {"pairs_other_placement", v.pairs_other_placement},
          {"positions", pos},
          {"pairs", pairs}};
}

std::string TriadValidationText(const TriadValidation& v) {
  std::string s = fmt::format(
      "accelerometer triad: {} static positions ({} left out: temperature moving), |a| - g RMS "
      "{:.3g} mm/s^2 (max {:.3g}; noise floor {:.3g}, ratio {:.2f}; uncompensated {:.3g})\n",
      v.positions.size(), v.positions_skipped, 1e3 * v.norm_error_rms_m_s2,
      1e3 * v.norm_error_max_m_s2, 1e3 * v.noise_floor_rms_m_s2, v.floor_ratio,
      1e3 * v.raw_norm_error_rms_m_s2);
  if (v.pairs.empty())
    s += fmt::format(
        "  angles: no two positions in the same placement at soaks > 2 degC apart ({} pairs in "
        "one orientation group but > 20 mrad apart raw: other placements)\n",
        v.pairs_other_placement);
  else
    s += fmt::format(
        "  angles between {} same-orientation pairs at different soaks: RMS {:.3g} mrad (max "
        "{:.3g}; noise floor {:.3g})\n",
        v.pairs.size(), v.angle_error_rms_mrad, v.angle_error_max_mrad, v.angle_floor_rms_mrad);
  return s;
}

}  // namespace thermocal::cli
