// Static positions and orientation changes of a chamber log (see positions.h for the method).
#include "chamber/positions.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <memory>
#include <stdexcept>

#include "chamber/derivative.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::chamber {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kMaxNoiseDifferences = 100000;  // first differences per noise estimate

bool Fail(std::string* why, std::string msg) {
  if (why) *why = std::move(msg);
  return false;
}

double Norm(const Vector3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

Vector3 Unit(const Vector3& v) {
  const double n = Norm(v);
  if (!(n > 0)) return {0, 0, 0};
  return {v[0] / n, v[1] / n, v[2] / n};
}

double Median(std::vector<double>& v) { return models::MedianInPlace(v); }

/// Count, mean and sum of squared deviations; combined across blocks by Chan's formula.
struct Moments {
  double n = 0, mean = 0, m2 = 0;
  void Merge(const Moments& o) {
    if (o.n == 0) return;
    const double n_all = n + o.n, d = o.mean - mean;
    mean += d * o.n / n_all;
    m2 += o.m2 + d * d * n * o.n / n_all;
    n = n_all;
  }
  double Sd() const { return n > 1 ? std::sqrt(m2 / (n - 1)) : 0.0; }
};

// The channels the static test looks at: accel x, y, z first, then the gyro axes present.
struct Channels {
  std::vector<Column> x;
  std::vector<double> floor;
  int gyro[3] = {-1, -1, -1};  // index into x of gyro x, y, z, or -1
};

Channels ChannelsOf(const std::array<bool, kNumColumns>& has, const PositionOptions& o) {
  Channels c;
  for (Column a : {Column::kAccelX, Column::kAccelY, Column::kAccelZ}) {
    c.x.push_back(a);
    c.floor.push_back(o.accel_floor_m_s2);
  }
  const Column gyros[3] = {Column::kGyroX, Column::kGyroY, Column::kGyroZ};
  for (int i = 0; i < 3; ++i)
    if (has[static_cast<int>(gyros[i])]) {
      c.gyro[i] = static_cast<int>(c.x.size());
      c.x.push_back(gyros[i]);
      c.floor.push_back(o.gyro_floor_rad_s);
    }
  return c;
}

struct Block {
  std::size_t b = 0, e = 0;        // rows [b, e)
  double t_first = 0, t_last = 0;  // times of rows b and e - 1
  std::vector<Moments> m;          // per channel
  bool is_static = false;
};

// A block being summed, row by row in order: per channel the sums about its first sample (no
// cancellation for a block's few hundred samples, no division per sample).
struct BlockSums {
  std::size_t b = 0, e = 0;
  double t_first = 0, t_last = 0;
  std::vector<double> ref, s, s2;

  void Start(std::size_t row, double t, std::size_t channels) {
    b = e = row;
    t_first = t;
    ref.assign(channels, 0.0);
    s.assign(channels, 0.0);
    s2.assign(channels, 0.0);
  }
  // Row e (the next), its time and per channel value v[c][i].
  void Add(double t, const std::vector<const double*>& v, std::size_t i) {
    for (std::size_t c = 0; c < v.size(); ++c) {
      if (e == b) ref[c] = v[c][i];
      const double d = v[c][i] - ref[c];
      s[c] += d;
      s2[c] += d * d;
    }
    t_last = t;
    ++e;
  }
  std::size_t Rows() const { return e - b; }
  Block Close() const {
    Block k;
    k.b = b;
    k.e = e;
    k.t_first = t_first;
    k.t_last = t_last;
    const double n = static_cast<double>(e - b);
    for (std::size_t c = 0; c < s.size(); ++c) {
      Moments m;
      m.n = n;
      m.mean = ref[c] + s[c] / n;
      m.m2 = std::max(0.0, s2[c] - s[c] * s[c] / n);
      k.m.push_back(m);
    }
    return k;
  }
};

// Step 2: static blocks.
void MarkStatic(std::vector<Block>* blocks, const Channels& ch, const PositionOptions& o) {
  for (std::size_t c = 0; c < ch.x.size(); ++c) {
    std::vector<double> sds;
    for (const Block& k : *blocks)
      if (k.e - k.b >= 2) sds.push_back(k.m[c].Sd());
    const double typical = sds.empty() ? 0.0 : Median(sds);
    const double limit = std::max(o.static_sigma * typical, ch.floor[c]);
    for (Block& k : *blocks) {
      if (c == 0) k.is_static = k.e - k.b >= 2;
      k.is_static = k.is_static && k.m[c].Sd() <= limit;
    }
  }
  // A steady rotation (a rate-table spin) is quiet but not still: a gyro mean further than
  // max_static_rate_rad_s from the typical block's (the offset at rest) is not static.
  for (const int g : ch.gyro) {
    if (g < 0) continue;
    const auto c = static_cast<std::size_t>(g);
    std::vector<double> means;
    for (const Block& k : *blocks)
      if (k.e > k.b) means.push_back(k.m[c].mean);
    const double rest = means.empty() ? 0.0 : Median(means);
    for (Block& k : *blocks)
      k.is_static = k.is_static && std::abs(k.m[c].mean - rest) <= o.max_static_rate_rad_s;
  }
}

Vector3 AccelOf(const Block& k) { return {k.m[0].mean, k.m[1].mean, k.m[2].mean}; }

struct Group {
  std::vector<std::size_t> blocks;  // static blocks, in time order
  Vector3 sum{};                    // row-weighted sum of the block means
  std::size_t rows = 0;
  Vector3 Direction() const { return Unit(sum); }
  void Add(const Block& k, std::size_t index) {
    const double n = static_cast<double>(k.e - k.b);
    const Vector3 a = AccelOf(k);
    for (int i = 0; i < 3; ++i) sum[i] += n * a[i];
    rows += k.e - k.b;
    blocks.push_back(index);
  }
  void Merge(const Group& g) {
    for (int i = 0; i < 3; ++i) sum[i] += g.sum[i];
    rows += g.rows;
    blocks.insert(blocks.end(), g.blocks.begin(), g.blocks.end());
  }
};

// Step 3: groups of static blocks with one gravity direction; short groups dropped (their rows
// returned in *unsettled), neighbours with one direction merged.
std::vector<Group> GroupBlocks(const std::vector<Block>& blocks, double period_s,
                               const PositionOptions& o, std::size_t* unsettled) {
  std::vector<Group> raw;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    if (!blocks[i].is_static) continue;
    if (raw.empty() || AngleDeg(AccelOf(blocks[i]), raw.back().Direction()) > o.angle_threshold_deg)
      raw.emplace_back();
    raw.back().Add(blocks[i], i);
  }
  std::vector<Group> kept;
  *unsettled = 0;
  for (Group& g : raw) {
    if (static_cast<double>(g.rows) * period_s < o.min_position_s) {
      *unsettled += g.rows;
      continue;
    }
    if (!kept.empty() && AngleDeg(g.Direction(), kept.back().Direction()) <= o.angle_threshold_deg)
      kept.back().Merge(g);
    else
      kept.push_back(std::move(g));
  }
  return kept;
}

std::string FormatDirection(const Vector3& d) {
  return fmt::format("({:.3f}, {:.3f}, {:.3f})", d[0], d[1], d[2]);
}


// A position's white noise and temperature, summed over its static rows in pass 2 (positions.h:
// white noise from first differences of consecutive static rows, MAD sigma / sqrt 2, at most
// kMaxNoiseDifferences of them evenly spread; temperature mean, range and least-squares slope,
// sums about the first static row's time and temperature).
struct PositionSums {
  std::size_t stride = 1, q = 0, seen = 0;  // q: the next difference to take, counted over it
  std::vector<std::vector<double>> d;       // per channel
  bool started = false;
  double t0 = 0, y0 = 0, n = 0, st = 0, sy = 0, stt = 0, sty = 0;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
};

}  // namespace

struct PositionStream::State {
  PositionOptions o;
  std::size_t rows = 0;
  std::vector<std::size_t> breaks;
  std::size_t next_break = 0;
  Channels ch;
  std::optional<Column> temp;  // of the per-position temperature and dT/dt
  PositionAnalysis a;
  bool active = false;  // rows are looked at (an accelerometer triad and enough rows)

  // Pass 1.
  std::size_t added = 0;
  std::size_t dt_stride = 1;
  double prev_t = 0;
  std::vector<double> dt;
  BlockSums cur, ext;  // ext: the stretch's last closed block with cur's rows, while cur is short
  bool cur_open = false, ext_valid = false;
  std::vector<Block> blocks;
  bool blocks_done = false;

  // Pass 2.
  std::vector<Group> groups;
  std::size_t stat_added = 0, gi = 0, bj = 0;
  PositionSums ps;
  std::vector<double> prev;  // per channel: the last row of the previous piece

  std::vector<const double*> Values(const ChamberLog& piece, std::size_t first_row,
                                    std::size_t expected, const char* pass) const;
  void EndStretch();
  void EndBlocks();
  void StartPosition();
  void AddPositionRows(const std::vector<const double*>& x, const double* t, const double* y,
                       std::size_t f, std::size_t lo, std::size_t hi, std::size_t b);
  void EndPosition();
};

std::vector<const double*> PositionStream::State::Values(const ChamberLog& piece,
                                                         std::size_t first_row,
                                                         std::size_t expected,
                                                         const char* pass) const {
  if (first_row != expected || first_row + piece.rows() > rows)
    throw std::logic_error(fmt::format("PositionStream::{}: rows from {} ({} rows), expected {} of {}",
                                       pass, first_row, piece.rows(), expected, rows));
  std::vector<const double*> x;
  for (const Column c : ch.x) {
    if (piece[c].size() != piece.rows())
      throw std::logic_error(fmt::format("PositionStream::{}: the piece lacks {}", pass,
                                         ColumnName(c)));
    x.push_back(piece[c].data());
  }
  if (temp && piece[*temp].size() != piece.rows())
    throw std::logic_error(
        fmt::format("PositionStream::{}: the piece lacks {}", pass, ColumnName(*temp)));
  return x;
}

// Step 1's end of a gap-free stretch: its last block closed; a short tail (fewer than
// min_block_rows rows) joins the block before it, summed on from that block's first sample.
void PositionStream::State::EndStretch() {
  if (!cur_open) return;
  if (ext_valid) {
    blocks.back() = ext.Close();
  } else {
    blocks.push_back(cur.Close());
  }
  cur_open = ext_valid = false;
}

void PositionStream::State::EndBlocks() {
  if (blocks_done) return;
  if (active && added != rows)
    throw std::logic_error(
        fmt::format("PositionStream: {} rows of {} added before the positions", added, rows));
  blocks_done = true;
  if (!active) return;
  EndStretch();
  a.sample_period_s = Median(dt);
  MarkStatic(&blocks, ch, o);
  for (const Block& k : blocks)
    if (!k.is_static) a.moving_rows += k.e - k.b;
  groups = GroupBlocks(blocks, a.sample_period_s, o, &a.unsettled_rows);
  prev.assign(ch.x.size(), 0.0);
  if (!groups.empty()) StartPosition();
}

void PositionStream::State::StartPosition() {
  ps = PositionSums{};
  const Group& g = groups[gi];
  std::size_t pairs = 0;
  for (std::size_t bi : g.blocks) pairs += blocks[bi].e - blocks[bi].b - 1;
  ps.stride = std::max<std::size_t>(1, (pairs + kMaxNoiseDifferences - 1) / kMaxNoiseDifferences);
  ps.d.resize(ch.x.size());
  for (auto& d : ps.d) d.reserve(std::min(pairs, kMaxNoiseDifferences) + 1);
}

// Rows [lo, hi) of the position's static block that begins at row b; the piece begins at row f.
void PositionStream::State::AddPositionRows(const std::vector<const double*>& x, const double* t,
                                            const double* y, std::size_t f, std::size_t lo,
                                            std::size_t hi, std::size_t b) {
  if (y && !ps.started) {
    ps.t0 = t[lo - f];
    ps.y0 = y[lo - f];
  }
  ps.started = true;
  if (y)
    for (std::size_t r = lo; r < hi; ++r) {
      const double u = t[r - f] - ps.t0, v = y[r - f] - ps.y0;
      ps.n += 1;
      ps.st += u;
      ps.sy += v;
      ps.stt += u * u;
      ps.sty += u * v;
      ps.lo = std::min(ps.lo, y[r - f]);
      ps.hi = std::max(ps.hi, y[r - f]);
    }
  // The differences x[r] - x[r - 1] for r in (b, e): the k-th of the position is r = b + 1 + k -
  // seen; those taken are k = q, q + stride, ...
  // q is never behind the difference at row max(lo, b + 1): the loop below leaves it at or past
  // the difference at row hi.
  if (std::max(lo, b + 1) >= hi) return;
  std::size_t k = ps.q;
  for (; k < ps.seen + (hi - b - 1); k += ps.stride) {
    const std::size_t r = b + 1 + (k - ps.seen);
    for (std::size_t c = 0; c < x.size(); ++c) {
      const double before = r - 1 >= f ? x[c][r - 1 - f] : prev[c];
      ps.d[c].push_back(x[c][r - f] - before);
    }
  }
  ps.q = k;
}

void PositionStream::State::EndPosition() {
  const Group& g = groups[gi];
  Position p;
  const Block& first = blocks[g.blocks.front()];
  const Block& last = blocks[g.blocks.back()];
  p.begin_row = first.b;
  p.end_row = last.e;
  p.rows = g.rows;
  p.start_s = first.t_first;
  p.end_s = last.t_last;
  p.static_s = static_cast<double>(g.rows) * a.sample_period_s;
  std::vector<double> mean(ch.x.size()), sd(ch.x.size()), noise(ch.x.size());
  for (std::size_t c = 0; c < ch.x.size(); ++c) {
    Moments m;
    for (std::size_t bi : g.blocks) m.Merge(blocks[bi].m[c]);
    mean[c] = m.mean;
    sd[c] = m.Sd();
    noise[c] = ps.d[c].empty() ? kNaN : models::MadSigmaInPlace(ps.d[c]) / std::numbers::sqrt2;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    p.accel_mean[i] = mean[i];
    p.accel_sigma[i] = sd[i];
    p.accel_noise[i] = noise[i];
    p.gyro_mean[i] = p.gyro_sigma[i] = p.gyro_noise[i] = kNaN;
    if (ch.gyro[i] >= 0) {
      const auto c = static_cast<std::size_t>(ch.gyro[i]);
      p.gyro_mean[i] = mean[c];
      p.gyro_sigma[i] = sd[c];
      p.gyro_noise[i] = noise[c];
    }
  }
  p.accel_norm_m_s2 = Norm(p.accel_mean);
  p.gravity_direction = Unit(p.accel_mean);
  if (temp) {
    p.temp_min_c = ps.lo;
    p.temp_max_c = ps.hi;
    p.temp_mean_c = ps.y0 + ps.sy / ps.n;
    const double ctt = ps.stt - ps.st * ps.st / ps.n, cty = ps.sty - ps.st * ps.sy / ps.n;
    p.dtdt_c_per_s = ctt > 0 ? cty / ctt : 0.0;
  }
  p.id = static_cast<int>(a.positions.size());
  if (p.id > 0)
    p.angle_from_previous_deg = AngleDeg(p.gravity_direction, a.positions.back().gravity_direction);
  a.static_rows += p.rows;
  a.positions.push_back(std::move(p));
  ++gi;
  bj = 0;
  if (gi < groups.size()) StartPosition();
}

PositionStream::PositionStream(const PositionOptions& options, std::size_t rows,
                               std::vector<std::size_t> breaks,
                               const std::array<bool, kNumColumns>& has)
    : state_(std::make_unique<State>()) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("PositionOptions: " + why);
  State& s = *state_;
  s.o = options;
  s.rows = rows;
  s.breaks = std::move(breaks);
  std::sort(s.breaks.begin(), s.breaks.end());
  s.a.rows = rows;
  const auto present = [&](Column c) { return has[static_cast<int>(c)]; };
  if (!present(Column::kAccelX) || !present(Column::kAccelY) || !present(Column::kAccelZ)) {
    s.a.note =
        "no full accelerometer triad (accel_x, accel_y, accel_z): orientation changes "
        "cannot be detected";
    return;
  }
  s.a.has_accelerometer = true;
  if (rows < 2 * options.min_block_rows) {
    s.a.note = fmt::format("{} rows are too few to find static positions", rows);
    s.a.moving_rows = rows;
    return;
  }
  s.active = true;
  s.ch = ChannelsOf(has, options);
  // The median time step from at most kMaxNoiseDifferences steps evenly spread: rows 1, 1 +
  // stride, ...
  s.dt_stride = std::max<std::size_t>(1, rows / kMaxNoiseDifferences);
  if (options.temperature) {
    if (present(*options.temperature)) s.temp = options.temperature;
  } else {
    for (Column c : kTemperatureColumns)
      if (present(c)) {
        s.temp = c;
        break;
      }
  }
}

PositionStream::~PositionStream() = default;
PositionStream::PositionStream(PositionStream&&) noexcept = default;
PositionStream& PositionStream::operator=(PositionStream&&) noexcept = default;

std::vector<Column> PositionStream::Columns() const {
  const State& s = *state_;
  if (!s.active) return {};
  std::vector<Column> c = {Column::kTime};
  c.insert(c.end(), s.ch.x.begin(), s.ch.x.end());
  if (s.temp) c.push_back(*s.temp);
  return c;
}

void PositionStream::AddBlocks(const ChamberLog& piece, std::size_t first_row) {
  State& s = *state_;
  if (s.blocks_done) throw std::logic_error("PositionStream::AddBlocks after pass 1 ended");
  if (!s.active) {  // nothing to look at; the rows are counted
    if (first_row != s.added || first_row + piece.rows() > s.rows)
      throw std::logic_error("PositionStream::AddBlocks: rows out of order");
    s.added += piece.rows();
    return;
  }
  const std::vector<const double*> x = s.Values(piece, first_row, s.added, "AddBlocks");
  if (piece.time().size() != piece.rows())
    throw std::logic_error("PositionStream::AddBlocks: the piece lacks time");
  const double* t = piece.time().data();
  const std::size_t n = piece.rows(), min_rows = s.o.min_block_rows;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t r = first_row + i;
    if (r >= 1 && (r - 1) % s.dt_stride == 0) s.dt.push_back(t[i] - (i > 0 ? t[i - 1] : s.prev_t));
    for (; s.next_break < s.breaks.size() && s.breaks[s.next_break] <= r; ++s.next_break)
      if (s.breaks[s.next_break] == r) s.EndStretch();
    if (!s.cur_open) {
      s.cur.Start(r, t[i], x.size());
      s.cur_open = true;
    } else if (!(t[i] - s.cur.t_first < s.o.block_s || r - s.cur.b < min_rows)) {
      s.blocks.push_back(s.cur.Close());
      s.ext = s.cur;
      s.ext_valid = true;
      s.cur.Start(r, t[i], x.size());
    }
    s.cur.Add(t[i], x, i);
    if (s.ext_valid) {
      if (s.cur.Rows() < min_rows)
        s.ext.Add(t[i], x, i);
      else
        s.ext_valid = false;
    }
  }
  if (n > 0) s.prev_t = t[n - 1];
  s.added += n;
}

bool PositionStream::NeedsStatistics() {
  state_->EndBlocks();
  return !state_->groups.empty();
}

void PositionStream::AddStatistics(const ChamberLog& piece, std::size_t first_row) {
  State& s = *state_;
  if (!s.blocks_done) throw std::logic_error("PositionStream::AddStatistics before pass 1 ended");
  if (s.groups.empty()) return;
  const std::vector<const double*> x = s.Values(piece, first_row, s.stat_added, "AddStatistics");
  const double* t = piece.time().data();
  const double* y = s.temp ? piece[*s.temp].data() : nullptr;
  const std::size_t f = first_row, n = piece.rows();
  while (s.gi < s.groups.size()) {
    const Block& k = s.blocks[s.groups[s.gi].blocks[s.bj]];
    if (k.b >= f + n) break;
    const std::size_t lo = std::max(k.b, f), hi = std::min(k.e, f + n);
    if (lo < hi) s.AddPositionRows(x, t, y, f, lo, hi, k.b);
    if (hi < k.e) break;  // the block goes on in the next piece
    s.ps.seen += k.e - k.b - 1;
    if (++s.bj == s.groups[s.gi].blocks.size()) s.EndPosition();
  }
  if (n > 0)
    for (std::size_t c = 0; c < x.size(); ++c) s.prev[c] = x[c][n - 1];
  s.stat_added += n;
}

PositionAnalysis PositionStream::Finish() {
  State& s = *state_;
  s.EndBlocks();
  if (s.gi < s.groups.size())
    throw std::logic_error(fmt::format("PositionStream::Finish: {} of {} positions summed", s.gi,
                                       s.groups.size()));
  PositionAnalysis a = std::move(s.a);
  if (!s.active) return a;
  if (a.positions.empty()) a.note = "no static interval of the unit was found";
  a.orientations = GroupOrientations({&a}, s.o.angle_threshold_deg);
  for (const Orientation& orient : a.orientations) {
    for (const auto& [li, pid] : orient.positions)
      a.positions[static_cast<std::size_t>(pid)].orientation = orient.id;
    if (a.dominant < 0 || orient.rows > a.orientations[static_cast<std::size_t>(a.dominant)].rows)
      a.dominant = orient.id;
  }
  return a;
}

PositionAnalysis FindPositions(const ChamberLog& log, const PositionOptions& o) {
  std::array<bool, kNumColumns> has{};
  for (int i = 0; i < kNumColumns; ++i) has[i] = log.Has(static_cast<Column>(i));
  PositionStream s(o, log.rows(), BreakRows(log), has);
  s.AddBlocks(log, 0);
  if (s.NeedsStatistics()) s.AddStatistics(log, 0);
  return s.Finish();
}

bool PositionOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(block_s) && block_s > 0))
    return Fail(why, fmt::format("block_s = {} must be > 0", block_s));
  if (min_block_rows < 2)
    return Fail(why, fmt::format("min_block_rows = {} must be >= 2", min_block_rows));
  if (!(std::isfinite(static_sigma) && static_sigma > 0))
    return Fail(why, fmt::format("static_sigma = {} must be > 0", static_sigma));
  if (!(std::isfinite(accel_floor_m_s2) && accel_floor_m_s2 >= 0))
    return Fail(why, fmt::format("accel_floor_m_s2 = {} must be >= 0", accel_floor_m_s2));
  if (!(std::isfinite(gyro_floor_rad_s) && gyro_floor_rad_s >= 0))
    return Fail(why, fmt::format("gyro_floor_rad_s = {} must be >= 0", gyro_floor_rad_s));
  if (!(max_static_rate_rad_s > 0))
    return Fail(why, fmt::format("max_static_rate_rad_s = {} must be > 0", max_static_rate_rad_s));
  if (!(angle_threshold_deg > 0 && angle_threshold_deg < 90))
    return Fail(why,
                fmt::format("angle_threshold_deg = {} must be in (0, 90)", angle_threshold_deg));
  if (!(std::isfinite(min_position_s) && min_position_s >= 0))
    return Fail(why, fmt::format("min_position_s = {} must be >= 0", min_position_s));
  if (temperature && !IsTemperature(*temperature))
    return Fail(why, fmt::format("{} is not a temperature column", ColumnName(*temperature)));
  return true;
}

double AngleDeg(const Vector3& a, const Vector3& b) {
  const double na = Norm(a), nb = Norm(b);
  if (!(na > 0 && nb > 0)) return 0.0;
  const double c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb);
  // Near 0 and 180 deg acos loses digits; atan2 of |a x b| and a.b keeps them.
  const Vector3 x = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]};
  return std::atan2(Norm(x) / (na * nb), c) * 180.0 / std::numbers::pi;
}

std::string Orientation::Label() const {
  static const char* kAxes[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i)
    for (double s : {1.0, -1.0}) {
      Vector3 axis{0, 0, 0};
      axis[i] = s;
      if (AngleDeg(gravity_direction, axis) <= 5.0)
        return fmt::format("{}{} up", s > 0 ? "+" : "-", kAxes[i]);
    }
  return FormatDirection(gravity_direction) + " up";
}

std::vector<Orientation> GroupOrientations(const std::vector<const PositionAnalysis*>& logs,
                                           double angle_threshold_deg) {
  std::vector<Orientation> out;
  std::vector<Vector3> sums;
  for (std::size_t li = 0; li < logs.size(); ++li)
    for (const Position& p : logs[li]->positions) {
      int best = -1;
      double best_angle = angle_threshold_deg;
      for (std::size_t k = 0; k < out.size(); ++k) {
        const double a = AngleDeg(p.gravity_direction, sums[k]);
        if (a <= best_angle) {
          best = static_cast<int>(k);
          best_angle = a;
        }
      }
      if (best < 0) {
        best = static_cast<int>(out.size());
        out.emplace_back();
        out.back().id = best;
        sums.push_back({0, 0, 0});
      }
      Orientation& o = out[static_cast<std::size_t>(best)];
      o.positions.emplace_back(li, p.id);
      o.rows += p.rows;
      o.static_s += p.static_s;
      for (int i = 0; i < 3; ++i)
        sums[static_cast<std::size_t>(best)][i] +=
            static_cast<double>(p.rows) * p.gravity_direction[i];
    }
  for (std::size_t k = 0; k < out.size(); ++k) out[k].gravity_direction = Unit(sums[k]);
  return out;
}


std::string PositionAnalysis::Summary() const {
  if (!has_accelerometer || positions.empty()) return note;
  std::string labels, angles;
  for (const Orientation& o : orientations) labels += (labels.empty() ? "" : ", ") + o.Label();
  for (const Position& p : positions)
    if (p.id > 0)
      angles += fmt::format("{}{:.1f}", angles.empty() ? "" : ", ", p.angle_from_previous_deg);
  std::string s = fmt::format("{} position{} in {} orientation{} ({})", positions.size(),
                              positions.size() == 1 ? "" : "s", orientations.size(),
                              orientations.size() == 1 ? "" : "s", labels);
  if (!angles.empty())
    s += fmt::format("; the gravity direction turns by {} deg between consecutive positions",
                     angles);
  return s;
}

nlohmann::json PositionsToJson(const PositionAnalysis& a, const PositionOptions& o) {
  using nlohmann::json;
  auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  auto vec = [&](const Vector3& v) { return json::array({num(v[0]), num(v[1]), num(v[2])}); };
  json positions = json::array();
  for (const Position& p : a.positions)
    positions.push_back({{"id", p.id},
                         {"orientation", p.orientation},
                         {"begin_row", p.begin_row},
                         {"end_row", p.end_row},
                         {"rows", p.rows},
                         {"start_s", p.start_s},
                         {"end_s", p.end_s},
                         {"static_s", p.static_s},
                         {"accel_mean_m_s2", vec(p.accel_mean)},
                         {"accel_sigma_m_s2", vec(p.accel_sigma)},
                         {"accel_noise_m_s2", vec(p.accel_noise)},
                         {"gyro_mean_rad_s", vec(p.gyro_mean)},
                         {"gyro_sigma_rad_s", vec(p.gyro_sigma)},
                         {"gyro_noise_rad_s", vec(p.gyro_noise)},
                         {"gravity_direction", vec(p.gravity_direction)},
                         {"accel_norm_m_s2", p.accel_norm_m_s2},
                         {"temp_mean_c", num(p.temp_mean_c)},
                         {"temp_min_c", num(p.temp_min_c)},
                         {"temp_max_c", num(p.temp_max_c)},
                         {"dtdt_c_per_min", num(60.0 * p.dtdt_c_per_s)},
                         {"angle_from_previous_deg", num(p.angle_from_previous_deg)}});
  json orientations = json::array();
  const Vector3 dom = a.dominant >= 0
                          ? a.orientations[static_cast<std::size_t>(a.dominant)].gravity_direction
                          : Vector3{0, 0, 0};
  for (const Orientation& x : a.orientations) {
    json ids = json::array();
    for (const auto& [li, pid] : x.positions) ids.push_back(pid);
    orientations.push_back({{"id", x.id},
                            {"label", x.Label()},
                            {"gravity_direction", vec(x.gravity_direction)},
                            {"positions", ids},
                            {"rows", x.rows},
                            {"static_s", x.static_s},
                            {"angle_from_dominant_deg", AngleDeg(x.gravity_direction, dom)}});
  }
  return {{"has_accelerometer", a.has_accelerometer},
          {"note", a.note},
          {"summary", a.Summary()},
          {"changes_orientation", a.ChangesOrientation()},
          {"rows", a.rows},
          {"static_rows", a.static_rows},
          {"unsettled_rows", a.unsettled_rows},
          {"moving_rows", a.moving_rows},
          {"dominant_orientation", a.dominant >= 0 ? json(a.dominant) : json(nullptr)},
          {"options",
           {{"block_s", o.block_s},
            {"min_block_rows", o.min_block_rows},
            {"static_sigma", o.static_sigma},
            {"accel_floor_m_s2", o.accel_floor_m_s2},
            {"gyro_floor_rad_s", o.gyro_floor_rad_s},
            {"angle_threshold_deg", o.angle_threshold_deg},
            {"min_position_s", o.min_position_s}}},
          {"positions", positions},
          {"orientations", orientations}};
}

std::vector<models::TriadObservation> TriadObservations(const PositionAnalysis& a,
                                                        double max_temp_span_c,
                                                        std::size_t* skipped) {
  std::vector<models::TriadObservation> out;
  std::size_t left_out = 0;
  for (const Position& p : a.positions) {
    const Eigen::Vector3d mean(p.accel_mean[0], p.accel_mean[1], p.accel_mean[2]);
    const Eigen::Vector3d noise(p.accel_noise[0], p.accel_noise[1], p.accel_noise[2]);
    models::TriadObservation o;
    o.accel_m_s2 = mean;
    o.temp_c = p.temp_mean_c;
    o.id = p.id;
    o.sigma_m_s2 = mean.norm() > 0.0 ? models::TriadSigma(noise, mean, p.rows) : 0.0;
    const bool settled = p.temp_max_c - p.temp_min_c <= max_temp_span_c;
    if (!settled || !std::isfinite(o.temp_c) || !(o.sigma_m_s2 > 0.0) || !mean.allFinite()) {
      ++left_out;
      continue;
    }
    out.push_back(o);
  }
  if (skipped) *skipped = left_out;
  return out;
}

}  // namespace thermocal::chamber
