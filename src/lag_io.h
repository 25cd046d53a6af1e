#pragma once
/// \file lag_io.h
/// \brief lag.json: a fitted thermal lag model from a drive temperature (case or chamber) to the
/// sensor temperature ("format": "thermocal.lag", "version": 1; docs/lag-format.md), and the
/// lag-predicted sensor temperature of a chamber log.
///
/// Written by `thermocal lag`; read by `fit --temperature lag --lag lag.json` (which embeds the
/// document in model.json's "lag" block), `compensate` and `validate` (which take it from there).
/// Reading checks the format tag, the version and every field the prediction needs, and throws
/// chamber::InputError naming the file and the JSON path ("lag.json: /model/tau_s: expected an
/// array of 1 or 2 numbers > 0").

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "lag_document.h"
#include "model_io.h"
#include "thermal_models/lag_fit.h"

namespace thermocal::cli {

/// Writes through chamber::OutputFile.
void WriteLagFile(const std::string& path, const LagDocument& doc);
/// Throws chamber::InputError (unreadable, too large, not JSON, foreign format or version, bad
/// field). `sha256` (when given) receives the SHA-256 of the bytes parsed (for model.json's lag
/// reference).
LagDocument ReadLagFile(const std::string& path, std::string* sha256 = nullptr);

/// The drive and (when `with_sensor`) measured sensor temperature of a log, with its break rows.
/// Throws chamber::InputError naming the log when a needed column is absent.
models::LagSeries LagSeriesFromLog(const chamber::ChamberLog& log, chamber::Column drive,
                                   bool with_sensor);

/// The lag-predicted sensor temperature at every row of `log` (from its drive column; the log
/// needs no sensor temperature). Throws chamber::InputError when the drive column is absent,
/// SundialsError when the integration fails.
std::vector<double> PredictSensorTemperature(const LagDocument& doc,
                                             const chamber::ChamberLog& log);

/// The lag-predicted sensor temperature `model` needs to compensate `log` (compensate and validate
/// take this same path): nullopt when none of the model's channels present in the log uses the lag
/// source. `source` names the model in errors; throws chamber::InputError when such a channel has
/// no lag block to predict from.
std::optional<std::vector<double>> ModelLagTemperature(const ModelFile& model,
                                                       const std::string& source,
                                                       const chamber::ChamberLog& log);

/// Multi-line readable summary (parameters with standard errors, RMS, solver) for stdout.
std::string LagSummaryText(const LagDocument& doc);

}  // namespace thermocal::cli
