#pragma once
/// \file triad_solve.h
/// \brief (internal to thermal_models) One Ceres solve of the triad (triad_fit.h) on a subset of
/// the observations, its held-out score, and the covariance and condition at a solution.

#include <Eigen/Core>

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "thermal_models/triad_fit.h"

namespace thermocal::models::internal {

struct TriadSolve {
  TriadModel model;
  int iterations = 0;
  std::string termination;
};

/// Fits `start`'s layout to observations[subset] from `start`. Throws FitError(kSolverFailed)
/// when the Ceres summary is not usable.
TriadSolve SolveTriad(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                      const TriadModel& start, const TriadFitOptions& options);

/// Robust chi² of observations[subset] under `model`: sum of rho(r_i²), r_i whitened (rho the
/// options' loss; r² without one).
double RobustChi2(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                  const TriadModel& model, const TriadFitOptions& options);

/// Covariance of the coefficients (Ceres Covariance, dense SVD, of the whitened problem with the
/// loss at `model`) and the condition number of the column-equilibrated whitened Jacobian. False
/// (and `why`) when Ceres finds the problem rank-deficient.
bool TriadCovariance(std::span<const TriadObservation> obs, std::span<const std::size_t> subset,
                     const TriadModel& model, const TriadFitOptions& options,
                     Eigen::MatrixXd* covariance, double* condition, std::string* why);

}  // namespace thermocal::models::internal
