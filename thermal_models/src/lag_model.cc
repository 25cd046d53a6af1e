#include "thermal_models/lag_fit.h"

#include "lag_internal.h"
#include "thermal_models/check.h"
#include "thermal_models/lag_rows.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>

// The lag model without the fit (no Ceres here): names, series checks, decimation, the model's
// checks and prediction, the options' checks and the summary. Fitting is lag_fit.cc (with its
// stages in lag_fit_start.cc, lag_fit_solve.cc, lag_covariance.cc).

namespace thermocal::models {

std::string_view ToString(LagInitialState s) {
  switch (s) {
    case LagInitialState::kSteadyState:
      return "steady-state";
    case LagInitialState::kFitted:
      return "fitted";
  }
  return "steady-state";
}

std::optional<LagInitialState> LagInitialStateFromString(std::string_view s) {
  if (s == "steady-state") return LagInitialState::kSteadyState;
  if (s == "fitted") return LagInitialState::kFitted;
  return std::nullopt;
}

std::string_view ToString(LagFitStatus s) {
  switch (s) {
    case LagFitStatus::kConverged:
      return "converged";
    case LagFitStatus::kNotObservable:
      return "not-observable";
    case LagFitStatus::kNoConvergence:
      return "no-convergence";
    case LagFitStatus::kIntegrationFailed:
      return "integration-failed";
  }
  return "no-convergence";
}

// ---------------------------------------------------------------------------------------------
// Series and decimation

bool LagSeries::IsValid(std::string* why, bool need_sensor) const {
  auto fail = [&](std::string msg) {
    if (why) *why = std::move(msg);
    return false;
  };
  const std::size_t n = time_s.size();
  if (n < 2) return fail(fmt::format("lag series: {} rows, need >= 2", n));
  if (drive_c.size() != n)
    return fail(fmt::format("lag series: {} drive values for {} times", drive_c.size(), n));
  if (need_sensor && sensor_c.size() != n)
    return fail(fmt::format("lag series: {} sensor values for {} times", sensor_c.size(), n));
  if (!sensor_c.empty() && sensor_c.size() != n)
    return fail(fmt::format("lag series: {} sensor values for {} times", sensor_c.size(), n));
  for (std::size_t j = 0; j < n; ++j) {
    if (!std::isfinite(time_s[j]) || !std::isfinite(drive_c[j]) ||
        (!sensor_c.empty() && !std::isfinite(sensor_c[j])))
      return fail(fmt::format("lag series: row {} is not finite", j));
    if (j > 0 && !(time_s[j] > time_s[j - 1]))
      return fail(fmt::format("lag series: time not strictly increasing at row {} ({} after {})", j,
                              time_s[j], time_s[j - 1]));
  }
  for (std::size_t b = 0; b < break_rows.size(); ++b) {
    if (break_rows[b] == 0 || break_rows[b] >= n)
      return fail(fmt::format("lag series: break row {} outside (0, {})", break_rows[b], n));
    if (b > 0 && break_rows[b] <= break_rows[b - 1])
      return fail("lag series: break rows not strictly increasing");
  }
  return true;
}

DecimatedSeries Decimate(const LagSeries& in, double block_s) {
  std::string why;
  if (!in.IsValid(&why, false)) throw std::invalid_argument(why);
  Decimator d(block_s, in.break_rows, !in.sensor_c.empty());
  d.Add(LagChunk{in.time_s, in.drive_c, in.sensor_c, 0});
  return d.Finish();
}

// ---------------------------------------------------------------------------------------------
// Model and prediction

bool LagModel::IsValid(std::string* why) const {
  auto fail = [&](std::string msg) {
    if (why) *why = std::move(msg);
    return false;
  };
  if (tau_s.size() != 1 && tau_s.size() != 2)
    return fail(fmt::format("lag model: {} nodes, must be 1 or 2", tau_s.size()));
  for (std::size_t i = 0; i < tau_s.size(); ++i)
    if (!(std::isfinite(tau_s[i]) && tau_s[i] > 0.0))
      return fail(fmt::format("lag model: tau_{}_s = {} must be finite and > 0", i, tau_s[i]));
  if (!std::isfinite(self_heating_c))
    return fail(fmt::format("lag model: self_heating_c = {} is not finite", self_heating_c));
  if (!DecimationBlockOk(decimate_s))
    return fail(fmt::format("lag model: decimate_s = {} must be 0 (none) or in [{}, {}] s",
                            decimate_s, kMinDecimateS, kMaxDecimateS));
  return true;
}

ThermalChainParams LagModel::ChainParams(std::vector<double> initial_c) const {
  ThermalChainParams p;
  p.tau_s = tau_s;
  p.self_heating_c = self_heating_c;
  p.self_heating_node = num_nodes() - 1;
  p.initial_c = std::move(initial_c);
  return p;
}

namespace {

/// Rows of the stretches of a series: [begin, end) pairs.
std::vector<std::pair<std::size_t, std::size_t>> Stretches(std::size_t n,
                                                           const std::vector<std::size_t>& breaks) {
  std::vector<std::pair<std::size_t, std::size_t>> s;
  std::size_t begin = 0;
  for (std::size_t b : breaks) {
    s.emplace_back(begin, b);
    begin = b;
  }
  s.emplace_back(begin, n);
  return s;
}

/// The drive the decimated prediction integrates: the block means as knots, each stretch of
/// `in` extended linearly to its first and last row, with the first knot of every stretch.
struct BlockKnots {
  DriveSignal drive;
  std::vector<std::size_t> stretch_begin;  ///< first knot of each stretch (+ one past the end)
};

BlockKnots KnotsFromBlocks(const DecimatedSeries& dec) {
  BlockKnots knots;
  DriveSignal& drive = knots.drive;
  const LagSeries& blocks = dec.series;
  const auto block_stretches = Stretches(blocks.time_s.size(), blocks.break_rows);
  THERMOCAL_CHECK(dec.stretch_first_s.size() == block_stretches.size(),
                  "{} row stretches, {} blocks", dec.stretch_first_s.size(),
                  block_stretches.size());
  auto extrapolate = [&](std::size_t a, std::size_t b, double t) {
    if (a == b) return blocks.drive_c[a];
    const double slope =
        (blocks.drive_c[b] - blocks.drive_c[a]) / (blocks.time_s[b] - blocks.time_s[a]);
    return blocks.drive_c[a] + slope * (t - blocks.time_s[a]);
  };
  for (std::size_t s = 0; s < block_stretches.size(); ++s) {
    const auto [b0, b1] = block_stretches[s];
    const double first_s = dec.stretch_first_s[s], last_s = dec.stretch_last_s[s];
    knots.stretch_begin.push_back(drive.time_s.size());
    if (s > 0) drive.break_rows.push_back(drive.time_s.size());
    const std::size_t b_second = std::min(b0 + 1, b1 - 1);
    if (first_s < blocks.time_s[b0]) {
      drive.time_s.push_back(first_s);
      drive.temp_c.push_back(extrapolate(b0, b_second, first_s));
    }
    for (std::size_t b = b0; b < b1; ++b) {
      drive.time_s.push_back(blocks.time_s[b]);
      drive.temp_c.push_back(blocks.drive_c[b]);
    }
    const std::size_t b_last = b1 - 1, b_prev = b1 >= b0 + 2 ? b1 - 2 : b1 - 1;
    if (last_s > blocks.time_s[b_last]) {
      drive.time_s.push_back(last_s);
      drive.temp_c.push_back(extrapolate(b_last, b_prev, last_s));
    }
  }
  knots.stretch_begin.push_back(drive.time_s.size());
  return knots;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// LagPrediction: the chain on the block means once, the rows interpolated pass after pass.

LagPrediction::LagPrediction(const LagModel& model, const DecimatedSeries& blocks,
                             std::vector<std::size_t> break_rows, std::vector<double> initial_c,
                             const ThermalChainOptions& chain, ThermalChainSummary* summary)
    : breaks_(std::move(break_rows)) {
  std::string why;
  if (!model.IsValid(&why)) throw std::invalid_argument(why);
  if (model.decimate_s == 0.0)
    throw std::invalid_argument("lag prediction without decimation needs the rows");
  const ThermalChainParams params = model.ChainParams(std::move(initial_c));
  if (!params.IsValid(&why)) throw std::invalid_argument(why);
  const int last = model.num_nodes() - 1;
  BlockKnots knots = KnotsFromBlocks(blocks);
  stretch_begin_ = std::move(knots.stretch_begin);
  if (knots.drive.time_s.size() < 2) {
    // A single row: the steady state at its drive (its block's mean is its value), or the given
    // initial state, is the prediction.
    if (blocks.series.drive_c.empty()) throw std::invalid_argument("lag prediction: no rows");
    single_c_ = params.initial_c.empty() ? params.SteadyState(blocks.series.drive_c[0])[last]
                                         : params.initial_c[last];
    knot_s_ = std::move(knots.drive.time_s);
    return;
  }
  ThermalChainOptions options = chain;
  options.sensitivities = false;
  options.gap_policy = model.gap_policy;
  // A break at a knot index that is out of range cannot happen: every stretch has >= 1 knot.
  const ThermalChainResult r =
      SimulateThermalChain(knots.drive, params, knots.drive.time_s, options);
  if (summary) *summary = r.summary;
  knot_s_ = std::move(knots.drive.time_s);
  knot_c_.resize(knot_s_.size());
  for (std::size_t k = 0; k < knot_c_.size(); ++k)
    knot_c_[k] = r.temp_c(static_cast<Eigen::Index>(k), last);
}

// The prediction at row j (rows in order from 0) at time t: linear between the knots of its
// stretch (a stretch of one knot: that knot's value).
double LagPrediction::Cursor::At(std::size_t j, double t) {
  const LagPrediction& p = *p_;
  if (p.knot_c_.empty()) return p.single_c_;
  if (j == 0 || (next_break_ < p.breaks_.size() && p.breaks_[next_break_] == j)) {
    if (j > 0) {
      ++next_break_;
      ++stretch_;
    }
    k_ = p.stretch_begin_[stretch_];
    k1_ = p.stretch_begin_[stretch_ + 1];
  }
  const std::vector<double>& knot_s = p.knot_s_;
  while (k_ + 2 < k1_ && knot_s[k_ + 1] < t) ++k_;
  if (k_ + 1 >= k1_) return p.knot_c_[k_];  // single knot
  const double ta = knot_s[k_], tb = knot_s[k_ + 1];
  const double w = std::clamp((t - ta) / (tb - ta), 0.0, 1.0);
  return (1.0 - w) * p.knot_c_[k_] + w * p.knot_c_[k_ + 1];
}

void LagPrediction::Cursor::Predict(std::span<const double> time_s, std::size_t first_row,
                                    std::span<double> out) {
  if (first_row != row_ || out.size() != time_s.size())
    throw std::logic_error(fmt::format("lag prediction: rows from {} asked, {} expected",
                                       first_row, row_));
  for (std::size_t k = 0; k < out.size(); ++k) {
    out[k] = At(first_row + k, time_s[k]);
    if (!std::isfinite(out[k]))
      throw std::runtime_error(
          fmt::format("lag prediction: non-finite temperature at row {} (t = {} s)",
                      first_row + k, time_s[k]));
  }
  row_ += out.size();
}

namespace detail {

void PredictRows(const LagModel& model, const LagRows& rows, const DecimatedSeries* blocks,
                 std::vector<double> initial_c, const ThermalChainOptions& chain,
                 ThermalChainSummary* summary, const RowPredictions& f) {
  std::vector<double> pred;
  if (model.decimate_s > 0.0) {  // the chain on the block means, the rows interpolated
    const LagPrediction prediction(model, *blocks, rows.break_rows(), std::move(initial_c), chain,
                                   summary);
    LagPrediction::Cursor at = prediction.Begin();
    rows.Visit([&](const LagChunk& c) {
      pred.resize(c.time_s.size());
      at.Predict(c.time_s, c.first_row, pred);
      f(c, pred);
    });
    return;
  }
  // Without decimation: the chain at every row, the rows in memory.
  std::string why;
  if (!model.IsValid(&why)) throw std::invalid_argument(why);
  const ThermalChainParams params = model.ChainParams(std::move(initial_c));
  if (!params.IsValid(&why)) throw std::invalid_argument(why);
  const LagSeries* in = rows.series();
  if (!in) throw std::invalid_argument("lag prediction without decimation needs the rows");
  ThermalChainOptions options = chain;
  options.sensitivities = false;
  options.gap_policy = model.gap_policy;
  const int last = model.num_nodes() - 1;
  DriveSignal drive{in->time_s, in->drive_c, in->break_rows};
  const ThermalChainResult r = SimulateThermalChain(drive, params, in->time_s, options);
  if (summary) *summary = r.summary;
  pred.resize(in->time_s.size());
  for (std::size_t j = 0; j < pred.size(); ++j) {
    pred[j] = r.temp_c(static_cast<Eigen::Index>(j), last);
    if (!std::isfinite(pred[j]))
      throw std::runtime_error(fmt::format(
          "lag prediction: non-finite temperature at row {} (t = {} s)", j, in->time_s[j]));
  }
  f(LagChunk{in->time_s, in->drive_c, in->sensor_c, 0}, pred);
}

std::vector<double> PredictLagRows(const LagModel& model, const LagSeries& in,
                                   std::vector<double> initial_c, const ThermalChainOptions& chain,
                                   ThermalChainSummary* summary) {
  std::string why;
  if (!model.IsValid(&why)) throw std::invalid_argument(why);
  if (!in.IsValid(&why, false)) throw std::invalid_argument(why);
  const SeriesRows rows(in);
  std::optional<DecimatedSeries> blocks;
  if (model.decimate_s > 0.0) blocks = Decimate(in, model.decimate_s);
  std::vector<double> out;
  out.reserve(in.time_s.size());
  PredictRows(model, rows, blocks ? &*blocks : nullptr, std::move(initial_c), chain, summary,
              [&](const LagChunk&, std::span<const double> pred) {
                out.insert(out.end(), pred.begin(), pred.end());
              });
  return out;
}

}  // namespace detail

std::vector<double> PredictLag(const LagModel& model, const LagSeries& drive,
                               const ThermalChainOptions& chain, ThermalChainSummary* summary) {
  return detail::PredictLagRows(model, drive, {}, chain, summary);
}

// ---------------------------------------------------------------------------------------------
// Options

bool LagFitOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string msg) {
    if (why) *why = std::move(msg);
    return false;
  };
  if (num_nodes != 1 && num_nodes != 2)
    return fail(fmt::format("num_nodes = {} must be 1 or 2", num_nodes));
  if (!DecimationBlockOk(decimate_s))
    return fail(fmt::format("decimate_s = {} must be 0 (none) or in [{}, {}] s", decimate_s,
                            kMinDecimateS, kMaxDecimateS));
  if (!initial_tau_s.empty()) {
    if (static_cast<int>(initial_tau_s.size()) != num_nodes)
      return fail(
          fmt::format("initial_tau_s has {} values for {} nodes", initial_tau_s.size(), num_nodes));
    for (double t : initial_tau_s)
      if (!(std::isfinite(t) && t > 0.0))
        return fail(fmt::format("initial_tau_s value {} must be finite and > 0", t));
  }
  if (!(min_drive_span_c > 0.0 && std::isfinite(min_drive_span_c)))
    return fail(fmt::format("min_drive_span_c = {} must be finite and > 0", min_drive_span_c));
  if (!(max_relative_std_error > 0.0))
    return fail(fmt::format("max_relative_std_error = {} must be > 0", max_relative_std_error));
  if (!(min_tau_s > 0.0 && std::isfinite(min_tau_s)))
    return fail(fmt::format("min_tau_s = {} must be finite and > 0", min_tau_s));
  if (!(max_tau_factor > 1.0 && std::isfinite(max_tau_factor)))
    return fail(fmt::format("max_tau_factor = {} must be finite and > 1", max_tau_factor));
  if (max_iterations < 1)
    return fail(fmt::format("max_iterations = {} must be >= 1", max_iterations));
  if (!(function_tolerance > 0.0) || !(parameter_tolerance > 0.0))
    return fail("function_tolerance and parameter_tolerance must be > 0");
  std::string chain_why;
  if (!chain.IsValid(&chain_why)) return fail("chain: " + chain_why);
  return true;
}

std::string LagFitSummary::BriefReport() const {
  return fmt::format(
      "lag fit: {} ({}), Ceres {} after {} iterations, cost {:.6g} -> {:.6g}, "
      "{} chain integrations, {:.3f} s{}{}",
      ToString(status), IsUsable() ? "usable" : "not usable", ceres_termination, iterations,
      initial_cost, final_cost, cost_evaluations, solve_time_s, message.empty() ? "" : ": ",
      message);
}

}  // namespace thermocal::models
