#pragma once
/// \file triad_export.h
/// \brief The accelerometer triad (triad_io.h) in the flight stacks' parameter files (`thermocal
/// export`, firmware_params.h). What each stack can hold:
/// - the offsets b(T): as the accelerometer's thermal offset polynomial (PX4 TC_A<n>_X*, ArduPilot
///   INS_TCAL<n>_ACC*), exactly as a per-channel offset model is exported (WithTriadOffsets gives
///   the three axes' b(T) as offset models);
/// - the scale factors: only as constants (PX4 CAL_ACC<n>_{X,Y,Z}SCALE, ArduPilot
///   INS_ACC{,2,3}SCAL_{X,Y,Z}): the diagonal of K at the reference temperature (PX4 TC_A TREF,
///   ArduPilot 35 degC, its TEMP_REFERENCE), with the constant offset the thermal polynomial
///   leaves to the accelerometer calibration: PX4 CAL_ACC<n>_{X,Y,Z}OFF = b(TREF) (TC_A X0 is 0),
///   ArduPilot INS_ACC{,2,3}OFFS = b(35 degC) with INS_ACC<n>_CALTEMP = 35 (ArduPilot subtracts
///   p(T) − p(CALTEMP) and then the offsets);
/// - NOT carried: the temperature dependence of the scale factors and the non-orthogonality
///   (neither stack has off-diagonal accelerometer terms). The worst-case difference of the
///   corrected vector from the full triad model over the calibrated range and all directions is
///   stated (|(K_fw K(T)⁻¹ − I) g u|, K_fw the diagonal the firmware holds);
/// - NOT carried either: the gyro g-sensitivity (no stack has g-dependent gyro terms), said with
///   its worst-case size.

#include <string>
#include <vector>

#include "firmware_params.h"
#include "model_io.h"

namespace thermocal::cli {

/// `mf` with the accelerometer channels' offset models taken from the triad's b(T) (a Chebyshev
/// polynomial of the offset's order over the triad's range, no dT/dt term); `mf` unchanged when
/// it has no triad.
ModelFile WithTriadOffsets(const ModelFile& mf);

/// Adds the scale (and constant offset) parameters of the triad to `params` for `format` and the
/// options' accelerometer instance, and the notes saying what is not carried. Needs the thermal
/// parameters of the accelerometer already in `params` (PX4: TC_A<n>_TREF).
void AddTriadScaleParams(const TriadRecord& t, const FirmwareParamsOptions& options,
                         FirmwareParams* params);

/// The gyro g-sensitivity (gyro_g_io.h): neither stack has a place for it. Adds a note (written
/// into the file and the summary) and a warning (stderr) with its worst-case size, |C(n)| over
/// the directions at 1 g in deg/s.
void AddGyroGNotCarried(const GyroGRecord& g, FirmwareParams* params);

/// Worst |(K_fw K(T)⁻¹ − I) g u| [m/s^2] over T in the calibrated range and directions u, K_fw =
/// diag(K(t_ref_c)): what the constant diagonal scale loses against the full model.
double ConstantScaleError(const TriadRecord& t, double t_ref_c);

}  // namespace thermocal::cli
