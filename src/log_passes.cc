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

SmoothingAhead::SmoothingAhead(std::vector<chamber::Column> columns, std::size_t rows,
                               const chamber::DerivativeOptions& options,
                               const models::LagPrediction* lag)
    : columns_(std::move(columns)), rows_(rows) {
  for (std::size_t k = 0; k < columns_.size(); ++k) smoothers_.emplace_back(rows, options);
  if (lag) {
    lag_.emplace(lag->Begin());
    smoothers_.emplace_back(rows, options);
  }
}

void SmoothingAhead::Rows(chamber::ChamberLog& chunk, std::size_t first_row) {
  if (first_row != added_ || chunk.rows() > rows_ - added_)
    throw std::logic_error("SmoothingAhead: rows out of order or more than the survey's");
  added_ += chunk.rows();
  Piece piece;
  piece.first_row = first_row;
  piece.out.resize(smoothers_.size());
  for (std::size_t k = 0; k < columns_.size(); ++k) {
    if (chunk[columns_[k]].size() != chunk.rows())
      throw std::logic_error("SmoothingAhead: a piece without its column");
    smoothers_[k].Add(chunk.time(), chunk[columns_[k]]);
    smoothers_[k].Take(smoothers_[k].available(), &piece.out[k]);
  }
  if (lag_) {
    lag_c_.resize(chunk.rows());
    lag_->Predict(chunk.time(), first_row, lag_c_);
    chamber::SmoothDerivativeStream& s = smoothers_.back();
    s.Add(chunk.time(), lag_c_);
    s.Take(s.available(), &piece.out.back());
  }
  const std::lock_guard<std::mutex> lock(mutex_);
  pieces_.push_back(std::move(piece));
}

void SmoothingAhead::Take(std::size_t first_row, std::vector<chamber::SmoothedSignal>* to) {
  Piece piece;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (pieces_.empty() || pieces_.front().first_row != first_row)
      throw std::logic_error("SmoothingAhead: a piece taken before it was smoothed");
    piece = std::move(pieces_.front());
    pieces_.pop_front();
  }
  to->resize(smoothers_.size());
  for (std::size_t k = 0; k < smoothers_.size(); ++k) {
    chamber::SmoothedSignal& t = (*to)[k];
    const chamber::SmoothedSignal& p = piece.out[k];
    t.value.insert(t.value.end(), p.value.begin(), p.value.end());
    t.derivative.insert(t.derivative.end(), p.derivative.begin(), p.derivative.end());
  }
}

void SmoothedBacklog::Drop(std::size_t n) {
  head += n;
  if (head < Ready()) return;
  const auto h = static_cast<std::ptrdiff_t>(head);
  for (chamber::SmoothedSignal& s : signals) {
    s.value.erase(s.value.begin(), s.value.begin() + h);
    s.derivative.erase(s.derivative.begin(), s.derivative.begin() + h);
  }
  head = 0;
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
