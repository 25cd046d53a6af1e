// Constant-rate steps of a rate table in a chamber log (see rate_steps.h for the method).
#include "chamber/rate_steps.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>

#include "chamber/derivative.h"
#include "chamber/input_error.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::chamber {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

bool Fail(std::string* why, std::string msg) {
  if (why) *why = std::move(msg);
  return false;
}

struct Block {
  std::size_t b = 0, e = 0;
  std::array<double, 3> mean{}, sd{};
  bool steady = false;
  // While the blocks are made (pass 1): per gyro axis the first value and the sums of the
  // deviations from it and of their squares, in row order; the times of the first and last rows.
  std::array<double, 3> ref{}, s{}, s2{};
  double t_first = 0, t_last = 0;
};

const std::array<Column, 3> kGyros = {Column::kGyroX, Column::kGyroY, Column::kGyroZ};
const std::array<Column, 3> kAccels = {Column::kAccelX, Column::kAccelY, Column::kAccelZ};

// A block's mean and sd per gyro axis from its sums.
void FinishBlock(Block* k) {
  const double n = static_cast<double>(k->e - k->b);
  for (int i = 0; i < 3; ++i) {
    k->mean[i] = k->ref[i] + k->s[i] / n;
    k->sd[i] = n > 1 ? std::sqrt(std::max(0.0, k->s2[i] - k->s[i] * k->s[i] / n) / (n - 1)) : 0.0;
  }
}

double Distance(const Vector3& a, const Vector3& b) {
  return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
}

// Step 2: the rest rate and the steady rotating blocks.
Vector3 MarkSteady(std::vector<Block>* blocks, const RateStepOptions& o) {
  Vector3 rest{};
  for (int i = 0; i < 3; ++i) {
    std::vector<double> means, sds;
    for (const Block& k : *blocks) {
      means.push_back(k.mean[i]);
      if (k.e - k.b >= 2) sds.push_back(k.sd[i]);
    }
    rest[i] = means.empty() ? 0.0 : models::MedianInPlace(means);
    const double typical = sds.empty() ? 0.0 : models::MedianInPlace(sds);
    const double limit = std::max(o.steady_sigma * typical, o.gyro_floor_rad_s);
    for (Block& k : *blocks) {
      if (i == 0) k.steady = k.e - k.b >= 2;
      k.steady = k.steady && k.sd[i] <= limit;
    }
  }
  for (Block& k : *blocks) k.steady = k.steady && Distance(k.mean, rest) >= o.min_rate_rad_s;
  return rest;
}

// Step 3: runs of adjacent steady blocks with one rate (block indices [first, last]).
std::vector<std::vector<std::size_t>> GroupBlocks(const std::vector<Block>& blocks,
                                                  const RateStepOptions& o) {
  std::vector<std::vector<std::size_t>> groups;
  Vector3 sum{};
  double rows = 0;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const Block& k = blocks[i];
    if (!k.steady) continue;
    bool join = !groups.empty() && groups.back().back() + 1 == i && blocks[i - 1].e == k.b;
    if (join) {
      const Vector3 mean = {sum[0] / rows, sum[1] / rows, sum[2] / rows};
      join = Distance(k.mean, mean) <= o.rate_tolerance * std::hypot(mean[0], mean[1], mean[2]);
    }
    if (!join) {
      groups.emplace_back();
      sum = {};
      rows = 0;
    }
    groups.back().push_back(i);
    const double n = static_cast<double>(k.e - k.b);
    for (int a = 0; a < 3; ++a) sum[a] += n * k.mean[a];
    rows += n;
  }
  return groups;
}

double ColumnMean(const std::vector<double>& x, std::size_t b, std::size_t e) {
  double s = 0;
  for (std::size_t r = b; r < e; ++r) s += x[r];
  return s / static_cast<double>(e - b);
}

double WhiteNoise(const std::vector<double>& x, std::size_t b, std::size_t e) {
  std::vector<double> d;
  d.reserve(e - b);
  for (std::size_t r = b + 1; r < e; ++r) d.push_back(x[r] - x[r - 1]);
  return d.empty() ? kNaN : models::MadSigmaInPlace(d) / std::numbers::sqrt2;
}

// Step 4: the statistics of one step over rows [b, e).
RateStep Describe(const ChamberLog& log, std::size_t b, std::size_t e, const Vector3& rest,
                  const RateStepOptions& o) {
  RateStep s;
  s.begin_row = b;
  s.end_row = e;
  s.rows = e - b;
  s.start_s = log.time()[b];
  s.end_s = log.time()[e - 1];
  Vector3 d{}, mean{};
  for (int i = 0; i < 3; ++i) {
    mean[i] = ColumnMean(log[kGyros[i]], b, e);
    s.rate_noise[i] = WhiteNoise(log[kGyros[i]], b, e);
    s.accel_mean[i] = log.Has(kAccels[i]) ? ColumnMean(log[kAccels[i]], b, e) : kNaN;
  }
  // The mean without the spikes (rows with an axis beyond 6 noise sigma of the plain mean).
  Vector3 sum{};
  std::size_t kept = 0;
  for (std::size_t r = b; r < e; ++r) {
    bool spike = false;
    for (int i = 0; i < 3; ++i)
      spike = spike || std::abs(log[kGyros[i]][r] - mean[i]) > 6.0 * s.rate_noise[i];
    if (spike) continue;
    for (int i = 0; i < 3; ++i) sum[i] += log[kGyros[i]][r];
    ++kept;
  }
  s.spikes = s.rows - kept;
  for (int i = 0; i < 3; ++i) {
    s.rate_mean[i] = kept > 0 ? sum[i] / static_cast<double>(kept) : mean[i];
    s.rate_se[i] = s.rate_noise[i] / std::sqrt(static_cast<double>(std::max<std::size_t>(kept, 1)));
    d[i] = s.rate_mean[i] - rest[i];
  }
  s.rate_norm_rad_s = std::hypot(d[0], d[1], d[2]);
  for (int i = 1; i < 3; ++i)
    if (std::abs(d[i]) > std::abs(d[s.axis])) s.axis = i;
  s.sign = d[s.axis] < 0 ? -1 : 1;
  s.axis_angle_deg =
      std::acos(std::clamp(std::abs(d[s.axis]) / s.rate_norm_rad_s, 0.0, 1.0)) * kRadToDeg;
  s.off_axis = s.axis_angle_deg > o.max_axis_angle_deg;
  const std::optional<Column> tc = o.temperature ? o.temperature : log.DefaultTemperature();
  if (tc && log.Has(*tc)) {
    const std::vector<double>& temp = log[*tc];
    s.temp_mean_c = ColumnMean(temp, b, e);
    const auto [lo, hi] = std::minmax_element(temp.begin() + static_cast<std::ptrdiff_t>(b),
                                              temp.begin() + static_cast<std::ptrdiff_t>(e));
    s.temp_min_c = *lo;
    s.temp_max_c = *hi;
  }
  return s;
}

}  // namespace

bool RateStepOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(block_s) && block_s > 0))
    return Fail(why, fmt::format("block_s = {} must be > 0", block_s));
  if (min_block_rows < 2)
    return Fail(why, fmt::format("min_block_rows = {} must be >= 2", min_block_rows));
  if (!(std::isfinite(min_rate_rad_s) && min_rate_rad_s > 0))
    return Fail(why, fmt::format("min_rate_rad_s = {} must be > 0", min_rate_rad_s));
  if (!(std::isfinite(steady_sigma) && steady_sigma > 0))
    return Fail(why, fmt::format("steady_sigma = {} must be > 0", steady_sigma));
  if (!(std::isfinite(gyro_floor_rad_s) && gyro_floor_rad_s >= 0))
    return Fail(why, fmt::format("gyro_floor_rad_s = {} must be >= 0", gyro_floor_rad_s));
  if (!(rate_tolerance > 0 && rate_tolerance < 1))
    return Fail(why, fmt::format("rate_tolerance = {} must be in (0, 1)", rate_tolerance));
  if (!(std::isfinite(min_step_s) && min_step_s >= 0))
    return Fail(why, fmt::format("min_step_s = {} must be >= 0", min_step_s));
  if (!(max_axis_angle_deg > 0 && max_axis_angle_deg < 45))
    return Fail(why, fmt::format("max_axis_angle_deg = {} must be in (0, 45)", max_axis_angle_deg));
  if (temperature && !IsTemperature(*temperature))
    return Fail(why, fmt::format("{} is not a temperature column", ColumnName(*temperature)));
  return true;
}

std::string RateStep::AxisLabel() const {
  return fmt::format("{}{}", sign < 0 ? '-' : '+', "xyz"[axis]);
}

std::string RateStepAnalysis::Summary() const {
  if (steps.empty()) return note.empty() ? "no rate steps" : "no rate steps: " + note;
  std::string list;
  for (std::size_t i = 0; i < steps.size() && i < 8; ++i)
    list += fmt::format("{}{} {:.1f} deg/s", i ? ", " : "", steps[i].AxisLabel(),
                        steps[i].rate_norm_rad_s * kRadToDeg);
  if (steps.size() > 8) list += ", ...";
  return fmt::format(
      "{} rate steps ({}) in {} rows; {} rows trimmed at the steps' ends, {} in steps too short, "
      "{} off-axis steps",
      steps.size(), list, step_rows, trimmed_rows, short_rows, off_axis_steps);
}

// ---------------------------------------------------------------------------------------------
// RateStepStream: step 1 as the rows pass (pass 1), steps 2-3 at its end, step 4 over the steps'
// rows (pass 2, each step's rows held until it ends).

struct RateStepStream::State {
  RateStepOptions o;
  std::size_t rows = 0;
  std::vector<std::size_t> stretch_end;  // the end of each gap-free stretch, in order
  std::array<bool, kNumColumns> has{};
  double period = 0;
  RateStepAnalysis a;
  std::vector<Column> columns;  // what a piece must hold
  // Pass 1 (step 1): blocks within each gap-free stretch, a short tail joined to the block before.
  std::size_t added = 0, stretch = 0, stretch_first_block = 0;
  std::vector<Block> blocks;  // blocks.back() is open during pass 1
  bool joinable = false;      // the open block is short and follows one of its stretch ...
  std::array<double, 3> cont_s{}, cont_s2{};  // ... whose sums run on over its rows
  bool blocks_done = false;
  // Pass 2 (step 4): the steps' rows [b, e), in order.
  std::vector<std::pair<std::size_t, std::size_t>> steps;
  std::size_t stats_added = 0, next_step = 0;
  ChamberLog step_rows;  // the rows of the step at hand, as rows 0..
  bool finished = false;

  void EndStretch();
  void AddBlockRow(const ChamberLog& piece, std::size_t k, std::size_t q);
  void FindSteps();
};

// The stretch ends: its last block, when short, joins the one before (the sums run on over it).
void RateStepStream::State::EndStretch() {
  if (blocks.size() - stretch_first_block >= 2 &&
      blocks.back().e - blocks.back().b < o.min_block_rows) {
    const Block tail = blocks.back();
    blocks.pop_back();
    Block& k = blocks.back();
    k.e = tail.e;
    k.t_last = tail.t_last;
    k.s = cont_s;
    k.s2 = cont_s2;
  }
  joinable = false;
  stretch_first_block = blocks.size();
}

void RateStepStream::State::AddBlockRow(const ChamberLog& piece, std::size_t k, std::size_t q) {
  const double t = piece.time()[k];
  if (stretch < stretch_end.size() && q == stretch_end[stretch]) {
    EndStretch();
    ++stretch;
  }
  const bool first_of_stretch = blocks.size() == stretch_first_block;
  if (first_of_stretch ||
      !(t - blocks.back().t_first < o.block_s || q - blocks.back().b < o.min_block_rows)) {
    joinable = !first_of_stretch;
    if (joinable) {
      cont_s = blocks.back().s;
      cont_s2 = blocks.back().s2;
    }
    Block n;
    n.b = q;
    n.t_first = t;
    for (int i = 0; i < 3; ++i) n.ref[i] = piece[kGyros[i]][k];
    blocks.push_back(n);
  }
  Block& cur = blocks.back();
  const Block* prev = joinable ? &blocks[blocks.size() - 2] : nullptr;
  for (int i = 0; i < 3; ++i) {
    const double x = piece[kGyros[i]][k];
    cur.s[i] += x - cur.ref[i];
    cur.s2[i] += (x - cur.ref[i]) * (x - cur.ref[i]);
    if (prev) {
      cont_s[i] += x - prev->ref[i];
      cont_s2[i] += (x - prev->ref[i]) * (x - prev->ref[i]);
    }
  }
  cur.e = q + 1;
  cur.t_last = t;
  if (cur.e - cur.b >= o.min_block_rows) joinable = false;  // it stays a block of its own
}

// Steps 2 and 3 once every block is made: the steps' rows, the trimmed and short rows.
void RateStepStream::State::FindSteps() {
  if (!blocks.empty()) EndStretch();
  for (Block& k : blocks) FinishBlock(&k);
  a.rest_rate = MarkSteady(&blocks, o);
  for (const std::vector<std::size_t>& g : GroupBlocks(blocks, o)) {
    const std::size_t group_rows = blocks[g.back()].e - blocks[g.front()].b;
    if (g.size() <= 2 * o.trim_blocks) {
      a.trimmed_rows += group_rows;
      continue;
    }
    const Block &first = blocks[g[o.trim_blocks]], &last = blocks[g[g.size() - 1 - o.trim_blocks]];
    a.trimmed_rows += group_rows - (last.e - first.b);
    const double span = last.t_last - first.t_first + period;
    if (span < o.min_step_s) {
      a.short_rows += last.e - first.b;
      continue;
    }
    steps.emplace_back(first.b, last.e);
  }
  blocks_done = true;
}

RateStepStream::RateStepStream(const RateStepOptions& options, std::size_t rows,
                               std::vector<std::size_t> breaks,
                               const std::array<bool, kNumColumns>& has, double median_dt_s)
    : state_(std::make_unique<State>()) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("RateStepOptions: " + why);
  State& st = *state_;
  st.o = options;
  st.rows = rows;
  st.has = has;
  st.period = median_dt_s > 0 ? median_dt_s : 0.0;
  st.a.rows = rows;
  st.a.has_gyros =
      std::all_of(kGyros.begin(), kGyros.end(), [&](Column c) { return has[static_cast<int>(c)]; });
  if (!st.a.has_gyros) {
    st.a.note = "the log does not have the three gyro channels";
    st.a.other_rows = rows;
    st.blocks_done = true;
    return;
  }
  std::sort(breaks.begin(), breaks.end());
  std::size_t begin = 0;
  for (std::size_t end : breaks)
    if (end > begin && end < rows) {
      st.stretch_end.push_back(end);
      begin = end;
    }
  st.columns.push_back(Column::kTime);
  st.columns.insert(st.columns.end(), kGyros.begin(), kGyros.end());
  for (Column c : kAccels)
    if (has[static_cast<int>(c)]) st.columns.push_back(c);
  for (Column c : kTemperatureColumns)
    if (has[static_cast<int>(c)]) st.columns.push_back(c);
  if (rows == 0) st.FindSteps();
}

RateStepStream::~RateStepStream() = default;
RateStepStream::RateStepStream(RateStepStream&&) noexcept = default;
RateStepStream& RateStepStream::operator=(RateStepStream&&) noexcept = default;

std::vector<Column> RateStepStream::Columns() const { return state_->columns; }

namespace {
void CheckPiece(const ChamberLog& piece, std::size_t first_row, std::size_t expected,
                std::size_t rows, const std::vector<Column>& columns) {
  if (first_row != expected || piece.rows() > rows - first_row)
    throw std::logic_error("RateStepStream: rows out of order or past the log's");
  for (Column c : columns)
    if (piece[c].size() != piece.rows())
      throw std::logic_error("RateStepStream: a piece without a needed column");
}
}  // namespace

void RateStepStream::AddBlocks(const ChamberLog& piece, std::size_t first_row) {
  State& st = *state_;
  if (piece.rows() == 0 && first_row == st.added) return;
  if (st.blocks_done) throw std::logic_error("RateStepStream: pass 1 is over");
  CheckPiece(piece, first_row, st.added, st.rows, st.columns);
  for (std::size_t k = 0; k < piece.rows(); ++k) st.AddBlockRow(piece, k, first_row + k);
  st.added += piece.rows();
  if (st.added == st.rows) st.FindSteps();
}

bool RateStepStream::NeedsStatistics() {
  if (!state_->blocks_done) throw std::logic_error("RateStepStream: pass 1 is not over");
  return !state_->steps.empty();
}

void RateStepStream::AddStatistics(const ChamberLog& piece, std::size_t first_row) {
  State& st = *state_;
  if (!st.blocks_done || st.finished)
    throw std::logic_error("RateStepStream: pass 2 out of turn");
  if (piece.rows() == 0 && first_row == st.stats_added) return;
  CheckPiece(piece, first_row, st.stats_added, st.rows, st.columns);
  const std::size_t end = first_row + piece.rows();
  while (st.next_step < st.steps.size()) {
    const auto [b, e] = st.steps[st.next_step];
    if (b >= end) break;
    const std::size_t from = std::max(b, first_row), to = std::min(e, end);
    for (Column c : st.columns) {
      const std::vector<double>& x = piece[c];
      st.step_rows[c].insert(st.step_rows[c].end(), x.begin() + (from - first_row),
                             x.begin() + (to - first_row));
    }
    if (to < e) break;  // the step goes on in the next piece
    RateStep s = Describe(st.step_rows, 0, e - b, st.a.rest_rate, st.o);
    s.begin_row = b;
    s.end_row = e;
    s.id = static_cast<int>(st.a.steps.size());
    st.a.step_rows += s.rows;
    if (s.off_axis) ++st.a.off_axis_steps;
    st.a.steps.push_back(s);
    st.step_rows = ChamberLog{};
    ++st.next_step;
  }
  st.stats_added = end;
}

RateStepAnalysis RateStepStream::Finish() {
  State& st = *state_;
  if (!st.blocks_done || st.next_step != st.steps.size() || st.finished)
    throw std::logic_error("RateStepStream: Finish before the passes are complete");
  st.finished = true;
  RateStepAnalysis a = std::move(st.a);
  if (a.has_gyros) {
    a.other_rows = a.rows - a.step_rows - a.trimmed_rows - a.short_rows;
    if (a.steps.empty()) a.note = "no steady rotation was found";
  }
  return a;
}

RateStepAnalysis FindRateSteps(const ChamberLog& log, const RateStepOptions& o) {
  std::array<bool, kNumColumns> has{};
  for (int c = 0; c < kNumColumns; ++c) has[c] = log.Has(static_cast<Column>(c));
  RateStepStream stream(o, log.rows(), BreakRows(log), has, log.report.median_dt_s);
  if (stream.Columns().empty()) return stream.Finish();
  stream.AddBlocks(log, 0);
  if (stream.NeedsStatistics()) stream.AddStatistics(log, 0);
  return stream.Finish();
}

void AssignCommandedRates(const std::vector<double>& rates_dps, double tolerance,
                          const std::string& source, RateStepAnalysis* analysis) {
  if (rates_dps.empty()) throw InputError(source, "the rate table's rate list is empty");
  for (double r : rates_dps)
    if (!(std::isfinite(r) && r > 0))
      throw InputError(source, fmt::format("a rate-table rate must be > 0 deg/s, not {}", r));
  if (!(tolerance > 0 && tolerance < 1))
    throw std::invalid_argument(fmt::format("rate tolerance {} must be in (0, 1)", tolerance));
  for (RateStep& s : analysis->steps) {
    const double measured = s.rate_norm_rad_s * kRadToDeg;
    const double* best = &rates_dps.front();
    for (const double& r : rates_dps)
      if (std::abs(r - measured) < std::abs(*best - measured)) best = &r;
    if (!(std::abs(*best - measured) <= tolerance * *best))
      throw InputError(
          source,
          fmt::format("rate step {} ({:.1f} .. {:.1f} s, about {}): the measured {:.4g} deg/s "
                      "is not within {:.3g} % of any listed rate-table rate (nearest {:.4g} "
                      "deg/s)",
                      s.id, s.start_s, s.end_s, s.AxisLabel(), measured, 100.0 * tolerance, *best));
    s.commanded_rad_s = *best / kRadToDeg;
  }
}

std::vector<models::GyroRateObservation> GyroRateObservations(const RateStepAnalysis& a,
                                                              double max_temp_span_c,
                                                              double face_angle_deg,
                                                              std::size_t* skipped) {
  std::vector<models::GyroRateObservation> out;
  std::vector<Vector3> faces;  // the first up direction of each face
  std::size_t left_out = 0;
  for (const RateStep& s : a.steps) {
    if (s.off_axis || !std::isfinite(s.commanded_rad_s) || !std::isfinite(s.temp_mean_c) ||
        !(s.temp_max_c - s.temp_min_c <= max_temp_span_c) ||
        !std::all_of(s.rate_se.begin(), s.rate_se.end(), [](double v) { return v > 0; })) {
      ++left_out;
      continue;
    }
    models::GyroRateObservation o;
    o.temp_c = s.temp_mean_c;
    o.rate_rad_s = {s.rate_mean[0], s.rate_mean[1], s.rate_mean[2]};
    o.rate_se_rad_s = {s.rate_se[0], s.rate_se[1], s.rate_se[2]};
    o.true_rate_rad_s[s.axis] = s.sign * s.commanded_rad_s;
    o.id = s.id;
    const bool up_known = std::all_of(s.accel_mean.begin(), s.accel_mean.end(),
                                      [](double v) { return std::isfinite(v); });
    if (up_known) {
      std::size_t f = 0;
      while (f < faces.size() && AngleDeg(faces[f], s.accel_mean) > face_angle_deg) ++f;
      if (f == faces.size()) faces.push_back(s.accel_mean);
      o.face = static_cast<int>(f);
    }
    out.push_back(o);
  }
  if (skipped) *skipped = left_out;
  return out;
}

nlohmann::json RateStepsToJson(const RateStepAnalysis& a, const RateStepOptions& o) {
  using nlohmann::json;
  auto vec = [](const Vector3& v) {
    json j = json::array();
    for (double x : v) j.push_back(std::isfinite(x) ? json(x) : json(nullptr));
    return j;
  };
  auto num = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  json steps = json::array();
  for (const RateStep& s : a.steps)
    steps.push_back({{"id", s.id},
                     {"begin_row", s.begin_row},
                     {"end_row", s.end_row},
                     {"rows", s.rows},
                     {"start_s", s.start_s},
                     {"end_s", s.end_s},
                     {"axis", s.AxisLabel()},
                     {"axis_angle_deg", s.axis_angle_deg},
                     {"off_axis", s.off_axis},
                     {"rate_mean_rad_s", vec(s.rate_mean)},
                     {"rate_noise_rad_s", vec(s.rate_noise)},
                     {"rate_se_rad_s", vec(s.rate_se)},
                     {"rate_norm_rad_s", s.rate_norm_rad_s},
                     {"commanded_rad_s", num(s.commanded_rad_s)},
                     {"spikes", s.spikes},
                     {"accel_mean_m_s2", vec(s.accel_mean)},
                     {"temp_mean_c", num(s.temp_mean_c)},
                     {"temp_min_c", num(s.temp_min_c)},
                     {"temp_max_c", num(s.temp_max_c)}});
  return {{"has_gyros", a.has_gyros},
          {"note", a.note},
          {"rest_rate_rad_s", vec(a.rest_rate)},
          {"rows", a.rows},
          {"step_rows", a.step_rows},
          {"trimmed_rows", a.trimmed_rows},
          {"short_rows", a.short_rows},
          {"other_rows", a.other_rows},
          {"off_axis_steps", a.off_axis_steps},
          {"options",
           {{"block_s", o.block_s},
            {"min_block_rows", o.min_block_rows},
            {"min_rate_rad_s", o.min_rate_rad_s},
            {"steady_sigma", o.steady_sigma},
            {"gyro_floor_rad_s", o.gyro_floor_rad_s},
            {"rate_tolerance", o.rate_tolerance},
            {"trim_blocks", o.trim_blocks},
            {"min_step_s", o.min_step_s},
            {"max_axis_angle_deg", o.max_axis_angle_deg}}},
          {"steps", steps}};
}

}  // namespace thermocal::chamber
