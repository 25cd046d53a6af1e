#include "gyro_g_pipeline.h"

#include <fmt/core.h>

#include <cmath>
#include <stdexcept>
#include <utility>

#include "chamber/input_error.h"
#include "triad_pipeline.h"

namespace thermocal::cli {

std::string_view ToString(GyroGMode m) {
  switch (m) {
    case GyroGMode::kLinear:
      return "linear";
    case GyroGMode::kQuadratic:
      return "quadratic";
    case GyroGMode::kOff:
      return "off";
    case GyroGMode::kAuto:
      break;
  }
  return "auto";
}

std::optional<GyroGMode> GyroGModeFromString(std::string_view s) {
  for (GyroGMode m : {GyroGMode::kAuto, GyroGMode::kLinear, GyroGMode::kQuadratic, GyroGMode::kOff})
    if (ToString(m) == s) return m;
  return std::nullopt;
}

bool GyroGPipelineOptions::IsValid(std::string* why) const {
  if (!fit.IsValid(why)) return false;
  if (!(max_temp_span_c > 0) || !std::isfinite(max_temp_span_c)) {
    if (why)
      *why = fmt::format("gyro g-sensitivity: max_temp_span_c {} must be > 0", max_temp_span_c);
    return false;
  }
  return true;
}

namespace {

// The observations of one log's positions (temperature already the fit's), appended.
void AppendObservations(const chamber::PositionAnalysis& a, std::size_t li,
                        const TriadRecord& triad, double max_temp_span_c,
                        std::vector<models::GyroPositionObservation>* obs,
                        std::vector<std::pair<std::size_t, int>>* where, std::size_t* skipped) {
  for (const chamber::Position& p : a.positions) {
    models::GyroPositionObservation o;
    o.temp_c = p.temp_mean_c;
    o.id = p.id;
    bool usable = std::isfinite(p.temp_mean_c) && p.rows >= 2 &&
                  p.temp_max_c - p.temp_min_c <= max_temp_span_c;
    for (int i = 0; i < 3 && usable; ++i) {
      const auto k = static_cast<std::size_t>(i);
      o.rate_rad_s[i] = p.gyro_mean[k];
      o.rate_se_rad_s[i] = p.gyro_noise[k] / std::sqrt(static_cast<double>(p.rows));
      usable = std::isfinite(o.rate_rad_s[i]) && std::isfinite(o.rate_se_rad_s[i]) &&
               o.rate_se_rad_s[i] > 0;
    }
    const Eigen::Vector3d f = triad.model.Correct(
        p.temp_mean_c, Eigen::Vector3d(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]));
    usable = usable && f.allFinite() && f.norm() > 0;
    if (!usable) {
      ++*skipped;
      continue;
    }
    o.up = f.normalized();
    obs->push_back(o);
    where->emplace_back(li, p.id);
  }
}

// Not fitted under auto / off: the outcome with the note; under linear / quadratic the FitError.
GyroGFitOutcome NotFitted(const GyroGPipelineOptions& options, models::FitErrorKind kind,
                          const std::string& why) {
  if (options.mode == GyroGMode::kLinear || options.mode == GyroGMode::kQuadratic)
    throw models::FitError(kind, "gyro g-sensitivity: " + why);
  return {std::nullopt, "gyro g-sensitivity not fitted: " + why};
}

}  // namespace

GyroGFitOutcome FitGyroG(const std::vector<const chamber::ChamberLog*>& logs,
                         const std::vector<chamber::PositionAnalysis>& positions,
                         TemperatureSource source, const TriadRecord* triad, bool has_gyros,
                         const GyroGPipelineOptions& options,
                         const std::function<void(const std::string&)>& say) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (positions.size() != logs.size())
    throw std::invalid_argument("FitGyroG: one position analysis per log");
  if (options.mode == GyroGMode::kOff)
    return {std::nullopt, "gyro g-sensitivity not fitted (--gyro-g-sensitivity off)"};
  if (!triad) {
    if (options.mode == GyroGMode::kAuto) return {};  // one orientation: nothing to see
    return NotFitted(options, models::FitErrorKind::kNotObservable,
                     "needs the accelerometer triad (the unit turned through positions that span "
                     "the sphere), which was not fitted");
  }
  if (!has_gyros)
    return NotFitted(options, models::FitErrorKind::kBadInput,
                     "needs gyro_x, gyro_y and gyro_z among the fitted channels");
  std::vector<models::GyroPositionObservation> obs;
  std::vector<std::pair<std::size_t, int>> where;
  std::size_t skipped = 0;
  for (std::size_t li = 0; li < logs.size(); ++li)
    AppendObservations(positions[li], li, *triad, options.max_temp_span_c, &obs, &where, &skipped);
  models::GyroGSensitivityOptions fo = options.fit;
  fo.quadratic = options.mode == GyroGMode::kQuadratic;
  if (say)
    say(fmt::format(
        "fitting the gyro g-sensitivity ({}): {} static positions ({} left out: "
        "temperature moving by more than {} degC or no gyro noise estimate)",
        fo.quadratic ? "quadratic" : "linear", obs.size(), skipped, options.max_temp_span_c));
  try {
    const models::GyroGSensitivityResult fit = models::FitGyroGSensitivity(obs, fo);
    GyroGFitOutcome out;
    out.record = MakeGyroGRecord(fit, source, fo, obs, where, skipped);
    if (say) say(GyroGSummaryLine(*out.record));
    return out;
  } catch (const models::FitError& e) {
    GyroGFitOutcome out = NotFitted(options, e.kind(), e.what());
    if (say) say(out.note);
    return out;
  }
}

namespace {

// C(n) of one row: false (no up direction) when its calibrated accelerometer is not finite or
// below 0.1 g.
bool RowCorrection(const TriadRecord& triad, const GyroGRecord& g, double temp_c,
                   const Eigen::Vector3d& a, Eigen::Vector3d* c) {
  const Eigen::Vector3d f = triad.model.Correct(temp_c, a);
  if (!f.allFinite() || !(f.norm() > 0.1 * triad.gravity_m_s2)) return false;
  *c = g.Correction(f.normalized());
  return true;
}

void RequireAccelerometer(const chamber::ChamberLog& log) {
  using chamber::Column;
  if (!log.Has(Column::kAccelX) || !log.Has(Column::kAccelY) || !log.Has(Column::kAccelZ))
    throw chamber::InputError(log.report.path,
                              "the gyro g-sensitivity needs accel_x, accel_y and accel_z (the up "
                              "direction of every row)");
}

}  // namespace

GyroGRowCorrection GyroGCorrectionPerRow(const TriadRecord& triad, const GyroGRecord& g,
                                         const chamber::ChamberLog& log,
                                         std::span<const double> temp_c) {
  using chamber::Column;
  RequireAccelerometer(log);
  const std::size_t n = log.rows();
  if (temp_c.size() != n)
    throw std::invalid_argument("GyroGCorrectionPerRow: temperature of another length");
  GyroGRowCorrection out;
  for (auto& v : out.rad_s) v.assign(n, 0.0);
  const std::span<const double> ax = log[Column::kAccelX], ay = log[Column::kAccelY],
                                az = log[Column::kAccelZ];
  for (std::size_t r = 0; r < n; ++r) {
    Eigen::Vector3d c;
    if (!RowCorrection(triad, g, temp_c[r], Eigen::Vector3d(ax[r], ay[r], az[r]), &c)) {
      ++out.rows_without_up;
      continue;
    }
    for (int i = 0; i < 3; ++i) out.rad_s[static_cast<std::size_t>(i)][r] = c[i];
  }
  return out;
}

std::size_t SubtractGyroG(const TriadRecord& triad, const GyroGRecord& g,
                          const std::array<std::span<const double>, 3>& accel,
                          std::span<const double> temp_c,
                          const std::array<std::span<double>, 3>& gyro) {
  const std::size_t n = temp_c.size();
  for (std::size_t i = 0; i < 3; ++i)
    if (accel[i].size() != n || (!gyro[i].empty() && gyro[i].size() != n))
      throw std::invalid_argument("SubtractGyroG: rows of different lengths");
  std::size_t without_up = 0;
  for (std::size_t r = 0; r < n; ++r) {
    Eigen::Vector3d c;
    if (!RowCorrection(triad, g, temp_c[r], Eigen::Vector3d(accel[0][r], accel[1][r], accel[2][r]),
                       &c)) {
      ++without_up;
      continue;
    }
    for (std::size_t i = 0; i < 3; ++i)
      if (!gyro[i].empty()) gyro[i][r] -= c[static_cast<int>(i)];
  }
  return without_up;
}

chamber::ChamberLog LogWithoutGyroG(const TriadRecord& triad, const GyroGRecord& g,
                                    const chamber::ChamberLog& log,
                                    std::span<const double> temp_c) {
  using chamber::Column;
  RequireAccelerometer(log);
  if (temp_c.size() != log.rows())
    throw std::invalid_argument("LogWithoutGyroG: temperature of another length");
  chamber::ChamberLog out = log;
  SubtractGyroG(triad, g, {out[Column::kAccelX], out[Column::kAccelY], out[Column::kAccelZ]},
                temp_c, {out[Column::kGyroX], out[Column::kGyroY], out[Column::kGyroZ]});
  return out;
}

std::string GyroGSummaryLine(const GyroGRecord& g) {
  std::string chi;
  for (std::size_t i = 0; i < 3; ++i)
    chi += fmt::format("{}{:.2f}", i ? "/" : "", g.dof[i] > 0 ? g.chi2[i] / g.dof[i] : NAN);
  double rms = 0;
  for (double r : g.residual_rms_rad_s) rms += r * r / 3.0;
  const double worst = g.WorstCaseRadS();
  return fmt::format(
      "gyro g-sensitivity ({}): {} positions at {} temperatures, worst case |G n| {:.3g} rad/s "
      "per g ({:.3g} deg/s), residual RMS {:.3g} rad/s (noise floor {:.3g}), chi2/dof {}, "
      "condition {:.3g}",
      g.model.quadratic ? "quadratic" : "linear", g.observations, g.temperatures, worst,
      worst * 180.0 / M_PI, std::sqrt(rms), g.NoiseFloorRadS(), chi, g.spanning_condition);
}

}  // namespace thermocal::cli
