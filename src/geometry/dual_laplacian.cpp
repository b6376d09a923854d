#include "inflatable/geometry/dual_laplacian.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <string>
#include <utility>

#include "inflatable/core/error.hpp"

namespace inflatable::geometry {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::uint64_t edge_key(int a, int b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

// Primal half-edges h = 3 f + k, from F(f, k) to F(f, (k + 1) % 3); opp[h] = reversed half-edge or -1.
struct PrimalTopology {
  std::vector<int> opp;
  std::vector<int> outgoing;  // per vertex: one outgoing half-edge or -1
  std::vector<int> valence;   // per vertex: number of incident face corners
};

PrimalTopology primal_topology(const MatX3& V, const MatX3i& F, const char* where) {
  const Index nv = V.rows(), nf = F.rows();
  for (Index v = 0; v < nv; ++v) {
    if (!V.row(v).allFinite()) {
      throw_input(std::string(where) + ": vertex " + std::to_string(v) + " has a non-finite coordinate");
    }
  }
  for (Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int idx = F(f, k);
      if (idx < 0 || idx >= nv) {
        throw_input(std::string(where) + ": face " + std::to_string(f) + ": vertex index " + std::to_string(idx) +
                    " out of range (mesh has " + std::to_string(nv) + " vertices)");
      }
    }
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 2) == F(f, 0)) {
      throw_input(std::string(where) + ": face " + std::to_string(f) + " repeats a vertex");
    }
  }
  PrimalTopology T;
  const Index nh = 3 * nf;
  std::vector<std::pair<std::uint64_t, int>> keys;
  keys.reserve(static_cast<std::size_t>(nh));
  T.outgoing.assign(static_cast<std::size_t>(nv), -1);
  T.valence.assign(static_cast<std::size_t>(nv), 0);
  for (Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int h = static_cast<int>(3 * f + k);
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      keys.emplace_back(edge_key(a, b), h);
      if (T.outgoing[static_cast<std::size_t>(a)] < 0) T.outgoing[static_cast<std::size_t>(a)] = h;
      ++T.valence[static_cast<std::size_t>(a)];
    }
  }
  std::sort(keys.begin(), keys.end());
  for (std::size_t q = 1; q < keys.size(); ++q) {
    if (keys[q].first == keys[q - 1].first) {
      const int h0 = keys[q - 1].second, h1 = keys[q].second;
      throw_input(std::string(where) + ": faces " + std::to_string(h0 / 3) + " and " + std::to_string(h1 / 3) +
                  " both use the oriented edge (" + std::to_string(F(h0 / 3, h0 % 3)) + ", " +
                  std::to_string(F(h0 / 3, (h0 % 3 + 1) % 3)) +
                  "): the mesh is non-manifold or inconsistently oriented");
    }
  }
  T.opp.assign(static_cast<std::size_t>(nh), -1);
  for (Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int h = static_cast<int>(3 * f + k);
      const std::uint64_t rev = edge_key(F(f, (k + 1) % 3), F(f, k));
      const auto it = std::lower_bound(keys.begin(), keys.end(), std::make_pair(rev, -1));
      if (it != keys.end() && it->first == rev) T.opp[static_cast<std::size_t>(h)] = it->second;
    }
  }
  return T;
}

// ---- intrinsic triangulation: half-edge slots 3 t + k, per-edge lengths ---------------------------
double heron_area(double a, double b, double c) {
  // Stable Heron formula (Kahan): sort a >= b >= c.
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  const double p = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
  return p > 0.0 ? 0.25 * std::sqrt(p) : 0.0;
}

struct IntrinsicMesh {
  std::vector<int> tail;     // per slot
  std::vector<int> twin;     // per slot, -1 on the boundary
  std::vector<int> edge;     // per slot
  std::vector<int> edge_he;  // per edge: one slot
  std::vector<double> len;   // per edge

  static int nxt(int h) { return h - h % 3 + (h % 3 + 1) % 3; }
  Index num_triangles() const { return static_cast<Index>(tail.size() / 3); }
  double hlen(int h) const { return len[static_cast<std::size_t>(edge[static_cast<std::size_t>(h)])]; }

  // Interior angle of the triangle of h at the corner opposite h (in [0, pi]).
  double opposite_angle(int h) const {
    const double a = hlen(h), b = hlen(nxt(h)), c = hlen(nxt(nxt(h)));
    return std::atan2(4.0 * heron_area(a, b, c), b * b + c * c - a * a);
  }
  // Cotangent of that angle, the area floored so that degenerate triangles stay finite.
  double opposite_cot(int h) const {
    const double a = hlen(h), b = hlen(nxt(h)), c = hlen(nxt(nxt(h)));
    const double s2 = a * a + b * b + c * c;
    const double four_area = std::max(4.0 * heron_area(a, b, c), 1e-12 * s2);
    if (!(four_area > 0.0)) return 0.0;  // all three lengths zero
    return (b * b + c * c - a * a) / four_area;
  }
  double triangle_area(Index t) const {
    const int h = static_cast<int>(3 * t);
    return heron_area(hlen(h), hlen(h + 1), hlen(h + 2));
  }
  bool is_delaunay(int e) const {
    const int h = edge_he[static_cast<std::size_t>(e)];
    const int ht = twin[static_cast<std::size_t>(h)];
    if (ht < 0) return true;
    return opposite_angle(h) + opposite_angle(ht) <= kPi + 1e-12;
  }

  // Flips edge e; returns false (and changes nothing) if it cannot be flipped.
  bool flip(int e) {
    const int h = edge_he[static_cast<std::size_t>(e)];
    const int ht = twin[static_cast<std::size_t>(h)];
    if (ht < 0) return false;
    const int t0 = h / 3, t1 = ht / 3;
    if (t0 == t1) return false;
    const int h1 = nxt(h), h2 = nxt(h1), h4 = nxt(ht), h5 = nxt(h4);
    const auto at = [](const std::vector<int>& v, int i) { return v[static_cast<std::size_t>(i)]; };
    const int a = at(tail, h), b = at(tail, h1), c = at(tail, h2), d = at(tail, h5);
    const double lab = hlen(h), lbc = hlen(h1), lca = hlen(h2), lad = hlen(h4), ldb = hlen(h5);
    if (!(lab > 0.0)) return false;
    // Unfold: a = (0, 0), b = (lab, 0), c above the axis (triangle a b c), d below (triangle b a d).
    const double cx = (lab * lab + lca * lca - lbc * lbc) / (2.0 * lab);
    const double cy = 2.0 * heron_area(lab, lbc, lca) / lab;
    const double dx = (lab * lab + lad * lad - ldb * ldb) / (2.0 * lab);
    const double dy = -2.0 * heron_area(lab, lad, ldb) / lab;
    const double lcd = std::hypot(cx - dx, cy - dy);
    if (!(lcd > 0.0) || !std::isfinite(lcd)) return false;

    const int E1 = at(edge, h1), E2 = at(edge, h2), E4 = at(edge, h4), E5 = at(edge, h5);
    const int T1 = at(twin, h1), T2 = at(twin, h2), T4 = at(twin, h4), T5 = at(twin, h5);
    const int n0 = 3 * t0, n1 = n0 + 1, n2 = n0 + 2, m0 = 3 * t1, m1 = m0 + 1, m2 = m0 + 2;
    // New triangles (c, d, b) = [new, old h5, old h1] and (d, c, a) = [new, old h2, old h4].
    const auto remap = [&](int old) {
      if (old == h5) return n1;
      if (old == h1) return n2;
      if (old == h2) return m1;
      if (old == h4) return m2;
      return old;
    };
    const int slots[6] = {n0, n1, n2, m0, m1, m2};
    const int tails[6] = {c, d, b, d, c, a};
    const int edges[6] = {e, E5, E1, e, E2, E4};
    for (int q = 0; q < 6; ++q) {
      tail[static_cast<std::size_t>(slots[q])] = tails[q];
      edge[static_cast<std::size_t>(slots[q])] = edges[q];
    }
    twin[static_cast<std::size_t>(n0)] = m0;
    twin[static_cast<std::size_t>(m0)] = n0;
    const int outer_new[4] = {n1, n2, m1, m2};
    const int outer_twin[4] = {T5, T1, T2, T4};
    for (int q = 0; q < 4; ++q) {
      const int tw = outer_twin[q] < 0 ? -1 : remap(outer_twin[q]);
      twin[static_cast<std::size_t>(outer_new[q])] = tw;
      if (tw >= 0) twin[static_cast<std::size_t>(tw)] = outer_new[q];
    }
    edge_he[static_cast<std::size_t>(e)] = n0;
    edge_he[static_cast<std::size_t>(E5)] = n1;
    edge_he[static_cast<std::size_t>(E1)] = n2;
    edge_he[static_cast<std::size_t>(E2)] = m1;
    edge_he[static_cast<std::size_t>(E4)] = m2;
    len[static_cast<std::size_t>(e)] = lcd;
    return true;
  }
};

IntrinsicMesh intrinsic_mesh(const BarycentricDualMesh& D) {
  IntrinsicMesh M;
  const Index nt = D.triangles.rows();
  const std::size_t nh = static_cast<std::size_t>(3 * nt);
  M.tail.resize(nh);
  M.twin.assign(nh, -1);
  M.edge.assign(nh, -1);
  std::vector<std::pair<std::uint64_t, int>> keys;
  keys.reserve(nh);
  for (Index t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int h = static_cast<int>(3 * t + k);
      M.tail[static_cast<std::size_t>(h)] = D.triangles(t, k);
      keys.emplace_back(edge_key(D.triangles(t, k), D.triangles(t, (k + 1) % 3)), h);
    }
  }
  std::sort(keys.begin(), keys.end());
  for (std::size_t q = 1; q < keys.size(); ++q) {
    if (keys[q].first == keys[q - 1].first) {
      throw_internal("dual_laplacian: the barycentric dual mesh repeats an oriented edge");
    }
  }
  for (Index t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int h = static_cast<int>(3 * t + k);
      const std::uint64_t rev = edge_key(D.triangles(t, (k + 1) % 3), D.triangles(t, k));
      const auto it = std::lower_bound(keys.begin(), keys.end(), std::make_pair(rev, -1));
      if (it != keys.end() && it->first == rev) M.twin[static_cast<std::size_t>(h)] = it->second;
    }
  }
  for (std::size_t h = 0; h < nh; ++h) {
    if (M.edge[h] >= 0) continue;
    const int e = static_cast<int>(M.edge_he.size());
    M.edge[h] = e;
    if (M.twin[h] >= 0) M.edge[static_cast<std::size_t>(M.twin[h])] = e;
    M.edge_he.push_back(static_cast<int>(h));
    const int a = M.tail[h], b = M.tail[static_cast<std::size_t>(IntrinsicMesh::nxt(static_cast<int>(h)))];
    M.len.push_back((D.vertices.row(a) - D.vertices.row(b)).norm());
  }
  return M;
}

Index make_delaunay(IntrinsicMesh& M) {
  const int ne = static_cast<int>(M.edge_he.size());
  std::deque<int> queue;
  std::vector<char> queued(static_cast<std::size_t>(ne), 0);
  for (int e = 0; e < ne; ++e) {
    if (M.twin[static_cast<std::size_t>(M.edge_he[static_cast<std::size_t>(e)])] >= 0) {
      queue.push_back(e);
      queued[static_cast<std::size_t>(e)] = 1;
    }
  }
  const Index max_flips = 100 * static_cast<Index>(ne) + 1000;
  Index flips = 0;
  while (!queue.empty() && flips < max_flips) {
    const int e = queue.front();
    queue.pop_front();
    queued[static_cast<std::size_t>(e)] = 0;
    if (M.is_delaunay(e)) continue;
    if (!M.flip(e)) continue;
    ++flips;
    const int h = M.edge_he[static_cast<std::size_t>(e)];
    const int ht = M.twin[static_cast<std::size_t>(h)];
    const int around[4] = {IntrinsicMesh::nxt(h), IntrinsicMesh::nxt(IntrinsicMesh::nxt(h)), IntrinsicMesh::nxt(ht),
                           IntrinsicMesh::nxt(IntrinsicMesh::nxt(ht))};
    for (int s : around) {
      const int f = M.edge[static_cast<std::size_t>(s)];
      if (M.twin[static_cast<std::size_t>(s)] >= 0 && !queued[static_cast<std::size_t>(f)]) {
        queue.push_back(f);
        queued[static_cast<std::size_t>(f)] = 1;
      }
    }
  }
  return flips;
}

std::vector<StencilPair> merge_pairs(std::vector<StencilPair> raw) {
  std::sort(raw.begin(), raw.end(), [](const StencilPair& p, const StencilPair& q) {
    return p.i != q.i ? p.i < q.i : p.j < q.j;
  });
  std::vector<StencilPair> out;
  out.reserve(raw.size());
  for (const StencilPair& p : raw) {
    if (!out.empty() && out.back().i == p.i && out.back().j == p.j) {
      out.back().w += p.w;
    } else {
      out.push_back(p);
    }
  }
  return out;
}

enum class CotanMode { Fan, Idt };

DualStencil cotan_stencil(const MatX3& V, const MatX3i& F, CotanMode mode, bool clamp_boundary) {
  const BarycentricDualMesh D = barycentric_dual_mesh(V, F);
  IntrinsicMesh M = intrinsic_mesh(D);
  DualStencil S;
  S.num_dual_vertices = F.rows();
  S.num_dual_triangles = M.num_triangles();
  S.num_edges = static_cast<Index>(M.edge_he.size());
  if (mode == CotanMode::Idt) S.num_flips = make_delaunay(M);
  for (Index t = 0; t < M.num_triangles(); ++t) S.area += M.triangle_area(t);

  std::vector<StencilPair> raw;
  raw.reserve(M.edge_he.size());
  for (std::size_t e = 0; e < M.edge_he.size(); ++e) {
    const int h = M.edge_he[e];
    const int ht = M.twin[static_cast<std::size_t>(h)];
    double w = 0.5 * M.opposite_cot(h);
    if (ht >= 0) w += 0.5 * M.opposite_cot(ht);
    if (w < 0.0) {
      if (ht < 0) {
        ++S.boundary_negatives;
        if (mode == CotanMode::Idt && clamp_boundary) w = 0.0;
      } else if (mode == CotanMode::Idt) {
        w = 0.0;  // interior IDT edges are Delaunay up to the 1e-12 angle tolerance
      }
    }
    const int a = M.tail[static_cast<std::size_t>(h)];
    const int b = M.tail[static_cast<std::size_t>(IntrinsicMesh::nxt(h))];
    if (a == b) continue;
    raw.push_back(StencilPair{std::min(a, b), std::max(a, b), w});
  }
  S.pairs = merge_pairs(std::move(raw));
  return S;
}

}  // namespace

IntrinsicTriangulation dual_intrinsic_triangulation(const MatX3& V, const MatX3i& F, bool delaunay) {
  IntrinsicMesh M = intrinsic_mesh(barycentric_dual_mesh(V, F));
  IntrinsicTriangulation T;
  if (delaunay) T.num_flips = make_delaunay(M);
  const Index nt = M.num_triangles();
  T.triangles.resize(nt, 3);
  T.lengths.resize(nt, 3);
  T.twin.resize(nt, 3);
  for (Index t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int h = static_cast<int>(3 * t + k);
      T.triangles(t, k) = M.tail[static_cast<std::size_t>(h)];
      T.lengths(t, k) = M.hlen(h);
      T.twin(t, k) = M.twin[static_cast<std::size_t>(h)];
    }
  }
  return T;
}

BarycentricDualMesh barycentric_dual_mesh(const MatX3& V, const MatX3i& F) {
  const PrimalTopology T = primal_topology(V, F, "barycentric_dual_mesh");
  BarycentricDualMesh D;
  const Index nf = F.rows(), nv = V.rows();
  D.vertices.resize(nf, 3);
  for (Index f = 0; f < nf; ++f) D.vertices.row(f) = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))) / 3.0;

  std::vector<int> tris;
  std::vector<int> poly;
  for (Index v = 0; v < nv; ++v) {
    const int start = T.outgoing[static_cast<std::size_t>(v)];
    const int valence = T.valence[static_cast<std::size_t>(v)];
    if (start < 0 || valence < 3) continue;
    poly.clear();
    bool closed = false;
    int h = start;
    for (int step = 0; step <= valence; ++step) {
      poly.push_back(h / 3);
      const int prev = h - h % 3 + (h % 3 + 2) % 3;  // into v, same face
      const int o = T.opp[static_cast<std::size_t>(prev)];
      if (o < 0) break;
      h = o;  // next outgoing half-edge counter-clockwise
      if (h == start) {
        closed = true;
        break;
      }
    }
    if (!closed || static_cast<int>(poly.size()) != valence) continue;  // boundary or non-manifold vertex
    int lo = 0, hi = valence - 1;
    bool from_low = true;
    while (hi - lo >= 2) {
      if (from_low) {
        tris.insert(tris.end(), {poly[static_cast<std::size_t>(lo)], poly[static_cast<std::size_t>(lo + 1)],
                                 poly[static_cast<std::size_t>(hi)]});
        ++lo;
      } else {
        tris.insert(tris.end(), {poly[static_cast<std::size_t>(lo)], poly[static_cast<std::size_t>(hi - 1)],
                                 poly[static_cast<std::size_t>(hi)]});
        --hi;
      }
      D.polygon_vertex.push_back(static_cast<int>(v));
      from_low = !from_low;
    }
  }
  const Index nt = static_cast<Index>(tris.size() / 3);
  D.triangles.resize(nt, 3);
  for (Index t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k) D.triangles(t, k) = tris[static_cast<std::size_t>(3 * t + k)];
  }
  return D;
}

DualStencil dual_idt_stencil(const MatX3& V, const MatX3i& F, const DualStencilOptions& options) {
  return cotan_stencil(V, F, CotanMode::Idt, options.clamp_boundary_negatives);
}

DualStencil dual_fan_stencil(const MatX3& V, const MatX3i& F) { return cotan_stencil(V, F, CotanMode::Fan, false); }

DualStencil dual_graph_stencil(const MatX3& V, const MatX3i& F) {
  const PrimalTopology T = primal_topology(V, F, "dual_graph_stencil");
  DualStencil S;
  S.num_dual_vertices = F.rows();
  std::vector<StencilPair> raw;
  for (std::size_t h = 0; h < T.opp.size(); ++h) {
    const int o = T.opp[h];
    if (o < 0 || o < static_cast<int>(h)) continue;
    ++S.num_edges;
    const int a = static_cast<int>(h / 3), b = o / 3;
    raw.push_back(StencilPair{std::min(a, b), std::max(a, b), 1.0});
  }
  S.pairs = merge_pairs(std::move(raw));
  return S;
}

double stencil_energy(const DualStencil& stencil, const VecX& f) {
  if (f.size() != stencil.num_dual_vertices) {
    throw_input("stencil_energy: field has " + std::to_string(f.size()) + " values, stencil has " +
                std::to_string(stencil.num_dual_vertices) + " dual vertices");
  }
  double E = 0.0;
  for (const StencilPair& p : stencil.pairs) {
    const double d = f[p.i] - f[p.j];
    E += p.w * d * d;
  }
  return E;
}

}  // namespace inflatable::geometry
