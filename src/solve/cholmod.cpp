#include "inflatable/solve/cholmod.hpp"

#include <cholmod.h>

#include <omp.h>

#include <Eigen/Core>
#include <dlfcn.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>

#include "inflatable/core/error.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/solve/supernodal.hpp"

// BLAS / LAPACK, declared as CHOLMOD calls them: without the hidden lengths of the character arguments (all
// single letters, and ignored by OpenBLAS).
//
// This file defines the four routines of a supernodal Cholesky factorization itself (dgemm_, dsyrk_, dtrsm_,
// dpotrf_), and the program's definitions take precedence over the BLAS library's for every caller, CHOLMOD
// included (ELF symbol interposition: libcholmod references them, so the linker exports them from the
// executable). Each forwards to the library's routine (dlsym RTLD_NEXT) unless the calling thread works on a
// half of a split factorization whose other half has already found the matrix indefinite: then it returns at
// once, dpotrf_ reporting "not positive definite", and CHOLMOD (quick_return_if_not_posdef) gives up at its next
// supernode. Without it the other half ran to its end (CHOLMOD 3 cannot be interrupted). Measured per run
// (the same path either way): bench-simulate's 402 231-DoF level, 4 failed factorizations 2.70 -> 0.40 s (a
// successful one 1.26 s), its 101k and 22k levels 0.25 -> 0.07 s and 0.50 -> 0.11 s; the forward design's
// 20 fine and 24 coarse failures 0.75-0.96 -> 0.50-0.59 s and 0.21 -> 0.09-0.10 s. A factorization that
// succeeds never sees the flag, so its bits are those of the library's routines.
// In mixed precision (CholmodSolver::set_precision) the halves are this program's own single-precision
// factorizations (supernodal.hpp), which check the same flag at every supernode and set it themselves.
//
// The parameter lists must be exactly those of the callers: a callee owns its stack-passed arguments, and a
// definition with two more of them (the hidden lengths) let the compiler's tail call overwrite CHOLMOD's locals.
extern "C" {
void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha, const double* a,
            const int* lda, const double* beta, double* c, const int* ldc);
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const double* alpha,
            const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c,
            const int* ldc);
void dtrsm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m, const int* n,
            const double* alpha, const double* a, const int* lda, double* b, const int* ldb);
}

namespace {
// Set while this thread factorizes a half of a split factorization: the flag both halves share.
thread_local std::atomic<bool>* t_half_failed = nullptr;

bool half_aborted() { return t_half_failed != nullptr && t_half_failed->load(std::memory_order_relaxed); }

template <class Fn>
Fn library_routine(const char* name) {
  void* f = dlsym(RTLD_NEXT, name);
  if (!f) {
    std::fprintf(stderr, "inflatable: internal error: the BLAS/LAPACK routine %s is not linked\n", name);
    std::abort();
  }
  return reinterpret_cast<Fn>(f);
}

using DsyrkFn = decltype(&dsyrk_);
using DpotrfFn = decltype(&dpotrf_);
using DgemmFn = decltype(&dgemm_);
using DtrsmFn = decltype(&dtrsm_);
}  // namespace

extern "C" void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha,
                       const double* a, const int* lda, const double* beta, double* c, const int* ldc) {
  static const DsyrkFn f = library_routine<DsyrkFn>("dsyrk_");
  if (half_aborted()) return;
  f(uplo, trans, n, k, alpha, a, lda, beta, c, ldc);
}

extern "C" void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info) {
  static const DpotrfFn f = library_routine<DpotrfFn>("dpotrf_");
  if (half_aborted()) {
    *info = 1;
    return;
  }
  f(uplo, n, a, lda, info);
  if (t_half_failed != nullptr && *info > 0) t_half_failed->store(true, std::memory_order_relaxed);
}

extern "C" void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const double* alpha, const double* a, const int* lda, const double* b, const int* ldb,
                       const double* beta, double* c, const int* ldc) {
  static const DgemmFn f = library_routine<DgemmFn>("dgemm_");
  if (half_aborted()) return;
  f(transa, transb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
}

extern "C" void dtrsm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m,
                       const int* n, const double* alpha, const double* a, const int* lda, double* b,
                       const int* ldb) {
  static const DtrsmFn f = library_routine<DtrsmFn>("dtrsm_");
  if (half_aborted()) return;
  f(side, uplo, transa, diag, m, n, alpha, a, lda, b, ldb);
}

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
// - n <= 0 (automatic): the OpenMP threads the caller allows (allowed_threads).
// - n > 1 inside a parallel region (a host teams region may not be nested there): as n = 1.
// - Only one thread allowed (omp_get_max_threads() == 1) outside any region: a host teams region with
//   thread_limit 1, for the same reason.
// The program runs on LLVM's libomp (CMakeLists.txt), where a serialised region costs no system call; with gcc's
// libgomp (INFLATABLE_OPENMP_RUNTIME=gnu) each one still ends with a futex wake, which the measurements
// above include.
// Threads a call may use: n, or for n <= 0 the OpenMP threads the caller allows (OMP_NUM_THREADS,
// --threads); at most one per core.
int allowed_threads(int n) {
  const int cores = std::max(1, omp_get_num_procs());
  return std::min(n > 0 ? n : omp_get_max_threads(), cores);
}

template <class F>
auto with_cholmod_threads(int n, F&& f) -> decltype(f()) {
  n = allowed_threads(n);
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
    if (omp_get_level() > 0) return f();
    // One thread in all (OMP_NUM_THREADS=1, --threads 1): CHOLMOD's num_threads(4) loops would still open 4
    // threads (the forward design's fine factorization took 240 ms instead of 63); the teams region below,
    // with thread_limit 1, caps them.
  }
  const int saved = omp_get_max_threads();
  omp_set_num_threads(n);
#pragma omp teams num_teams(1) thread_limit(n)
  { result = f(); }
  omp_set_num_threads(saved);
  return result;
}

// Runs f(0) and f(1) on two threads, each with every nested OpenMP region (CHOLMOD's loops, the OpenMP BLAS)
// serialised, as with_cholmod_threads(1) does for one call. Sequential when only one thread is available or
// when called from inside a parallel region. f must not throw.
template <class F>
void run_two(F&& f) {
  if (omp_in_parallel() || omp_get_max_threads() < 2 || omp_get_num_procs() < 2) {
    with_cholmod_threads(1, [&] {
      f(0);
      f(1);
      return 0;
    });
    return;
  }
  const int saved_levels = omp_get_max_active_levels();
  omp_set_max_active_levels(1);
#pragma omp parallel for num_threads(2) schedule(static, 1)
  for (int h = 0; h < 2; ++h) f(h);
  omp_set_max_active_levels(saved_levels);
}

// The settings every CHOLMOD common of this solver shares.
void configure(cholmod_common& c) {
  c.supernodal = CHOLMOD_SUPERNODAL;
  c.final_ll = 0;
  c.quick_return_if_not_posdef = 1;
  c.print = 0;
  c.error_handler = nullptr;
  // Supernode amalgamation (relaxed supernodes): CHOLMOD's defaults (nrelax 4, 16, 48) are tuned for
  // scalar problems; every node here has 3 DoF and a 3x3 block per mesh edge. Merging larger supernodes
  // adds a few explicit zeros but feeds the BLAS larger blocks. With libgomp, whose every parallel region
  // (CHOLMOD opens several per supernode) cost a system call, 4x the defaults was best (forward design 89 ->
  // 60 ms per factorization; s12, before the split). With libomp (CMakeLists.txt) 2x is, and both runtimes now
  // use it (the gnu build is the fallback and was not measured again): per fine factorization on the forward
  // design (split, three runs each) 21.0-21.2 ms against 22.3-22.5 ms for 4x and 23.4-23.8 ms for 1x; at
  // 402 231 DoF 799-821 ms against 836-843 ms (4x) and 812-821 ms (1x), and 86 MB less peak memory than 4x.
  c.nrelax[0] = 8;
  c.nrelax[1] = 32;
  c.nrelax[2] = 96;
}

// The numeric part of a symbolic supernodal factor, allocated now rather than by its first factorization, with
// transparent huge pages asked for (advise_huge_pages). CHOLMOD allocates L->x untouched and zeroes each
// supernode as its first factorization reaches it, so every 4 KiB page of the factor faulted then; on this
// virtual machine a fault costs about 8 us, and the 460 MB of a 400 000-DoF factor about 1 s.
void allocate_numeric(cholmod_factor* L, cholmod_common& c) {
  if (L->xtype != CHOLMOD_PATTERN) return;
  if (!cholmod_l_change_factor(CHOLMOD_REAL, /*to_ll*/ 1, /*to_super*/ 1, /*to_packed*/ 1, /*to_monotonic*/ 1, L, &c) ||
      L->xtype != CHOLMOD_REAL)
    throw_internal("CHOLMOD: cannot allocate a factor of " + std::to_string(L->xsize) + " entries (status " +
                   std::to_string(c.status) + ")");
  advise_huge_pages(L->x, L->xsize * sizeof(double));
}

// CHOLMOD's blocks of kHugeBlockMin bytes or more (the factor, its analysis's copies of the pattern, the
// split's halves) are advised for huge pages (allocate_large: malloc plus the advice on the block's 2 MiB-aligned
// interior). Set once, before the first CHOLMOD call (SuiteSparse_config is global).
void use_large_block_allocator() {
  static const bool installed = [] {
    SuiteSparse_config.malloc_func = &allocate_large;
    return true;
  }();
  (void)installed;
}

// One entry of a lower triangle: row >= col, and k, the index of its value in the caller's pattern.
struct LowerEntry {
  SuiteSparse_long row, col;
  Index k;
};

// The m x m lower-triangular CHOLMOD matrix of the entries (rows sorted in each column, values zero), and
// slot[e.k] = the position of entry e in its values. Two stable counting passes: the entries ordered by row,
// then dealt out to their columns, so that each column receives its rows in increasing order.
template <class Slot>
cholmod_sparse* lower_from_entries(const std::vector<LowerEntry>& e, size_t m, std::vector<Slot>& slot,
                                   cholmod_common& c) {
  cholmod_sparse* A = cholmod_l_allocate_sparse(m, m, e.size(), /*sorted*/ 1, /*packed*/ 1, /*stype*/ -1, CHOLMOD_REAL, &c);
  if (!A)
    throw_internal("CHOLMOD: cannot allocate a " + std::to_string(m) + " x " + std::to_string(m) + " matrix with " +
                   std::to_string(e.size()) + " nonzeros");
  auto* bp = static_cast<SuiteSparse_long*>(A->p);
  auto* bi = static_cast<SuiteSparse_long*>(A->i);
  std::memset(A->x, 0, sizeof(double) * e.size());
  std::vector<SuiteSparse_long> row_start(m + 1, 0);
  std::fill(bp, bp + m + 1, 0);
  for (const LowerEntry& t : e) {
    ++row_start[static_cast<size_t>(t.row) + 1];
    ++bp[t.col + 1];
  }
  for (size_t r = 0; r < m; ++r) {
    row_start[r + 1] += row_start[r];
    bp[r + 1] += bp[r];
  }
  std::vector<size_t> by_row;
  reserve_huge(by_row, e.size());
  by_row.resize(e.size());
  for (size_t q = 0; q < e.size(); ++q) by_row[static_cast<size_t>(row_start[static_cast<size_t>(e[q].row)]++)] = q;
  std::vector<SuiteSparse_long> next(bp, bp + m);
  for (const size_t q : by_row) {
    const LowerEntry& t = e[q];
    const SuiteSparse_long sl = next[static_cast<size_t>(t.col)]++;
    if (sl > bp[t.col] && bi[sl - 1] == t.row) {
      cholmod_l_free_sparse(&A, &c);
      throw_internal("CHOLMOD: duplicate entry in the sparsity pattern");
    }
    bi[sl] = t.row;
    slot[static_cast<size_t>(t.k)] = static_cast<Slot>(sl);
  }
  return A;
}

// The split of a nested-dissection elimination tree into a separator and two halves (CholmodSolver::set_split).
//
// A symmetric matrix ordered by nested dissection (METIS) and postordered has an elimination tree whose top is a
// chain of separator columns S; below it hang independent subtrees. With the columns of a group of subtrees G
// and S last, B_G = [A_GG A_GS; A_SG A_SS] is positive definite whenever A is (A_SS - A_SG A_GG^-1 A_GS =
// Schur(A) + (the other group's Schur contribution), both positive (semi)definite). Its factor is
// [L_GG 0; L_SG Lb_G] with Lb_G Lb_G^T = A_SS - L_SG L_SG^T, so the separator's Schur complement of A is
// Lb_1 Lb_1^T + Lb_2 Lb_2^T - A_SS, factorized densely. The two halves are factorized at the same time, one
// per core, each on one thread: CHOLMOD 3 works through the supernodes one after the other, and the small
// supernodes that make most of a sheet's tree are too small for a parallel BLAS.
struct SplitPlan {
  std::vector<signed char> group;  // per permuted column: 0 separator, 1 or 2 the half
  Index ns = 0;                    // separator columns (at least the root of the tree)
  double work[2] = {0, 0}, sep_work = 0, total = 0;
  // Predicted cost in units of sparse factorization work: the larger half plus the separator's own columns
  // (both halves factorize them), plus the dense separator update and factorization (2 ns^3 + ns^3 / 3
  // flops in large BLAS calls on every core, several times faster per flop than the sparse supernodes).
  double predicted() const { return std::max(work[0], work[1]) + sep_work + 0.3 * static_cast<double>(ns) * ns * ns; }
};

// Chooses the separator: the chain of columns from the root of the (column) elimination tree of P A P^T down
// while one child holds more than `frac` of its parent's subtree, for the `frac` that minimises the predicted
// cost. Work is counted as colcount^2 per column. `upper` lists, for every permuted column k, the rows i < k
// of its upper triangle (CSR-like: ptr, idx).
bool plan_split(Index n, const std::vector<SuiteSparse_long>& ptr, const std::vector<SuiteSparse_long>& idx,
                const SuiteSparse_long* colcount, SplitPlan& best) {
  if (n < 3 || !colcount) return false;
  const auto nn = static_cast<size_t>(n);
  // Liu's elimination-tree algorithm with path compression.
  std::vector<SuiteSparse_long> parent(nn, -1), ancestor(nn, -1);
  for (size_t k = 0; k < nn; ++k)
    for (SuiteSparse_long q = ptr[k]; q < ptr[k + 1]; ++q) {
      for (SuiteSparse_long i = idx[static_cast<size_t>(q)]; i != -1 && i < static_cast<SuiteSparse_long>(k);) {
        const SuiteSparse_long next = ancestor[static_cast<size_t>(i)];
        ancestor[static_cast<size_t>(i)] = static_cast<SuiteSparse_long>(k);
        if (next == -1) parent[static_cast<size_t>(i)] = static_cast<SuiteSparse_long>(k);
        i = next;
      }
    }
  std::vector<double> own(nn), sub(nn);
  for (size_t j = 0; j < nn; ++j) {
    own[j] = static_cast<double>(colcount[j]) * static_cast<double>(colcount[j]);
    sub[j] = own[j];
  }
  // Children lists (CSR), subtree work; parents follow their children.
  std::vector<SuiteSparse_long> cptr(nn + 1, 0), cidx(nn);
  std::vector<SuiteSparse_long> roots;
  for (size_t j = 0; j < nn; ++j) {
    if (parent[j] >= 0) {
      if (parent[j] <= static_cast<SuiteSparse_long>(j)) return false;
      sub[static_cast<size_t>(parent[j])] += sub[j];
      ++cptr[static_cast<size_t>(parent[j]) + 1];
    } else {
      roots.push_back(static_cast<SuiteSparse_long>(j));
    }
  }
  for (size_t j = 0; j < nn; ++j) cptr[j + 1] += cptr[j];
  {
    std::vector<SuiteSparse_long> next(cptr.begin(), cptr.end() - 1);
    for (size_t j = 0; j < nn; ++j)
      if (parent[j] >= 0) cidx[static_cast<size_t>(next[static_cast<size_t>(parent[j])]++)] = static_cast<SuiteSparse_long>(j);
  }
  SuiteSparse_long top = roots.front();
  double total = 0;
  for (SuiteSparse_long r : roots) {
    total += sub[static_cast<size_t>(r)];
    if (sub[static_cast<size_t>(r)] > sub[static_cast<size_t>(top)]) top = r;
  }
  bool found = false;
  for (double frac : {0.5, 0.55, 0.6, 0.7, 0.8}) {
    SplitPlan plan;
    plan.total = total;
    plan.group.assign(nn, -1);
    std::vector<SuiteSparse_long> hang;
    for (SuiteSparse_long r : roots)
      if (r != top) hang.push_back(r);
    for (SuiteSparse_long node = top;;) {
      plan.group[static_cast<size_t>(node)] = 0;
      plan.sep_work += own[static_cast<size_t>(node)];
      ++plan.ns;
      SuiteSparse_long big = -1;
      for (SuiteSparse_long q = cptr[static_cast<size_t>(node)]; q < cptr[static_cast<size_t>(node) + 1]; ++q)
        if (big < 0 || sub[static_cast<size_t>(cidx[static_cast<size_t>(q)])] > sub[static_cast<size_t>(big)]) big = cidx[static_cast<size_t>(q)];
      const bool descend = big >= 0 && sub[static_cast<size_t>(big)] > frac * sub[static_cast<size_t>(node)] &&
                           plan.ns < CholmodSolver::kMaxSeparator;
      for (SuiteSparse_long q = cptr[static_cast<size_t>(node)]; q < cptr[static_cast<size_t>(node) + 1]; ++q)
        if (!descend || cidx[static_cast<size_t>(q)] != big) hang.push_back(cidx[static_cast<size_t>(q)]);
      if (!descend) break;
      node = big;
    }
    // Hanging subtrees to the lighter half, heaviest first; then every column follows its parent.
    std::sort(hang.begin(), hang.end(), [&](SuiteSparse_long x, SuiteSparse_long y) { return sub[static_cast<size_t>(x)] > sub[static_cast<size_t>(y)]; });
    for (SuiteSparse_long h : hang) {
      const int g = plan.work[0] <= plan.work[1] ? 0 : 1;
      plan.work[g] += sub[static_cast<size_t>(h)];
      plan.group[static_cast<size_t>(h)] = static_cast<signed char>(g + 1);
    }
    for (size_t j = nn; j-- > 0;)
      if (plan.group[j] < 0) plan.group[j] = plan.group[static_cast<size_t>(parent[j])];
    if (!(plan.work[0] > 0 && plan.work[1] > 0)) continue;
    if (!found || plan.predicted() < best.predicted()) {
      best = std::move(plan);
      found = true;
    }
  }
  return found && best.predicted() < 0.8 * best.total;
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

  // Split factorization (CholmodSolver::set_split, plan_split): two halves factorized at the same time and
  // the dense factor M of the separator's Schur complement.
  struct Half {
    cholmod_common c{};
    bool started = false;
    cholmod_sparse* A = nullptr;           // lower triangle: own columns, then the separator
    cholmod_factor* L = nullptr;           // its natural-order supernodal factor (only its analysis when mixed)
    std::vector<std::int32_t> slot;        // caller's value k -> slot in A->x, or -1
    std::vector<SuiteSparse_long> cols;    // permuted column of each own column
    std::vector<double> Lb;                // ns x ns, lower: the separator block of L
    SupernodalFloatFactor F;               // mixed precision: the numeric factor (L stays symbolic)
    bool ok = false;
  };
  bool split = false;
  bool mixed = false;  // the halves' factors in single precision (CholmodSolver::set_precision)
  bool single = false;  // the current factorization's halves are the single-precision ones (mixed, not a retry)
  std::array<Half, 2> half;
  Index ns = 0;
  std::vector<SuiteSparse_long> sep_cols;          // permuted columns of the separator
  std::vector<std::pair<Index, Index>> sep_values;  // caller's value k -> position in M (lower, column-major)
  std::vector<double> M;

  // Symbolic analysis of A on the requested threads (automatic = 0: one, since the flop count that decides is
  // only known afterwards).
  cholmod_factor* analyze(int threads) {
    return with_cholmod_threads(threads > 0 ? threads : 1, [&] { return cholmod_l_analyze(A, &c); });
  }

  explicit Impl(Ordering o) : ordering(o) {
    use_large_block_allocator();
    cholmod_l_start(&c);
    configure(c);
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
  void free_split() {
    for (Half& h : half) {
      if (h.L) cholmod_l_free_factor(&h.L, &h.c);
      if (h.A) cholmod_l_free_sparse(&h.A, &h.c);
      if (h.started) cholmod_l_finish(&h.c);
      h = Half{};
    }
    split = false;
    ns = 0;
    sep_cols.clear();
    sep_values.clear();
    M.clear();
  }
  ~Impl() {
    free_split();
    if (L) cholmod_l_free_factor(&L, &c);
    if (A) cholmod_l_free_sparse(&A, &c);
    cholmod_l_finish(&c);
  }
  void build_split(const SplitPlan& plan, const std::vector<SuiteSparse_long>& inv);
  bool factorize_split(const std::vector<double>& values, double shift, int dense_threads, bool in_single);
  void solve_split(const VecX& pb, VecX& xp);
  Index nvalues = 0;  // entries of the caller's pattern
};

CholmodSolver::CholmodSolver(Ordering ordering) : impl_(std::make_unique<Impl>(ordering)) {}
CholmodSolver::~CholmodSolver() = default;

bool CholmodSolver::analyzed() const { return impl_->L != nullptr || impl_->split; }
bool CholmodSolver::factorized() const { return impl_->factor_ok; }

void CholmodSolver::analyze(const SparsityPattern& p) {
  Impl& m = *impl_;
  if (m.L) cholmod_l_free_factor(&m.L, &m.c);
  if (m.A) cholmod_l_free_sparse(&m.A, &m.c);
  m.factor_ok = false;
  m.free_split();
  m.mixed = precision_ == Precision::Mixed;
  m.permuted = false;
  m.to_permuted.clear();
  m.perm.clear();
  m.n = p.n;
  m.nvalues = p.nnz();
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
  {
    // METIS (behind CHOLMOD's METIS and NESDIS orderings, and tried by Auto) draws from one random-number
    // generator for the whole process (GKlib's, seeded at the start of each ordering call), so two orderings
    // computed at the same time on two threads (simulate's fine level is analysed while a coarse level is)
    // disturb each other's sequence: the orderings, and so the factors' round-off, then depended on the timing
    // (test_multilevel.cpp's one-against-two-threads test failed in 7 of 15 runs). One ordering at a time.
    static std::mutex ordering_mutex;
    std::unique_lock<std::mutex> lock(ordering_mutex, std::defer_lock);
    if (m.ordering != Ordering::Amd) lock.lock();
    m.L = m.analyze(blas_threads_);
  }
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
  std::vector<SuiteSparse_long> inv(n);
  for (size_t k = 0; k < n; ++k) inv[static_cast<size_t>(m.perm[k])] = static_cast<SuiteSparse_long>(k);
  SplitPlan plan;
  bool split = false;
  if (split_ && blas_threads_ != 1 && m.n >= kSplitMinDof) {
    // The upper triangle of P A P^T by columns (rows only), for the elimination tree.
    std::vector<SuiteSparse_long> ptr(n + 1, 0), idx;
    reserve_huge(idx, nnz);
    idx.resize(nnz);
    for (size_t j = 0; j < n; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k)
        ++ptr[static_cast<size_t>(std::max(inv[static_cast<size_t>(ri[k])], inv[j])) + 1];
    for (size_t j = 0; j < n; ++j) ptr[j + 1] += ptr[j];
    std::vector<SuiteSparse_long> next(ptr.begin(), ptr.end() - 1);
    for (size_t j = 0; j < n; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) {
        const SuiteSparse_long a = inv[static_cast<size_t>(ri[k])], b = inv[j];
        idx[static_cast<size_t>(next[static_cast<size_t>(std::max(a, b))]++)] = std::min(a, b);
      }
    split = plan_split(m.n, ptr, idx, static_cast<const SuiteSparse_long*>(m.L->ColCount), plan);
  }
  // The symbolic factor of the caller's ordering is not needed any more; free it before the temporaries.
  cholmod_l_free_factor(&m.L, &m.c);
  if (split) {
    m.build_split(plan, inv);
    m.permuted = true;
    return;
  }

  // The pattern of P A P^T, lower triangle, and to_permuted: the slot of each caller's value.
  cholmod_sparse* B = nullptr;
  {
    std::vector<LowerEntry> e;
    reserve_huge(e, nnz);
    for (size_t j = 0; j < n; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) {
        const SuiteSparse_long a = inv[static_cast<size_t>(ri[k])], b = inv[j];
        e.push_back({std::max(a, b), std::min(a, b), static_cast<Index>(k)});
      }
    reserve_huge(m.to_permuted, nnz);
    m.to_permuted.assign(nnz, 0);
    B = lower_from_entries(e, n, m.to_permuted, m.c);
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


void CholmodSolver::Impl::build_split(const SplitPlan& plan, const std::vector<SuiteSparse_long>& inv) {
  const auto nn = static_cast<size_t>(n);
  const auto* cp = static_cast<const SuiteSparse_long*>(A->p);
  const auto* ri = static_cast<const SuiteSparse_long*>(A->i);
  const auto nnz = static_cast<size_t>(cp[nn]);
  // Local numbering: a half's own columns in permuted order, then the separator (its columns in permuted order).
  std::vector<SuiteSparse_long> loc(nn);
  ns = plan.ns;
  sep_cols.clear();
  for (size_t j = 0; j < nn; ++j) {
    const int g = plan.group[j];
    std::vector<SuiteSparse_long>& cols = g == 0 ? sep_cols : half[static_cast<size_t>(g - 1)].cols;
    loc[j] = static_cast<SuiteSparse_long>(cols.size());
    cols.push_back(static_cast<SuiteSparse_long>(j));
  }
  if (static_cast<Index>(sep_cols.size()) != ns) throw_internal("CHOLMOD split: separator size mismatch");
  sep_values.clear();
  if (nnz >= static_cast<size_t>(std::numeric_limits<std::int32_t>::max()))
    throw_internal("CHOLMOD split: too many entries for 32-bit slots");
  for (size_t h = 0; h < 2; ++h) {
    Half& hf = half[h];
    // This half's entries: both ends in its own columns or the separator (the halves never meet). Counted
    // first, so that the list is allocated once (growing it by doubling cost 0.2-0.3 s at 400 000 DoF).
    const auto in_half = [&](SuiteSparse_long a) {
      const int g = plan.group[static_cast<size_t>(a)];
      return g == 0 || g == static_cast<int>(h) + 1;
    };
    size_t count = 0;
    for (size_t j = 0; j < nn; ++j)
      if (in_half(inv[j]))
        for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) count += in_half(inv[static_cast<size_t>(ri[k])]);
    std::vector<LowerEntry> e;
    reserve_huge(e, count);
    const auto own = static_cast<SuiteSparse_long>(hf.cols.size());
    for (size_t j = 0; j < nn; ++j)
      for (SuiteSparse_long k = cp[j]; k < cp[j + 1]; ++k) {
        const SuiteSparse_long a = inv[static_cast<size_t>(ri[k])], b = inv[j];
        const int ga = plan.group[static_cast<size_t>(a)], gb = plan.group[static_cast<size_t>(b)];
        if (ga != 0 && gb != 0 && ga != gb) throw_internal("CHOLMOD split: an entry couples the two halves");
        if (!in_half(a) || !in_half(b)) continue;
        const SuiteSparse_long la = loc[static_cast<size_t>(a)] + (ga == 0 ? own : 0);
        const SuiteSparse_long lb = loc[static_cast<size_t>(b)] + (gb == 0 ? own : 0);
        e.push_back({std::max(la, lb), std::min(la, lb), static_cast<Index>(k)});
        if (h == 0 && ga == 0 && gb == 0) {
          const SuiteSparse_long i = std::max(loc[static_cast<size_t>(a)], loc[static_cast<size_t>(b)]);
          const SuiteSparse_long jj = std::min(loc[static_cast<size_t>(a)], loc[static_cast<size_t>(b)]);
          sep_values.emplace_back(static_cast<Index>(k), static_cast<Index>(i + ns * jj));
        }
      }
    cholmod_l_start(&hf.c);
    hf.started = true;
    configure(hf.c);
    hf.c.nmethods = 1;
    hf.c.method[0].ordering = CHOLMOD_NATURAL;
    hf.c.postorder = 0;
    reserve_huge(hf.slot, nnz);
    hf.slot.assign(nnz, -1);
    if (e.size() != count) throw_internal("CHOLMOD split: entry count mismatch");
    hf.A = lower_from_entries(e, static_cast<size_t>(own + ns), hf.slot, hf.c);
  }
  // The caller's pattern is not needed any more (factorize fills the halves).
  cholmod_l_free_sparse(&A, &c);
  run_two([&](int h) {
    Half& hf = half[static_cast<size_t>(h)];
    hf.L = cholmod_l_analyze(hf.A, &hf.c);
  });
  for (Half& hf : half) {
    if (!hf.L || hf.c.status < CHOLMOD_OK || !hf.L->is_super)
      throw_internal("CHOLMOD split: symbolic analysis of a half failed (status " + std::to_string(hf.c.status) + ")");
    if (hf.L->ordering != CHOLMOD_NATURAL)
      throw_internal("CHOLMOD split: the analysis of a half did not keep its natural ordering");
    hf.Lb.assign(static_cast<size_t>(ns * ns), 0.0);
  }
  if (mixed) {
    // The single-precision factors' structure and zeroed values (their pages touched here, on the set-up's thread).
    std::array<std::exception_ptr, 2> error;
    run_two([&](int h) {
      Half& hf = half[static_cast<size_t>(h)];
      using I = SupernodalFloatFactor::Int;
      static_assert(sizeof(I) == sizeof(SuiteSparse_long));
      try {
        hf.F.set_structure(static_cast<I>(hf.L->n), static_cast<I>(hf.L->nsuper), static_cast<const I*>(hf.L->super),
                           static_cast<const I*>(hf.L->pi), static_cast<const I*>(hf.L->px),
                           static_cast<const I*>(hf.L->s), static_cast<I>(hf.L->xsize));
      } catch (...) {
        error[static_cast<size_t>(h)] = std::current_exception();
      }
    });
    for (const auto& e : error)
      if (e) std::rethrow_exception(e);
  }
  M.assign(static_cast<size_t>(ns * ns), 0.0);
  split = true;
}

namespace {
// The last ns columns of a supernodal factor (its separator block) as a dense lower-triangular ns x ns matrix.
void separator_block(const cholmod_factor* L, Index ns, std::vector<double>& out) {
  using I = SuiteSparse_long;
  supernodal_trailing_block(static_cast<I>(L->n), static_cast<I>(L->nsuper), static_cast<const I*>(L->super),
                            static_cast<const I*>(L->pi), static_cast<const I*>(L->px), static_cast<const I*>(L->s),
                            static_cast<const double*>(L->x), static_cast<I>(ns), out.data());
}
// The separator's dense part: M += Lb_0 Lb_0^T + Lb_1 Lb_1^T (lower triangles, ns x ns, column-major), then M's
// Cholesky factor in place. Tiles of kTile columns; every tile is updated by one-thread BLAS calls in a fixed
// order (right-looking tiled Cholesky), and only whole tiles are shared out among `threads` threads, so the
// factor has the same bits on any number of threads (a threaded dpotrf blocks its work by the thread count).
// Returns 0, or the 1-based column at which M is not positive definite. No throw.
int dense_schur_cholesky(double* M, const std::array<const double*, 2>& Lb, int ns, int threads) {
  constexpr int kTile = 128;
  const int nt = (ns + kTile - 1) / kTile;
  std::vector<std::array<int, 2>> lower;  // tiles (i, j), i >= j, by column j
  std::vector<std::size_t> first(static_cast<std::size_t>(nt) + 1, 0);
  for (int j = 0; j < nt; ++j) {
    first[static_cast<std::size_t>(j)] = lower.size();
    for (int i = j; i < nt; ++i) lower.push_back({i, j});
  }
  first[static_cast<std::size_t>(nt)] = lower.size();
  const double one = 1.0, minus_one = -1.0;
  auto width = [&](int t) { return std::min(kTile, ns - t * kTile); };
  auto offset = [&](int i, int j) {
    return static_cast<std::size_t>(i) * kTile + static_cast<std::size_t>(j) * kTile * static_cast<std::size_t>(ns);
  };
  auto at = [&](const double* base, int i, int j) { return base + offset(i, j); };
  auto tile = [&](int i, int j) { return M + offset(i, j); };
  // C_ij += alpha A B^T (A: rows of tile row i, B: of tile row j, both `kw` columns wide); the lower triangle on the diagonal.
  auto update = [&](int i, int j, int kw, const double* A, const double* B, const double* alpha) {
    const int mi = width(i), mj = width(j);
    if (i == j)
      dsyrk_("L", "N", &mi, &kw, alpha, A, &ns, &one, tile(i, j), &ns);
    else
      dgemm_("N", "T", &mi, &mj, &kw, alpha, A, &ns, B, &ns, &one, tile(i, j), &ns);
  };
  auto each = [&](std::size_t begin, std::size_t end, const auto& f) {
    if (threads <= 1) {
      for (std::size_t q = begin; q < end; ++q) f(q);
      return;
    }
    const auto b = static_cast<std::ptrdiff_t>(begin), e = static_cast<std::ptrdiff_t>(end);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (std::ptrdiff_t q = b; q < e; ++q) f(static_cast<std::size_t>(q));
  };
  auto run = [&]() -> int {
    each(0, lower.size(), [&](std::size_t q) {
      const auto [i, j] = lower[q];
      for (const double* L : Lb)
        for (int k = 0; k <= j; ++k) update(i, j, width(k), at(L, i, k), at(L, j, k), &one);
    });
    for (int k = 0; k < nt; ++k) {
      const int wk = width(k);
      int info = 0;
      // Inside a region too, so that dpotrf stays on one thread like every other tile call.
      each(0, 1, [&](std::size_t) { dpotrf_("L", &wk, tile(k, k), &ns, &info); });
      if (info != 0) return info > 0 ? k * kTile + info : info;
      each(static_cast<std::size_t>(k) + 1, static_cast<std::size_t>(nt), [&](std::size_t i) {
        const int mi = width(static_cast<int>(i));
        dtrsm_("R", "L", "T", "N", &mi, &wk, &one, tile(k, k), &ns, tile(static_cast<int>(i), k), &ns);
      });
      each(first[static_cast<std::size_t>(k) + 1], lower.size(), [&](std::size_t q) {
        const auto [i, j] = lower[q];
        update(i, j, wk, tile(i, k), tile(j, k), &minus_one);
      });
    }
    return 0;
  };
  if (threads <= 1) return with_cholmod_threads(1, run);  // every BLAS call on the calling thread
  // BLAS calls inside the tile loops' active regions run on one thread each.
  const int saved_levels = omp_get_max_active_levels();
  omp_set_max_active_levels(1);
  const int info = run();
  omp_set_max_active_levels(saved_levels);
  return info;
}
}  // namespace

bool CholmodSolver::Impl::factorize_split(const std::vector<double>& values, double shift, int dense_threads,
                                          bool in_single) {
  factor_ok = false;  // until this factorization succeeds (an exception leaves no valid factor behind)
  single = in_single;
  if (!in_single)  // mixed precision's double retry: CHOLMOD's numeric factors, allocated at the first one
    for (Half& hf : half) allocate_numeric(hf.L, hf.c);
  double beta[2] = {shift, 0.0};
  // Set by the first half whose dpotrf finds the matrix indefinite; the other half then stops (see the BLAS
  // routines at the top of this file).
  std::atomic<bool> failed{false};
  std::array<std::exception_ptr, 2> error;
  run_two([&](int h) {
    Half& hf = half[static_cast<size_t>(h)];
    auto* ax = static_cast<double*>(hf.A->x);
    const Index nv = static_cast<Index>(values.size());
    const std::int32_t* slot = hf.slot.data();
    for (Index k = 0; k < nv; ++k)
      if (slot[k] >= 0) ax[slot[k]] = values[static_cast<size_t>(k)];
    if (single) {
      using I = SupernodalFloatFactor::Int;
      I info = 0;
      try {
        info = hf.F.factorize(static_cast<const I*>(hf.A->p), static_cast<const I*>(hf.A->i), ax, shift, &failed);
      } catch (...) {  // run_two's f must not throw: rethrown below
        error[static_cast<size_t>(h)] = std::current_exception();
        info = -1;
      }
      if (info != 0) failed.store(true, std::memory_order_relaxed);
      hf.ok = info == 0 && !failed.load();
      if (hf.ok) hf.F.trailing_block(static_cast<I>(ns), hf.Lb.data());
      return;
    }
    t_half_failed = &failed;
    const int ok = cholmod_l_factorize_p(hf.A, beta, nullptr, 0, hf.L, &hf.c);
    t_half_failed = nullptr;
    hf.ok = ok && hf.c.status == CHOLMOD_OK && hf.L->minor == hf.L->n && !failed.load();
    if (hf.ok) separator_block(hf.L, ns, hf.Lb);
  });
  for (const auto& e : error)
    if (e) std::rethrow_exception(e);
  for (const Half& hf : half)
    if (!hf.ok && hf.c.status != CHOLMOD_NOT_POSDEF && hf.c.status < CHOLMOD_OK)
      throw_internal("CHOLMOD: numeric factorization of a half failed (status " + std::to_string(hf.c.status) + ")");
  if (!half[0].ok || !half[1].ok) return false;
  // M = Lb_1 Lb_1^T + Lb_2 Lb_2^T - (A_SS + shift I), then its Cholesky factor (lower triangles only).
  std::fill(M.begin(), M.end(), 0.0);
  for (const auto& [k, pos] : sep_values) M[static_cast<size_t>(pos)] -= values[static_cast<size_t>(k)];
  for (Index i = 0; i < ns; ++i) M[static_cast<size_t>(i * (ns + 1))] -= shift;
  // The dense part on the threads the caller allows (0 = the OpenMP threads, at most one per core), with the same
  // bits on any of them (dense_schur_cholesky).
  const int threads = omp_in_parallel() ? 1 : allowed_threads(dense_threads);
  const int info = dense_schur_cholesky(M.data(), {half[0].Lb.data(), half[1].Lb.data()}, static_cast<int>(ns), threads);
  if (info < 0) throw_internal("LAPACK dpotrf: invalid argument " + std::to_string(-info));
  return info == 0;
}

void CholmodSolver::Impl::solve_split(const VecX& pb, VecX& xp) {
  // Forward: L_h [y_h; w_h] = [b_h; 0] gives w_h = -Lb_h^-1 L_Sh y_h, so the separator's right-hand side is
  // b_S - L_S1 y_1 - L_S2 y_2 = b_S + Lb_1 w_1 + Lb_2 w_2. Backward: L_h^T [x_h; x_S] = [y_h; Lb_h^T x_S].
  std::array<VecX, 2> y;
  for (size_t h = 0; h < 2; ++h) {
    const Half& hf = half[h];
    y[h].setZero(static_cast<Index>(hf.cols.size()) + ns);
    for (size_t t = 0; t < hf.cols.size(); ++t) y[h][static_cast<Index>(t)] = pb[static_cast<Index>(hf.cols[t])];
  }
  auto triangular = [&](int sys) {
    std::array<bool, 2> ok{false, false};
    run_two([&](int h) {
      Half& hf = half[static_cast<size_t>(h)];
      VecX& v = y[static_cast<size_t>(h)];
      if (single) {
        try {  // run_two's f must not throw (the solves allocate their workspace): reported as a failed solve
          if (sys == CHOLMOD_L)
            hf.F.forward(v.data());
          else
            hf.F.backward(v.data());
          ok[static_cast<size_t>(h)] = true;
        } catch (...) {
        }
        return;
      }
      cholmod_dense B{};
      B.nrow = static_cast<size_t>(v.size());
      B.ncol = 1;
      B.nzmax = B.nrow;
      B.d = B.nrow;
      B.x = v.data();
      B.xtype = CHOLMOD_REAL;
      B.dtype = CHOLMOD_DOUBLE;
      cholmod_dense* X = cholmod_l_solve(sys, hf.L, &B, &hf.c);
      if (!X) return;
      v = Eigen::Map<const VecX>(static_cast<const double*>(X->x), v.size());
      cholmod_l_free_dense(&X, &hf.c);
      ok[static_cast<size_t>(h)] = true;
    });
    if (!ok[0] || !ok[1]) throw_internal("CHOLMOD: solve with a half failed");
  };
  triangular(CHOLMOD_L);
  VecX xs(ns);
  for (Index i = 0; i < ns; ++i) xs[i] = pb[static_cast<Index>(sep_cols[static_cast<size_t>(i)])];
  using Dense = Eigen::Map<const Eigen::MatrixXd>;
  for (size_t h = 0; h < 2; ++h) xs += Dense(half[h].Lb.data(), ns, ns).triangularView<Eigen::Lower>() * y[h].tail(ns);
  const Dense Mf(M.data(), ns, ns);
  Mf.triangularView<Eigen::Lower>().solveInPlace(xs);
  Mf.transpose().triangularView<Eigen::Upper>().solveInPlace(xs);
  for (size_t h = 0; h < 2; ++h)
    y[h].tail(ns) = Dense(half[h].Lb.data(), ns, ns).transpose().triangularView<Eigen::Upper>() * xs;
  triangular(CHOLMOD_Lt);
  xp.resize(n);
  for (size_t h = 0; h < 2; ++h)
    for (size_t t = 0; t < half[h].cols.size(); ++t) xp[static_cast<Index>(half[h].cols[t])] = y[h][static_cast<Index>(t)];
  for (Index i = 0; i < ns; ++i) xp[static_cast<Index>(sep_cols[static_cast<size_t>(i)])] = xs[i];
}

int CholmodSolver::threads() const {
  if (blas_threads_ > 0) return blas_threads_;
  // Automatic: the BLAS only gains on large supernodes. Measured per factorization (2 cores, amalgamated
  // supernodes): 33 000 DoF (7.4e8 flops) 59 ms on one thread against 63-72 ms on two; 103 000 DoF (about
  // 5e9 flops) 0.33 s either way; 410 000 DoF (4.0e10 flops) 2.2 s against 1.6-2.0 s.
  return impl_->flops >= kParallelFlops ? 0 : 1;
}

void CholmodSolver::prepare_factorization() {
  Impl& m = *impl_;
  if (!m.L && !m.split) throw_internal("CholmodSolver::prepare_factorization called before analyze");
  if (prepermute_ && !m.permuted) {
    m.factor_ok = false;
    switch_to_permuted();
    if (!m.split)
      allocate_numeric(m.L, m.c);
    else if (!m.mixed)  // mixed: the single-precision factors were allocated by build_split
      for (auto& hf : m.half) allocate_numeric(hf.L, hf.c);
  }
}

bool CholmodSolver::factorize(const std::vector<double>& values, double shift) {
  return factorize_in(values, shift, /*in_double*/ false);
}

bool CholmodSolver::factorize_in_double(const std::vector<double>& values, double shift) {
  return factorize_in(values, shift, /*in_double*/ true);
}

bool CholmodSolver::factorize_in(const std::vector<double>& values, double shift, bool in_double) {
  Impl& m = *impl_;
  if (!m.L && !m.split) throw_internal("CholmodSolver::factorize called before analyze");
  if (static_cast<Index>(values.size()) != m.nvalues)
    throw_internal("CholmodSolver::factorize: value array does not match the analysed pattern");
  prepare_factorization();
  if (m.split) {
    m.factor_ok = m.factorize_split(values, shift, blas_threads_, m.mixed && !in_double);
    return m.factor_ok;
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
  if (m.split) {
    VecX xp;
    m.solve_split(pb, xp);
    x.resize(m.n);
    for (Index k = 0; k < m.n; ++k) x[static_cast<Index>(m.perm[static_cast<size_t>(k)])] = xp[k];
    return;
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

double CholmodSolver::factor_nnz() const {
  const Impl& m = *impl_;
  if (m.split)
    return m.half[0].c.lnz + m.half[1].c.lnz + 0.5 * static_cast<double>(m.ns) * static_cast<double>(m.ns + 1);
  return m.c.lnz;
}

double CholmodSolver::flops() const { return impl_->flops; }
bool CholmodSolver::split_active() const { return impl_->split; }
Index CholmodSolver::split_separator() const { return impl_->ns; }
bool CholmodSolver::single_precision_halves() const { return impl_->split && impl_->mixed; }
bool CholmodSolver::factorized_in_single() const { return impl_->factor_ok && impl_->split && impl_->single; }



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
