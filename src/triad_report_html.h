#pragma once
/// \file triad_report_html.h
/// \brief The triad section of report.html (report_html.h): the triad checks of a turned unit
/// (triad_validate.h) with their spec verdict (triad_metrics.h), the metric table and two plots:
/// |a| − g per static position against temperature (uncompensated beside compensated with the
/// position's noise floor as an error bar), and the angle between compensated vectors of the same
/// placement at different soaks against the soaks' temperature difference (with the raw angle);
/// with gyros, the gyro position residuals per axis against temperature (gyro_validate.h).

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "gnuplot.h"
#include "validator.h"

namespace thermocal::cli {

/// The plots of the section: (caption, index into the batch's SVGs).
using TriadPlotRefs = std::vector<std::pair<std::string, std::size_t>>;

/// Adds the triad plots to `batch` (none without triad checks).
TriadPlotRefs AddTriadPlots(PlotBatch& batch, const ValidationResult& result);

/// The section ("" when the result has no triad checks and no triad limits); `svgs` the batch's
/// rendered plots.
std::string TriadSection(const ValidationResult& result, const TriadPlotRefs& plots,
                         const std::vector<std::string>& svgs);

}  // namespace thermocal::cli
