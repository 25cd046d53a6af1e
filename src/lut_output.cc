#include "lut_output.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "chamber/input_error.h"
#include "chamber/text_encoding.h"
#include "channel_select.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

using chamber::Column;
using chamber::InputError;

std::string Name(Column c) { return std::string(chamber::ColumnName(c)); }
std::string Unit(Column c) { return std::string(chamber::ColumnUnit(c)); }

}  // namespace

std::vector<PerChannelValue> ParsePerChannelValues(const std::vector<std::string>& items,
                                                   const std::vector<Column>& channels,
                                                   const std::string& option,
                                                   std::optional<PerChannelValue> fallback) {
  // Specificity: 0 = all, 1 = sensor, 2 = channel.
  std::vector<int> level(channels.size(), -1);
  std::vector<PerChannelValue> out(channels.size());
  for (const std::string& item : items) {
    std::string key, number = item;
    if (const auto eq = item.find('='); eq != std::string::npos) {
      key = item.substr(0, eq);
      number = item.substr(eq + 1);
    }
    PerChannelValue v;
    std::string digits = number;
    if (!digits.empty() && digits.back() == '%') {
      v.relative = true;
      digits.pop_back();
    }
    char* end = nullptr;
    const double x = digits.empty() ? 0.0 : std::strtod(digits.c_str(), &end);
    if (digits.empty() || end != digits.c_str() + digits.size() || !std::isfinite(x))
      throw InputError(option, fmt::format("'{}': expected V, V%, gyro=V, accel=V or <channel>=V "
                                           "with V a number",
                                           item));
    if (!(x > 0.0)) throw InputError(option, fmt::format("'{}': the value must be > 0", item));
    v.value = v.relative ? x / 100.0 : x;
    int lv = 0;
    std::optional<Column> only;
    if (key.empty()) {
      lv = 0;
    } else if (SensorFromName(key)) {
      lv = 1;
    } else {
      only = ChannelFromName(key);
      if (!only)
        throw InputError(option, fmt::format("'{}': unknown channel '{}' (expected gyro, accel, "
                                             "a channel name such as gyro_x_rad_s or its short "
                                             "form gyro_x)",
                                             item, key));
      if (std::find(channels.begin(), channels.end(), *only) == channels.end())
        throw InputError(
            option, fmt::format("'{}': channel {} is not among the channels exported", item, key));
      lv = 2;
    }
    for (std::size_t i = 0; i < channels.size(); ++i) {
      const Column c = channels[i];
      const bool applies =
          lv == 0 || (lv == 1 && SensorOf(c) == *SensorFromName(key)) || (lv == 2 && c == *only);
      if (applies && lv >= level[i]) {
        level[i] = lv;
        out[i] = v;
      }
    }
  }
  for (std::size_t i = 0; i < channels.size(); ++i) {
    if (level[i] >= 0) continue;
    if (!fallback)
      throw InputError(option, fmt::format("no value for channel {}", Name(channels[i])));
    out[i] = *fallback;
  }
  return out;
}

std::optional<LutFormat> LutFormatFromString(std::string_view s) {
  if (s == "csv") return LutFormat::kCsv;
  if (s == "json") return LutFormat::kJson;
  if (s == "c-header") return LutFormat::kCHeader;
  return std::nullopt;
}

std::string_view ToString(LutFormat f) {
  switch (f) {
    case LutFormat::kCsv:
      return "csv";
    case LutFormat::kJson:
      return "json";
    case LutFormat::kCHeader:
      break;
  }
  return "c-header";
}

/// The bound given to a flat curve's relative bound (0 % of a zero span): positive, and met
/// exactly.
constexpr double kFlatCurveBound = 1e-300;

void ResolveMaxInterpError(const std::vector<std::string>& items,
                           const std::vector<Column>& channels, std::optional<double> from_c,
                           std::optional<double> to_c,
                           std::vector<models::LutChannelRequest>* requests) {
  const std::vector<PerChannelValue> bounds =
      ParsePerChannelValues(items, channels, "--max-interp-error", PerChannelValue{0.001, true});
  double lo = -INFINITY, hi = INFINITY;
  for (const auto& r : *requests) {
    lo = std::max(lo, r.model->scale().t_min_c);
    hi = std::min(hi, r.model->scale().t_max_c);
  }
  const double from = from_c.value_or(lo), to = to_c.value_or(hi);
  for (std::size_t k = 0; k < requests->size(); ++k) {
    models::LutChannelRequest& r = (*requests)[k];
    const double span = bounds[k].relative ? models::SteadyStateSpan(*r.model, from, to) : 0.0;
    double b = bounds[k].Resolve(span);
    if (bounds[k].relative && !(b > 0.0)) b = kFlatCurveBound;
    r.max_interp_error = b;
  }
}

LutDocument MakeLutDocument(const ModelFile& mf, const std::string& model_path,
                            const std::string& model_sha256, const std::vector<Column>& channels,
                            const models::LutOptions& options,
                            const std::vector<std::string>& max_interp_error, bool triad) {
  if (channels.empty() && triad && mf.accel_triad)
    return TriadOnlyLutDocument(*mf.accel_triad, model_path, model_sha256, options);
  std::vector<models::LutChannelRequest> requests;
  for (Column c : channels)
    requests.push_back({std::string(chamber::ColumnName(c)), &mf.Find(c)->model, 0.0});
  if (!(options.step_c > 0.0))  // automatic step
    ResolveMaxInterpError(max_interp_error, channels,
                          std::isnan(options.from_c) ? std::nullopt : std::optional(options.from_c),
                          std::isnan(options.to_c) ? std::nullopt : std::optional(options.to_c),
                          &requests);
  LutDocument doc;
  doc.model_path = model_path;
  doc.model_sha256 = model_sha256;
  doc.channels = channels;
  doc.clamp_allowed = options.allow_clamp;
  doc.band = options.band;
  try {
    doc.table = models::SampleLut(requests, options);
  } catch (const models::LutError& e) {
    std::string msg = e.what();
    if (!options.allow_clamp && msg.find("never extrapolated") != std::string::npos)
      msg += "; pass --clamp to clamp such rows to the range and mark them";
    throw InputError(model_path, msg);
  }
  for (const auto& ch : doc.table.channels) {
    auto bad = [](double v) { return !std::isfinite(v); };
    if (std::any_of(ch.offset.begin(), ch.offset.end(), bad) ||
        std::any_of(ch.lo95.begin(), ch.lo95.end(), bad) ||
        std::any_of(ch.hi95.begin(), ch.hi95.end(), bad))
      throw InputError(model_path, "the model of " + ch.name + " gives non-finite values");
  }
  if (triad && mf.accel_triad)
    doc.triad = SampleTriadLut(*mf.accel_triad, doc.table.temp_c, doc.table.step_c);
  if (mf.gyro_g && mf.accel_triad && std::any_of(channels.begin(), channels.end(), chamber::IsGyro))
    doc.gyro_g = MakeGyroGLut(*mf.gyro_g, mf.accel_triad->gravity_m_s2);
  return doc;
}

LutText RenderLut(const LutDocument& doc, LutFormat format, const CHeaderOptions& header) {
  LutText out;
  out.storage_error.assign(doc.channels.size(), 0.0);
  out.scales.assign(doc.channels.size(), 0.0);
  switch (format) {
    case LutFormat::kCsv:
      out.text = FormatLutCsv(doc);
      break;
    case LutFormat::kJson:
      out.text =
          LutJson(doc).dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
      break;
    case LutFormat::kCHeader: {
      out.text = FormatLutCHeader(doc, header);
      if (header.type == CType::kFloat) {
        out.storage_error = FloatStorageError(doc);
      } else {
        const auto q = QuantiseLut(doc, header.type);
        for (std::size_t k = 0; k < q.size(); ++k) {
          out.storage_error[k] = q[k].offset.max_error;
          out.scales[k] = q[k].offset.scale;
        }
      }
      break;
    }
  }
  return out;
}

std::string FormatLutCsv(const LutDocument& doc) {
  const models::LutTable& t = doc.table;
  std::string out;
  auto meta = [&](const std::string& key, const std::string& value) {
    out += "# " + key + ": " + value + "\n";
  };
  meta("format", std::string(kLutFormat));
  meta("version", std::to_string(kLutVersion));
  meta("tool_version", THERMOCAL_VERSION);
  meta("model", chamber::ValidUtf8Line(doc.model_path));
  meta("model_sha256", doc.model_sha256);
  meta("quantity",
       "steady-state offset (dT/dt = 0, no drift) to subtract: corrected = raw - offset(T)");
  meta("interpolation", "linear between rows; beyond the first/last row, that row's value");
  meta("units", "temp_c degC; each channel in the unit of its name (rad/s, m/s^2)");
  meta("grid", fmt::format("t0_c={:.12g} step_c={:.12g} n={} to_c={:.12g}", t.t0_c, t.step_c, t.n,
                           t.to_c()));
  meta("step", t.automatic_step
                   ? std::string("automatic (coarsest uniform step meeting max_interp_error)")
                   : fmt::format("fixed (requested {:.12g} degC)", t.requested_step_c));
  meta("clamp", doc.clamp_allowed
                    ? fmt::format("allowed ({} rows clamped)",
                                  std::count(t.clamped.begin(), t.clamped.end(), true))
                    : std::string("not allowed"));
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const models::LutChannel& ch = t.channels[k];
    std::string s = fmt::format("unit={} calibrated_range_c={:.12g}..{:.12g} interp_error={:.6g}",
                                Unit(doc.channels[k]), ch.t_min_c, ch.t_max_c, ch.interp_error);
    if (t.automatic_step) s += fmt::format(" max_interp_error={:.6g}", ch.max_interp_error);
    meta("channel " + ch.name, s);
  }
  if (doc.band)
    meta("band",
         "<channel>_lo95, <channel>_hi95: 95 % band of the offset (1.96 sigma, parameter "
         "covariance)");
  if (doc.clamp_allowed)
    meta("clamped_column", "1 = outside the calibrated range of a channel: value at its end");
  if (doc.triad)
    meta("accelerometer_triad",
         fmt::format("accel_scale_* accel_non_orth_* [-] accel_offset_* [m/s^2]: corrected = "
                     "K(T) (raw - b(T)), K upper-triangular; calibrated_range_c={:.12g}..{:.12g} "
                     "gravity_m_s2={:.12g}",
                     doc.triad->t_min_c, doc.triad->t_max_c, doc.triad->gravity_m_s2));
  if (doc.gyro_g) meta("gyro_g_sensitivity", GyroGLutCsvMeta(*doc.gyro_g));
  out += "temp_c";
  for (const auto& ch : t.channels) out += "," + ch.name;
  if (doc.triad)
    for (int q = 0; q < models::kNumTriadParameters; ++q)
      out += fmt::format(",{}", TriadLutColumn(q));
  if (doc.band)
    for (const auto& ch : t.channels) out += "," + ch.name + "_lo95," + ch.name + "_hi95";
  if (doc.clamp_allowed) out += ",clamped";
  out += "\n";
  for (int i = 0; i < t.n; ++i) {
    out += fmt::format("{:.12g}", t.temp_c[i]);
    for (const auto& ch : t.channels) out += fmt::format(",{}", ch.offset[i]);
    if (doc.triad)
      for (const auto& v : doc.triad->values) out += fmt::format(",{}", v[i]);
    if (doc.band)
      for (const auto& ch : t.channels) out += fmt::format(",{},{}", ch.lo95[i], ch.hi95[i]);
    if (doc.clamp_allowed) out += t.clamped[i] ? ",1" : ",0";
    out += "\n";
  }
  return out;
}

nlohmann::ordered_json LutJson(const LutDocument& doc) {
  const models::LutTable& t = doc.table;
  nlohmann::ordered_json j;
  j["format"] = kLutFormat;
  j["version"] = kLutVersion;
  j["tool_version"] = THERMOCAL_VERSION;
  j["model"] = {{"path", chamber::ValidUtf8(doc.model_path)}, {"sha256", doc.model_sha256}};
  j["quantity"] =
      "steady-state offset (dT/dt = 0, no drift) to subtract: corrected = raw - offset(T)";
  j["interpolation"] = "linear, clamped to the first and last node";
  j["grid"] = {{"t0_c", t.t0_c},
               {"step_c", t.step_c},
               {"n", t.n},
               {"to_c", t.to_c()},
               {"step_mode", t.automatic_step ? "automatic" : "fixed"},
               {"requested_step_c", t.automatic_step ? nlohmann::ordered_json(nullptr)
                                                     : nlohmann::ordered_json(t.requested_step_c)}};
  j["clamp_allowed"] = doc.clamp_allowed;
  j["band"] = doc.band;
  j["temp_c"] = t.temp_c;
  if (doc.clamp_allowed) j["clamped"] = t.clamped;
  nlohmann::ordered_json order = nlohmann::ordered_json::array();
  nlohmann::ordered_json chans = nlohmann::ordered_json::object();
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const models::LutChannel& ch = t.channels[k];
    order.push_back(ch.name);
    nlohmann::ordered_json c;
    c["unit"] = Unit(doc.channels[k]);
    c["calibrated_range_c"] = {ch.t_min_c, ch.t_max_c};
    c["interp_error"] = ch.interp_error;
    c["max_interp_error"] = t.automatic_step ? nlohmann::ordered_json(ch.max_interp_error)
                                             : nlohmann::ordered_json(nullptr);
    c["offset"] = ch.offset;
    if (doc.band) {
      c["lo95"] = ch.lo95;
      c["hi95"] = ch.hi95;
    }
    c["clamped"] = ch.clamped;
    chans[ch.name] = c;
  }
  j["channel_order"] = order;
  j["channels"] = chans;
  if (doc.triad) j["accelerometer_triad"] = TriadLutJson(*doc.triad);
  if (doc.gyro_g) j["gyro_g_sensitivity"] = GyroGLutJson(*doc.gyro_g);
  return j;
}

}  // namespace thermocal::cli
