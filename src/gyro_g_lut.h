#pragma once
/// \file gyro_g_lut.h
/// \brief The gyro g-sensitivity (gyro_g_io.h) in the tables of `thermocal lut`: G does not depend
/// on temperature, so it goes next to the gyro offset table as constants (JSON block
/// "gyro_g_sensitivity", a CSV metadata line, C float constants and the function
/// <prefix>_gyro_g_correction(accel[3], out[3]): out = C(n) = G n [+ quadratic terms], n the
/// direction of the CALIBRATED accelerometer vector (e.g. from <prefix>_accel_correct), 0 when
/// its norm is below 0.1 g or not finite). The firmware's corrected gyro is then
/// raw − offset(T) − C(n) (docs/exports.md).

#include <nlohmann/json.hpp>

#include <array>
#include <string>

#include <Eigen/Core>

#include "gyro_g_io.h"

namespace thermocal::cli {

struct GyroGLut {
  Eigen::Matrix3d g = Eigen::Matrix3d::Zero();  ///< [rad/s per g]
  bool quadratic = false;
  std::array<std::array<double, 5>, 3> q{};  ///< per axis, kGyroGQuadraticNames order [rad/s]
  double min_norm_m_s2 = 0;                  ///< 0.1 g: below it no up direction
  double worst_case_rad_s = 0;               ///< GyroGRecord::WorstCaseRadS
};

/// From the record; `gravity_m_s2` (the triad's) sets min_norm_m_s2.
GyroGLut MakeGyroGLut(const GyroGRecord& g, double gravity_m_s2);

/// The "gyro_g_sensitivity" block of the JSON table.
nlohmann::ordered_json GyroGLutJson(const GyroGLut& lut);

/// One line of CSV metadata: "G=[[gxx,gxy,gxz],[...],[...]] rad/s per g quadratic=none|[[...]]".
std::string GyroGLutCsvMeta(const GyroGLut& lut);

/// The constants <p>_gyro_g[3][3] (and <p>_gyro_g_quadratic[3][5]) and
/// <p>_gyro_g_correction(const float accel[3], float out[3]). Needs <math.h> (sqrtf).
void AppendGyroGCHeader(const GyroGLut& lut, const std::string& p, std::string* out);

}  // namespace thermocal::cli
