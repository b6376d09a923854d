// CHOLMOD supernodal Cholesky for symmetric matrices given by their upper triangle (SparsityPattern).
// The symbolic analysis (fill-reducing ordering, supernodes) is done once in analyze(); every later
// factorize() is numeric only and reuses it. factorize() can add a multiple of the identity (Hessian
// modification) without touching the values. Not copyable; one instance per pattern.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "inflatable/solve/sparse.hpp"

namespace inflatable::solve {

class CholmodSolver {
 public:
  enum class Ordering { Auto, Amd, Metis, Nesdis };
  explicit CholmodSolver(Ordering ordering = Ordering::Metis);
  ~CholmodSolver();
  CholmodSolver(const CholmodSolver&) = delete;
  CholmodSolver& operator=(const CholmodSolver&) = delete;

  void analyze(const SparsityPattern& pattern);  // symbolic factorization; throws Error(Internal) on failure
  bool analyzed() const;
  // Numeric factorization of A + shift I, A given by values in pattern order. Returns false (and keeps no
  // valid factor) when the matrix is not positive definite.
  bool factorize(const std::vector<double>& values, double shift = 0.0);
  bool factorized() const;
  // x = (A + shift I)^{-1} b with the last successful factorization.
  void solve(const VecX& b, VecX& x) const;
  // Nonzeros of the factor L (after analyze / factorize; for a split factorization its stored entries).
  double factor_nnz() const;
  // Floating-point operations of one numeric factorization of the whole matrix (from analyze()).
  double flops() const;
  std::string ordering_name() const;
  // Threads CHOLMOD and its (OpenMP) BLAS may use, at most one per core. 1 runs the call serialised;
  // n > 1 runs it in a host OpenMP teams region whose thread limit caps Debian CHOLMOD 3's hard-coded
  // 4-thread loops (see cholmod.cpp for why and the measured figures). 0 = automatic: one per core when a
  // factorization needs at least kParallelFlops (about 150 000 DoF of a sheet), else 1. Called from inside
  // a parallel region, CHOLMOD always runs serialised.
  void set_blas_threads(int n) { blas_threads_ = n; }
  static constexpr double kParallelFlops = 1e10;
  // Pre-permuted input (default on): at the first factorization after analyze(), the solver switches to
  // handing CHOLMOD P A P^T, which saves CHOLMOD's transposed, permuted copy of the matrix on every
  // factorization at the price of one pass over the pattern and a second symbolic analysis (cholmod.cpp).
  // Results are the same to the last bit. Worth it from about three factorizations on one pattern (a Newton
  // solve); a one-off factorization with many solves (the stripe pattern) turns it off.
  void set_prepermute(bool on) { prepermute_ = on; }
  // Does now the pattern-only work that the first factorize() after analyze() would do (the pre-permuted
  // pattern and its analysis, the split plan and its halves' analyses), so that it can run ahead of the
  // values, e.g. on another thread while the caller computes something else. Nothing if already done or
  // with pre-permuting off.
  void prepare_factorization();
  int threads() const;  // the thread request of the next call (0 = the OpenMP threads, at most one per core)
  // Split factorization (default on; pre-permuted path only, unless set_blas_threads(1)): the elimination
  // tree of the ordered matrix is cut below its top separator chain into two halves of about equal work,
  // factorized at the same time on one core each (one after the other with one core or one OpenMP thread),
  // and the separator's Schur complement is factorized densely in tiles on the OpenMP threads (cholmod.cpp: plan_split,
  // dense_schur_cholesky). The split is decided by the matrix alone, and every part of it is computed in a
  // fixed order, so its factor has the same bits on any number of threads. Used from
  // kSplitMinDof unknowns when the predicted cost (larger half + separator columns + 0.3 ns^3 for the dense
  // part) is below 80 % of the whole factor's, with at most kMaxSeparator separator columns (3 dense
  // ns x ns blocks: 384 MB at 4000). Whether to split is decided at the first factorization after analyze();
  // set_split and set_blas_threads(1) change that only at the next analyze(). Same solutions to round-off. factor_nnz() then counts the
  // stored entries (both halves, each with its separator block, and the dense factor).
  void set_split(bool on) { split_ = on; }
  // Precision of a split factorization's halves (set before analyze(); a whole, unsplit factorization and the
  // split's dense separator part are always in double precision). Mixed: the halves' factors are computed and
  // stored in single precision by this program's own supernodal factorization (supernodal.hpp) on CHOLMOD's
  // symbolic analysis, and every solve computes in double precision from them. Twice the BLAS speed and half
  // the factor's memory; a solve is then exact to about 1e-7 times the matrix's condition number rather than
  // 1e-16 times it, which a Newton step does not need (docs/simulate-performance.md, "(s24)"). Its factor, too,
  // has the same bits on any number of threads.
  enum class Precision { Double, Mixed };
  void set_precision(Precision p) { precision_ = p; }
  Precision precision() const { return precision_; }
  bool split_active() const;      // after the first factorization
  Index split_separator() const;  // separator columns of the split (0 if none)
  bool single_precision_halves() const;  // after the first factorization: a split with Precision::Mixed
  // With single-precision halves: this one factorization in double precision (CHOLMOD's halves, their numeric
  // factors allocated at the first call), e.g. to settle a positive-definiteness test that single precision
  // cannot resolve; the next factorize() is single again. Otherwise the same as factorize().
  bool factorize_in_double(const std::vector<double>& values, double shift = 0.0);
  bool factorized_in_single() const;  // the current factorization's halves are in single precision
  static constexpr Index kSplitMinDof = 4000;
  static constexpr Index kMaxSeparator = 4000;

 private:
  void switch_to_permuted();
  bool factorize_in(const std::vector<double>& values, double shift, bool in_double);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int blas_threads_ = 0;
  bool prepermute_ = true;
  bool split_ = true;
  Precision precision_ = Precision::Double;
};

}  // namespace inflatable::solve
