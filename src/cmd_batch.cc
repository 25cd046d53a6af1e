// thermocal batch MANIFEST --out DIR [--jobs N] [--spec S] [--force]: the whole single-unit
// pipeline for every unit of a manifest, in parallel, into DIR/<unit>/, and DIR/fleet.json
// (src/batch.h, docs/batch.md). Exit 0 every unit passed, 1 a unit failed its spec or ended in
// an error, 2 the batch itself could not run (or was interrupted).
#include <fmt/core.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <climits>
#include <memory>
#include <thread>

#include "batch.h"
#include "batch_manifest.h"
#include "chamber/output_file.h"
#include "commands.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct BatchArgs {
  std::string manifest, out, spec;
  int jobs = 0;  // 0: the machine's cores
  bool force = false;
};

std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop = true; }

// The running binary: the steps run it again.
std::string SelfPath() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) throw std::runtime_error("cannot find the thermocal binary (/proc/self/exe)");
  return std::string(buf, static_cast<std::size_t>(n));
}

int RunBatchCommand(const BatchArgs& a, const GlobalOptions& global) {
  const Progress progress(global);
  const Manifest manifest = ReadManifest(a.manifest);
  BatchOptions o;
  o.out_dir = a.out;
  o.spec = a.spec;
  o.force = a.force;
  o.jobs = a.jobs > 0 ? a.jobs : std::max(1u, std::thread::hardware_concurrency());
  o.thermocal = SelfPath();
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(why);
  progress.Step("batch: {} units from {}, {} at a time, into {}", manifest.units.size(), a.manifest,
                o.jobs, a.out);
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  const BatchResult r = RunBatch(
      manifest, o,
      [&](const UnitOutcome& u, std::size_t done, std::size_t failed, std::size_t remaining) {
        std::string what = u.skipped ? u.verdict + " (unchanged, skipped)"
                                     : fmt::format("{} ({:.1f} s)", u.verdict, u.seconds);
        if (u.verdict == "error") what += fmt::format(": {}: {}", u.failed_step, u.message);
        progress.Step("unit {}: {} -- {} done, {} failed, {} remaining", u.unit, what, done, failed,
                      remaining);
      },
      &g_stop);
  chamber::WriteOutputFile(a.out + "/fleet.json", FleetJson(manifest, o, r).dump(2) + "\n");
  fmt::print("{} units: {} pass, {} fail, {} error{}; fleet summary {}/fleet.json\n",
             r.units.size(), r.Count("pass"), r.Count("fail"), r.Count("error"),
             r.interrupted ? fmt::format(", {} not run (interrupted)", r.Count("not-run")) : "",
             a.out);
  for (const UnitOutcome& u : r.units)
    if (u.verdict == "error") fmt::print("  {}: {}: {}\n", u.unit, u.failed_step, u.message);
  if (r.interrupted) return kExitError;
  return r.Count("pass") == r.units.size() ? kExitOk : kExitValidationFailed;
}

}  // namespace

void RegisterBatch(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<BatchArgs>();
  CLI::App* sub = app.add_subcommand(
      "batch",
      "Calibrate every unit of a manifest: check, fit, lut, export and validate per unit into "
      "DIR/<unit>/, units in parallel, unchanged units skipped; DIR/fleet.json (exit 0 all "
      "passed, 1 a unit failed or ended in an error, 2 error)");
  sub->add_option("MANIFEST", args->manifest,
                  "CSV with the columns unit, log [, column_map, imu, spec] (docs/batch.md)")
      ->required();
  sub->add_option("--out,-o", args->out, "Output directory (one subdirectory per unit)")
      ->required();
  sub->add_option("--jobs,-j", args->jobs, "Units run at once (default: the number of cores)")
      ->check(CLI::Range(1, 1024));
  sub->add_option("--spec", args->spec, "Spec for validate (units may name their own)");
  sub->add_flag("--force", args->force, "Redo every unit, also those unchanged since the last run");
  table.emplace_back(sub, [args, &global] { return RunBatchCommand(*args, global); });
}

}  // namespace thermocal::cli
