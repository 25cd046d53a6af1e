#include "batch.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/core.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "chamber/file_text.h"
#include "chamber/input_error.h"
#include "chamber/output_file.h"
#include "chamber/text_encoding.h"
#include "thermocal_version.h"

namespace thermocal::cli {
namespace {

namespace fs = std::filesystem;
using chamber::InputError;

constexpr std::string_view kUnitFormat = "thermocal.batch-unit";
constexpr int kFormatVersion = 1;

struct Step {
  std::string name;               // "fit", "lut-csv", ...: also the log file's stem
  std::vector<std::string> args;  // after the binary; outputs relative to the unit's directory
  bool verdict = false;           // validate: exit 1 is a verdict ("fail"), not an error
};

std::string Absolute(const std::string& p) { return fs::absolute(p).lexically_normal().string(); }

// The read options every reading step gets.
std::vector<std::string> ReadArgs(const ManifestUnit& u) {
  std::vector<std::string> a;
  if (!u.column_map.empty()) a.insert(a.end(), {"--column-map", Absolute(u.column_map)});
  if (u.imu) a.insert(a.end(), {"--imu", std::to_string(*u.imu)});
  return a;
}

std::vector<Step> UnitSteps(const ManifestUnit& u, const std::string& spec) {
  std::vector<std::string> logs;
  for (const std::string& l : u.logs) logs.push_back(Absolute(l));
  const std::vector<std::string> read = ReadArgs(u);
  auto with = [&](std::vector<std::string> head, const std::vector<std::string>& tail) {
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  std::vector<std::string> check = with({"check"}, logs);
  std::vector<std::string> fit = with(with({"fit"}, logs), {"--out", "model.json"});
  std::vector<std::string> validate =
      with(with({"validate", "model.json"}, logs), {"--report", "report"});
  const std::string unit_spec = u.spec.empty() ? spec : u.spec;
  if (!unit_spec.empty()) validate = with(validate, {"--spec", Absolute(unit_spec)});
  return {
      {"check", with(check, read)},
      {"fit", with(fit, read)},
      {"lut-csv", {"lut", "model.json", "--format", "csv", "--band", "--out", "lut.csv"}},
      {"lut-c-header", {"lut", "model.json", "--format", "c-header", "--out", "thermocal_lut.h"}},
      {"export-px4", {"export", "model.json", "--format", "px4", "--out", "px4-tc.params"}},
      {"export-ardupilot",
       {"export", "model.json", "--format", "ardupilot", "--out", "ardupilot-tcal.parm"}},
      {"validate", with(validate, read), true},
  };
}

std::string CommandText(const Step& s) {
  std::string t = "thermocal";
  for (const std::string& a : s.args) t += " " + a;
  return t;
}

// Every input file of the unit (logs, column map, spec) with its SHA-256.
std::vector<std::pair<std::string, std::string>> UnitInputs(const ManifestUnit& u,
                                                            const std::string& spec) {
  std::vector<std::string> files;
  for (const std::string& l : u.logs) files.push_back(Absolute(l));
  if (!u.column_map.empty()) files.push_back(Absolute(u.column_map));
  const std::string unit_spec = u.spec.empty() ? spec : u.spec;
  if (!unit_spec.empty()) files.push_back(Absolute(unit_spec));
  std::vector<std::pair<std::string, std::string>> out;
  for (const std::string& f : files) out.emplace_back(f, chamber::FileSha256Hex(f));
  return out;
}

std::string Stamp(const std::vector<Step>& steps,
                  const std::vector<std::pair<std::string, std::string>>& inputs) {
  std::string key = "thermocal " THERMOCAL_VERSION "\n";
  for (const Step& s : steps) key += CommandText(s) + "\n";
  for (const auto& [path, sha] : inputs) key += path + " " + sha + "\n";
  return chamber::Sha256Hex(key);
}

// The unit.json of an earlier batch, if it is one.
std::optional<nlohmann::json> ReadUnitJson(const fs::path& dir) {
  std::ifstream in(dir / "unit.json");
  if (!in) return std::nullopt;
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object() || j.value("format", "") != kUnitFormat)
    return std::nullopt;
  return j;
}

// The last "thermocal: error: ..." line of a step's log (else its last line).
std::string LastError(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last, error;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    last = line;
    if (line.starts_with("thermocal: error: ")) error = line.substr(18);
  }
  return error.empty() ? last : error;
}

struct ChildResult {
  int exit_code = -1;
  bool stopped = false;  // terminated because of `stop`
};

// Runs `binary args` in `cwd` with stdout and stderr to `log`; polls `stop`.
ChildResult RunChild(const std::string& binary, const Step& step, const fs::path& cwd,
                     const fs::path& log, const std::atomic<bool>* stop) {
  std::vector<std::string> argv_text = {binary};
  argv_text.insert(argv_text.end(), step.args.begin(), step.args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string cwd_text = cwd.string(), log_text = log.string();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(fmt::format("fork failed: {}", std::strerror(errno)));
  if (pid == 0) {  // only async-signal-safe calls until exec
    const int fd = ::open(log_text.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0 || ::chdir(cwd_text.c_str()) != 0 || ::dup2(fd, 1) < 0 || ::dup2(fd, 2) < 0)
      ::_exit(127);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ChildResult r;
  int status = 0;
  // The child's pidfd becomes readable when it exits, so the wait ends at once instead of at the
  // next 20 ms poll (a unit runs 7 steps); `stop` is still looked at every 20 ms. Without pidfds
  // (Linux < 5.3), a 20 ms sleep.
  const int pidfd = static_cast<int>(::syscall(SYS_pidfd_open, pid, 0));
  while (true) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) {
      if (pidfd >= 0) ::close(pidfd);
      throw std::runtime_error(fmt::format("waitpid failed: {}", std::strerror(errno)));
    }
    if (stop && stop->load() && !r.stopped) {
      ::kill(pid, SIGTERM);
      r.stopped = true;
    }
    if (pidfd >= 0) {
      pollfd p{pidfd, POLLIN, 0};
      ::poll(&p, 1, 20);  // EINTR or a timeout: look again
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  if (pidfd >= 0) ::close(pidfd);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

// Puts the finished `partial` in place of DIR/<unit> (see batch.h).
void Install(const fs::path& out, const std::string& unit, const fs::path& partial) {
  const fs::path target = out / unit, old = out / (".old-" + unit);
  std::error_code ec;
  fs::remove_all(old, ec);
  if (fs::exists(target)) fs::rename(target, old);
  fs::rename(partial, target);
  fs::remove_all(old, ec);
}

// Leftovers of a killed batch, for this run's units only (other shards may be running):
// .partial-<unit> removed, .old-<unit> without its unit put back.
void Recover(const fs::path& out, const Manifest& manifest, const BatchOptions& o) {
  std::error_code ec;
  for (std::size_t i = 0; i < manifest.units.size(); ++i) {
    if (!o.InShard(i)) continue;
    const std::string& unit = manifest.units[i].name;
    fs::remove_all(out / (".partial-" + unit), ec);
    const fs::path old = out / (".old-" + unit);
    if (!fs::exists(old)) continue;
    if (fs::exists(out / unit))
      fs::remove_all(old, ec);
    else
      fs::rename(old, out / unit, ec);
  }
}

nlohmann::json UnitJson(const UnitOutcome& o, const std::vector<Step>& steps,
                        const std::vector<int>& exits, const std::vector<double>& seconds,
                        const std::vector<std::pair<std::string, std::string>>& inputs) {
  nlohmann::json j = {{"format", kUnitFormat},
                      {"version", kFormatVersion},
                      {"thermocal_version", THERMOCAL_VERSION},
                      {"unit", o.unit},
                      {"verdict", o.verdict},
                      {"stamp", o.stamp},
                      {"seconds", o.seconds}};
  if (!o.failed_step.empty()) j["failed_step"] = o.failed_step;
  if (!o.message.empty()) j["message"] = chamber::ValidUtf8(o.message);
  nlohmann::json s = nlohmann::json::array();
  for (std::size_t i = 0; i < exits.size(); ++i)
    s.push_back({{"step", steps[i].name},
                 {"command", CommandText(steps[i])},
                 {"exit_code", exits[i]},
                 {"seconds", seconds[i]},
                 {"log", "logs/" + steps[i].name + ".txt"}});
  j["steps"] = s;
  nlohmann::json in = nlohmann::json::array();
  for (const auto& [path, sha] : inputs) in.push_back({{"path", path}, {"sha256", sha}});
  j["inputs"] = in;
  return j;
}

// The outcome a unit.json records.
UnitOutcome OutcomeFromUnitJson(const std::string& unit, const nlohmann::json& j) {
  UnitOutcome r;
  r.unit = unit;
  r.verdict = j.value("verdict", "error");
  r.failed_step = j.value("failed_step", "");
  r.message = j.value("message", "");
  r.seconds = j.value("seconds", 0.0);
  r.stamp = j.value("stamp", "");
  return r;
}

// One unit: skipped when its stamp is unchanged, else every step into DIR/.partial-<unit>/.
// nullopt when `stop` ended it (its partial directory is then gone).
std::optional<UnitOutcome> RunUnit(const ManifestUnit& u, const BatchOptions& o,
                                   const std::atomic<bool>* stop) {
  using Clock = std::chrono::steady_clock;
  const fs::path out = o.out_dir;
  UnitOutcome r;
  r.unit = u.name;
  const std::vector<Step> steps = UnitSteps(u, o.spec);
  std::vector<std::pair<std::string, std::string>> inputs;
  try {
    inputs = UnitInputs(u, o.spec);
  } catch (const InputError& e) {  // a missing log is the unit's error, not the batch's
    r.verdict = "error";
    r.failed_step = "inputs";
    r.message = e.what();
  }
  if (r.verdict.empty()) {
    r.stamp = Stamp(steps, inputs);
    if (const auto prev = ReadUnitJson(out / u.name); prev && !o.force) {
      const std::string v = prev->value("verdict", "");
      if (prev->value("stamp", "") == r.stamp && (v == "pass" || v == "fail")) {
        r = OutcomeFromUnitJson(u.name, *prev);
        r.skipped = true;
        return r;
      }
    }
  }
  const fs::path partial = out / (".partial-" + u.name);
  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial / "logs");
  const auto t0 = Clock::now();
  std::vector<int> exits;
  std::vector<double> seconds;
  for (std::size_t i = 0; i < steps.size() && r.verdict != "error"; ++i) {
    const auto s0 = Clock::now();
    const fs::path log = partial / "logs" / (steps[i].name + ".txt");
    const ChildResult c = RunChild(o.thermocal, steps[i], partial, log, stop);
    if (c.stopped || (stop && stop->load())) {
      fs::remove_all(partial, ec);
      return std::nullopt;
    }
    exits.push_back(c.exit_code);
    seconds.push_back(std::chrono::duration<double>(Clock::now() - s0).count());
    if (c.exit_code == 1 && steps[i].verdict) {
      r.verdict = "fail";
    } else if (c.exit_code != 0) {
      r.verdict = "error";
      r.failed_step = steps[i].name;
      r.message = LastError(log);
      if (r.message.empty()) r.message = fmt::format("exit code {}", c.exit_code);
    }
  }
  if (r.verdict.empty()) r.verdict = "pass";
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  {
    std::ofstream j(partial / "unit.json");
    j << UnitJson(r, steps, exits, seconds, inputs).dump(2) << '\n';
    if (!j.flush()) throw InputError((partial / "unit.json").string(), "write error");
  }
  Install(out, u.name, partial);
  return r;
}

// An exclusive lock on DIR/.batch.lock for the batch's lifetime: two batches on one directory
// would overwrite each other's units.
class DirLock {
 public:
  DirLock(const fs::path& dir, const BatchOptions& o) {
    const std::string p =
        (dir / (o.shard_count == 1
                    ? std::string(".batch.lock")
                    : fmt::format(".batch-shard-{}-of-{}.lock", o.shard_index + 1, o.shard_count)))
            .string();
    fd_ = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw InputError(p, fmt::format("cannot open: {}", std::strerror(errno)));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
      throw InputError(dir.string(),
                       "another thermocal batch (of this shard) is running in this directory");
  }
  ~DirLock() { ::close(fd_); }
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace

bool BatchOptions::IsValid(std::string* why) const {
  if (out_dir.empty()) return *why = "--out: no output directory", false;
  if (jobs < 1) return *why = fmt::format("--jobs {}: at least 1", jobs), false;
  if (thermocal.empty()) return *why = "no thermocal binary to run the steps", false;
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    return *why = fmt::format("--shard {}/{}: K must be in 1..N", shard_index + 1, shard_count),
           false;
  if (!models::IsFalseAlarmLevel(family_false_alarm))
    return *why = fmt::format("--family-false-alarm {}: must be in [{}, {}]", family_false_alarm,
                              models::kMinFalseAlarm, models::kMaxFalseAlarm),
           false;
  return true;
}

std::size_t BatchResult::Count(const std::string& verdict) const {
  std::size_t n = 0;
  for (const UnitOutcome& u : units) n += u.verdict == verdict;
  return n;
}

BatchResult RunBatch(const Manifest& manifest, const BatchOptions& o, const BatchProgress& progress,
                     const std::atomic<bool>* stop) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(why);
  if (::access(o.thermocal.c_str(), X_OK) != 0)
    throw InputError(o.thermocal, "the thermocal binary to run the steps is not executable");
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec || !fs::is_directory(o.out_dir))
    throw InputError(o.out_dir, fmt::format("cannot create the output directory: {}",
                                            ec ? ec.message() : "not a directory"));
  const DirLock lock(o.out_dir, o);
  Recover(o.out_dir, manifest, o);

  BatchResult result;
  std::vector<std::optional<UnitOutcome>> outcomes(manifest.units.size());
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  std::size_t done = 0, failed = 0;
  std::exception_ptr fatal;
  std::size_t shard_units = 0;
  for (std::size_t i = 0; i < manifest.units.size(); ++i) shard_units += o.InShard(i);
  auto worker = [&] {
    while (true) {
      const std::size_t i = next.fetch_add(1);
      if (i >= manifest.units.size() || (stop && stop->load())) return;
      if (!o.InShard(i)) continue;
      try {
        std::optional<UnitOutcome> r = RunUnit(manifest.units[i], o, stop);
        const std::lock_guard<std::mutex> g(mu);
        if (!r) continue;
        ++done;
        failed += r->verdict != "pass";
        if (progress) progress(*r, done, failed, shard_units - done);
        outcomes[i] = std::move(*r);
      } catch (...) {  // the batch itself failed (disk full, fork): stop everything
        const std::lock_guard<std::mutex> g(mu);
        if (!fatal) fatal = std::current_exception();
        next = manifest.units.size();
      }
    }
  };
  std::vector<std::thread> threads;
  const int n = std::min<int>(o.jobs, static_cast<int>(std::max<std::size_t>(shard_units, 1)));
  for (int k = 0; k < n; ++k) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  if (fatal) std::rethrow_exception(fatal);
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    if (!o.InShard(i)) continue;
    if (outcomes[i]) {
      result.units.push_back(std::move(*outcomes[i]));
    } else {
      result.interrupted = true;
      UnitOutcome u;
      u.unit = manifest.units[i].name;
      u.verdict = "not-run";
      u.message = "the batch was interrupted before this unit finished";
      result.units.push_back(std::move(u));
    }
  }
  return result;
}

BatchResult MergeBatch(const Manifest& manifest, const BatchOptions& o) {
  BatchResult result;
  for (const ManifestUnit& u : manifest.units) {
    if (const auto j = ReadUnitJson(fs::path(o.out_dir) / u.name)) {
      result.units.push_back(OutcomeFromUnitJson(u.name, *j));
    } else {
      UnitOutcome r;
      r.unit = u.name;
      r.verdict = "not-run";
      r.message = "no unit.json in " + (fs::path(o.out_dir) / u.name).string();
      result.units.push_back(std::move(r));
    }
  }
  return result;
}

}  // namespace thermocal::cli
