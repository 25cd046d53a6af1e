#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "selection.h"
#include "thermal_models/model_selection.h"

namespace thermocal::models {
namespace internal {

std::vector<FoldRows> SplitFolds(const Eigen::MatrixXd& x, const Eigen::VectorXd& w,
                                 const std::vector<int>& fold, int k) {
  std::vector<FoldRows> folds(static_cast<std::size_t>(k));
  for (int q = 0; q < k; ++q) {
    FoldRows& f = folds[static_cast<std::size_t>(q)];
    for (std::size_t i = 0; i < fold.size(); ++i)
      if (fold[i] == q) f.rows.push_back(static_cast<Eigen::Index>(i));
    f.xs.resize(static_cast<Eigen::Index>(f.rows.size()), x.cols());
    f.ws.resize(f.xs.rows());
    for (std::size_t i = 0; i < f.rows.size(); ++i) {
      const Eigen::Index ii = static_cast<Eigen::Index>(i);
      f.xs.row(ii) = x.row(f.rows[i]);
      f.ws[ii] = w[f.rows[i]];
    }
    f.xw = f.ws.asDiagonal() * f.xs;
  }
  return folds;
}

FoldGrams DesignGrams(const std::vector<FoldRows>& folds, Eigen::Index columns) {
  FoldGrams f;
  const std::size_t k = folds.size();
  f.g.assign(k, Eigen::MatrixXd::Zero(columns, columns));
  f.b.assign(k, Eigen::VectorXd::Zero(columns));
  f.c.assign(k, 0.0);
  f.sw.assign(k, 0.0);
  f.n.assign(k, 0);
  for (std::size_t q = 0; q < k; ++q) {
    f.g[q] = folds[q].xs.transpose() * folds[q].xw;
    f.sw[q] = folds[q].ws.sum();
    f.n[q] = folds[q].rows.size();
  }
  f.g_all = Eigen::MatrixXd::Zero(columns, columns);
  f.b_all = Eigen::VectorXd::Zero(columns);
  for (std::size_t q = 0; q < k; ++q) {
    f.g_all += f.g[q];
    f.sw_all += f.sw[q];
  }
  return f;
}

void AddValues(const std::vector<FoldRows>& folds, const Eigen::VectorXd& y, FoldGrams* f) {
  f->b_all.setZero();
  f->c_all = 0;
  for (std::size_t q = 0; q < folds.size(); ++q) {
    const FoldRows& r = folds[q];
    Eigen::VectorXd ys(static_cast<Eigen::Index>(r.rows.size()));
    for (std::size_t i = 0; i < r.rows.size(); ++i) ys[static_cast<Eigen::Index>(i)] = y[r.rows[i]];
    f->b[q] = r.xw.transpose() * ys;
    f->c[q] = ys.cwiseProduct(ys).dot(r.ws);
  }
  for (std::size_t q = 0; q < folds.size(); ++q) {
    f->b_all += f->b[q];
    f->c_all += f->c[q];
  }
}

FoldGrams BuildGrams(const Eigen::MatrixXd& x, const Eigen::VectorXd& y, const Eigen::VectorXd& w,
                     const std::vector<int>& fold, int k) {
  const std::vector<FoldRows> folds = SplitFolds(x, w, fold, k);
  FoldGrams f = DesignGrams(folds, x.cols());
  AddValues(folds, y, &f);
  return f;
}

Eigen::MatrixXd Sub(const Eigen::MatrixXd& g, const std::vector<int>& idx) {
  Eigen::MatrixXd s(idx.size(), idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i)
    for (std::size_t j = 0; j < idx.size(); ++j) s(i, j) = g(idx[i], idx[j]);
  return s;
}
Eigen::VectorXd Sub(const Eigen::VectorXd& b, const std::vector<int>& idx) {
  Eigen::VectorXd s(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) s[i] = b[idx[i]];
  return s;
}

double GramCondition(const Eigen::MatrixXd& g) {
  const Eigen::VectorXd d = g.diagonal().cwiseMax(std::numeric_limits<double>::min()).cwiseSqrt();
  const Eigen::MatrixXd e = d.cwiseInverse().asDiagonal() * g * d.cwiseInverse().asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(e, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues()[0], lmax = es.eigenvalues()[e.rows() - 1];
  if (!(lmin > 0)) return std::numeric_limits<double>::infinity();
  return std::sqrt(lmax / lmin);
}

CvFactors FactorCv(const FoldGrams& f, const std::vector<int>& idx) {
  CvFactors t;
  t.dg.resize(f.g.size());
  t.ldlt.resize(f.g.size());
  t.gh.resize(f.g.size());
  for (std::size_t q = 0; q < f.g.size(); ++q) {
    if (f.n[q] == 0) continue;
    const Eigen::MatrixXd gt = Sub(f.g_all, idx) - Sub(f.g[q], idx);
    const Eigen::VectorXd dg =
        gt.diagonal().cwiseMax(std::numeric_limits<double>::min()).cwiseSqrt();
    const Eigen::MatrixXd ge = dg.cwiseInverse().asDiagonal() * gt * dg.cwiseInverse().asDiagonal();
    t.dg[q] = dg;
    t.ldlt[q] = ge.ldlt();
    t.gh[q] = Sub(f.g[q], idx);
  }
  return t;
}

double CvScore(const FoldGrams& f, const CvFactors& t, const std::vector<int>& idx,
               std::vector<double>* fold_sse) {
  double sse = 0, sw = 0;
  fold_sse->assign(f.g.size(), 0.0);
  for (std::size_t q = 0; q < f.g.size(); ++q) {
    if (f.n[q] == 0) continue;
    const Eigen::VectorXd bt = Sub(f.b_all, idx) - Sub(f.b[q], idx);
    const Eigen::VectorXd& dg = t.dg[q];
    const Eigen::VectorXd beta =
        dg.cwiseInverse().asDiagonal() * t.ldlt[q].solve(dg.cwiseInverse().asDiagonal() * bt);
    const double e = f.c[q] - 2.0 * beta.dot(Sub(f.b[q], idx)) + beta.dot(t.gh[q] * beta);
    sse += std::max(e, 0.0);
    (*fold_sse)[q] = std::max(e, 0.0);
    sw += f.sw[q];
  }
  return std::sqrt(sse / sw);
}

double CvScore(const FoldGrams& f, const std::vector<int>& idx, std::vector<double>* fold_sse) {
  return CvScore(f, FactorCv(f, idx), idx, fold_sse);
}

std::vector<int> AssignFolds(const FitData& d, int k, int* used_k) {
  std::map<int, int> rank;
  for (int b : d.block) rank.emplace(b, 0);
  int r = 0;
  for (auto& [b, v] : rank) v = r++;
  const int kk = std::min<int>(k, static_cast<int>(rank.size()));
  *used_k = kk;
  std::vector<int> fold(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) fold[i] = kk > 0 ? rank[d.block[i]] % kk : 0;
  return fold;
}

Choice ChooseCandidate(std::vector<SelectionCandidate>* candidates, const OffsetFitOptions& options,
                       bool rbf_forced) {
  std::vector<SelectionCandidate>& cands = *candidates;
  const OffsetFitOptions& o = options;
  auto paired = [&](std::size_t a_i, std::size_t b_i, double* mean, double* se) {
    return PairedFoldLogRatio(cands[a_i].fold_sse, cands[b_i].fold_sse, mean, se);
  };
  double best0 = std::numeric_limits<double>::infinity();
  int best0_i = -1;
  for (std::size_t i = 0; i < cands.size(); ++i)
    if (cands[i].terms.rbf_count == 0 && std::isfinite(cands[i].cv_rms) &&
        cands[i].cv_rms < best0) {
      best0 = cands[i].cv_rms;
      best0_i = static_cast<int>(i);
    }
  // An RBF candidate competes only when it beats the best model without one clearly: by the
  // relative gain rbf_min_cv_gain, or (when the noise dilutes the score, so that a real feature
  // lowers it by less) by a paired improvement of rbf_significance_se standard errors.
  auto eligible = [&](std::size_t i) {
    const SelectionCandidate& c = cands[i];
    if (!std::isfinite(c.cv_rms)) return false;
    if (c.terms.rbf_count == 0 || rbf_forced || best0_i < 0) return true;
    if (c.cv_rms <= best0 * (1.0 - o.rbf_min_cv_gain)) return true;
    double mean = 0, se = 0;
    return c.cv_rms < best0 && paired(i, static_cast<std::size_t>(best0_i), &mean, &se) &&
           mean < -o.rbf_significance_se * se;
  };
  Choice choice;
  choice.have_best_without_rbf = std::isfinite(best0);
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < cands.size(); ++i) {
    if (!eligible(i)) continue;
    best = std::min(best, cands[i].cv_rms);
    choice.rbf_eligible = choice.rbf_eligible || cands[i].terms.rbf_count > 0;
  }
  if (!std::isfinite(best)) return choice;
  int best_i = -1;
  for (std::size_t i = 0; i < cands.size(); ++i)
    if (eligible(i) && cands[i].cv_rms == best) best_i = static_cast<int>(i);
  // A candidate is as good as the best when its score lies within selection_tolerance of the
  // best one, or when its paired log ratio to the best one is not significantly positive (mean
  // below one_se_factor standard errors).
  auto as_good = [&](std::size_t i) {
    if (cands[i].cv_rms <= best * (1.0 + o.selection_tolerance)) return true;
    double mean = 0, se = 0;
    if (!paired(i, static_cast<std::size_t>(best_i), &mean, &se)) return false;
    return mean <= o.one_se_factor * se;
  };
  int chosen = -1;
  for (std::size_t i = 0; i < cands.size(); ++i) {
    const auto& c = cands[i];
    if (!eligible(i) || !as_good(i)) continue;
    if (chosen < 0) {
      chosen = static_cast<int>(i);
      continue;
    }
    const auto& b = cands[chosen];
    const int pc = c.terms.num_parameters(), pb = b.terms.num_parameters();
    if (pc < pb || (pc == pb && c.cv_rms < b.cv_rms)) chosen = static_cast<int>(i);
  }
  cands[chosen].chosen = true;
  choice.chosen = chosen;
  return choice;
}

}  // namespace internal

bool PairedFoldLogRatio(std::span<const double> a, std::span<const double> b, double* mean,
                        double* se) {
  std::vector<double> lr;
  for (std::size_t q = 0; q < a.size() && q < b.size(); ++q)
    if (a[q] > 0 && b[q] > 0) lr.push_back(std::log(a[q] / b[q]));
  const std::size_t k = lr.size();
  if (k < 2) return false;
  double m = 0;
  for (double v : lr) m += v;
  m /= static_cast<double>(k);
  double var = 0;
  for (double v : lr) var += (v - m) * (v - m);
  var /= static_cast<double>(k - 1);
  *mean = m;
  *se = std::sqrt(var / static_cast<double>(k));
  return true;
}

}  // namespace thermocal::models
