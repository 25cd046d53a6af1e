#pragma once
/// \file lut_output.h
/// \brief Formatting of lookup tables (`thermocal lut`): CSV, JSON ("format": "thermocal.lut",
/// "version": 1) and a C99/C++ header; and the per-channel option values shared by `lut` and
/// `export` (--max-interp-error, --warn-error).
///
/// docs/exports.md describes every format. The formatters return text; the command writes it with
/// chamber::OutputFile.

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "chamber/log.h"
#include "gyro_g_lut.h"
#include "model_io.h"
#include "thermal_models/lut.h"
#include "triad_lut.h"

namespace thermocal::cli {

inline constexpr std::string_view kLutFormat = "thermocal.lut";
inline constexpr int kLutVersion = 1;

/// A per-channel option value: absolute [channel unit], or relative to the span (max - min) of the
/// channel's steady-state curve over the range of interest when given as "V%".
struct PerChannelValue {
  double value = 0.0;
  bool relative = false;  ///< value is a fraction (0.01 for "1%")

  /// The absolute value for a channel whose curve spans `span` [U].
  double Resolve(double span) const { return relative ? value * span : value; }
};

/// Parses `items` of an option (`option` names it in messages) for `channels`. Each item is
/// "V" (every channel), "gyro=V" or "accel=V" (a sensor), or "<channel>=V" (e.g.
/// "gyro_x_rad_s=1e-5"); V is a number, optionally followed by '%'. A more specific item wins over
/// a less specific one whatever their order. Channels no item covers get `fallback`; without a
/// fallback they are an error. Throws chamber::InputError (file = the option name) for syntax
/// errors, values <= 0, unknown channels and channels not selected.
std::vector<PerChannelValue> ParsePerChannelValues(const std::vector<std::string>& items,
                                                   const std::vector<chamber::Column>& channels,
                                                   const std::string& option,
                                                   std::optional<PerChannelValue> fallback);

/// The bounds of the automatic grid step (--max-interp-error) of `requests` (parallel to
/// `channels`): `items` parsed by ParsePerChannelValues (default 0.1 %), a relative one resolved
/// against the span of the channel's steady-state curve (models::SteadyStateSpan) over
/// [from_c, to_c], each defaulting to the calibrated range common to the requests. A relative
/// bound on a flat curve becomes 1e-300: any positive bound is met exactly by a single interval.
void ResolveMaxInterpError(const std::vector<std::string>& items,
                           const std::vector<chamber::Column>& channels,
                           std::optional<double> from_c, std::optional<double> to_c,
                           std::vector<models::LutChannelRequest>* requests);

enum class LutFormat { kCsv, kJson, kCHeader };
std::optional<LutFormat> LutFormatFromString(std::string_view s);  ///< "csv", "json", "c-header"
std::string_view ToString(LutFormat f);
enum class CType { kFloat, kInt16, kInt32 };
std::optional<CType> CTypeFromString(std::string_view s);  ///< "float", "int16", "int32"
std::string_view ToString(CType t);

struct CHeaderOptions {
  CType type = CType::kFloat;
  std::string prefix = "thermocal_lut";  ///< C identifier prefix of every name in the header
};

/// Everything a formatted table states.
struct LutDocument {
  std::string model_path, model_sha256;
  std::vector<chamber::Column> channels;  ///< parallel to table.channels
  models::LutTable table;
  bool clamp_allowed = false;
  bool band = false;
  /// The accelerometer triad on the same nodes (triad_lut.h), when the model has one.
  std::optional<TriadLut> triad;
  /// The gyro g-sensitivity (gyro_g_lut.h) as constants, when the model has it and the table has
  /// a gyro channel.
  std::optional<GyroGLut> gyro_g;
};

/// The table of `channels` of `mf` (read from `model_path`, whose bytes hash to `model_sha256`):
/// models::SampleLut with `options`, the automatic step's bounds from `max_interp_error`
/// (ResolveMaxInterpError, unless options.step_c > 0). Throws chamber::InputError naming the
/// model for a refused table (a grid outside the calibrated range without allow_clamp says to
/// pass --clamp) and for non-finite values. With `triad` and a model with the accelerometer triad,
/// the triad on the same nodes; without channels the nodes span the triad's calibrated range (or
/// options.from_c .. to_c) with options.step_c, default 1 degC.
LutDocument MakeLutDocument(const ModelFile& mf, const std::string& model_path,
                            const std::string& model_sha256,
                            const std::vector<chamber::Column>& channels,
                            const models::LutOptions& options,
                            const std::vector<std::string>& max_interp_error, bool triad = true);

/// The table of a model's triad alone (no channel requested: a model without gyros), on nodes over
/// the triad's calibrated range (or options.from_c .. to_c, refused outside the range without
/// allow_clamp) every options.step_c (default 1 degC), the last node exactly at the end.
LutDocument TriadOnlyLutDocument(const TriadRecord& t, const std::string& model_path,
                                 const std::string& model_sha256,
                                 const models::LutOptions& options);

/// A formatted table and what its storage costs per channel (C header only, else zeros).
struct LutText {
  std::string text;
  std::vector<double> storage_error;  ///< [U], per channel
  std::vector<double> scales;         ///< fixed point: [U per LSB], 0 for float
};
LutText RenderLut(const LutDocument& doc, LutFormat format, const CHeaderOptions& header);

std::string FormatLutCsv(const LutDocument& doc);
nlohmann::ordered_json LutJson(const LutDocument& doc);

/// Fixed-point tables of one channel (empty `offset.codes` for float).
struct QuantisedChannel {
  models::FixedPointArray offset, lo95, hi95;  ///< same scale for the three
};

/// Quantises every channel of `doc` for `type` (scale per channel from its offset and band
/// values). Empty vector for CType::kFloat.
std::vector<QuantisedChannel> QuantiseLut(const LutDocument& doc, CType type);

/// Worst difference between float32 storage and the table values per channel [U] (float tables).
std::vector<double> FloatStorageError(const LutDocument& doc);

/// The C header (C99 and C++): include guard, grid macros, static const arrays, lookup functions.
/// Throws chamber::InputError when `prefix` is not a C identifier.
std::string FormatLutCHeader(const LutDocument& doc, const CHeaderOptions& options);

/// "12.5" for 12.5, "10.0" for 10: a floating-point literal with 17 significant digits.
std::string CDoubleLiteral(double v);

}  // namespace thermocal::cli
