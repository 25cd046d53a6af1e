#pragma once
/// \file report_html.h
/// \brief The calibration report of `thermocal validate` as a self-contained report.html: a
/// summary table, the logs, and per channel its metric table (the rows of metrics.h), its checks
/// and its plots (gnuplot SVG inline, gnuplot.h).

#include <string>
#include <vector>

#include "report_json.h"
#include "validator.h"

namespace thermocal::cli {

/// The report.html page. Runs gnuplot (from PATH, or the THERMOCAL_GNUPLOT environment variable)
/// in a temporary directory; throws std::runtime_error when gnuplot cannot be run or fails (its
/// messages included).
std::string RenderReportHtml(const ValidationResult& result, const ReportInputs& inputs);

/// The table of a spec's checks (metric, value, limit, result; "" without checks).
std::string ChecksTableHtml(const std::vector<LimitCheck>& checks);

}  // namespace thermocal::cli
