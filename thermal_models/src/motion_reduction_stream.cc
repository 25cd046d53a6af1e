// RejectMotion + ReduceRows over streamed rows (motion_reduction_stream.h).
#include "thermal_models/motion_reduction_stream.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "motion_window.h"
#include "thermal_models/parallel.h"
#include "thermal_models/robust_stats.h"

namespace thermocal::models {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Pass 1 counts the upper kHighBits bits of the deviations, one page per exponent (2^kPageBits
// bins: a page a few times smaller than L2, the bins a real channel hits in a few pages); pass 2
// the lower kLowBits bits of those in the median's bin.
constexpr int kHighBits = 22;
constexpr int kLowBits = 32 - kHighBits;
constexpr std::uint32_t kLowMask = (1u << kLowBits) - 1;
constexpr int kPageBits = kHighBits - 9;  // 9: the sign and exponent bits
constexpr std::size_t kPages = std::size_t{1} << 9;
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

std::uint32_t Bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

float FromBits(std::uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// The bin holding rank k (0-based) of a histogram, and the count below it.
std::pair<std::uint32_t, std::uint64_t> BinOfRank(const std::vector<std::uint64_t>& hist,
                                                  std::uint64_t k) {
  std::uint64_t below = 0;
  std::size_t bin = 0;
  for (; bin + 1 < hist.size() && below + hist[bin] <= k; ++bin) below += hist[bin];
  return {static_cast<std::uint32_t>(bin), below};
}

// The same over the pages of the kHighBits-bit histogram (k below the count of all its values).
std::pair<std::uint32_t, std::uint64_t> BinOfRank(
    const std::vector<std::vector<std::uint32_t>>& pages, std::uint64_t k) {
  std::uint64_t below = 0;
  for (std::size_t p = 0; p < pages.size(); ++p)
    for (std::size_t b = 0; b < pages[p].size(); ++b) {
      if (below + pages[p][b] > k) return {static_cast<std::uint32_t>((p << kPageBits) | b), below};
      below += pages[p][b];
    }
  throw std::logic_error("MotionReductionStream: a rank beyond the histogram");
}

// The flag threshold of a median deviation (RejectMotion's float); NaN for no flagging.
float Threshold(float median, double threshold_sigma) {
  const double sigma = kMadToSigma * static_cast<double>(median);
  return sigma > 0 ? static_cast<float>(threshold_sigma * sigma) : kNaNf;
}

}  // namespace

struct MotionReductionStream::Scratch {
  std::vector<detail::WindowScratch> window;
};

// ReduceRows (reduction.cc) one row at a time: the same windows, sums and order.
class MotionReductionStream::Reducer {
 public:
  Reducer(const std::vector<RowSpan>& spans, std::size_t nf, const ReductionOptions& o,
          int first_segment, int first_block)
      : spans_(spans),
        o_(o),
        seg0_(first_segment),
        next_block_(first_block),
        out_(nf),
        sum_(nf),
        x_(nf) {}

  // Rows [q0 + i0, q0 + i1) of the log: row q0 + i has time t[i], temperature temp[i], dT/dt
  // dtdt[i], channel values x[c][i], and is left out when drop is given and drop[i] != 0.
  // ReduceRows's per-row decisions, taken row by row; the sums of the rows between two of them
  // (kept, in one span, in one window) in one loop per sum: the same additions in the same order.
  void Rows(std::size_t q0, const double* t, const double* temp, const double* dtdt,
            const std::vector<std::span<const double>>& x, std::size_t i0, std::size_t i1,
            const std::uint8_t* drop) {
    // Whether row k leaves the window under way (ReduceRows's test: its time or temperature
    // limit reached).
    const auto leaves = [&](std::size_t k) {
      return t[k] - t_start_ >= o_.window_s || std::abs(temp[k] - temp_start_) >= o_.max_window_c;
    };
    for (std::size_t i = i0; i < i1;) {
      const std::size_t q = q0 + i;
      if (q == 0) t0_ = t[i];
      while (span_ < spans_.size() && q >= spans_[span_].end_row) NextSpan();
      if (span_ == spans_.size()) return;
      if (q < spans_[span_].begin_row) {  // up to the span
        i += std::min(i1 - i, spans_[span_].begin_row - q);
        continue;
      }
      if (drop != nullptr && drop[i] != 0) {
        ++i;
        continue;
      }
      if (cnt_ > 0 && leaves(i)) Close();
      if (cnt_ == 0) {
        t_start_ = t[i];
        temp_start_ = temp[i];
        if (!(t[i] - block_start_ < o_.cv_block_s)) {
          block_ = next_block_++;
          block_start_ = t[i];
        }
        st_ = stemp_ = sd_ = 0;
        std::fill(sum_.begin(), sum_.end(), 0.0);
      }
      // Row i and the rows after it that the window takes as they come: kept, in the span,
      // inside the window's time and temperature limits.
      const std::size_t limit = i + std::min(i1 - i, spans_[span_].end_row - q);
      std::size_t j = i + 1;
      while (j < limit && (drop == nullptr || drop[j] == 0) && !leaves(j)) ++j;
      for (std::size_t k = i; k < j; ++k) st_ += t[k];
      for (std::size_t k = i; k < j; ++k) stemp_ += temp[k];
      for (std::size_t k = i; k < j; ++k) sd_ += dtdt[k];
      for (std::size_t c = 0; c < sum_.size(); ++c) {
        const double* xc = x[c].data();
        double sc = sum_[c];
        for (std::size_t k = i; k < j; ++k) sc += xc[k];
        sum_[c] = sc;
        x_[c].insert(x_[c].end(), xc + i, xc + j);
      }
      for (std::size_t k = i; k < j; ++k) {
        tmin_ = std::isfinite(tmin_) ? std::min(tmin_, temp[k]) : temp[k];
        tmax_ = std::isfinite(tmax_) ? std::max(tmax_, temp[k]) : temp[k];
      }
      cnt_ += static_cast<double>(j - i);
      i = j;
    }
  }

  void Finish(std::size_t rows, int* next_segment, int* next_block, std::vector<FitData>* out) {
    while (span_ < spans_.size()) NextSpan();
    *next_segment = seg0_ + static_cast<int>(spans_.size());
    *next_block = next_block_;
    out->resize(out_.size());
    for (std::size_t c = 0; c < out_.size(); ++c) {
      FitData& f = (*out)[c];
      f.Append(out_[c]);
      if (rows > 0)
        f.start_time_s = std::isfinite(f.start_time_s) ? std::min(f.start_time_s, t0_) : t0_;
      if (std::isfinite(tmin_))
        f.temp_min_c = std::isfinite(f.temp_min_c) ? std::min(f.temp_min_c, tmin_) : tmin_;
      if (std::isfinite(tmax_))
        f.temp_max_c = std::isfinite(f.temp_max_c) ? std::max(f.temp_max_c, tmax_) : tmax_;
    }
  }

 private:
  void NextSpan() {
    if (cnt_ > 0) Close();
    ++span_;
    block_start_ = kNaN;
    block_ = -1;
  }

  // The window's observation per channel; the within-window variance about the mean.
  void Close() {
    const int seg = seg0_ + static_cast<int>(span_);
    for (std::size_t c = 0; c < sum_.size(); ++c) {
      const double mean = sum_[c] / cnt_;
      double v = 0;
      for (double xv : x_[c]) {
        const double e = xv - mean;
        v += e * e;
      }
      out_[c].Push(st_ / cnt_, stemp_ / cnt_, sd_ / cnt_, mean, cnt_, v / cnt_, seg, block_,
                   spans_[span_].branch);
      x_[c].clear();
    }
    cnt_ = 0;
  }

  const std::vector<RowSpan>& spans_;
  ReductionOptions o_;
  int seg0_, next_block_, block_ = -1;
  std::size_t span_ = 0;
  std::vector<FitData> out_;
  std::vector<double> sum_;
  std::vector<std::vector<double>> x_;  // the window's kept values per channel
  double t0_ = kNaN, block_start_ = kNaN, t_start_ = 0, temp_start_ = 0;
  double st_ = 0, stemp_ = 0, sd_ = 0, cnt_ = 0;
  double tmin_ = kNaN, tmax_ = kNaN;
};

MotionReductionStream::MotionReductionStream(std::size_t rows, std::vector<RowSpan> spans,
                                             std::size_t motion_channels, std::size_t fit_channels,
                                             const MotionOptions& motion,
                                             const ReductionOptions& reduction,
                                             int first_segment_id, int first_block_id,
                                             DeviationStore* store)
    : rows_(rows),
      spans_(std::move(spans)),
      nm_(motion_channels),
      nf_(fit_channels),
      motion_options_(motion),
      reduction_(reduction),
      first_segment_id_(first_segment_id),
      first_block_id_(first_block_id),
      wx_(motion_channels),
      rx_(fit_channels),
      dev_(motion_channels),
      scratch_(std::make_unique<Scratch>()),
      store_(store) {
  std::string why;
  if (!motion.IsValid(&why)) throw std::invalid_argument("MotionOptions: " + why);
  if (!reduction.IsValid(&why)) throw std::invalid_argument("ReductionOptions: " + why);
  std::size_t prev_end = 0;
  for (const RowSpan& sp : spans_) {
    if (sp.begin_row > sp.end_row || sp.end_row > rows_)
      throw std::invalid_argument("MotionReductionStream: span outside the rows");
    if (sp.begin_row < prev_end)
      throw std::invalid_argument("MotionReductionStream: spans not sorted and disjoint");
    prev_end = sp.end_row;
    summary_.rows_checked += sp.end_row - sp.begin_row;
  }
  summary_.flagged_per_channel.assign(nm_, 0);
  summary_.robust_sigma.assign(nm_, 0.0);
  if (motion.enabled && nm_ > 0 && summary_.rows_checked > 0) passes_ = 2;
  if (summary_.rows_checked > std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("MotionReductionStream: more than 2^32 checked rows");
  scratch_->window.resize(nm_);
  pages_.assign(passes_ > 1 ? nm_ : 0, std::vector<std::vector<std::uint32_t>>(kPages));
  low_.assign(passes_ > 1 ? nm_ : 0, std::vector<std::uint64_t>(std::size_t{1} << kLowBits, 0));
  high_.assign(nm_, 0);
  below_.assign(nm_, 0);
  threshold_lo_.assign(nm_, kNaNf);
  threshold_hi_.assign(nm_, kNaNf);
  threshold_.assign(nm_, kNaNf);
  if (ReductionPass())
    reducer_ =
        std::make_unique<Reducer>(spans_, nf_, reduction_, first_segment_id_, first_block_id_);
}

MotionReductionStream::~MotionReductionStream() = default;

void MotionReductionStream::Add(const FitRowsChunk& chunk) {
  const std::size_t n = chunk.time_s.size();
  if (pass_ >= passes_)
    throw std::invalid_argument("MotionReductionStream: rows after the last pass");
  if (chunk.first_row != next_row_ || n > rows_ - next_row_)
    throw std::invalid_argument("MotionReductionStream: rows out of order or more than announced");
  const bool reduce = ReductionPass();
  bool sizes = chunk.motion.size() == (passes_ > 1 ? nm_ : chunk.motion.size());
  for (const auto& m : chunk.motion) sizes = sizes && m.size() == n;
  if (reduce) {
    sizes = sizes && chunk.temp_c.size() == n && chunk.dtdt_c_per_s.size() == n &&
            chunk.channels.size() == nf_;
    for (const auto& c : chunk.channels) sizes = sizes && c.size() == n;
  }
  if (!sizes) throw std::invalid_argument("MotionReductionStream: arrays of different lengths");
  if (passes_ == 1)
    reducer_->Rows(next_row_, chunk.time_s.data(), chunk.temp_c.data(),
                   chunk.dtdt_c_per_s.data(), chunk.channels, 0, n, nullptr);
  else
    for (std::size_t k = 0; k < n;) k = AddMotionRun(chunk, k);
  next_row_ += n;
}

std::size_t MotionReductionStream::AddMotionRun(const FitRowsChunk& chunk, std::size_t k) {
  const std::size_t n = chunk.time_s.size();
  const std::size_t q = next_row_ + k;
  const bool reduce = ReductionPass();
  while (span_ < spans_.size() && q >= spans_[span_].end_row) ++span_;
  if (span_ == spans_.size() || q < spans_[span_].begin_row) {  // not checked: up to the span
    const std::size_t stop =
        span_ == spans_.size() ? n : std::min(n, spans_[span_].begin_row - next_row_);
    if (reduce)
      reducer_->Rows(next_row_, chunk.time_s.data(), chunk.temp_c.data(),
                     chunk.dtdt_c_per_s.data(), chunk.channels, k, stop, nullptr);
    return stop;
  }
  // RejectMotion's windows: from a row to the last one less than window_s after it, in a span.
  const double w = motion_options_.window_s;
  if (!wt_.empty() && !(chunk.time_s[k] - wt_.front() < w)) CloseWindow();
  if (wt_.empty()) window_first_ = q;
  const double t0 = wt_.empty() ? chunk.time_s[k] : wt_.front();
  const std::size_t span_stop = std::min(n, spans_[span_].end_row - next_row_);
  std::size_t e = k;
  while (e < span_stop && chunk.time_s[e] - t0 < w) ++e;
  if (e == k) e = k + 1;  // the window's first row (its own time is 0 s after it)
  auto append = [&](std::vector<double>& to, std::span<const double> from) {
    to.insert(to.end(), from.begin() + static_cast<std::ptrdiff_t>(k),
              from.begin() + static_cast<std::ptrdiff_t>(e));
  };
  append(wt_, chunk.time_s);
  // A later pass with a store reads the deviations back: the motion rows are not needed again.
  if (store_ == nullptr || pass_ == 0)
    for (std::size_t m = 0; m < nm_; ++m) append(wx_[m], chunk.motion[m]);
  if (reduce) {
    append(rtemp_, chunk.temp_c);
    append(rdtdt_, chunk.dtdt_c_per_s);
    for (std::size_t c = 0; c < nf_; ++c) append(rx_[c], chunk.channels[c]);
  }
  if (next_row_ + e == spans_[span_].end_row) CloseWindow();
  return e;
}

void MotionReductionStream::CloseWindow() {
  const std::size_t n = wt_.size();
  const bool stored = store_ != nullptr && pass_ > 0;  // the first pass's deviations, read back
  for (std::size_t m = 0; m < nm_ && stored; ++m) {
    dev_[m].resize(n);
    store_->ReadNext(dev_[m]);
  }
  ParallelFor(nm_, DefaultThreads(), [&](std::size_t m) {
    std::vector<float>& dev = dev_[m];
    if (!stored) {
      dev.resize(n);
      detail::WindowDeviations(wt_, wx_[m], scratch_->window[m], dev.data());
    }
    if (pass_ == 0) {
      // The pages' addresses in a local table: the loop then loads one pointer per deviation
      // (a page is made, rarely, when a deviation first falls in it).
      std::vector<std::vector<std::uint32_t>>& pages = pages_[m];
      std::array<std::uint32_t*, kPages> at{};
      for (std::size_t p = 0; p < kPages; ++p)
        if (!pages[p].empty()) at[p] = pages[p].data();
      for (float d : dev) {
        const std::uint32_t key = Bits(d) >> kLowBits;
        std::uint32_t*& page = at[key >> kPageBits];
        if (page == nullptr) [[unlikely]] {
          pages[key >> kPageBits].assign(std::size_t{1} << kPageBits, 0);
          page = pages[key >> kPageBits].data();
        }
        ++page[key & ((1u << kPageBits) - 1)];
      }
    } else if (pass_ == 1) {
      for (float d : dev)
        if ((Bits(d) >> kLowBits) == high_[m]) ++low_[m][Bits(d) & kLowMask];
    }
  });
  for (std::size_t m = 0; m < nm_ && store_ != nullptr && pass_ == 0; ++m) store_->Append(dev_[m]);
  if (ReductionPass()) {
    std::vector<std::uint8_t> flags(n, 0);
    for (std::size_t m = 0; m < nm_; ++m) {
      // Pass 2 flags beyond the interval and leaves open what lies in it; pass 3 is exact.
      const bool exact = pass_ == 2;
      const float hi = exact ? threshold_[m] : threshold_hi_[m];
      const float lo = exact ? threshold_[m] : threshold_lo_[m];
      if (std::isnan(hi)) continue;
      for (std::size_t i = 0; i < n; ++i) {
        const float d = dev_[m][i];
        if (d > hi) {
          ++summary_.flagged_per_channel[m];
          flags[i] = 1;
        } else if (d > lo) {
          ++undecided_;
        }
      }
    }
    Forward(flags);
  }
  wt_.clear();
  for (auto& x : wx_) x.clear();
}

// The window's rows to the reduction, the flagged ones left out.
void MotionReductionStream::Forward(const std::vector<std::uint8_t>& flags) {
  std::vector<std::span<const double>> x(rx_.begin(), rx_.end());
  for (std::uint8_t f : flags) summary_.rows_rejected += f;
  reducer_->Rows(window_first_, wt_.data(), rtemp_.data(), rdtdt_.data(), x, 0, wt_.size(),
                 flags.data());
  rtemp_.clear();
  rdtdt_.clear();
  for (auto& c : rx_) c.clear();
}

void MotionReductionStream::EndPass() {
  if (pass_ >= passes_ || next_row_ != rows_)
    throw std::invalid_argument("MotionReductionStream: a pass ended before its last row");
  const std::uint64_t k = summary_.rows_checked / 2;  // SpanMedian's rank
  const double ts = motion_options_.threshold_sigma;
  if (passes_ > 1 && pass_ == 0) {
    for (std::size_t m = 0; m < nm_; ++m) {
      const auto [bin, below] = BinOfRank(pages_[m], k);
      high_[m] = bin;
      below_[m] = below;
      // Any median in the bin gives a threshold in [lo, hi] (Threshold is monotone). The bin
      // holding 0 may mean no flagging at all: pass 2 flags nothing there (NaN), and only the
      // exact median tells whether a third pass must.
      const bool zero_bin = bin == 0;
      threshold_lo_[m] = zero_bin ? kNaNf : Threshold(FromBits(bin << kLowBits), ts);
      threshold_hi_[m] = zero_bin ? kNaNf : Threshold(FromBits((bin << kLowBits) | kLowMask), ts);
    }
    pages_.clear();
    pages_.shrink_to_fit();
  } else if (pass_ == 1) {
    bool open = undecided_ > 0;
    for (std::size_t m = 0; m < nm_; ++m) {
      const std::uint32_t low = BinOfRank(low_[m], k - below_[m]).first;
      const float median = FromBits((high_[m] << kLowBits) | low);
      summary_.robust_sigma[m] = kMadToSigma * static_cast<double>(median);
      // a noiseless channel cannot tell motion from signal: NaN, no flagging
      threshold_[m] = Threshold(median, ts);
      // a bin holding 0 flagged nothing in pass 2: exact when the median is 0
      if (high_[m] == 0 && !std::isnan(threshold_[m])) open = true;
    }
    low_.clear();
    if (open) {  // a third pass, with the exact thresholds
      passes_ = 3;
      reducer_.reset();
      summary_.rows_rejected = 0;
      summary_.flagged_per_channel.assign(nm_, 0);
    }
  }
  ++pass_;
  next_row_ = 0;
  span_ = 0;
  if (store_ != nullptr) store_->Rewind();
  if (pass_ == passes_ - 1 && !reducer_)
    reducer_ =
        std::make_unique<Reducer>(spans_, nf_, reduction_, first_segment_id_, first_block_id_);
}

void MotionReductionStream::Finish(int* next_segment_id, int* next_block_id,
                                   std::vector<FitData>* out) {
  if (pass_ != passes_)
    throw std::invalid_argument("MotionReductionStream: Finish before the last pass ended");
  reducer_->Finish(rows_, next_segment_id, next_block_id, out);
}

}  // namespace thermocal::models
