#include "log_passes.h"

#include <sys/stat.h>

#include <fmt/core.h>

#include <filesystem>
#include <memory>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "chamber/derivative.h"
#include "chamber/flight_log.h"

namespace thermocal::cli {
namespace {

/// The columns present and the first and last time.
class Survey : public chamber::RowConsumer {
 public:
  Survey(LogSurvey* out, chamber::RowConsumer* next) : out_(out), next_(next) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    if (first_row == 0) {
      out_->first_s = chunk.time().front();
      for (int c = 0; c < chamber::kNumColumns; ++c) out_->has[c] = !chunk.columns[c].empty();
    }
    out_->last_s = chunk.time().back();
    if (next_) next_->Rows(chunk, first_row);
  }

 private:
  LogSurvey* out_;
  chamber::RowConsumer* next_;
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
  return true;
}

LogInput::LogInput(const std::string& path, LogRead mode, const chamber::ReadOptions& read,
                   const std::function<void(const std::string&)>& progress)
    : name_(path), path_(path), read_(read) {
  struct stat st {};
  if (mode == LogRead::kWhole || ::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode) ||
      S_ISDIR(st.st_mode))
    return;  // the reader names what is wrong with a path it cannot open
  if (progress)
    progress(
        fmt::format("copying {} (not a regular file) to a temporary file in {}, to read it "
                    "in passes",
                    path, chamber::SpillDirectory()));
  staged_ = std::make_shared<const chamber::StagedStream>(path, [&](std::uint64_t bytes) {
    if (progress) progress(fmt::format("{}: {} MiB copied", path, bytes >> 20));
  });
  path_ = staged_->path();
  if (read_.name.empty()) read_.name = path;
}

LogSurvey SurveyLog(const std::string& path, const chamber::ReadOptions& options,
                    chamber::RowConsumer* first_pass, SurveyKeeps keeps) {
  LogSurvey s;
  Survey survey(&s, first_pass);
  if (keeps == SurveyKeeps::kNone) {
    s.log = chamber::StreamLog(path, options, survey);
  } else {
    s.spill =
        std::make_shared<chamber::SpilledLog>(chamber::SpilledLog::Read(path, options, &survey));
    s.log = s.spill->log();
  }
  s.breaks = chamber::BreakRows(s.log.report, s.rows());
  return s;
}

void ReplayLog(const LogSurvey& survey, chamber::RowConsumer& consumer,
               const std::vector<chamber::Column>* only, chamber::RowConsumer* ahead) {
  if (!survey.spill) throw std::logic_error("ReplayLog: a survey without its spill");
  survey.spill->Replay(consumer, only, ahead);
}

namespace {

// Appends every chunk's columns to a log.
class Gather : public chamber::RowConsumer {
 public:
  explicit Gather(chamber::ChamberLog* out) : out_(out) {}
  void Rows(chamber::ChamberLog& chunk, std::size_t first_row) override {
    if (first_row != out_->rows()) throw std::logic_error("WholeLogFromSpill: rows out of order");
    for (int c = 0; c < chamber::kNumColumns; ++c) {
      const std::vector<double>& from = chunk.columns[c];
      out_->columns[c].insert(out_->columns[c].end(), from.begin(), from.end());
    }
  }

 private:
  chamber::ChamberLog* out_;
};

}  // namespace

chamber::ChamberLog WholeLogFromSpill(const LogSurvey& survey) {
  if (!survey.spill) throw std::logic_error("WholeLogFromSpill: a survey without its spill");
  chamber::ChamberLog log = survey.log;  // the metadata and report; the rows follow
  for (int c = 0; c < chamber::kNumColumns; ++c)
    if (survey.has[c]) log.columns[c].reserve(survey.rows());
  Gather gather(&log);
  survey.spill->Replay(gather);
  if (log.rows() != survey.rows())
    throw std::logic_error("WholeLogFromSpill: the spill holds another number of rows");
  return log;
}

}  // namespace thermocal::cli
