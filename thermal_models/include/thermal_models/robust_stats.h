#pragma once
/// \file robust_stats.h
/// \brief Robust statistics used wherever a noise level or a typical value must ignore outliers:
/// the median and the MAD-based sigma, with ONE convention for even lengths, and the Qn scale.
///
/// Median: the element at index n/2 of the sorted values, i.e. for even n the UPPER of the two
/// middle values (one std::nth_element, no averaging). The exact fast selections of motion
/// rejection (thermal_models/motion.h) give the same element. For the noise levels and typical
/// spacings it serves, the difference from the average of the two middles is a fraction of the
/// spread of the values divided by n.
///
/// MAD sigma: \f$\hat\sigma = k \cdot \mathrm{median}_i |x_i - \mathrm{median}(x)|\f$ with
/// \f$k = 1/\Phi^{-1}(3/4) = 1.4826\f$ (kMadToSigma), consistent for the standard deviation of
/// Gaussian noise and insensitive to up to half the values being outliers.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <unordered_map>
#include <utility>
#include <vector>

namespace thermocal::models {

/// 1 / Phi^{-1}(0.75): median absolute deviation -> standard deviation for Gaussian noise.
inline constexpr double kMadToSigma = 1.4826;

/// Median of `v` by the convention above (element n/2 in order); reorders `v`. NaN when empty.
inline double MedianInPlace(std::span<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// Median of a copy of `v` (see MedianInPlace).
inline double Median(std::vector<double> v) { return MedianInPlace(v); }

/// kMadToSigma * median |x - median(x)| of `v`; reorders and overwrites `v`. NaN when empty.
inline double MadSigmaInPlace(std::span<double> v) {
  const double med = MedianInPlace(v);
  for (double& x : v) x = std::abs(x - med);
  return kMadToSigma * MedianInPlace(v);
}

/// MAD sigma of a copy of `v` (see MadSigmaInPlace).
inline double MadSigma(std::vector<double> v) { return MadSigmaInPlace(v); }

/// Rousseeuw and Croux's Qn scale (J. Am. Stat. Assoc. 88 (1993) 1273): the k-th smallest of the
/// n(n-1)/2 distances |x_i - x_j|, i < j, with h = n/2 + 1 and k = h(h-1)/2, times 2.2219 and the
/// small-sample factor c_n (the paper's: tabulated for n <= 9, then n / (n + 1.4) for odd n and
/// n / (n + 3.8) for even n), consistent for the standard deviation of Gaussian values. Like the
/// MAD it ignores up to half the values being outliers, but it is about twice as efficient
/// (82 % against 37 % for Gaussian values), which matters most for the few values of a small
/// fleet (thermal_models/fleet_outliers.h). O(n^2) time and memory; NaN for fewer than 2 values.
inline double QnSigma(std::span<const double> v) {
  const std::size_t n = v.size();
  if (n < 2) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> d;
  d.reserve(n * (n - 1) / 2);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) d.push_back(std::abs(v[i] - v[j]));
  const std::size_t h = n / 2 + 1, k = h * (h - 1) / 2;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k - 1), d.end());
  constexpr double kSmall[] = {0.399, 0.994, 0.512, 0.844, 0.611, 0.857, 0.669, 0.872};
  const double x = static_cast<double>(n);
  const double c = n <= 9 ? kSmall[n - 2] : (n % 2 ? x / (x + 1.4) : x / (x + 3.8));
  return 2.2219 * c * d[k - 1];
}

/// A deterministic, bounded sample of a stream of values for a median or MAD taken after the
/// stream (validate of a log longer than memory): every value while at most `cap` have come; when
/// the sample is full, every other kept value is dropped and the stride doubles, so it holds the
/// values at stream indices 0, s, 2s, ... (s a power of 2), between cap / 2 and cap of them, spread
/// evenly over the stream. With no more than `cap` values it is the stream itself, in order (a
/// median of it is then the stream's, exactly); beyond, the median of the thinned sample (of n'
/// >= cap / 2 of the n values) differs from the stream's by its sampling error, about
/// 1.25 sigma sqrt(1/n' - 1/n) for Gaussian values (1.17 sqrt(1/n' - 1/n) relative for a MAD
/// sigma).
class StridedSample {
 public:
  explicit StridedSample(std::size_t cap = std::numeric_limits<std::size_t>::max())
      : cap_(std::max<std::size_t>(cap, 2)) {}
  void Add(double x) {
    if ((seen_++ & (stride_ - 1)) != 0) return;  // stride_ is a power of 2
    if (values_.size() == cap_) {
      std::size_t k = 0;
      for (std::size_t i = 0; i < values_.size(); i += 2) values_[k++] = values_[i];
      values_.resize(k);
      stride_ *= 2;
      if (((seen_ - 1) & (stride_ - 1)) != 0) return;
    }
    values_.push_back(x);
  }
  std::size_t seen() const { return seen_; }      ///< values added
  std::size_t stride() const { return stride_; }  ///< 1 while the sample is the stream
  /// The kept values, in stream order (a median may reorder them).
  std::vector<double>& values() { return values_; }

 private:
  std::size_t cap_, seen_ = 0, stride_ = 1;
  std::vector<double> values_;
};

/// The counts of the distinct values of a stream of doubles that mostly repeat, such as the time
/// steps of a clocked log (about 32 bytes per distinct value: a clocked log has tens to
/// thousands). A value is counted under the hash map's equality (0.0 and -0.0 together); a small
/// direct-mapped cache of the recent values' bit patterns takes nearly every value without hashing
/// (the steps of a log printed in decimal alternate between a few neighbouring doubles).
class DistinctCounts {
 public:
  DistinctCounts() = default;
  DistinctCounts(const DistinctCounts&) = delete;  // the cache points into counts_
  DistinctCounts& operator=(const DistinctCounts&) = delete;
  void Add(double x) {
    ++n_;
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    // Fibonacci hashing: every bit of the value moves the slot.
    Slot& s = cache_[(bits * 0x9E3779B97F4A7C15ull) >> (64 - kSlotBits)];
    if (s.count == nullptr || s.bits != bits) {
      s.count = &counts_[x];  // references to elements survive rehashing
      s.bits = bits;
    }
    ++*s.count;
  }
  /// Values added, repeats included.
  std::uint64_t count() const { return n_; }
  /// The distinct values and their counts, ascending.
  std::vector<std::pair<double, std::uint64_t>> Sorted() const {
    std::vector<std::pair<double, std::uint64_t>> sorted(counts_.begin(), counts_.end());
    std::sort(sorted.begin(), sorted.end());
    return sorted;
  }
  /// The value at 0-based position `pos` of every value added in ascending order (the last
  /// when pos is past the end), from Sorted().
  static double At(const std::vector<std::pair<double, std::uint64_t>>& sorted, std::uint64_t pos) {
    std::uint64_t below = 0;
    for (const auto& [value, count] : sorted) {
      if (pos < below + count) return value;
      below += count;
    }
    return sorted.back().first;
  }

 private:
  static constexpr int kSlotBits = 4;
  static constexpr std::size_t kSlots = std::size_t{1} << kSlotBits;
  struct Slot {
    std::uint64_t bits = 0;
    std::uint64_t* count = nullptr;
  };
  std::unordered_map<double, std::uint64_t> counts_;
  std::array<Slot, kSlots> cache_{};
  std::uint64_t n_ = 0;
};

/// The median (MedianInPlace's element n/2 in order) of a stream of values that mostly repeat,
/// such as the time steps of a clocked log, exactly, from the counts of its distinct values
/// (DistinctCounts; chamber's reader lists its median step the same way).
class CountedMedian {
 public:
  void Add(double x) { counts_.Add(x); }
  std::size_t count() const { return counts_.count(); }
  /// NaN when empty.
  double Median() const {
    if (counts_.count() == 0) return std::numeric_limits<double>::quiet_NaN();
    return DistinctCounts::At(counts_.Sorted(), counts_.count() / 2);
  }

 private:
  DistinctCounts counts_;
};

}  // namespace thermocal::models
