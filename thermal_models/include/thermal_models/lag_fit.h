#pragma once
/// \file lag_fit.h
/// \brief Fitting the thermal lag from a drive temperature (case, or chamber) to the measured
/// sensor (die) temperature, and predicting the sensor temperature from the drive.
///
/// ## Model
/// A chain of \f$n \in \{1, 2\}\f$ first-order nodes (thermal_chain.h) driven by the measured
/// drive \f$D(t)\f$ (piecewise linear between samples, gaps bridged by GapPolicy):
/// \f[
///   \dot T_i = \frac{T_{i-1} + q\,[i = n-1] - T_i}{\tau_i}, \quad T_{-1} = D, \qquad
///   \hat y(t) = T_{n-1}(t),
/// \f]
/// with time constants \f$\tau_i > 0\f$ [s] and the self-heating offset \f$q\f$ [°C] (at steady
/// state the sensor reads \f$D + q\f$). The initial state is the steady state at the first drive
/// value (default) or fitted (one temperature per node per log).
///
/// ## Fit
/// Least squares over all (decimated) samples of all logs,
/// \f$\min_\theta \sum_j (\hat y(t_j;\theta) - y_j)^2\f$, with
/// \f$\theta = (\ln\tau_0, \dots, \ln\tau_{n-1}, q\,[, T_i(t_0)\text{ per log}])\f$: the
/// log-parametrisation keeps every \f$\tau\f$ the integrator sees positive; \f$\ln\tau\f$ is also
/// bounded to \f$[\ln\tau_{min}, \ln(\tau_{max})]\f$. Ceres Levenberg–Marquardt with ONE residual
/// block per log whose Jacobian comes from the CVODES forward sensitivities
/// (\f$\partial\hat y/\partial\ln\tau = \tau\,\partial\hat y/\partial\tau\f$), never from numeric
/// differentiation. Starting point: a 1-node grid search over \f$\tau\f$ (q solved in closed form);
/// for two nodes \f$(0.7\,\tau^*, 0.3\,\tau^*)\f$ (the chain's low-frequency delay is
/// \f$\tau_0 + \tau_1\f$). On long logs a first solve on 6x longer blocks brings the start next
/// to the optimum, so that the solve on the requested blocks needs only a few iterations.
///
/// WARNING: the output of a chain of two first-order lags is symmetric in \f$(\tau_0, \tau_1)\f$
/// (the transfer function is \f$1/((1 + s\tau_0)(1 + s\tau_1))\f$): the ORDER of the two time
/// constants is not observable. With the steady-state initial state they are reported sorted,
/// largest first.
///
/// ## Decimation
/// Temperatures are slow: the fit runs on block averages over `decimate_s` (default 10 s,
/// i.e. 0.1 Hz) of time, drive and measured sensor temperature, blocks never crossing a break.
/// A block average is a moving average sampled once per block, and a moving average commutes with
/// the (linear, time-invariant) chain, so the only approximation is the piecewise-linear drive
/// between block means: an error of order \f$h^2 \ddot D / 8\f$, negligible for
/// \f$\tau \gg h\f$. tests/lag_fit_test.cc shows that 2 s and 10 s blocks give the same τ.
///
/// ## Uncertainty and refusals
/// Covariance \f$\sigma^2 (J^T J)^{-1}\f$ at the optimum (σ² = RSS / (m − p)), mapped to natural
/// units (\f$\mathrm{SE}(\tau) = \tau\,\mathrm{SE}(\ln\tau)\f$). It assumes independent block
/// residuals; residual correlation (quantised thermometers, model error) makes it optimistic.
/// The fit refuses (LagFitStatus::kNotObservable, with the reason) when the drive spans less than
/// `min_drive_span_c` (it never changes: τ is unobservable), when the Jacobian is rank deficient,
/// when a τ ran to its bound, or when a τ's relative standard error exceeds
/// `max_relative_std_error` (too little excitation, or a node the data does not support).
///
/// Units: seconds, degrees Celsius.

#include <Eigen/Core>

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "thermal_models/thermal_chain.h"

namespace thermocal::models {

/// Initial state of the chain at the first sample of each log.
enum class LagInitialState { kSteadyState, kFitted };
std::string_view ToString(LagInitialState s);  ///< "steady-state", "fitted"
std::optional<LagInitialState> LagInitialStateFromString(std::string_view s);

/// One measured run: drive and measured sensor temperature at the same times.
struct LagSeries {
  std::vector<double> time_s;    ///< strictly increasing, finite
  std::vector<double> drive_c;   ///< drive temperature (case or chamber) [degC]
  std::vector<double> sensor_c;  ///< measured sensor temperature [degC]; empty for prediction
  std::vector<std::size_t> break_rows;  ///< first row after each recorded time gap, sorted

  /// False (reason in *why) for size mismatches, non-finite values, times not increasing, bad
  /// break rows, fewer than 2 rows. `need_sensor`: sensor_c must be present.
  bool IsValid(std::string* why, bool need_sensor = true) const;
};

/// Block averages of a series: blocks of `block_s` seconds aligned on the start of each gap-free
/// stretch, never crossing a break. Each block gives the mean time, mean drive and mean sensor
/// temperature of its rows. `block_s == 0`: no decimation (the series itself).
struct DecimatedSeries {
  LagSeries series;                     ///< one row per block; break_rows in block indices
  std::vector<std::size_t> first_row;   ///< first input row of each block (+ one past the end)
  std::vector<double> stretch_first_s;  ///< time of the first input row of each stretch
  std::vector<double> stretch_last_s;   ///< ... and of its last row
};
DecimatedSeries Decimate(const LagSeries& in, double block_s);

/// Decimation blocks: 0 (none) or in [kMinDecimateS, kMaxDecimateS]. Temperatures change over
/// seconds to minutes, so a block shorter than 1 ms averages nothing (every row of a real log is
/// its own block), and one longer than a day leaves no blocks to fit; the range also keeps the
/// block count of any log a modest number.
inline constexpr double kMinDecimateS = 1e-3;
inline constexpr double kMaxDecimateS = 86400.0;
inline bool DecimationBlockOk(double block_s) {
  return block_s == 0.0 || (block_s >= kMinDecimateS && block_s <= kMaxDecimateS);
}

/// A fitted lag model, enough to predict the sensor temperature from a drive.
struct LagModel {
  std::vector<double> tau_s;    ///< 1 or 2 time constants [s], > 0
  double self_heating_c = 0.0;  ///< q [degC]
  double decimate_s = 10.0;     ///< block length used for prediction (0 = none) [s]
  GapPolicy gap_policy = GapPolicy::kInterpolate;

  int num_nodes() const { return static_cast<int>(tau_s.size()); }
  bool IsValid(std::string* why) const;
  /// The chain parameters (q on the last node), steady-state or `initial_c` initial state.
  ThermalChainParams ChainParams(std::vector<double> initial_c = {}) const;
};

/// Predicted sensor temperature at every row of `drive` (sensor_c ignored), starting from the
/// steady state at the first drive value. The chain runs on the block-averaged drive (the model's
/// decimate_s; each stretch extended linearly to its first and last row), and the prediction is
/// interpolated linearly to the rows — an error below \f$h^2 \max|\ddot T| / 8\f$ (e.g. 2e-3 °C
/// for h = 10 s, 1 °C/min ramps, τ = 100 s); with decimate_s = 0 it is the chain at every row.
/// Throws std::invalid_argument (invalid model or series) and SundialsError (failed integration);
/// the result is always finite.
std::vector<double> PredictLag(const LagModel& model, const LagSeries& drive,
                               const ThermalChainOptions& chain = {},
                               ThermalChainSummary* summary = nullptr);

struct LagFitOptions {
  int num_nodes = 1;  ///< 1 or 2
  LagInitialState initial_state = LagInitialState::kSteadyState;
  bool fit_self_heating = true;  ///< else q is held at 0
  double decimate_s = 10.0;      ///< block length [s] (0.1 Hz); 0 = fit every row; >= 0
  GapPolicy gap_policy = GapPolicy::kInterpolate;  ///< drive across recorded gaps
  std::vector<double> initial_tau_s;  ///< starting point (num_nodes values > 0); empty = automatic
  double min_drive_span_c = 2.0;      ///< refuse when the drive spans less [degC]; > 0
  double max_relative_std_error = 0.25;  ///< refuse a tau with a larger SE/tau; > 0
  double min_tau_s = 0.01;               ///< lower bound of every tau [s]; > 0
  double max_tau_factor = 10.0;        ///< upper bound of every tau: factor x the longest log; > 1
  int max_iterations = 100;            ///< Ceres iterations, >= 1
  double function_tolerance = 1e-10;   ///< Ceres relative cost decrease for convergence
  double parameter_tolerance = 1e-10;  ///< Ceres relative step for convergence
  /// Integrator options; `sensitivities` is set by the fitter. Tolerances 1e-6 (local errors
  /// ~1e-5 degC, far below the ~5e-3 degC noise of a 10 s block of a 0.02 degC thermometer). No
  /// stop times or reinitialisations at the drive samples (CVODE's error control resolves the
  /// kinks; stop times only at breaks), and the step controlled by the state alone (the
  /// sensitivities are corrected on the same steps but not in the error test): 2.5x fewer steps
  /// than stopping at every sample with sensitivity error control (tests/bench/lag_bench.cc).
  ThermalChainOptions chain = [] {
    ThermalChainOptions o;
    o.reinit_at_drive_samples = false;
    o.stop_at_drive_samples = false;
    o.sensitivity_error_control = false;
    o.rel_tol = 1e-6;
    o.abs_tol_c = 1e-6;
    return o;
  }();

  bool IsValid(std::string* why) const;
};

enum class LagFitStatus {
  kConverged,          ///< usable
  kNotObservable,      ///< refused: the data cannot determine the parameters (message says why)
  kNoConvergence,      ///< Ceres did not converge
  kIntegrationFailed,  ///< CVODES failed at the solution (message has the flag)
};
std::string_view ToString(LagFitStatus s);  ///< "converged", "not-observable", ...

struct LagFitSummary {
  LagFitStatus status = LagFitStatus::kNoConvergence;
  std::string message;            ///< reason for a refusal/failure, notes otherwise
  std::string ceres_termination;  ///< "CONVERGENCE", "NO_CONVERGENCE", "FAILURE", ...
  std::string ceres_message;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;  ///< Ceres 0.5 * sum r^2 [degC^2]
  long cost_evaluations = 0;  ///< chain integrations in the cost (with and without Jacobian)
  double solve_time_s = 0.0;  ///< wall time of the Ceres solve
  ThermalChainSummary chain;  ///< integrator statistics at the solution (summed over the logs)

  bool IsUsable() const { return status == LagFitStatus::kConverged; }
  std::string BriefReport() const;
};

/// Named layout of the lag fit's parameters (the way ThermalChainLayout owns the chain's).
///
/// The Ceres problem has, per log, one residual block over
/// - block kSharedBlock, size shared_size() = n + 1, shared by all logs:
///   \f$(\ln\tau_0, \dots, \ln\tau_{n-1}, q)\f$ at log_tau(i) and self_heating();
/// - block kInitialBlock, size initial_size() = n, one per log, only with LagInitialState::kFitted:
///   \f$T_0(t_0), \dots, T_{n-1}(t_0)\f$ at initial_node(i).
/// The stacked vector of all parameters (LagFitResult::names, values, covariance; the columns of
/// the fit's Jacobian) is the shared block, then the initial block of each log in turn:
/// log_tau(i), self_heating(), initial(log, i); size() in all. LagFitResult::values holds
/// \f$\tau_i\f$ (natural units) where the internal vector holds \f$\ln\tau_i\f$.
struct LagParameterLayout {
  static constexpr int kSharedBlock = 0;   ///< index of the shared block in a residual block
  static constexpr int kInitialBlock = 1;  ///< index of the per-log initial state (kFitted)

  int num_nodes = 1;
  bool initial_state_is_parameter = false;  ///< LagInitialState::kFitted
  std::size_t num_logs = 1;

  LagParameterLayout(int nodes, LagInitialState initial_state, std::size_t logs = 1)
      : num_nodes(nodes),
        initial_state_is_parameter(initial_state == LagInitialState::kFitted),
        num_logs(logs) {}

  int num_blocks() const { return initial_state_is_parameter ? 2 : 1; }  ///< per residual block
  int shared_size() const { return num_nodes + 1; }
  int initial_size() const { return initial_state_is_parameter ? num_nodes : 0; }
  int log_tau(int node) const { return node; }    ///< ln tau_node, in the shared block and stacked
  int self_heating() const { return num_nodes; }  ///< q, in the shared block and stacked
  int initial_node(int node) const { return node; }  ///< T_node(t0) in a log's initial block
  /// T_node(t0) of log `log` (0-based) in the stacked vector (kFitted only).
  int initial(std::size_t log, int node) const {
    return shared_size() + static_cast<int>(log) * num_nodes + node;
  }
  int size() const { return shared_size() + static_cast<int>(num_logs) * initial_size(); }
  /// Name of stacked index `index` in natural units: "tau_0_s", "self_heating_c",
  /// "log1_initial_0_c" (logs counted from 1).
  std::string Name(int index) const;

  /// The shared block from a model: (ln tau_i, q). Requires model.num_nodes() == num_nodes.
  std::vector<double> PackShared(const LagModel& model) const;
  /// tau_s (= exp) and self_heating_c of `model` from a shared block; other fields untouched.
  void UnpackShared(const double* shared, LagModel* model) const;
  /// The chain parameters of one residual block (`blocks` as Ceres passes them): q on the last
  /// node, the initial state from the initial block when it is a parameter.
  ThermalChainParams ChainParams(const double* const* blocks) const;
  /// The stacked internal vector from the shared block and the initial block of every log
  /// (`initial_blocks`: one block of initial_size() per log; ignored without kFitted).
  Eigen::VectorXd Stack(const std::vector<double>& shared,
                        const std::vector<std::vector<double>>& initial_blocks) const;
};

/// Per input log.
struct LagLogFit {
  std::size_t rows = 0;    ///< input rows
  std::size_t blocks = 0;  ///< decimated samples fitted
  double duration_s = 0.0;
  double drive_span_c = 0.0;      ///< max - min of the block-averaged drive
  std::vector<double> initial_c;  ///< fitted initial state (kFitted), else empty
  double block_rms_c = 0.0;       ///< RMS of (prediction - measured) over the blocks
  double row_rms_c = 0.0;         ///< RMS over the raw rows (PredictLag-style interpolation)
};

struct LagFitResult {
  LagModel model;
  LagInitialState initial_state = LagInitialState::kSteadyState;
  /// Parameters in natural units, in LagParameterLayout's stacked order: "tau_0_s", ...,
  /// "self_heating_c", then per log "log<L>_initial_<i>_c" (kFitted). q appears even when held at 0
  /// (then its standard error is 0).
  std::vector<std::string> names;
  Eigen::VectorXd values, std_errors;
  Eigen::MatrixXd covariance;     ///< natural units, same order as names
  double residual_sigma_c = 0.0;  ///< sqrt(RSS / (m - p)) over the blocks
  double prediction_rms_c = 0.0;  ///< RMS over all raw rows of all logs
  double condition_number = 0.0;  ///< of J (internal parametrisation)
  std::vector<LagLogFit> logs;
  LagFitSummary summary;
};

/// Fits the lag model to one or more runs (shared tau and q). Never throws for data that cannot
/// be fitted: the summary says why (IsUsable() false). Throws std::invalid_argument for invalid
/// options or series (a bug in the caller or a bad log).
LagFitResult FitLag(const std::vector<LagSeries>& logs, const LagFitOptions& options);

}  // namespace thermocal::models
