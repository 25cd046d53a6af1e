#include "fleet_family.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace thermocal::cli {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The mean over the grid of the model's dT/dt coefficient (offset at dT/dt = 1 minus at 0) and
// its standard error from the parameter covariance; NaN, NaN without a dT/dt term.
std::pair<double, double> RateCoefficient(const models::OffsetModel& m,
                                          const std::vector<double>& grid) {
  if (!m.terms().has_dtdt()) return {kNaN, kNaN};
  const int p = m.layout().size();
  std::vector<double> g1(static_cast<std::size_t>(p)), g0(g1.size());
  Eigen::VectorXd mean_g = Eigen::VectorXd::Zero(p);
  double mean = 0;
  const double t0 = m.time_origin_s();
  for (double t : grid) {
    mean += m.Offset(t, 1.0, t0, g1.data()) - m.Offset(t, 0.0, t0, g0.data());
    for (int i = 0; i < p; ++i)
      mean_g[i] += g1[static_cast<std::size_t>(i)] - g0[static_cast<std::size_t>(i)];
  }
  const double k = static_cast<double>(grid.size());
  mean /= k;
  mean_g /= k;
  const double var = m.has_covariance() ? mean_g.dot(m.covariance() * mean_g) : kNaN;
  return {mean, var >= 0 ? std::sqrt(var) : kNaN};
}

// The triad's offset parameter of accelerometer channel `c` (kOffsetX, Y, Z).
models::TriadParameter TriadOffset(chamber::Column c) {
  return static_cast<models::TriadParameter>(
      static_cast<int>(models::TriadParameter::kOffsetX) +
      (static_cast<int>(c) - static_cast<int>(chamber::Column::kAccelX)));
}

bool IsAccel(chamber::Column c) {
  return c == chamber::Column::kAccelX || c == chamber::Column::kAccelY ||
         c == chamber::Column::kAccelZ;
}

// Which units channel `c` is assessed over: those that fitted it as a channel, or, for an
// accelerometer channel, those calibrated by the triad (a turned unit: model.json "triad", whose
// b(T) is its offset; triad_io.h). The two are not comparable (a single-orientation unit's
// accelerometer offset holds its share of gravity, the triad's b(T) does not): the larger group
// is assessed (ties: the channel fits) and a note names the other. *triad: the triad group.
std::vector<std::size_t> ChannelUnits(chamber::Column c,
                                      const std::vector<std::optional<ModelFile>>& models,
                                      bool* triad, std::string* note) {
  std::vector<std::size_t> fitted, turned;
  for (std::size_t u = 0; u < models.size(); ++u) {
    if (!models[u]) continue;
    if (models[u]->Find(c))
      fitted.push_back(u);
    else if (IsAccel(c) && models[u]->accel_triad)
      turned.push_back(u);
  }
  *triad = turned.size() > fitted.size();
  if (!fitted.empty() && !turned.empty())
    *note = fmt::format(
        "{}: {} units calibrated by the accelerometer triad (offset b(T)) and {} fitted per "
        "channel in one orientation (offset with its share of gravity) are not comparable; "
        "assessed over the {} only",
        chamber::ColumnName(c), turned.size(), fitted.size(),
        *triad ? "triad units" : "single-orientation units");
  return *triad ? turned : fitted;
}

// Unit `m`'s curve, its standard error, rate and residual on the grid: its channel model, or the
// triad's b(T) with its standard error, no dT/dt term, and the triad's norm residual RMS. The
// rate is the channel's rate probe (thermal_models/rate_probe.h) when `probes` (every unit of
// the channel has one), else the chosen model's dT/dt coefficient (files from before the probe).
void AddUnit(const ModelFile& mf, chamber::Column c, bool triad, bool probes,
             models::FleetChannelInput* in) {
  std::vector<double> curve;
  double e2 = 0;
  for (double t : in->grid_c) {
    double e = 0;
    if (triad) {
      curve.push_back(mf.accel_triad->model.ParameterAt(TriadOffset(c), t));
      e = mf.accel_triad->ParameterSigma(TriadOffset(c), t);
    } else {
      curve.push_back(mf.Find(c)->model.SteadyState(t));
      e = mf.Find(c)->model.SteadyStateStdDev(t);
    }
    e2 += std::isfinite(e) ? e * e : 0.0;
  }
  in->curves.push_back(std::move(curve));
  in->curve_sigma.push_back(std::sqrt(e2 / static_cast<double>(kFleetGridPoints)));
  const ChannelModel* cm = triad ? nullptr : mf.Find(c);
  const auto [r, f] = triad ? std::pair{kNaN, kNaN}
                      : probes
                          ? std::pair{cm->rate_probe->coefficient, cm->rate_probe->standard_error}
                          : RateCoefficient(cm->model, in->grid_c);
  in->rate.push_back(r);
  in->rate_sigma.push_back(f);
  in->residual_rms.push_back(triad ? mf.accel_triad->residual_rms_m_s2 : mf.Find(c)->residual_rms);
}

// One channel's input over its units (ChannelUnits); false (and a note) when they are too few or
// their calibrated ranges overlap too little.
bool ChannelInput(chamber::Column c, const std::vector<std::optional<ModelFile>>& models,
                  FleetFamilyChannel* out, std::string* note) {
  double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
  bool triad = false;
  std::string mixed;
  out->units = ChannelUnits(c, models, &triad, &mixed);
  for (std::size_t u : out->units) {
    const models::TemperatureScale& sc =
        triad ? models[u]->accel_triad->model.scale : models[u]->Find(c)->model.scale();
    lo = std::max(lo, sc.t_min_c);
    hi = std::min(hi, sc.t_max_c);
  }
  *note = mixed;
  if (out->units.size() < models::kMinFleetUnits) {
    *note += (note->empty() ? "" : "; ") + fmt::format("{}: fitted in {} units, at least {} needed",
                                                       chamber::ColumnName(c), out->units.size(),
                                                       models::kMinFleetUnits);
    return false;
  }
  if (!(hi - lo >= kMinCommonSpanC)) {
    *note += (note->empty() ? "" : "; ") +
             fmt::format(
                 "{}: the units' calibrated ranges overlap over {:.1f} degC only (at least "
                 "{} needed)",
                 chamber::ColumnName(c), std::max(hi - lo, 0.0), kMinCommonSpanC);
    return false;
  }
  models::FleetChannelInput& in = out->input;
  for (std::size_t k = 0; k < kFleetGridPoints; ++k)
    in.grid_c.push_back(lo + (hi - lo) * static_cast<double>(k) / (kFleetGridPoints - 1));
  const bool probes =
      !triad && std::all_of(out->units.begin(), out->units.end(), [&](std::size_t u) {
        return models[u]->Find(c)->rate_probe.has_value();
      });
  out->rate_probes = probes;
  for (std::size_t u : out->units) AddUnit(*models[u], c, triad, probes, &in);
  return true;
}

// The reason for feature `f` of unit `i` (its position in the channel) being out of family.
std::string Reason(const FleetFamilyChannel& ch, const models::FleetFeature& f, std::size_t i) {
  const std::string name(chamber::ColumnName(ch.channel));
  const std::string unit(chamber::ColumnUnit(ch.channel));
  const double v = f.value[i], z = f.z[i];
  std::string what;
  if (f.name == "level" || f.name == "slope")
    what = fmt::format("curve {} {:+.3g} {} from the fleet median curve", f.name, v, unit);
  else if (f.name == "shape")
    what = fmt::format("curve shape (RMS about a line) {:.3g} {}, fleet median {:.3g}", v, unit,
                       f.median);
  else if (f.name == "rate")
    what = fmt::format("dT/dt {} {:.3g} {} per degC/s, fleet median {:.3g}",
                       ch.rate_probes ? "rate probe" : "coefficient", v, unit, f.median);
  else
    what = fmt::format("fit residual RMS {:.3g} {}, fleet median {:.3g}", v, unit, f.median);
  std::string text =
      fmt::format("{}: {} (robust z = {:.1f}, threshold {:.1f})", name, what, z, f.threshold);
  if (f.name != "rate" && f.name != "residual" && ch.result.outside95[i] > 0)
    text += fmt::format("; the curve leaves the fleet's 95 % envelope by {:.3g} {} at {:.1f} degC",
                        ch.result.outside95[i], unit, ch.input.grid_c[ch.result.outside95_at[i]]);
  return text;
}

}  // namespace

FleetFamily AssessFamily(const std::vector<std::string>& units,
                         const std::vector<std::optional<ModelFile>>& models, double false_alarm) {
  FleetFamily fam;
  fam.false_alarm = false_alarm;
  for (std::size_t u = 0; u < units.size(); ++u) {
    fam.units.push_back({units[u], std::nullopt, {}, nullptr});
    fam.units_assessed += models[u].has_value();
  }
  if (fam.units_assessed < models::kMinFleetUnits) {
    fam.note = fmt::format("not assessed: {} units with a model, at least {} needed",
                           fam.units_assessed, models::kMinFleetUnits);
    for (FleetFamilyUnit& u : fam.units) u.reasons.push_back(fam.note);
    return fam;
  }
  fam.assessed = true;
  fam.threshold = models::OutlierThreshold(fam.units_assessed, false_alarm);
  for (std::size_t u = 0; u < units.size(); ++u) {
    if (models[u])
      fam.units[u].out_of_family = false;
    else
      fam.units[u].reasons.push_back("not assessed: the unit has no model");
  }
  for (int i = 0; i < chamber::kNumSensorChannels; ++i) {
    FleetFamilyChannel ch;
    ch.channel = chamber::SensorChannel(i);
    std::string note;
    ch.input.false_alarm = false_alarm;
    const bool assessed = ChannelInput(ch.channel, models, &ch, &note);
    if (!note.empty()) fam.channel_notes.push_back(note);
    if (!assessed) continue;
    ch.result = models::AnalyseFleetChannel(ch.input);
    for (const models::FleetFeature& f : ch.result.features)
      for (std::size_t j = 0; j < ch.units.size(); ++j) {
        FleetFamilyUnit& u = fam.units[ch.units[j]];
        u.scores[std::string(chamber::ColumnName(ch.channel))][f.name] =
            std::isfinite(f.z[j]) ? nlohmann::json(f.z[j]) : nlohmann::json(nullptr);
        if (!f.Flags(j)) continue;
        u.out_of_family = true;
        u.reasons.push_back(Reason(ch, f, j));
      }
    fam.channels.push_back(std::move(ch));
  }
  return fam;
}

nlohmann::json FamilyJson(const FleetFamily& fam) {
  nlohmann::json j = {
      {"assessed", fam.assessed},
      {"rule",
       "robust z = (value - fleet median) / max(Qn scale, floor) of each channel's curve "
       "level, slope and shape (deviation from the fleet median curve on the common range), "
       "dT/dt rate probe (or the model's dT/dt coefficient for files without the probe) and "
       "fit residual RMS; out of family when |z| > threshold "
       "(docs/batch.md)"},
      {"units_assessed", fam.units_assessed},
      {"false_alarm_per_feature", fam.false_alarm},
      {"min_units", models::kMinFleetUnits}};
  if (!fam.assessed) {
    j["note"] = fam.note;
    return j;
  }
  j["threshold"] = fam.threshold;
  std::size_t flagged = 0;
  for (const FleetFamilyUnit& u : fam.units) flagged += u.out_of_family.value_or(false);
  j["units_out_of_family"] = flagged;
  nlohmann::json channels = nlohmann::json::object();
  for (const FleetFamilyChannel& ch : fam.channels) {
    nlohmann::json features = nlohmann::json::object();
    for (const models::FleetFeature& f : ch.result.features)
      features[f.name] = {{"median", f.median},
                          {"scale", f.scale},
                          {"one_sided", f.one_sided},
                          {"units_scored", f.scored},
                          {"threshold", std::isfinite(f.threshold) ? nlohmann::json(f.threshold)
                                                                   : nlohmann::json(nullptr)}};
    channels[std::string(chamber::ColumnName(ch.channel))] = {
        {"units", ch.units.size()},
        {"common_range_c", {ch.input.grid_c.front(), ch.input.grid_c.back()}},
        {"rate_from", ch.rate_probes ? "rate_probe" : "model_dtdt_term"},
        {"features", features}};
  }
  j["channels"] = channels;
  j["channel_notes"] = fam.channel_notes;
  return j;
}

}  // namespace thermocal::cli
