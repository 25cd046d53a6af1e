#include "lut_output.h"

#include <fmt/core.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>

#include "c_literal.h"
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

/// An input string (a file name) inside a C block comment: one line of valid UTF-8, and no "*/"
/// that would end the comment.
std::string CComment(const std::string& s) {
  std::string out = chamber::ValidUtf8Line(s);
  for (std::size_t at = out.find("*/"); at != std::string::npos; at = out.find("*/", at + 2))
    out.replace(at, 2, "*\\/");
  return out;
}

std::string Upper(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return s;
}

bool IsCIdentifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_';
  });
}

/// Node ranges "0..3, 78..80" of a mask.
std::string Ranges(const std::vector<bool>& mask) {
  std::string out;
  const int n = static_cast<int>(mask.size());
  for (int i = 0; i < n;) {
    if (!mask[i]) {
      ++i;
      continue;
    }
    int j = i;
    while (j + 1 < n && mask[j + 1]) ++j;
    if (!out.empty()) out += ", ";
    out += i == j ? fmt::format("{}", i) : fmt::format("{}..{}", i, j);
    i = j + 1;
  }
  return out.empty() ? "none" : out;
}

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

std::optional<CType> CTypeFromString(std::string_view s) {
  if (s == "float") return CType::kFloat;
  if (s == "int16") return CType::kInt16;
  if (s == "int32") return CType::kInt32;
  return std::nullopt;
}

std::string_view ToString(CType t) {
  switch (t) {
    case CType::kFloat:
      return "float";
    case CType::kInt16:
      return "int16";
    case CType::kInt32:
      return "int32";
  }
  return "float";
}

std::string CDoubleLiteral(double v) {
  std::string s = fmt::format("{:.17g}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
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

std::vector<QuantisedChannel> QuantiseLut(const LutDocument& doc, CType type) {
  std::vector<QuantisedChannel> out;
  if (type == CType::kFloat) return out;
  const auto ft =
      type == CType::kInt16 ? models::FixedPointType::kInt16 : models::FixedPointType::kInt32;
  for (const auto& ch : doc.table.channels) {
    double max_abs = 0.0;
    for (double v : ch.offset) max_abs = std::max(max_abs, std::abs(v));
    for (double v : ch.lo95) max_abs = std::max(max_abs, std::abs(v));
    for (double v : ch.hi95) max_abs = std::max(max_abs, std::abs(v));
    const double scale = models::FixedPointScale(max_abs, ft);
    QuantisedChannel q;
    q.offset = models::Quantise(ch.offset, scale, ft);
    q.lo95 = models::Quantise(ch.lo95, scale, ft);
    q.hi95 = models::Quantise(ch.hi95, scale, ft);
    out.push_back(std::move(q));
  }
  return out;
}

std::vector<double> FloatStorageError(const LutDocument& doc) {
  std::vector<double> out;
  for (const auto& ch : doc.table.channels) {
    double worst = 0.0;
    for (double v : ch.offset)
      worst = std::max(worst, std::abs(static_cast<double>(static_cast<float>(v)) - v));
    out.push_back(worst);
  }
  return out;
}

namespace {

// What every part of the C header needs: the table, the names, the storage type and its
// quantisation (fixed point) or float error.
struct CHeaderParts {
  const LutDocument& doc;
  std::string p, P;  ///< the prefix, and in upper case for the macros
  bool fixed = false;
  std::string ctype;  ///< int16_t, int32_t or float
  std::vector<QuantisedChannel> quant;
  std::vector<double> float_err;
};

// The comment at the top: what the table is, its grid, lookup, storage and per-channel errors.
void AppendHeaderComment(const CHeaderParts& h, std::string* out) {
  const LutDocument& doc = h.doc;
  const models::LutTable& t = doc.table;
  std::string& o = *out;
  o +=
      "/* " + h.p + ": thermal offset lookup table generated by thermocal " THERMOCAL_VERSION ".\n";
  o += " *\n";
  o += " * Steady-state offset (dT/dt = 0, no drift) to SUBTRACT from the raw reading:\n";
  o += " *   corrected = raw - offset(T)\n";
  o += " * Model: " + CComment(doc.model_path) + "\n";
  o += " * Model SHA-256: " + doc.model_sha256 + "\n";
  o += fmt::format(
      " * Grid: T_i = {0}_T0_C + i * {0}_STEP_C, i = 0 .. {0}_N - 1 [degC] ({1:.12g} .. "
      "{2:.12g} degC, {3} nodes).\n",
      h.P, t.t0_c, t.to_c(), t.n);
  o +=
      " * Lookup: linear interpolation between nodes; temperatures beyond the first or last node\n";
  o += " * (and NaN) give the value of that end node. Arithmetic in float.\n";
  if (h.fixed)
    o += fmt::format(" * Storage: {} codes; value = code * <CHANNEL>_SCALE (a power of two).\n",
                     h.ctype);
  else
    o += " * Storage: float.\n";
  o += " *\n * channel: unit, calibrated range, interpolation error, storage error"
       "\n * (both worst case, in the channel unit; the lookup is within their sum of the model)\n";
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const auto& ch = t.channels[k];
    const double storage = h.fixed ? h.quant[k].offset.max_error : h.float_err[k];
    o += fmt::format(" *   {}: {}, {:.12g} .. {:.12g} degC, {:.6g}, {:.6g}", ch.name,
                     Unit(doc.channels[k]), ch.t_min_c, ch.t_max_c, ch.interp_error, storage);
    if (h.fixed) o += fmt::format(", scale {:.6g} per LSB", h.quant[k].offset.scale);
    o += "\n";
    if (std::any_of(ch.clamped.begin(), ch.clamped.end(), [](bool b) { return b; }))
      o += " *     clamped nodes (outside the calibrated range, end value): " + Ranges(ch.clamped) +
           "\n";
  }
  if (doc.band)
    o += " * <channel>_lo95 / _hi95: 95 % band of the offset (1.96 sigma of the fit).\n";
  o += " *\n * Valid C99 and C++.\n */\n";
}

// The include guard's opening, the includes and the grid's macros (and each channel's scale).
void AppendDefines(const CHeaderParts& h, const std::string& guard, std::string* out) {
  const models::LutTable& t = h.doc.table;
  std::string& o = *out;
  o += "#ifndef " + guard + "\n#define " + guard + "\n\n";
  if (h.fixed) o += "#include <stdint.h>\n\n";
  o += fmt::format("#define {}_N {}\n", h.P, t.n);
  o += fmt::format("#define {}_T0_C {}\n", h.P, CDoubleLiteral(t.t0_c));
  o += fmt::format("#define {}_STEP_C {}\n", h.P, CDoubleLiteral(t.step_c));
  o += fmt::format("#define {}_NUM_CHANNELS {}\n", h.P, t.channels.size());
  for (std::size_t k = 0; k < t.channels.size(); ++k)
    if (h.fixed)
      o += fmt::format("#define {}_{}_SCALE {} /* {} per LSB */\n", h.P, Upper(t.channels[k].name),
                       CDoubleLiteral(h.quant[k].offset.scale), Unit(h.doc.channels[k]));
  o += "\n";
}

// One static array of N values (float literals, or the fixed-point codes of `q`), six a line.
void AppendArray(const CHeaderParts& h, const std::string& name, const std::vector<double>& values,
                 const models::FixedPointArray* q, std::string* out) {
  std::string& o = *out;
  o += fmt::format("static const {} {}_{}[{}_N] = {{", h.ctype, h.p, name, h.P);
  for (std::size_t i = 0; i < values.size(); ++i) {
    o += i % 6 == 0 ? "\n    " : " ";
    if (q) {
      o += fmt::format("{}", q->codes[i]);
    } else {
      o += CFloatLiteral(values[i]);
    }
    if (i + 1 < values.size()) o += ",";
  }
  o += "};\n";
}

// Each channel's offset array (and its band's, with doc.band).
void AppendArrays(const CHeaderParts& h, std::string* out) {
  const models::LutTable& t = h.doc.table;
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const auto& ch = t.channels[k];
    *out += fmt::format("/* {} [{}] at T_i */\n", ch.name, Unit(h.doc.channels[k]));
    AppendArray(h, ch.name, ch.offset, h.fixed ? &h.quant[k].offset : nullptr, out);
    if (h.doc.band) {
      AppendArray(h, ch.name + "_lo95", ch.lo95, h.fixed ? &h.quant[k].lo95 : nullptr, out);
      AppendArray(h, ch.name + "_hi95", ch.hi95, h.fixed ? &h.quant[k].hi95 : nullptr, out);
    }
  }
  *out += "\n";
}

// The grid's <p>_locate and <p>_interp functions.
void AppendLookup(const CHeaderParts& h, std::string* out) {
  const std::string& p = h.p;
  const std::string& P = h.P;
  std::string& o = *out;
  o +=
      "/* Interval index i in [0, N-2] and fraction *frac in [0, 1] of temp_c; clamps at the ends. "
      "*/\n";
  o += fmt::format("static inline int {}_locate(float temp_c, float* frac) {{\n", p);
  o += fmt::format("  const float u = (temp_c - (float){0}_T0_C) / (float){0}_STEP_C;\n", P);
  o += "  int i;\n";
  o += "  if (!(u > 0.0f)) {\n    *frac = 0.0f;\n    return 0;\n  }\n";
  o += fmt::format(
      "  if (u >= (float)({0}_N - 1)) {{\n    *frac = 1.0f;\n    return {0}_N - 2;\n  }}\n", P);
  o += "  i = (int)u;\n";
  o += fmt::format("  if (i > {}_N - 2) i = {}_N - 2;\n", P, P);
  o += "  *frac = u - (float)i;\n";
  o += "  return i;\n}\n\n";
  o += "/* Linear interpolation of a table of this grid at temp_c";
  if (h.fixed) o += " (codes times scale)";
  o += ". */\n";
  if (h.fixed)
    o += fmt::format(
        "static inline float {}_interp(const {}* table, float scale, float temp_c) {{\n", p,
        h.ctype);
  else
    o += fmt::format("static inline float {}_interp(const float* table, float temp_c) {{\n", p);
  o += "  float f;\n";
  o += fmt::format("  const int i = {}_locate(temp_c, &f);\n", p);
  o += "  const float a = (float)table[i], b = (float)table[i + 1];\n";
  o += h.fixed ? "  return (a + (b - a) * f) * scale;\n" : "  return a + (b - a) * f;\n";
  o += "}\n\n";
}

// Per channel <p>_<channel>_at(temp_c): its offset at a temperature.
void AppendChannelAccessors(const CHeaderParts& h, std::string* out) {
  const models::LutTable& t = h.doc.table;
  std::string& o = *out;
  for (std::size_t k = 0; k < t.channels.size(); ++k) {
    const auto& ch = t.channels[k];
    o +=
        fmt::format("/* Offset of {} [{}] at temp_c [degC]: subtract it from the raw reading. */\n",
                    ch.name, Unit(h.doc.channels[k]));
    o += fmt::format("static inline float {}_{}_at(float temp_c) {{\n", h.p, ch.name);
    if (h.fixed)
      o += fmt::format("  return {0}_interp({0}_{1}, (float){2}_{3}_SCALE, temp_c);\n", h.p,
                       ch.name, h.P, Upper(ch.name));
    else
      o += fmt::format("  return {0}_interp({0}_{1}, temp_c);\n", h.p, ch.name);
    o += "}\n";
  }
}

}  // namespace

std::string FormatLutCHeader(const LutDocument& doc, const CHeaderOptions& options) {
  if (!IsCIdentifier(options.prefix))
    throw InputError("--c-name", fmt::format("'{}' is not a C identifier", options.prefix));
  const CHeaderParts h{doc,
                       options.prefix,
                       Upper(options.prefix),
                       options.type != CType::kFloat,
                       options.type == CType::kInt16   ? "int16_t"
                       : options.type == CType::kInt32 ? "int32_t"
                                                       : "float",
                       QuantiseLut(doc, options.type),
                       FloatStorageError(doc)};
  const std::string guard = h.P + "_H_";
  std::string o;
  AppendHeaderComment(h, &o);
  AppendDefines(h, guard, &o);
  AppendArrays(h, &o);
  AppendLookup(h, &o);
  AppendChannelAccessors(h, &o);
  if (doc.triad) {
    o += "\n";
    AppendTriadCHeader(*doc.triad, h.p, h.P, &o);
  }
  if (doc.gyro_g) {
    o += "\n#include <math.h>\n\n";
    AppendGyroGCHeader(*doc.gyro_g, h.p, &o);
  }
  o += "\n#endif /* " + guard + " */\n";
  return o;
}

}  // namespace thermocal::cli
