#pragma once
/// \file triad_io.h
/// \brief The accelerometer triad in model.json (version 2, "triad": {"accelerometer": ...}):
/// what `fit` writes when the unit was turned through positions that span the sphere at two or
/// more soak temperatures (thermal_models/triad_fit.h), and what compensate, lut, export and
/// validate read. docs/model-format.md has the layout.
///
/// The record holds the model (corrected = K(T)(raw − b(T)), K upper-triangular; the nine
/// parameters Chebyshev polynomials in T over the calibrated range, T clamped to it), the
/// covariance of its coefficients, the figures of the fit, the per-soak estimates and the
/// per-position residuals |f| − g of the fit's own observations (diagnostics).

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "chamber/json_fields.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/triad_fit.h"
#include "thermal_models/triad_model.h"

namespace thermocal::cli {

enum class TemperatureSource;

/// One soak of the triad fit (models::TriadSoak without the indices).
struct TriadSoakRecord {
  double temp_c = 0, temp_min_c = 0, temp_max_c = 0;
  std::size_t positions = 0;
  double condition = 0;  ///< of its spanning matrix (NaN when singular)
  bool spans = false;
  std::string note;
  bool estimated = false;  ///< the per-soak estimate below is set
  std::array<double, models::kNumTriadParameters> estimate{}, sigma{};
  double residual_rms_m_s2 = 0;
};

/// One observation (static position) of the fit: where it came from and its residual.
struct TriadPositionRecord {
  std::size_t log = 0;  ///< index into provenance.inputs
  int position = 0;     ///< position id within that log (chamber::Position::id)
  double temp_c = 0;
  std::array<double, 3> up{};  ///< raw gravity direction, sensor axes
  double residual_m_s2 = 0;    ///< |K(T)(a − b(T))| − g of the fitted model
  double sigma_m_s2 = 0;       ///< σ of |a| (the fit's weight)
};

/// The fitted accelerometer triad as model.json holds it.
struct TriadRecord {
  TemperatureSource temperature_source{};
  models::TriadModel model;
  Eigen::MatrixXd covariance;  ///< of model.coefficients (empty: none)
  double gravity_m_s2 = models::kStandardGravityM_S2;
  double reference_temp_c = 0;  ///< midpoint of the calibrated range (exports' reference)
  double condition_number = 0, residual_rms_m_s2 = 0, chi2 = 0, dof = 0, variance_factor = 0;
  double outlier_fraction = 0;
  std::size_t observations = 0, positions_skipped = 0;
  int spanning_soaks = 0;
  models::RobustLoss loss = models::RobustLoss::kHuber;
  double loss_scale = 3.0;
  std::string ceres_termination;
  int ceres_iterations = 0;
  std::vector<std::string> notes;
  std::vector<TriadSoakRecord> soaks;
  std::vector<TriadPositionRecord> positions;

  /// Standard deviation of parameter p at T from the covariance (NaN without one).
  double ParameterSigma(models::TriadParameter p, double temp_c) const;
  /// The noise floor of |f| − g per position: RMS of the observations' σ [m/s^2].
  double NoiseFloorM_S2() const;
};

/// From a fit: `where[i]` (log index, position id) and `up[i]` of observation i.
TriadRecord MakeTriadRecord(const models::TriadFitResult& fit, TemperatureSource source,
                            const models::TriadFitOptions& options,
                            const std::vector<models::TriadObservation>& observations,
                            const std::vector<std::pair<std::size_t, int>>& where,
                            std::size_t positions_skipped);

nlohmann::json ToJson(const TriadRecord& t);
/// Throws chamber::InputError (via the field) naming the JSON path.
TriadRecord TriadRecordFromJson(const chamber::JsonField& n);

}  // namespace thermocal::cli
