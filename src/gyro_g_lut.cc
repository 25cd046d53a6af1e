#include "gyro_g_lut.h"

#include <fmt/core.h>

#include "c_literal.h"

namespace thermocal::cli {

GyroGLut MakeGyroGLut(const GyroGRecord& g, double gravity_m_s2) {
  GyroGLut lut;
  lut.g = g.model.G();
  lut.quadratic = g.model.quadratic;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 5; ++k)
      lut.q[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] = g.Quadratic(i, k);
  lut.min_norm_m_s2 = 0.1 * gravity_m_s2;
  lut.worst_case_rad_s = g.WorstCaseRadS();
  return lut;
}

nlohmann::ordered_json GyroGLutJson(const GyroGLut& lut) {
  nlohmann::ordered_json j;
  j["model"] =
      "corrected gyro = raw - offset(T) - G n [- quadratic terms], n = the calibrated "
      "accelerometer vector / its norm (no correction below min_norm_m_s2)";
  j["unit"] = "rad/s per g";
  nlohmann::ordered_json g = nlohmann::ordered_json::array();
  for (int r = 0; r < 3; ++r) g.push_back({lut.g(r, 0), lut.g(r, 1), lut.g(r, 2)});
  j["g_rad_s_per_g"] = g;
  if (lut.quadratic) {
    j["quadratic_terms"] = kGyroGQuadraticNames;
    j["quadratic_rad_s"] = lut.q;
  } else {
    j["quadratic_rad_s"] = nullptr;
  }
  j["min_norm_m_s2"] = lut.min_norm_m_s2;
  j["worst_case_rad_s"] = lut.worst_case_rad_s;
  return j;
}

std::string GyroGLutCsvMeta(const GyroGLut& lut) {
  std::string s = "corrected gyro = raw - offset(T) - G n, n = calibrated accel / |accel|; G=[";
  for (int r = 0; r < 3; ++r)
    s += fmt::format("{}[{:.12g},{:.12g},{:.12g}]", r ? "," : "", lut.g(r, 0), lut.g(r, 1),
                     lut.g(r, 2));
  s += "] rad/s per g; quadratic=";
  if (!lut.quadratic) return s + "none";
  s += "[";
  for (std::size_t r = 0; r < 3; ++r) {
    s += r ? ",[" : "[";
    for (std::size_t k = 0; k < 5; ++k) s += fmt::format("{}{:.12g}", k ? "," : "", lut.q[r][k]);
    s += "]";
  }
  return s + "] (n_x^2 n_y^2 n_x*n_y n_x*n_z n_y*n_z) rad/s";
}

void AppendGyroGCHeader(const GyroGLut& lut, const std::string& p, std::string* out) {
  std::string& o = *out;
  o += fmt::format(
      "/* Gyro g-sensitivity (constant in temperature): corrected gyro = raw - offset(T) - C(n),\n"
      " * C(n) = G n{}, n the unit direction of the CALIBRATED accelerometer\n"
      " * vector (e.g. from {}_accel_correct). G [rad/s per g]; worst case |C| {:.6g} rad/s. */\n",
      lut.quadratic ? " + Q (n_x^2, n_y^2, n_x n_y, n_x n_z, n_y n_z)" : "", p,
      lut.worst_case_rad_s);
  o += fmt::format("static const float {}_gyro_g[3][3] = {{", p);
  for (int r = 0; r < 3; ++r)
    o += fmt::format("{}{{{}, {}, {}}}", r ? ", " : "", CFloatLiteral(lut.g(r, 0)),
                     CFloatLiteral(lut.g(r, 1)), CFloatLiteral(lut.g(r, 2)));
  o += "};\n";
  if (lut.quadratic) {
    o += fmt::format("static const float {}_gyro_g_quadratic[3][5] = {{", p);
    for (std::size_t r = 0; r < 3; ++r) {
      o += r ? ", {" : "{";
      for (std::size_t k = 0; k < 5; ++k) o += (k ? ", " : "") + CFloatLiteral(lut.q[r][k]);
      o += "}";
    }
    o += "};\n";
  }
  o += fmt::format(
      "\n/* out = C(n) [rad/s] from the calibrated accelerometer vector accel [m/s^2]; all 0 when\n"
      " * |accel| <= {:.6g} m/s^2 (0.1 g) or not finite: no up direction. */\n",
      lut.min_norm_m_s2);
  o += fmt::format(
      "static inline void {}_gyro_g_correction(const float accel[3], float out[3]) {{\n", p);
  o += "  const float norm =\n      sqrtf(accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * "
       "accel[2]);\n";
  o += "  int i;\n";
  o += fmt::format("  if (!(norm > {})) {{\n", CFloatLiteral(lut.min_norm_m_s2));
  o += "    out[0] = out[1] = out[2] = 0.0f;\n    return;\n  }\n";
  o += "  {\n    const float n[3] = {accel[0] / norm, accel[1] / norm, accel[2] / norm};\n";
  if (lut.quadratic)
    o += "    const float t[5] = {n[0] * n[0], n[1] * n[1], n[0] * n[1], n[0] * n[2], n[1] * "
         "n[2]};\n";
  o += "    for (i = 0; i < 3; ++i) {\n";
  o += fmt::format(
      "      out[i] = {0}_gyro_g[i][0] * n[0] + {0}_gyro_g[i][1] * n[1] + "
      "{0}_gyro_g[i][2] * n[2];\n",
      p);
  if (lut.quadratic) {
    o += "      {\n        int k;\n";
    o += fmt::format(
        "        for (k = 0; k < 5; ++k) out[i] += {}_gyro_g_quadratic[i][k] * t[k];\n", p);
    o += "      }\n";
  }
  o += "    }\n  }\n}\n";
}

}  // namespace thermocal::cli
