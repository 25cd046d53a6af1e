#include "gyro_validate.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include "thermal_models/gyro_g_sensitivity.h"

namespace thermocal::cli {
namespace {

constexpr double kMaxTempSpanC = 0.5;  // as the fit (triad_pipeline.h, gyro_g_pipeline.h)

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? std::nan("") : std::sqrt(s / static_cast<double>(v.size()));
}

using json = nlohmann::json;

json Three(const std::array<double, 3>& v) {
  auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  return {num(v[0]), num(v[1]), num(v[2])};
}

}  // namespace

void CheckGyroLog(const ModelFile& model, const chamber::PositionAnalysis& a,
                  const std::vector<PositionRowSums>& sums, std::size_t log_index,
                  GyroValidation* out) {
  if (sums.size() != a.positions.size())
    throw std::invalid_argument("CheckGyroLog: one row sum per position");
  if (!model.accel_triad) return;
  const TriadRecord& t = *model.accel_triad;
  out->has_g = model.gyro_g.has_value();
  double lat = 0;
  if (model.gyro_g) {
    out->latitude_deg = model.gyro_g->latitude_deg;
    out->earth_rate_floor_rad_s = model.gyro_g->earth_rate_floor_rad_s;
    if (out->latitude_deg) lat = *out->latitude_deg * M_PI / 180.0;
  } else {
    out->earth_rate_floor_rad_s = models::kEarthRateRadS / std::sqrt(3.0);
  }
  for (std::size_t k = 0; k < a.positions.size(); ++k) {
    const chamber::Position& p = a.positions[k];
    if (sums[k].rows != p.end_row - p.begin_row || p.rows < 2) continue;
    const double s = sums[k].temp_sum, lo = sums[k].temp_lo, hi = sums[k].temp_hi;
    GyroPositionCheck c;
    c.log = log_index;
    c.position = p.id;
    c.temp_c = s / static_cast<double>(p.end_row - p.begin_row);
    const Eigen::Vector3d f = t.model.Correct(
        c.temp_c, Eigen::Vector3d(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]));
    bool usable = hi - lo <= kMaxTempSpanC && f.allFinite() && f.norm() > 0;
    const Eigen::Vector3d n = usable ? f.normalized() : Eigen::Vector3d::Zero();
    const Eigen::Vector3d earth = out->latitude_deg
                                      ? Eigen::Vector3d(models::kEarthRateRadS * std::sin(lat) * n)
                                      : Eigen::Vector3d::Zero();
    const Eigen::Vector3d g_n =
        model.gyro_g ? model.gyro_g->Correction(n) : Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < 3 && usable; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      // The mean compensated gyro over the position's static rows: the raw mean minus the mean
      // correction (raw − compensated, smooth over a dwell, so its mean over the row range is its
      // mean over the static rows; a spike in a non-static block is in neither).
      const double corr = sums[k].gyro_correction[i];
      const double m = p.gyro_mean[i] - corr / static_cast<double>(p.end_row - p.begin_row);
      c.up[i] = n[ii];
      c.residual_rad_s[i] = m - earth[ii];
      c.raw_residual_rad_s[i] = p.gyro_mean[i] - earth[ii];
      c.residual_without_g_rad_s[i] = c.residual_rad_s[i] + g_n[ii];
      c.se_rad_s[i] = p.gyro_noise[i] / std::sqrt(static_cast<double>(p.rows));
      c.floor_rad_s[i] = std::hypot(c.se_rad_s[i], out->earth_rate_floor_rad_s);
      usable = std::isfinite(c.residual_rad_s[i]) && std::isfinite(c.floor_rad_s[i]);
    }
    if (!usable) {
      ++out->positions_skipped;
      continue;
    }
    out->positions.push_back(c);
  }
}

void Summarise(GyroValidation* v) {
  std::vector<double> e, raw, without, floor;
  v->residual_max_rad_s = 0;
  for (const GyroPositionCheck& p : v->positions)
    for (std::size_t i = 0; i < 3; ++i) {
      e.push_back(p.residual_rad_s[i]);
      raw.push_back(p.raw_residual_rad_s[i]);
      without.push_back(p.residual_without_g_rad_s[i]);
      floor.push_back(p.floor_rad_s[i]);
      v->residual_max_rad_s = std::max(v->residual_max_rad_s, std::abs(p.residual_rad_s[i]));
    }
  v->residual_rms_rad_s = Rms(e);
  v->raw_residual_rms_rad_s = Rms(raw);
  v->residual_without_g_rms_rad_s = Rms(without);
  v->floor_rms_rad_s = Rms(floor);
  v->floor_ratio = v->residual_rms_rad_s / v->floor_rms_rad_s;
  if (v->positions.empty()) v->residual_max_rad_s = std::nan("");
}

json ToJson(const GyroValidation& v) {
  auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  json pos = json::array();
  for (const GyroPositionCheck& p : v.positions)
    pos.push_back({{"log", p.log},
                   {"position", p.position},
                   {"temp_c", num(p.temp_c)},
                   {"up", Three(p.up)},
                   {"residual_rad_s", Three(p.residual_rad_s)},
                   {"raw_residual_rad_s", Three(p.raw_residual_rad_s)},
                   {"residual_without_g_rad_s", Three(p.residual_without_g_rad_s)},
                   {"se_rad_s", Three(p.se_rad_s)},
                   {"floor_rad_s", Three(p.floor_rad_s)}});
  return {{"g_sensitivity_applied", v.has_g},
          {"latitude_deg", v.latitude_deg ? json(*v.latitude_deg) : json(nullptr)},
          {"earth_rate_floor_rad_s", num(v.earth_rate_floor_rad_s)},
          {"residual_rms_rad_s", num(v.residual_rms_rad_s)},
          {"residual_max_rad_s", num(v.residual_max_rad_s)},
          {"raw_residual_rms_rad_s", num(v.raw_residual_rms_rad_s)},
          {"residual_without_g_rms_rad_s", num(v.residual_without_g_rms_rad_s)},
          {"floor_rms_rad_s", num(v.floor_rms_rad_s)},
          {"floor_ratio", num(v.floor_ratio)},
          {"positions_skipped", v.positions_skipped},
          {"positions", pos}};
}

std::string GyroValidationText(const GyroValidation& v) {
  return fmt::format(
      "gyro position residuals: {} static positions ({} left out: temperature moving), RMS "
      "{:.3g} rad/s per axis (max {:.3g}; noise floor {:.3g} with the Earth rate's {:.2g}, ratio "
      "{:.2f}; {}; uncompensated {:.3g}){}\n",
      v.positions.size(), v.positions_skipped, v.residual_rms_rad_s, v.residual_max_rad_s,
      v.floor_rms_rad_s, v.earth_rate_floor_rad_s, v.floor_ratio,
      v.has_g ? fmt::format("without the g-sensitivity {:.3g}", v.residual_without_g_rms_rad_s)
              : std::string("the model has no g-sensitivity"),
      v.raw_residual_rms_rad_s,
      v.latitude_deg ? fmt::format("; vertical Earth rate at {} deg taken off", *v.latitude_deg)
                     : std::string());
}

}  // namespace thermocal::cli
