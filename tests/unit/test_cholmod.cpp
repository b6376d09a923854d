// CholmodSolver: the same factorization and solution (to round-off) whatever its thread setting (serialised, automatic,
// host teams region with a thread limit, or called from inside a parallel region), and a non-positive-
// definite matrix reported as such on every path, and the split factorization (two halves on two cores, or
// one after the other on one, with the same bits) equal to the whole one.
#include <catch2/catch.hpp>
#include <omp.h>

#include <cmath>
#include <optional>
#include <string>
#include <thread>

#include "inflatable/core/parallel.hpp"
#include "inflatable/solve/cholmod.hpp"
#include "../support/thread_count.hpp"

using namespace inflatable;
using namespace inflatable::solve;

namespace {
// Upper triangle of the 5-point Laplacian of an m x m grid plus c I (SPD for c > 0, indefinite for c < -8).
void grid_laplacian(int m, double c, SparsityPattern& pat, std::vector<double>& val) {
  const int n = m * m;
  pat.n = n;
  pat.col_ptr.assign(1, 0);
  pat.row_idx.clear();
  val.clear();
  for (int j = 0; j < n; ++j) {
    const int r = j / m, q = j % m;
    if (r > 0) {
      pat.row_idx.push_back(j - m);
      val.push_back(-1.0);
    }
    if (q > 0) {
      pat.row_idx.push_back(j - 1);
      val.push_back(-1.0);
    }
    pat.row_idx.push_back(j);
    val.push_back(4.0 + c);
    pat.col_ptr.push_back(static_cast<Index>(pat.row_idx.size()));
  }
}

VecX apply(const SparsityPattern& pat, const std::vector<double>& val, double shift, const VecX& x) {
  VecX y;
  symmetric_multiply(pat, val, x, y);
  return y + shift * x;
}

// Grid Laplacian with distinct edge weights and a diagonal of c + (sum of the weights): every misplaced value shows.
void weighted_grid(int m, double c, SparsityPattern& pat, std::vector<double>& val) {
  grid_laplacian(m, 0.0, pat, val);
  std::vector<double> diag(static_cast<std::size_t>(pat.n), c);
  for (Index j = 0; j < pat.n; ++j)
    for (Index k = pat.col_ptr[j]; k < pat.col_ptr[j + 1]; ++k) {
      const Index i = pat.row_idx[k];
      if (i == j) continue;
      const double w = 1.0 + 0.5 * std::sin(1.3 * static_cast<double>(i) + 0.7 * static_cast<double>(j));
      val[static_cast<std::size_t>(k)] = -w;
      diag[static_cast<std::size_t>(i)] += w;
      diag[static_cast<std::size_t>(j)] += w;
    }
  for (Index j = 0; j < pat.n; ++j) val[static_cast<std::size_t>(pat.col_ptr[j + 1] - 1)] = diag[static_cast<std::size_t>(j)];
}

// A right-hand side without structure (any misplaced entry of a solve shows in the residual).
VecX scrambled_rhs(Index n) {
  VecX b(n);
  for (Index i = 0; i < n; ++i) b[i] = std::cos(0.11 * static_cast<double>(i * i)) + 0.2;
  return b;
}

// Factorizes A + shift I and solves for b from one thread of a parallel region; false if not definite.
bool solve_in_parallel_region(CholmodSolver& s, const std::vector<double>& val, double shift, const VecX& b, VecX& x) {
  bool ok = false;
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    {
      ok = s.factorize(val, shift);
      if (ok) s.solve(b, x);
    }
  }
  return ok;
}
}  // namespace

TEST_CASE("CHOLMOD gives the same solution on one thread, on every core and inside a parallel region",
          "[solve][unit]") {
  SparsityPattern pat;
  std::vector<double> val;
  grid_laplacian(120, 1e-3, pat, val);
  VecX b(pat.n);
  for (Index i = 0; i < pat.n; ++i) b[i] = std::sin(0.37 * static_cast<double>(i)) + 0.1;

  CholmodSolver ref;
  ref.set_blas_threads(1);
  ref.analyze(pat);
  REQUIRE(ref.threads() == 1);
  REQUIRE(ref.factorize(val, 0.5));
  VecX x_ref;
  ref.solve(b, x_ref);
  const double res = (apply(pat, val, 0.5, x_ref) - b).norm() / b.norm();
  CHECK(res < 1e-12);

  for (int threads : {0, 2, 8}) {
    CAPTURE(threads);
    CholmodSolver s;
    s.set_blas_threads(threads);
    s.analyze(pat);
    CHECK(s.threads() == (threads == 0 ? 1 : threads));  // automatic: one thread for this small grid
    REQUIRE(s.factorize(val, 0.5));
    VecX x;
    s.solve(b, x);
    CHECK((x - x_ref).norm() <= 1e-12 * x_ref.norm());
    // Negative definite after the shift: reported, on the threaded path too.
    CHECK_FALSE(s.factorize(val, -9.0));
    CHECK_FALSE(s.factorized());
    REQUIRE(s.factorize(val, 0.5));

    // From inside a parallel region (no host teams region can open there): serialised, same result.
    VecX x_par;
    REQUIRE(solve_in_parallel_region(s, val, 0.5, b, x_par));
    CHECK((x_par - x_ref).norm() <= 1e-12 * x_ref.norm());
  }
}

TEST_CASE("CHOLMOD's automatic thread choice keeps a small factorization on one thread", "[solve][unit]") {
  SparsityPattern pat;
  std::vector<double> val;
  grid_laplacian(40, 1.0, pat, val);
  CholmodSolver s;  // default: automatic
  s.analyze(pat);
  // A 1600-unknown grid needs far fewer than kParallelFlops: one thread.
  CHECK(s.threads() == 1);
}

TEST_CASE("CHOLMOD solves a matrix with distinct entries to round-off under every ordering", "[solve][unit]") {
  // By default the solver hands CHOLMOD a pre-permuted copy of the matrix (cholmod.cpp): every value must
  // reach its permuted slot and the solution must come back in the caller's order. Distinct edge weights
  // and diagonal entries make any misplaced value show in the residual, and the plain path (CHOLMOD's own
  // permutation) must give the same solution.
  SparsityPattern pat;
  std::vector<double> val;
  weighted_grid(40, 1e-2, pat, val);
  const VecX b = scrambled_rhs(pat.n);
  for (auto ord : {CholmodSolver::Ordering::Auto, CholmodSolver::Ordering::Amd, CholmodSolver::Ordering::Metis,
                   CholmodSolver::Ordering::Nesdis}) {
    CholmodSolver plain(ord), pre(ord);
    plain.set_prepermute(false);
    plain.analyze(pat);
    pre.analyze(pat);
    REQUIRE(pre.factor_nnz() == plain.factor_nnz());
    for (double shift : {0.0, 0.3, 1.0}) {
      INFO("ordering " << pre.ordering_name() << ", shift " << shift);
      REQUIRE(plain.factorize(val, shift));
      REQUIRE(pre.factorize(val, shift));
      CHECK(pre.factor_nnz() == plain.factor_nnz());
      VecX x_plain, x_pre;
      plain.solve(b, x_plain);
      pre.solve(b, x_pre);
      CHECK((apply(pat, val, shift, x_plain) - b).norm() <= 1e-11 * b.norm());
      CHECK((apply(pat, val, shift, x_pre) - b).norm() <= 1e-11 * b.norm());
      CHECK((x_pre - x_plain).norm() <= 1e-14 * x_plain.norm());  // the same factor, to round-off
    }
    CHECK_FALSE(pre.factorize(val, -9.0));  // indefinite, on the pre-permuted path too
    CHECK_FALSE(pre.factorized());
    REQUIRE(pre.factorize(val, 0.3));
  }
}


TEST_CASE("CHOLMOD's split factorization gives the whole factor's solutions and definiteness", "[solve][unit]") {
  // 150 x 150 grid: 22 500 unknowns, above kSplitMinDof, so the default solver splits its nested-dissection
  // tree into two halves and a dense separator (cholmod.cpp: plan_split), on any number of cores.
  SparsityPattern pat;
  std::vector<double> val;
  weighted_grid(150, 1e-3, pat, val);
  const VecX b = scrambled_rhs(pat.n);
  CholmodSolver whole, split;
  whole.set_split(false);
  whole.analyze(pat);
  split.analyze(pat);
  for (double shift : {0.0, 0.25, 2.0}) {
    INFO("shift " << shift);
    REQUIRE(whole.factorize(val, shift));
    REQUIRE(split.factorize(val, shift));
    CHECK_FALSE(whole.split_active());
    CHECK(split.split_active());
    // A separator of the order of the grid's side (a nested-dissection cut), not the whole matrix.
    CHECK(split.split_separator() > 0);
    CHECK(split.split_separator() < 2 * 150);
    VecX x_whole, x_split;
    whole.solve(b, x_whole);
    split.solve(b, x_split);
    CHECK((apply(pat, val, shift, x_split) - b).norm() <= 1e-11 * b.norm());
    CHECK((x_split - x_whole).norm() <= 1e-10 * x_whole.norm());
  }
  // Not positive definite: the smallest eigenvalue of the weighted Laplacian is about 1e-3, so a shift of
  // -0.01 leaves a few negative eigenvalues, which live in the smooth (separator-coupled) modes.
  CHECK_FALSE(whole.factorize(val, -0.01));
  CHECK_FALSE(split.factorize(val, -0.01));
  CHECK_FALSE(split.factorized());
  CHECK_FALSE(split.factorize(val, -20.0));
  REQUIRE(split.factorize(val, 0.25));

  // From inside a parallel region: the halves run one after the other, same solution.
  VecX x_ref, x_par;
  split.solve(b, x_ref);
  REQUIRE(solve_in_parallel_region(split, val, 0.25, b, x_par));
  CHECK((x_par - x_ref).norm() <= 1e-13 * x_ref.norm());

  // With one OpenMP thread the halves run one after the other and the dense part's tiles on one thread: the
  // same split and the same bits as on every core (x_ref), so a solve does not depend on the thread count.
  if (omp_get_num_procs() < 2 || omp_get_max_threads() < 2) WARN("one core or thread: both runs below take the same path");
  {
    testing::ThreadCount threads(1);
    CholmodSolver one;
    one.analyze(pat);
    REQUIRE(one.factorize(val, 0.25));
    VecX x_one;
    one.solve(b, x_one);
    CHECK(one.split_active());
    CHECK(one.split_separator() == split.split_separator());
    CHECK((x_one - x_ref).cwiseAbs().maxCoeff() == 0.0);
  }

  // The pattern-only work (the split plan, the halves' analyses, the factor's allocation) done ahead on another
  // thread, as simulate does for the fine level while the coarse levels solve: the same bits.
  {
    CholmodSolver ahead;
    CHECK_THROWS(ahead.prepare_factorization());  // before analyze
    std::thread worker([&] {
      omp_set_num_threads(1);
      ahead.analyze(pat);
      ahead.prepare_factorization();
      ahead.prepare_factorization();  // once only
    });
    worker.join();
    CHECK(ahead.split_active());
    REQUIRE(ahead.factorize(val, 0.25));
    VecX x_ahead;
    ahead.solve(b, x_ahead);
    CHECK(ahead.split_separator() == split.split_separator());
    CHECK((x_ahead - x_ref).cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("CHOLMOD orders two matrices at the same time on two threads as it does one after the other", "[solve][unit]") {
  // METIS draws from one process-wide random-number generator; CholmodSolver::analyze computes one ordering at a
  // time (simulate analyses its fine level while a coarse level is analysed), so the orderings, split separators
  // and solutions do not depend on the timing.
  SparsityPattern pa, pb;
  std::vector<double> va, vb;
  weighted_grid(120, 1e-2, pa, va);
  weighted_grid(90, 1e-2, pb, vb);
  const VecX ba = scrambled_rhs(pa.n), bb = scrambled_rhs(pb.n);
  auto solve_one = [](const SparsityPattern& p, const std::vector<double>& v, const VecX& b, VecX& x, Index& ns) {
    omp_set_num_threads(1);
    CholmodSolver s;
    s.analyze(p);
    if (!s.factorize(v, 0.0)) return false;
    s.solve(b, x);
    ns = s.split_separator();
    return true;
  };
  VecX xa_ref, xb_ref;
  Index nsa_ref = 0, nsb_ref = 0;
  {
    testing::ThreadCount threads(1);
    REQUIRE(solve_one(pa, va, ba, xa_ref, nsa_ref));
    REQUIRE(solve_one(pb, vb, bb, xb_ref, nsb_ref));
  }
  for (int round = 0; round < 6; ++round) {
    INFO("round " << round);
    VecX xa, xb;
    Index nsa = 0, nsb = 0;
    bool oka = false, okb = false;
    std::thread ta([&] { oka = solve_one(pa, va, ba, xa, nsa); });
    std::thread tb([&] { okb = solve_one(pb, vb, bb, xb, nsb); });
    ta.join();
    tb.join();
    REQUIRE(oka);
    REQUIRE(okb);
    CHECK(nsa == nsa_ref);
    CHECK(nsb == nsb_ref);
    CHECK((xa - xa_ref).cwiseAbs().maxCoeff() == 0.0);
    CHECK((xb - xb_ref).cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("CHOLMOD's split factorization handles a matrix of independent blocks", "[solve][unit]") {
  // Two uncoupled grids (block diagonal): the elimination forest has two roots.
  SparsityPattern one, pat;
  std::vector<double> v1, val;
  weighted_grid(70, 0.5, one, v1);
  pat.n = 2 * one.n;
  pat.col_ptr = one.col_ptr;
  pat.row_idx = one.row_idx;
  val = v1;
  for (Index j = 0; j < one.n; ++j) {
    for (Index k = one.col_ptr[j]; k < one.col_ptr[j + 1]; ++k) {
      pat.row_idx.push_back(one.row_idx[k] + one.n);
      val.push_back(2.0 * v1[static_cast<std::size_t>(k)]);
    }
    pat.col_ptr.push_back(static_cast<Index>(pat.row_idx.size()));
  }
  VecX b(pat.n);
  for (Index i = 0; i < pat.n; ++i) b[i] = std::sin(0.29 * static_cast<double>(i)) - 0.3;
  CholmodSolver s;
  s.analyze(pat);
  REQUIRE(s.factorize(val, 0.0));
  VecX x;
  s.solve(b, x);
  CHECK((apply(pat, val, 0.0, x) - b).norm() <= 1e-11 * b.norm());
  // The second block hangs beside the first one's separator chain and goes to one half whole.
  CHECK(s.split_active());
  CHECK_FALSE(s.factorize(val, -100.0));
}

TEST_CASE("CHOLMOD's split factorization stays exact after a half stopped at an indefinite pivot", "[solve][unit]") {
  // One negative diagonal entry at a grid corner: a local indefiniteness that one half meets early. The other
  // half is then stopped (cholmod.cpp: the BLAS routines give up for it), and the next factorization of the
  // definite matrix must give the very bits it gave before, on every core and on one thread.
  SparsityPattern pat;
  std::vector<double> val;
  weighted_grid(150, 1e-3, pat, val);
  std::vector<double> bad = val;
  const std::size_t corner = static_cast<std::size_t>(pat.col_ptr[1] - 1);  // diagonal of column 0
  bad[corner] = -5.0;
  const VecX b = scrambled_rhs(pat.n);
  for (int threads : {0, 1}) {
    INFO("threads " << (threads == 0 ? std::string("all") : std::to_string(threads)));
    std::optional<testing::ThreadCount> limit;
    if (threads > 0) limit.emplace(threads);
    CholmodSolver s;
    s.analyze(pat);
    REQUIRE(s.factorize(val, 0.0));
    REQUIRE(s.split_active());
    VecX x_before, x_after;
    s.solve(b, x_before);
    for (int k = 0; k < 3; ++k) {
      CHECK_FALSE(s.factorize(bad, 0.0));
      CHECK_FALSE(s.factorized());
    }
    REQUIRE(s.factorize(val, 0.0));
    s.solve(b, x_after);
    CHECK((x_after - x_before).cwiseAbs().maxCoeff() == 0.0);
    CHECK((apply(pat, val, 0.0, x_after) - b).norm() <= 1e-11 * b.norm());
    // A shift that makes the corner definite again factorizes too.
    CHECK(s.factorize(bad, 6.0));
  }
}

TEST_CASE("The split factorization in mixed precision solves to single-precision accuracy on every path", "[solve][unit]") {
  // The halves' factors in single precision (CholmodSolver::Precision::Mixed, supernodal.hpp). A solve then has
  // the backward error of a float factor: ||A x - b|| / (||A|| ||x|| + ||b||) of a few times float's unit
  // round-off (6e-8), where a double factor gives about 1e-16; its error in x is at most about that times the
  // condition number. This grid's eigenvalues lie in [1e-3, 12] (Gershgorin: edge weights 0.5-1.5, four per
  // node) plus the shift, so ||A|| <= 12 + shift and cond <= (12 + shift) / (1e-3 + shift): 1.2e4 for shift 0.
  SparsityPattern pat;
  std::vector<double> val;
  weighted_grid(150, 1e-3, pat, val);
  const VecX b = scrambled_rhs(pat.n);
  CholmodSolver dbl, mixed;
  mixed.set_precision(CholmodSolver::Precision::Mixed);
  CHECK(dbl.precision() == CholmodSolver::Precision::Double);  // the default
  dbl.analyze(pat);
  mixed.analyze(pat);
  for (double shift : {0.0, 0.25, 2.0}) {
    INFO("shift " << shift);
    REQUIRE(dbl.factorize(val, shift));
    REQUIRE(mixed.factorize(val, shift));
    REQUIRE(mixed.split_active());
    VecX x_dbl, x_mixed;
    dbl.solve(b, x_dbl);
    mixed.solve(b, x_mixed);
    const double norm_a = 12.0 + shift, cond = norm_a / (1e-3 + shift);
    const double backward = (apply(pat, val, shift, x_mixed) - b).norm() / (norm_a * x_mixed.norm() + b.norm());
    const double error = (x_mixed - x_dbl).norm() / x_dbl.norm();
    CAPTURE(backward, error, cond);
    CHECK(backward <= 1e-6);
    CHECK(error <= 1e-7 * cond);
    // Not the double factor's answer: a float factor's round-off shows (this cannot pass by accident if the halves
    // were still factorized in double precision).
    CHECK(backward >= 1e-12);
  }
  // Definiteness as the double factor reports it (the smooth modes go negative at shift -0.01).
  CHECK_FALSE(mixed.factorize(val, -0.01));
  CHECK_FALSE(mixed.factorized());
  CHECK_FALSE(mixed.factorize(val, -20.0));
  REQUIRE(mixed.factorize(val, 0.25));
  VecX x_ref;
  mixed.solve(b, x_ref);
  // Inside a parallel region, on one thread, and after a half stopped at a local indefinite pivot: the same bits.
  VecX x_par;
  REQUIRE(solve_in_parallel_region(mixed, val, 0.25, b, x_par));
  CHECK((x_par - x_ref).cwiseAbs().maxCoeff() == 0.0);
  {
    testing::ThreadCount threads(1);
    CholmodSolver one;
    one.set_precision(CholmodSolver::Precision::Mixed);
    one.analyze(pat);
    REQUIRE(one.factorize(val, 0.25));
    REQUIRE(one.split_active());
    VecX x_one;
    one.solve(b, x_one);
    CHECK((x_one - x_ref).cwiseAbs().maxCoeff() == 0.0);
  }
  std::vector<double> bad = val;
  bad[static_cast<std::size_t>(pat.col_ptr[1] - 1)] = -5.0;  // the diagonal of column 0, a grid corner
  for (int k = 0; k < 2; ++k) CHECK_FALSE(mixed.factorize(bad, 0.0));
  CHECK(mixed.factorize(bad, 6.0));
  REQUIRE(mixed.factorize(val, 0.25));
  VecX x_after;
  mixed.solve(b, x_after);
  CHECK((x_after - x_ref).cwiseAbs().maxCoeff() == 0.0);
  CHECK(mixed.factorized_in_single());
  // One factorization in double precision on request (the definiteness retry): the double split's very bits; the
  // next one is in single precision again.
  REQUIRE(mixed.factorize_in_double(val, 0.25));
  CHECK_FALSE(mixed.factorized_in_single());
  REQUIRE(dbl.factorize(val, 0.25));
  VecX x_mixed_dbl, x_dbl_ref;
  mixed.solve(b, x_mixed_dbl);
  dbl.solve(b, x_dbl_ref);
  CHECK((x_mixed_dbl - x_dbl_ref).cwiseAbs().maxCoeff() == 0.0);
  CHECK_FALSE(mixed.factorize_in_double(val, -0.01));
  REQUIRE(mixed.factorize(val, 0.25));
  CHECK(mixed.factorized_in_single());
  VecX x_again;
  mixed.solve(b, x_again);
  CHECK((x_again - x_ref).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("The OpenMP runtime that CHOLMOD and OpenBLAS call is the one the build linked", "[cholmod][openmp]") {
  // CMakeLists.txt links LLVM's libomp ahead of the libgomp that CHOLMOD and OpenBLAS pull in, so that their
  // parallel regions run on it. openmp_runtime() looks GOMP_parallel up at the version CHOLMOD and OpenBLAS
  // reference (GOMP_4.0) in the dynamic linker's global scope, which is where their calls bind.
  const std::string runtime = openmp_runtime();
  INFO("runtime: " << runtime);
  CHECK(runtime.rfind(std::string(INFLATABLE_OPENMP_LIBRARY) + ".so", 0) == 0);
  // Nested regions are serialised the same way on either runtime (run_two and with_cholmod_threads rely on it).
  // Two threads are only guaranteed where run_two itself would use two.
  if (omp_get_max_threads() < 2 || omp_get_num_procs() < 2 || omp_get_thread_limit() < 2 || omp_get_dynamic()) {
    WARN("fewer than two OpenMP threads available: the nested-region check is skipped");
    return;
  }
  const int saved = omp_get_max_active_levels();
  omp_set_max_active_levels(1);
  int inner_threads = 0, outer_threads = 0;
#pragma omp parallel num_threads(2)
  {
#pragma omp master
    {
      outer_threads = omp_get_num_threads();
#pragma omp parallel num_threads(4)
      {
#pragma omp master
        inner_threads = omp_get_num_threads();
      }
    }
  }
  omp_set_max_active_levels(saved);
  CHECK(outer_threads == 2);
  CHECK(inner_threads == 1);
}
