#pragma once
// Private to the fit pipeline (fit_pipeline.cc): the orientation the fit uses, from the static
// positions of every log (chamber::FindPositions), and the row ranges it keeps.
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "fit_pipeline.h"
#include "model_io.h"
#include "thermal_models/fit_data.h"

namespace thermocal::cli {

using RowRanges = std::vector<std::pair<std::size_t, std::size_t>>;  // [begin, end) rows

// The orientation the fit uses, from the static positions of every log: the record for
// model.json and the row ranges per log the channels are fitted on (nullopt: the whole log):
// under kDominant with a change of orientation the dominant orientation's positions, with the
// triad every position's. `triad`: fit the accelerometer triad; `refusal`: the turned-unit
// message (refused under kSingle at once, under kAuto when the triad is refused).
struct OrientationChoice {
  OrientationRecord record;
  std::vector<std::optional<RowRanges>> ranges;
  bool triad = false;
  std::string refusal;
};

/// The choice for `logs` (their positions `pos`); throws chamber::InputError for a change of
/// orientation under kSingle (or kAuto without the accelerometer triad among the fitted channels).
OrientationChoice ChooseOrientation(const std::vector<const chamber::ChamberLog*>& logs,
                                    const std::vector<chamber::PositionAnalysis>& pos,
                                    const FitPipelineOptions& o, bool has_accelerometer);

/// The parts of `spans` inside `ranges` (sorted, disjoint); seg[i] is the segment of spans[i] and
/// is carried over to the pieces.
void CutToRanges(const RowRanges& ranges, std::vector<models::RowSpan>* spans,
                 std::vector<std::size_t>* seg);

}  // namespace thermocal::cli
