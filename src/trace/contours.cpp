#include "inflatable/trace/contours.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>

#include "inflatable/core/error.hpp"

namespace inflatable::trace {
namespace {

using std::size_t;

// Index tables of the regular N x N split of one triangle, built once per call. Sample (i, j, k), i+j+k = N,
// sits at (i P0 + j P1 + k P2) / N. Side s runs from corner s to corner (s+1)%3; a sample's position on
// side s counts steps from corner s.
struct SubGrid {
  enum Kind : std::int8_t { Corner, Side, Interior };
  struct Sample {
    Kind kind;
    std::int8_t which;  // corner or side index
    int pos;            // position on the side (1..N-1)
    std::array<int, 3> ijk;
  };
  struct SubEdge {
    int u, v;   // local samples
    int side;   // -1: inside the face
    int piece;  // side sub-edges: 0..N-1 counted from the side's start corner
  };
  struct Tri {
    std::array<int, 3> v;  // local samples, same orientation as the face
    std::array<int, 3> e;  // sub-edges (v0 v1), (v1 v2), (v2 v0)
  };
  int n = 0;
  std::vector<Sample> samples;
  std::vector<SubEdge> sub_edges;
  std::vector<Tri> tris;

  explicit SubGrid(int N) : n(N) {
    std::vector<int> id(static_cast<size_t>((N + 1) * (N + 1)), -1);
    auto lid = [&](int i, int j) -> int& { return id[static_cast<size_t>(i * (N + 1) + j)]; };
    for (int i = 0; i <= N; ++i)
      for (int j = 0; i + j <= N; ++j) {
        const int k = N - i - j;
        Sample s{Interior, -1, 0, {i, j, k}};
        if (i == N || j == N || k == N) {
          s.kind = Corner;
          s.which = static_cast<std::int8_t>(i == N ? 0 : j == N ? 1 : 2);
        } else if (k == 0 || i == 0 || j == 0) {
          s.kind = Side;
          s.which = static_cast<std::int8_t>(k == 0 ? 0 : i == 0 ? 1 : 2);
          s.pos = k == 0 ? j : i == 0 ? k : i;
        }
        lid(i, j) = static_cast<int>(samples.size());
        samples.push_back(s);
      }
    // Position of a sample on side s, or -1 when it is not on that side.
    auto side_pos = [&](int a, int s) {
      const auto& c = samples[static_cast<size_t>(a)].ijk;
      if (c[static_cast<size_t>((s + 2) % 3)] != 0) return -1;
      return c[static_cast<size_t>((s + 1) % 3)];
    };
    std::unordered_map<std::int64_t, int> edge_id;
    auto sub_edge = [&](int a, int b) {
      const std::int64_t key =
          static_cast<std::int64_t>(std::min(a, b)) * static_cast<std::int64_t>(samples.size()) + std::max(a, b);
      const auto it = edge_id.find(key);
      if (it != edge_id.end()) return it->second;
      SubEdge se{a, b, -1, 0};
      for (int s = 0; s < 3; ++s) {
        const int pa = side_pos(a, s), pb = side_pos(b, s);
        if (pa >= 0 && pb >= 0) se = {a, b, s, std::min(pa, pb)};
      }
      const int e = static_cast<int>(sub_edges.size());
      sub_edges.push_back(se);
      edge_id.emplace(key, e);
      return e;
    };
    auto add_tri = [&](int a, int b, int c) {
      tris.push_back({{a, b, c}, {sub_edge(a, b), sub_edge(b, c), sub_edge(c, a)}});
    };
    for (int i = 0; i < N; ++i)
      for (int j = 0; i + j < N; ++j) {
        add_tri(lid(i + 1, j), lid(i, j + 1), lid(i, j));                              // "up": (i,j,k) + e0, e1, e2
        if (i + j + 2 <= N) add_tri(lid(i, j + 1), lid(i + 1, j), lid(i + 1, j + 1));  // "down": centre - e0, e1, e2
      }
  }
};

struct Crossing {
  Vec2 p;
  int edge;  // mesh edge, -1 inside a face
  bool boundary;
  std::array<int, 2> seg{-1, -1};
};

std::string pos_str(const Vec2& p) { return "(" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ")"; }

}  // namespace

std::vector<ContourPolyline> extract_contours(const MatX2& V, const MatX3i& F, int subdivisions, const FieldFn& value,
                                              const std::vector<char>& candidate, ContourStats* stats) {
  return extract_contours(V, F, mesh::mesh_edges(F), subdivisions, value, candidate, stats);
}

std::vector<ContourPolyline> extract_contours(const MatX2& V, const MatX3i& F, const mesh::MeshEdges& edges,
                                              int subdivisions, const FieldFn& value,
                                              const std::vector<char>& candidate, ContourStats* stats) {
  const int N = subdivisions;
  if (N < 1) throw_config("contour subdivisions must be >= 1 (got " + std::to_string(N) + ")");
  const Index nf = F.rows();
  if (!candidate.empty() && static_cast<Index>(candidate.size()) != nf)
    throw_internal("extract_contours: " + std::to_string(candidate.size()) + " candidate flags for " +
                   std::to_string(nf) + " faces");
  if (static_cast<Index>(edges.face_edges.size()) != nf)
    throw_internal("extract_contours: edge topology does not match the faces");
  if (nf > 0 && (F.minCoeff() < 0 || F.maxCoeff() >= V.rows()))
    throw_input("contour mesh: face index out of range (mesh has " + std::to_string(V.rows()) + " vertices)");

  ContourStats st;
  auto eval = [&](Index f, const Vec3& b) {
    const double v = value(f, b);
    ++st.samples_evaluated;
    if (!std::isfinite(v)) throw_internal("contour field is not finite in face " + std::to_string(f));
    return v;
  };
  auto fe = [&](Index f, int s) { return edges.face_edges[static_cast<size_t>(f)][static_cast<size_t>(s)]; };

  // Vertex values, each from the first face that uses the vertex.
  std::vector<double> vval(static_cast<size_t>(V.rows()), 0.0);
  std::vector<char> vdone(static_cast<size_t>(V.rows()), 0);
  for (Index f = 0; f < nf; ++f)
    for (int c = 0; c < 3; ++c) {
      const auto v = static_cast<size_t>(F(f, c));
      if (vdone[v]) continue;
      vdone[v] = 1;
      vval[v] = eval(f, Vec3::Unit(c));
    }

  // Refinement closure. Sampled edges get a slot; their N-1 interior values live at slot*(N-1).
  std::vector<char> refined(static_cast<size_t>(nf), 0);
  std::vector<int> frontier, next;
  for (Index f = 0; f < nf; ++f) {
    const bool n0 = vval[static_cast<size_t>(F(f, 0))] < 0, n1 = vval[static_cast<size_t>(F(f, 1))] < 0,
               n2 = vval[static_cast<size_t>(F(f, 2))] < 0;
    if ((!candidate.empty() && candidate[static_cast<size_t>(f)]) || n0 != n1 || n0 != n2) {
      refined[static_cast<size_t>(f)] = 1;
      frontier.push_back(static_cast<int>(f));
    }
  }
  std::vector<int> edge_slot(static_cast<size_t>(edges.size()), -1);
  std::vector<double> edge_vals;
  int num_slots = 0;
  while (!frontier.empty()) {
    ++st.closure_rounds;
    next.clear();
    for (const int f : frontier)
      for (int s = 0; s < 3; ++s) {
        const int e = fe(f, s);
        if (edge_slot[static_cast<size_t>(e)] >= 0) continue;
        edge_slot[static_cast<size_t>(e)] = num_slots++;
        const auto& ev = edges.vertices[static_cast<size_t>(e)];
        const auto& ef = edges.faces[static_cast<size_t>(e)];
        const int g = ef.front();
        int ca = 0, cb = 0;
        for (int c = 0; c < 3; ++c) {
          if (F(g, c) == ev[0]) ca = c;
          if (F(g, c) == ev[1]) cb = c;
        }
        bool prev_neg = vval[static_cast<size_t>(ev[0])] < 0, change = false;
        for (int t = 1; t < N; ++t) {
          Vec3 b = Vec3::Zero();
          b[ca] = static_cast<double>(N - t) / N;
          b[cb] = static_cast<double>(t) / N;
          const double v = eval(g, b);
          edge_vals.push_back(v);
          change |= (v < 0) != prev_neg;
          prev_neg = v < 0;
        }
        change |= (vval[static_cast<size_t>(ev[1])] < 0) != prev_neg;
        if (!change) continue;
        for (const int h : ef)
          if (!refined[static_cast<size_t>(h)]) {
            refined[static_cast<size_t>(h)] = 1;
            next.push_back(h);
          }
      }
    frontier.swap(next);
  }

  // Marching triangles on the sub-grid of every refined face, faces in index order.
  const SubGrid grid(N);
  const size_t L = grid.samples.size();
  std::vector<double> vals(L);
  std::vector<char> neg(L);
  std::vector<int> local_stamp(grid.sub_edges.size(), -1), local_cross(grid.sub_edges.size(), -1);
  std::vector<int> edge_cross(static_cast<size_t>(num_slots) * static_cast<size_t>(N), -1);
  std::vector<Crossing> cross;
  std::vector<std::array<int, 2>> segs;  // directed: negative side on the left

  // Value at canonical position t (0..N, from the lower vertex) of a sampled edge.
  auto edge_value = [&](int e, int t) {
    const auto& ev = edges.vertices[static_cast<size_t>(e)];
    if (t == 0) return vval[static_cast<size_t>(ev[0])];
    if (t == N) return vval[static_cast<size_t>(ev[1])];
    return edge_vals[static_cast<size_t>(edge_slot[static_cast<size_t>(e)]) * static_cast<size_t>(N - 1) +
                     static_cast<size_t>(t - 1)];
  };
  auto zero_on = [](const Vec2& p, double fp, const Vec2& q, double fq) -> Vec2 {
    const double t = fp / (fp - fq);
    return p + t * (q - p);
  };
  auto attach = [&](int c, int s) {
    auto& a = cross[static_cast<size_t>(c)].seg;
    if (a[0] < 0)
      a[0] = s;
    else if (a[1] < 0)
      a[1] = s;
    else
      throw_internal("contour crossing at " + pos_str(cross[static_cast<size_t>(c)].p) +
                     " has more than two segments (non-manifold edge?)");
  };

  for (Index f = 0; f < nf; ++f) {
    if (!refined[static_cast<size_t>(f)]) continue;
    ++st.faces_refined;
    const Vec2 P0 = V.row(F(f, 0)), P1 = V.row(F(f, 1)), P2 = V.row(F(f, 2));
    bool any_neg = false, any_pos = false;
    for (size_t a = 0; a < L; ++a) {
      const auto& s = grid.samples[a];
      double v;
      if (s.kind == SubGrid::Corner) {
        v = vval[static_cast<size_t>(F(f, s.which))];
      } else if (s.kind == SubGrid::Side) {
        const bool up = F(f, s.which) < F(f, (s.which + 1) % 3);
        v = edge_value(fe(f, s.which), up ? s.pos : N - s.pos);
      } else {
        v = eval(f, Vec3(s.ijk[0], s.ijk[1], s.ijk[2]) / N);
      }
      vals[a] = v;
      neg[a] = v < 0;
      (v < 0 ? any_neg : any_pos) = true;
    }
    if (!any_neg || !any_pos) continue;
    const bool cw = (P1 - P0).x() * (P2 - P0).y() - (P1 - P0).y() * (P2 - P0).x() < 0;

    auto crossing = [&](int se) -> int {
      const auto& sub = grid.sub_edges[static_cast<size_t>(se)];
      if (sub.side >= 0) {
        const int e = fe(f, sub.side);
        const bool up = F(f, sub.side) < F(f, (sub.side + 1) % 3);
        const int t = up ? sub.piece : N - 1 - sub.piece;
        int& slot = edge_cross[static_cast<size_t>(edge_slot[static_cast<size_t>(e)]) * static_cast<size_t>(N) +
                               static_cast<size_t>(t)];
        if (slot < 0) {
          const auto& ev = edges.vertices[static_cast<size_t>(e)];
          const Vec2 A = V.row(ev[0]), B = V.row(ev[1]);
          const Vec2 p = ((N - t) * A + t * B) / N, q = ((N - t - 1) * A + (t + 1) * B) / N;
          slot = static_cast<int>(cross.size());
          cross.push_back({zero_on(p, edge_value(e, t), q, edge_value(e, t + 1)), e, edges.is_boundary(e), {-1, -1}});
        }
        return slot;
      }
      if (local_stamp[static_cast<size_t>(se)] != f) {
        local_stamp[static_cast<size_t>(se)] = static_cast<int>(f);
        local_cross[static_cast<size_t>(se)] = static_cast<int>(cross.size());
        auto pos = [&](int a) -> Vec2 {
          const auto& c = grid.samples[static_cast<size_t>(a)].ijk;
          return (c[0] * P0 + c[1] * P1 + c[2] * P2) / N;
        };
        cross.push_back(
            {zero_on(pos(sub.u), vals[static_cast<size_t>(sub.u)], pos(sub.v), vals[static_cast<size_t>(sub.v)]),
             -1,
             false,
             {-1, -1}});
      }
      return local_cross[static_cast<size_t>(se)];
    };

    for (const auto& tri : grid.tris) {
      const bool s0 = neg[static_cast<size_t>(tri.v[0])], s1 = neg[static_cast<size_t>(tri.v[1])],
                 s2 = neg[static_cast<size_t>(tri.v[2])];
      if (s0 == s1 && s1 == s2) continue;
      const int m = s0 == s1 ? 2 : s0 == s2 ? 1 : 0;                    // the corner with the lone sign
      const int A = crossing(tri.e[static_cast<size_t>(m)]);            // on (q, q+1)
      const int B = crossing(tri.e[static_cast<size_t>((m + 2) % 3)]);  // on (q+2, q)
      // Counter-clockwise sub-triangle with q negative: A -> B keeps q on the left.
      const bool forward = (neg[static_cast<size_t>(tri.v[static_cast<size_t>(m)])] != 0) != cw;
      const int s = static_cast<int>(segs.size());
      segs.push_back(forward ? std::array<int, 2>{A, B} : std::array<int, 2>{B, A});
      attach(A, s);
      attach(B, s);
    }
  }
  st.segments = static_cast<Index>(segs.size());

  for (const auto& c : cross) {
    const int n = (c.seg[0] >= 0) + (c.seg[1] >= 0);
    if (n != (c.boundary ? 1 : 2))
      throw_internal("contour crossing at " + pos_str(c.p) + " has " + std::to_string(n) + " segment(s), expected " +
                     (c.boundary ? "1 (boundary edge)" : "2"));
  }

  // Chain segments through shared crossings.
  std::vector<ContourPolyline> out;
  std::vector<char> used(segs.size(), 0);
  std::vector<int> ids;
  auto other_seg = [&](int c, int s) {
    const auto& a = cross[static_cast<size_t>(c)].seg;
    return a[0] == s ? a[1] : a[0];
  };
  auto other_end = [&](int s, int c) {
    const auto& g = segs[static_cast<size_t>(s)];
    return g[0] == c ? g[1] : g[0];
  };
  for (size_t s0 = 0; s0 < segs.size(); ++s0) {
    if (used[s0]) continue;
    // Walk backwards to a boundary end (open) or back to s0 (closed).
    int start_seg = static_cast<int>(s0), start = segs[s0][0];
    bool closed = false;
    for (;;) {
      const int o = other_seg(start, start_seg);
      if (o < 0) break;
      if (o == static_cast<int>(s0)) {
        closed = true;
        start_seg = static_cast<int>(s0);
        start = segs[s0][0];
        break;
      }
      start = other_end(o, start);
      start_seg = o;
    }
    ids.assign(1, start);
    long vote = 0;
    for (int s = start_seg, c = start;;) {
      used[static_cast<size_t>(s)] = 1;
      vote += segs[static_cast<size_t>(s)][0] == c ? 1 : -1;
      c = other_end(s, c);
      s = other_seg(c, s);
      if (closed && s == start_seg) break;
      ids.push_back(c);
      if (s < 0) break;
    }
    if (vote < 0) std::reverse(ids.begin() + (closed ? 1 : 0), ids.end());

    ContourPolyline pl;
    pl.closed = closed;
    if (!closed)
      pl.end_edges = {cross[static_cast<size_t>(ids.front())].edge, cross[static_cast<size_t>(ids.back())].edge};
    pl.points.reserve(ids.size());
    for (const int c : ids) {
      const Vec2& p = cross[static_cast<size_t>(c)].p;
      if (pl.points.empty() || p != pl.points.back()) pl.points.push_back(p);
    }
    if (closed)
      while (pl.points.size() > 1 && pl.points.back() == pl.points.front()) pl.points.pop_back();
    out.push_back(std::move(pl));
  }
  if (stats) *stats = st;
  return out;
}

}  // namespace inflatable::trace
