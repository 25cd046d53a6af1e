#pragma once
/// \file segment_stream.h
/// \brief What `thermocal segment` reports of one log (cmd_segment.cc prints it as a table or
/// JSON), from the log read whole or streamed (issue 14: a multi-day 1 kHz log does not fit in
/// memory as whole columns).
///
/// Streamed (SegmentFileStreamed): FitFileRows's one parse (fit_stream.h), without a spill of the
/// rows (SurveyKeeps::kNone), gives the log's 1 s block means; chamber::SegmentLog runs on those,
/// as the streamed fit and validate segment (fit_stream.h, validate_stream.h), and the segments
/// are mapped to the rows:
/// - begin_row/end_row are the first row of the segment's first block and the row after its last
///   block's, so the segments still tile the rows; start_s/end_s are the times of those rows
///   (the first and last rows of the segment, as read whole);
/// - start_c/end_c are the boundary fit's or the smoothed temperature, of the block means;
///   mean_rate_c_per_min is (end_c − start_c)/(end_s − start_s) with the rows' times;
/// - the summary's time span and the gaps (rows and lines) are those of the rows; the temperature
///   span and the coverages those of the smoothed block means;
/// - the positions: check_summary.h FindPositionsStreamed.
/// A log sampled at 1 Hz or slower is its own decimated form: the segments, the summary and the
/// positions are those of the whole read, to the bit. Faster, a boundary may move by up to one
/// block (1 s) against the whole read's (docs/segmentation.md "Streamed"), and the smoothed
/// temperature is that of the means.
///
/// Memory: the block means (8 bytes per column and second of log) and the parse's chunks, not the
/// rows; no temporary file.
#include <cstddef>
#include <string>

#include "chamber/log.h"
#include "chamber/positions.h"
#include "chamber/reader.h"
#include "chamber/segmentation.h"

namespace thermocal::cli {

struct SegmentedLog {
  /// The log read whole (its rows), or streamed (metadata and report only).
  chamber::ChamberLog log;
  std::size_t rows = 0;
  chamber::Segmentation segmentation;  ///< streamed: `smoothed` is empty (it was per block)
  chamber::PositionAnalysis positions;
  /// Streamed from a log sampled faster than 1 Hz: the segments and positions come from 1 s
  /// block means (at 1 Hz or slower the block means are the rows).
  bool from_block_means = false;
};

/// `log` segmented and its positions found (the whole read). `positions.temperature` is set to
/// the segmentation's temperature.
SegmentedLog SegmentLogWhole(chamber::ChamberLog log, const chamber::SegmentationOptions& options,
                             chamber::PositionOptions positions);

/// The regular file `path` segmented from one streamed parse (see the file comment). Throws
/// chamber::InputError as chamber::StreamLog and chamber::SegmentLog
/// (chamber::UnlistedGapsError when the gaps cannot be listed from a streamed read: read it
/// whole), std::invalid_argument for invalid options.
SegmentedLog SegmentFileStreamed(const std::string& path, const chamber::ReadOptions& read,
                                 const chamber::SegmentationOptions& options,
                                 chamber::PositionOptions positions);

}  // namespace thermocal::cli
