#pragma once
/// \file batch_manifest.h
/// \brief The manifest of `thermocal batch`: which units to calibrate, from which logs.
///
/// A CSV file with a header row (docs/batch.md). Columns:
/// - `unit` (required): the unit's name, also its output directory DIR/<unit>/: letters, digits,
///   '.', '_', '-', at most 100 characters, not starting with '.';
/// - `log` (required): a chamber log of the unit; a unit with several logs has several rows
///   (fitted together, in the manifest's order);
/// - `column_map` (optional): a column map (docs/log-format.md) for the unit's logs, e.g. to take
///   one unit's columns out of a file that holds several units;
/// - `imu` (optional): the IMU instance of a flight-controller log (`--imu K`);
/// - `spec` (optional): the unit's spec, instead of batch --spec.
/// Relative paths are relative to the manifest's directory. Empty optional cells mean "none". The
/// rows of one unit must agree on its optional columns. Blank lines and lines starting with '#'
/// are skipped. Cells may be quoted ("a,b.csv", "" for a quote). Anything else is an InputError
/// naming the manifest, the line and the column.

#include <optional>
#include <string>
#include <vector>

namespace thermocal::cli {

struct ManifestUnit {
  std::string name;
  std::vector<std::string> logs;  ///< paths as resolved (relative to the manifest's directory)
  std::string column_map, spec;   ///< resolved paths; "" when none
  std::optional<int> imu;
  std::size_t line = 0;  ///< the unit's first row (1-based physical line)
};

struct Manifest {
  std::string path;
  std::vector<ManifestUnit> units;  ///< in the order of their first rows
};

/// Reads and checks the manifest (not the files it names).
Manifest ReadManifest(const std::string& path);
/// Parses manifest text; `path` names it in errors and anchors relative paths.
Manifest ParseManifest(const std::string& text, const std::string& path);

}  // namespace thermocal::cli
