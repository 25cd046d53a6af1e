#pragma once
/// \file thermal_chain.h
/// \brief Forward thermal lag model: a chain of first-order nodes driven by a temperature signal,
/// integrated with SUNDIALS CVODES, with optional forward sensitivities.
///
/// ## Model
/// Nodes \f$i = 0 \dots n-1\f$ (e.g. chamber air → case → die → structure, any subset), driven by
/// \f$T_{-1}(t) = D(t)\f$, the drive signal:
/// \f[
///   \dot T_i = \frac{T_{i-1} + q\,[i = k] - T_i}{\tau_i}, \qquad \tau_i > 0 \;[\mathrm{s}]
/// \f]
/// \f$q\f$ is the self-heating offset [°C]. It enters the equation of node \f$k\f$
/// (`self_heating_node`, default 0) as an offset on that node's input, so at steady state
/// \f$T_i = D\f$ for \f$i < k\f$ and \f$T_i = D + q\f$ for \f$i \ge k\f$: the node where the
/// dissipated power is (the die) and everything downstream of it sit \f$q\f$ above the drive.
///
/// ## Drive
/// Samples \f$(t_j, D_j)\f$ with strictly increasing times; \f$D(t)\f$ is the piecewise-linear
/// interpolant. The drive has a kink at every sample. By default (`stop_at_drive_samples`) the
/// integrator never steps across one: every sample is a CVODE stop time (`CVodeSetStopTime`), and
/// by default CVODE is also reinitialised there (`reinit_at_drive_samples`), restarting its
/// multistep history. With `stop_at_drive_samples = false` (and no reinitialisation) the RHS
/// evaluates the interpolant at any t and the stop times are only the breaks and the end of the
/// drive: CVODE's error control alone decides how finely a kink is resolved, and the outputs are
/// interpolated by CVODE (CV_NORMAL) — far fewer, longer steps on a densely sampled drive.
/// Breaks (`break_rows`: the first sample after a recorded time gap) are always reinitialisation
/// points (and so stop times). Across a gap \f$(t_{b-1}, t_b)\f$ the drive is, by `GapPolicy`:
/// - `kInterpolate` (default): the straight line between the two samples — the physical system
///   keeps evolving during the gap and the straight line is the least-assuming drive;
/// - `kHold`: held at \f$D_{b-1}\f$ until \f$t_b\f$, where it jumps to \f$D_b\f$ (the state is
///   continuous; only the drive jumps).
///
/// ## Initial state
/// Either the steady state at the first drive value (\f$T_i(t_0) = D_0 + q\,[i \ge k]\f$) or given
/// explicitly (`initial_c`, one value per node).
///
/// ## Sensitivities
/// With `ThermalChainOptions::sensitivities`, CVODES integrates the forward sensitivities
/// \f$s_p = \partial T / \partial p\f$ with the analytic sensitivity RHS
/// \f$\dot s_p = J s_p + \partial f / \partial p\f$ (CVodeSensInit1; staggered corrector and
/// sensitivities in the error test by default, see `sensitivity_method` and
/// `sensitivity_error_control`), for the
/// parameters in ThermalChainLayout order: \f$\tau_0..\tau_{n-1}\f$, \f$q\f$, and — only when the
/// initial state is given — \f$T_0(t_0)..T_{n-1}(t_0)\f$. With the steady-state initial state,
/// \f$s_q(t_0) = [i \ge k]\f$ and \f$s_\tau(t_0) = 0\f$. For a log-parametrised fit use
/// \f$\partial T/\partial\ln\tau = \tau\,\partial T/\partial\tau\f$.
///
/// Units: seconds, degrees Celsius.

#include <Eigen/Core>

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "thermal_models/sundials_error.h"

namespace thermocal::models {

/// How the drive is bridged across a break (time gap).
enum class GapPolicy { kInterpolate, kHold };
std::string_view ToString(GapPolicy p);  ///< "interpolate", "hold"
std::optional<GapPolicy> GapPolicyFromString(std::string_view s);

/// CVODE linear multistep method.
enum class IntegratorMethod { kBdf, kAdams };
std::string_view ToString(IntegratorMethod m);  ///< "bdf", "adams"
std::optional<IntegratorMethod> IntegratorMethodFromString(std::string_view s);

/// How CVODES corrects the forward sensitivities (the `ism` of CVodeSensInit1).
enum class SensitivityMethod { kStaggered, kSimultaneous };
std::string_view ToString(SensitivityMethod m);  ///< "staggered", "simultaneous"
std::optional<SensitivityMethod> SensitivityMethodFromString(std::string_view s);

/// The drive temperature signal D(t), piecewise linear between samples.
struct DriveSignal {
  std::vector<double> time_s;  ///< strictly increasing, finite
  std::vector<double> temp_c;  ///< same size (>= 2), finite
  std::vector<std::size_t>
      break_rows;  ///< first sample of each new gap-free stretch; sorted, in (0, n)

  bool IsValid(std::string* why) const;
  /// D(t) for t in [time_s.front(), time_s.back()] under `policy` (clamped outside).
  double At(double t_s, GapPolicy policy = GapPolicy::kInterpolate) const;
};

/// Parameters of the chain. Sensitivity parameters are laid out as in ThermalChainLayout.
struct ThermalChainParams {
  std::vector<double> tau_s;    ///< one time constant per node [s], each > 0 and finite
  double self_heating_c = 0.0;  ///< q [degC], finite
  int self_heating_node = 0;    ///< k, the node whose input carries q; 0 <= k < n
  std::vector<double>
      initial_c;  ///< empty: steady state at the first drive value; else one per node

  int num_nodes() const { return static_cast<int>(tau_s.size()); }
  bool IsValid(std::string* why) const;
  /// Steady state of every node for a constant drive `drive_c`.
  std::vector<double> SteadyState(double drive_c) const;
};

/// Named layout of the sensitivity parameter vector p.
struct ThermalChainLayout {
  int num_nodes = 0;
  bool initial_state_is_parameter = false;  ///< true when ThermalChainParams::initial_c is given

  explicit ThermalChainLayout(const ThermalChainParams& p)
      : num_nodes(p.num_nodes()), initial_state_is_parameter(!p.initial_c.empty()) {}
  int tau(int node) const { return node; }                      ///< index of tau_node
  int self_heating() const { return num_nodes; }                ///< index of q
  int initial(int node) const { return num_nodes + 1 + node; }  ///< index of T_node(t0), if present
  int size() const { return num_nodes + 1 + (initial_state_is_parameter ? num_nodes : 0); }
  /// Parameter name for reports: "tau_0_s", "self_heating_c", "initial_1_c".
  std::string Name(int index) const;
  /// p in layout order from the parameter struct.
  std::vector<double> ToVector(const ThermalChainParams& params) const;
};

/// Right-hand side f(t, T) of the chain for a given drive value, templated on the scalar (double
/// or ceres::Jet): dT_i/dt = (T_{i-1} + q [i = k] - T_i) / tau_i with T_{-1} = drive.
template <typename T>
void ThermalChainRhs(const T& drive_c, const T* temp_c, const T* tau_s, const T& self_heating_c,
                     int self_heating_node, int num_nodes, T* dtemp_dt) {
  for (int i = 0; i < num_nodes; ++i) {
    T input = i == 0 ? drive_c : temp_c[i - 1];
    if (i == self_heating_node) input += self_heating_c;
    dtemp_dt[i] = (input - temp_c[i]) / tau_s[i];
  }
}

struct ThermalChainOptions {
  IntegratorMethod method =
      IntegratorMethod::kBdf;  ///< BDF suits the stiff case tau << sample spacing
  double rel_tol = 1e-8;       ///< CVODE relative tolerance, in (0, 1)
  double abs_tol_c = 1e-8;     ///< CVODE absolute tolerance [degC], > 0
  long max_steps = 100000;     ///< CVodeSetMaxNumSteps: steps allowed per output interval, >= 1
  double max_step_s = 0.0;     ///< CVodeSetMaxStep; 0 = unlimited, else > 0
  bool reinit_at_drive_samples = true;  ///< CVodeReInit at every drive sample (else only at breaks)
  /// CVodeSetStopTime at every drive sample, so that no step crosses a kink of the drive (implied
  /// by reinit_at_drive_samples). false: stop times only at breaks and at the end of the drive.
  bool stop_at_drive_samples = true;
  /// CVODES corrector for the sensitivities (CVodeSensInit1 / CVodeSensReInit).
  SensitivityMethod sensitivity_method = SensitivityMethod::kStaggered;
  /// CVodeSetSensErrCon: include the sensitivities in the local error test (else only the state
  /// controls the step; the sensitivities are still corrected to convergence on those steps).
  bool sensitivity_error_control = true;
  GapPolicy gap_policy = GapPolicy::kInterpolate;  ///< drive across breaks
  bool sensitivities = false;  ///< also integrate dT/dp for p in ThermalChainLayout order

  bool IsValid(std::string* why) const;
};

/// Integrator statistics (summed over reinitialisations).
struct ThermalChainSummary {
  long steps = 0;                ///< CVodeGetNumSteps
  long rhs_evals = 0;            ///< CVodeGetNumRhsEvals
  long sens_rhs_evals = 0;       ///< CVodeGetSensNumRhsEvals (0 without sensitivities)
  long reinits = 0;              ///< CVodeReInit calls
  long error_test_failures = 0;  ///< CVodeGetNumErrTestFails
  std::string BriefReport() const;
};

struct ThermalChainResult {
  std::vector<double> time_s;  ///< the requested output times
  Eigen::MatrixXd temp_c;      ///< rows: output times; cols: nodes [degC]
  /// With sensitivities: one matrix per parameter (ThermalChainLayout order), same shape as
  /// temp_c, d temp_c(r, i) / d p. Empty otherwise.
  std::vector<Eigen::MatrixXd> d_temp_d_param;
  ThermalChainSummary summary;

  /// dT_i/dt at output row r, from the model RHS (exact given the state, not differenced).
  double Rate(const DriveSignal& drive, const ThermalChainParams& params, std::size_t row, int node,
              GapPolicy policy = GapPolicy::kInterpolate) const;
};

/// Integrates the chain and returns the node temperatures at `output_times_s` (non-decreasing,
/// within [drive.time_s.front(), drive.time_s.back()]).
/// Throws std::invalid_argument for invalid drive, parameters, options or output times, and
/// SundialsError when CVODES fails (e.g. too much work for `max_steps`).
ThermalChainResult SimulateThermalChain(const DriveSignal& drive, const ThermalChainParams& params,
                                        std::span<const double> output_times_s,
                                        const ThermalChainOptions& options = {});

}  // namespace thermocal::models
