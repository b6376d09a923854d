#include "inflatable/mesh/refine.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>

#include "inflatable/core/error.hpp"

namespace inflatable::mesh {
namespace {

using std::size_t;

inline size_t us(Index i) { return static_cast<size_t>(i); }
inline size_t us(int i) { return static_cast<size_t>(i); }

// Resizes v to n without preserving its contents; when it must grow it reserves room for a few more
// passes of growth (reserved but untouched memory costs nothing).
template <class T>
void fresh_resize(std::vector<T>& v, size_t n) {
  if (v.capacity() < n) {
    std::vector<T>().swap(v);
    v.reserve(3 * n);
  }
  v.resize(n);
}

std::string face_text(const MatX3i& F, Index f) {
  return "face " + std::to_string(f) + " (" + std::to_string(F(f, 0)) + ", " + std::to_string(F(f, 1)) + ", " +
         std::to_string(F(f, 2)) + ")";
}

void validate(const MatX2& V, const MatX3i& F, const Eigen::MatrixXd& attributes, const std::vector<double>& max_edge,
              int max_passes) {
  const Index nv = V.rows();
  if (nv > std::numeric_limits<int>::max())
    throw_input("refine_longest_edge: " + std::to_string(nv) + " vertices exceed the int index range");
  if (!V.allFinite()) throw_input("refine_longest_edge: vertex coordinates must be finite");
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv)
        throw_input("refine_longest_edge: " + face_text(F, f) + ": vertex index out of range (mesh has " +
                    std::to_string(nv) + " vertices)");
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 2) == F(f, 0))
      throw_input("refine_longest_edge: " + face_text(F, f) + " repeats a vertex");
  }
  const bool no_attributes = attributes.rows() == 0 && attributes.cols() == 0;
  if (!no_attributes && attributes.rows() != nv)
    throw_input("refine_longest_edge: attributes have " + std::to_string(attributes.rows()) + " rows, expected " +
                std::to_string(nv) + " (one per vertex)");
  if (static_cast<Index>(max_edge.size()) != F.rows())
    throw_config("refine_longest_edge: max_edge has " + std::to_string(max_edge.size()) + " entries, expected " +
                 std::to_string(F.rows()) + " (one per face)");
  for (size_t f = 0; f < max_edge.size(); ++f)
    if (!(max_edge[f] > 0))  // also rejects NaN
      throw_config("refine_longest_edge: max_edge[" + std::to_string(f) + "] = " + std::to_string(max_edge[f]) +
                   " must be > 0 (use +inf to leave a face alone)");
  if (max_passes < 0)
    throw_config("refine_longest_edge: max_passes = " + std::to_string(max_passes) + " must be >= 0");
}

// The mesh under refinement. A "side" is s = 3 f + k: the edge of face f from corner k to corner (k + 1) % 3;
// opp[s] is the same edge seen from the neighbouring face (-1 on the boundary). The adjacency is built once
// from the input and then carried through every split, so a pass never rebuilds an edge table.
struct Refiner {
  std::vector<double> xy;                 // 2 per vertex
  std::vector<std::array<int, 2>> split;  // per new vertex (index - number of input vertices): its edge
  std::vector<int> tri, opp;              // 3 per face
  std::vector<int> parent;                // per face: input face
  std::vector<double> bound;              // per input face

  // Per-pass scratch, kept between passes.
  std::vector<unsigned char> longest;  // per face: side of the longest edge, | 4 if it violates the bound
  std::vector<unsigned char> marked;   // per side
  std::vector<int> mid;                // per marked side: midpoint vertex
  std::vector<int> queue;              // faces that received a marked side
  std::vector<int> rec;                // 2 per side: child side(s) holding it (whole, or the two halves)
  std::vector<int> next_tri, next_opp, next_parent;

  int num_vertices() const { return static_cast<int>(xy.size() / 2); }
  int num_faces() const { return static_cast<int>(tri.size() / 3); }
  static int next_side(int s) { return s - s % 3 + (s % 3 + 1) % 3; }

  void build_adjacency() {
    // Sides bucketed by their smaller vertex; within a bucket equal larger vertices are the same edge.
    const int nv = num_vertices(), ns = static_cast<int>(tri.size());
    std::vector<int> head(us(nv) + 1, 0);
    for (int s = 0; s < ns; ++s) ++head[us(std::min(tri[us(s)], tri[us(next_side(s))])) + 1];
    for (int v = 0; v < nv; ++v) head[us(v) + 1] += head[us(v)];
    std::vector<int> cursor(head.begin(), head.end() - 1), bucket(us(ns));
    for (int s = 0; s < ns; ++s) bucket[us(cursor[us(std::min(tri[us(s)], tri[us(next_side(s))]))]++)] = s;
    std::vector<int> stamp(us(nv), -1), first(us(nv));
    opp.assign(us(ns), -1);
    for (int v = 0; v < nv; ++v)
      for (int p = head[us(v)]; p < head[us(v) + 1]; ++p) {
        const int s = bucket[us(p)], h = std::max(tri[us(s)], tri[us(next_side(s))]);
        if (stamp[us(h)] != v) {
          stamp[us(h)] = v;
          first[us(h)] = s;
          continue;
        }
        const int t = first[us(h)];
        if (opp[us(t)] >= 0)
          throw_input("refine_longest_edge: non-manifold edge (" + std::to_string(v) + ", " + std::to_string(h) +
                      ") has more than two faces");
        opp[us(t)] = s;
        opp[us(s)] = t;
      }
  }

  double side_length(int s) const {
    // From the smaller to the larger vertex, so both faces of an edge get the identical value.
    const int a = tri[us(s)], b = tri[us(next_side(s))];
    const size_t lo = us(std::min(a, b)), hi = us(std::max(a, b));
    const double dx = xy[2 * hi] - xy[2 * lo], dy = xy[2 * hi + 1] - xy[2 * lo + 1];
    return std::sqrt(dx * dx + dy * dy);
  }

  // Total order on sides: longer first, ties by the smaller sorted vertex pair.
  bool longer(int s, double ls, int t, double lt) const {
    if (ls != lt) return ls > lt;
    const int s0 = tri[us(s)], s1 = tri[us(next_side(s))], t0 = tri[us(t)], t1 = tri[us(next_side(t))];
    const int slo = std::min(s0, s1), tlo = std::min(t0, t1);
    if (slo != tlo) return slo < tlo;
    return std::max(s0, s1) < std::max(t0, t1);
  }

  void mark_side(int s) {
    if (marked[us(s)]) return;
    marked[us(s)] = 1;
    const int o = opp[us(s)];
    if (o >= 0 && !marked[us(o)]) {
      marked[us(o)] = 1;
      queue.push_back(o / 3);
    }
  }

  // Marks the longest edge of every violating face and closes the marking (every face with a marked side
  // has its longest side marked); returns false if no face violates.
  bool mark() {
    const int m = num_faces();
    fresh_resize(longest, us(m));
    bool any = false;
    for (int f = 0; f < m; ++f) {
      const int s = 3 * f;
      const double l0 = side_length(s), l1 = side_length(s + 1), l2 = side_length(s + 2);
      int k = longer(s + 1, l1, s, l0) ? 1 : 0;
      double lk = k == 1 ? l1 : l0;
      if (longer(s + 2, l2, s + k, lk)) {
        k = 2;
        lk = l2;
      }
      const bool violates = lk > bound[us(parent[us(f)])];
      any = any || violates;
      longest[us(f)] = static_cast<unsigned char>(k | (violates ? 4 : 0));
    }
    if (!any) return false;
    fresh_resize(marked, tri.size());
    std::fill(marked.begin(), marked.end(), static_cast<unsigned char>(0));
    queue.clear();
    for (int f = 0; f < m; ++f)
      if (longest[us(f)] & 4) mark_side(3 * f + (longest[us(f)] & 3));
    for (size_t q = 0; q < queue.size(); ++q) {
      const int g = queue[q];
      mark_side(3 * g + (longest[us(g)] & 3));
    }
    return true;
  }

  void split_faces() {
    const int m = num_faces(), ns = 3 * m;
    // One midpoint per marked edge, in side order, shared by both of its faces.
    fresh_resize(mid, us(ns));
    long long nv = num_vertices(), n_marked = 0, n_new = 0;
    for (int s = 0; s < ns; ++s)
      if (marked[us(s)]) {
        ++n_marked;
        if (opp[us(s)] < 0 || opp[us(s)] > s) ++n_new;  // boundary, or the first side of the pair
      }
    const size_t nv_next = us(num_vertices()) + static_cast<size_t>(n_new);
    if (xy.capacity() < 2 * nv_next) xy.reserve(4 * nv_next);
    if (split.capacity() < nv_next) split.reserve(2 * nv_next);
    for (int s = 0; s < ns; ++s) {
      if (!marked[us(s)]) continue;
      const int o = opp[us(s)];
      if (o >= 0 && o < s) continue;
      if (nv >= std::numeric_limits<int>::max())
        throw_internal("refine_longest_edge: vertex count exceeds the int index range");
      const int a = tri[us(s)], b = tri[us(next_side(s))];
      mid[us(s)] = static_cast<int>(nv++);
      if (o >= 0) mid[us(o)] = mid[us(s)];
      xy.push_back(0.5 * (xy[2 * us(a)] + xy[2 * us(b)]));
      xy.push_back(0.5 * (xy[2 * us(a) + 1] + xy[2 * us(b) + 1]));
      split.push_back({std::min(a, b), std::max(a, b)});
    }

    // A face splits into 1 + (number of its marked sides) children, emitted in face order.
    const long long m_next = m + n_marked;
    if (3 * m_next >= static_cast<long long>(std::numeric_limits<int>::max()))
      throw_internal("refine_longest_edge: face count exceeds the int index range");
    const size_t ns_next = 3 * static_cast<size_t>(m_next);
    fresh_resize(next_tri, ns_next);
    fresh_resize(next_opp, ns_next);
    fresh_resize(next_parent, static_cast<size_t>(m_next));
    fresh_resize(rec, 2 * us(ns));
    int out = 0;
    auto emit = [&](int a, int b, int c, int p) {
      const size_t i = 3 * us(out);
      next_tri[i] = a;
      next_tri[i + 1] = b;
      next_tri[i + 2] = c;
      next_parent[us(out)] = p;
      return out++;
    };
    // Child side cs is (part of) parent side s: part 0 the whole side, 1 the half at vertex tri[s], 2 the
    // other half. It faces the same part of the neighbour's side, i.e. the half with the same end vertex;
    // whichever of the two faces comes second links both.
    auto outer = [&](int cs, int s, int part) {
      rec[2 * us(s) + (part == 2 ? 1 : 0)] = cs;
      const int o = opp[us(s)];
      if (o < 0) {
        next_opp[us(cs)] = -1;
        return;
      }
      if (o > s) return;  // the neighbour is split later and links this side then
      int ct;
      if (part == 0) {
        ct = rec[2 * us(o)];
      } else {
        const int end = part == 1 ? tri[us(s)] : tri[us(next_side(s))];
        ct = rec[2 * us(o) + (tri[us(o)] == end ? 0 : 1)];
      }
      next_opp[us(cs)] = ct;
      next_opp[us(ct)] = cs;
    };
    auto inner = [&](int cs, int ct) {
      next_opp[us(cs)] = ct;
      next_opp[us(ct)] = cs;
    };
    for (int f = 0; f < m; ++f) {
      const int base = 3 * f, k = longest[us(f)] & 3, p = parent[us(f)];
      const int sa = base + k, sb = base + (k + 1) % 3, sc = base + (k + 2) % 3;  // a->b longest, b->c, c->a
      if (!marked[us(sa)]) {
        if (marked[us(sb)] || marked[us(sc)])
          throw_internal("refine_longest_edge: face " + std::to_string(f) +
                         " has a marked edge but its longest edge is unmarked");
        const int c0 = emit(tri[us(base)], tri[us(base) + 1], tri[us(base) + 2], p);
        for (int j = 0; j < 3; ++j) outer(3 * c0 + j, base + j, 0);
        continue;
      }
      const int a = tri[us(sa)], b = tri[us(sb)], c = tri[us(sc)], mm = mid[us(sa)];
      int a_link, b_link;  // the two sides along the bisector m -> c
      if (marked[us(sc)]) {
        const int q = mid[us(sc)];
        const int c0 = emit(a, mm, q, p), c1 = emit(q, mm, c, p);
        outer(3 * c0, sa, 1);
        inner(3 * c0 + 1, 3 * c1);
        outer(3 * c0 + 2, sc, 2);
        outer(3 * c1 + 2, sc, 1);
        a_link = 3 * c1 + 1;
      } else {
        const int c0 = emit(a, mm, c, p);
        outer(3 * c0, sa, 1);
        outer(3 * c0 + 2, sc, 0);
        a_link = 3 * c0 + 1;
      }
      if (marked[us(sb)]) {
        const int r = mid[us(sb)];
        const int c2 = emit(mm, b, r, p), c3 = emit(mm, r, c, p);
        outer(3 * c2, sa, 2);
        outer(3 * c2 + 1, sb, 1);
        inner(3 * c2 + 2, 3 * c3);
        outer(3 * c3 + 1, sb, 2);
        b_link = 3 * c3 + 2;
      } else {
        const int c2 = emit(mm, b, c, p);
        outer(3 * c2, sa, 2);
        outer(3 * c2 + 1, sb, 0);
        b_link = 3 * c2 + 2;
      }
      inner(a_link, b_link);
    }
    if (out != m_next) throw_internal("refine_longest_edge: child count mismatch");

    tri.swap(next_tri);
    opp.swap(next_opp);
    parent.swap(next_parent);
  }
};

}  // namespace

RefineResult refine_longest_edge(const MatX2& V, const MatX3i& F, const Eigen::MatrixXd& attributes,
                                 const std::vector<double>& max_edge, int max_passes) {
  validate(V, F, attributes, max_edge, max_passes);
  Refiner R;
  R.xy.assign(V.data(), V.data() + V.size());  // row-major: x0 y0 x1 y1 ...
  R.tri.assign(F.data(), F.data() + F.size());
  R.parent.resize(us(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) R.parent[us(f)] = static_cast<int>(f);
  R.bound = max_edge;
  R.build_adjacency();

  RefineResult out;
  while (R.mark()) {
    if (out.passes == max_passes)
      throw_internal("refine_longest_edge: faces still exceed their edge bound after max_passes = " +
                     std::to_string(max_passes) + " passes");
    R.split_faces();
    ++out.passes;
  }

  const Index nv = R.num_vertices(), m = R.num_faces();
  out.V = Eigen::Map<const MatX2>(R.xy.data(), nv, 2);
  out.F = Eigen::Map<const MatX3i>(R.tri.data(), m, 3);
  out.parent_face.assign(R.parent.begin(), R.parent.end());
  const Index cols = attributes.cols();
  out.attributes.resize(nv, cols);
  if (attributes.rows() > 0) out.attributes.topRows(V.rows()) = attributes;
  for (Index c = 0; c < cols; ++c) {
    double* col = out.attributes.col(c).data();
    for (Index i = V.rows(); i < nv; ++i) {
      const auto& s = R.split[us(i - V.rows())];
      col[i] = 0.5 * (col[s[0]] + col[s[1]]);  // endpoints precede the midpoint
    }
  }
  return out;
}

RefineResult refine_longest_edge(const MatX2& V, const MatX3i& F, const Eigen::MatrixXd& attributes, double max_edge,
                                 int max_passes) {
  return refine_longest_edge(V, F, attributes, std::vector<double>(us(F.rows()), max_edge), max_passes);
}

}  // namespace inflatable::mesh
