#include "triad_export.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "thermal_models/firmware_export.h"

namespace thermocal::cli {
namespace {

using chamber::Column;

std::string FloatText(double v) { return fmt::format("{:.9g}", static_cast<float>(v)); }

}  // namespace

ModelFile WithTriadOffsets(const ModelFile& mf) {
  if (!mf.accel_triad) return mf;
  ModelFile out = mf;
  const TriadRecord& t = *mf.accel_triad;
  const std::array<Column, 3> cols = {Column::kAccelX, Column::kAccelY, Column::kAccelZ};
  for (int a = 0; a < 3; ++a) {
    const int p = static_cast<int>(models::TriadParameter::kOffsetX) + a;
    models::OffsetTerms terms;
    terms.poly_order = t.model.layout.order[static_cast<std::size_t>(p)];
    terms.dtdt_order = -1;
    models::OffsetModel m(terms, t.model.scale);
    const auto first = t.model.coefficients.begin() + t.model.layout.Offset(p);
    m.set_parameters(std::vector<double>(first, first + t.model.layout.Count(p)));
    ChannelModel c;
    c.channel = cols[static_cast<std::size_t>(a)];
    c.temperature_source = t.temperature_source;
    c.model = std::move(m);
    c.reference_temp_c = t.reference_temp_c;
    out.channels.push_back(std::move(c));
  }
  std::sort(out.channels.begin(), out.channels.end(),
            [](const ChannelModel& x, const ChannelModel& y) { return x.channel < y.channel; });
  return out;
}

double ConstantScaleError(const TriadRecord& t, double t_ref_c) {
  const Eigen::Matrix3d k_ref = t.model.K(t_ref_c);
  const Eigen::Matrix3d fw = k_ref.diagonal().asDiagonal();
  double worst = 0;
  const int nt = 41;
  for (int i = 0; i < nt; ++i) {
    const double temp =
        t.model.scale.t_min_c + (t.model.scale.t_max_c - t.model.scale.t_min_c) * i / (nt - 1);
    const Eigen::Matrix3d e = fw * t.model.K(temp).inverse() - Eigen::Matrix3d::Identity();
    // The largest |e u| over unit u is e's largest singular value.
    const double s = Eigen::JacobiSVD<Eigen::Matrix3d>(e).singularValues()(0);
    worst = std::max(worst, s * t.gravity_m_s2);
  }
  return worst;
}

void AddTriadScaleParams(const TriadRecord& t, const FirmwareParamsOptions& o,
                         FirmwareParams* params) {
  const bool px4 = o.format == FirmwareFormat::kPx4;
  const int n = px4 ? o.accel_instance.value_or(o.instance) : o.instance;
  double t_ref = models::kArduPilotReferenceC;
  std::string scale_names, off_names;
  if (px4) {
    const std::string tref = fmt::format("TC_A{}_TREF", n);
    const auto it = params->values.find(tref);
    if (it == params->values.end())
      throw std::invalid_argument("AddTriadScaleParams: " + tref + " not exported");
    t_ref = std::stod(it->second.substr(0, it->second.find('\t')));
  }
  t_ref = std::clamp(t_ref, t.model.scale.t_min_c, t.model.scale.t_max_c);
  const Eigen::Matrix3d k = t.model.K(t_ref);
  const Eigen::Vector3d b = t.model.Offset(t_ref);
  const char* axis = "XYZ";
  for (int a = 0; a < 3; ++a) {
    if (px4) {
      const std::string pre = fmt::format("CAL_ACC{}_{}", n, axis[a]);
      params->values[pre + "SCALE"] = fmt::format("{}\t9", FloatText(k(a, a)));
      params->values[pre + "OFF"] = fmt::format("{}\t9", FloatText(b[a]));
    } else {
      const std::string inst = n == 1 ? "" : std::to_string(n);
      params->values[fmt::format("INS_ACC{}SCAL_{}", inst, axis[a])] = FloatText(k(a, a));
      params->values[fmt::format("INS_ACC{}OFFS_{}", inst, axis[a])] = FloatText(b[a]);
    }
  }
  if (px4)
    params->values[fmt::format("CAL_ACC{}_ID", n)] = fmt::format("{}\t6", o.accel_device_id);
  else
    params->values[fmt::format("INS_ACC{}_CALTEMP", n)] = FloatText(t_ref);
  const std::string where = px4 ? fmt::format("CAL_ACC{}_[XYZ]SCALE / _[XYZ]OFF", n)
                                : fmt::format("INS_ACC{}SCAL_* / INS_ACC{}OFFS_* (CALTEMP {})",
                                              n == 1 ? "" : std::to_string(n),
                                              n == 1 ? "" : std::to_string(n), FloatText(t_ref));
  params->notes.push_back(fmt::format(
      "accelerometer triad: offsets b(T) as the thermal polynomial; {}: the scale factors and "
      "the offset at {} degC (constants: the firmware holds no more)",
      where, FloatText(t_ref)));
  params->notes.push_back(fmt::format(
      "NOT carried (the firmware has no place for them): the temperature dependence of the "
      "scale factors and the non-orthogonality (k_xy {:.3g}, k_xz {:.3g}, k_yz {:.3g} at {} degC); "
      "worst-case difference of the corrected vector from the full triad model {:.3g} m/s^2",
      k(0, 1), k(0, 2), k(1, 2), FloatText(t_ref), ConstantScaleError(t, t_ref)));
}

void AddGyroGNotCarried(const GyroGRecord& g, FirmwareParams* params) {
  const double worst = g.WorstCaseRadS();
  const std::string what = fmt::format(
      "gyro g-sensitivity NOT carried (the firmware has no g-dependent gyro terms): the gyros "
      "keep up to {:.3g} deg/s ({:.3g} rad/s) at 1 g, depending on the attitude (G{} in "
      "model.json's triad.gyro_g_sensitivity; the exported gyro offsets are the zero-g offsets)",
      worst * 180.0 / M_PI, worst, g.model.quadratic ? " and its quadratic terms" : "");
  params->notes.push_back(what);
  params->warnings.push_back(what);
}

}  // namespace thermocal::cli
