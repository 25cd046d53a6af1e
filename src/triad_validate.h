#pragma once
/// \file triad_validate.h
/// \brief `thermocal validate` for a model with the accelerometer triad (triad_io.h): what is
/// observable without a reference, per static position of each validated log.
///
/// - |a| − g: the norm of the compensated mean vector of each position (K(T)(ā − b(T)) at the
///   position's mean model temperature: the model is linear in the raw vector and K, b hardly
///   move over a dwell) minus the model's gravity, against its noise floor σ = TriadSigma (the
///   per-axis white noise along the gravity direction over √rows; thermal_models/triad_fit.h);
/// - angles: for two positions in the SAME orientation (chamber/positions.h: gravity directions
///   within the position threshold) at soaks more than 2 degC apart, the angle between their
///   compensated vectors, which a perfect calibration leaves at the noise (σ ≈ √(σ⊥₁² + σ⊥₂²)/g,
///   σ⊥ the white noise across gravity over √rows), with the raw vectors' angle beside it (what the
///   non-orthogonality and scale drift did). The true angle between different orientations is
///   unknown, so only these pairs are judged. Pairs whose raw (offset-free) vectors are more than
///   20 mrad apart are other placements (the calibration turns a vector by a few mrad at most)
///   and are only counted. WARNING: the pairs kept still assume the unit was put back in exactly
///   the same orientation (a simulator does; two different placements within 20 mrad read as
///   their difference).
/// Positions whose model temperature moves by more than 0.5 degC are left out and counted (their
/// mean mixes temperatures), as in the fit. Summary over all logs: RMS and max of |a| − g, the RMS
/// of the floors and their ratio, the same for the angles.

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "gyro_validate.h"
#include "metrics.h"
#include "position_sums.h"
#include "triad_io.h"

namespace thermocal::cli {

struct TriadPositionCheck {
  std::size_t log = 0;
  int position = 0, orientation = 0;
  double temp_c = 0;
  std::array<double, 3> up{};         ///< raw gravity direction
  double norm_error_m_s2 = 0;         ///< |K(T)(ā − b(T))| − g
  double raw_norm_error_m_s2 = 0;     ///< |ā| − g
  double sigma_m_s2 = 0;              ///< noise floor of the norm
  std::array<double, 3> corrected{};  ///< K(T)(ā − b(T)) [m/s^2]
  double sigma_across_m_s2 = 0;       ///< white noise of the mean across gravity (per axis)
};

struct TriadPairCheck {
  std::size_t log = 0;
  int position_a = 0, position_b = 0;
  double temp_a_c = 0, temp_b_c = 0;
  double angle_mrad = 0, raw_angle_mrad = 0, sigma_mrad = 0;
};

struct TriadValidation {
  std::vector<TriadPositionCheck> positions;
  std::vector<TriadPairCheck> pairs;
  std::size_t positions_skipped = 0;
  std::size_t pairs_other_placement = 0;  ///< same orientation group, raw angle > 20 mrad
  double norm_error_rms_m_s2 = 0, norm_error_max_m_s2 = 0, raw_norm_error_rms_m_s2 = 0;
  double noise_floor_rms_m_s2 = 0, floor_ratio = 0;  ///< ratio = norm_error_rms / floor
  double angle_error_rms_mrad = 0, angle_error_max_mrad = 0, angle_floor_rms_mrad = 0;
  double gravity_m_s2 = 0;
};

/// The positions `a` of one log (`sums`: per position, position_sums.h, of the triad's temperature
/// source as the model sees it) appended to `out` (not summarised: Summarise after the last log).
/// std::invalid_argument when `sums` is not one per position.
void CheckTriadLog(const TriadRecord& t, const chamber::PositionAnalysis& a,
                   const std::vector<PositionRowSums>& sums, std::size_t log_index,
                   TriadValidation* out);

/// Fills the summary figures from the positions and pairs.
void Summarise(TriadValidation* v);

/// The values of the triad metrics (triad_metrics.h), keyed "<group>.<key>"; NaN = not measurable
/// (no position, no same-placement pair). Without a validation (nullptr): that group's metrics NaN.
MetricValues TriadMetricValues(const TriadValidation* accel, const GyroValidation* gyro);

nlohmann::json ToJson(const TriadValidation& v);
/// The lines validate prints: the summary and, per soak-like temperature group, the RMS.
std::string TriadValidationText(const TriadValidation& v);

}  // namespace thermocal::cli
