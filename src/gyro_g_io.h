#pragma once
/// \file gyro_g_io.h
/// \brief The gyro's g-sensitivity in model.json (version 2, "triad": {"gyro_g_sensitivity":
/// ...}): what `fit` writes when the accelerometer triad was fitted and the log has the three
/// gyros (gyro_g_pipeline.h, the maths in thermal_models/gyro_g_sensitivity.h), and what
/// compensate, lut, export and validate read. docs/model-format.md has the layout.
///
/// The record holds the fitted model (G [rad/s per g], the optional quadratic terms, the zero-g
/// offset b(T) of the G fit itself), the standard deviations of G and of the quadratic terms, the
/// latitude used (or none) and the Earth-rate floor, the figures of the fit (χ², dof, condition)
/// and the per-position residuals of the fit's own observations (diagnostics).
///
/// What compensate applies is the correction C(n) = G n [+ Σ Q_jk n_j n_k] only (Correction()):
/// the gyro's temperature-dependent offset stays in the per-channel offset models, which `fit`
/// fits on ω − C(n) (so corrected = raw − offset(T, dT/dt) − C(n)). The b(T) stored here is the
/// G fit's own offset, kept for diagnostics and the round trip.

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "chamber/json_fields.h"
#include "thermal_models/gyro_g_sensitivity.h"

namespace thermocal::cli {

enum class TemperatureSource;

/// One observation (static position) of the G fit.
struct GyroGPositionRecord {
  std::size_t log = 0;  ///< index into provenance.inputs
  int position = 0;     ///< position id within that log (chamber::Position::id)
  double temp_c = 0;
  std::array<double, 3> up{};              ///< calibrated up direction n (unit), sensor frame
  std::array<double, 3> residual_rad_s{};  ///< ω − model (vertical Earth rate taken off if known)
  std::array<double, 3> se_rad_s{};        ///< standard error of the position's mean gyro
};

struct GyroGRecord {
  TemperatureSource temperature_source{};
  models::GyroGSensitivityModel model;
  Eigen::Matrix3d g_sigma = Eigen::Matrix3d::Zero();  ///< σ of G [rad/s per g]
  /// σ of the quadratic terms per axis (5 each, GyroGSensitivityModel's order) when quadratic.
  std::array<std::array<double, 5>, 3> quadratic_sigma{};
  std::optional<double> latitude_deg;  ///< the latitude the fit used; nullopt: none given
  double earth_rate_floor_rad_s = 0;   ///< σ_E (gyro_g_sensitivity.h)
  std::array<double, 3> chi2{}, dof{}, residual_rms_rad_s{};
  double spanning_condition = 0, condition_number = 0;
  int temperatures = 0;
  std::size_t observations = 0, positions_skipped = 0;
  std::vector<std::string> notes;
  std::vector<GyroGPositionRecord> positions;

  /// C(n) = G n [+ quadratic terms] [rad/s]: what the up direction n adds to the gyro output.
  Eigen::Vector3d Correction(const Eigen::Vector3d& up) const;
  /// Quadratic term k (0..4) of axis i [rad/s]; 0 when not quadratic.
  double Quadratic(int axis, int k) const;
  /// The largest |C(n)| over unit directions n [rad/s] (G's spectral norm when linear; with the
  /// quadratic terms the maximum over 2000 directions spread evenly over the sphere).
  double WorstCaseRadS() const;
  /// RMS over positions and axes of the fit's noise floor sqrt(se² + σ_E²) [rad/s].
  double NoiseFloorRadS() const;
};

/// The names of the five quadratic terms: "n_x^2", "n_y^2", "n_x n_y", "n_x n_z", "n_y n_z".
inline constexpr std::array<const char*, 5> kGyroGQuadraticNames = {"n_x^2", "n_y^2", "n_x n_y",
                                                                    "n_x n_z", "n_y n_z"};

/// From a fit: `where[i]` (log index, position id) of observation i.
GyroGRecord MakeGyroGRecord(const models::GyroGSensitivityResult& fit, TemperatureSource source,
                            const models::GyroGSensitivityOptions& options,
                            const std::vector<models::GyroPositionObservation>& observations,
                            const std::vector<std::pair<std::size_t, int>>& where,
                            std::size_t positions_skipped);

nlohmann::json ToJson(const GyroGRecord& g);
/// Throws chamber::InputError (via the field) naming the JSON path (file:line:column).
GyroGRecord GyroGRecordFromJson(const chamber::JsonField& n);

}  // namespace thermocal::cli
