#include "segment_stream.h"

#include <utility>

#include "check_summary.h"
#include "fit_stream.h"

namespace thermocal::cli {

SegmentedLog SegmentLogWhole(chamber::ChamberLog log, const chamber::SegmentationOptions& options,
                             chamber::PositionOptions positions) {
  SegmentedLog out;
  out.segmentation = chamber::SegmentLog(log, options);
  positions.temperature = out.segmentation.temperature;
  out.positions = chamber::FindPositions(log, positions);
  out.rows = log.rows();
  out.log = std::move(log);
  return out;
}

SegmentedLog SegmentFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                 const chamber::SegmentationOptions& options,
                                 chamber::PositionOptions positions) {
  const FitFileRows rows(path, read, kFitDecimationS, SurveyKeeps::kNone);
  SegmentedLog out;
  out.log = rows.log();
  out.rows = rows.rows();
  const chamber::ChamberLog& blocks = rows.decimated();
  out.from_block_means = blocks.rows() != rows.rows();
  chamber::Segmentation& seg = out.segmentation;
  seg = chamber::SegmentLog(blocks, options);
  positions.temperature = seg.temperature;
  out.positions = FindPositionsStreamed(rows, out.log.report.median_dt_s, positions);
  if (!out.from_block_means) return out;  // the block means are the rows
  seg.smoothed = {};
  for (chamber::Segment& s : seg.segments) {
    // As SegmentLog: the times of the first and last rows, the rate over them.
    s.start_s = rows.BlockStartS(s.begin_row);
    s.end_s = rows.BlockEndS(s.end_row - 1);
    s.mean_rate_c_per_min =
        s.end_s > s.start_s ? (s.end_c - s.start_c) / (s.end_s - s.start_s) * 60.0 : 0.0;
    s.begin_row = rows.FirstRow(s.begin_row);
    s.end_row = rows.FirstRow(s.end_row);
  }
  seg.time_start_s = rows.survey().first_s;
  seg.time_end_s = rows.survey().last_s;
  return out;
}

}  // namespace thermocal::cli
