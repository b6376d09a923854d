// The generic Newton solver on small closed-form problems: quadratic convergence on a quadratic, the
// optional energy-stall test of flat valleys, fixed variables, the adaptive projection's fallback, the carried
// shift and the Krylov steps at the end of a solve.
#include <catch2/catch.hpp>
#include <cmath>

#include "inflatable/solve/newton.hpp"
#include "../support/thread_count.hpp"

using namespace inflatable;
using namespace inflatable::solve;

namespace {
// E(x) = offset + sum_i a_i (x_i - 1)^p with a diagonal Hessian (p even).
class SeparablePower : public Problem {
 public:
  SeparablePower(int n, int p, double offset) : n_(n), p_(p), offset_(offset) {
    pat_.n = n;
    for (int i = 0; i <= n; ++i) pat_.col_ptr.push_back(i);
    for (int i = 0; i < n; ++i) pat_.row_idx.push_back(i);
  }
  Index num_vars() const override { return n_; }
  void set_vars(const VecX& x) override { x_ = x; }
  double energy() override {
    double e = offset_;
    for (int i = 0; i < n_; ++i) e += (1.0 + i) * std::pow(x_[i] - 1.0, p_);
    return e;
  }
  void gradient(VecX& g) override {
    g.resize(n_);
    for (int i = 0; i < n_; ++i) g[i] = (1.0 + i) * p_ * std::pow(x_[i] - 1.0, p_ - 1);
  }
  const SparsityPattern& hessian_pattern() override { return pat_; }
  void hessian(std::vector<double>& v) override {
    v.assign(static_cast<std::size_t>(n_), 0.0);
    for (int i = 0; i < n_; ++i) v[i] = (1.0 + i) * p_ * (p_ - 1) * std::pow(x_[i] - 1.0, p_ - 2);
  }
  std::vector<Index> fixed_vars() const override { return fixed; }
  std::vector<Index> fixed;

 private:
  int n_, p_;
  double offset_;
  VecX x_;
  SparsityPattern pat_;
};
// A problem in one variable x whose Hessian has an exact and a "projected" form (f, f', f'' and the
// projected f'' given by the subclass).
class OneVariable : public Problem {
 public:
  OneVariable() {
    pat_.n = 1;
    pat_.col_ptr = {0, 1};
    pat_.row_idx = {0};
  }
  Index num_vars() const override { return 1; }
  void set_vars(const VecX& x) override { x_ = x[0]; }
  double energy() override { return f(x_); }
  void gradient(VecX& g) override {
    g.resize(1);
    g[0] = df(x_);
  }
  const SparsityPattern& hessian_pattern() override { return pat_; }
  void hessian(std::vector<double>& v) override {
    v.assign(1, project_ ? d2f_projected(x_) : d2f(x_));
    calls.push_back(project_);
  }
  void set_hessian_projection(bool project) override { project_ = project; }
  std::vector<bool> calls;  // the projection flag of every Hessian call

 protected:
  virtual double f(double x) const = 0;
  virtual double df(double x) const = 0;
  virtual double d2f(double x) const = 0;
  virtual double d2f_projected(double x) const = 0;

 private:
  double x_ = 0;
  bool project_ = false;
  SparsityPattern pat_;
};
// E(x) = 1 - cos(x): its exact Hessian cos(x) is negative for |x| > pi/2; the "projected" one is
// |cos(x)| + 1e-3.
class Cosine : public OneVariable {
  double f(double x) const override { return 1.0 - std::cos(x); }
  double df(double x) const override { return std::sin(x); }
  double d2f(double x) const override { return std::cos(x); }
  double d2f_projected(double x) const override { return std::abs(std::cos(x)) + 1e-3; }
};
// E(y) = c (y^4 / 4 - y^2 / 2), c = 0.01: a saddle at y = 0 between minima at y = +-1. Its exact Hessian
// c (3 y^2 - 1) is negative near the saddle; the "projected" one, c |3 y^2 - 1| + 1, is stiff there, as where
// other elements' curvature hides a weak unstable mode, so projected steps grow y by only ~1 % each.
class Saddle : public OneVariable {
  static constexpr double kC = 0.01;
  double f(double y) const override { return kC * (std::pow(y, 4) / 4 - y * y / 2); }
  double df(double y) const override { return kC * (y * y * y - y); }
  double d2f(double y) const override { return kC * (3 * y * y - 1); }
  double d2f_projected(double y) const override { return std::abs(d2f(y)) + 1.0; }
};
// Adaptive projection with every iteration after the first in the exact phase (project_off_after = 0).
NewtonOptions exact_phase_options(int project_on_after, bool projected_fallback) {
  NewtonOptions o;
  o.grad_tol = 1e-12;
  o.adaptive_projection = true;
  o.project_off_after = 0;
  o.project_on_after = project_on_after;
  o.projected_fallback = projected_fallback;
  return o;
}

// Minimizes the Cosine problem from x = 3; x gets the final iterate.
NewtonReport solve_cosine(Cosine& c, const NewtonOptions& o, double& x_final) {
  VecX x(1);
  x << 3.0;
  const NewtonReport r = NewtonSolver(c, o).solve(x);
  x_final = x[0];
  return r;
}
}  // namespace

TEST_CASE("Adaptive projection: an indefinite exact Hessian falls back to the projected one", "[solve][unit]") {
  // From x = 3 the projected steps (-sin x / (|cos x| + 1e-3)) creep towards 0 through the region where
  // cos x < 0.
  for (const bool fallback : {true, false}) {
    Cosine c;
    double xf = 0;
    const NewtonReport r = solve_cosine(c, exact_phase_options(1000, fallback), xf);
    INFO("projected_fallback " << fallback);
    CHECK(r.status == NewtonStatus::Converged);
    CHECK(std::abs(std::remainder(xf, 2 * M_PI)) < 1e-10);  // a minimum (the shifted path may reach 2 pi)
    CHECK(r.hessian_pd);
    REQUIRE(r.history.size() >= 2);
    REQUIRE(c.calls.size() >= 3);
    CHECK(c.calls[0]);        // iteration 0: projected
    CHECK_FALSE(c.calls[1]);  // iteration 1: exact, cos(x) < 0
    if (fallback) {
      CHECK(c.calls[2]);  // ... replaced by the projected Hessian in the same iteration, unshifted
      CHECK(r.history[1].tau == 0.0);
      CHECK(r.fallback_iterations >= 1);
      CHECK(r.shifted_iterations == 0);
    } else {
      CHECK(r.history[1].tau > 0.0);  // ... shifted instead
      CHECK(r.fallback_iterations == 0);
      CHECK(r.shifted_iterations >= 1);
    }
    // A fallback iteration never counts as positive definite: the solve ends on an exact, unshifted Hessian.
    CHECK_FALSE(c.calls.back());
    for (std::size_t k = 0; k < r.history.size(); ++k) CHECK(r.history[k].projected_fallback == (fallback && k >= 1 && k <= 3));
  }
}

TEST_CASE("Adaptive projection: fallback iterations count as indefinite", "[solve][unit]") {
  // The iterates are x = 3, 2.86, 2.56, 1.91 (cos x < 0), then -0.92. With project_on_after = 2 the two
  // fallbacks of iterations 1 and 2 switch the projection back on, so iteration 3 assembles the projected
  // Hessian directly (were fallbacks counted as positive definite, it would try the exact one first).
  Cosine c;
  double xf = 0;
  const NewtonReport r = solve_cosine(c, exact_phase_options(2, true), xf);
  CHECK(r.status == NewtonStatus::Converged);
  CHECK(std::abs(xf) < 1e-10);
  REQUIRE(c.calls.size() >= 7);
  const std::vector<bool> head(c.calls.begin(), c.calls.begin() + 7);
  CHECK(head == std::vector<bool>{true, false, true, false, true, true, false});
  CHECK(r.fallback_iterations == 2);
}

TEST_CASE("Newton solves a quadratic in one step and keeps fixed variables", "[solve][unit]") {
  SeparablePower q(3, 2, 0.0);
  q.fixed = {1};
  NewtonOptions o;
  o.grad_tol = 1e-12;
  NewtonSolver s(q, o);
  VecX x(3);
  x << 5.0, -2.0, 0.0;
  const NewtonReport r = s.solve(x);
  CHECK(r.status == NewtonStatus::Converged);
  CHECK(r.iterations == 1);
  CHECK(r.hessian_pd);
  CHECK_FALSE(r.converged_on_energy);
  CHECK(x[0] == Approx(1.0));
  CHECK(x[1] == -2.0);
  CHECK(x[2] == Approx(1.0));
}

TEST_CASE("Newton's energy-stall test stops a flat valley early, and only when enabled", "[solve][unit]") {
  // Sixth power: Newton contracts x - 1 by 4/5 per step, so |g| <= 1e-12 takes ~30 iterations while the energy
  // (offset 1) stops changing in relative terms after a handful.
  VecX x0(3);
  x0 << 2.0, 0.0, 3.0;
  SeparablePower a(3, 6, 1.0), b(3, 6, 1.0);
  NewtonOptions o;
  o.grad_tol = 1e-12;
  o.max_iterations = 500;
  VecX xa = x0, xb = x0;
  const NewtonReport ra = NewtonSolver(a, o).solve(xa);
  o.energy_rtol = 1e-4;
  const NewtonReport rb = NewtonSolver(b, o).solve(xb);
  CHECK(ra.status == NewtonStatus::Converged);
  CHECK_FALSE(ra.converged_on_energy);
  CHECK(rb.status == NewtonStatus::Converged);
  CHECK(rb.converged_on_energy);
  CHECK(rb.iterations >= o.energy_window);
  CHECK(rb.iterations + 5 <= ra.iterations);
  CHECK(rb.energy - 1.0 < 1e-3);  // the stall is real: the energy is within 1e-3 of its minimum
}

TEST_CASE("Adaptive projection: a fallback that stalls near a saddle gives way to the shift", "[solve][unit]") {
  // From y = 1e-6 the projected fallback alone creeps away from the saddle (y x 1.0099 per iteration: still
  // below 1e-4 after 300 iterations); with the stall window, once |g| has not halved in 10 iterations the
  // exact Hessian is shifted instead, and its steps leave the saddle at once (y x ~1.7 per iteration).
  for (const int window : {0, 10}) {
    Saddle p;
    NewtonOptions o = exact_phase_options(1000, true);
    o.max_iterations = 300;
    o.fallback_stall_window = window;
    VecX y(1);
    y << 1e-6;
    const NewtonReport r = NewtonSolver(p, o).solve(y);
    INFO("fallback_stall_window " << window << ": " << r.iterations << " iterations, y = " << y[0]);
    if (window == 0) {
      CHECK(r.status == NewtonStatus::MaxIterations);
      CHECK(std::abs(y[0]) < 1e-4);
      CHECK(r.shifted_iterations == 0);
      CHECK(r.stall_shifted_iterations == 0);
    } else {
      CHECK(r.status == NewtonStatus::Converged);
      CHECK(r.stall_shifted_iterations >= 1);
      CHECK(std::abs(std::abs(y[0]) - 1.0) < 1e-10);
      CHECK(r.hessian_pd);
      CHECK(r.shifted_iterations >= 1);
      // The stall rule waits for its window: iteration 0 projected, 1-9 fall back, 10 is the first shifted.
      CHECK(r.fallback_iterations == 9);
      REQUIRE(r.history.size() > 10);
      CHECK(r.history[9].projected_fallback);
      CHECK_FALSE(r.history[10].projected_fallback);
      CHECK(r.history[10].tau > 0.0);
      CHECK(r.iterations < 100);
    }
  }
}

// E = (x - 1)^2 / 2 + eps (1 - cos y): from y = 3 down to pi/2 the Hessian diag(1, eps cos y) is indefinite,
// by eps relative to its largest entry 1. The problem has no projection of its own.
class WeakMode : public Problem {
 public:
  explicit WeakMode(double eps) : eps_(eps) {
    pat_.n = 2;
    pat_.col_ptr = {0, 1, 2};
    pat_.row_idx = {0, 1};
  }
  Index num_vars() const override { return 2; }
  void set_vars(const VecX& x) override { x_ = x; }
  double energy() override { return 0.5 * (x_[0] - 1) * (x_[0] - 1) + eps_ * (1 - std::cos(x_[1])); }
  void gradient(VecX& g) override {
    g.resize(2);
    g << x_[0] - 1, eps_ * std::sin(x_[1]);
  }
  const SparsityPattern& hessian_pattern() override { return pat_; }
  void hessian(std::vector<double>& v) override { v = {1.0, eps_ * std::cos(x_[1])}; }

 private:
  double eps_;
  VecX x_;
  SparsityPattern pat_;
};

// Solves WeakMode(eps) from (0, 3) with the adaptive projection held in its projected phase (or, with
// exact_phase, in its exact phase from the second iteration on).
NewtonReport solve_weak(double eps, double carry, bool exact_phase, VecX& x) {
  WeakMode w(eps);
  NewtonOptions o;
  o.grad_tol = 1e-14;
  o.shift_carry_min = carry;
  o.adaptive_projection = true;
  o.project_off_after = exact_phase ? 0 : 1000;
  o.project_on_after = 1000;
  o.projected_fallback = false;
  x.resize(2);
  x << 0.0, 3.0;
  return NewtonSolver(w, o).solve(x);
}

TEST_CASE("Newton's carried shift skips the unshifted attempts that follow a shifted iteration", "[solve][unit]") {
  // Several iterations in a row need a small relative shift. Without carrying, each of them first tries
  // unshifted; with it, the search starts at half the last shift.
  VecX x0, x1;
  const NewtonReport plain = solve_weak(1e-5, 0.0, false, x0), carried = solve_weak(1e-5, 1e-6, false, x1);
  REQUIRE(plain.status == NewtonStatus::Converged);
  REQUIRE(carried.status == NewtonStatus::Converged);
  CHECK(std::abs(x0[0] - 1) < 1e-9);
  CHECK(std::abs(x1[0] - 1) < 1e-9);
  CHECK(std::abs(std::remainder(x0[1], 2 * M_PI)) < 1e-6);
  CHECK(std::abs(std::remainder(x1[1], 2 * M_PI)) < 1e-6);
  INFO("factorizations: " << plain.factorizations << " plain, " << carried.factorizations << " carried; shifted iterations "
                          << plain.shifted_iterations << " and " << carried.shifted_iterations);
  CHECK(plain.shifted_iterations >= 2);
  CHECK(carried.factorizations < plain.factorizations);
  CHECK(carried.hessian_pd);
}

TEST_CASE("Newton carries no large shift and none in the exact phase", "[solve][unit]") {
  auto same = [](const NewtonReport& a, const NewtonReport& b, const VecX& xa, const VecX& xb) {
    CHECK(a.status == NewtonStatus::Converged);
    CHECK(a.factorizations == b.factorizations);
    CHECK(a.iterations == b.iterations);
    CHECK(xa == xb);
  };
  VecX x0, x1;
  // eps = 1: relative shifts near 1, above shift_carry_max.
  const NewtonReport large0 = solve_weak(1.0, 0.0, false, x0), large1 = solve_weak(1.0, 1e-6, false, x1);
  CHECK(large0.shifted_iterations >= 2);
  same(large0, large1, x0, x1);
  // Small shifts, but in the exact phase.
  const NewtonReport exact0 = solve_weak(1e-5, 0.0, true, x0), exact1 = solve_weak(1e-5, 1e-6, true, x1);
  CHECK(exact0.shifted_iterations >= 2);
  same(exact0, exact1, x0, x1);
}

namespace {
// E(x) = sum_i (cosh(x_i - b_i) - 1) + k/2 sum_i (x_{i+1} - x_i)^2: strictly convex, its Hessian (tridiagonal)
// changes with x, and Newton converges quadratically from 0.
class CoshChain : public Problem {
 public:
  CoshChain(int n, double k) : n_(n), k_(k), b_(n) {
    for (int i = 0; i < n; ++i) b_[i] = 1.5 * std::sin(0.01 * i) + 0.5 * std::cos(0.037 * i);
    pat_.n = n;
    pat_.col_ptr.push_back(0);
    for (int j = 0; j < n; ++j) {
      if (j > 0) pat_.row_idx.push_back(j - 1);
      pat_.row_idx.push_back(j);
      pat_.col_ptr.push_back(static_cast<Index>(pat_.row_idx.size()));
    }
  }
  Index num_vars() const override { return n_; }
  void set_vars(const VecX& x) override { x_ = x; }
  double energy() override {
    double e = 0;
    for (int i = 0; i < n_; ++i) e += std::cosh(x_[i] - b_[i]) - 1;
    for (int i = 0; i + 1 < n_; ++i) e += 0.5 * k_ * (x_[i + 1] - x_[i]) * (x_[i + 1] - x_[i]);
    return e;
  }
  void gradient(VecX& g) override {
    g.resize(n_);
    for (int i = 0; i < n_; ++i) g[i] = std::sinh(x_[i] - b_[i]);
    for (int i = 0; i + 1 < n_; ++i) {
      const double d = k_ * (x_[i + 1] - x_[i]);
      g[i] -= d;
      g[i + 1] += d;
    }
  }
  const SparsityPattern& hessian_pattern() override { return pat_; }
  void hessian(std::vector<double>& v) override {
    v.assign(pat_.row_idx.size(), 0.0);
    for (int j = 0; j < n_; ++j) {
      const Index diag = pat_.col_ptr[j + 1] - 1;
      v[diag] = std::cosh(x_[j] - b_[j]) + k_ * ((j > 0) + (j + 1 < n_));
      if (j > 0) v[diag - 1] = -k_;
    }
  }

 private:
  int n_;
  double k_;
  VecX x_, b_;
  SparsityPattern pat_;
};
}  // namespace

TEST_CASE("Newton's Krylov steps replace factorizations at the end of a solve, with the same bits on any thread count",
          "[solve][unit]") {
  // 6000 unknowns: above kSplitMinDof, so the factorizations and back-substitutions are the split ones.
  auto run = [](int krylov, double cost_ratio, int threads, VecX& x) {
    testing::ThreadCount tc(threads);
    CoshChain p(6000, 3.0);
    NewtonOptions o;
    o.grad_tol = 1e-12;
    o.krylov_max_iterations = krylov;
    o.krylov_cost_ratio = cost_ratio;
    NewtonSolver s(p, o);
    x = VecX::Zero(6000);
    return s.solve(x);
  };
  VecX x_ref, x_k, x_k1, x_guard;
  const NewtonReport ref = run(0, 30, 2, x_ref);
  REQUIRE(ref.status == NewtonStatus::Converged);
  CHECK(ref.krylov_steps == 0);
  // The tridiagonal factor is cheap next to a back-substitution, so CG is affordable only with the cost ratio
  // lowered (the default 30 keeps factorizing here).
  const NewtonReport guard = run(10, 30, 2, x_guard);
  CHECK(guard.krylov_steps == 0);
  CHECK(guard.factorizations == ref.factorizations);
  const NewtonReport kr = run(10, 1e-9, 2, x_k);
  INFO("iterations " << ref.iterations << " / " << kr.iterations << ", factorizations " << ref.factorizations << " / "
                     << kr.factorizations << ", Krylov steps " << kr.krylov_steps << " (" << kr.krylov_iterations
                     << " CG iterations)");
  REQUIRE(kr.status == NewtonStatus::Converged);
  CHECK(kr.hessian_pd);  // the converged iterate is factorized
  CHECK(kr.krylov_steps >= 1);
  CHECK(kr.krylov_iterations >= kr.krylov_steps);
  CHECK(kr.factorizations == ref.factorizations - kr.krylov_steps + (kr.iterations - ref.iterations));
  CHECK(kr.iterations <= ref.iterations + 1);
  int flagged = 0;
  for (const NewtonIteration& it : kr.history) flagged += it.krylov ? 1 : 0;
  CHECK(flagged == kr.krylov_steps);
  CHECK((x_k - x_ref).cwiseAbs().maxCoeff() < 1e-10);
  // One thread: the same path and bits.
  const NewtonReport kr1 = run(10, 1e-9, 1, x_k1);
  CHECK(kr1.krylov_steps == kr.krylov_steps);
  CHECK(kr1.krylov_iterations == kr.krylov_iterations);
  CHECK((x_k1 - x_k).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("Newton with the split factorization in mixed precision converges to the same minimizer", "[solve][unit]") {
  // Single-precision halves (NewtonOptions::precision): every direction is exact only to about 1e-7 x cond(H),
  // so the last iterations converge linearly at about that rate instead of quadratically, but the gradient and
  // the convergence test are exact, so the minimizer is the double solve's to grad_tol / (smallest eigenvalue).
  auto run = [](CholmodSolver::Precision precision, int threads, VecX& x) {
    testing::ThreadCount tc(threads);
    CoshChain p(6000, 3.0);
    NewtonOptions o;
    o.grad_tol = 1e-12;
    o.precision = precision;
    NewtonSolver s(p, o);
    x = VecX::Zero(6000);
    return s.solve(x);
  };
  VecX x_dbl, x_mixed, x_one;
  const NewtonReport dbl = run(CholmodSolver::Precision::Double, 2, x_dbl);
  const NewtonReport mixed = run(CholmodSolver::Precision::Mixed, 2, x_mixed);
  INFO("iterations " << dbl.iterations << " / " << mixed.iterations);
  REQUIRE(dbl.status == NewtonStatus::Converged);
  REQUIRE(mixed.status == NewtonStatus::Converged);
  CHECK(mixed.hessian_pd);
  CHECK(mixed.split_separator > 0);  // the split (and so the single-precision halves) was used
  CHECK(mixed.grad_norm <= 1e-12);
  CHECK(mixed.iterations <= dbl.iterations + 2);
  CHECK((x_mixed - x_dbl).cwiseAbs().maxCoeff() < 1e-10);
  // One thread: the same path and bits.
  const NewtonReport one = run(CholmodSolver::Precision::Mixed, 1, x_one);
  CHECK(one.iterations == mixed.iterations);
  CHECK((x_one - x_mixed).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("Adjoint solves after a mixed-precision Newton solve keep double-precision accuracy", "[solve][unit]") {
  // A stiff chain: H = diag(cosh) + k x (path Laplacian), condition number about 1 + 4k = 4e4, so a solve with
  // the single-precision factor alone has a relative residual of about 1e-7 x 4e4; the refined adjoint solve
  // (NewtonSolver::solve_with_last_factorization) must reach the double factor's accuracy.
  const int n = 6000;
  const double k = 1e4;
  auto residual = [&](CholmodSolver::Precision precision, double& unrefined) {
    CoshChain p(n, k);
    NewtonOptions o;
    o.grad_tol = 1e-10;
    o.precision = precision;
    NewtonSolver s(p, o);
    VecX x = VecX::Zero(n);
    const NewtonReport rep = s.solve(x);
    REQUIRE(rep.status == NewtonStatus::Converged);
    CHECK(rep.single_precision_halves == (precision == CholmodSolver::Precision::Mixed));
    VecX b(n);
    for (int i = 0; i < n; ++i) b[i] = std::cos(0.3 * i) + 0.1;
    VecX y;
    s.solve_with_last_factorization(b, y);
    p.set_vars(x);
    std::vector<double> hv;
    p.hessian(hv);
    VecX hy;
    symmetric_multiply(p.hessian_pattern(), hv, y, hy);
    hy += s.last_shift() * y;
    // The same system with one single-precision solve only (the preconditioner alone), for comparison.
    CholmodSolver f;
    f.set_precision(precision);
    f.analyze(p.hessian_pattern());
    REQUIRE(f.factorize(hv, s.last_shift()));
    VecX y0, hy0;
    f.solve(b, y0);
    symmetric_multiply(p.hessian_pattern(), hv, y0, hy0);
    hy0 += s.last_shift() * y0;
    unrefined = (hy0 - b).norm() / b.norm();
    return (hy - b).norm() / b.norm();
  };
  double raw_double = 0, raw_mixed = 0;
  const double res_double = residual(CholmodSolver::Precision::Double, raw_double);
  const double res_mixed = residual(CholmodSolver::Precision::Mixed, raw_mixed);
  INFO("residuals: double " << std::scientific << res_double << ", mixed " << res_mixed << ", single solves: double "
                             << raw_double << ", mixed " << raw_mixed);
  CHECK(res_double <= 1e-12);
  CHECK(raw_mixed >= 1e-7);  // the single-precision factor alone is far from it
  CHECK(res_mixed <= 1e-11);
}

namespace {
// CoshChain's n unknowns plus a separate pair (a, b) with E = ((1 + d)(a^2 + b^2) - 2 a b) / 2: positive
// definite, but its Hessian [1 + d, -1; -1, 1 + d] rounds to the singular [1, -1; -1, 1] in single precision for
// d = 1e-10, so a single-precision factorization meets a zero pivot there, deterministically.
class ChainWithPair : public Problem {
 public:
  ChainWithPair(int n, double k, double d) : chain_(n, k), n_(n), d_(d) {
    pat_ = chain_.hessian_pattern();
    pat_.n = n + 2;
    pat_.row_idx.push_back(n);  // column n: (n, n)
    pat_.col_ptr.push_back(static_cast<Index>(pat_.row_idx.size()));
    pat_.row_idx.push_back(n);  // column n + 1: (n, n + 1), (n + 1, n + 1)
    pat_.row_idx.push_back(n + 1);
    pat_.col_ptr.push_back(static_cast<Index>(pat_.row_idx.size()));
  }
  Index num_vars() const override { return n_ + 2; }
  void set_vars(const VecX& x) override {
    x_ = x;
    chain_.set_vars(x.head(n_));
  }
  double energy() override {
    const double a = x_[n_], b = x_[n_ + 1];
    return chain_.energy() + 0.5 * ((1 + d_) * (a * a + b * b) - 2 * a * b);
  }
  void gradient(VecX& g) override {
    VecX gc;
    chain_.gradient(gc);
    g.resize(n_ + 2);
    g.head(n_) = gc;
    const double a = x_[n_], b = x_[n_ + 1];
    g[n_] = (1 + d_) * a - b;
    g[n_ + 1] = (1 + d_) * b - a;
  }
  const SparsityPattern& hessian_pattern() override { return pat_; }
  void hessian(std::vector<double>& v) override {
    chain_.hessian(v);
    v.push_back(1 + d_);
    v.push_back(-1);
    v.push_back(1 + d_);
  }

 private:
  CoshChain chain_;
  int n_;
  double d_;
  VecX x_;
  SparsityPattern pat_;
};
}  // namespace

TEST_CASE("Mixed precision settles the definiteness test of a converged iterate in double precision", "[solve][unit]") {
  auto run = [](CholmodSolver::Precision precision, VecX& x) {
    ChainWithPair p(6000, 3.0, 1e-10);
    NewtonOptions o;
    o.grad_tol = 1e-9;
    o.max_iterations = 60;
    o.precision = precision;
    NewtonSolver s(p, o);
    x = VecX::Zero(6002);
    return s.solve(x);
  };
  VecX x_dbl, x_mixed;
  const NewtonReport dbl = run(CholmodSolver::Precision::Double, x_dbl);
  const NewtonReport mixed = run(CholmodSolver::Precision::Mixed, x_mixed);
  INFO("iterations " << dbl.iterations << " / " << mixed.iterations << ", double retries " << mixed.double_precision_retries);
  REQUIRE(dbl.status == NewtonStatus::Converged);
  CHECK(dbl.double_precision_retries == 0);
  CHECK(mixed.single_precision_halves);
  // Every unshifted single-precision factorization fails at the pair, so the iterate that meets grad_tol is
  // factorized again in double precision, which passes: converged, positive definite, no more iterations.
  REQUIRE(mixed.status == NewtonStatus::Converged);
  CHECK(mixed.hessian_pd);
  CHECK(mixed.double_precision_retries >= 1);
  CHECK(mixed.iterations <= dbl.iterations + 5);
  CHECK((x_mixed - x_dbl).cwiseAbs().maxCoeff() < 1e-8);  // the pair stays at its minimiser 0
}
