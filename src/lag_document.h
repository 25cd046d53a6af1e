#pragma once
/// \file lag_document.h
/// \brief The lag document in memory: what lag.json holds ("format": "thermocal.lag",
/// "version": 1; docs/lag-format.md) and model.json embeds in its "lag" block. Converting it to
/// and from JSON lives here; files (lag.json, model.json) and the prediction from it live in
/// lag_io.h and model_io.h, which both include this header.
#include <nlohmann/json.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "thermal_models/lag_fit.h"
#include "thermal_models/thermal_chain.h"

namespace thermocal::cli {

inline constexpr std::string_view kLagFormat = "thermocal.lag";
inline constexpr int kLagVersion = 1;

/// "case" -> case_temp_c, "chamber" -> chamber_temp_c.
std::optional<chamber::Column> LagDriveFromString(std::string_view s);
std::string_view LagDriveName(chamber::Column drive);  ///< "case", "chamber"

struct LagLogRecord {
  std::string path, sha256;
  std::size_t rows = 0, blocks = 0;
  double duration_s = 0, drive_span_c = 0, block_rms_c = 0, row_rms_c = 0;
  std::vector<double> initial_c;  ///< fitted initial state (initial_state "fitted")
  nlohmann::json read_report;     ///< chamber::ToJson(ReadReport) (gaps, skipped lines, ...)
};

/// The lag document in memory.
struct LagDocument {
  chamber::Column drive = chamber::Column::kCaseTemp;
  models::LagModel model;  ///< tau, q, decimation (also used for prediction), gap policy
  models::LagInitialState initial_state = models::LagInitialState::kSteadyState;
  double rel_tol = 1e-6, abs_tol_c = 1e-6;  ///< CVODES tolerances (prediction reuses them)
  std::vector<std::string> names;
  std::vector<double> values, std_errors;
  std::vector<std::vector<double>> covariance;
  double residual_sigma_c = 0, prediction_rms_c = 0, condition_number = 0;
  std::vector<LagLogRecord> logs;
  nlohmann::json solver = nlohmann::json::object();  ///< status, Ceres and CVODES summaries
  std::string tool_version, command_line, created_utc;

  /// Integrator options for prediction.
  models::ThermalChainOptions ChainOptions() const;
};

/// Builds the document from a usable fit of `logs` (same order as given to FitLag).
LagDocument MakeLagDocument(const models::LagFitResult& fit, const models::LagFitOptions& options,
                            chamber::Column drive, const std::vector<chamber::ChamberLog>& logs,
                            const std::string& command_line);

nlohmann::json ToJson(const LagDocument& doc);
/// `file` names the source in errors. Throws chamber::InputError (file + JSON path).
LagDocument LagDocumentFromJson(const nlohmann::json& j, const std::string& file);
/// Same from a document field (messages then carry line:column).
LagDocument LagDocumentFromJson(const chamber::JsonField& root);

}  // namespace thermocal::cli
