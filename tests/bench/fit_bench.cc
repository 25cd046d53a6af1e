// The speed requirement of `thermocal fit`: a 24-hour chamber log at 100 Hz (8.64 M rows, six
// channels, automatic model selection) in under 10 s on a 2-core machine, the fitting a small part
// of the reading time, memory proportional to the columns, not to the text.
//
// Data: generated once per size (outside every timing) by the simulator at the full 100 Hz
// (chamber::Simulate with data/sensors/consumer-mems.json: three thermometers, six channels with
// noise, spikes and drift) over an inline profile spanning -40..+85 degC with heating and cooling
// ramps at 0.5, 1 and 2 degC/min and 1 h soaks (exactly 24 h), written by
// chamber::WriteCanonicalCsvFile to a temporary file (~1.1 GB, removed at exit). The simulation is
// freed before any benchmark runs. A 1-hour log (5 and 10 degC/min ramps over the same range) is
// the fast case.
//
// Benchmarks (wall time; FitLogs fits the channels, and RejectMotion processes them, on up to
// std::thread::hardware_concurrency() threads, everything else is single-threaded):
//   BM_ReadLog/<size>/hash:<0|1>  chamber::ReadLog; hash:1 is what the CLI does (SHA-256 on).
//   BM_FitLogs/<size>             cli::FitLogs (smoothing, segmentation, motion rejection,
//                                 reduction, FitOffset of the six channels with selection) on an
//                                 already-read log, with the CLI's default options.
//   BM_FitStages/<size>           the same steps one by one, as FitLogs runs them (counters in s):
//                                 segment_s (SegmentLog, including the one temperature smoothing
//                                 that FitLogs shares with the model inputs), motion_s, reduce_s,
//                                 fitoffset6_s (the six FitOffset calls one after another here;
//                                 fit_<c>_s each). smooth_s: the smoothing alone, timed apart and
//                                 not part of the total (it is inside segment_s).
//   BM_FitInProcess/<size>        cli::LoadLog + FitLogs + WriteModelFile, as RunFit does.
//   BM_FitBinary/<size>           the built `thermocal -q fit LOG --out M` (posix_spawn, wait4):
//                                 wall time, user/sys CPU and the child's peak RSS.
// Memory counters: peak_rss_MB = VmHWM of the process (reset through /proc/self/clear_refs before
// the timed part); extra_rss_MB = that peak minus the RSS at the reset, i.e. what the timed part
// added; columns_MB = rows x columns x 8 bytes of the resulting ChamberLog; file_MB = the text.
//
// Environment: THERMOCAL_BENCH_DIR = keep the generated logs in this directory and reuse them on
// the next run (delete them after changing the profiles here); THERMOCAL_BIN = the thermocal binary
// (default: <bench dir>/../src/thermocal); THERMOCAL_SOURCE_DIR = the source tree (for data/;
// default: found from __FILE__, the current directory or the bench binary's location).
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <fmt/core.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "chamber/log.h"
#include "chamber/profile.h"
#include "chamber/reader.h"
#include "chamber/segmentation.h"
#include "chamber/simulator.h"
#include "chamber/writer.h"
#include "commands.h"
#include "compensate.h"
#include "fit_pipeline.h"
#include "log_options.h"
#include "model_inputs.h"
#include "model_io.h"
#include "thermal_models/offset_fit.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;
namespace chamber = thermocal::chamber;
namespace models = thermocal::models;
namespace cli = thermocal::cli;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// ---------------------------------------------------------------------------------------------
// Memory: VmHWM / VmRSS from /proc/self/status, peak reset by writing 5 to /proc/self/clear_refs.

double StatusMB(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(in, line))
    if (line.rfind(k, 0) == 0) return std::strtod(line.c_str() + k.size(), nullptr) / 1024.0;
  return 0.0;
}

/// Resets the peak RSS to the current RSS; returns the RSS at the reset [MB] (NaN if impossible).
double ResetPeakRss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  f.flush();
  if (!f) return std::nan("");
  return StatusMB("VmRSS");
}

void MemoryCounters(benchmark::State& state, double rss_at_reset_mb) {
  const double peak = StatusMB("VmHWM");
  state.counters["peak_rss_MB"] = peak;
  if (!std::isnan(rss_at_reset_mb)) state.counters["extra_rss_MB"] = peak - rss_at_reset_mb;
}

// ---------------------------------------------------------------------------------------------
// Data

fs::path SourceDir() {
  if (const char* e = std::getenv("THERMOCAL_SOURCE_DIR")) return e;
  std::vector<fs::path> candidates = {fs::path(THERMOCAL_SOURCE_DIR),
                                      fs::path(__FILE__).parent_path() / "../.."};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path() / "../..");  // <src>/build-x/tests/fit_bench
  for (const fs::path& c : candidates)
    if (fs::exists(c / "data/sensors/consumer-mems.json", ec)) return c;
  throw std::runtime_error(
      "cannot find data/sensors/consumer-mems.json; set THERMOCAL_SOURCE_DIR to the source tree");
}

// 24 h exactly (1440 min): soaks 30+60+60+60+60+30+60+60+180 = 600 min, ramps 840 min.
constexpr const char* kProfile24h = R"({"format": "thermocal.profile", "version": 1,
  "name": "bench-24h", "start_c": 25, "steps": [
  {"soak": 30},
  {"ramp": -40, "rate_c_per_min": 1}, {"soak": 60},
  {"ramp": 85, "rate_c_per_min": 1}, {"soak": 60},
  {"ramp": -40, "rate_c_per_min": 0.5}, {"soak": 60},
  {"ramp": 85, "rate_c_per_min": 2}, {"soak": 60},
  {"ramp": 25, "rate_c_per_min": 0.5}, {"soak": 30},
  {"ramp": -40, "rate_c_per_min": 2}, {"soak": 60},
  {"ramp": 85, "rate_c_per_min": 1}, {"soak": 60},
  {"ramp": 25, "rate_c_per_min": 1}, {"soak": 180}]})";

// 1 h exactly: 5+13+6+25+5+6 = 60 min.
constexpr const char* kProfile1h = R"({"format": "thermocal.profile", "version": 1,
  "name": "bench-1h", "start_c": 25, "steps": [
  {"soak": 5},
  {"ramp": -40, "rate_c_per_min": 5}, {"soak": 6},
  {"ramp": 85, "rate_c_per_min": 5}, {"soak": 5},
  {"ramp": 25, "rate_c_per_min": 10}]})";

enum Size : int { k1h = 0, k24h = 1 };
const char* SizeName(int s) { return s == k24h ? "24h" : "1h"; }

class BenchFile {
 public:
  explicit BenchFile(int size) {
    const auto t0 = Clock::now();
    const chamber::Profile profile =
        chamber::ParseProfile(size == k24h ? kProfile24h : kProfile1h, SizeName(size));
    if (const char* dir = std::getenv("THERMOCAL_BENCH_DIR")) {
      keep_ = true;
      path_ = (fs::path(dir) / fmt::format("thermocal_fit_bench_{}.csv", SizeName(size))).string();
      if (fs::exists(path_)) {  // reuse: rows as Simulate makes them (simulator.cc), 10 columns
        rows_ = static_cast<std::size_t>(std::floor(profile.duration_s() * 100.0 + 1e-9)) + 1;
        columns_ = chamber::kNumColumns;
        bytes_ = fs::file_size(path_);
        fmt::print(stderr, "[fit_bench] reusing {} ({:.1f} MB)\n", path_,
                   static_cast<double>(bytes_) / 1e6);
        return;
      }
    } else {
      path_ = (fs::temp_directory_path() /
               fmt::format("thermocal_fit_bench_{}_{}.csv", SizeName(size), ::getpid()))
                  .string();
    }
    {
      const fs::path data = SourceDir() / "data";
      const chamber::SensorDescription sensor =
          chamber::LoadSensor((data / "sensors/consumer-mems.json").string());
      chamber::SimulationOptions o;
      o.rate_hz = 100.0;
      o.seed = 7;
      const chamber::SimulationResult sim = chamber::Simulate(profile, sensor, o);
      sim_s_ = Seconds(t0, Clock::now());
      rows_ = sim.log.rows();
      for (const auto& c : sim.log.columns) columns_ += c.empty() ? 0 : 1;
      chamber::WriteCanonicalCsvFile(path_, sim.log);
    }  // the simulation (log + truth, ~1.4 GB at 24 h) is freed here
    bytes_ = fs::file_size(path_);
    fmt::print(stderr,
               "[fit_bench] generated {}: {} rows, {} columns, {:.1f} MB in {:.1f} s "
               "(simulate {:.1f} s, write {:.1f} s)\n",
               path_, rows_, columns_, static_cast<double>(bytes_) / 1e6, Seconds(t0, Clock::now()),
               sim_s_, Seconds(t0, Clock::now()) - sim_s_);
  }
  ~BenchFile() {
    std::error_code ec;
    if (!keep_) fs::remove(path_, ec);
  }
  BenchFile(const BenchFile&) = delete;
  BenchFile& operator=(const BenchFile&) = delete;

  const std::string& path() const { return path_; }
  std::size_t rows() const { return rows_; }
  std::uintmax_t bytes() const { return bytes_; }
  int columns() const { return columns_; }

 private:
  std::string path_;
  std::size_t rows_ = 0;
  std::uintmax_t bytes_ = 0;
  int columns_ = 0;
  double sim_s_ = 0;
  bool keep_ = false;
};

const BenchFile& File(int size) {
  if (size == k24h) {
    static const BenchFile f(k24h);
    return f;
  }
  static const BenchFile f(k1h);
  return f;
}

/// The log as the CLI reads it (default ReadOptions, SHA-256 on), read once and kept.
std::unique_ptr<chamber::ChamberLog> cached_logs[2];
const chamber::ChamberLog& Log(int size) {
  if (!cached_logs[size])
    cached_logs[size] = std::make_unique<chamber::ChamberLog>(
        chamber::ReadLog(File(size).path(), chamber::ReadOptions{}));
  return *cached_logs[size];
}
void ReleaseLogs() {
  for (auto& l : cached_logs) l.reset();
}

/// FitPipelineOptions as RunFit (src/cmd_fit.cc) builds them with no options given. The CLI's
/// defaults equal the library defaults; set explicitly so that a change of either shows here.
cli::FitPipelineOptions CliDefaultOptions() {
  cli::FitPipelineOptions o;
  o.fit.loss = models::RobustLoss::kNone;
  o.fit.weighting = models::Weighting::kTemperature;
  o.fit.max_poly_order = 6;
  o.fit.max_rbf_count = 3;
  o.fit.weight_bin_c = 1.0;
  o.fit.cv_folds = 8;
  o.reduction.window_s = 30.0;
  o.motion.enabled = true;
  o.motion.threshold_sigma = 8.0;
  o.motion.window_s = 300.0;
  o.segmentation.derivative_window_s = 300.0;
  return o;
}

std::string TermsLabel(const cli::FitPipelineResult& r) {
  std::string s;
  for (const auto& c : r.model.channels)
    s += fmt::format("{}{}", s.empty() ? "" : " | ", c.model.terms().Label());
  return s;
}

void FileCounters(benchmark::State& state, const BenchFile& f) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * f.rows()));
  state.counters["rows"] = static_cast<double>(f.rows());
  state.counters["file_MB"] = static_cast<double>(f.bytes()) / 1e6;
}

// ---------------------------------------------------------------------------------------------
// (a) reading

void BM_ReadLog(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const BenchFile& f = File(size);
  chamber::ReadOptions o;
  o.compute_hash = state.range(1) != 0;
  const double rss0 = ResetPeakRss();
  std::size_t columns = 0;
  for (auto _ : state) {
    const chamber::ChamberLog log = chamber::ReadLog(f.path(), o);
    if (log.rows() != f.rows()) state.SkipWithError("row count mismatch");
    columns = 0;
    for (const auto& c : log.columns) columns += c.empty() ? 0 : 1;
    benchmark::DoNotOptimize(log.columns.data());
  }
  MemoryCounters(state, rss0);
  FileCounters(state, f);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * f.bytes()));
  state.counters["columns_MB"] = static_cast<double>(columns * f.rows() * 8) / 1048576.0;
}
BENCHMARK(BM_ReadLog)
    ->ArgNames({"size", "hash"})
    ->Args({k1h, 1})
    ->Iterations(5)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_ReadLog)
    ->ArgNames({"size", "hash"})
    ->Args({k24h, 0})
    ->Args({k24h, 1})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// ---------------------------------------------------------------------------------------------
// (b) the fit on the already-read log

void BM_FitLogs(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const BenchFile& f = File(size);
  const chamber::ChamberLog& log = Log(size);
  const cli::FitPipelineOptions o = CliDefaultOptions();
  const double rss0 = ResetPeakRss();
  cli::FitPipelineResult r;
  for (auto _ : state) {
    try {
      r = cli::FitLogs({&log}, o, "fit_bench");
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
    benchmark::DoNotOptimize(r.model.channels.data());
  }
  MemoryCounters(state, rss0);
  FileCounters(state, f);
  state.counters["channels"] = static_cast<double>(r.model.channels.size());
  state.counters["observations"] =
      r.summaries.empty() ? 0.0 : static_cast<double>(r.summaries.front().observations);
  state.counters["motion_rejected"] =
      r.logs.empty() ? 0.0 : static_cast<double>(r.logs.front().rows_rejected_motion);
  state.counters["segments"] = r.logs.empty() ? 0.0 : static_cast<double>(r.logs.front().segments);
  state.SetLabel(TermsLabel(r));
}
BENCHMARK(BM_FitLogs)
    ->ArgName("size")
    ->Arg(k1h)
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_FitLogs)
    ->ArgName("size")
    ->Arg(k24h)
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// FitLogs (src/fit_pipeline.cc) step by step, timed separately: where the fit's time goes.
void BM_FitStages(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const BenchFile& f = File(size);
  const chamber::ChamberLog& log = Log(size);
  const cli::FitPipelineOptions o = CliDefaultOptions();
  const chamber::Column temp = chamber::Column::kSensorTemp;  // FitLogs' default source here
  double t_inputs = 0, t_segment = 0, t_motion = 0, t_reduce = 0, t_fit = 0;
  std::vector<double> t_channel(chamber::kNumSensorChannels, 0.0);
  for (auto _ : state) {
    {  // the smoothing alone (information: FitLogs does it once, inside SegmentLog)
      const auto a = Clock::now();
      const cli::ModelInputs alone = cli::ComputeModelInputs(
          log, temp, o.segmentation.derivative_window_s, o.segmentation.derivative_poly_order);
      benchmark::DoNotOptimize(alone.temp_c.data());
      t_inputs += Seconds(a, Clock::now());
    }
    const auto t1 = Clock::now();
    chamber::SegmentationOptions so = o.segmentation;
    so.temperature = temp;
    chamber::Segmentation seg = chamber::SegmentLog(log, so);
    const cli::ModelInputs in =
        cli::ModelInputsFromSmoothed(cli::SourceOfColumn(temp), std::move(seg.smoothed));
    std::vector<models::RowSpan> spans;
    for (const chamber::Segment& sg : seg.segments)
      spans.push_back({sg.begin_row, sg.end_row, sg.kind});
    const auto t2 = Clock::now();
    std::vector<std::span<const double>> channels;
    for (int i = 0; i < chamber::kNumSensorChannels; ++i)
      channels.emplace_back(log[chamber::SensorChannel(i)]);
    std::vector<uint8_t> keep;
    const models::MotionSummary ms =
        models::RejectMotion(log.time(), channels, spans, o.motion, &keep);
    benchmark::DoNotOptimize(ms.rows_rejected);
    const auto t3 = Clock::now();
    std::vector<models::FitData> data;
    int next_segment = 0, next_block = 0;
    models::ReduceRows(log.time(), in.temp_c, in.dtdt_c_per_s, channels, spans, keep, o.reduction,
                       &next_segment, &next_block, &data);
    const auto t4 = Clock::now();
    for (int c = 0; c < chamber::kNumSensorChannels; ++c) {
      const auto a = Clock::now();
      try {
        const models::OffsetFitResult r = models::FitOffset(data[c], o.fit);
        benchmark::DoNotOptimize(r.summary.observations);
      } catch (const std::exception& e) {
        state.SkipWithError(e.what());
        return;
      }
      t_channel[c] += Seconds(a, Clock::now());
    }
    const auto t5 = Clock::now();
    t_segment += Seconds(t1, t2);
    t_motion += Seconds(t2, t3);
    t_reduce += Seconds(t3, t4);
    t_fit += Seconds(t4, t5);
    state.SetIterationTime(Seconds(t1, t5));
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["smooth_s"] = t_inputs / n;
  state.counters["segment_s"] = t_segment / n;
  state.counters["motion_s"] = t_motion / n;
  state.counters["reduce_s"] = t_reduce / n;
  state.counters["fitoffset6_s"] = t_fit / n;
  for (int c = 0; c < chamber::kNumSensorChannels; ++c)
    state.counters[fmt::format("fit_{}_s", c)] = t_channel[c] / n;
  FileCounters(state, f);
}
BENCHMARK(BM_FitStages)
    ->ArgName("size")
    ->Arg(k1h)
    ->Arg(k24h)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime();

// ---------------------------------------------------------------------------------------------
// (c) end to end

/// What RunFit does (src/cmd_fit.cc), in this process: LoadLog, FitLogs, WriteModelFile.
void BM_FitInProcess(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const BenchFile& f = File(size);
  const std::string out = f.path() + ".model.json";
  const cli::FitPipelineOptions o = CliDefaultOptions();
  const cli::GlobalOptions global{false, true};
  const double rss0 = ResetPeakRss();
  double t_read = 0, t_fit = 0, t_write = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    const chamber::ChamberLog log = cli::LoadLog(f.path(), chamber::ReadOptions{}, global);
    const auto t1 = Clock::now();
    cli::FitPipelineResult r;
    try {
      r = cli::FitLogs({&log}, o, "fit_bench");
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
    const auto t2 = Clock::now();
    cli::WriteModelFile(out, r.model);
    const auto t3 = Clock::now();
    t_read += Seconds(t0, t1);
    t_fit += Seconds(t1, t2);
    t_write += Seconds(t2, t3);
    state.SetIterationTime(Seconds(t0, t3));
  }
  MemoryCounters(state, rss0);
  const auto n = static_cast<double>(state.iterations());
  state.counters["read_s"] = t_read / n;
  state.counters["fit_s"] = t_fit / n;
  state.counters["write_s"] = t_write / n;
  state.counters["fit_over_read"] = t_fit / t_read;
  FileCounters(state, f);
  std::error_code ec;
  fs::remove(out, ec);
}
BENCHMARK(BM_FitInProcess)
    ->ArgName("size")
    ->Arg(k1h)
    ->Arg(k24h)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime();

std::string ThermocalBinary() {
  if (const char* e = std::getenv("THERMOCAL_BIN")) return e;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("thermocal")
            : (exe.parent_path() / "../src/thermocal").lexically_normal().string();
}

/// The built binary: `thermocal -q fit LOG --out MODEL`, stdout to /dev/null, stderr kept.
void BM_FitBinary(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const BenchFile& f = File(size);
  const std::string bin = ThermocalBinary();
  if (::access(bin.c_str(), X_OK) != 0) {
    state.SkipWithError(
        ("no thermocal binary at " + bin + " (build target thermocal or set THERMOCAL_BIN)")
            .c_str());
    return;
  }
  const std::string out = f.path() + ".model.json", err = f.path() + ".stderr";
  std::vector<std::string> args = {bin, "-q", "fit", f.path(), "--out", out};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // A child's ru_maxrss starts from the peak RSS of the process image it replaced at exec, which
  // with posix_spawn (CLONE_VM) is this process: drop the cached logs and reset our peak first,
  // so that the reported peak is max(child's peak, parent_rss_MB).
  ReleaseLogs();
  const double parent_rss = ResetPeakRss();
  double user = 0, sys = 0, maxrss_mb = 0;
  for (auto _ : state) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const auto t0 = Clock::now();
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
      state.SkipWithError(("posix_spawn failed: " + std::string(std::strerror(rc))).c_str());
      return;
    }
    int status = 0;
    struct rusage ru {};
    if (::wait4(pid, &status, 0, &ru) != pid) {
      state.SkipWithError("wait4 failed");
      return;
    }
    state.SetIterationTime(Seconds(t0, Clock::now()));
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::ifstream in(err);
      std::string msg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      state.SkipWithError(("thermocal fit failed: " + msg).c_str());
      return;
    }
    user +=
        static_cast<double>(ru.ru_utime.tv_sec) + 1e-6 * static_cast<double>(ru.ru_utime.tv_usec);
    sys +=
        static_cast<double>(ru.ru_stime.tv_sec) + 1e-6 * static_cast<double>(ru.ru_stime.tv_usec);
    maxrss_mb =
        std::max(maxrss_mb, static_cast<double>(ru.ru_maxrss) / 1024.0);  // ru_maxrss in KiB
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["user_s"] = user / n;
  state.counters["sys_s"] = sys / n;
  state.counters["peak_rss_MB"] = maxrss_mb;
  state.counters["parent_rss_MB"] = std::isnan(parent_rss) ? StatusMB("VmHWM") : parent_rss;
  FileCounters(state, f);
  std::error_code ec;
  fs::remove(out, ec);
  fs::remove(err, ec);
}
BENCHMARK(BM_FitBinary)
    ->ArgName("size")
    ->Arg(k1h)
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime();
BENCHMARK(BM_FitBinary)
    ->ArgName("size")
    ->Arg(k24h)
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime();

}  // namespace
