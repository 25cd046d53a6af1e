// The fit step of one fleet unit, as `thermocal batch` runs it (issue 12's speed target: 100
// units of a 6.8 h run at 1 Hz through the whole pipeline in under 60 s on 2 cores, i.e. at most
// 1.2 CPU-s per unit for all its steps; docs/performance.md, "A fleet through thermocal batch").
//
// Data: unit-01 of scripts/bench-fleet.sh's fleet, made once (outside the timing) by the built
// binary: `thermocal -q simulate --fleet 1 --defects 0 --seed 1 --rate-hz 1 --profile
// data/profiles/standard.json --sensor data/sensors/consumer-mems.json` (24 601 rows, 6 channels;
// the same file as the first unit of `--fleet N --defects 3 --seed 1` for any N), into a temporary
// directory removed at exit.
//
// BM_FleetUnitFit: `thermocal -q fit unit-01.csv --out model.json` (posix_spawn, wait4), as a
// batch child: wall time (the benchmark's time), and the counters user_s, sys_s and cpu_s (their
// sum: what --jobs N has to spread over the cores, the figure that matters for a batch), and the
// child's peak_rss_MB.
//
// Environment: THERMOCAL_BIN = the thermocal binary (default: <bench dir>/../src/thermocal);
// THERMOCAL_SOURCE_DIR = the source tree (default: found from __FILE__).
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern char** environ;

namespace {

namespace fs = std::filesystem;

std::string ThermocalBinary() {
  if (const char* e = std::getenv("THERMOCAL_BIN")) return e;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("thermocal")
            : (exe.parent_path() / "../src/thermocal").lexically_normal().string();
}

fs::path SourceDir() {
  if (const char* e = std::getenv("THERMOCAL_SOURCE_DIR")) return e;
  return fs::path(__FILE__).parent_path().parent_path().parent_path();
}

/// What one run of the binary cost; `ok` false with the stderr text in `error`.
struct Run {
  bool ok = false;
  std::string error;
  double wall_s = 0, user_s = 0, sys_s = 0, maxrss_mb = 0;
};

Run Spawn(std::vector<std::string> args, const std::string& err_path) {
  Run r;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const auto t0 = std::chrono::steady_clock::now();
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    r.error = "posix_spawn failed: " + std::string(std::strerror(rc));
    return r;
  }
  int status = 0;
  struct rusage ru {};
  if (::wait4(pid, &status, 0, &ru) != pid) {
    r.error = "wait4 failed";
    return r;
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ifstream in(err_path);
    r.error = std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return r;
  }
  auto seconds = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
  };
  r.user_s = seconds(ru.ru_utime);
  r.sys_s = seconds(ru.ru_stime);
  r.maxrss_mb = static_cast<double>(ru.ru_maxrss) / 1024.0;  // KiB
  r.ok = true;
  return r;
}

/// The fleet unit, simulated once by the binary into a temporary directory (removed at exit).
class FleetUnit {
 public:
  static const FleetUnit& Get() {
    static const FleetUnit unit;
    return unit;
  }
  ~FleetUnit() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  const std::string& log() const { return log_; }
  const std::string& dir() const { return dir_; }
  const std::string& error() const { return error_; }

 private:
  FleetUnit() {
    std::string tmpl = (fs::temp_directory_path() / "fleet_fit_bench.XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) {
      error_ = "mkdtemp failed";
      return;
    }
    dir_ = tmpl;
    const fs::path src = SourceDir();
    const Run r = Spawn(
        {ThermocalBinary(), "-q", "simulate", "--fleet", "1", "--defects", "0", "--seed", "1",
         "--rate-hz", "1", "--profile", (src / "data/profiles/standard.json").string(), "--sensor",
         (src / "data/sensors/consumer-mems.json").string(), "--out", dir_ + "/sim"},
        dir_ + "/simulate.stderr");
    if (!r.ok) error_ = "thermocal simulate failed: " + r.error;
    log_ = dir_ + "/sim/unit-01.csv";
  }
  std::string dir_, log_, error_;
};

void BM_FleetUnitFit(benchmark::State& state) {
  const std::string bin = ThermocalBinary();
  if (::access(bin.c_str(), X_OK) != 0) {
    state.SkipWithError(
        ("no thermocal binary at " + bin + " (build target thermocal or set THERMOCAL_BIN)")
            .c_str());
    return;
  }
  const FleetUnit& unit = FleetUnit::Get();
  if (!unit.error().empty()) {
    state.SkipWithError(unit.error().c_str());
    return;
  }
  double user = 0, sys = 0, rss = 0;
  for (auto _ : state) {
    const Run r = Spawn({bin, "-q", "fit", unit.log(), "--out", unit.dir() + "/model.json"},
                        unit.dir() + "/fit.stderr");
    if (!r.ok) {
      state.SkipWithError(("thermocal fit failed: " + r.error).c_str());
      return;
    }
    state.SetIterationTime(r.wall_s);
    user += r.user_s;
    sys += r.sys_s;
    rss = std::max(rss, r.maxrss_mb);
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["user_s"] = user / n;
  state.counters["sys_s"] = sys / n;
  state.counters["cpu_s"] = (user + sys) / n;
  state.counters["peak_rss_MB"] = rss;
}
BENCHMARK(BM_FleetUnitFit)->Iterations(5)->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace
