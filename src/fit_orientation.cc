// The orientation a fit uses (fit_orientation.h).
#include "fit_orientation.h"

#include <fmt/core.h>

#include <algorithm>
#include <utility>

#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

std::string Percent(std::size_t part, std::size_t whole) {
  return fmt::format(
      "{:.0f} %", whole > 0 ? 100.0 * static_cast<double>(part) / static_cast<double>(whole) : 0.0);
}

// What changes: the one log's positions, or each log's and the orientations over all.
std::string TurnedSummary(const std::vector<const chamber::ChamberLog*>& logs,
                          const std::vector<chamber::PositionAnalysis>& pos,
                          const std::vector<chamber::Orientation>& groups, std::size_t positions) {
  if (logs.size() == 1) return pos.front().Summary();
  std::string labels;
  for (const auto& g : groups) labels += (labels.empty() ? "" : ", ") + g.Label();
  std::string what = fmt::format("over the {} logs {} positions in {} orientations ({})",
                                 logs.size(), positions, groups.size(), labels);
  for (std::size_t li = 0; li < logs.size(); ++li)
    what += fmt::format("; {}: {}", logs[li]->report.path, pos[li].Summary());
  return what;
}

// Every position's row range per log (the triad: the channels are fitted on the static rows).
void AllPositionRanges(const std::vector<chamber::PositionAnalysis>& pos, OrientationChoice* c,
                       std::size_t all_rows) {
  std::size_t used_rows = 0;
  for (std::size_t li = 0; li < pos.size(); ++li) {
    c->ranges[li] = RowRanges{};
    for (const chamber::Position& p : pos[li].positions) {
      c->ranges[li]->emplace_back(p.begin_row, p.end_row);
      used_rows += p.end_row - p.begin_row;
    }
  }
  OrientationRecord& r = c->record;
  r.policy = OrientationPolicy::kTriad;
  r.positions_used = r.positions;
  r.rows_left_out = all_rows - used_rows;
  r.note = fmt::format(
      "the accelerometer triad (scale factors, non-orthogonality and offsets against "
      "temperature) from the static positions in {} orientation{}; gyro channels are fitted on the "
      "static rows; {} rows turning or unsettled left out",
      r.orientations, r.orientations == 1 ? "" : "s", r.rows_left_out);
}

}  // namespace

OrientationChoice ChooseOrientation(const std::vector<const chamber::ChamberLog*>& logs,
                                    const std::vector<chamber::PositionAnalysis>& pos,
                                    const FitPipelineOptions& o, bool has_accelerometer) {
  OrientationChoice c;
  c.ranges.assign(logs.size(), std::nullopt);
  OrientationRecord& r = c.record;
  r.policy = o.orientation == OrientationPolicy::kAuto ? OrientationPolicy::kSingle : o.orientation;
  std::vector<const chamber::PositionAnalysis*> ptrs;
  std::size_t static_rows = 0, all_rows = 0;
  r.detected = true;
  for (const auto& p : pos) {
    ptrs.push_back(&p);
    r.positions += p.positions.size();
    r.detected = r.detected && p.has_accelerometer;
    static_rows += p.static_rows;
  }
  for (const auto& p : pos) all_rows += p.rows;  // the log's rows (a streamed log's, not its blocks)
  // Over the logs that have an accelerometer triad (the others have no positions; under
  // kDominant they are left out, their orientation being unknown).
  const std::vector<chamber::Orientation> groups =
      chamber::GroupOrientations(ptrs, o.positions.angle_threshold_deg);
  r.orientations = groups.size();
  if (o.orientation == OrientationPolicy::kTriad) {
    // Asked for: fitted (or refused by the triad fit with its reason) whatever the orientations.
    c.triad = true;
    AllPositionRanges(pos, &c, all_rows);
  }
  if (groups.empty()) {
    if (!c.triad) r.note = pos.front().note.empty() ? "no static position found" : pos.front().note;
    return c;
  }
  std::size_t dom = 0;
  for (std::size_t k = 1; k < groups.size(); ++k)
    if (groups[k].rows > groups[dom].rows) dom = k;
  const chamber::Orientation& d = groups[dom];
  r.gravity_direction = d.gravity_direction;
  r.label = d.Label();
  if (c.triad) return c;
  r.positions_used = d.positions.size();
  if (groups.size() == 1) {
    r.note = fmt::format("one orientation ({}) in {} position{}", r.label, r.positions,
                         r.positions == 1 ? "" : "s");
    return c;
  }
  c.refusal = fmt::format(
      "the unit changes orientation: {}. Fitted as one orientation, gravity moving between the "
      "axes would be read as a temperature effect. Fit only the positions in the dominant "
      "orientation ({}: {} positions, {} of the static rows) with --orientation dominant",
      TurnedSummary(logs, pos, groups, r.positions), r.label, d.positions.size(),
      Percent(d.rows, static_rows));
  if (o.orientation == OrientationPolicy::kSingle ||
      (o.orientation == OrientationPolicy::kAuto && !has_accelerometer))
    throw chamber::InputError(
        logs.front()->report.path,
        c.refusal + (has_accelerometer
                         ? "; the accelerometer triad from all positions with --orientation triad"
                         : "; the accelerometer triad needs accel_x, accel_y and accel_z among "
                           "the fitted channels"));
  if (o.orientation == OrientationPolicy::kAuto) {
    c.triad = true;
    AllPositionRanges(pos, &c, all_rows);
    return c;
  }
  for (std::size_t li = 0; li < logs.size(); ++li) c.ranges[li] = RowRanges{};
  std::size_t used_rows = 0;
  for (const auto& [li, pid] : d.positions) {
    const chamber::Position& p = pos[li].positions[static_cast<std::size_t>(pid)];
    c.ranges[li]->emplace_back(p.begin_row, p.end_row);
    used_rows += p.end_row - p.begin_row;
  }
  r.rows_left_out = all_rows - used_rows;
  r.note = fmt::format(
      "ONLY the dominant orientation was fitted: {} of {} positions ({}, {} of the static rows); "
      "{} rows in {} other orientation{} or turning were left out",
      d.positions.size(), r.positions, r.label, Percent(d.rows, static_rows), r.rows_left_out,
      groups.size() - 1, groups.size() == 2 ? "" : "s");
  return c;
}

// The parts of `spans` inside `ranges` (sorted, disjoint); seg[i] is the segment of spans[i] and
// is carried over to the pieces.
void CutToRanges(const RowRanges& ranges, std::vector<models::RowSpan>* spans,
                 std::vector<std::size_t>* seg) {
  std::vector<models::RowSpan> out;
  std::vector<std::size_t> out_seg;
  for (std::size_t i = 0; i < spans->size(); ++i)
    for (const auto& [b, e] : ranges) {
      const std::size_t lo = std::max(b, (*spans)[i].begin_row);
      const std::size_t hi = std::min(e, (*spans)[i].end_row);
      if (lo >= hi) continue;
      out.push_back({lo, hi, (*spans)[i].branch});
      out_seg.push_back((*seg)[i]);
    }
  *spans = std::move(out);
  *seg = std::move(out_seg);
}

}  // namespace thermocal::cli
