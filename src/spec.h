#pragma once
/// \file spec.h
/// \brief The spec file of `thermocal validate` and the verdicts it gives.
///
/// ## Spec file ("format": "thermocal.spec", "version": 1; docs/report-format.md)
/// \code{.json}
/// { "format": "thermocal.spec", "version": 1,
///   "defaults": { "all":   { "floor_ratio.hysteresis_max": 3 },
///                 "gyro":  { "hysteresis_max": 2e-4, "residual_rms": 1e-4 },
///                 "accel": { "hysteresis_max": 5e-3, "improvement.hysteresis_max": {"min": 5} } },
///   "channels": { "gyro_z_rad_s": { "hysteresis_max": 1e-4 } } }
/// \endcode
/// A limit is a number or {"max": x}, {"min": y} or both. A bare number bounds the side the
/// metric table says is worse (MetricDef::worse): an upper limit (value <= limit) for the metrics
/// that are worse when higher, a lower limit (value >= limit) for the improvement factors. Keys
/// are the metric keys of the table (metrics.h kMetrics; paths inside `channels.<name>` of
/// report.json); "trust": "good" (the only value, LimitForm::kGood) fails a channel whose model's
/// trust is poor. Precedence per metric: channels.<name> over defaults.gyro / defaults.accel over
/// defaults.all. A limited metric that cannot be measured (NaN: e.g. no bin with both heating and
/// cooling) fails; repeatability limits are skipped (noted) when only one log is given.
///
/// "triad" (optional): limits on the triad checks of a turned unit, by group and key
/// (triad_metrics.h), e.g. "triad": {"accelerometer": {"norm_error_rms_m_s2": 2e-3}}. They judge
/// the triad as a whole, not a channel, and enter the overall verdict.

#include <nlohmann/json.hpp>

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/json_fields.h"
#include "chamber/log.h"
#include "metrics.h"
#include "triad_metrics.h"

namespace thermocal::cli {

inline constexpr std::string_view kSpecFormat = "thermocal.spec";
inline constexpr int kSpecVersion = 1;

struct Limit {
  std::optional<double> max;  ///< value <= max passes
  std::optional<double> min;  ///< value >= min passes
};
using LimitSet = std::map<std::string, Limit>;  ///< metric key -> limit

/// The metric keys a spec may limit: the keys of kMetrics, in table order.
const std::vector<std::string>& SpecMetricKeys();

struct Spec {
  std::string path, sha256;
  LimitSet all, gyro, accel;
  std::map<chamber::Column, LimitSet> channels;
  LimitSet triad;  ///< "<group>.<key>" (triad_metrics.h) -> limit
  /// Limits for one channel after precedence (channels > gyro/accel > all).
  LimitSet For(chamber::Column c) const;
};

/// Throws chamber::InputError naming `file` and the JSON path of the bad field.
Spec SpecFromJson(const nlohmann::json& j, const std::string& file);
/// Same from a document field (messages then carry line:column).
Spec SpecFromJson(const chamber::JsonField& root);
/// Reads (bounded, chamber/file_text.h) and parses a spec; `sha256` is the hash of its bytes.
Spec ReadSpecFile(const std::string& path);
/// The spec as a spec document (parses back to the same limits).
nlohmann::json ToJson(const Spec& s);

// ---------------------------------------------------------------------------------------------
// Verdicts

enum class Verdict { kNoSpec, kPass, kFail };
std::string_view ToString(Verdict v);  ///< "no spec", "pass", "fail"

struct LimitCheck {
  std::string metric;
  double value = 0.0;
  Limit limit;
  bool passed = false;
  bool skipped = false;  ///< not evaluated (repeatability with one log)
  std::string note;      ///< why it failed / was skipped
};

/// Verdict of one channel: kNoSpec when no limit applies, kFail when any check fails, else kPass.
/// `runs` is the number of logs (repeatability limits are skipped when < 2).
Verdict EvaluateLimits(const LimitSet& limits, const MetricValues& values, std::size_t runs,
                       std::vector<LimitCheck>* checks);
/// Verdict of the triad checks (`values` keyed "<group>.<key>"): as EvaluateLimits.
Verdict EvaluateTriadLimits(const LimitSet& limits, const MetricValues& values,
                            std::vector<LimitCheck>* checks);
/// Overall verdict: kFail if any fails, else kPass if any passes, else kNoSpec.
Verdict CombineVerdicts(const std::vector<Verdict>& verdicts);

}  // namespace thermocal::cli
