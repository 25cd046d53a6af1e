#pragma once
// Private to the chamber library: the smoothing of one piece of a gap-free stretch
// (derivative.cc), shared by SmoothDerivative (pieces on threads) and SmoothDerivativeStream
// (pieces as the rows arrive).
#include <cstddef>
#include <span>

#include "chamber/derivative.h"

namespace thermocal::chamber::detail {

/// Smooths rows [from, to) of the gap-free stretch [begin, end) of (t, y), into out.value[i] and
/// out.derivative[i] (sized at least `to`). `from` is `begin` or a row where one run over the
/// stretch re-anchors (|t[from] - anchor| > h, the anchor following the same rule from t[begin]):
/// then only rows with t within h of [t[from], t[to - 1]] (and one before the window of `from`)
/// are read, and the values are bit for bit those of one run over the whole stretch. h is half
/// the window.
void SmoothStretch(std::span<const double> t, std::span<const double> y, std::size_t begin,
                   std::size_t end, std::size_t from, std::size_t to, double h, int order,
                   SmoothedSignal& out);

}  // namespace thermocal::chamber::detail
