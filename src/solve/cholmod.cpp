#include "inflatable/solve/cholmod.hpp"

#include <cholmod.h>

#include <omp.h>

#include <algorithm>
#include <cstring>

#include "inflatable/core/error.hpp"

namespace inflatable::solve {

namespace {
// Runs a CHOLMOD call with its OpenMP use under control.
//
// CHOLMOD 3 (SuiteSparse 5, Debian 12) opens its supernodal loops with a hard-coded
// `num_threads(CHOLMOD_OMP_NUM_THREADS)` = 4, which ignores omp_set_num_threads. On a 2-core machine
// every supernode then wakes 4 threads through futexes: measured 550 000 context switches and 40 %
// system time on a 33 000-DoF sheet, and a 400 000-DoF factorization 5x slower (13-15 s against 2.7 s).
// - n = 1: the call runs on the master thread of an active 2-thread region with max-active-levels 1, so
//   every nested region inside CHOLMOD and OpenBLAS (OpenMP variant) is serialised; the second thread
//   waits at the barrier.
// - n > 1 from outside any parallel region: the call runs inside a host `teams` region of one team with
//   thread_limit = min(n, cores). The thread limit caps CHOLMOD's num_threads(4) loops as well as the BLAS,
//   so nothing oversubscribes (the same effect as OMP_THREAD_LIMIT, which OpenMP only reads at start-up).
//   omp_set_dynamic is no alternative: OpenBLAS splits its work for the threads it asked for and spins
//   forever when the runtime hands it fewer.
// - n > 1 inside a parallel region (a host teams region may not be nested there): as n = 1.
template <class F>
auto with_cholmod_threads(int n, F&& f) -> decltype(f()) {
  const int cores = std::max(1, omp_get_num_procs());
  if (n <= 0) n = cores;
  n = std::min(n, cores);
  decltype(f()) result{};
  if (n == 1 || omp_get_level() > 0) {
    if (omp_get_max_threads() > 1 && !omp_in_parallel()) {
      const int saved_levels = omp_get_max_active_levels();
      omp_set_max_active_levels(1);
#pragma omp parallel num_threads(2)
      {
#pragma omp master
        result = f();
      }
      omp_set_max_active_levels(saved_levels);
      return result;
    }
    return f();
  }
  const int saved = omp_get_max_threads();
  omp_set_num_threads(n);
#pragma omp teams num_teams(1) thread_limit(n)
  { result = f(); }
  omp_set_num_threads(saved);
  return result;
}
}  // namespace

struct CholmodSolver::Impl {
  cholmod_common c{};
  // The matrix CHOLMOD factorizes: P A P^T as its lower triangle, P the fill-reducing ordering found in
  // analyze(). The factor L is analysed for the natural ordering of this pre-permuted matrix, so every
  // numeric factorization feeds CHOLMOD its input as is; for the upper triangle of A with the ordering
  // left to CHOLMOD, cholmod_factorize would build the transposed permuted copy of the whole matrix on
  // every call (allocation, counting pass, scatter). Measured per factorization: forward design (33 000
  // DoF) 71 -> 66 ms, 410 000 DoF 1.97 -> 1.61 s and 2.35 -> 2.00 s (two threads), 35 MB less peak memory;
  // the analysis costs one extra pass over the pattern and a cheap second symbolic analysis (+1.0 s at
  // 410 000 DoF, where the METIS ordering alone takes 2.9 s), repaid by the third factorization.
  cholmod_sparse* A = nullptr;
  cholmod_factor* L = nullptr;
  std::vector<Index> to_permuted;             // value k of the caller's pattern -> its slot in A->x
  std::vector<SuiteSparse_long> perm;         // row k of P A P^T is row perm[k] of A
  Ordering ordering;
  bool factor_ok = false;
  Index n = 0;
  double flops = 0;  // floating-point operations of one numeric factorization (symbolic analysis)

  explicit Impl(Ordering o) : ordering(o) {
    cholmod_l_start(&c);
    c.supernodal = CHOLMOD_SUPERNODAL;
    c.final_ll = 0;
    c.quick_return_if_not_posdef = 1;
    c.print = 0;
    c.error_handler = nullptr;
    // Supernode amalgamation (relaxed supernodes): CHOLMOD's defaults (nrelax 4, 16, 48) are tuned for
    // scalar problems; every node here has 3 DoF and a 3x3 block per mesh edge. Merging up to 4x larger
    // supernodes adds a few explicit zeros but feeds the BLAS larger blocks: measured per factorization
    // on the forward design (33 000 DoF) 89 -> 60 ms, at 410 000 DoF 2.65 -> 2.2 s (one thread) and
    // -> 1.6-2.0 s (two BLAS threads), for 13 % more factor memory (1.05 -> 1.19 GiB peak).
    c.nrelax[0] = 16;
    c.nrelax[1] = 64;
    c.nrelax[2] = 192;
    switch (ordering) {
      case Ordering::Auto:
        break;
      case Ordering::Amd:
        c.nmethods = 1;
        c.method[0].ordering = CHOLMOD_AMD;
        c.postorder = 1;
        break;
      case Ordering::Metis:
        c.nmethods = 1;
        c.method[0].ordering = CHOLMOD_METIS;
        c.postorder = 1;
        break;
      case Ordering::Nesdis:
        c.nmethods = 1;
        c.method[0].ordering = CHOLMOD_NESDIS;
        c.postorder = 1;
        break;
    }
  }
  ~Impl() {
    if (L) cholmod_l_free_factor(&L, &c);
    if (A) cholmod_l_free_sparse(&A, &c);
    cholmod_l_finish(&c);
  }
};

CholmodSolver::CholmodSolver(Ordering ordering) : impl_(std::make_unique<Impl>(ordering)) {}
CholmodSolver::~CholmodSolver() = default;

bool CholmodSolver::analyzed() const { return impl_->L != nullptr; }
bool CholmodSolver::factorized() const { return impl_->factor_ok; }

void CholmodSolver::analyze(const SparsityPattern& p) {
  Impl& m = *impl_;
  if (m.L) cholmod_l_free_factor(&m.L, &m.c);
  if (m.A) cholmod_l_free_sparse(&m.A, &m.c);
  m.factor_ok = false;
  m.n = p.n;
  const auto n = static_cast<size_t>(p.n), nnz = static_cast<size_t>(p.nnz());
  auto allocate = [&](int stype) {
    cholmod_sparse* a = cholmod_l_allocate_sparse(n, n, nnz, /*sorted*/ 1, /*packed*/ 1, stype, CHOLMOD_REAL, &m.c);
    if (!a) throw_internal("CHOLMOD: cannot allocate a " + std::to_string(p.n) + " x " + std::to_string(p.n) +
                           " matrix with " + std::to_string(p.nnz()) + " nonzeros");
    std::memset(a->x, 0, sizeof(double) * nnz);
    return a;
  };
  auto check = [&](cholmod_factor* f, const char* what) {
    if (!f || m.c.status < CHOLMOD_OK)
      throw_internal(std::string("CHOLMOD: ") + what + " failed (status " + std::to_string(m.c.status) + ")");
  };
  const int analysis_threads = blas_threads_ > 0 ? blas_threads_ : 1;

  // 1. Fill-reducing ordering (and its supernodes) on the upper triangle as given.
  cholmod_sparse* upper = allocate(1);
  auto* cp = static_cast<SuiteSparse_long*>(upper->p);
  auto* ri = static_cast<SuiteSparse_long*>(upper->i);
  for (Index j = 0; j <= p.n; ++j) cp[j] = static_cast<SuiteSparse_long>(p.col_ptr[j]);
  for (Index k = 0; k < p.nnz(); ++k) ri[k] = static_cast<SuiteSparse_long>(p.row_idx[k]);
  cholmod_factor* L0 = with_cholmod_threads(analysis_threads, [&] { return cholmod_l_analyze(upper, &m.c); });
  if (!L0 || m.c.status < CHOLMOD_OK) cholmod_l_free_sparse(&upper, &m.c);
  check(L0, "symbolic analysis");
  m.flops = m.c.fl;
  m.perm.resize(n);
  const auto* P = static_cast<const SuiteSparse_long*>(L0->Perm);
  for (size_t k = 0; k < n; ++k) m.perm[k] = P ? P[k] : static_cast<SuiteSparse_long>(k);
  cholmod_l_free_factor(&L0, &m.c);
  cholmod_l_free_sparse(&upper, &m.c);

  // 2. The pattern of P A P^T, lower triangle, rows sorted in each column, and to_permuted. Two stable
  //    counting passes: the entries ordered by their permuted row, then dealt out to their permuted columns.
  std::vector<SuiteSparse_long> inv(n);
  for (size_t k = 0; k < n; ++k) inv[static_cast<size_t>(m.perm[k])] = static_cast<SuiteSparse_long>(k);
  std::vector<SuiteSparse_long> row_of(nnz), col_of(nnz);
  for (Index j = 0; j < p.n; ++j)
    for (Index k = p.col_ptr[j]; k < p.col_ptr[j + 1]; ++k) {
      const SuiteSparse_long a = inv[static_cast<size_t>(p.row_idx[k])], b = inv[static_cast<size_t>(j)];
      row_of[static_cast<size_t>(k)] = std::max(a, b);
      col_of[static_cast<size_t>(k)] = std::min(a, b);
    }
  std::vector<SuiteSparse_long> start(n + 1, 0);
  for (size_t k = 0; k < nnz; ++k) ++start[static_cast<size_t>(row_of[k]) + 1];
  for (size_t r = 0; r < n; ++r) start[r + 1] += start[r];
  std::vector<Index> by_row(nnz);
  for (size_t k = 0; k < nnz; ++k)
    by_row[static_cast<size_t>(start[static_cast<size_t>(row_of[k])]++)] = static_cast<Index>(k);
  m.A = allocate(-1);
  auto* bp = static_cast<SuiteSparse_long*>(m.A->p);
  auto* bi = static_cast<SuiteSparse_long*>(m.A->i);
  std::fill(bp, bp + n + 1, 0);
  for (size_t k = 0; k < nnz; ++k) ++bp[col_of[k] + 1];
  for (size_t c = 0; c < n; ++c) bp[c + 1] += bp[c];
  std::copy(bp, bp + n, start.begin());
  m.to_permuted.assign(nnz, 0);
  for (const Index k : by_row) {
    const auto ku = static_cast<size_t>(k);
    const SuiteSparse_long slot = start[static_cast<size_t>(col_of[ku])]++;
    if (slot > bp[col_of[ku]] && bi[slot - 1] == row_of[ku])
      throw_internal("CHOLMOD: duplicate entry in the sparsity pattern");
    bi[slot] = row_of[ku];
    m.to_permuted[ku] = static_cast<Index>(slot);
  }

  // 3. Supernodal analysis of the permuted matrix in its natural order. P includes CHOLMOD's postorder of
  //    the elimination tree, so this finds the same tree and supernodes (the same factor nonzeros).
  const int nmethods = m.c.nmethods, ord0 = m.c.method[0].ordering, postorder = m.c.postorder;
  m.c.nmethods = 1;
  m.c.method[0].ordering = CHOLMOD_NATURAL;
  m.c.postorder = 0;
  m.L = with_cholmod_threads(analysis_threads, [&] { return cholmod_l_analyze(m.A, &m.c); });
  m.c.nmethods = nmethods;
  m.c.method[0].ordering = ord0;
  m.c.postorder = postorder;
  check(m.L, "symbolic analysis of the permuted matrix");
  if (m.L->ordering != CHOLMOD_NATURAL)
    throw_internal("CHOLMOD: the analysis of the permuted matrix did not keep its natural ordering");
}

int CholmodSolver::threads() const {
  if (blas_threads_ > 0) return blas_threads_;
  // Automatic: the BLAS only gains on large supernodes. Measured per factorization (2 cores, amalgamated
  // supernodes): 33 000 DoF (7.4e8 flops) 59 ms on one thread against 63-72 ms on two; 103 000 DoF (about
  // 5e9 flops) 0.33 s either way; 410 000 DoF (4.0e10 flops) 2.2 s against 1.6-2.0 s.
  return impl_->flops >= kParallelFlops ? 0 : 1;
}

bool CholmodSolver::factorize(const std::vector<double>& values, double shift) {
  Impl& m = *impl_;
  if (!m.L) throw_internal("CholmodSolver::factorize called before analyze");
  if (static_cast<Index>(values.size()) != static_cast<Index>(m.A->nzmax))
    throw_internal("CholmodSolver::factorize: value array does not match the analysed pattern");
  auto* ax = static_cast<double*>(m.A->x);
  const auto nnz = static_cast<std::ptrdiff_t>(values.size());
  const Index* slot = m.to_permuted.data();
#pragma omp parallel for schedule(static) if (nnz > 200000 && !omp_in_parallel())
  for (std::ptrdiff_t k = 0; k < nnz; ++k) ax[slot[k]] = values[static_cast<size_t>(k)];
  double beta[2] = {shift, 0.0};
  const int ok =
      with_cholmod_threads(threads(), [&] { return cholmod_l_factorize_p(m.A, beta, nullptr, 0, m.L, &m.c); });
  m.factor_ok = ok && m.c.status == CHOLMOD_OK && m.L->minor == m.L->n;
  if (!m.factor_ok && m.c.status != CHOLMOD_NOT_POSDEF && m.c.status < CHOLMOD_OK)
    throw_internal("CHOLMOD: numeric factorization failed (status " + std::to_string(m.c.status) + ")");
  return m.factor_ok;
}

void CholmodSolver::solve(const VecX& b, VecX& x) const {
  Impl& m = *impl_;
  if (!m.factor_ok) throw_internal("CholmodSolver::solve called without a valid factorization");
  if (b.size() != m.n) throw_internal("CholmodSolver::solve: right-hand side has the wrong size");
  VecX pb(m.n);
  for (Index k = 0; k < m.n; ++k) pb[k] = b[static_cast<Index>(m.perm[static_cast<size_t>(k)])];
  cholmod_dense B{};
  B.nrow = static_cast<size_t>(m.n);
  B.ncol = 1;
  B.nzmax = static_cast<size_t>(m.n);
  B.d = static_cast<size_t>(m.n);
  B.x = pb.data();
  B.xtype = CHOLMOD_REAL;
  B.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* X = with_cholmod_threads(threads(), [&] { return cholmod_l_solve(CHOLMOD_A, m.L, &B, &m.c); });
  if (!X) throw_internal("CHOLMOD: solve failed");
  x.resize(m.n);
  const auto* px = static_cast<const double*>(X->x);
  for (Index k = 0; k < m.n; ++k) x[static_cast<Index>(m.perm[static_cast<size_t>(k)])] = px[k];
  cholmod_l_free_dense(&X, &m.c);
}

double CholmodSolver::factor_nnz() const { return impl_->c.lnz; }

std::string CholmodSolver::ordering_name() const {
  switch (impl_->ordering) {
    case Ordering::Auto: return "auto";
    case Ordering::Amd: return "amd";
    case Ordering::Metis: return "metis";
    case Ordering::Nesdis: return "nesdis";
  }
  return "?";
}

}  // namespace inflatable::solve
