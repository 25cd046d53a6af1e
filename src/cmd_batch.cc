// thermocal batch MANIFEST --out DIR [--jobs N] [--spec S] [--force]: the whole single-unit
// pipeline for every unit of a manifest, in parallel, into DIR/<unit>/, and DIR/fleet.json and
// DIR/fleet.html
// (src/batch.h, docs/batch.md). Exit 0 every unit passed, 1 a unit failed its spec or ended in
// an error, 2 the batch itself could not run (or was interrupted).
#include <fmt/core.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <charconv>
#include <climits>
#include <memory>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <utility>

#include "batch.h"
#include "batch_manifest.h"
#include "chamber/output_file.h"
#include "chamber/output_guard.h"
#include "command_line.h"
#include "commands.h"
#include "fleet_html.h"
#include "fleet_prior.h"
#include "progress.h"

namespace thermocal::cli {
namespace {

struct BatchArgs {
  std::string manifest, out, spec;
  int jobs = 0;  // 0: the machine's cores
  bool force = false, merge = false;
  std::string shard;      // "K/N"
  std::string prior_out;  // "": no prior
  int prior_order = 3;
  std::string prior_dtdt_order = "0";
  double family_false_alarm = models::kDefaultFalseAlarm;
};

// --shard K/N (1 <= K <= N) as 0-based index and count.
std::pair<int, int> ParseShard(const std::string& text) {
  const auto slash = text.find('/');
  int k = 0, n = 0;
  if (slash != std::string::npos) {
    const auto [p1, e1] = std::from_chars(text.data(), text.data() + slash, k);
    const auto [p2, e2] = std::from_chars(text.data() + slash + 1, text.data() + text.size(), n);
    if (e1 == std::errc() && e2 == std::errc() && p1 == text.data() + slash &&
        p2 == text.data() + text.size() && n >= 1 && k >= 1 && k <= n)
      return {k - 1, n};
  }
  throw std::invalid_argument("--shard " + text + ": expected K/N with 1 <= K <= N (e.g. 2/3)");
}

std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop = true; }

// The running binary: the steps run it again.
std::string SelfPath() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) throw std::runtime_error("cannot find the thermocal binary (/proc/self/exe)");
  return std::string(buf, static_cast<std::size_t>(n));
}

void PrintCounts(const BatchResult& r, const std::string& fleet,
                 const FleetFamily* family = nullptr) {
  fmt::print("{} units: {} pass, {} fail, {} error{}; fleet summary {}\n", r.units.size(),
             r.Count("pass"), r.Count("fail"), r.Count("error"),
             r.Count("not-run") ? fmt::format(", {} not run", r.Count("not-run")) : "", fleet);
  for (const UnitOutcome& u : r.units)
    if (u.verdict == "error" || u.verdict == "not-run")
      fmt::print("  {}: {}{}\n", u.unit, u.failed_step.empty() ? "" : u.failed_step + ": ",
                 u.message);
  if (!family) return;
  if (!family->assessed) {
    fmt::print("out of family {}\n", family->note);
    return;
  }
  std::size_t n = 0;
  for (const FleetFamilyUnit& u : family->units) n += u.out_of_family.value_or(false);
  fmt::print("out of family: {} of the {} units assessed (threshold {:.1f})\n", n,
             family->units_assessed, family->threshold);
  for (const FleetFamilyUnit& u : family->units)
    if (u.out_of_family.value_or(false))
      for (const std::string& reason : u.reasons) fmt::print("  {}: {}\n", u.unit, reason);
}

// DIR/fleet.json and DIR/fleet.html (each written atomically; the family assessed once for
// both). Returns fleet.json's path.
std::string WriteFleet(const Manifest& manifest, const BatchOptions& o, const BatchResult& r,
                       const std::string& out, FleetFamily* family_out) {
  FleetFamily& family = *family_out;
  family = AssessBatchFamily(o, r);
  const nlohmann::json fleet = FleetJson(manifest, o, r, family);
  const std::string html = RenderFleetHtml(fleet, family);
  chamber::WriteOutputFile(out + "/fleet.json", fleet.dump(2) + "\n");
  chamber::WriteOutputFile(out + "/fleet.html", html);
  return out + "/fleet.json";
}

// --prior-out: the population prior of the units in DIR, exactly what `thermocal fleet DIR`
// learns (fleet_prior.h; only the command line in its provenance differs).
void WritePrior(const BatchArgs& a, const FleetOptions& options) {
  if (a.prior_out.empty()) return;
  const FleetPrior learned = LearnFleetPrior({a.out}, options);
  std::vector<chamber::RolePath> ins;
  for (const FleetUnit& u : learned.units) ins.push_back({"model", u.path});
  chamber::RefuseOutputsOverInputs(ins, {{"--prior-out", a.prior_out}});
  PriorFile prior = learned.prior;
  prior.command_line = InvocationCommandLine("thermocal batch");
  WritePriorFile(a.prior_out, prior);
  fmt::print("{}", FleetPriorSummary(learned, a.prior_out));
}

// --merge: fleet.json and fleet.html from the units' unit.json files (shards run into one
// directory).
int Merge(const Manifest& manifest, const BatchOptions& o, const BatchArgs& a,
          const FleetOptions& prior) {
  const BatchResult r = MergeBatch(manifest, o);
  FleetFamily family;
  PrintCounts(r, WriteFleet(manifest, o, r, a.out, &family), &family);
  WritePrior(a, prior);
  return r.Count("pass") == r.units.size() ? kExitOk : kExitValidationFailed;
}

int RunBatchCommand(const BatchArgs& a, const GlobalOptions& global) {
  const Progress progress(global);
  const Manifest manifest = ReadManifest(a.manifest);
  BatchOptions o;
  o.out_dir = a.out;
  o.spec = a.spec;
  o.force = a.force;
  o.family_false_alarm = a.family_false_alarm;
  o.jobs = a.jobs > 0 ? a.jobs : std::max(1u, std::thread::hardware_concurrency());
  o.thermocal = SelfPath();
  if (!a.shard.empty()) std::tie(o.shard_index, o.shard_count) = ParseShard(a.shard);
  if (a.merge && !a.shard.empty()) throw std::invalid_argument("--merge takes no --shard");
  if (!a.prior_out.empty() && o.shard_count > 1)
    throw std::invalid_argument(
        "--prior-out needs every unit: give it to the --merge after the shards, not to a shard");
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(why);
  FleetOptions prior;
  prior.poly_order = a.prior_order;
  prior.dtdt_order = ParsePriorDtdtOrder(a.prior_dtdt_order, "--prior-dtdt-order");
  if (!prior.IsValid(&why)) throw std::invalid_argument(why);
  if (a.merge) return Merge(manifest, o, a, prior);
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
  // A shard writes its own summary only; the fleet's (fleet.json, fleet.html) comes from --merge.
  std::string fleet;
  FleetFamily family;
  if (o.shard_count == 1) {
    fleet = WriteFleet(manifest, o, r, a.out, &family);
  } else {
    fleet = fmt::format("{}/fleet-shard-{}-of-{}.json", a.out, o.shard_index + 1, o.shard_count);
    chamber::WriteOutputFile(fleet, FleetJson(manifest, o, r).dump(2) + "\n");
  }
  if (o.shard_count > 1) fmt::print("shard {}/{}: ", o.shard_index + 1, o.shard_count);
  PrintCounts(r, fleet, o.shard_count == 1 ? &family : nullptr);
  if (r.interrupted) return kExitError;
  WritePrior(a, prior);
  return r.Count("pass") == r.units.size() ? kExitOk : kExitValidationFailed;
}

}  // namespace

void RegisterBatch(CLI::App& app, const GlobalOptions& global, CommandTable& table) {
  auto args = std::make_shared<BatchArgs>();
  CLI::App* sub = app.add_subcommand(
      "batch",
      "Calibrate every unit of a manifest: check, fit, lut, export and validate per unit into "
      "DIR/<unit>/, units in parallel, unchanged units skipped; DIR/fleet.json and "
      "DIR/fleet.html with the out-of-family units (exit 0 all passed, 1 a unit failed or ended "
      "in an error, 2 error)");
  sub->add_option("MANIFEST", args->manifest,
                  "CSV with the columns unit, log [, column_map, imu, spec] (docs/batch.md)")
      ->required();
  sub->add_option("--out,-o", args->out, "Output directory (one subdirectory per unit)")
      ->required();
  sub->add_option("--jobs,-j", args->jobs, "Units run at once (default: the number of cores)")
      ->check(CLI::Range(1, 1024));
  sub->add_option("--spec", args->spec, "Spec for validate (units may name their own)");
  sub->add_flag("--force", args->force, "Redo every unit, also those unchanged since the last run");
  sub->add_option("--shard", args->shard,
                  "K/N: run only the units i (manifest order, 0-based) with i % N == K - 1; "
                  "shards may share --out (e.g. a Slurm job array); writes "
                  "fleet-shard-K-of-N.json");
  sub->add_flag("--merge", args->merge,
                "Run nothing: write DIR/fleet.json and DIR/fleet.html from the units' unit.json "
                "files (after the shards)");
  sub->add_option("--family-false-alarm", args->family_false_alarm,
                  "Out of family: probability per feature that a good unit is flagged, 1e-5 to "
                  "1e-3 (default 1e-4); sets the robust-z threshold, which matters for small "
                  "fleets (8 units: 18.6 at 1e-5, 10.5 at 1e-4, 5.9 at 1e-3; never below 5; "
                  "docs/batch.md)")
      ->check(CLI::Range(models::kMinFalseAlarm, models::kMaxFalseAlarm))
      ->capture_default_str();
  sub->add_option("--prior-out", args->prior_out,
                  "Also learn the population prior of the units (as thermocal fleet DIR does) "
                  "into this file (prior.json; docs/prior.md); with --merge after shards");
  sub->add_option("--prior-order", args->prior_order,
                  "--prior-out: Chebyshev order of the common steady-state basis (default 3)")
      ->capture_default_str();
  sub->add_option("--prior-dtdt-order", args->prior_dtdt_order,
                  "--prior-out: order of the common dT/dt basis: 0, 1, 2 or off (default 0)")
      ->capture_default_str();
  table.emplace_back(sub, [args, &global] { return RunBatchCommand(*args, global); });
}

}  // namespace thermocal::cli
