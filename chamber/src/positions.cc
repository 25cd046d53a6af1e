// Static positions and orientation changes of a chamber log (see positions.h for the method).
#include "chamber/positions.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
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
  /// From the samples x[b..e): sums about the first sample (no cancellation for a block's few
  /// hundred samples, no division per sample).
  static Moments Of(const std::vector<double>& x, std::size_t b, std::size_t e) {
    Moments m;
    if (e <= b) return m;
    const double ref = x[b];
    double s = 0, s2 = 0;
    for (std::size_t r = b; r < e; ++r) {
      const double d = x[r] - ref;
      s += d;
      s2 += d * d;
    }
    m.n = static_cast<double>(e - b);
    m.mean = ref + s / m.n;
    m.m2 = std::max(0.0, s2 - s * s / m.n);
    return m;
  }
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
  std::vector<const std::vector<double>*> x;
  std::vector<double> floor;
  int gyro[3] = {-1, -1, -1};  // index into x of gyro x, y, z, or -1
};

Channels ChannelsOf(const ChamberLog& log, const PositionOptions& o) {
  Channels c;
  for (Column a : {Column::kAccelX, Column::kAccelY, Column::kAccelZ}) {
    c.x.push_back(&log[a]);
    c.floor.push_back(o.accel_floor_m_s2);
  }
  const Column gyros[3] = {Column::kGyroX, Column::kGyroY, Column::kGyroZ};
  for (int i = 0; i < 3; ++i)
    if (log.Has(gyros[i])) {
      c.gyro[i] = static_cast<int>(c.x.size());
      c.x.push_back(&log[gyros[i]]);
      c.floor.push_back(o.gyro_floor_rad_s);
    }
  return c;
}

struct Block {
  std::size_t b = 0, e = 0;  // rows [b, e)
  std::vector<Moments> m;    // per channel
  bool is_static = false;
};

// Step 1: blocks of block_s (and min_block_rows) within each gap-free stretch.
std::vector<Block> MakeBlocks(const ChamberLog& log, const Channels& ch, const PositionOptions& o) {
  const std::vector<double>& t = log.time();
  std::vector<std::size_t> breaks = BreakRows(log);
  breaks.push_back(log.rows());
  std::vector<Block> blocks;
  std::size_t stretch_begin = 0;
  for (std::size_t stretch_end : breaks) {
    if (stretch_end <= stretch_begin) continue;
    const std::size_t first_block = blocks.size();
    for (std::size_t r = stretch_begin; r < stretch_end;) {
      Block k;
      k.b = r;
      while (r < stretch_end && (t[r] - t[k.b] < o.block_s || r - k.b < o.min_block_rows)) ++r;
      k.e = r;
      blocks.push_back(std::move(k));
    }
    if (blocks.size() - first_block >= 2 && blocks.back().e - blocks.back().b < o.min_block_rows) {
      const std::size_t tail_end = blocks.back().e;
      blocks.pop_back();
      blocks.back().e = tail_end;
    }
    stretch_begin = stretch_end;
  }
  for (Block& k : blocks)
    for (const std::vector<double>* x : ch.x) k.m.push_back(Moments::Of(*x, k.b, k.e));
  return blocks;
}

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

// Mean and sample sd of channel c over the group's blocks (combined block moments), and its white
// noise from first differences of consecutive static rows, MAD sigma / sqrt 2 (at most
// kMaxNoiseDifferences of them, evenly spread).
void ColumnStats(const std::vector<double>& x, std::size_t c, const std::vector<Block>& blocks,
                 const Group& g, double* mean, double* sd, double* noise) {
  Moments m;
  std::size_t pairs = 0;
  for (std::size_t bi : g.blocks) {
    m.Merge(blocks[bi].m[c]);
    pairs += blocks[bi].e - blocks[bi].b - 1;
  }
  const std::size_t stride =
      std::max<std::size_t>(1, (pairs + kMaxNoiseDifferences - 1) / kMaxNoiseDifferences);
  std::vector<double> d;
  d.reserve(std::min(pairs, kMaxNoiseDifferences) + 1);
  std::size_t q = 0, seen = 0;  // q: the next difference to take, counted over the group
  for (std::size_t bi : g.blocks) {
    const std::size_t b = blocks[bi].b, n = blocks[bi].e - b - 1;  // differences in the block
    for (; q < seen + n; q += stride) {
      const std::size_t r = b + 1 + (q - seen);
      d.push_back(x[r] - x[r - 1]);
    }
    seen += n;
  }
  *mean = m.mean;
  *sd = m.Sd();
  if (d.empty()) {
    *noise = kNaN;
    return;
  }
  *noise = models::MadSigmaInPlace(d) / std::numbers::sqrt2;
}

// Temperature mean, range and least-squares slope over the static rows of a group (one pass,
// sums about the first static row's time and temperature).
void TemperatureStats(const std::vector<double>& t, const std::vector<double>& temp,
                      const std::vector<Block>& blocks, const Group& g, Position* p) {
  const std::size_t first = blocks[g.blocks.front()].b;
  const double t0 = t[first], y0 = temp[first];
  double n = 0, st = 0, sy = 0, stt = 0, sty = 0;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t bi : g.blocks)
    for (std::size_t r = blocks[bi].b; r < blocks[bi].e; ++r) {
      const double u = t[r] - t0, v = temp[r] - y0;
      n += 1;
      st += u;
      sy += v;
      stt += u * u;
      sty += u * v;
      lo = std::min(lo, temp[r]);
      hi = std::max(hi, temp[r]);
    }
  p->temp_min_c = lo;
  p->temp_max_c = hi;
  p->temp_mean_c = y0 + sy / n;
  const double ctt = stt - st * st / n, cty = sty - st * sy / n;
  p->dtdt_c_per_s = ctt > 0 ? cty / ctt : 0.0;
}

Position MakePosition(const ChamberLog& log, const Channels& ch, const std::vector<Block>& blocks,
                      const Group& g, double period_s, const std::optional<Column>& temp) {
  Position p;
  p.begin_row = blocks[g.blocks.front()].b;
  p.end_row = blocks[g.blocks.back()].e;
  p.rows = g.rows;
  p.start_s = log.time()[p.begin_row];
  p.end_s = log.time()[p.end_row - 1];
  p.static_s = static_cast<double>(g.rows) * period_s;
  for (std::size_t i = 0; i < 3; ++i)
    ColumnStats(*ch.x[i], i, blocks, g, &p.accel_mean[i], &p.accel_sigma[i], &p.accel_noise[i]);
  for (std::size_t i = 0; i < 3; ++i) {
    p.gyro_mean[i] = p.gyro_sigma[i] = p.gyro_noise[i] = kNaN;
    if (ch.gyro[i] >= 0) {
      const auto c = static_cast<std::size_t>(ch.gyro[i]);
      ColumnStats(*ch.x[c], c, blocks, g, &p.gyro_mean[i], &p.gyro_sigma[i], &p.gyro_noise[i]);
    }
  }
  p.accel_norm_m_s2 = Norm(p.accel_mean);
  p.gravity_direction = Unit(p.accel_mean);
  if (temp) TemperatureStats(log.time(), log[*temp], blocks, g, &p);
  return p;
}

std::string FormatDirection(const Vector3& d) {
  return fmt::format("({:.3f}, {:.3f}, {:.3f})", d[0], d[1], d[2]);
}

}  // namespace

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

PositionAnalysis FindPositions(const ChamberLog& log, const PositionOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("PositionOptions: " + why);
  PositionAnalysis a;
  a.rows = log.rows();
  if (!log.Has(Column::kAccelX) || !log.Has(Column::kAccelY) || !log.Has(Column::kAccelZ)) {
    a.note =
        "no full accelerometer triad (accel_x, accel_y, accel_z): orientation changes "
        "cannot be detected";
    return a;
  }
  a.has_accelerometer = true;
  if (log.rows() < 2 * o.min_block_rows) {
    a.note = fmt::format("{} rows are too few to find static positions", log.rows());
    a.moving_rows = a.rows;
    return a;
  }
  {  // the median time step, from at most kMaxNoiseDifferences steps evenly spread
    const std::size_t stride = std::max<std::size_t>(1, log.rows() / kMaxNoiseDifferences);
    std::vector<double> dt;
    for (std::size_t r = 1; r < log.rows(); r += stride)
      dt.push_back(log.time()[r] - log.time()[r - 1]);
    a.sample_period_s = Median(dt);
  }
  const Channels ch = ChannelsOf(log, o);
  std::vector<Block> blocks = MakeBlocks(log, ch, o);
  MarkStatic(&blocks, ch, o);
  for (const Block& k : blocks)
    if (!k.is_static) a.moving_rows += k.e - k.b;
  const std::vector<Group> groups = GroupBlocks(blocks, a.sample_period_s, o, &a.unsettled_rows);
  const std::optional<Column> temp = o.temperature ? o.temperature : log.DefaultTemperature();
  for (const Group& g : groups) {
    a.positions.push_back(MakePosition(log, ch, blocks, g, a.sample_period_s,
                                       temp && log.Has(*temp) ? temp : std::nullopt));
    Position& p = a.positions.back();
    p.id = static_cast<int>(a.positions.size()) - 1;
    if (p.id > 0)
      p.angle_from_previous_deg =
          AngleDeg(p.gravity_direction, a.positions[a.positions.size() - 2].gravity_direction);
    a.static_rows += p.rows;
  }
  if (a.positions.empty()) a.note = "no static interval of the unit was found";
  a.orientations = GroupOrientations({&a}, o.angle_threshold_deg);
  for (const Orientation& orient : a.orientations) {
    for (const auto& [li, pid] : orient.positions)
      a.positions[static_cast<std::size_t>(pid)].orientation = orient.id;
    if (a.dominant < 0 || orient.rows > a.orientations[static_cast<std::size_t>(a.dominant)].rows)
      a.dominant = orient.id;
  }
  return a;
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
