#include "triad_lut.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "c_literal.h"
#include "chamber/input_error.h"
#include "lut_output.h"
#include "thermal_models/lut.h"

namespace thermocal::cli {
namespace {

using models::kNumTriadParameters;
using models::TriadParameter;

// A C float literal that reads back to the nearest float of v ("1.00213456f").
}  // namespace

std::string TriadLutColumn(int parameter) {
  return "accel_" + std::string(models::ToString(static_cast<TriadParameter>(parameter)));
}

TriadLut SampleTriadLut(const TriadRecord& t, const std::vector<double>& temp_c, double step_c) {
  if (temp_c.size() < 2 || !(step_c > 0))
    throw std::invalid_argument("SampleTriadLut: at least two nodes and a positive step");
  TriadLut lut;
  lut.t_min_c = t.model.scale.t_min_c;
  lut.t_max_c = t.model.scale.t_max_c;
  lut.gravity_m_s2 = t.gravity_m_s2;
  for (const double temp : temp_c) lut.clamped.push_back(temp < lut.t_min_c || temp > lut.t_max_c);
  constexpr int kCheck = 8;
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const auto q = static_cast<TriadParameter>(p);
    std::vector<double>& v = lut.values[static_cast<std::size_t>(p)];
    for (const double temp : temp_c) v.push_back(t.model.ParameterAt(q, temp));
    double worst = 0;
    for (std::size_t i = 0; i + 1 < temp_c.size(); ++i)
      for (int k = 1; k < kCheck; ++k) {
        const double temp = temp_c[i] + (temp_c[i + 1] - temp_c[i]) * k / kCheck;
        const double lin = models::LutInterpolate(v, temp_c.front(), step_c, temp);
        worst = std::max(worst, std::abs(lin - t.model.ParameterAt(q, temp)));
      }
    lut.interp_error[static_cast<std::size_t>(p)] = worst;
  }
  return lut;
}

nlohmann::ordered_json TriadLutJson(const TriadLut& lut) {
  nlohmann::ordered_json j;
  j["model"] = "corrected = K(T) (raw - b(T)), K upper-triangular";
  j["calibrated_range_c"] = {lut.t_min_c, lut.t_max_c};
  j["gravity_m_s2"] = lut.gravity_m_s2;
  j["clamped"] = lut.clamped;
  nlohmann::ordered_json params = nlohmann::ordered_json::object();
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const std::size_t i = static_cast<std::size_t>(p);
    params[std::string(models::ToString(static_cast<TriadParameter>(p)))] = {
        {"unit", p < 6 ? "-" : "m/s^2"},
        {"interp_error", lut.interp_error[i]},
        {"values", lut.values[i]}};
  }
  j["parameters"] = params;
  return j;
}

void AppendTriadCHeader(const TriadLut& lut, const std::string& p, const std::string& P,
                        std::string* out) {
  std::string& o = *out;
  o += fmt::format(
      "/* Accelerometer triad at T_i (calibrated {:.6g} .. {:.6g} degC, gravity {:.6g} m/s^2):\n"
      " * corrected = K(T) (raw - b(T)), K upper-triangular: [kx kxy kxz; 0 ky kyz; 0 0 kz].\n"
      " * Always float (a scale factor ~1 needs more than 16 bits). */\n",
      lut.t_min_c, lut.t_max_c, lut.gravity_m_s2);
  for (int q = 0; q < kNumTriadParameters; ++q) {
    const std::vector<double>& v = lut.values[static_cast<std::size_t>(q)];
    o += fmt::format("static const float {}_{}[{}_N] = {{", p, TriadLutColumn(q), P);
    for (std::size_t i = 0; i < v.size(); ++i) {
      o += i % 6 == 0 ? "\n    " : " ";
      o += CFloatLiteral(v[i]);
      if (i + 1 < v.size()) o += ",";
    }
    o += "};\n";
  }
  o +=
      "\n/* K (kx, ky, kz, kxy, kxz, kyz) and b [m/s^2] of the accelerometer triad at temp_c. */\n";
  o += fmt::format(
      "static inline void {}_accel_triad_at(float temp_c, float k[6], float b[3]) {{\n", p);
  o += "  float f;\n";
  o += fmt::format("  const int i = {}_locate(temp_c, &f);\n", p);
  for (int q = 0; q < kNumTriadParameters; ++q)
    o += fmt::format("  {}[{}] = {}_{}[i] + ({}_{}[i + 1] - {}_{}[i]) * f;\n", q < 6 ? "k" : "b",
                     q < 6 ? q : q - 6, p, TriadLutColumn(q), p, TriadLutColumn(q), p,
                     TriadLutColumn(q));
  o += "}\n\n";
  o += "/* The corrected accelerometer vector out = K(T) (raw - b(T)) [m/s^2]. */\n";
  o += fmt::format(
      "static inline void {}_accel_correct(float temp_c, const float raw[3], float out[3]) {{\n",
      p);
  o += "  float k[6], b[3];\n";
  o += fmt::format("  {}_accel_triad_at(temp_c, k, b);\n", p);
  o += "  {\n    const float dx = raw[0] - b[0], dy = raw[1] - b[1], dz = raw[2] - b[2];\n";
  o += "    out[0] = k[0] * dx + k[3] * dy + k[4] * dz;\n";
  o += "    out[1] = k[1] * dy + k[5] * dz;\n";
  o += "    out[2] = k[2] * dz;\n  }\n}\n";
}

// A table of the triad alone (a model without channels of its own: an accelerometer-only log):
// nodes over the triad's range (or from_c .. to_c) every step_c (default 1 degC), the last node
// exactly at the end.
LutDocument TriadOnlyLutDocument(const TriadRecord& t, const std::string& model_path,
                                 const std::string& model_sha256,
                                 const models::LutOptions& options) {
  LutDocument doc;
  doc.model_path = model_path;
  doc.model_sha256 = model_sha256;
  doc.clamp_allowed = options.allow_clamp;
  const double from = std::isnan(options.from_c) ? t.model.scale.t_min_c : options.from_c;
  const double to = std::isnan(options.to_c) ? t.model.scale.t_max_c : options.to_c;
  if (!options.allow_clamp && (from < t.model.scale.t_min_c || to > t.model.scale.t_max_c))
    throw chamber::InputError(
        model_path, fmt::format("{} .. {} degC is outside the triad's calibrated range {} .. {} "
                                "degC (never extrapolated); pass --clamp to clamp such rows to "
                                "the range and mark them",
                                from, to, t.model.scale.t_min_c, t.model.scale.t_max_c));
  const double step = options.step_c > 0 ? options.step_c : 1.0;
  models::LutTable& tb = doc.table;
  const int intervals = std::max(1, static_cast<int>(std::ceil((to - from) / step - 1e-9)));
  tb.n = intervals + 1;
  tb.t0_c = from;
  tb.step_c = (to - from) / intervals;
  tb.requested_step_c = step;
  for (int i = 0; i < tb.n; ++i) tb.temp_c.push_back(models::LutNode(from, to, intervals, i));
  doc.triad = SampleTriadLut(t, tb.temp_c, tb.step_c);
  tb.clamped = doc.triad->clamped;
  return doc;
}

}  // namespace thermocal::cli
