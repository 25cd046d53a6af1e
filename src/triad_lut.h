#pragma once
/// \file triad_lut.h
/// \brief The accelerometer triad (triad_io.h) in the lookup tables of `thermocal lut`: its nine
/// parameters (K as the six upper-triangular entries scale_x, scale_y, scale_z, non_orth_xy,
/// non_orth_xz, non_orth_yz, and b as offset_x, offset_y, offset_z) sampled on the table's grid,
/// in every format (CSV columns accel_<parameter>, a JSON block "accelerometer_triad", C arrays
/// and <prefix>_accel_triad_at / <prefix>_accel_correct functions; always float: a scale factor
/// ≈ 1 needs more than 16 bits). T outside the triad's calibrated range takes the value at its
/// end (as compensate clamps); those nodes are marked. docs/exports.md describes the formats.

#include <nlohmann/json.hpp>

#include <array>
#include <string>
#include <vector>

#include "thermal_models/triad_model.h"
#include "triad_io.h"

namespace thermocal::cli {

struct TriadLut {
  std::array<std::vector<double>, models::kNumTriadParameters> values;  ///< per parameter, node
  std::vector<bool> clamped;  ///< node outside the triad's calibrated range
  /// Worst |linear interpolation − model| per parameter between the nodes (8 points an interval).
  std::array<double, models::kNumTriadParameters> interp_error{};
  double t_min_c = 0, t_max_c = 0;  ///< the triad's calibrated range
  double gravity_m_s2 = 0;
};

/// The triad on the nodes temp_c (uniform, step_c apart; at least 2).
TriadLut SampleTriadLut(const TriadRecord& t, const std::vector<double>& temp_c, double step_c);

/// "accel_scale_x", ... in layout order.
std::string TriadLutColumn(int parameter);

/// The "accelerometer_triad" block of the JSON table.
nlohmann::ordered_json TriadLutJson(const TriadLut& lut);

/// The arrays (float, N nodes) and the functions <p>_accel_triad_at(temp_c, k[6], b[3]) and
/// <p>_accel_correct(temp_c, raw[3], out[3]) (out = K (raw − b)); uses <p>_locate of the header.
void AppendTriadCHeader(const TriadLut& lut, const std::string& p, const std::string& P,
                        std::string* out);

}  // namespace thermocal::cli
