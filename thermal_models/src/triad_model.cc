#include "thermal_models/triad_model.h"

#include <fmt/core.h>

#include <cmath>

namespace thermocal::models {

std::string_view ToString(TriadParameter p) {
  switch (p) {
    case TriadParameter::kScaleX:
      return "scale_x";
    case TriadParameter::kScaleY:
      return "scale_y";
    case TriadParameter::kScaleZ:
      return "scale_z";
    case TriadParameter::kNonOrthXY:
      return "non_orth_xy";
    case TriadParameter::kNonOrthXZ:
      return "non_orth_xz";
    case TriadParameter::kNonOrthYZ:
      return "non_orth_yz";
    case TriadParameter::kOffsetX:
      return "offset_x";
    case TriadParameter::kOffsetY:
      return "offset_y";
    case TriadParameter::kOffsetZ:
      return "offset_z";
  }
  return "?";
}

bool TriadLayout::IsValid(std::string* why) const {
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const int n = order[static_cast<std::size_t>(p)];
    if (n < 0 || n > kMaxTriadOrder) {
      if (why)
        *why = fmt::format("order of {} = {} must be in [0, {}]",
                           models::ToString(static_cast<TriadParameter>(p)), n, kMaxTriadOrder);
      return false;
    }
  }
  return true;
}

std::string TriadLayout::ToString() const {
  return fmt::format("scale {}/{}/{}, non-orth {}/{}/{}, offset {}/{}/{}", order[0], order[1],
                     order[2], order[3], order[4], order[5], order[6], order[7], order[8]);
}

TriadModel TriadModel::Identity(const TemperatureScale& scale, const TriadLayout& layout) {
  TriadModel m;
  m.scale = scale;
  m.layout = layout;
  m.coefficients.assign(static_cast<std::size_t>(layout.Size()), 0.0);
  for (int p = 0; p < 3; ++p) m.coefficients[static_cast<std::size_t>(layout.Offset(p))] = 1.0;
  return m;
}

TriadModel TriadModel::WithLayout(const TriadLayout& to) const {
  TriadModel m;
  m.scale = scale;
  m.layout = to;
  m.coefficients.assign(static_cast<std::size_t>(to.Size()), 0.0);
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const int n = std::min(layout.Count(p), to.Count(p));
    for (int k = 0; k < n; ++k)
      m.coefficients[static_cast<std::size_t>(to.Offset(p) + k)] =
          coefficients[static_cast<std::size_t>(layout.Offset(p) + k)];
  }
  return m;
}

Eigen::Matrix3d TriadModel::K(double temp_c) const {
  const double x = X(temp_c);
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  for (int p = 0; p < 6; ++p)
    k(kTriadKEntry[static_cast<std::size_t>(p)][0], kTriadKEntry[static_cast<std::size_t>(p)][1]) =
        Parameter(coefficients.data(), p, x);
  return k;
}

Eigen::Vector3d TriadModel::Offset(double temp_c) const {
  const double x = X(temp_c);
  Eigen::Vector3d b;
  for (int i = 0; i < 3; ++i) b[i] = Parameter(coefficients.data(), 6 + i, x);
  return b;
}

Eigen::Vector3d TriadModel::Correct(double temp_c, const Eigen::Vector3d& raw) const {
  Eigen::Vector3d out;
  Correct(coefficients.data(), temp_c, raw.data(), out.data());
  return out;
}

double TriadModel::NormResidual(const double* c, double temp_c, const Eigen::Vector3d& raw,
                                double gravity_m_s2, double* d_r_d_c) const {
  Eigen::Vector3d f;
  Correct(c, temp_c, raw.data(), f.data());
  const double norm = f.norm();
  if (d_r_d_c == nullptr) return norm - gravity_m_s2;
  // r = |f| - g, f = K d, d = a - b: dr/dK_ij = w_i d_j, dr/db = -K^T w, w = f / |f|.
  const double x = X(temp_c);
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  Eigen::Vector3d d;
  for (int p = 0; p < 6; ++p)
    k(kTriadKEntry[static_cast<std::size_t>(p)][0], kTriadKEntry[static_cast<std::size_t>(p)][1]) =
        Parameter(c, p, x);
  for (int i = 0; i < 3; ++i) d[i] = raw[i] - Parameter(c, 6 + i, x);
  const Eigen::Vector3d w = norm > 0.0 ? Eigen::Vector3d(f / norm) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d d_r_d_b = -k.transpose() * w;
  std::array<double, kMaxTriadOrder + 1> basis{};
  ChebyshevValues(x, kMaxTriadOrder + 1, basis.data());
  for (int p = 0; p < kNumTriadParameters; ++p) {
    const double d_r_d_p = p < 6 ? w[kTriadKEntry[static_cast<std::size_t>(p)][0]] *
                                       d[kTriadKEntry[static_cast<std::size_t>(p)][1]]
                                 : d_r_d_b[p - 6];
    const int o = layout.Offset(p);
    for (int j = 0; j < layout.Count(p); ++j)
      d_r_d_c[o + j] = d_r_d_p * basis[static_cast<std::size_t>(j)];
  }
  return norm - gravity_m_s2;
}

}  // namespace thermocal::models
