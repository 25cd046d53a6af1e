#pragma once
/// \file selection.h
/// \brief (internal to thermal_models) Model selection: cross-validation scores from per-fold
/// Gram matrices of one superset design (a candidate is a subset of its columns), the blocked
/// fold assignment, and the choice rule of offset_fit.h (5.).

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cstddef>
#include <vector>

#include "thermal_models/fit_data.h"
#include "thermal_models/model_selection.h"
#include "thermal_models/offset_fit.h"

namespace thermocal::models::internal {

/// X^T W X, X^T W y, y^T W y, sum w and the observation count of every fold, and their sums.
struct FoldGrams {
  std::vector<Eigen::MatrixXd> g;  ///< X^T W X per fold
  std::vector<Eigen::VectorXd> b;  ///< X^T W y
  std::vector<double> c, sw;       ///< y^T W y, sum w
  std::vector<std::size_t> n;      ///< observations
  Eigen::MatrixXd g_all;
  Eigen::VectorXd b_all;
  double c_all = 0, sw_all = 0;
};

/// The Gram matrices of design `x` (rows = observations) for the `k` folds of `fold`: SplitFolds,
/// DesignGrams, AddValues. The parts that do not depend on the values (the first two) can be
/// computed once for channels that share their inputs (linear_scores.h); the results are the same
/// to the bit.
FoldGrams BuildGrams(const Eigen::MatrixXd& x, const Eigen::VectorXd& y, const Eigen::VectorXd& w,
                     const std::vector<int>& fold, int k);

/// The rows of one fold: their indices, the design rows, their weights and W times the rows.
struct FoldRows {
  std::vector<Eigen::Index> rows;
  Eigen::MatrixXd xs, xw;
  Eigen::VectorXd ws;
};
std::vector<FoldRows> SplitFolds(const Eigen::MatrixXd& x, const Eigen::VectorXd& w,
                                 const std::vector<int>& fold, int k);
/// X^T W X, sum w and the counts of every fold and their sums; b, c zero.
FoldGrams DesignGrams(const std::vector<FoldRows>& folds, Eigen::Index columns);
/// X^T W y and y^T W y of every fold, and their sums, into *f (from DesignGrams of `folds`).
void AddValues(const std::vector<FoldRows>& folds, const Eigen::VectorXd& y, FoldGrams* f);

/// The rows and columns `idx` of `g`; the entries `idx` of `b`.
Eigen::MatrixXd Sub(const Eigen::MatrixXd& g, const std::vector<int>& idx);
Eigen::VectorXd Sub(const Eigen::VectorXd& b, const std::vector<int>& idx);

/// Condition number of sqrt(W) X (column-equilibrated) from its Gram matrix.
double GramCondition(const Eigen::MatrixXd& g);

/// Held-out weighted RMS of the candidate made of columns `idx`: every fold predicted by the fit
/// on the others (column-equilibrated LDLT of the training Gram matrix); per-fold SSE in
/// *fold_sse. The same as CvScore(f, FactorCv(f, idx), idx, fold_sse).
double CvScore(const FoldGrams& f, const std::vector<int>& idx, std::vector<double>* fold_sse);

/// What CvScore factorises per fold for the columns `idx` (from X^T W X alone, so the same for
/// channels that share their design): the square roots of the training Gram's diagonal, the LDLT
/// of the equilibrated training Gram, and the fold's own Gram block. Empty for empty folds.
struct CvFactors {
  std::vector<Eigen::VectorXd> dg;
  std::vector<Eigen::LDLT<Eigen::MatrixXd>> ldlt;
  std::vector<Eigen::MatrixXd> gh;
};
CvFactors FactorCv(const FoldGrams& f, const std::vector<int>& idx);
/// CvScore with the factors of FactorCv(g, idx) for any `g` with the same X^T W X as `f`.
double CvScore(const FoldGrams& f, const CvFactors& factors, const std::vector<int>& idx,
               std::vector<double>* fold_sse);

/// Deals the CV blocks (by increasing id) to min(k, blocks) folds; the count used in *used_k.
std::vector<int> AssignFolds(const FitData& d, int k, int* used_k);

/// What the choice rule found (ChooseCandidate).
struct Choice {
  int chosen = -1;                     ///< index of the chosen candidate; -1: none eligible
  bool have_best_without_rbf = false;  ///< a candidate without RBF was scored
  bool rbf_eligible = false;           ///< an RBF candidate beat it clearly enough to compete
};

/// The choice rule (offset_fit.h, 5.): among the scored candidates that are eligible (an RBF
/// candidate only when it beats the best one without RBF by rbf_min_cv_gain or by
/// rbf_significance_se paired standard errors, unless `rbf_forced`), the one with the fewest
/// parameters that is as good as the best (within selection_tolerance, or a paired log ratio
/// below one_se_factor standard errors); ties by the lower score. Marks it `chosen`.
Choice ChooseCandidate(std::vector<SelectionCandidate>* candidates, const OffsetFitOptions& options,
                       bool rbf_forced);

}  // namespace thermocal::models::internal
