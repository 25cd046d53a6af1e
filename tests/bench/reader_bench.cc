// ReadLog throughput on a 10-million-row canonical log (9 columns, ~0.9 GB), written once to a
// temporary file. Reports rows/s (items) and MB/s (bytes), with and without the SHA-256, with the
// data lines parsed on 1 thread (threads:1, the serial parse) or in byte ranges on 2 (threads:2,
// ReadOptions::threads), and StreamLog of the same file (BM_StreamLogCanonical: the rows handed to
// a consumer in chunks, not kept; with the SHA-256 too: the parse floor of the streamed commands),
// SpilledLog::Read (chamber/log_spill.h: the same with the rows spilled) and a replay of the
// spill. THERMOCAL_BENCH_ROWS overrides the row count; THERMOCAL_BENCH_LOG names a log to read
// instead (not written, not removed: e.g. the 24 h 100 Hz log of docs/performance.md).
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "chamber/log_spill.h"
#include "chamber/reader.h"

namespace {

namespace fs = std::filesystem;

class BenchLog {
 public:
  BenchLog() {
    if (const char* given = std::getenv("THERMOCAL_BENCH_LOG"); given != nullptr && *given) {
      path_ = given;  // its rows counted by the first read (rows() is 0 until then)
      owned_ = false;
      bytes_ = fs::file_size(path_);
      return;
    }
    const char* env = std::getenv("THERMOCAL_BENCH_ROWS");
    rows_ = env ? std::strtoull(env, nullptr, 10) : 10'000'000ull;
    path_ = (fs::temp_directory_path() /
             ("thermocal_reader_bench_" + std::to_string(::getpid()) + ".csv"))
                .string();
    std::FILE* f = std::fopen(path_.c_str(), "wb");
    if (!f) throw std::runtime_error("cannot create " + path_);
    fmt::memory_buffer buf;
    fmt::format_to(std::back_inserter(buf),
                   "# unit_id: bench\n# sensor: synthetic\ntime_s,chamber_temp_c,sensor_temp_c,"
                   "gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,"
                   "accel_z_m_s2\n");
    for (unsigned long long i = 0; i < rows_; ++i) {
      const double t = 0.01 * static_cast<double>(i);  // 100 Hz
      const double temp = 22.5 + 60.0 * std::sin(t * 1e-4);
      const double n = static_cast<double>((i * 2654435761ull) % 1000) * 1e-6;
      fmt::format_to(std::back_inserter(buf),
                     "{:.2f},{:.3f},{:.4f},{:.7f},{:.7f},{:.7f},{:.5f},{:.5f},{:.5f}\n", t, temp,
                     temp + 1.5, 1e-3 + n, -2e-3 + n, 5e-4 - n, 0.01 + n, -0.02 + n, 9.80665 - n);
      if (buf.size() > (1u << 22)) {
        if (std::fwrite(buf.data(), 1, buf.size(), f) != buf.size())
          throw std::runtime_error("write failed: " + path_);
        buf.clear();
      }
    }
    if (std::fwrite(buf.data(), 1, buf.size(), f) != buf.size() || std::fclose(f) != 0)
      throw std::runtime_error("write failed: " + path_);
    bytes_ = fs::file_size(path_);
  }
  ~BenchLog() {
    std::error_code ec;
    if (owned_) fs::remove(path_, ec);
  }
  const std::string& path() const { return path_; }
  unsigned long long rows() const { return rows_; }
  /// Whether `rows` read is this log's row count (a given log: the first count is taken as it).
  bool RowsAre(std::size_t rows) const {
    if (rows_ == 0) rows_ = rows;
    return rows == rows_;
  }
  std::uintmax_t bytes() const { return bytes_; }

 private:
  std::string path_;
  bool owned_ = true;
  mutable unsigned long long rows_ = 0;
  std::uintmax_t bytes_ = 0;
};

const BenchLog& Log() {
  static const BenchLog log;
  return log;
}

void Counters(benchmark::State& state, const BenchLog& log) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * log.rows()));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * log.bytes()));
  state.counters["rows"] = static_cast<double>(log.rows());
  state.counters["file_MB"] = static_cast<double>(log.bytes()) / 1e6;
}

void Read(benchmark::State& state, bool hash) {
  const BenchLog& log = Log();
  thermocal::chamber::ReadOptions o;
  o.compute_hash = hash;
  o.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    auto result = thermocal::chamber::ReadLog(log.path(), o);
    if (!log.RowsAre(result.rows())) state.SkipWithError("row count mismatch");
    benchmark::DoNotOptimize(result.columns.data());
  }
  Counters(state, log);
}

/// StreamLog (chamber/reader.h) into a consumer that only sums the sensor temperature: the
/// streamed parse, without the columns.
class SumSensor : public thermocal::chamber::RowConsumer {
 public:
  void Rows(thermocal::chamber::ChamberLog& chunk, std::size_t) override {
    for (double v : chunk[thermocal::chamber::Column::kSensorTemp]) sum += v;
    rows += chunk.rows();
  }
  double sum = 0.0;
  std::size_t rows = 0;
};

/// The streamed parse with the SHA-256 and every column spilled (what SurveyLog does), then (arg
/// 1) a replay of the spill as well, into SumSensor.
void BM_SpilledLog(benchmark::State& state) {
  const BenchLog& log = Log();
  for (auto _ : state) {
    SumSensor first;
    const auto spill = thermocal::chamber::SpilledLog::Read(log.path(), {}, &first);
    if (!log.RowsAre(spill.rows())) state.SkipWithError("row count mismatch");
    if (state.range(0) == 1) {
      SumSensor again;
      spill.Replay(again);
      if (again.sum != first.sum) state.SkipWithError("replay differs");
    }
    benchmark::DoNotOptimize(first.sum);
  }
  Counters(state, log);
}

void BM_StreamLogCanonical(benchmark::State& state) {
  const BenchLog& log = Log();
  thermocal::chamber::ReadOptions o;
  o.compute_hash = state.range(1) == 1;
  o.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    SumSensor sink;
    thermocal::chamber::StreamLog(log.path(), o, sink);
    if (!log.RowsAre(sink.rows)) state.SkipWithError("row count mismatch");
    benchmark::DoNotOptimize(sink.sum);
  }
  Counters(state, log);
}

void BM_ReadLogCanonical(benchmark::State& state) { Read(state, false); }
void BM_ReadLogCanonicalWithSha256(benchmark::State& state) { Read(state, true); }

BENCHMARK(BM_ReadLogCanonical)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->UseRealTime();
BENCHMARK(BM_StreamLogCanonical)
    ->ArgNames({"threads", "sha256"})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->UseRealTime();
BENCHMARK(BM_SpilledLog)
    ->ArgName("replay")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->UseRealTime();
BENCHMARK(BM_ReadLogCanonicalWithSha256)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->UseRealTime();

}  // namespace
