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
  // Nonzeros of the factor L (after analyze / factorize).
  double factor_nnz() const;
  std::string ordering_name() const;
  // Threads CHOLMOD and its (OpenMP) BLAS may use. Default 1: the call runs serialised inside an active
  // 2-thread OpenMP region (see cholmod.cpp), because Debian's CHOLMOD 3 opens its supernodal loops with a
  // hard-coded 4 threads; on the 2-core reference machine that oversubscription made the factorization
  // 1.5x slower (futex storms, 40 % system time). n > 1 sets the OpenMP thread count for the call (CHOLMOD's
  // own loops still ask for 4); 0 = the OpenMP default.
  void set_blas_threads(int n) { blas_threads_ = n; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int blas_threads_ = 1;
};

}  // namespace inflatable::solve
