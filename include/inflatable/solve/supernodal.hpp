// A supernodal Cholesky factorization with its factor in single precision (the halves of CholmodSolver's
// split factorization in mixed precision; cholmod.cpp). The supernodes, their row lists and the factor's
// layout are those of a symbolic supernodal analysis (CHOLMOD's), passed in as plain arrays; the numeric work
// is a left-looking supernodal factorization on one thread: each supernode gathers its columns of A, takes
// the updates of the supernodes below it (an sgemm, or an ssyrk and an sgemm, per descendant, subtracted through
// relative row indices), then factorizes its diagonal block and divides its rows below (spotrf and strsm, or its
// own column loop for narrow supernodes). The triangular solves read the single-precision factor and compute in
// double precision.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

namespace inflatable::solve {

// The last ns columns (rows and columns n-ns .. n-1) of a supernodal factor as a dense column-major ns x ns lower
// triangle (out, ns * ns entries): n columns in nsuper supernodes, supernode s holding columns super[s] ..
// super[s+1]-1, rows rows[pi[s] .. pi[s+1]) and the column-major values at x + px[s] (CHOLMOD's layout, or
// SupernodalFloatFactor's, whose values are float).
template <class Int, class Row, class Value>
void supernodal_trailing_block(Int n, Int nsuper, const Int* super, const Int* pi, const Int* px, const Row* rows,
                               const Value* x, Int ns, double* out) {
  const Int s0 = n - ns;
  for (Int q = 0; q < ns * ns; ++q) out[q] = 0.0;
  for (Int s = nsuper; s-- > 0;) {
    const Int k1 = super[s], k2 = super[s + 1];
    if (k2 <= s0) break;
    const Int nsrow = pi[s + 1] - pi[s];
    const Int k0 = k1 > s0 ? k1 : s0;
    for (Int k = k0; k < k2; ++k)
      for (Int r = k - k1; r < nsrow; ++r)
        out[(static_cast<Int>(rows[pi[s] + r]) - s0) + ns * (k - s0)] = static_cast<double>(x[px[s] + r + nsrow * (k - k1)]);
  }
}

class SupernodalFloatFactor {
 public:
  using Int = std::int64_t;

  // The symbolic structure: n columns in nsuper supernodes; supernode s holds columns super[s] ..
  // super[s+1]-1, its row indices are rows[pi[s] .. pi[s+1]) (its own columns first, then increasing), and
  // its values are the column-major nrow x ncol block at px[s] of a factor of xsize entries. Copied.
  void set_structure(Int n, Int nsuper, const Int* super, const Int* pi, const Int* px, const Int* rows, Int xsize);
  bool has_structure() const { return n_ > 0; }
  Int size() const { return n_; }

  // Factorizes A + shift I; A is the lower triangle in compressed columns (ptr, idx, val; rows of each column
  // increasing, every row >= its column), in the analysed (natural) order. Returns 0, or the 1-based column
  // at which the matrix is not positive definite. With `abort` set (by another thread) it stops at the next
  // supernode and returns -1. Not thread-safe for one object.
  Int factorize(const Int* ptr, const Int* idx, const double* val, double shift, std::atomic<bool>* abort = nullptr);

  // In place: y = L^-1 y (forward) and y = L^-T y (backward), y of size n.
  void forward(double* y) const;
  void backward(double* y) const;
  // The last ns columns of L (rows and columns n-ns .. n-1) as a dense column-major ns x ns lower triangle.
  void trailing_block(Int ns, double* out) const;
  // Entries of L (xsize).
  Int stored() const { return xsize_; }

 private:
  Int n_ = 0, nsuper_ = 0, xsize_ = 0;
  std::vector<Int> super_, pi_, px_;
  std::vector<std::int32_t> rows_;
  std::vector<std::int32_t> supermap_;  // column -> its supernode
  struct Free {
    void operator()(float* p) const;
  };
  std::unique_ptr<float[], Free> x_;    // the factor (xsize_), huge-page advised
  // Workspace of factorize().
  std::vector<std::int32_t> map_, relmap_, head_, next_;
  std::vector<Int> lpos_;
  std::vector<float> c_;
};

}  // namespace inflatable::solve
