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
                         TemperatureSource source,
                         const std::vector<std::vector<double>>& lag_temperature_c,
                         const TriadRecord* triad, bool has_gyros,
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
    AppendObservations(source == TemperatureSource::kLag
                           ? PositionsWithLagTemperature(positions[li], lag_temperature_c.at(li))
                           : positions[li],
                       li, *triad, options.max_temp_span_c, &obs, &where, &skipped);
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

GyroGRowCorrection GyroGCorrectionPerRow(const TriadRecord& triad, const GyroGRecord& g,
                                         const chamber::ChamberLog& log,
                                         std::span<const double> temp_c) {
  using chamber::Column;
  if (!log.Has(Column::kAccelX) || !log.Has(Column::kAccelY) || !log.Has(Column::kAccelZ))
    throw chamber::InputError(log.report.path,
                              "the gyro g-sensitivity needs accel_x, accel_y and accel_z (the up "
                              "direction of every row)");
  const std::size_t n = log.rows();
  if (temp_c.size() != n)
    throw std::invalid_argument("GyroGCorrectionPerRow: temperature of another length");
  GyroGRowCorrection out;
  for (auto& v : out.rad_s) v.assign(n, 0.0);
  const std::span<const double> ax = log[Column::kAccelX], ay = log[Column::kAccelY],
                                az = log[Column::kAccelZ];
  const double min_norm = 0.1 * triad.gravity_m_s2;
  for (std::size_t r = 0; r < n; ++r) {
    const Eigen::Vector3d f = triad.model.Correct(temp_c[r], Eigen::Vector3d(ax[r], ay[r], az[r]));
    if (!f.allFinite() || !(f.norm() > min_norm)) {
      ++out.rows_without_up;
      continue;
    }
    const Eigen::Vector3d c = g.Correction(f.normalized());
    for (int i = 0; i < 3; ++i) out.rad_s[static_cast<std::size_t>(i)][r] = c[i];
  }
  return out;
}

chamber::ChamberLog LogWithoutGyroG(const TriadRecord& triad, const GyroGRecord& g,
                                    const chamber::ChamberLog& log,
                                    std::span<const double> temp_c) {
  const GyroGRowCorrection c = GyroGCorrectionPerRow(triad, g, log, temp_c);
  chamber::ChamberLog out = log;
  const std::array<chamber::Column, 3> gyros = {chamber::Column::kGyroX, chamber::Column::kGyroY,
                                                chamber::Column::kGyroZ};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!out.Has(gyros[i])) continue;
    std::vector<double>& v = out[gyros[i]];
    for (std::size_t r = 0; r < v.size(); ++r) v[r] -= c.rad_s[i][r];
  }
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
