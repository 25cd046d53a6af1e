// Segmentation of a chamber run into soaks and ramps (see segmentation.h for the method).
#include "chamber/segmentation.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>

#include "chamber/input_error.h"
#include "thermal_models/hysteresis.h"

namespace thermocal::chamber {
namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
/// Minimum samples on each side of a broken-line knot.
constexpr std::size_t kMinHingeSide = 3;

struct Piece {
  models::Branch kind = models::Branch::kSoak;
  std::size_t b = 0, e = 0;  // rows [b, e)
};

// -1 cooling, 0 soak, +1 heating.
int Level(models::Branch k) { return static_cast<int>(k); }

// A continuous broken line y = mean + a + b*u + c*max(0, u - uk), u = (t - tc) / ts.
struct Hinge {
  std::size_t row = 0;  // knot row: first row of the right-hand segment
  double tc = 0, ts = 1, uk = 0, mean = 0, a = 0, b = 0, c = 0;
  double Eval(double t) const {
    const double u = (t - tc) / ts;
    return mean + a + b * u + c * std::max(0.0, u - uk);
  }
};

// One gap-free stretch of rows [sb, se).
class StretchSegmenter {
 public:
  StretchSegmenter(std::span<const double> t, std::span<const double> y, const SmoothedSignal& s,
                   std::size_t sb, std::size_t se, const SegmentationOptions& o)
      : t_(t), y_(y), s_(s), sb_(sb), se_(se), o_(o) {}

  /// The pieces, and per internal boundary the refined broken line (if any).
  void Run(std::vector<Piece>* pieces, std::vector<std::optional<Hinge>>* hinges) {
    std::vector<Piece> p = Label();
    MergeShort(p, o_.min_segment_s);
    SmallRampsToSoak(p);
    ShortSoaksToRamps(p);
    MergeShort(p, o_.min_segment_s);
    hinges->assign(p.size(), std::nullopt);  // hinge[i]: boundary between p[i-1] and p[i]
    if (o_.refine_boundaries) Refine(p, hinges);
    *pieces = std::move(p);
  }

 private:
  double Duration(const Piece& p) const { return (p.e < se_ ? t_[p.e] : t_[p.e - 1]) - t_[p.b]; }

  std::vector<Piece> Label() const {
    const double thr = o_.soak_rate_c_per_min / 60.0;
    std::vector<Piece> p;
    for (std::size_t i = sb_; i < se_; ++i) {
      const double r = s_.derivative[i];
      const models::Branch k = r > thr    ? models::Branch::kHeating
                               : r < -thr ? models::Branch::kCooling
                                          : models::Branch::kSoak;
      if (p.empty() || p.back().kind != k)
        p.push_back({k, i, i + 1});
      else
        p.back().e = i + 1;
    }
    return p;
  }

  static void Coalesce(std::vector<Piece>& p) {
    std::vector<Piece> out;
    for (const Piece& x : p) {
      if (!out.empty() && out.back().kind == x.kind)
        out.back().e = x.e;
      else
        out.push_back(x);
    }
    p = std::move(out);
  }

  // Shortest first, each piece shorter than min_s goes into its longer neighbour; equal-kind
  // neighbours are then joined. O(p log p) with a doubly linked list and an ordered set.
  void MergeShort(std::vector<Piece>& p, double min_s) const {
    const std::size_t m = p.size();
    if (m < 2) return;
    std::vector<std::size_t> prev(m), next(m);
    std::vector<double> key(m);
    std::vector<bool> alive(m, true);
    std::set<std::pair<double, std::size_t>> shortq;
    for (std::size_t i = 0; i < m; ++i) {
      prev[i] = i == 0 ? kNone : i - 1;
      next[i] = i + 1 == m ? kNone : i + 1;
      key[i] = Duration(p[i]);
      if (key[i] < min_s) shortq.insert({key[i], i});
    }
    auto unlink = [&](std::size_t i) {
      alive[i] = false;
      shortq.erase({key[i], i});
      if (prev[i] != kNone) next[prev[i]] = next[i];
      if (next[i] != kNone) prev[next[i]] = prev[i];
    };
    auto absorb = [&](std::size_t into, std::size_t x) {
      shortq.erase({key[into], into});
      p[into].b = std::min(p[into].b, p[x].b);
      p[into].e = std::max(p[into].e, p[x].e);
      unlink(x);
      key[into] = Duration(p[into]);
      if (key[into] < min_s) shortq.insert({key[into], into});
    };
    while (!shortq.empty()) {
      const std::size_t x = shortq.begin()->second;
      const std::size_t l = prev[x], r = next[x];
      if (l == kNone && r == kNone) {
        shortq.erase(shortq.begin());  // the only piece left
        continue;
      }
      std::size_t into = l;
      if (l == kNone || (r != kNone && key[r] > key[l])) into = r;
      const std::size_t other = into == l ? r : l;
      absorb(into, x);
      if (other != kNone && p[other].kind == p[into].kind) absorb(into, other);
    }
    std::vector<Piece> out;
    for (std::size_t i = 0; i < m; ++i)
      if (alive[i]) out.push_back(p[i]);
    p = std::move(out);
    Coalesce(p);
  }

  void SmallRampsToSoak(std::vector<Piece>& p) const {
    for (Piece& x : p) {
      if (x.kind == models::Branch::kSoak) continue;
      const auto [lo, hi] =
          std::minmax_element(s_.value.begin() + static_cast<std::ptrdiff_t>(x.b),
                              s_.value.begin() + static_cast<std::ptrdiff_t>(x.e));
      if (*hi - *lo < o_.min_ramp_c) x.kind = models::Branch::kSoak;
    }
    Coalesce(p);
  }

  void ShortSoaksToRamps(std::vector<Piece>& p) const {
    std::vector<Piece> out;
    for (std::size_t i = 0; i < p.size(); ++i) {
      Piece x = p[i];
      const bool has_l = i > 0, has_r = i + 1 < p.size();
      if (x.kind != models::Branch::kSoak || (!has_l && !has_r)) {
        out.push_back(x);
        continue;
      }
      const double d = Duration(x);
      if (has_l && has_r) {
        if (d >= o_.min_soak_s) {
          out.push_back(x);
          continue;
        }
        const models::Branch kl = p[i - 1].kind, kr = p[i + 1].kind;
        if (kl == kr) {
          x.kind = kl;
          out.push_back(x);
          continue;
        }
        // Heating then cooling (or the reverse) through a short flat top: split at the extremum.
        const auto first = s_.value.begin() + static_cast<std::ptrdiff_t>(x.b);
        const auto last = s_.value.begin() + static_cast<std::ptrdiff_t>(x.e);
        const auto ext = kl == models::Branch::kHeating ? std::max_element(first, last)
                                                        : std::min_element(first, last);
        const std::size_t k = x.b + static_cast<std::size_t>(ext - first);
        if (k > x.b) out.push_back({kl, x.b, k});
        out.push_back({kr, k, x.e});
        continue;
      }
      // At an end of the stretch: a soak cut by the end of the data or a gap is still a soak.
      if (d < o_.min_segment_s) x.kind = has_l ? p[i - 1].kind : p[i + 1].kind;
      out.push_back(x);
    }
    p = std::move(out);
    Coalesce(p);
  }

  // Least-squares broken line on rows [lo, hi), knot at a sample in [lo + m, hi - m].
  std::optional<Hinge> FitHinge(std::size_t lo, std::size_t hi) const {
    if (hi < lo + 2 * kMinHingeSide + 1) return std::nullopt;
    const std::size_t n = hi - lo;
    Hinge h;
    h.tc = 0.5 * (t_[lo] + t_[hi - 1]);
    h.ts = 0.5 * (t_[hi - 1] - t_[lo]);
    if (!(h.ts > 0)) return std::nullopt;
    double mean = 0;
    for (std::size_t j = lo; j < hi; ++j) mean += y_[j];
    mean /= static_cast<double>(n);
    h.mean = mean;
    // Prefix sums of 1, u, u^2, z, u z, z^2 (z = y - mean).
    std::vector<std::array<double, 4>> pre(n + 1, {0, 0, 0, 0});
    double szz = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const double u = (t_[lo + j] - h.tc) / h.ts, z = y_[lo + j] - mean;
      pre[j + 1] = {pre[j][0] + u, pre[j][1] + u * u, pre[j][2] + z, pre[j][3] + u * z};
      szz += z * z;
    }
    const double N = static_cast<double>(n);
    const auto& tot = pre[n];
    double best_sse = std::numeric_limits<double>::infinity();
    bool found = false;
    for (std::size_t j = kMinHingeSide; j + kMinHingeSide <= n; ++j) {
      const double uk = (t_[lo + j] - h.tc) / h.ts;
      const double nr = static_cast<double>(n - j);
      const double sur = tot[0] - pre[j][0], suur = tot[1] - pre[j][1];
      const double szr = tot[2] - pre[j][2], suzr = tot[3] - pre[j][3];
      // Normal equations for basis (1, u, (u - uk)_+).
      const double g00 = N, g01 = tot[0], g11 = tot[1];
      const double g02 = sur - uk * nr, g12 = suur - uk * sur;
      const double g22 = suur - 2 * uk * sur + uk * uk * nr;
      const double r0 = tot[2], r1 = tot[3], r2 = suzr - uk * szr;
      const double c00 = g11 * g22 - g12 * g12, c01 = g02 * g12 - g01 * g22,
                   c02 = g01 * g12 - g02 * g11;
      const double det = g00 * c00 + g01 * c01 + g02 * c02;
      if (!(det > 1e-12 * g00 * g11 * g22)) continue;
      const double c11 = g00 * g22 - g02 * g02, c12 = g01 * g02 - g00 * g12,
                   c22 = g00 * g11 - g01 * g01;
      const double a = (c00 * r0 + c01 * r1 + c02 * r2) / det;
      const double b = (c01 * r0 + c11 * r1 + c12 * r2) / det;
      const double c = (c02 * r0 + c12 * r1 + c22 * r2) / det;
      const double sse = szz - (a * r0 + b * r1 + c * r2);
      if (sse < best_sse) {
        best_sse = sse;
        found = true;
        h.row = lo + j;
        h.uk = uk;
        h.a = a;
        h.b = b;
        h.c = c;
      }
    }
    if (!found) return std::nullopt;
    return h;
  }

  void Refine(std::vector<Piece>& p, std::vector<std::optional<Hinge>>* hinges) const {
    if (p.size() < 2) return;
    std::vector<double> mid(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) mid[i] = 0.5 * (t_[p[i].b] + t_[p[i].e - 1]);
    std::vector<std::size_t> bounds(p.size());
    for (std::size_t i = 1; i < p.size(); ++i) {
      bounds[i] = p[i].b;
      const double tk = t_[p[i].b];
      const double t_lo = std::max(mid[i - 1], tk - o_.refine_half_width_s);
      const double t_hi = std::min(mid[i], tk + o_.refine_half_width_s);
      const auto lo = static_cast<std::size_t>(
          std::lower_bound(t_.begin() + static_cast<std::ptrdiff_t>(p[i - 1].b),
                           t_.begin() + static_cast<std::ptrdiff_t>(p[i].e), t_lo) -
          t_.begin());
      const auto hi = static_cast<std::size_t>(
          std::upper_bound(t_.begin() + static_cast<std::ptrdiff_t>(p[i - 1].b),
                           t_.begin() + static_cast<std::ptrdiff_t>(p[i].e), t_hi) -
          t_.begin());
      if (lo <= p[i - 1].b || hi >= p[i].e) continue;  // keep every segment non-empty
      std::optional<Hinge> h = FitHinge(lo, hi);
      if (!h) continue;
      // The slope must change the way the kinds say (soak -> heating: up, heating -> soak: down).
      const int expected = Level(p[i].kind) - Level(p[i - 1].kind);
      if (h->c * expected <= 0) continue;
      bounds[i] = h->row;
      (*hinges)[i] = h;
    }
    for (std::size_t i = 1; i < p.size(); ++i) {
      p[i - 1].e = bounds[i];
      p[i].b = bounds[i];
    }
  }

  std::span<const double> t_, y_;
  const SmoothedSignal& s_;
  std::size_t sb_, se_;
  const SegmentationOptions& o_;
};

double UnionLength(std::vector<std::pair<double, double>> iv) {
  std::sort(iv.begin(), iv.end());
  double total = 0, cur_lo = 0, cur_hi = 0;
  bool open = false;
  for (const auto& [lo, hi] : iv) {
    if (!open || lo > cur_hi) {
      if (open) total += cur_hi - cur_lo;
      cur_lo = lo;
      cur_hi = hi;
      open = true;
    } else {
      cur_hi = std::max(cur_hi, hi);
    }
  }
  if (open) total += cur_hi - cur_lo;
  return total;
}

}  // namespace

std::optional<models::Branch> SegmentKindFromString(std::string_view s) {
  for (models::Branch k :
       {models::Branch::kSoak, models::Branch::kHeating, models::Branch::kCooling})
    if (models::BranchName(k) == s) return k;
  return std::nullopt;
}

bool SegmentationOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& field, double v, const std::string& rule) {
    if (why) *why = field + " = " + std::to_string(v) + " " + rule;
    return false;
  };
  if (temperature && !IsTemperature(*temperature))
    return fail("temperature (column index)", static_cast<int>(*temperature),
                "is not a temperature column");
  if (!(std::isfinite(derivative_window_s) && derivative_window_s > 0))
    return fail("derivative_window_s", derivative_window_s, "must be finite and > 0");
  if (derivative_poly_order != 1 && derivative_poly_order != 2)
    return fail("derivative_poly_order", derivative_poly_order, "must be 1 or 2");
  if (!(std::isfinite(soak_rate_c_per_min) && soak_rate_c_per_min > 0))
    return fail("soak_rate_c_per_min", soak_rate_c_per_min, "must be finite and > 0");
  if (!(std::isfinite(min_soak_s) && min_soak_s >= 0))
    return fail("min_soak_s", min_soak_s, "must be finite and >= 0");
  if (!(std::isfinite(min_segment_s) && min_segment_s >= 0))
    return fail("min_segment_s", min_segment_s, "must be finite and >= 0");
  if (!(std::isfinite(min_ramp_c) && min_ramp_c >= 0))
    return fail("min_ramp_c", min_ramp_c, "must be finite and >= 0");
  if (!(std::isfinite(refine_half_width_s) && refine_half_width_s > 0))
    return fail("refine_half_width_s", refine_half_width_s, "must be finite and > 0");
  return true;
}

std::size_t Segmentation::Count(models::Branch k) const {
  return static_cast<std::size_t>(std::count_if(segments.begin(), segments.end(),
                                                [k](const Segment& s) { return s.kind == k; }));
}

double Segmentation::TotalDuration(models::Branch k) const {
  double total = 0;
  for (const Segment& s : segments)
    if (s.kind == k) total += s.duration_s();
  return total;
}

Segmentation SegmentLog(const ChamberLog& log, const SegmentationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("SegmentationOptions: " + why);
  const std::string& file = log.report.path.empty() ? std::string("<log>") : log.report.path;
  const std::optional<Column> column =
      options.temperature ? options.temperature : log.DefaultTemperature();
  if (!column)
    throw InputError(file,
                     "no temperature column (need sensor_temp_c, case_temp_c or "
                     "chamber_temp_c) to segment");
  if (!log.Has(*column))
    throw InputError(file, "the requested temperature column " + std::string(ColumnName(*column)) +
                               " is not in the log");
  const std::size_t n = log.rows();
  if (n < 2)
    throw InputError(file, "need at least 2 rows to segment, the log has " + std::to_string(n));
  const std::vector<double>& temp = log[*column];
  if (temp.size() != n)
    throw std::invalid_argument("SegmentLog: " + std::string(ColumnName(*column)) + " has " +
                                std::to_string(temp.size()) + " values for " + std::to_string(n) +
                                " rows");
  const std::span<const double> t(log.time()), y(temp);

  Segmentation seg;
  seg.temperature = *column;
  DerivativeOptions d;
  d.window_s = options.derivative_window_s;
  d.poly_order = options.derivative_poly_order;
  d.break_rows = BreakRows(log);
  seg.smoothed = SmoothDerivative(t, y, d);

  std::vector<std::size_t> stretch = d.break_rows;
  stretch.insert(stretch.begin(), 0);
  stretch.push_back(n);
  for (std::size_t k = 0; k + 1 < stretch.size(); ++k) {
    StretchSegmenter ss(t, y, seg.smoothed, stretch[k], stretch[k + 1], options);
    std::vector<Piece> pieces;
    std::vector<std::optional<Hinge>> hinges;
    ss.Run(&pieces, &hinges);
    for (std::size_t i = 0; i < pieces.size(); ++i) {
      const Piece& p = pieces[i];
      Segment s;
      s.kind = p.kind;
      s.begin_row = p.b;
      s.end_row = p.e;
      s.start_s = t[p.b];
      s.end_s = t[p.e - 1];
      s.start_c = hinges[i] ? hinges[i]->Eval(s.start_s) : seg.smoothed.value[p.b];
      s.end_c = i + 1 < pieces.size() && hinges[i + 1] ? hinges[i + 1]->Eval(s.end_s)
                                                       : seg.smoothed.value[p.e - 1];
      s.mean_rate_c_per_min =
          s.end_s > s.start_s ? (s.end_c - s.start_c) / (s.end_s - s.start_s) * 60.0 : 0.0;
      seg.segments.push_back(s);
    }
  }

  const auto [lo, hi] = std::minmax_element(seg.smoothed.value.begin(), seg.smoothed.value.end());
  seg.temp_min_c = *lo;
  seg.temp_max_c = *hi;
  std::vector<std::pair<double, double>> heat, cool;
  for (const Segment& s : seg.segments) {
    const std::pair<double, double> iv{std::min(s.start_c, s.end_c), std::max(s.start_c, s.end_c)};
    if (s.kind == models::Branch::kHeating) heat.push_back(iv);
    if (s.kind == models::Branch::kCooling) cool.push_back(iv);
  }
  seg.heating_coverage_c = UnionLength(heat);
  seg.cooling_coverage_c = UnionLength(cool);
  seg.time_start_s = t.front();
  seg.time_end_s = t.back();
  seg.gaps = d.break_rows.size();
  seg.lines_skipped = log.report.lines_skipped;
  return seg;
}

double TypicalRampRate(const Segmentation& seg) {
  std::vector<std::pair<double, double>> rates;  // (|rate| degC/s, duration s)
  double total = 0;
  for (const Segment& sg : seg.segments)
    if (sg.kind != models::Branch::kSoak && sg.duration_s() > 0) {
      rates.emplace_back(std::abs(sg.mean_rate_c_per_min) / 60.0, sg.duration_s());
      total += sg.duration_s();
    }
  std::sort(rates.begin(), rates.end());
  double rate = 0, acc = 0;
  for (const auto& [r, d] : rates) {
    acc += d;
    rate = r;
    if (acc >= 0.5 * total) break;
  }
  return rate;
}

nlohmann::json SegmentationToJson(const Segmentation& seg, const ChamberLog& log,
                                  const SegmentationOptions& options) {
  using nlohmann::json;
  json gaps = json::array();
  for (const TimeGap& g : log.report.gaps)
    gaps.push_back({{"start_s", g.start_s}, {"end_s", g.end_s}, {"row", g.row}, {"line", g.line}});
  json segments = json::array();
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const Segment& s = seg.segments[i];
    segments.push_back({{"index", i},
                        {"kind", models::BranchName(s.kind)},
                        {"begin_row", s.begin_row},
                        {"end_row", s.end_row},
                        {"samples", s.samples()},
                        {"start_s", s.start_s},
                        {"end_s", s.end_s},
                        {"duration_s", s.duration_s()},
                        {"start_c", s.start_c},
                        {"end_c", s.end_c},
                        {"mean_rate_c_per_min", s.mean_rate_c_per_min}});
  }
  json doc;
  doc["format"] = "thermocal.segments";
  doc["version"] = 1;
  doc["input"] = {{"path", log.report.path},
                  {"sha256", log.report.sha256},
                  {"rows", log.rows()},
                  {"lines_total", log.report.lines_total},
                  {"lines_skipped", log.report.lines_skipped},
                  {"median_dt_s", log.report.median_dt_s},
                  {"gaps", gaps},
                  {"metadata", log.metadata}};
  doc["temperature"] = ColumnName(seg.temperature);
  doc["options"] = {{"derivative_window_s", options.derivative_window_s},
                    {"derivative_poly_order", options.derivative_poly_order},
                    {"soak_rate_c_per_min", options.soak_rate_c_per_min},
                    {"min_soak_s", options.min_soak_s},
                    {"min_segment_s", options.min_segment_s},
                    {"min_ramp_c", options.min_ramp_c},
                    {"refine_boundaries", options.refine_boundaries},
                    {"refine_half_width_s", options.refine_half_width_s}};
  doc["segments"] = segments;
  doc["summary"] = {{"time_start_s", seg.time_start_s},
                    {"time_end_s", seg.time_end_s},
                    {"temp_min_c", seg.temp_min_c},
                    {"temp_max_c", seg.temp_max_c},
                    {"span_c", seg.temp_max_c - seg.temp_min_c},
                    {"heating_coverage_c", seg.heating_coverage_c},
                    {"cooling_coverage_c", seg.cooling_coverage_c},
                    {"soaks", seg.Count(models::Branch::kSoak)},
                    {"heating_ramps", seg.Count(models::Branch::kHeating)},
                    {"cooling_ramps", seg.Count(models::Branch::kCooling)},
                    {"soak_s", seg.TotalDuration(models::Branch::kSoak)},
                    {"heating_s", seg.TotalDuration(models::Branch::kHeating)},
                    {"cooling_s", seg.TotalDuration(models::Branch::kCooling)},
                    {"gaps", seg.gaps},
                    {"lines_skipped", seg.lines_skipped}};
  return doc;
}

}  // namespace thermocal::chamber
