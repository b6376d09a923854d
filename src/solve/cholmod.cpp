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
  // The matrix given to CHOLMOD. After analyze(): the caller's upper triangle, with the fill-reducing
  // ordering left to CHOLMOD. For that input every cholmod_factorize builds a transposed, permuted copy of
  // the whole matrix (allocation, counting pass, scatter). So at the first factorization (unless
  // set_prepermute(false)) the solver switches to P A P^T as its lower triangle, analysed in its natural
  // order, which CHOLMOD factorizes as it stands; the factor is the same to the last bit. Measured per
  // factorization: forward design (33 000 DoF) 71 -> 66 ms; 410 000 DoF 1.97 -> 1.61 s and 2.35 -> 2.00 s
  // (two threads), less peak memory (1187 -> 1148 MiB in bench-simulate). The switch costs one pass
  // over the pattern and a second symbolic analysis without ordering, 1.0 s at 410 000 DoF (METIS: 2.9 s).
  cholmod_sparse* A = nullptr;
  cholmod_factor* L = nullptr;
  bool permuted = false;                 // A holds P A P^T (lower), L its natural-order analysis
  std::vector<Index> to_permuted;        // permuted: value k of the caller's pattern -> its slot in A->x
  std::vector<SuiteSparse_long> perm;    // permuted: row k of P A P^T is row perm[k] of the caller's matrix
  Ordering ordering;
  bool factor_ok = false;
  Index n = 0;
  double flops = 0;  // floating-point operations of one numeric factorization (symbolic analysis)

  // Symbolic analysis of A on the requested threads (automatic = 0: one, since the flop count that decides is
  // only known afterwards).
  cholmod_factor* analyze(int threads) {
    return with_cholmod_threads(threads > 0 ? threads : 1, [&] { return cholmod_l_analyze(A, &c); });
  }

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
  m.permuted = false;
  m.to_permuted.clear();
  m.perm.clear();
  m.n = p.n;
  m.A = cholmod_l_allocate_sparse(static_cast<size_t>(p.n), static_cast<size_t>(p.n),
                                  static_cast<size_t>(p.nnz()), /*sorted*/ 1, /*packed*/ 1, /*stype*/ 1,
                                  CHOLMOD_REAL, &m.c);
  if (!m.A) throw_internal("CHOLMOD: cannot allocate a " + std::to_string(p.n) + " x " + std::to_string(p.n) +
                           " matrix with " + std::to_string(p.nnz()) + " nonzeros");
  auto* cp = static_cast<SuiteSparse_long*>(m.A->p);
  auto* ri = static_cast<SuiteSparse_long*>(m.A->i);
  for (Index j = 0; j <= p.n; ++j) cp[j] = static_cast<SuiteSparse_long>(p.col_ptr[j]);
  for (Index k = 0; k < p.nnz(); ++k) ri[k] = static_cast<SuiteSparse_long>(p.row_idx[k]);
  std::memset(m.A->x, 0, sizeof(double) * static_cast<size_t>(p.nnz()));
  m.L = m.analyze(blas_threads_);
  if (!m.L || m.c.status < CHOLMOD_OK)
    throw_internal("CHOLMOD: symbolic analysis failed (status " + std::to_string(m.c.status) + ")");
  m.flops = m.c.fl;
}

void CholmodSolver::switch_to_permuted() {
  Impl& m = *impl_;
  const auto n = static_cast<size_t>(m.n);
  const auto* cp = static_cast<const SuiteSparse_long*>(m.A->p);
  const auto* ri = static_cast<const SuiteSparse_long*>(m.A->i);
  const auto nnz = static_cast<size_t>(cp[n]);
  m.perm.resize(n);
  const auto* P = static_cast<const SuiteSparse_long*>(m.L->Perm);
  for (size_t k = 0; k < n; ++k) m.perm[k] = P ? P[k] : static_cast<SuiteSparse_long>(k);
  // The symbolic factor of the caller's ordering is not needed any more; free it before the temporaries.
  cholmod_l_free_factor(&m.L, &m.c);
  std::vector<SuiteSparse_long> inv(n);
  for (size_t k = 0; k < n; ++k) inv[static_cast<size_t>(m.perm[k])] = static_cast<SuiteSparse_long>(k);

  // The pattern of P A P^T, lower triangle, rows sorted in each column, and to_permuted: two stable counting
  // passes, the entries ordered by their permuted row, then dealt out to their permuted columns.
  cholmod_sparse* B = cholmod_l_allocate_sparse(n, n, nnz, /*sorted*/ 1, /*packed*/ 1, /*stype*/ -1, CHOLMOD_REAL,
                                                &m.c);
  if (!B)
    throw_internal("CHOLMOD: cannot allocate the permuted " + std::to_string(n) + " x " + std::to_string(n) +
                   " matrix");
  auto* bp = static_cast<SuiteSparse_long*>(B->p);
  auto* bi = static_cast<SuiteSparse_long*>(B->i);
  std::memset(B->x, 0, sizeof(double) * nnz);
  {
    // Entries in order of their permuted row: the caller's index k and the permuted column.
    std::vector<Index> by_row(nnz);
    std::vector<SuiteSparse_long> by_row_col(nnz);
    std::vector<SuiteSparse_long> start(n + 1, 0);
    std::fill(bp, bp + n + 1, 0);
    for (size_t j = 0; j < n; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) {
        const SuiteSparse_long a = inv[static_cast<size_t>(ri[k])], b = inv[j];
        ++start[static_cast<size_t>(std::max(a, b)) + 1];
        ++bp[std::min(a, b) + 1];
      }
    for (size_t r = 0; r < n; ++r) start[r + 1] += start[r];
    for (size_t c = 0; c < n; ++c) bp[c + 1] += bp[c];
    const std::vector<SuiteSparse_long> row_begin(start);  // permuted row r: [row_begin[r], row_begin[r + 1])
    for (size_t j = 0; j < n; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) {
        const SuiteSparse_long a = inv[static_cast<size_t>(ri[k])], b = inv[j];
        const auto pos = static_cast<size_t>(start[static_cast<size_t>(std::max(a, b))]++);
        by_row[pos] = static_cast<Index>(k);
        by_row_col[pos] = std::min(a, b);
      }
    // Dealt out by increasing row, each column receives its rows in order.
    std::copy(bp, bp + n, start.begin());
    m.to_permuted.assign(nnz, 0);
    for (size_t r = 0; r < n; ++r)
      for (SuiteSparse_long pos = row_begin[r]; pos < row_begin[r + 1]; ++pos) {
        const SuiteSparse_long c = by_row_col[static_cast<size_t>(pos)];
        const SuiteSparse_long slot = start[static_cast<size_t>(c)]++;
        if (slot > bp[c] && bi[slot - 1] == static_cast<SuiteSparse_long>(r)) {
          cholmod_l_free_sparse(&B, &m.c);
          throw_internal("CHOLMOD: duplicate entry in the sparsity pattern");
        }
        bi[slot] = static_cast<SuiteSparse_long>(r);
        m.to_permuted[static_cast<size_t>(by_row[static_cast<size_t>(pos)])] = static_cast<Index>(slot);
      }
  }

  // Supernodal analysis of P A P^T in its natural order. P includes CHOLMOD's postorder of the
  // elimination tree, so this finds the same tree, supernodes and factor nonzeros.
  cholmod_l_free_sparse(&m.A, &m.c);
  m.A = B;
  const int nmethods = m.c.nmethods, ord0 = m.c.method[0].ordering, postorder = m.c.postorder;
  m.c.nmethods = 1;
  m.c.method[0].ordering = CHOLMOD_NATURAL;
  m.c.postorder = 0;
  m.L = m.analyze(blas_threads_);
  m.c.nmethods = nmethods;
  m.c.method[0].ordering = ord0;
  m.c.postorder = postorder;
  if (!m.L || m.c.status < CHOLMOD_OK)
    throw_internal("CHOLMOD: symbolic analysis of the permuted matrix failed (status " +
                   std::to_string(m.c.status) + ")");
  if (m.L->ordering != CHOLMOD_NATURAL)
    throw_internal("CHOLMOD: the analysis of the permuted matrix did not keep its natural ordering");
  m.permuted = true;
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
  if (prepermute_ && !m.permuted) {
    m.factor_ok = false;
    switch_to_permuted();
  }
  auto* ax = static_cast<double*>(m.A->x);
  if (m.permuted) {
    const auto nnz = static_cast<std::ptrdiff_t>(values.size());
    const Index* slot = m.to_permuted.data();
#pragma omp parallel for schedule(static) if (nnz > 200000 && !omp_in_parallel())
    for (std::ptrdiff_t k = 0; k < nnz; ++k) ax[slot[k]] = values[static_cast<size_t>(k)];
  } else {
    std::memcpy(ax, values.data(), sizeof(double) * values.size());
  }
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
  VecX pb;
  if (m.permuted) {
    pb.resize(m.n);
    for (Index k = 0; k < m.n; ++k) pb[k] = b[static_cast<Index>(m.perm[static_cast<size_t>(k)])];
  }
  cholmod_dense B{};
  B.nrow = static_cast<size_t>(m.n);
  B.ncol = 1;
  B.nzmax = static_cast<size_t>(m.n);
  B.d = static_cast<size_t>(m.n);
  B.x = m.permuted ? pb.data() : const_cast<double*>(b.data());
  B.xtype = CHOLMOD_REAL;
  B.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* X = with_cholmod_threads(threads(), [&] { return cholmod_l_solve(CHOLMOD_A, m.L, &B, &m.c); });
  if (!X) throw_internal("CHOLMOD: solve failed");
  const auto* px = static_cast<const double*>(X->x);
  if (m.permuted) {
    x.resize(m.n);
    for (Index k = 0; k < m.n; ++k) x[static_cast<Index>(m.perm[static_cast<size_t>(k)])] = px[k];
  } else {
    x = Eigen::Map<const VecX>(px, m.n);
  }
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
