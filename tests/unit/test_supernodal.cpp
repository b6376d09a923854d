// SupernodalFloatFactor (the single-precision halves of the split factorization) against a dense double
// Cholesky factorization, on CHOLMOD's supernodal analysis of a banded matrix in its natural order: its supernodes
// are both narrow and wide (the two ways a supernode's own block is factorized) and its descendants update
// ancestors with few and with many rows (the two ways an update is computed); the test checks that it covers
// all four before it compares factors and solves.
#include <catch2/catch.hpp>
#include <cholmod.h>

#include <Eigen/Dense>
#include <atomic>
#include <cmath>
#include <vector>

#include "inflatable/solve/supernodal.hpp"

using namespace inflatable::solve;
using Int = SupernodalFloatFactor::Int;

namespace {
// The lower triangle of an n x n symmetric matrix with half-bandwidth bw, in compressed columns (rows increasing):
// off-diagonal entries without structure, a diagonal that dominates them by `margin` (positive definite). Entries of
// `drop_diagonal` (a column) leave its diagonal out of the pattern.
struct Banded {
  Int n = 0;
  std::vector<Int> ptr, idx;
  std::vector<double> val;
  Eigen::MatrixXd dense;
};

Banded banded(Int n, Int bw, double margin, Int drop_diagonal = -1) {
  Banded a;
  a.n = n;
  a.dense = Eigen::MatrixXd::Zero(n, n);
  for (Int i = 0; i < n; ++i)
    for (Int j = std::max<Int>(0, i - bw); j < i; ++j) {
      const double w = 0.5 + 0.4 * std::sin(0.7 * static_cast<double>(i) + 1.3 * static_cast<double>(j));
      a.dense(i, j) = a.dense(j, i) = -w / (1.0 + 0.05 * static_cast<double>(i - j));
    }
  for (Int j = 0; j < n; ++j) a.dense(j, j) = j == drop_diagonal ? 0.0 : a.dense.col(j).cwiseAbs().sum() + margin;
  a.ptr.push_back(0);
  for (Int j = 0; j < n; ++j) {
    for (Int i = j; i < std::min(n, j + bw + 1); ++i) {
      if (i == j && j == drop_diagonal) continue;
      a.idx.push_back(i);
      a.val.push_back(a.dense(i, j));
    }
    a.ptr.push_back(static_cast<Int>(a.idx.size()));
  }
  return a;
}

// CHOLMOD's supernodal analysis of the pattern in its natural order, handed to a SupernodalFloatFactor.
struct Analysis {
  cholmod_common c{};
  cholmod_factor* L = nullptr;
  explicit Analysis(const Banded& a) {
    cholmod_l_start(&c);
    c.supernodal = CHOLMOD_SUPERNODAL;
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_NATURAL;
    c.postorder = 0;
    cholmod_sparse A{};
    A.nrow = A.ncol = static_cast<size_t>(a.n);
    A.nzmax = a.idx.size();
    A.p = const_cast<Int*>(a.ptr.data());
    A.i = const_cast<Int*>(a.idx.data());
    A.x = const_cast<double*>(a.val.data());
    A.stype = -1;
    A.itype = CHOLMOD_LONG;
    A.xtype = CHOLMOD_REAL;
    A.dtype = CHOLMOD_DOUBLE;
    A.sorted = 1;
    A.packed = 1;
    L = cholmod_l_analyze(&A, &c);
  }
  ~Analysis() {
    if (L) cholmod_l_free_factor(&L, &c);
    cholmod_l_finish(&c);
  }
  void load(SupernodalFloatFactor& f) const {
    f.set_structure(static_cast<Int>(L->n), static_cast<Int>(L->nsuper), static_cast<const Int*>(L->super),
                    static_cast<const Int*>(L->pi), static_cast<const Int*>(L->px), static_cast<const Int*>(L->s),
                    static_cast<Int>(L->xsize));
  }
};
}  // namespace

TEST_CASE("The single-precision supernodal factor matches a dense Cholesky factor to single precision", "[solve][unit]") {
  const Int n = 1500, bw = 60;
  const Banded a = banded(n, bw, 1.0);
  Analysis an(a);
  REQUIRE(an.L);
  REQUIRE(an.L->is_super);
  REQUIRE(an.L->ordering == CHOLMOD_NATURAL);
  // Coverage: narrow (<= 32 columns, the column loop) and wide (spotrf + strsm) supernodes, and descendants with
  // up to 32 rows (one sgemm) and more (ssyrk + sgemm) in one ancestor's columns.
  {
    const auto* super = static_cast<const Int*>(an.L->super);
    const auto* pi = static_cast<const Int*>(an.L->pi);
    const auto* rows = static_cast<const Int*>(an.L->s);
    std::vector<Int> of(static_cast<size_t>(n));
    Int narrow = 0, wide = 0, few = 0, many = 0;
    for (Int s = 0; s < static_cast<Int>(an.L->nsuper); ++s) {
      for (Int k = super[s]; k < super[s + 1]; ++k) of[static_cast<size_t>(k)] = s;
      (super[s + 1] - super[s] <= 32 ? narrow : wide) += 1;
    }
    for (Int d = 0; d < static_cast<Int>(an.L->nsuper); ++d) {
      const Int ncol = super[d + 1] - super[d];
      for (Int q = pi[d] + ncol; q < pi[d + 1];) {  // the rows below d's columns, grouped by their supernode
        Int e = q;
        while (e < pi[d + 1] && of[static_cast<size_t>(rows[e])] == of[static_cast<size_t>(rows[q])]) ++e;
        (e - q <= 32 ? few : many) += 1;
        q = e;
      }
    }
    INFO("supernodes: " << narrow << " narrow, " << wide << " wide; updates: " << few << " small, " << many << " large");
    REQUIRE(narrow > 0);
    REQUIRE(wide > 0);
    REQUIRE(few > 0);
    REQUIRE(many > 0);
  }
  SupernodalFloatFactor f;
  an.load(f);
  REQUIRE(f.factorize(a.ptr.data(), a.idx.data(), a.val.data(), 0.0) == 0);

  const Eigen::LLT<Eigen::MatrixXd> ref(a.dense);
  REQUIRE(ref.info() == Eigen::Success);
  const Eigen::MatrixXd Lref = ref.matrixL();
  // The factor through its last 200 columns (the block a split factorization takes as the separator's).
  const Int ns = 200;
  std::vector<double> tb(static_cast<size_t>(ns * ns));
  f.trailing_block(ns, tb.data());
  const Eigen::Map<const Eigen::MatrixXd> T(tb.data(), ns, ns);
  const Eigen::MatrixXd Tref = Lref.bottomRightCorner(ns, ns);
  CHECK((T - Tref).norm() <= 1e-5 * Tref.norm());
  CHECK((T - Tref).norm() >= 1e-12 * Tref.norm());  // single precision, not double

  // Solves: forward then backward is A^-1, to single precision (the diagonally dominant band is well conditioned).
  Eigen::VectorXd b(n);
  for (Int i = 0; i < n; ++i) b[i] = std::cos(0.013 * static_cast<double>(i * i)) + 0.3;
  Eigen::VectorXd y = b;
  f.forward(y.data());
  const Eigen::VectorXd y_ref = Lref.triangularView<Eigen::Lower>().solve(b);
  CHECK((y - y_ref).norm() <= 1e-5 * y_ref.norm());
  f.backward(y.data());
  const double backward_error = (a.dense * y - b).norm() / (a.dense.norm() * y.norm() + b.norm());
  CAPTURE(backward_error);
  CHECK(backward_error <= 1e-6);
  CHECK(backward_error >= 1e-12);

  // A diagonal entry made negative: the first non-positive pivot is at that column (1-based), in a narrow or a wide
  // supernode.
  for (const Int col : {Int{3}, Int{700}, n - 1}) {
    Banded bad = a;
    for (Int q = bad.ptr[col]; q < bad.ptr[col + 1]; ++q)
      if (bad.idx[q] == col) bad.val[static_cast<size_t>(q)] = -5.0;
    CHECK(f.factorize(bad.ptr.data(), bad.idx.data(), bad.val.data(), 0.0) == col + 1);
  }
  // Stopped by another thread's flag: -1 at once.
  std::atomic<bool> stop{true};
  CHECK(f.factorize(a.ptr.data(), a.idx.data(), a.val.data(), 0.0, &stop) == -1);
  // And the factor is whole again after those.
  REQUIRE(f.factorize(a.ptr.data(), a.idx.data(), a.val.data(), 0.0) == 0);
  std::vector<double> tb2(tb.size());
  f.trailing_block(ns, tb2.data());
  CHECK(tb2 == tb);
}

TEST_CASE("The single-precision supernodal factor adds the shift where the pattern has no diagonal entry", "[solve][unit]") {
  // Column 40's diagonal is absent from the pattern: A + shift I has shift there (CHOLMOD's convention).
  const Int n = 400, bw = 30, missing = 40;
  const Banded a = banded(n, bw, 1.0, missing);
  Analysis an(a);
  REQUIRE(an.L);
  SupernodalFloatFactor f;
  an.load(f);
  const double shift = 40.0;
  REQUIRE(f.factorize(a.ptr.data(), a.idx.data(), a.val.data(), shift) == 0);
  const Eigen::MatrixXd shifted = a.dense + shift * Eigen::MatrixXd::Identity(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(n, -1.0, 2.0), y = b;
  f.forward(y.data());
  f.backward(y.data());
  CHECK((shifted * y - b).norm() <= 1e-5 * b.norm());
  // Without the shift the missing diagonal (0) leaves the matrix indefinite, at that column or before it.
  const Int info = f.factorize(a.ptr.data(), a.idx.data(), a.val.data(), 0.0);
  CHECK(info >= 1);
  CHECK(info <= missing + 1);
}
