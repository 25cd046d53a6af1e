// Speed of validate's per-row analysis: models::HysteresisAccumulator::Add over a day-like signal
// (a residual with white noise, the temperature ramping through -40..85 degC in 1 degC bins, the
// branches in runs), the rows handed in the streamed pass's pieces of 16384. "Pair" is what the
// streamed validate does per channel: the compensated residual and the centred raw signal of the
// same rows, to two accumulators, one Add each; "AddPair" the same through
// HysteresisAccumulator::AddPair, as validate_stream.cc feeds them (docs/performance.md
// "Streaming"). Run it with GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:
// glibc.malloc.trim_threshold=268435456 for thermocal's allocator settings (src/main.cc): the
// accumulators are made anew per iteration, and glibc's defaults then make fresh pages of their
// samples' growth.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <random>
#include <span>
#include <vector>

#include "thermal_models/hysteresis.h"

namespace {

using thermocal::models::Branch;
using thermocal::models::HysteresisAccumulator;
using thermocal::models::HysteresisOptions;
using thermocal::models::HysteresisSampling;

constexpr std::size_t kRows = std::size_t{1} << 21, kPiece = 16384;

struct Rows {
  std::vector<double> residual, raw, temp, time;
  std::vector<Branch> branch;
  Rows() : residual(kRows), raw(kRows), temp(kRows), time(kRows), branch(kRows) {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (std::size_t i = 0; i < kRows; ++i) {
      const double u = static_cast<double>(i) / kRows;  // 0..1: up, down, soaks between
      const int phase = static_cast<int>(u * 8) % 4;
      const double f = u * 8 - std::floor(u * 8);
      temp[i] = phase == 0 ? -40 + 125 * f : phase == 1 ? 85 : phase == 2 ? 85 - 125 * f : -40;
      branch[i] = phase == 0 ? Branch::kHeating : phase == 2 ? Branch::kCooling : Branch::kSoak;
      time[i] = 0.01 * static_cast<double>(i);
      residual[i] = 1e-3 * n01(rng);
      raw[i] = 2e-3 * temp[i] + residual[i];
    }
  }
};

const Rows& TheRows() {
  static const Rows rows;
  return rows;
}

template <typename T>
std::span<const T> Piece(const std::vector<T>& v, std::size_t at) {
  return std::span<const T>(v).subspan(at, std::min(kPiece, v.size() - at));
}

void BM_HysteresisAccumulator(benchmark::State& state) {
  const Rows& r = TheRows();
  for (auto _ : state) {
    HysteresisAccumulator a(HysteresisOptions{},
                            HysteresisSampling{std::size_t{1} << 20, true, false});
    for (std::size_t at = 0; at < kRows; at += kPiece)
      a.Add(Piece(r.residual, at), Piece(r.temp, at), Piece(r.branch, at), Piece(r.time, at));
    benchmark::DoNotOptimize(a.samples());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kRows));
}
BENCHMARK(BM_HysteresisAccumulator)->Unit(benchmark::kMillisecond);

// The compensated residual (with the noise sample) and the raw signal (the noise given) of the
// same rows, fed by `feed(a, b, at)` piece after piece.
template <typename Feed>
void TwoAccumulators(benchmark::State& state, Feed feed) {
  for (auto _ : state) {
    HysteresisAccumulator a(HysteresisOptions{},
                            HysteresisSampling{std::size_t{1} << 20, true, false});
    HysteresisAccumulator b(HysteresisOptions{},
                            HysteresisSampling{std::size_t{1} << 20, false, false});
    for (std::size_t at = 0; at < kRows; at += kPiece) feed(a, b, at);
    benchmark::DoNotOptimize(a.samples() + b.samples());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kRows));
}

void BM_HysteresisAccumulatorPair(benchmark::State& state) {
  const Rows& r = TheRows();
  TwoAccumulators(state, [&](HysteresisAccumulator& a, HysteresisAccumulator& b, std::size_t at) {
    a.Add(Piece(r.residual, at), Piece(r.temp, at), Piece(r.branch, at), Piece(r.time, at));
    b.Add(Piece(r.raw, at), Piece(r.temp, at), Piece(r.branch, at), Piece(r.time, at));
  });
}
BENCHMARK(BM_HysteresisAccumulatorPair)->Unit(benchmark::kMillisecond);

// The same two accumulators fed by AddPair (what validate_stream.cc runs).
void BM_HysteresisAccumulatorAddPair(benchmark::State& state) {
  const Rows& r = TheRows();
  TwoAccumulators(state, [&](HysteresisAccumulator& a, HysteresisAccumulator& b, std::size_t at) {
    HysteresisAccumulator::AddPair(a, Piece(r.residual, at), b, Piece(r.raw, at), Piece(r.temp, at),
                                   Piece(r.branch, at), Piece(r.time, at));
  });
}
BENCHMARK(BM_HysteresisAccumulatorAddPair)->Unit(benchmark::kMillisecond);

}  // namespace
