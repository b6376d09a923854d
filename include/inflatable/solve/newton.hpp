// The ONE generic Newton solver of inflatable (simulate, flatten and optimize all use it).
//
// Minimizes E(x) over the free variables of a Problem. Each iteration assembles the gradient and the
// Hessian at the iterate, factorizes H + tau s I with CHOLMOD (symbolic analysis of the reduced pattern
// done once per solver, numeric refactorization only afterwards), raising tau (x4, starting from the
// adaptive beta that persists across iterations and solves) until the factorization succeeds; s scales
// the shift to the Hessian's magnitude (largest absolute diagonal entry). The step is accepted by Armijo
// backtracking (c1, halving); when backtracking fails, a few gradient-descent steps (same length as the
// Newton step) are tried before the solve stops with LineSearchFailed. With the adaptive projection
// (adaptive_projection) the Hessian is each element's positive semi-definite part until the exact one has
// been needed, and in the exact phase an indefinite exact Hessian is replaced by the projected one for that
// iteration before any shift (projected_fallback).
// Convergence requires ||g_free|| <= grad_tol (or, when enabled, an energy that stalled: energy_rtol) AND a
// positive-definite (unshifted, not a projected fallback) Hessian at the final iterate; the factorization kept
// afterwards is the one at the returned iterate (for adjoint solves): on convergence that of the Hessian the
// solve ended with (exact in the exact phase), on other exits possibly a shifted or a projected-fallback one, or,
// after Krylov steps (krylov_max_iterations), that of an earlier iterate.
// The solver never prints-and-continues: every way out is a NewtonStatus the caller must handle.
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "inflatable/solve/cholmod.hpp"
#include "inflatable/solve/sparse.hpp"

namespace inflatable::solve {

class Problem {
 public:
  virtual ~Problem() = default;
  virtual Index num_vars() const = 0;
  // Set the current iterate (full length, fixed variables included). May cache per-element quantities.
  virtual void set_vars(const VecX& x) = 0;
  virtual double energy() = 0;
  virtual void gradient(VecX& g) = 0;  // full length
  // Upper-triangular pattern over all variables; must contain every entry that can ever be nonzero and
  // must stay the same object for the problem's lifetime (the solver analyses it once).
  virtual const SparsityPattern& hessian_pattern() = 0;
  virtual void hessian(std::vector<double>& values) = 0;  // values in hessian_pattern() order
  // Variables held at their current values (sorted, unique).
  virtual std::vector<Index> fixed_vars() const { return {}; }
  // Called with true when the solver wants a positive semi-definite (projected) Hessian, false for the
  // exact one. Problems without projection ignore it.
  virtual void set_hessian_projection(bool /*project*/) {}
};

struct NewtonOptions {
  int max_iterations = 200;
  double grad_tol = 1e-8;         // on the Euclidean norm of the free gradient
  double beta = 1e-4;             // initial (and adaptive) relative identity shift
  double beta_min = 1e-10;
  // Convergence needs a positive-definite Hessian: a factorization that succeeds unshifted or with a
  // relative shift tau <= pd_tolerance (default 1e-9 of the largest diagonal entry: semi-definite to nine
  // digits, i.e. only near-zero modes such as wrinkled film or slack walls are shifted).
  double pd_tolerance = 1e-9;
  double tau_max = 1e80;
  // In the projected phase of the adaptive projection, after a shifted iteration the next iteration's shift
  // search starts at the carried shift (half the last one, beta) instead of at an unshifted attempt, while
  // that lies in [shift_carry_min, shift_carry_max]. A sheet whose projected Hessian (its pressure term is
  // not projected) stays slightly indefinite for several iterations in a row (relative shifts of 1e-5 to
  // 1e-4) so saves the failed unshifted attempts, each of which costs most of a factorization. Not in the
  // exact phase, whose indefiniteness comes from tension states that switch from one iterate to the next: a
  // carried shift there damps the soft modes for nothing (traced Lilium, free: 222 -> 240 iterations).
  // Large shifts are not carried: halving them down to shift_carry_min would shift many iterations after
  // the Hessian turned definite. 0 = every search starts unshifted.
  double shift_carry_min = 0;
  double shift_carry_max = 1e-3;
  // Optional second convergence test for energies with flat valleys (flattening): with a positive-definite
  // Hessian, stop when the energy decreased by less than energy_rtol x |E| per iteration on average over
  // the last energy_window iterations. 0 = off (gradient test only).
  double energy_rtol = 0;
  int energy_window = 10;
  double armijo_c1 = 1e-2;
  int max_backtracks = 25;
  int gd_fallback_steps = 3;
  // Hessian projection control (simulate, flatten): start projected, switch to exact after `project_off_after`
  // consecutive positive-definite iterations, back on after `project_on_after` indefinite ones.
  // In the exact phase, an exact Hessian whose unshifted factorization fails is replaced by the projected
  // one for that iteration (shifted in turn only if that fails too), when projected_fallback is set: the
  // identity shift that would make the exact Hessian definite is sized by its most negative local mode and
  // damps every soft mode with it, so its steps are tiny. Such an iteration counts as indefinite (towards
  // project_on_after, and never as positive definite for convergence).
  bool adaptive_projection = false;
  int project_off_after = 15;
  int project_on_after = 5;
  bool projected_fallback = true;
  // The projected fallback is skipped (the exact Hessian shifted instead) while the gradient norm is above
  // half of what it was fallback_stall_window iterations before: near a saddle the projected Hessian, which
  // sees no negative curvature, steps back towards it and the solve stalls, while the shifted exact step
  // moves away along the unstable direction. 0 = never skipped.
  int fallback_stall_window = 10;
  // Krylov steps at the end of a solve (0 = off). In the exact phase (or without adaptive projection), after a
  // full Newton step that cut the gradient norm by krylov_trigger or more, while the kept factorization is of
  // an exact, unshifted Hessian (of an earlier iterate), the direction is computed by conjugate gradients on the
  // new Hessian, preconditioned with that factorization, instead of factorizing, to a residual of krylov_rtol of
  // the gradient. Near a minimum the Hessian changes little, so a few iterations suffice; elsewhere (a crawl
  // whose tension states switch) the trigger does not fire. The iterations allowed: krylov_max_iterations, and at
  // most (factorization flops) / (krylov_cost_ratio x (flops of a back-substitution and a product with the
  // Hessian, 4 per stored entry of the factor and of the matrix)); with fewer than 2 the Hessian is factorized.
  // The budget is decided from the analysis alone, so the path has the same bits on any thread count and in every
  // run. (A back-substitution runs at about a tenth of a factorization's rate per flop here, so the default 30
  // allows about a third of a factorization's time: 5 iterations at 402 213 DoF, 2 on the forward design.) If CG
  // does not converge or meets non-positive curvature, the Hessian is factorized as usual. An iterate that meets
  // grad_tol is always factorized (the positive-definiteness test, and the factorization kept for adjoint solves).
  int krylov_max_iterations = 0;
  double krylov_trigger = 0.1;
  double krylov_rtol = 1e-3;
  double krylov_cost_ratio = 30;
  CholmodSolver::Ordering ordering = CholmodSolver::Ordering::Metis;
  int blas_threads = 0;  // threads inside CHOLMOD, 0 = automatic (CholmodSolver::set_blas_threads)
  bool split_factorization = true;  // CholmodSolver::set_split
  // Precision of a split factorization's halves (CholmodSolver::set_precision): Mixed stores them in single
  // precision, twice as fast; each Newton direction is then exact to about 1e-7 x cond(H) (the gradient and
  // the convergence test are always exact).
  CholmodSolver::Precision precision = CholmodSolver::Precision::Double;
};

enum class NewtonStatus { Converged, MaxIterations, LineSearchFailed, ShiftDiverged, NonFinite };
std::string to_string(NewtonStatus s);

struct NewtonIteration {
  int iteration;
  double energy, grad_norm, tau, step_length, alpha;
  double step_max;  // largest absolute entry of the accepted step (variables' units)
  bool gradient_descent;
  bool projected_fallback;  // the exact Hessian was indefinite and the projected one was used (tau applies to it)
  bool krylov = false;      // the direction came from preconditioned CG (NewtonOptions::krylov_max_iterations)
};

struct NewtonReport {
  NewtonStatus status = NewtonStatus::MaxIterations;
  int iterations = 0;
  double energy = 0, grad_norm = 0;
  bool hessian_pd = false;     // last factorization needed no shift and was not a projected fallback
  bool converged_on_energy = false;  // Converged by the energy_rtol test (not by grad_tol)
  int shifted_iterations = 0;  // iterations that needed tau > 0
  int fallback_iterations = 0;  // exact-phase iterations that took the projected Hessian (projected_fallback)
  int stall_shifted_iterations = 0;  // exact-phase iterations shifted instead of falling back (fallback_stall_window)
  int factorizations = 0;      // numeric factorizations (including failed attempts)
  int krylov_steps = 0, krylov_iterations = 0;  // iterations whose direction came from PCG, and its CG iterations
  int backtracks = 0, gd_steps = 0;
  double last_tau = 0;
  Index free_vars = 0;
  double factor_nnz = 0;
  Index split_separator = 0;   // separator columns of a split factorization (CholmodSolver::set_split), 0 = whole
  bool single_precision_halves = false;  // the split's halves were factorized in single precision (NewtonOptions::precision)
  // Factorizations repeated in double precision (included in factorizations): with single-precision halves, an
  // iterate that meets grad_tol but whose unshifted single-precision factorization fails is factorized again in
  // double precision, which settles the definiteness test for Hessians with eigenvalues below float round-off.
  int double_precision_retries = 0;
  // seconds
  double t_energy = 0, t_gradient = 0, t_hessian = 0, t_analyze = 0, t_factorize = 0, t_solve = 0, t_total = 0;
  double t_krylov = 0;  // PCG, attempts that fell back to a factorization included
  std::vector<NewtonIteration> history;
};

using NewtonCallback = std::function<void(const NewtonIteration&)>;

class NewtonSolver {
 public:
  NewtonSolver(Problem& problem, NewtonOptions options);
  ~NewtonSolver();
  // Minimize starting from x (full length); x is overwritten with the final iterate. Fixed variables
  // keep the values they have in x. Reuses the symbolic analysis across calls.
  NewtonReport solve(VecX& x, const NewtonCallback& on_iteration = {});
  // The symbolic work on the problem's pattern and fixed variables (the reduced pattern, CHOLMOD's
  // analysis and CholmodSolver::prepare_factorization), which the first solve() does otherwise; its time
  // is reported as t_analyze by the next solve(). It needs only the problem's pattern, so it may run on
  // another thread than solve() (e.g. while a coarser level solves), but not at the same time as any
  // other use of this solver or its problem.
  void analyze();
  // y = H^{-1} b with the factorization at the last returned iterate (possibly shifted: see
  // last_shift(); after a non-converged exit possibly of the projected fallback); b and y are full length,
  // fixed entries of y are 0. With single-precision halves (NewtonOptions::precision) the solve is refined by
  // conjugate gradients on the Hessian held with that factorization (plus the shift), preconditioned with it, to
  // a relative residual of kAdjointRtol, so adjoint solves keep double-precision accuracy. (After Krylov steps,
  // only on a non-converged exit, the held Hessian is the last iterate's and the factorization an earlier one's:
  // the refined solve is then that of the last Hessian.)
  void solve_with_last_factorization(const VecX& b, VecX& y) const;
  static constexpr double kAdjointRtol = 1e-12;
  static constexpr int kAdjointMaxIterations = 50;
  double last_shift() const { return last_shift_; }
  NewtonOptions& options() { return options_; }

 private:
  void prepare();
  // Preconditioned conjugate gradients on (H + shift I) x = b (free variables; H the held reduced_values_), the
  // kept factorization as the preconditioner, from x = 0, to |r| <= rtol |b| within max_iterations; stops
  // early at non-positive curvature. x holds the last iterate.
  struct Pcg {
    bool converged = false;
    int iterations = 0;
  };
  Pcg pcg(const VecX& b, double shift, double rtol, int max_iterations, VecX& x) const;
  Problem& problem_;
  NewtonOptions options_;
  std::vector<Index> free_;       // free variable -> full index
  std::vector<Index> reduced_of_;  // full index -> free index or -1
  SparsityPattern reduced_;
  std::vector<Index> value_map_;  // reduced nnz k <- full nnz value_map_[k]
  std::vector<double> full_values_, reduced_values_;
  std::vector<Index> diag_pos_;  // reduced diagonal positions
  CholmodSolver cholmod_;
  double beta_;
  double last_shift_ = 0;
  double analyze_seconds_ = 0;  // time of analyze() not yet reported by a solve()
  bool prepared_ = false;
};

}  // namespace inflatable::solve
