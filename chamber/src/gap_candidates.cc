#include "chamber/gap_candidates.h"

#include <algorithm>
#include <cstddef>

namespace thermocal::chamber {

void GapCandidates::Rebase() {
  const auto end = window_.begin() + static_cast<std::ptrdiff_t>(fill_);
  const auto mid = window_.begin() + static_cast<std::ptrdiff_t>(fill_ / 2);
  std::nth_element(window_.begin(), mid, end);
  base_ = 0.5 * *mid;
  fill_ = 0;
  in_window_ = 0;
  window_steps_ = std::min(2 * window_steps_, kWindowSteps);
  stride_ = std::max<std::size_t>(1, window_steps_ / kWindowSamples);
}

}  // namespace thermocal::chamber
