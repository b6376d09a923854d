#include "inflatable/solve/newton.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"

namespace inflatable::solve {

namespace {
// Value arrays above this length are zeroed and gathered on the OpenMP threads (the forward design's Hessian
// has about 700 000 values).
constexpr std::ptrdiff_t kParallelCopy = 100000;
}  // namespace

std::string to_string(NewtonStatus s) {
  switch (s) {
    case NewtonStatus::Converged: return "converged";
    case NewtonStatus::MaxIterations: return "max_iterations";
    case NewtonStatus::LineSearchFailed: return "line_search_failed";
    case NewtonStatus::ShiftDiverged: return "shift_diverged";
    case NewtonStatus::NonFinite: return "non_finite";
  }
  return "unknown";
}

NewtonSolver::NewtonSolver(Problem& problem, NewtonOptions options)
    : problem_(problem), options_(options), cholmod_(options.ordering), beta_(options.beta) {
  cholmod_.set_blas_threads(options.blas_threads);
  cholmod_.set_split(options.split_factorization);
  cholmod_.set_precision(options.precision);
}

NewtonSolver::~NewtonSolver() = default;

void NewtonSolver::prepare() {
  const Index n = problem_.num_vars();
  const SparsityPattern& full = problem_.hessian_pattern();
  if (full.n != n) throw_internal("Newton: Hessian pattern size does not match the number of variables");
  std::vector<char> fixed(static_cast<std::size_t>(n), 0);
  for (Index v : problem_.fixed_vars()) {
    if (v < 0 || v >= n) throw_internal("Newton: fixed variable out of range");
    fixed[v] = 1;
  }
  free_.clear();
  reduced_of_.assign(static_cast<std::size_t>(n), -1);
  for (Index i = 0; i < n; ++i)
    if (!fixed[i]) {
      reduced_of_[i] = static_cast<Index>(free_.size());
      free_.push_back(i);
    }
  const Index nf = static_cast<Index>(free_.size());
  reduced_.n = nf;
  reduced_.col_ptr.assign(static_cast<std::size_t>(nf + 1), 0);
  reduced_.row_idx.clear();
  value_map_.clear();
  // The four arrays of the pattern's length (4 x 72 MB at 400 000 DoF) on huge pages where the kernel has them.
  reserve_huge(reduced_.row_idx, static_cast<std::size_t>(full.nnz()));
  reserve_huge(value_map_, static_cast<std::size_t>(full.nnz()));
  // Columns of the reduced matrix, in order of the free variables (monotone map keeps rows sorted).
  for (Index jf = 0; jf < nf; ++jf) {
    const Index j = free_[jf];
    for (Index k = full.col_ptr[j]; k < full.col_ptr[j + 1]; ++k) {
      const Index i = full.row_idx[k];
      if (reduced_of_[i] < 0) continue;
      reduced_.row_idx.push_back(reduced_of_[i]);
      value_map_.push_back(k);
    }
    reduced_.col_ptr[jf + 1] = static_cast<Index>(reduced_.row_idx.size());
  }
  diag_pos_.resize(static_cast<std::size_t>(nf));
  for (Index jf = 0; jf < nf; ++jf) {
    diag_pos_[jf] = reduced_.find(jf, jf);
    if (diag_pos_[jf] < 0) throw_internal("Newton: Hessian pattern lacks a diagonal entry");
  }
  reserve_huge(full_values_, static_cast<std::size_t>(full.nnz()));
  full_values_.assign(static_cast<std::size_t>(full.nnz()), 0.0);
  reserve_huge(reduced_values_, static_cast<std::size_t>(reduced_.nnz()));
  reduced_values_.assign(static_cast<std::size_t>(reduced_.nnz()), 0.0);
  cholmod_.analyze(reduced_);
  prepared_ = true;
}

void NewtonSolver::analyze() {
  Stopwatch t;
  prepare();
  cholmod_.prepare_factorization();
  analyze_seconds_ += t.seconds();
}

NewtonReport NewtonSolver::solve(VecX& x, const NewtonCallback& on_iteration) {
  NewtonReport rep;
  Stopwatch total;
  if (x.size() != problem_.num_vars()) throw_internal("Newton: initial guess has the wrong size");
  if (!prepared_) analyze();
  rep.t_analyze = analyze_seconds_;
  analyze_seconds_ = 0;
  const Index nf = static_cast<Index>(free_.size());
  rep.free_vars = nf;
  rep.factor_nnz = cholmod_.factor_nnz();
  VecX g(x.size()), gf(nf), d(nf), step_full = VecX::Zero(x.size()), x_trial;
  bool project = options_.adaptive_projection;
  int pd_streak = 0, indef_streak = 0;
  bool last_iteration_shifted = false;
  problem_.set_hessian_projection(project);

  auto eval_energy = [&](const VecX& xv) {
    Stopwatch t;
    problem_.set_vars(xv);
    const double e = problem_.energy();
    rep.t_energy += t.seconds();
    return e;
  };

  double E = eval_energy(x);
  if (!std::isfinite(E)) {
    rep.status = NewtonStatus::NonFinite;
    rep.energy = E;
    rep.t_total = total.seconds();
    return rep;
  }
  std::vector<double> iterate_energy;
  // Krylov steps (NewtonOptions::krylov_max_iterations): whether the kept factorization is of an exact, unshifted
  // Hessian, and the last step.
  bool factor_exact = false;
  double prev_gnorm = 0, prev_alpha = 0;
  // Preconditioned CG for H dir = -gf from dir = 0 with the kept factorization; true when the residual reached
  // krylov_rtol |gf| within `budget` iterations with positive curvature throughout.
  auto krylov_direction = [&](const VecX& gfree, int budget, VecX& dir) {
    Stopwatch tk;
    const VecX b = -gfree;
    const Pcg run = pcg(b, 0.0, options_.krylov_rtol, budget, dir);
    rep.krylov_iterations += run.iterations;
    rep.t_krylov += tk.seconds();
    return run.converged;
  };
  for (int it = 0;; ++it) {
    iterate_energy.push_back(E);
    Stopwatch tg;
    problem_.gradient(g);
    rep.t_gradient += tg.seconds();
    for (Index k = 0; k < nf; ++k) gf[k] = g[free_[k]];
    const double gnorm = gf.norm();
    rep.energy = E;
    rep.grad_norm = gnorm;
    rep.iterations = it;
    if (!std::isfinite(gnorm)) {
      rep.status = NewtonStatus::NonFinite;
      break;
    }
    // Hessian at the iterate, factorized with an adaptive shift.
    // s of the shift: the largest absolute diagonal entry of the Hessian that is factorized.
    double scale = 1.0;
    auto assemble = [&] {
      Stopwatch th;
      // The zero fill and the gather run on the OpenMP threads (plain copies: the same bits on any count).
      const auto nfull = static_cast<std::ptrdiff_t>(full_values_.size());
      const auto nred = static_cast<std::ptrdiff_t>(value_map_.size());
      double* fv = full_values_.data();
      double* rv = reduced_values_.data();
      const Index* vm = value_map_.data();
#pragma omp parallel for schedule(static) if (nfull > kParallelCopy)
      for (std::ptrdiff_t k = 0; k < nfull; ++k) fv[k] = 0.0;
      problem_.hessian(full_values_);
#pragma omp parallel for schedule(static) if (nred > kParallelCopy)
      for (std::ptrdiff_t k = 0; k < nred; ++k) rv[k] = fv[vm[k]];
      rep.t_hessian += th.seconds();
      scale = 0;
      for (Index p : diag_pos_) scale = std::max(scale, std::abs(reduced_values_[p]));
      if (!(scale > 0) || !std::isfinite(scale)) scale = 1.0;
    };
    assemble();
    double tau = 0;
    bool fell_back = false;
    // A Krylov step instead of a factorization (NewtonOptions::krylov_max_iterations)?
    bool krylov = false;
    if (options_.krylov_max_iterations > 0 && factor_exact && !project && it > 0 && prev_alpha == 1.0 &&
        gnorm > options_.grad_tol && gnorm <= options_.krylov_trigger * prev_gnorm) {
      // One CG iteration costs a back-substitution and a product with the Hessian (NewtonOptions::krylov_cost_ratio).
      const double per_iteration =
          options_.krylov_cost_ratio * 4.0 * (cholmod_.factor_nnz() + static_cast<double>(reduced_.nnz()));
      const double affordable = per_iteration > 0 ? cholmod_.flops() / per_iteration : 0.0;
      const int budget = static_cast<int>(std::min<double>(options_.krylov_max_iterations, affordable));
      if (budget >= 2) krylov = krylov_direction(gf, budget, d);
    }
    if (krylov) {
      ++rep.krylov_steps;
      rep.hessian_pd = false;  // not tested at this iterate (its gradient is above grad_tol)
      last_iteration_shifted = false;
    } else {
      // The carried shift (NewtonOptions::shift_carry_min), in the projected phase only.
      if (options_.shift_carry_min > 0 && project && last_iteration_shifted && beta_ >= options_.shift_carry_min &&
          beta_ <= options_.shift_carry_max)
        tau = beta_;
      bool ok = false;
      // The projected fallback, unless the solve stalls (history[k] holds iteration k's gradient norm).
      const int sw = options_.fallback_stall_window;
      const bool stalled = sw > 0 && it >= sw && gnorm > 0.5 * rep.history[static_cast<std::size_t>(it - sw)].grad_norm;
      const bool fallback_phase = !project && options_.adaptive_projection && options_.projected_fallback;
      for (;;) {
        Stopwatch tf;
        ++rep.factorizations;
        ok = cholmod_.factorize(reduced_values_, tau * scale);
        if (!ok && tau == 0 && !fell_back && gnorm <= options_.grad_tol && cholmod_.single_precision_halves()) {
          // Converged but for the definiteness test, which single precision cannot settle for a Hessian whose
          // smallest eigenvalues are below its round-off (about 1e-7 of the largest): decide it in double.
          ++rep.factorizations;
          ++rep.double_precision_retries;
          ok = cholmod_.factorize_in_double(reduced_values_, tau * scale);
        }
        rep.t_factorize += tf.seconds();
        if (ok) break;
        if (tau == 0 && fallback_phase && !stalled && !fell_back) {
          // The exact phase's Hessian is indefinite: this iteration takes the projected one instead.
          fell_back = true;
          problem_.set_hessian_projection(true);
          assemble();
          problem_.set_hessian_projection(false);
          continue;
        }
        tau = std::max(4 * tau, beta_);
        if (tau > options_.tau_max) break;
      }
      last_shift_ = tau * scale;
      rep.last_tau = tau;
      if (!ok) {
        rep.status = NewtonStatus::ShiftDiverged;
        break;
      }
      rep.hessian_pd = (tau <= options_.pd_tolerance) && !fell_back;
      factor_exact = tau == 0 && !fell_back && !project;
      rep.fallback_iterations += fell_back ? 1 : 0;
      rep.stall_shifted_iterations += (fallback_phase && stalled && tau > 0) ? 1 : 0;
      last_iteration_shifted = tau > 0;
      if (tau > 0) {
        ++rep.shifted_iterations;
        beta_ = std::max(tau / 2, options_.beta_min);
      }
      if (options_.adaptive_projection) {
        // Exact Hessian indefinite -> count; projected Hessian PD -> count towards switching off.
        if (tau == 0 && !fell_back) {
          ++pd_streak;
          indef_streak = 0;
        } else {
          ++indef_streak;
          pd_streak = 0;
        }
        if (project && pd_streak >= options_.project_off_after) {
          project = false;
          pd_streak = 0;
          problem_.set_hessian_projection(false);
        } else if (!project && indef_streak >= options_.project_on_after) {
          project = true;
          indef_streak = 0;
          problem_.set_hessian_projection(true);
        }
      }
    }  // not a Krylov step
    if (gnorm <= options_.grad_tol && rep.hessian_pd) {
      rep.status = NewtonStatus::Converged;
      break;
    }
    const int w = options_.energy_window;
    if (options_.energy_rtol > 0 && rep.hessian_pd && w > 0 && it >= w &&
        iterate_energy[it - w] - E <= options_.energy_rtol * w * std::abs(E)) {
      rep.status = NewtonStatus::Converged;
      rep.converged_on_energy = true;
      break;
    }
    if (it >= options_.max_iterations) {
      rep.status = NewtonStatus::MaxIterations;
      break;
    }
    if (!krylov) {
      Stopwatch ts;
      VecX rhs = -gf;
      cholmod_.solve(rhs, d);
      rep.t_solve += ts.seconds();
    }

    // Line search on the Newton direction, then gradient-descent fallbacks.
    auto line_search = [&](const VecX& dir, double& alpha_out, double& E_out) {
      const double slope = gf.dot(dir);
      if (!(slope < 0)) return false;
      double alpha = 1.0;
      const double tiny = 1e-12 * std::max(1.0, std::abs(E));
      for (int bt = 0; bt <= options_.max_backtracks; ++bt) {
        step_full.setZero();
        for (Index k = 0; k < nf; ++k) step_full[free_[k]] = alpha * dir[k];
        x_trial = x + step_full;
        const double Et = eval_energy(x_trial);
        if (std::isfinite(Et) &&
            (Et - E <= options_.armijo_c1 * alpha * slope || (-alpha * slope < tiny && Et - E <= tiny))) {
          alpha_out = alpha;
          E_out = Et;
          return true;
        }
        ++rep.backtracks;
        alpha *= 0.5;
      }
      return false;
    };
    double alpha = 0, E_new = E;
    bool gd = false;
    bool accepted = line_search(d, alpha, E_new);
    if (!accepted) {
      const double len = d.norm();
      for (int k = 0; k < options_.gd_fallback_steps && !accepted; ++k) {
        ++rep.gd_steps;
        VecX dg = -gf * (len / std::max(gnorm, std::numeric_limits<double>::min()));
        accepted = line_search(dg, alpha, E_new);
        gd = true;
        if (accepted) d = dg;
      }
    }
    if (!accepted) {
      problem_.set_vars(x);  // restore the problem's state at the last iterate
      rep.status = NewtonStatus::LineSearchFailed;
      break;
    }
    x = x_trial;  // the state of the problem is at x_trial = x
    E = E_new;
    prev_gnorm = gnorm;
    prev_alpha = gd ? 0.0 : alpha;
    NewtonIteration rec{it, E, gnorm, tau, alpha * d.norm(), alpha, alpha * d.cwiseAbs().maxCoeff(),
                        gd, fell_back, krylov};
    rep.history.push_back(rec);
    if (on_iteration) on_iteration(rec);
  }
  rep.factor_nnz = cholmod_.factor_nnz();
  rep.split_separator = cholmod_.split_separator();
  rep.single_precision_halves = cholmod_.single_precision_halves();
  rep.t_total = total.seconds();
  return rep;
}

NewtonSolver::Pcg NewtonSolver::pcg(const VecX& b, double shift, double rtol, int max_iterations, VecX& x) const {
  const Index nf = b.size();
  VecX r = b, z, p, Ap;
  x.setZero(nf);
  cholmod_.solve(r, z);
  p = z;
  double rz = r.dot(z);
  const double stop = rtol * b.norm();
  Pcg out;
  for (int k = 0; k < max_iterations; ++k) {
    symmetric_multiply(reduced_, reduced_values_, p, Ap);  // serial: the same bits on any thread count
    if (shift != 0) Ap += shift * p;
    const double pap = p.dot(Ap);
    if (!(pap > 0) || !(rz > 0)) break;
    const double a = rz / pap;
    x += a * p;
    r -= a * Ap;
    ++out.iterations;
    if (r.norm() <= stop) {
      out.converged = true;
      break;
    }
    cholmod_.solve(r, z);
    const double rz_next = r.dot(z);
    p = z + (rz_next / rz) * p;
    rz = rz_next;
  }
  return out;
}

void NewtonSolver::solve_with_last_factorization(const VecX& b, VecX& y) const {
  if (!cholmod_.factorized()) throw_internal("Newton: no factorization available for an adjoint solve");
  const Index nf = static_cast<Index>(free_.size());
  VecX bf(nf), yf;
  for (Index k = 0; k < nf; ++k) bf[k] = b[free_[k]];
  if (cholmod_.factorized_in_single() && bf.norm() > 0) {
    // A single-precision factor solves only to about 1e-7 x cond(H); conjugate gradients on the matrix it
    // factorized (the Hessian kept in reduced_values_ plus the shift), preconditioned with it, restore
    // double-precision accuracy in a few iterations. Stopping at a non-positive curvature (round-off at the
    // limit of accuracy) keeps the last iterate.
    const Pcg run = pcg(bf, last_shift_, kAdjointRtol, kAdjointMaxIterations, yf);
    if (run.iterations == 0) {
      // Non-positive curvature at once (the held Hessian is not the factorized one, or is singular to round-off):
      // the plain solve.
      cholmod_.solve(bf, yf);
    } else if (!run.converged) {
      spdlog::warn("adjoint solve: conjugate gradients reached a relative residual above {:g} after {} iterations "
                   "(single-precision factor of an ill-conditioned Hessian; newton.factor_precision \"double\" "
                   "solves exactly)",
                   kAdjointRtol, run.iterations);
    }
  } else {
    cholmod_.solve(bf, yf);
  }
  y.setZero(b.size());
  for (Index k = 0; k < nf; ++k) y[free_[k]] = yf[k];
}

}  // namespace inflatable::solve
