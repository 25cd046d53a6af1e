#include "log_passes.h"

#include <fmt/core.h>

#include <filesystem>
#include <system_error>

#include "chamber/derivative.h"
#include "chamber/flight_log.h"
#include "chamber/input_error.h"

namespace thermocal::cli {
namespace {

/// The columns present and the first and last time.
class Survey : public chamber::RowConsumer {
 public:
  explicit Survey(LogSurvey* out) : out_(out) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    if (first_row == 0) {
      out_->first_s = chunk.time().front();
      for (int c = 0; c < chamber::kNumColumns; ++c) out_->has[c] = !chunk.columns[c].empty();
    }
    out_->last_s = chunk.time().back();
  }

 private:
  LogSurvey* out_;
};

}  // namespace

std::string_view ToString(LogRead r) {
  switch (r) {
    case LogRead::kAuto:
      return "auto";
    case LogRead::kStreamed:
      return "streamed";
    case LogRead::kWhole:
      return "whole";
  }
  return "?";
}

bool StreamsFile(LogRead mode, const std::string& path) {
  if (mode == LogRead::kWhole) return false;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec) || chamber::DetectFlightLogFile(path))
    return false;
  if (mode == LogRead::kStreamed) return true;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  return !ec && size >= kStreamFromBytes;
}

LogSurvey SurveyLog(const std::string& path, const chamber::ReadOptions& options) {
  LogSurvey s;
  Survey survey(&s);
  s.log = chamber::StreamLog(path, options, survey);
  s.breaks = chamber::BreakRows(s.log.report, s.rows());
  return s;
}

void StreamLogAgain(const LogSurvey& survey, const std::string& path,
                    const chamber::ReadOptions& options, chamber::RowConsumer& consumer,
                    std::string_view why) {
  const chamber::ChamberLog again = chamber::StreamLog(path, options, consumer);
  if (again.report.sha256 != survey.log.report.sha256 || again.report.rows_read != survey.rows())
    throw chamber::InputError(path,
                              fmt::format("the file changed while it was being read ({})", why));
}

}  // namespace thermocal::cli
