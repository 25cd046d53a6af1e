#pragma once
/// \file firmware_export.h
/// \brief Cubic temperature compensation for PX4 and ArduPilot, derived from an OffsetModel, and
/// the firmware formulas themselves (so that thermocal reports what the flight stack will apply).
///
/// Both flight stacks evaluate, per axis, a cubic in temperature only, with the temperature clamped
/// to the calibrated range. A richer thermocal model (higher order, RBF bumps) is exported as the
/// near-minimax cubic to its steady-state curve b(T) (OffsetModel::SteadyState: dT/dt = 0, no
/// drift) over the exported range; the dT/dt and drift terms cannot be carried. The worst-case
/// difference between what the firmware subtracts and the full steady-state curve is reported per
/// axis.
///
/// PX4 (src/modules/temperature_compensation/TemperatureCompensation.cpp):
/// \f[ \Delta T = \mathrm{clamp}(T, T_{min}, T_{max}) - T_{ref}, \quad
///     \mathrm{offset} = X_0 + X_1 \Delta T + X_2 \Delta T^2 + X_3 \Delta T^3, \quad
///     \mathrm{corrected} = \mathrm{raw} - \mathrm{offset} \f]
/// with T_ref the midpoint of [T_min, T_max]. Parameters TC_G{n}_X{power}_{axis} (and TC_A{n}_*),
/// stored as float32 and evaluated in float32.
/// Accelerometer constant term: X0 = 0, as PX4's onboard calibration writes it. The accelerometer
/// reading at rest contains gravity, so an absolute constant would be wrong for any orientation but
/// the calibration one; PX4's accelerometer calibration (CAL_ACCn_*OFF), run with the thermal
/// compensation active, supplies the constant. So for accelerometers only the shape
/// b(T) - b_fit(T_ref) is exported and the reported error is the shape error (constant excluded).
/// Gyroscopes keep X0 = the fitted offset at T_ref.
///
/// ArduPilot (libraries/AP_InertialSensor/AP_InertialSensor_tempcal.cpp):
/// \f[ p(T) = (c_1 + (c_2 + c_3 t)\,t)\,t \cdot 10^{-6}, \quad t = \mathrm{clamp}(T, T_{min},
///     T_{max}) - 35, \quad \mathrm{corrected} = \mathrm{raw} - p(T) + p(T_{cal}) \f]
/// with T_cal the temperature of the ordinary offset calibration (INS_ACCn_CALTEMP,
/// INS_GYRn_CALTEMP, also clamped). Parameters INS_TCALn_{ACC,GYR}{1,2,3}_{X,Y,Z} = c_k (already
/// multiplied by 1e6). There is no constant term: p(T_cal) cancels it; the shape is that of the
/// best cubic with a free constant, and the reported error is the shape error.
/// WARNING: the realised error of an ArduPilot (or PX4 accelerometer) export is
/// e(T) - e(T_cal) for the shape error e: up to twice the reported worst case.
///
/// TMIN and TMAX are rounded to float32 towards the inside of the calibrated range.
/// Units: degC, rad/s (gyro), m/s^2 (accel). No file I/O here (src/cmd_export.cc writes files).

#include <array>
#include <stdexcept>
#include <vector>

#include "thermal_models/offset_model.h"

namespace thermocal::models {

class FirmwareExportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Near-minimax polynomial of `degree` in (T - ref_c) to the steady-state curve of `model`
/// (clamped to its calibrated range) over [lo_c, hi_c]: Lawson's iteratively reweighted least
/// squares in a Chebyshev basis of [lo_c, hi_c] on 2001 uniform points, started from (and never
/// worse than) the plain least-squares fit. Returns m_0..m_degree with
/// p(T) = sum_j m_j (T - ref_c)^j. `max_abs_error` (optional) receives max |p - b| over 4001
/// uniform points [U]. Exact to rounding when b is a polynomial of degree <= `degree`.
std::vector<double> MinimaxMonomialFit(const OffsetModel& model, int degree, double lo_c,
                                       double hi_c, double ref_c, double* max_abs_error = nullptr);

/// The common calibrated range of `models` (intersection). Throws FirmwareExportError when empty.
std::array<double, 2> CommonRange(const std::vector<const OffsetModel*>& models);

// ---------------------------------------------------------------------------------------------
// PX4

inline constexpr int kPx4MaxInstances = 4;  ///< TC_G0..3, TC_A0..3

/// One PX4 sensor (gyro or accelerometer) instance. All values as PX4 stores them (float32).
struct Px4SensorCalibration {
  bool accel = false;
  double t_min_c = 0, t_max_c = 0, t_ref_c = 0;  ///< TMIN, TMAX, TREF
  std::array<std::array<double, 4>, 3> x{};      ///< x[axis][power]: TC_*_X{power}_{axis}
  std::array<double, 3> max_error{};             ///< worst-case |firmware - b| per axis [U]
  std::array<double, 3> removed_constant{};      ///< accel: fitted X0 left to the accel cal [U]
};

/// Builds the PX4 calibration of one sensor from its x, y, z models; range = their common range.
Px4SensorCalibration MakePx4Calibration(const std::array<const OffsetModel*, 3>& axes, bool accel);

/// The offset PX4 subtracts for `axis` at `temp_c`, computed in float32 as the firmware does.
double Px4Offset(const Px4SensorCalibration& cal, int axis, double temp_c);

// ---------------------------------------------------------------------------------------------
// ArduPilot

inline constexpr double kArduPilotReferenceC = 35.0;  ///< TEMP_REFERENCE
inline constexpr double kArduPilotCoeffScale = 1e-6;  ///< coeff_scale
inline constexpr int kArduPilotMaxInstances = 3;      ///< INS_TCAL1..3

/// One ArduPilot IMU (INS_TCALn): the accelerometer and gyro share TMIN and TMAX.
struct ArduPilotImuCalibration {
  double t_min_c = 0, t_max_c = 0;  ///< INS_TCALn_TMIN, _TMAX (float32)
  bool has_gyro = false, has_accel = false;
  /// Stored parameters (already x1e6, float32): gyr[axis][k] = INS_TCALn_GYR{k+1}_{X,Y,Z}.
  std::array<std::array<double, 3>, 3> gyr{}, acc{};
  std::array<double, 3> gyr_error{}, acc_error{};  ///< shape error per axis [U]
};

/// Builds INS_TCALn from the gyro and/or accelerometer models (a null array entry set means that
/// sensor is not exported and keeps zero coefficients); range = common range of all given models.
ArduPilotImuCalibration MakeArduPilotCalibration(const std::array<const OffsetModel*, 3>* gyro,
                                                 const std::array<const OffsetModel*, 3>* accel);

/// p(T) of AP_InertialSensor_TCal::polynomial_eval at clamp(T) - 35, in float32 [U].
/// `coeff` are the stored (x1e6) parameters c1..c3.
double ArduPilotPolynomial(const std::array<double, 3>& coeff, double t_min_c, double t_max_c,
                           double temp_c);

/// What ArduPilot subtracts from the raw reading: p(T) - p(T_cal) [U].
double ArduPilotCorrection(const std::array<double, 3>& coeff, double t_min_c, double t_max_c,
                           double temp_c, double cal_temp_c);

}  // namespace thermocal::models
