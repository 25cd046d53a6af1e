#pragma once
/// \file model_io.h
/// \brief model.json: the fitted thermal models of a unit ("format": "thermocal.model",
/// "version": 2; version 1 files, without the triad, are still read). Written by `thermocal fit`,
/// read by compensate, lut, export and validate.
///
/// Layout (docs/model-format.md has the full description):
/// \code
/// { "format": "thermocal.model", "version": 2,
///   "provenance": { "tool_version", "command_line", "created_utc",
///                   "inputs": [ { "path", "sha256", "rows_read", "lines_skipped", "rows_used",
///                                 "rows_rejected_motion" } ] },
///   "derivative": { "window_s", "poly_order" },        // how dT/dt was computed
///   "lag": null | { "path", "sha256", "model": {...} }, // issue 4: lag model for source "lag"
///   "orientation": { "policy": "single"|"dominant", "detected", "positions", "orientations",
///                    "positions_used", "gravity_direction": [x, y, z], "label",
///                    "rows_left_out", "note" },         // optional (older files)
///   "sensor": { "source_format", "imu_instance", "accel_instance", "gyro_device_id",
///               "accel_device_id", "compensation_on": [ "TC_G_ENABLE = 1" ] },
///                                                      // optional: what the logs say
///   "prior": { "path", "sha256", "units", ... },        // optional: fit --prior (prior_record.h)
///   "channels": { "gyro_x_rad_s": {
///       "unit", "temperature_source": "sensor"|"case"|"chamber"|"lag",
///       "calibrated_range_c": [tmin, tmax], "reference_temp_c", "time_origin_s",
///       "terms": { "poly_order", "dtdt_order" (-1 = off), "rbf_count", "drift" },
///       "basis": "chebyshev",
///       "parameters": { "names": [...], "values": [...] }, "covariance": [[...]] | null,
///       "metrics": { "sigma_before", "sigma_after", "residual_rms", "noise_sigma",
///                    "condition_number", "observations", "samples",
///                    "segments": [ { "log", "index", "kind", "samples", "residual_rms" } ] },
///       "fit": { "loss", "weighting", "ceres_termination", "ceres_iterations" },
///       "selection": { "candidates": [ { "label", "terms", "cv_rms", "chosen", "note" } ],
///                      "excluded": [ "..." ] },
///       "trust": "good"|"poor", "trust_reasons": [ "..." ], "warnings": [ "..." ],
///       "rate_probe": { "terms", "coefficient", "standard_error" } | null,  // optional
///       "rate_probe_note": "..." } },                     // why null (optional)
///   "triad": null | { "accelerometer": {...},            // version 2: triad_io.h
///                     "gyro_scale": {...} } }           // optional: gyro_rate_io.h
/// \endcode
/// Reading checks the format tag, the version and every field, and throws chamber::InputError
/// naming the file, the line:column and the JSON path (e.g. "model.json:14:23:
/// /channels/gyro_x_rad_s/terms/poly_order: expected an integer, got 2.5"; chamber/json_fields.h).

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "gyro_g_io.h"
#include "gyro_rate_io.h"
#include "lag_document.h"
#include "prior_record.h"
#include "sensor_identity.h"
#include "thermal_models/offset_fit.h"
#include "thermal_models/offset_model.h"
#include "thermal_models/rate_probe.h"
#include "thermal_models/structure_lag.h"
#include "thermal_models/trust.h"
#include "triad_io.h"

namespace thermocal::cli {

inline constexpr std::string_view kModelFormat = "thermocal.model";
inline constexpr int kModelVersion = 2;
/// The oldest version read (1: no "triad" block).
inline constexpr int kModelOldestVersion = 1;

/// Which temperature a channel's model is a function of.
enum class TemperatureSource { kSensor, kCase, kChamber, kLag };
std::string_view ToString(TemperatureSource s);  ///< "sensor", "case", "chamber", "lag"
std::optional<TemperatureSource> TemperatureSourceFromString(std::string_view s);
/// The log column of a measured source; nullopt for kLag.
std::optional<chamber::Column> TemperatureColumn(TemperatureSource s);
TemperatureSource SourceOfColumn(chamber::Column c);  ///< c must be a temperature column

struct SegmentMetrics {
  std::size_t log = 0;                          ///< index into provenance.inputs
  std::size_t index = 0;                        ///< segment index within that log
  models::Branch kind = models::Branch::kSoak;  ///< "heating", "cooling", "soak" in the file
  std::size_t samples = 0;
  double residual_rms = 0;  ///< [unit]
};

struct SelectionRecord {
  models::OffsetTerms terms;
  double cv_rms = 0;  ///< NaN = not scored
  bool chosen = false;
  std::string note;
};

/// One fitted channel.
struct ChannelModel {
  chamber::Column channel = chamber::Column::kGyroX;
  TemperatureSource temperature_source = TemperatureSource::kSensor;
  models::OffsetModel model;    ///< terms, calibrated range (scale), t0, parameters, covariance
  double reference_temp_c = 0;  ///< midpoint of the calibrated range (exports' TREF)
  // metrics
  double sigma_before = 0, sigma_after = 0, residual_rms = 0, noise_sigma = 0;
  double condition_number = 0;
  std::size_t observations = 0, samples = 0;
  std::vector<SegmentMetrics> segments;
  // fit
  models::RobustLoss loss = models::RobustLoss::kNone;
  models::Weighting weighting = models::Weighting::kTemperature;
  std::string ceres_termination;
  int ceres_iterations = 0;
  // selection
  std::vector<SelectionRecord> candidates;
  std::vector<std::string> excluded;
  // lag of the sensing structure behind the temperature source (thermal_models/structure_lag.h):
  // the model's T and dT/dt are the structure's, filtered from the smoothed source temperature
  double structure_tau_s = 0;  ///< 0 = none
  std::string structure_lag_note;
  std::vector<models::StructureLagTrial> structure_lag_trials;
  /// Whether the offset follows the temperature (thermal_models/trust.h). Files written before
  /// the field existed are assessed from their metrics when read.
  models::Trust trust = models::Trust::kGood;
  std::vector<std::string> trust_reasons;
  /// Terms fixed by the user that the data hardly support (OffsetFitSummary::warnings).
  std::vector<std::string> warnings;
  /// The dT/dt rate probe (thermal_models/rate_probe.h), a fleet statistic: nullopt when it
  /// could not be computed (rate_probe_note says why) or the file predates it (note empty).
  std::optional<models::RateProbe> rate_probe;
  std::string rate_probe_note;
};

struct InputProvenance {
  std::string path, sha256;
  std::size_t rows_read = 0, lines_skipped = 0, rows_used = 0, rows_rejected_motion = 0;
  /// Rows left out because the unit was in another orientation (fit --orientation dominant).
  std::size_t rows_other_orientation = 0;
};

/// What `fit` does with logs in which the unit changes orientation (chamber/positions.h).
enum class OrientationPolicy {
  kSingle,    ///< the logs must hold one orientation: refuse otherwise
  kDominant,  ///< fit only the positions in the orientation with the most static rows
  /// All static positions: the accelerometer by the triad (scale factors, non-orthogonality,
  /// offsets against T; triad_io.h), the gyros' offsets on the static rows; refused with the
  /// triad fit's reason when the positions do not allow it.
  kTriad,
  /// One orientation: as kSingle; turned: as kTriad (refused with the triad's reason). The
  /// default of `fit`; the model file records what was done (single or triad).
  kAuto,
};
std::string_view ToString(OrientationPolicy p);  ///< "single", "dominant", "triad", "auto"
std::optional<OrientationPolicy> OrientationPolicyFromString(std::string_view s);

/// The orientation the model was fitted in (model.json "orientation"; absent in older files).
struct OrientationRecord {
  OrientationPolicy policy = OrientationPolicy::kSingle;
  bool detected = false;  ///< the logs have an accelerometer triad (else orientation unknown)
  std::size_t positions = 0, orientations = 0;  ///< found over all logs
  std::size_t positions_used = 0;               ///< in the fitted orientation
  /// Up direction in sensor axes of the fitted orientation (the accelerometer reads +g along
  /// it); NaN when not detected.
  std::array<double, 3> gravity_direction = {std::numeric_limits<double>::quiet_NaN(),
                                             std::numeric_limits<double>::quiet_NaN(),
                                             std::numeric_limits<double>::quiet_NaN()};
  std::string label;              ///< "+z up", ...
  std::size_t rows_left_out = 0;  ///< rows in other orientations or turning (dominant)
  std::string note;               ///< what was done, in words
};

struct Provenance {
  std::string tool_version;  ///< THERMOCAL_VERSION
  std::string command_line;
  std::string created_utc;  ///< ISO 8601
  std::vector<InputProvenance> inputs;
};

/// The lag model a "lag" temperature source refers to (issue 4): the lag.json it came from and
/// the whole lag document, embedded (compensate and validate predict from it), read and checked
/// with model.json itself.
struct LagReference {
  std::string path, sha256;  ///< the lag.json it came from ("" when embedded only)
  LagDocument model;         ///< the embedded lag model document
};

struct ModelFile {
  Provenance provenance;
  double derivative_window_s = 300.0;  ///< smoothing window used for dT/dt (compensate reuses it)
  int derivative_poly_order = 1;
  std::optional<LagReference> lag;
  std::optional<OrientationRecord> orientation;  ///< absent in files written before it existed
  /// The sensor as the logs name it (instances, device ids; sensor_identity.h); absent when the
  /// logs say nothing about it.
  std::optional<SensorIdentity> sensor;
  /// The population prior of a MAP fit (`fit --prior`, prior_record.h); absent otherwise.
  std::optional<PriorRecord> prior;
  std::vector<ChannelModel> channels;  ///< in canonical channel order
  /// The accelerometer triad (version 2; fit with the unit turned through spanning positions).
  /// When present the accelerometer channels have no offset model of their own: the triad's
  /// b(T) is their offset, applied with K(T).
  std::optional<TriadRecord> accel_triad;
  /// The gyro's g-sensitivity (gyro_g_io.h; "triad": {"gyro_g_sensitivity": ...}): fitted with
  /// the triad when the log has the three gyros. When present the gyro channels' offset models
  /// were fitted on ω − C(n) and compensate subtracts C(n) as well.
  std::optional<GyroGRecord> gyro_g;
  /// Why the g-sensitivity was not fitted (auto refused, or off); "" otherwise
  /// ("triad": {"gyro_g_sensitivity_note": ...}).
  std::string gyro_g_note;
  /// The gyro scale factors and misalignment S(T) from rate-table steps (`fit --rate-table-dps`,
  /// gyro_rate_io.h; "triad": {"gyro_scale": ...}); needs the three gyro offset models: the
  /// corrected gyro is S(T)⁻¹ (gyro − offset).
  std::optional<GyroScaleRecord> gyro_scale;

  /// nullptr when the channel was not fitted.
  const ChannelModel* Find(chamber::Column c) const;
};

nlohmann::json ToJson(const ModelFile& m);
/// `file` is used in error messages. Throws chamber::InputError.
ModelFile ModelFileFromJson(const nlohmann::json& j, const std::string& file);
/// Same from a document field (messages then carry line:column).
ModelFile ModelFileFromJson(const chamber::JsonField& root);

/// Writes through chamber::OutputFile.
void WriteModelFile(const std::string& path, const ModelFile& m);
/// Throws chamber::InputError (unreadable, larger than chamber::kMaxDocumentBytes, not JSON with
/// line:column, foreign format, bad field). `sha256` (when given) receives the SHA-256 of the
/// bytes that were parsed (one read: no second open that could see another file).
ModelFile ReadModelFile(const std::string& path, std::string* sha256 = nullptr);

/// ChannelModel from a fit result (metrics, selection, terms, warnings copied; the trust assessed
/// with `trust`). `segment_table[g]` gives
/// log, index and kind of the fitter's global segment id g (samples and residual_rms are filled
/// from the fit).
ChannelModel MakeChannelModel(chamber::Column channel, TemperatureSource source,
                              const models::OffsetFitResult& fit,
                              const std::vector<SegmentMetrics>& segment_table,
                              const models::TrustOptions& trust = {});

/// Current UTC time, ISO 8601 ("2026-12-13T03:17:37Z").
std::string UtcNow();

}  // namespace thermocal::cli
