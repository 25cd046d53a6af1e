// The parallel parse of the data lines (row_parser.h ParseRowRanges): ranges parsed on worker
// threads from a zero carry, appended in file order on the calling thread, a range re-parsed
// there from the true carry when its own parse failed or its first time does not follow.

#include <algorithm>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <vector>

#include "column_binding.h"
#include "row_parser.h"
#include "thermal_models/parallel.h"

namespace thermocal::chamber::detail {
namespace {

/// Ranges parsed ahead of the one being appended, per worker thread.
constexpr std::size_t kAheadPerThread = 4;

/// One range parsed from a zero carry.
struct RangeRows {
  ChamberLog log;
  RowLines row_lines;
  RowCarry end;  ///< the carry after the range, counted from the range's start
  bool decoded_1252 = false;
  std::exception_ptr error;  ///< the parse threw: the range is parsed again from the true carry
};

/// The range's bytes [begin, end) of `file` as lines, through a buffer of at most the range.
struct RangeLines {
  RangeLines(const ByteSource& file, std::size_t begin, std::size_t end, std::size_t window)
      : source(file, begin, end),
        lines(&source, std::min(window, std::max<std::size_t>(end - begin, 1))) {}
  ByteSource source;
  LineReader lines;
};

void ReserveRows(const RowLayout& layout, double approx_line_bytes, std::size_t bytes,
                 ChamberLog* log) {
  if (!(approx_line_bytes > 0.0)) return;
  const auto rows = static_cast<std::size_t>(1.02 * static_cast<double>(bytes) / approx_line_bytes);
  try {
    for (const Target& t : layout.targets) (*log)[t.column].reserve(rows + 16);
  } catch (const std::bad_alloc&) {  // only a hint
  }
}

template <typename T>
void AppendKept(std::vector<T>* to, const std::vector<T>& from, std::size_t line_base) {
  for (const T& x : from) {
    if (to->size() >= kMaxKept) return;
    to->push_back(x);
    to->back().line += line_base;
  }
}

/// Appends a range parsed from a zero carry to `out`, as if parsed from `carry`, and advances it.
void Append(RangeRows* r, const RowOutput& out, RowCarry* carry) {
  ChamberLog& log = *out.log;
  const std::size_t row0 = carry->rows;
  const std::size_t base = carry->lines;
  for (std::size_t c = 0; c < kNumColumns; ++c) {
    std::vector<double>& from = r->log.columns[c];
    if (out.flush && log.columns[c].empty()) {  // streaming: the rows were handed on
      log.columns[c].swap(from);
    } else {
      log.columns[c].insert(log.columns[c].end(), from.begin(), from.end());
    }
    std::vector<double>().swap(from);  // free it now
  }
  for (const auto& [row, line] : r->row_lines) {
    // The serial parse marks a range's first row only where its line does not follow the
    // previous row's.
    if (row == 0 && row0 > 0 && base + line == carry->last_line + 1) continue;
    out.row_lines->emplace_back(row0 + row, base + line);
  }
  for (auto& [key, value] : r->log.metadata) log.metadata[key] = std::move(value);
  for (const auto& [key, at] : r->log.metadata_at)
    log.metadata_at[key] = {at.first + base, at.second};
  ReadReport& rep = log.report;
  const ReadReport& rr = r->log.report;
  rep.comment_lines += rr.comment_lines;
  rep.blank_lines += rr.blank_lines;
  rep.lines_skipped += rr.lines_skipped;
  rep.warning_count += rr.warning_count;
  rep.leap_seconds += rr.leap_seconds;
  AppendKept(&rep.skipped, rr.skipped, base);
  AppendKept(&rep.warnings, rr.warnings, base);
  *out.decoded_1252 = *out.decoded_1252 || r->decoded_1252;
  carry->lines = base + r->end.lines;
  carry->data_lines += r->end.data_lines;
  carry->rows += r->end.rows;
  if (r->end.any_row) {
    carry->any_row = true;
    carry->last_t = r->end.last_t;
    carry->last_line = base + r->end.last_line;
  }
}

/// Whether the range can be appended as parsed: it did not throw, and its first row (if any)
/// comes after the rows before it (the one check between rows of a number time column).
bool Follows(const RangeRows& r, const RowCarry& carry) {
  if (r.error) return false;
  const std::vector<double>& t = r.log.time();
  return t.empty() || !carry.any_row || t.front() > carry.last_t;
}

/// The ranges' boundaries, bounds[0] = begin .. bounds.back() = the file size: the line starts
/// at or after begin + i * range_bytes. Where the line covering a nominal offset is longer than a
/// data line may be (so no '\n' follows within max_line_bytes: an error, an overlong comment or
/// a tail of NULs), there is no boundary: that range runs on to the next one found, and the
/// bytes in between are never scanned here (its parse meets the long line and the line limit).
std::vector<std::size_t> RangeBounds(const ByteSource& file, std::size_t begin,
                                     const RowLayout& layout, const RangeOptions& options) {
  const std::size_t size = file.size();
  const std::size_t step = std::max<std::size_t>(options.range_bytes, 1);
  const std::size_t max_scan = layout.options->max_line_bytes + 3;  // the line, "\r\n", pos - 1
  if (begin >= size) return {begin};                                // no ranges
  std::vector<std::size_t> bounds{begin};
  for (std::size_t pos = begin + step; pos < size && pos > begin; pos += step) {
    if (pos <= bounds.back()) continue;
    const std::optional<std::size_t> at = LineStart(file, begin, pos, max_scan);
    if (at && *at > bounds.back() && *at < size) bounds.push_back(*at);
  }
  bounds.push_back(size);
  return bounds;
}

}  // namespace

void ParseRowRanges(const ByteSource& file, std::size_t begin, const RowLayout& layout,
                    const RangeOptions& options, const RowOutput& out, RowCarry* carry) {
  const std::vector<std::size_t> bounds = RangeBounds(file, begin, layout, options);
  const std::size_t n = bounds.size() - 1;
  const auto range_begin = [&](std::size_t i) { return bounds[i]; };
  const std::size_t window = layout.options->window_bytes;
  const std::size_t step = std::max<std::size_t>(options.range_bytes, 1);
  const unsigned threads = models::ParallelWorkers(n, options.threads);
  const std::size_t ahead = kAheadPerThread * threads;

  std::vector<std::unique_ptr<RangeRows>> ranges(n);
  std::mutex mutex;
  std::condition_variable cv;
  std::size_t appended = 0;  // guarded by mutex
  bool stop = false;         // guarded by mutex: the coordinator failed

  const auto parse = [&](std::size_t i) {
    {  // bounded memory: wait while `ahead` ranges wait to be appended
      std::unique_lock<std::mutex> lock(mutex);
      cv.wait(lock, [&] { return stop || i < appended + ahead; });
      if (stop) return;
    }
    auto r = std::make_unique<RangeRows>();
    try {
      const std::size_t b = range_begin(i), e = range_begin(i + 1);
      RangeLines in(file, b, e, window);
      // A hint for a range of about `step` bytes; a longer one (it holds an overlong line) grows.
      ReserveRows(layout, options.approx_line_bytes, std::min(e - b, 2 * step), &r->log);
      RowParser(layout, RowOutput{&r->log, &r->row_lines, &r->decoded_1252})
          .Run(&in.lines, 0, nullptr, false, &r->end);
    } catch (...) {
      r->error = std::current_exception();
    }
    ranges[i] = std::move(r);
  };
  const auto append = [&](std::size_t i) {
    try {
      std::unique_ptr<RangeRows> r = std::move(ranges[i]);
      if (Follows(*r, *carry)) {
        Append(r.get(), out, carry);
      } else {  // the serial parse of this range, from the true carry: it throws the error
        r.reset();
        RangeLines in(file, range_begin(i), range_begin(i + 1), window);
        RowParser(layout, out).Run(&in.lines, carry->lines, nullptr, false, carry);
      }
      if (out.flush) (*out.flush)();
      file.Parsed(range_begin(i + 1));  // its bytes are rows now: their pages may go
    } catch (...) {
      {
        const std::lock_guard<std::mutex> lock(mutex);
        stop = true;
      }
      cv.notify_all();
      throw;
    }
    {
      const std::lock_guard<std::mutex> lock(mutex);
      ++appended;
    }
    cv.notify_all();
  };
  models::ParallelForOrdered(n, threads, parse, append);
}

}  // namespace thermocal::chamber::detail
