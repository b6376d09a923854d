#include "inflatable/sheet/inflatable_sheet.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include <Eigen/Eigenvalues>

#include "inflatable/core/error.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/sheet/attraction.hpp"
#include "inflatable/sheet/bending.hpp"
#include "inflatable/sheet/pressure.hpp"
#include "inflatable/solve/assembly.hpp"

namespace inflatable::sheet {

using solve::CompensatedSum;

double channel_width_estimate(const SheetMesh& mesh) {
  // Outline of the channels: every edge of a tube face whose two corners are fused lies on a fusing curve,
  // a wall's edge or the sheet boundary (a zero-width fusing curve counts once per side).
  double tube_area = 0, outline = 0;
  for (Index f = 0; f < mesh.num_faces(); ++f) {
    if (mesh.is_wall_face(f)) continue;
    const Vec2 p0 = mesh.V.row(mesh.F(f, 0)).transpose(), p1 = mesh.V.row(mesh.F(f, 1)).transpose(),
               p2 = mesh.V.row(mesh.F(f, 2)).transpose();
    tube_area += 0.5 * std::abs((p1 - p0).x() * (p2 - p0).y() - (p1 - p0).y() * (p2 - p0).x());
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.F(f, k), b = mesh.F(f, (k + 1) % 3);
      if (mesh.fused[a] && mesh.fused[b]) outline += (mesh.V.row(a) - mesh.V.row(b)).norm();
    }
  }
  return outline > 0 ? 2 * tube_area / outline : 0.0;
}

InflatableSheet::InflatableSheet(SheetMesh mesh, SheetPhysics physics) : mesh_(std::move(mesh)) {
  const Index n = mesh_.num_vertices(), m = mesh_.num_faces();
  if (static_cast<Index>(mesh_.fused.size()) != n)
    throw_internal("InflatableSheet: fused flags do not match the vertex count");
  if (m == 0) throw_input("sheet has no triangles");
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh_.F(f, k) < 0 || mesh_.F(f, k) >= n) throw_internal("InflatableSheet: face index out of range");
  set_physics(physics);
  build_topology();
  build_rest();
}

void InflatableSheet::set_physics(const SheetPhysics& p) {
  physics_ = p;
  membrane_.stiffness = p.stiffness();
  membrane_.relax_eps = p.relax_eps;
  membrane_.tension_field = p.tension_field;
  membrane_.compression_eps = p.compression_eps;
  wall_membrane_ = membrane_;
  wall_membrane_.tension_field = p.tension_field && p.wall_tension_field;
  if (!rest_.empty()) {
    if ((p.bending_stiffness > 0) != !hinge_nodes_.empty())
      throw_internal("set_physics: switching bending on or off needs a new InflatableSheet (sparsity pattern)");
    update_hinge_stiffness();
  }
}

void InflatableSheet::build_topology() {
  const Index n = mesh_.num_vertices(), m = mesh_.num_faces();
  top_.assign(static_cast<std::size_t>(n), -1);
  bottom_.assign(static_cast<std::size_t>(n), -1);
  // Nodes numbered in a spatial order of the rest vertices, top and bottom node of a vertex side by side
  // (see solve::spatial_order: the colour loops only run in parallel when neighbouring elements also sit
  // side by side in memory).
  int next = 0;
  for (Index v : solve::spatial_order(mesh_.V)) {
    top_[v] = next++;
    bottom_[v] = mesh_.fused[v] ? top_[v] : next++;
  }
  num_nodes_ = next;
  wall_face_.assign(static_cast<std::size_t>(m), 0);
  Index tube_faces = 0;
  for (Index f = 0; f < m; ++f) {
    wall_face_[f] = mesh_.is_wall_face(f) ? 1 : 0;
    tube_faces += !wall_face_[f];
  }
  if (tube_faces == 0) throw_input("sheet has no air channel (every triangle is fused)");
  elem_nodes_.resize(static_cast<std::size_t>(6 * m));
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) {
      elem_nodes_[3 * f + k] = top_[mesh_.F(f, k)];
      elem_nodes_[3 * (m + f) + k] = bottom_[mesh_.F(f, k)];
    }
  schedule_ = solve::block_schedule(elem_nodes_, 3, num_nodes_);
  build_hinges();
  scatter_.build(num_nodes_, {{&elem_nodes_, 3}, {&hinge_nodes_, kHingeNodes}});

  // Boundary loops from boundary edges (edges with one incident face), following face orientation. The
  // edges are counted in a sorted list rather than a map (with the crease pairs and BlockScatter likewise, the
  // whole set-up of a 402 231-DoF sheet took 0.24-0.34 s instead of 0.68-0.93 s); loops start at their
  // smallest vertex, as before.
  std::vector<std::uint64_t> edges;
  edges.reserve(static_cast<std::size_t>(3 * m));
  auto undirected = [](int a, int b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint32_t>(std::max(a, b));
  };
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) edges.push_back(undirected(mesh_.F(f, k), mesh_.F(f, (k + 1) % 3)));
  std::sort(edges.begin(), edges.end());
  std::vector<int> next_of(static_cast<std::size_t>(n), -1);
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh_.F(f, k), b = mesh_.F(f, (k + 1) % 3);
      const auto range = std::equal_range(edges.begin(), edges.end(), undirected(a, b));
      if (range.second - range.first == 1) next_of[a] = b;
    }
  loops_.clear();
  std::vector<char> visited(static_cast<std::size_t>(n), 0);
  for (Index start = 0; start < n; ++start) {
    if (next_of[start] < 0 || visited[start]) continue;
    std::vector<Index> loop;
    int v = static_cast<int>(start);
    while (!visited[v]) {
      visited[v] = 1;
      loop.push_back(v);
      if (next_of[v] < 0) break;
      v = next_of[v];
    }
    loops_.push_back(std::move(loop));
  }
  auto loop_length = [&](const std::vector<Index>& l) {
    double len = 0;
    for (std::size_t i = 0; i < l.size(); ++i)
      len += (mesh_.V.row(l[i]) - mesh_.V.row(l[(i + 1) % l.size()])).norm();
    return len;
  };
  std::stable_sort(loops_.begin(), loops_.end(),
                   [&](const auto& a, const auto& b) { return loop_length(a) > loop_length(b); });
}

void InflatableSheet::build_rest() {
  const Index m = mesh_.num_faces();
  rest_.resize(static_cast<std::size_t>(m));
  for (Index f = 0; f < m; ++f) {
    const Vec2 p0 = mesh_.V.row(mesh_.F(f, 0)).transpose();
    const Vec2 p1 = mesh_.V.row(mesh_.F(f, 1)).transpose();
    const Vec2 p2 = mesh_.V.row(mesh_.F(f, 2)).transpose();
    const double a2 = (p1 - p0).x() * (p2 - p0).y() - (p1 - p0).y() * (p2 - p0).x();
    if (!(a2 > 0))
      throw_input("sheet: triangle " + std::to_string(f) + " is degenerate or clockwise (signed area " +
                  std::to_string(a2 / 2) + " mm^2)");
    rest_[f] = make_rest_triangle(p0, p1, p2);
  }
  update_hinge_stiffness();
}

void InflatableSheet::build_hinges() {
  hinge_nodes_.clear();
  hinge_kappa_.clear();
  hinge_schedule_.clear();
  if (!(physics_.bending_stiffness > 0)) return;
  // Interior edges: the face that has the edge as (a -> b) in its counter-clockwise order holds the
  // opposite corner x2, the face with (b -> a) holds x3.
  const Index m = mesh_.num_faces();
  // Directed edges sorted by (a, b); where a directed edge occurs twice (a non-manifold mesh) the later
  // face's corner counts, as a map's last assignment would (a sorted list rather than a map: see
  // build_topology).
  struct Directed {
    std::uint64_t key;  // a << 32 | b
    Index order;        // 3 f + k
    int corner;
  };
  std::vector<Directed> opposite;
  opposite.reserve(static_cast<std::size_t>(3 * m));
  auto key = [](int a, int b) { return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b); };
  for (Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k)
      opposite.push_back({key(mesh_.F(f, k), mesh_.F(f, (k + 1) % 3)), 3 * f + k, mesh_.F(f, (k + 2) % 3)});
  std::sort(opposite.begin(), opposite.end(),
            [](const Directed& p, const Directed& q) { return p.key != q.key ? p.key < q.key : p.order < q.order; });
  // Keep the last entry of each key.
  std::size_t kept = 0;
  for (std::size_t i = 0; i < opposite.size(); ++i) {
    if (i + 1 < opposite.size() && opposite[i + 1].key == opposite[i].key) continue;
    opposite[kept++] = opposite[i];
  }
  opposite.resize(kept);
  for (const Directed& e : opposite) {
    const int a = static_cast<int>(e.key >> 32), b = static_cast<int>(e.key & 0xffffffffu);
    if (a > b) continue;
    const std::uint64_t back = key(b, a);
    auto it = std::lower_bound(opposite.begin(), opposite.end(), back,
                               [](const Directed& p, std::uint64_t k) { return p.key < k; });
    if (it == opposite.end() || it->key != back) continue;
    const int c2 = e.corner, c3 = it->corner;
    // Only where the film can fold freely: edges on fusing curves, wall edges and wall interiors (both
    // corners fused). Tube interiors are held by the pressure; hinges there would only add fill.
    if (!mesh_.fused[a] || !mesh_.fused[b]) continue;
    for (int nd : {node(0, a), node(0, b), node(0, c2), node(0, c3), node(1, c2), node(1, c3)})
      hinge_nodes_.push_back(nd);
  }
  hinge_schedule_ = solve::block_schedule(hinge_nodes_, kHingeNodes, num_nodes_);
}

void InflatableSheet::update_hinge_stiffness() {
  hinge_kappa_.assign(hinge_nodes_.size() / kHingeNodes, 0.0);
  if (hinge_kappa_.empty()) return;
  // Rest vertex of each hinge node: both sheets of a hinge share the rest geometry.
  std::vector<Index> vertex_of(static_cast<std::size_t>(num_nodes_));
  for (Index v = 0; v < mesh_.num_vertices(); ++v) {
    vertex_of[top_[v]] = v;
    vertex_of[bottom_[v]] = v;
  }
  const double D = physics_.bending_stiffness;
  for (std::size_t h = 0; h < hinge_kappa_.size(); ++h) {
    const int* nd = &hinge_nodes_[kHingeNodes * h];
    const Vec2 p0 = mesh_.V.row(vertex_of[nd[0]]).transpose(), p1 = mesh_.V.row(vertex_of[nd[1]]).transpose();
    const Vec2 p2 = mesh_.V.row(vertex_of[nd[2]]).transpose(), p3 = mesh_.V.row(vertex_of[nd[3]]).transpose();
    auto area = [](const Vec2& u, const Vec2& v, const Vec2& w) {
      return 0.5 * std::abs((v - u).x() * (w - u).y() - (v - u).y() * (w - u).x());
    };
    hinge_kappa_[h] = hinge_stiffness(D, (p1 - p0).norm(), area(p0, p1, p2) + area(p1, p0, p3));
  }
}

void InflatableSheet::set_rest_positions(const MatX2& V) {
  if (V.rows() != mesh_.V.rows()) throw_internal("set_rest_positions: wrong vertex count");
  mesh_.V = V;
  build_rest();
}

Index InflatableSheet::num_wall_faces() const {
  return std::accumulate(wall_face_.begin(), wall_face_.end(), Index(0));
}

double InflatableSheet::rest_area() const {
  double a = 0;
  for (const auto& r : rest_) a += r.area;
  return a;
}

double InflatableSheet::wall_rest_area() const {
  double a = 0;
  for (std::size_t f = 0; f < rest_.size(); ++f)
    if (wall_face_[f]) a += rest_[f].area;
  return a;
}

VecX InflatableSheet::flat_state() const {
  MatX3 P(mesh_.num_vertices(), 3);
  P.leftCols<2>() = mesh_.V;
  P.col(2).setZero();
  return state_from_positions(P);
}

VecX InflatableSheet::state_from_positions(const MatX3& P) const {
  if (P.rows() != mesh_.num_vertices()) throw_internal("state_from_positions: wrong vertex count");
  VecX x(num_vars());
  for (Index v = 0; v < mesh_.num_vertices(); ++v) {
    x.segment<3>(3 * top_[v]) = P.row(v).transpose();
    x.segment<3>(3 * bottom_[v]) = P.row(v).transpose();
  }
  return x;
}

MatX3 InflatableSheet::positions(const VecX& x, int s) const {
  MatX3 P(mesh_.num_vertices(), 3);
  for (Index v = 0; v < mesh_.num_vertices(); ++v) P.row(v) = x.segment<3>(3 * node(s, v)).transpose();
  return P;
}

void InflatableSheet::set_attraction(MatX3 targets, std::vector<double> weights) {
  const Index n = mesh_.num_vertices();
  if (targets.rows() != n || static_cast<Index>(weights.size()) != n)
    throw_internal("set_attraction: sizes do not match the vertex count");
  clear_attraction();
  for (Index v = 0; v < n; ++v) {
    if (!(weights[v] > 0)) continue;
    // Attraction acts on the sheet's midsurface at fused vertices (both sheets share the node); tube
    // vertices attract their top copy.
    att_nodes_.push_back(top_[v]);
    att_targets_.push_back(targets.row(v).transpose());
    att_weights_.push_back(weights[v]);
  }
}

void InflatableSheet::clear_attraction() {
  att_nodes_.clear();
  att_targets_.clear();
  att_weights_.clear();
}

Mat3 InflatableSheet::corners(const VecX& x, Index e) const {
  Mat3 X;
  const int* nd = &elem_nodes_[3 * e];
  for (int k = 0; k < 3; ++k) X.col(k) = x.segment<3>(3 * nd[k]);
  return X;
}

Mat36 InflatableSheet::hinge_corners(const VecX& x, Index h) const {
  Mat36 X;
  const int* nd = &hinge_nodes_[static_cast<std::size_t>(kHingeNodes * h)];
  for (int k = 0; k < kHingeNodes; ++k) X.col(k) = x.segment<3>(3 * nd[k]);
  return X;
}

EnergyTerms InflatableSheet::energy(const VecX& x) const {
  const Index m = mesh_.num_faces();
  // Sums per fixed chunk of elements, combined in chunk order: the same bits on any number of threads, so a
  // line search takes the same decisions (and a run reaches the same state) whatever the core count.
  constexpr Index kChunk = 512;
  struct Sums {
    CompensatedSum mem, pre;
  };
  const auto elem = parallel_chunk_accumulate<Sums>(2 * m, kChunk, [&](Index e, Sums& s) {
    const Index f = e < m ? e : e - m;
    const Mat3 X = corners(x, e);
    s.mem.add(membrane_element(X, rest_[f], params(f), nullptr, nullptr));
    if (!wall_face_[f]) s.pre.add(pressure_element(X, physics_.pressure, e < m ? 1.0 : -1.0, nullptr, nullptr));
  });
  const auto ben = parallel_chunk_accumulate<CompensatedSum>(
      static_cast<Index>(hinge_kappa_.size()), kChunk, [&](Index h, CompensatedSum& s) {
        s.add(crease_pair_element(hinge_corners(x, h), hinge_kappa_[h], nullptr, nullptr));
      });
  EnergyTerms terms;
  CompensatedSum sm, sp, sa, sb;
  for (const Sums& s : elem) {
    sm.add(s.mem.value());
    sp.add(s.pre.value());
  }
  for (const CompensatedSum& s : ben) sb.add(s.value());
  terms.bending = sb.value();
  for (std::size_t i = 0; i < att_nodes_.size(); ++i)
    sa.add(attraction_vertex(x.segment<3>(3 * att_nodes_[i]), att_targets_[i], att_weights_[i], nullptr, nullptr));
  terms.membrane = sm.value();
  terms.pressure = sp.value();
  terms.attraction = sa.value();
  return terms;
}

void InflatableSheet::gradient(const VecX& x, VecX& g) const {
  const Index m = mesh_.num_faces();
  g.setZero(num_vars());
  parallel_for_phases(schedule_, [&](Index e) {
    const Index f = e < m ? e : e - m;
    const Mat3 X = corners(x, e);
    Vec9 ge, gp;
    membrane_element(X, rest_[f], params(f), &ge, nullptr);
    if (!wall_face_[f]) {
      pressure_element(X, physics_.pressure, e < m ? 1.0 : -1.0, &gp, nullptr);
      ge += gp;
    }
    const int* nd = &elem_nodes_[3 * e];
    for (int k = 0; k < 3; ++k) g.segment<3>(3 * nd[k]) += ge.segment<3>(3 * k);
  });
  parallel_for_phases(hinge_schedule_, [&](Index h) {
    Vec18 gh;
    crease_pair_element(hinge_corners(x, h), hinge_kappa_[h], &gh, nullptr);
    const int* nd = &hinge_nodes_[static_cast<std::size_t>(kHingeNodes * h)];
    for (int k = 0; k < kHingeNodes; ++k) g.segment<3>(3 * nd[k]) += gh.segment<3>(3 * k);
  });
  for (std::size_t i = 0; i < att_nodes_.size(); ++i) {
    Vec3 ga;
    attraction_vertex(x.segment<3>(3 * att_nodes_[i]), att_targets_[i], att_weights_[i], &ga, nullptr);
    g.segment<3>(3 * att_nodes_[i]) += ga;
  }
}


void InflatableSheet::hessian(const VecX& x, std::vector<double>& values, double scale, bool project) const {
  const Index m = mesh_.num_faces();
  const auto& pat = scatter_.pattern();
  if (static_cast<Index>(values.size()) != pat.nnz()) values.assign(static_cast<std::size_t>(pat.nnz()), 0.0);
  parallel_for_phases(schedule_, [&](Index e) {
    const Index f = e < m ? e : e - m;
    const Mat3 X = corners(x, e);
    Mat9 He;
    membrane_element(X, rest_[f], params(f), nullptr, &He, nullptr, project);
    if (!wall_face_[f]) add_pressure_hessian(X, physics_.pressure, e < m ? 1.0 : -1.0, He);
    if (scale != 1.0) He *= scale;
    scatter_.scatter<3>(0, e, He, &elem_nodes_[3 * e], values.data());
  });
  parallel_for_phases(hinge_schedule_, [&](Index h) {
    Mat18 Hh;
    crease_pair_element(hinge_corners(x, h), hinge_kappa_[h], nullptr, &Hh, project);
    if (scale != 1.0) Hh *= scale;
    scatter_.scatter<kHingeNodes>(1, h, Hh, &hinge_nodes_[static_cast<std::size_t>(kHingeNodes * h)], values.data());
  });
  for (std::size_t i = 0; i < att_nodes_.size(); ++i) {
    Mat3 Ha;
    attraction_vertex(x.segment<3>(3 * att_nodes_[i]), att_targets_[i], att_weights_[i], nullptr, &Ha);
    const Index n0 = 3 * Index(att_nodes_[i]);
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r <= c; ++r) values[pat.find(n0 + r, n0 + c)] += scale * Ha(r, c);
  }
}

double InflatableSheet::volume(const VecX& x) const {
  const Index m = mesh_.num_faces();
  CompensatedSum s;
  for (Index f = 0; f < m; ++f) {
    if (wall_face_[f]) continue;
    s.add(volume_element(corners(x, f), 1.0));
    s.add(volume_element(corners(x, m + f), -1.0));
  }
  return s.value();
}

void InflatableSheet::face_stretches(const VecX& x, int s, MatX2& sigma, std::vector<int>& state) const {
  const Index m = mesh_.num_faces();
  sigma.resize(m, 2);
  state.assign(static_cast<std::size_t>(m), 0);
  parallel_for(m, [&](Index f) {
    const Mat3 X = corners(x, s == 0 ? f : m + f);
    sigma.row(f) = principal_stretches(X, rest_[f]).transpose();
    state[f] = static_cast<int>(tension_state(X, rest_[f]));
  });
}

}  // namespace inflatable::sheet
