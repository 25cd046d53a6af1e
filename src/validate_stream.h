#pragma once
/// \file validate_stream.h
/// \brief `thermocal validate` of a regular file without holding its rows (issue 14):
/// Validator::AddFile (validator.h) reads the log in streamed passes (log_passes.h: one parse,
/// spilled, the later passes replayed from the spill).
///
/// 1.–2. FitFileRows (fit_stream.h): the survey, then the 1 s block means of every column and
///    every column's totals (the raw signal's mean, the centre of its analysis, is the totals'
///    sum / rows: the whole path's double). Per temperature source the channels use, SegmentLog on
///    the block means, its segments mapped back to rows (FitFileRows::FirstRow), as fit does;
/// 3. CompensationStream (compensate_stream.h: Compensate's doubles, the smoothed temperature of
///    each source with them): per channel, the rows to a models::HysteresisAccumulator for the
///    compensated residual and one for the centred raw signal, to a PlotSeriesBuilder
///    (validate_plot.h) and, on the soak rows, to a SoakAllanStream (soak_allan.h).
///
/// Equal to the whole path (validator.cc AddLog) where it can be, and what differs:
/// - a log sampled at 1 Hz or slower: its block means are its rows, the segments the same, and
///   report.json the same as the whole path's (tests/validate_stream_test.cc) while the log has
///   at most ValidateOptions::stream_sample_cap rows;
/// - faster: the segments come from the block means, so each boundary may move by up to a block
///   (1 s) against the whole-log segmentation's, which moves the rows of up to a second per
///   boundary between branches (the branch counts, bins and metrics change by that much);
/// - the noise sigma (the first differences' MAD) is taken from at most stream_sample_cap
///   differences of each kind (models::StridedSample: exact up to that many rows, an evenly thinned
///   sample beyond: 0.1 % off on the 24 h 100 Hz log); the sample period (the median positive time
///   step, of the hysteresis durations and the soak Allan's tau0) is exact (FitFileRows counts the
///   steps' distinct values);
/// - report.html only: the offset-against-temperature plots are decimated over the range of the
///   source's measured column (its totals) instead of the smoothed temperature's (not known before
///   the last pass): the same points in slightly different pixel columns.
///
/// Memory: the block means (8 bytes per column and second of log), the accumulators (bins, plot
/// columns), 2 x stream_sample_cap doubles per channel, one smoothing window of rows, and per
/// channel the soak piece at hand (SoakAllanStream: 8 bytes per row of the longest contiguous soak
/// piece, not of the log). Measured on the 24 h 100 Hz log: 275-286 MiB peak (whole: 1.9 GB).
///
/// A triad model (a turned unit): its positions from every row (FitFileRows::Positions, two
/// replays), the channels' raw centres over the static rows (one more), the channels judged on the
/// static rows only (as validator.cc's StaticRows), the triad and gyro checks from per-position
/// sums of the replayed rows (position_sums.h): those of the whole path, bit for bit.
///
/// A model with a "lag" temperature source: FitFileRows::UseLagTemperature (two replays: the lag
/// model run once on the drive's block means, then the prediction's 1 s block means, where the
/// source is segmented, and its totals, the plot ranges), and the compensating pass predicts its
/// rows (compensate_stream.h): at 1 Hz the whole read's report.json, bit for bit.
///
/// Not streamed (WholeLogNeeded of fit_pipeline.h: the caller reads the log whole): a lag model
/// without decimation (its chain runs at every row), a lag temperature handed in;
/// flight-controller logs (cmd_validate.cc decides; a pipe is copied into a regular file
/// first: log_passes.h LogInput).
