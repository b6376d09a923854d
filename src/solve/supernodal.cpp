#include "inflatable/solve/supernodal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "inflatable/core/error.hpp"
#include "inflatable/core/parallel.hpp"

extern "C" {
void ssyrk_(const char* uplo, const char* trans, const int* n, const int* k, const float* alpha, const float* a,
            const int* lda, const float* beta, float* c, const int* ldc);
void sgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const float* alpha,
            const float* a, const int* lda, const float* b, const int* ldb, const float* beta, float* c,
            const int* ldc);
void spotrf_(const char* uplo, const int* n, float* a, const int* lda, int* info);
void strsm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m, const int* n,
            const float* alpha, const float* a, const int* lda, float* b, const int* ldb);
}

namespace inflatable::solve {

// The loops written here (small_panel, the triangular solves) are compiled twice, for x86-64-v3 (AVX2, FMA) and
// for the baseline, and the CPU picks one at load time (target_clones), as OpenBLAS picks its kernels; so a given
// machine always runs the same code, in the same order.
#define INFLATABLE_VECTOR_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))

namespace {
int as_int(SupernodalFloatFactor::Int v) { return static_cast<int>(v); }
// Measured per factorization on the forward design's fine level (the mean of a 40-iteration direct run) and at
// 402 213 DoF (a 6-iteration probe): BLAS calls only 12.2 and 326 ms; one sgemm for updates of up to 16, 32, 64 or
// 128 rows 11.7, 11.4, 11.5 and 11.3 ms; the small panels (below) up to 8, 16 or 32 columns 12.0, 12.0 and 11.6 ms;
// both at 32 10.7 ms (48-column panels 10.5-10.6 ms) and 314 ms. Hand-written loops for the small updates too (below
// 1 000 to 16 000 multiply-adds) gained nothing.
// A descendant's update of at most kMergeRows rows in the supernode is one sgemm (the upper part of its top block
// computed and not used) instead of an ssyrk and an sgemm: half the calls, each with OpenBLAS's overhead.
constexpr long kMergeRows = 32;
// A supernode of at most kPanelColumns columns is factorized by small_panel rather than spotrf + strsm, whose
// unblocked single-column steps and call overheads dominate at that size.
constexpr long kPanelColumns = 32;

// The Cholesky factor of a supernode's nrow x ncol block in place (its diagonal block, and the rows below divided
// by it: spotrf + strsm), column by column. Returns 0 or the 1-based column of a non-positive pivot.
INFLATABLE_VECTOR_CLONES long small_panel(float* L, long nrow, long ncol) {
  for (long j = 0; j < ncol; ++j) {
    float* cj = L + j * nrow;
    for (long q = 0; q < j; ++q) {
      const float* cq = L + q * nrow;
      const float b = cq[j];
#pragma omp simd
      for (long i = j; i < nrow; ++i) cj[i] -= cq[i] * b;
    }
    const float d = cj[j];
    if (!(d > 0.0f) || !std::isfinite(d)) return j + 1;
    const float r = std::sqrt(d);
    cj[j] = r;
    const float inv = 1.0f / r;
#pragma omp simd
    for (long i = j + 1; i < nrow; ++i) cj[i] *= inv;
  }
  return 0;
}
}  // namespace

void SupernodalFloatFactor::Free::operator()(float* p) const { std::free(p); }

void SupernodalFloatFactor::set_structure(Int n, Int nsuper, const Int* super, const Int* pi, const Int* px,
                                          const Int* rows, Int xsize) {
  if (n <= 0 || nsuper <= 0 || n >= std::numeric_limits<std::int32_t>::max())
    throw_internal("supernodal factor: bad size");
  n_ = n;
  nsuper_ = nsuper;
  xsize_ = xsize;
  super_.assign(super, super + nsuper + 1);
  pi_.assign(pi, pi + nsuper + 1);
  px_.assign(px, px + nsuper + 1);
  rows_.resize(static_cast<size_t>(pi[nsuper]));
  for (size_t q = 0; q < rows_.size(); ++q) rows_[q] = static_cast<std::int32_t>(rows[q]);
  supermap_.resize(static_cast<size_t>(n));
  for (Int s = 0; s < nsuper; ++s)
    for (Int k = super[s]; k < super[s + 1]; ++k) supermap_[static_cast<size_t>(k)] = static_cast<std::int32_t>(s);
  x_.reset(static_cast<float*>(allocate_large(sizeof(float) * static_cast<size_t>(std::max<Int>(xsize, 1)))));
  if (!x_) throw_internal("supernodal factor: cannot allocate " + std::to_string(xsize) + " entries");
  // Not touched here: factorize() writes every entry of a supernode before it reads any, and its first call takes
  // the page faults on the two halves' threads instead of the set-up's (zeroing here took 0.38 s of the 402 213-DoF
  // set-up, which the fine level may wait for; untouched, the first factorization is about 0.15 s slower; whole runs
  // 14.97-15.39 s against 15.17-15.24 s, neutral).
  map_.assign(static_cast<size_t>(n), 0);
  head_.assign(static_cast<size_t>(nsuper), -1);
  next_.assign(static_cast<size_t>(nsuper), -1);
  lpos_.assign(static_cast<size_t>(nsuper), 0);
  Int maxrow = 0;
  for (Int s = 0; s < nsuper; ++s) maxrow = std::max(maxrow, pi[s + 1] - pi[s]);
  relmap_.assign(static_cast<size_t>(maxrow), 0);
}

SupernodalFloatFactor::Int SupernodalFloatFactor::factorize(const Int* ptr, const Int* idx, const double* val,
                                                            double shift, std::atomic<bool>* abort) {
  if (n_ <= 0) throw_internal("supernodal factor: factorize before set_structure");
  const float one = 1.0f, zero = 0.0f;
  std::fill(head_.begin(), head_.end(), -1);
  // Supernode d joins the list of the supernode that holds row `row`.
  auto queue = [&](std::int32_t d, std::int32_t row) {
    const std::int32_t t = supermap_[static_cast<size_t>(row)];
    next_[static_cast<size_t>(d)] = head_[static_cast<size_t>(t)];
    head_[static_cast<size_t>(t)] = d;
  };
  for (Int s = 0; s < nsuper_; ++s) {
    if (abort && abort->load(std::memory_order_relaxed)) return -1;
    const Int k1 = super_[static_cast<size_t>(s)], k2 = super_[static_cast<size_t>(s) + 1];
    const Int nscol = k2 - k1;
    const Int psi = pi_[static_cast<size_t>(s)], nsrow = pi_[static_cast<size_t>(s) + 1] - psi;
    float* Ls = x_.get() + px_[static_cast<size_t>(s)];
    for (Int r = 0; r < nsrow; ++r) map_[static_cast<size_t>(rows_[static_cast<size_t>(psi + r)])] = static_cast<std::int32_t>(r);
    // This supernode's columns of A + shift I.
    std::fill(Ls, Ls + nsrow * nscol, 0.0f);
    for (Int k = k1; k < k2; ++k) {
      float* col = Ls + (k - k1) * nsrow;
      bool diagonal = false;
      for (Int q = ptr[k]; q < ptr[k + 1]; ++q) {
        const Int i = idx[q];
        diagonal = diagonal || i == k;
        col[map_[static_cast<size_t>(i)]] = static_cast<float>(i == k ? val[q] + shift : val[q]);
      }
      if (!diagonal) col[k - k1] = static_cast<float>(shift);  // the shift where the pattern has no diagonal entry
    }
    // The updates of its descendants: every supernode d with rows in [k1, k2) at its position lpos[d].
    for (std::int32_t d = head_[static_cast<size_t>(s)]; d >= 0;) {
      const std::int32_t dnext = next_[static_cast<size_t>(d)];
      const Int kd1 = super_[static_cast<size_t>(d)], ndcol = super_[static_cast<size_t>(d) + 1] - kd1;
      const Int pdi = pi_[static_cast<size_t>(d)], pdend = pi_[static_cast<size_t>(d) + 1];
      const Int ndrow = pdend - pdi;
      const Int pdi1 = pdi + lpos_[static_cast<size_t>(d)];
      Int pdi2 = pdi1;
      while (pdi2 < pdend && rows_[static_cast<size_t>(pdi2)] < k2) ++pdi2;
      const Int ndrow1 = pdi2 - pdi1, ndrow2 = pdend - pdi1, ndrow3 = ndrow2 - ndrow1;
      const float* Ld = x_.get() + px_[static_cast<size_t>(d)] + (pdi1 - pdi);
      const size_t csize = static_cast<size_t>(ndrow2 * ndrow1);
      if (c_.size() < csize) c_.resize(csize);
      float* C = c_.data();
      const int m1 = as_int(ndrow1), m2 = as_int(ndrow2), m3 = as_int(ndrow3), kc = as_int(ndcol), ld = as_int(ndrow);
      // C = L_d(rows pdi1.., :) L_d(rows pdi1..pdi2, :)^T: one sgemm for up to kMergeRows rows in s, else the lower
      // triangle of its top ndrow1 rows (ssyrk) and the rest (sgemm).
      if (ndrow1 <= kMergeRows) {
        sgemm_("N", "T", &m2, &m1, &kc, &one, Ld, &ld, Ld, &ld, &zero, C, &m2);
      } else {
        ssyrk_("L", "N", &m1, &kc, &one, Ld, &ld, &zero, C, &m2);
        if (ndrow3 > 0) sgemm_("N", "T", &m3, &m1, &kc, &one, Ld + ndrow1, &ld, Ld, &ld, &zero, C + ndrow1, &m2);
      }
      for (Int i = 0; i < ndrow2; ++i) relmap_[static_cast<size_t>(i)] = map_[static_cast<size_t>(rows_[static_cast<size_t>(pdi1 + i)])];
      for (Int j = 0; j < ndrow1; ++j) {
        float* dst = Ls + static_cast<Int>(rows_[static_cast<size_t>(pdi1 + j)] - k1) * nsrow;
        const float* src = C + j * ndrow2;
        for (Int i = j; i < ndrow2; ++i) dst[relmap_[static_cast<size_t>(i)]] -= src[i];
      }
      // d's next rows belong to a later supernode: queue it there.
      lpos_[static_cast<size_t>(d)] = pdi2 - pdi;
      if (pdi2 < pdend) queue(d, rows_[static_cast<size_t>(pdi2)]);
      d = dnext;
    }
    head_[static_cast<size_t>(s)] = -1;
    if (nscol <= kPanelColumns) {
      const long bad = small_panel(Ls, nsrow, nscol);
      if (bad > 0) return k1 + bad;
    } else {
      int info = 0;
      const int nc = as_int(nscol), nr = as_int(nsrow);
      spotrf_("L", &nc, Ls, &nr, &info);
      if (info < 0) throw_internal("LAPACK spotrf: invalid argument " + std::to_string(-info));
      if (info > 0) return k1 + info;
      if (nsrow > nscol) {
        const int nb = as_int(nsrow - nscol);
        strsm_("R", "L", "T", "N", &nb, &nc, &one, Ls, &nr, Ls + nscol, &nr);
      }
    }
    // s updates the supernode of its first row below its own columns first.
    lpos_[static_cast<size_t>(s)] = nscol;
    if (nsrow > nscol) queue(static_cast<std::int32_t>(s), rows_[static_cast<size_t>(psi + nscol)]);
  }
  return 0;
}

// The triangular solves stream through the whole factor once each (memory-bound), so their loops are vector
// loops (the dot products as OpenMP simd reductions, in a fixed order for a given build and CPU).
INFLATABLE_VECTOR_CLONES void SupernodalFloatFactor::forward(double* y) const {
  std::vector<double> t;
  for (Int s = 0; s < nsuper_; ++s) {
    const Int k1 = super_[static_cast<size_t>(s)], nscol = super_[static_cast<size_t>(s) + 1] - k1;
    const Int psi = pi_[static_cast<size_t>(s)], nsrow = pi_[static_cast<size_t>(s) + 1] - psi;
    const float* Ls = x_.get() + px_[static_cast<size_t>(s)];
    double* ys = y + k1;
    for (Int j = 0; j < nscol; ++j) {
      const float* col = Ls + j * nsrow;
      const double v = ys[j] / static_cast<double>(col[j]);
      ys[j] = v;
#pragma omp simd
      for (Int i = j + 1; i < nscol; ++i) ys[i] -= static_cast<double>(col[i]) * v;
    }
    const Int nb = nsrow - nscol;
    if (nb <= 0) continue;
    t.assign(static_cast<size_t>(nb), 0.0);
    double* tp = t.data();
    for (Int j = 0; j < nscol; ++j) {
      const float* col = Ls + j * nsrow + nscol;
      const double v = ys[j];
#pragma omp simd
      for (Int i = 0; i < nb; ++i) tp[i] += static_cast<double>(col[i]) * v;
    }
    const std::int32_t* r = rows_.data() + psi + nscol;
    for (Int i = 0; i < nb; ++i) y[r[i]] -= tp[i];
  }
}

INFLATABLE_VECTOR_CLONES void SupernodalFloatFactor::backward(double* y) const {
  std::vector<double> g;
  for (Int s = nsuper_; s-- > 0;) {
    const Int k1 = super_[static_cast<size_t>(s)], nscol = super_[static_cast<size_t>(s) + 1] - k1;
    const Int psi = pi_[static_cast<size_t>(s)], nsrow = pi_[static_cast<size_t>(s) + 1] - psi;
    const float* Ls = x_.get() + px_[static_cast<size_t>(s)];
    double* ys = y + k1;
    const Int nb = nsrow - nscol;
    if (nb > 0) {
      const std::int32_t* r = rows_.data() + psi + nscol;
      g.resize(static_cast<size_t>(nb));
      double* gp = g.data();
      for (Int i = 0; i < nb; ++i) gp[i] = y[r[i]];
      for (Int j = 0; j < nscol; ++j) {
        const float* col = Ls + j * nsrow + nscol;
        double acc = 0.0;
#pragma omp simd reduction(+ : acc)
        for (Int i = 0; i < nb; ++i) acc += static_cast<double>(col[i]) * gp[i];
        ys[j] -= acc;
      }
    }
    for (Int j = nscol; j-- > 0;) {
      const float* col = Ls + j * nsrow;
      double acc = 0.0;
#pragma omp simd reduction(+ : acc)
      for (Int i = j + 1; i < nscol; ++i) acc += static_cast<double>(col[i]) * ys[i];
      ys[j] = (ys[j] - acc) / static_cast<double>(col[j]);
    }
  }
}

void SupernodalFloatFactor::trailing_block(Int ns, double* out) const {
  supernodal_trailing_block(n_, nsuper_, super_.data(), pi_.data(), px_.data(), rows_.data(), x_.get(), ns, out);
}

}  // namespace inflatable::solve
