#pragma once
/// \file batch.h
/// \brief `thermocal batch`: the whole single-unit pipeline for every unit of a manifest, units in
/// parallel, each unit's outputs in DIR/<unit>/ (docs/batch.md).
///
/// Per unit, each step a `thermocal` child process (the running binary), so a unit's outputs are
/// exactly those of the single-unit commands, a crash or refusal of one unit cannot touch the
/// others, and memory is bounded per job:
///   check -> fit -> lut (csv, c-header) -> export (px4, ardupilot) -> validate (report).
/// Every step's stdout and stderr go to DIR/<unit>/logs/<step>.txt.
///
/// Nothing half-written: a unit is built in DIR/.partial-<unit>/ and put in place by renames
/// (the old DIR/<unit> to DIR/.old-<unit>, the new one in, the old one removed); a batch killed
/// at any point leaves at most those two, which the next batch removes (.partial-) or puts back
/// (.old- without its unit: the kill fell between the two renames).
///
/// Nothing redone: DIR/<unit>/unit.json records a stamp, the SHA-256 of the tool version, the
/// unit's command lines and every input file's bytes; a rerun skips a unit whose stamp is
/// unchanged and whose last run completed (pass or fail against the spec). Units that ended in an
/// error are redone.
///
/// Verdicts: "pass" (every step ok, validate within the spec or no spec), "fail" (validate: a
/// limit exceeded), "error" (a step exited with an error: its name and message are kept).

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "batch_manifest.h"
#include "fleet_family.h"

namespace thermocal::cli {

struct BatchOptions {
  std::string out_dir;
  int jobs = 1;           ///< units run at once (>= 1)
  std::string spec;       ///< default spec for units without their own ("" = none)
  std::string thermocal;  ///< the binary the steps run (normally the running one)
  bool force = false;     ///< redo every unit, stamps or not
  /// This run's share of the manifest: the units i (0-based, manifest order) with
  /// i % shard_count == shard_index. Shards may share out_dir (each takes its own lock and
  /// touches only its units); MergeBatch then builds the fleet summary of all.
  int shard_index = 0, shard_count = 1;
  /// Out of family: the probability per feature that a good unit is flagged (the thresholds'
  /// level, thermal_models/fleet_outliers.h; 1e-5..1e-3). Applied when fleet.json is written.
  double family_false_alarm = models::kDefaultFalseAlarm;
  bool IsValid(std::string* why) const;
  bool InShard(std::size_t unit_index) const {
    return static_cast<int>(unit_index % static_cast<std::size_t>(shard_count)) == shard_index;
  }
};

struct UnitOutcome {
  std::string unit;
  std::string verdict;      ///< "pass", "fail", "error"
  std::string failed_step;  ///< for "error": the step ("fit", ...)
  std::string message;      ///< for "error": the step's error message (its last stderr line)
  bool skipped = false;     ///< unchanged since the last batch: not rerun
  double seconds = 0.0;     ///< wall time of the unit's last run (the recorded one when skipped)
  std::string stamp;        ///< SHA-256 of tool version, command lines and inputs
};

struct BatchResult {
  std::vector<UnitOutcome> units;  ///< in manifest order (this shard's units only)
  bool interrupted = false;        ///< stopped by SIGINT/SIGTERM before every unit ran
  std::size_t Count(const std::string& verdict) const;
};

/// Progress: called (from worker threads, serialised) after each unit.
using BatchProgress = std::function<void(const UnitOutcome&, std::size_t done, std::size_t failed,
                                         std::size_t remaining)>;

/// Runs the batch. Units already in place with an unchanged stamp are skipped. Throws
/// chamber::InputError when the batch itself cannot run (DIR not writable, the binary missing).
/// `stop` (may be null) is polled: when it becomes true, running steps are terminated, their
/// units' partial directories removed, and no new unit starts.
BatchResult RunBatch(const Manifest& manifest, const BatchOptions& options,
                     const BatchProgress& progress, const std::atomic<bool>* stop);

/// The batch as the units' unit.json files in options.out_dir record it, nothing run: the
/// fleet summary of shards that ran separately, identical to that of one run over all units.
/// Units without a unit.json are "not-run".
BatchResult MergeBatch(const Manifest& manifest, const BatchOptions& options);

/// Out of family (fleet_family.h) over the result's units, from their model.json files in
/// options.out_dir (units that did not complete are not assessed).
FleetFamily AssessBatchFamily(const BatchOptions& options, const BatchResult& result);

/// DIR/fleet.json: format "thermocal.fleet", version 1 (docs/batch.md). Only what the units'
/// last runs recorded, so one run and merged shards give the same file; out of family is
/// assessed from all the result's units (AssessBatchFamily, or the family given).
nlohmann::json FleetJson(const Manifest& manifest, const BatchOptions& options,
                         const BatchResult& result);
nlohmann::json FleetJson(const Manifest& manifest, const BatchOptions& options,
                         const BatchResult& result, const FleetFamily& family);

}  // namespace thermocal::cli
