#include "inflatable/sheet/layout_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <unordered_map>
#include <utility>

#include "inflatable/core/error.hpp"
#include "inflatable/core/text_writer.hpp"
#include "inflatable/mesh/obj_io.hpp"

namespace inflatable::sheet {
namespace {

[[noreturn]] void fail(const std::string& msg) { throw Error(ErrorKind::Input, msg); }

std::string fmt_point(const Vec2& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.6g, %.6g)", p.x(), p.y());
  return buf;
}

double signed_area(const std::vector<Vec2>& pts) {
  double a = 0;
  for (std::size_t i = 0, n = pts.size(); i < n; ++i) {
    const Vec2& p = pts[i];
    const Vec2& q = pts[(i + 1) % n];
    a += p.x() * q.y() - p.y() * q.x();
  }
  return 0.5 * a;
}

// Point in polygon (crossing number); points on the polygon (within tol) count as inside.
bool inside_or_on(const std::vector<Vec2>& poly, const Vec2& p, double tol) {
  bool in = false;
  for (std::size_t i = 0, n = poly.size(), j = n - 1; i < n; j = i++) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[j];
    const Vec2 ab = b - a;
    const double len2 = ab.squaredNorm();
    double t = len2 > 0 ? (p - a).dot(ab) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    if ((a + t * ab - p).norm() <= tol) return true;
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
      if (p.x() < x) in = !in;
    }
  }
  return in;
}

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

}  // namespace

std::vector<Vec2> read_point_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path + ": cannot open file");
  std::vector<Vec2> pts;
  std::string text;
  int lineno = 0;
  while (std::getline(in, text)) {
    ++lineno;
    const std::size_t hash = text.find('#');
    if (hash != std::string::npos) text.erase(hash);
    std::istringstream ss(text);
    std::vector<std::string> tok;
    std::string t;
    while (ss >> t) tok.push_back(t);
    if (tok.empty()) continue;
    bool ok = tok.size() == 2;
    Vec2 p(0, 0);
    for (std::size_t c = 0; ok && c < 2; ++c) {
      char* end = nullptr;
      p[static_cast<Index>(c)] = std::strtod(tok[c].c_str(), &end);
      ok = end == tok[c].c_str() + tok[c].size() && std::isfinite(p[static_cast<Index>(c)]);
    }
    if (!ok) {
      fail(path + ": line " + std::to_string(lineno) + ": expected two finite numbers 'x y', got '" +
           text + "'");
    }
    pts.push_back(p);
  }
  return pts;
}

Layout read_curve_drawing(const std::string& obj, const std::string& fused_points,
                          const std::string& hole_points) {
  const mesh::ObjData d = mesh::read_obj(obj);
  if (!d.faces.empty()) {
    fail(obj + ": line " + std::to_string(d.face_lines[0]) +
         ": a curve drawing must hold polylines (`l` records), not faces");
  }
  // Merge vertices with identical coordinates; drop unused vertices.
  std::map<std::pair<double, double>, int> by_pos;
  std::vector<int> remap(d.vertices.size(), -1);
  std::vector<Vec2> P;
  auto node_of = [&](int v) {
    if (remap[v] >= 0) return remap[v];
    const Vec3& p = d.vertices[v];
    if (p.z() != 0.0) {
      fail(obj + ": line " + std::to_string(d.vertex_lines[v]) + ": vertex " + std::to_string(v + 1) +
           " has z = " + std::to_string(p.z()) + " (a curve drawing must lie in the plane z = 0)");
    }
    auto it = by_pos.emplace(std::make_pair(p.x(), p.y()), static_cast<int>(P.size())).first;
    if (it->second == static_cast<int>(P.size())) P.emplace_back(p.x(), p.y());
    remap[v] = it->second;
    return it->second;
  };
  std::vector<std::pair<int, int>> edges;
  std::unordered_map<std::uint64_t, int> seen;
  for (std::size_t l = 0; l < d.lines.size(); ++l) {
    for (std::size_t i = 0; i + 1 < d.lines[l].size(); ++i) {
      const int a = node_of(d.lines[l][i]);
      const int b = node_of(d.lines[l][i + 1]);
      if (a == b) continue;
      if (seen.emplace(edge_key(a, b), static_cast<int>(edges.size())).second) edges.emplace_back(a, b);
    }
  }
  if (edges.empty()) fail(obj + ": no curves (`l` records with two distinct points)");
  const int n = static_cast<int>(P.size());
  std::vector<std::vector<std::pair<int, int>>> adj(n);  // (neighbour, edge id)
  for (std::size_t e = 0; e < edges.size(); ++e) {
    adj[edges[e].first].emplace_back(edges[e].second, static_cast<int>(e));
    adj[edges[e].second].emplace_back(edges[e].first, static_cast<int>(e));
  }
  double scale = 0;
  for (const Vec2& p : P) scale = std::max(scale, p.cwiseAbs().maxCoeff());
  const double tol = 1e-9 * std::max(scale, 1.0);

  // Outer face walk from the lowest-leftmost vertex: at each vertex take the first edge clockwise from
  // the reversed incoming direction (this keeps the unbounded face on the left).
  int start = 0;
  for (int v = 1; v < n; ++v) {
    if (P[v].x() < P[start].x() || (P[v].x() == P[start].x() && P[v].y() < P[start].y())) start = v;
  }
  const double two_pi = 2.0 * std::acos(-1.0);
  auto next_cw = [&](int u, double ref_angle, int from) {
    int best = -1, best_edge = -1;
    double best_delta = 1e300;
    for (const auto& [x, e] : adj[u]) {
      const Vec2 dir = P[x] - P[u];
      double delta = std::fmod(ref_angle - std::atan2(dir.y(), dir.x()), two_pi);
      if (delta <= 0) delta += two_pi;
      if (x == from && delta < two_pi * (1 - 1e-12)) delta = two_pi;  // turning back only as last resort
      if (delta < best_delta) best_delta = delta, best = x, best_edge = e;
    }
    return std::make_pair(best, best_edge);
  };
  std::vector<int> loop{start};
  std::vector<int> loop_edges;
  std::vector<char> on_loop(n, 0);
  on_loop[start] = 1;
  bool closed = false;
  {
    auto [v, e] = next_cw(start, std::acos(-1.0), -1);
    int prev = start;
    for (std::size_t steps = 0; steps <= edges.size(); ++steps) {
      loop_edges.push_back(e);
      if (v == start) {
        closed = loop.size() >= 3;
        break;
      }
      if (on_loop[v]) break;  // pinched or dangling: not a simple closed outline
      on_loop[v] = 1;
      loop.push_back(v);
      const Vec2 back = P[prev] - P[v];
      auto nx = next_cw(v, std::atan2(back.y(), back.x()), prev);
      prev = v;
      v = nx.first;
      e = nx.second;
    }
  }
  if (!closed) {
    fail(obj + ": open boundary: no closed curve encloses the drawing (outline walk from " +
         fmt_point(P[start]) + " does not return as a simple loop)");
  }
  std::reverse(loop.begin(), loop.end());
  std::vector<Vec2> outline;
  for (const int v : loop) outline.push_back(P[v]);
  if (signed_area(outline) < 0) std::reverse(outline.begin(), outline.end());
  std::vector<char> edge_used(edges.size(), 0);
  for (const int e : loop_edges) edge_used[e] = 1;
  for (int v = 0; v < n; ++v) {
    if (!on_loop[v] && !inside_or_on(outline, P[v], tol)) {
      fail(obj + ": open boundary: no closed curve encloses the drawing (point " + fmt_point(P[v]) +
           " lies outside the outer loop)");
    }
  }

  Layout layout;
  layout.source = obj;
  layout.boundary.push_back(Polyline{outline, true});

  // Chain the remaining edges into polylines, breaking at vertices whose remaining degree != 2.
  std::vector<int> degree(n, 0);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    if (!edge_used[e]) ++degree[edges[e].first], ++degree[edges[e].second];
  }
  auto walk = [&](int from, int e0) {
    Polyline pl;
    pl.points.push_back(P[from]);
    int u = from, e = e0;
    while (true) {
      edge_used[e] = 1;
      const int v = edges[e].first == u ? edges[e].second : edges[e].first;
      if (v == from && degree[v] == 2) {
        pl.closed = true;
        break;
      }
      pl.points.push_back(P[v]);
      if (degree[v] != 2) break;
      int next = -1;
      for (const auto& [x, ee] : adj[v]) {
        (void)x;
        if (!edge_used[ee]) next = ee;
      }
      if (next < 0) break;
      u = v;
      e = next;
    }
    return pl;
  };
  for (int v = 0; v < n; ++v) {
    if (degree[v] == 2 || degree[v] == 0) continue;
    for (const auto& [x, e] : adj[v]) {
      (void)x;
      if (!edge_used[e]) layout.walls.push_back(walk(v, e));
    }
  }
  for (int v = 0; v < n; ++v) {
    for (const auto& [x, e] : adj[v]) {
      (void)x;
      if (!edge_used[e]) layout.walls.push_back(walk(v, e));
    }
  }
  if (!fused_points.empty()) layout.fused_seeds = read_point_file(fused_points);
  if (!hole_points.empty()) layout.hole_seeds = read_point_file(hole_points);
  return layout;
}

// ---- layout JSON -------------------------------------------------------------------------------------

namespace {

using nlohmann::json;

struct JsonReader {
  std::string file;

  [[noreturn]] void bad(const std::string& where, const std::string& rule) const {
    fail(file + ": " + where + ": " + rule);
  }
  const json& key(const json& obj, const std::string& where, const char* k) const {
    auto it = obj.find(k);
    if (it == obj.end()) bad(where.empty() ? std::string("(top level)") : where, std::string("missing key \"") + k + "\"");
    return *it;
  }
  static std::string join(const std::string& where, const std::string& k) {
    return where.empty() ? k : where + "." + k;
  }
  double number(const json& j, const std::string& where) const {
    if (!j.is_number()) bad(where, "not a finite number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) bad(where, "not a finite number");
    return v;
  }
  Vec2 point(const json& j, const std::string& where) const {
    if (!j.is_array() || j.size() != 2) bad(where, "expected a point [x, y]");
    return Vec2(number(j[0], where + "[0]"), number(j[1], where + "[1]"));
  }
  std::vector<Vec2> points(const json& j, const std::string& where, std::size_t min_count) const {
    if (!j.is_array()) bad(where, "expected an array of points");
    std::vector<Vec2> out;
    out.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) out.push_back(point(j[i], where + "[" + std::to_string(i) + "]"));
    if (out.size() < min_count) {
      bad(where, "has " + std::to_string(out.size()) + " points (need at least " + std::to_string(min_count) + ")");
    }
    return out;
  }
};

json point_json(const Vec2& p) { return json::array({p.x(), p.y()}); }
json points_json(const std::vector<Vec2>& pts) {
  json a = json::array();
  for (const Vec2& p : pts) a.push_back(point_json(p));
  return a;
}

}  // namespace

Layout read_layout_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path + ": cannot open file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    std::string msg = e.what();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    fail(path + ": invalid JSON: " + msg);
  }
  JsonReader r{path};
  if (!j.is_object()) r.bad("(top level)", "expected a JSON object");
  const json& format = r.key(j, "", "format");
  if (!format.is_string() || format.get<std::string>() != "inflatable-layout") {
    r.bad("format", "expected \"inflatable-layout\", got " + format.dump());
  }
  const json& version = r.key(j, "", "version");
  if (!version.is_number_integer() || version.get<long>() != 1) {
    r.bad("version", "unsupported version " + version.dump() + " (this program reads version 1)");
  }
  const json& units = r.key(j, "", "units");
  if (!units.is_string() || units.get<std::string>() != "mm") {
    r.bad("units", "unsupported units " + units.dump() + " (only \"mm\")");
  }
  Layout layout;
  layout.source = path;
  const json& boundary = r.key(j, "", "boundary");
  if (!boundary.is_array() || boundary.empty()) r.bad("boundary", "expected a non-empty array of loops");
  for (std::size_t i = 0; i < boundary.size(); ++i) {
    layout.boundary.push_back(Polyline{r.points(boundary[i], "boundary[" + std::to_string(i) + "]", 3), true});
  }
  const json& walls = r.key(j, "", "walls");
  if (!walls.is_array()) r.bad("walls", "expected an array");
  for (std::size_t i = 0; i < walls.size(); ++i) {
    const std::string where = "walls[" + std::to_string(i) + "]";
    if (!walls[i].is_object()) r.bad(where, "expected an object {\"points\": ..., \"closed\": ...}");
    Polyline pl;
    pl.points = r.points(r.key(walls[i], where, "points"), where + ".points", 2);
    const json& c = r.key(walls[i], where, "closed");
    if (!c.is_boolean()) r.bad(where + ".closed", "expected true or false");
    pl.closed = c.get<bool>();
    if (pl.closed && pl.points.size() < 3) r.bad(where + ".points", "a closed wall needs at least 3 points");
    layout.walls.push_back(std::move(pl));
  }
  const json& seeds = r.key(j, "", "seeds");
  if (!seeds.is_object()) r.bad("seeds", "expected an object");
  if (seeds.contains("fused")) layout.fused_seeds = r.points(seeds["fused"], "seeds.fused", 0);
  if (seeds.contains("hole")) layout.hole_seeds = r.points(seeds["hole"], "seeds.hole", 0);
  if (seeds.contains("tube")) layout.tube_seeds = r.points(seeds["tube"], "seeds.tube", 0);
  if (j.contains("spacing_mm")) {
    layout.spacing_mm = r.number(j["spacing_mm"], "spacing_mm");
    if (layout.spacing_mm < 0) r.bad("spacing_mm", "must be >= 0");
  }
  return layout;
}

void write_layout_json(const Layout& layout, std::ostream& out) {
  json j;
  j["format"] = "inflatable-layout";
  j["version"] = 1;
  j["units"] = "mm";
  json b = json::array();
  for (const Polyline& pl : layout.boundary) b.push_back(points_json(pl.points));
  j["boundary"] = b;
  json w = json::array();
  for (const Polyline& pl : layout.walls) w.push_back(json{{"points", points_json(pl.points)}, {"closed", pl.closed}});
  j["walls"] = w;
  j["seeds"] = json{{"fused", points_json(layout.fused_seeds)},
                    {"hole", points_json(layout.hole_seeds)},
                    {"tube", points_json(layout.tube_seeds)}};
  j["spacing_mm"] = layout.spacing_mm;
  out << j.dump(1) << "\n";
  if (!out) throw Error(ErrorKind::Output, "write_layout_json: stream write failed");
}

// ---- sheet OBJ ---------------------------------------------------------------------------------------

SheetMesh read_sheet_obj(const std::string& path) {
  const mesh::ObjData d = mesh::read_obj(path);
  const Index nv = static_cast<Index>(d.vertices.size());
  const Index nf = static_cast<Index>(d.faces.size());
  if (nf == 0) fail(path + ": no faces (a sheet mesh needs triangles in groups wall/tube)");
  double scale = 1.0;
  for (const Vec3& p : d.vertices) scale = std::max(scale, p.head<2>().cwiseAbs().maxCoeff());
  SheetMesh m;
  m.V.resize(nv, 2);
  for (Index v = 0; v < nv; ++v) {
    const Vec3& p = d.vertices[v];
    if (std::abs(p.z()) > 1e-9 * scale) {
      fail(path + ": line " + std::to_string(d.vertex_lines[v]) + ": vertex " + std::to_string(v + 1) +
           " has z = " + std::to_string(p.z()) + " (a sheet mesh lies in the plane z = 0)");
    }
    m.V(v, 0) = p.x();
    m.V(v, 1) = p.y();
  }
  m.F.resize(nf, 3);
  m.fused.assign(static_cast<std::size_t>(nv), 0);
  std::vector<char> used(static_cast<std::size_t>(nv), 0);
  int n_ccw = 0, n_cw = 0, first_ccw = -1, first_cw = -1;
  for (Index f = 0; f < nf; ++f) {
    const auto& face = d.faces[f];
    const std::string where = path + ": line " + std::to_string(d.face_lines[f]) + ": face " + std::to_string(f + 1);
    if (face.size() != 3) fail(where + " has " + std::to_string(face.size()) + " vertices (sheet meshes are triangles)");
    const std::string& g = d.face_groups[f];
    if (g != "wall" && g != "tube") {
      fail(where + " is in group '" + g + "' (sheet faces must be in group 'wall' or 'tube')");
    }
    for (int c = 0; c < 3; ++c) {
      m.F(f, c) = face[c];
      used[face[c]] = 1;
      if (g == "wall") m.fused[face[c]] = 1;
    }
    const Vec2 a = m.V.row(face[0]).transpose(), b = m.V.row(face[1]).transpose(), c = m.V.row(face[2]).transpose();
    const Vec2 e1 = b - a, e2 = c - a;
    const double area2 = e1.x() * e2.y() - e1.y() * e2.x();
    if (!(std::abs(area2) > 1e-14 * std::max(e1.squaredNorm(), e2.squaredNorm())) ||
        face[0] == face[1] || face[1] == face[2] || face[0] == face[2]) {
      fail(where + " has zero area");
    }
    if (area2 > 0) {
      if (n_ccw++ == 0) first_ccw = d.face_lines[f];
    } else {
      if (n_cw++ == 0) first_cw = d.face_lines[f];
    }
  }
  if (n_ccw > 0 && n_cw > 0) {
    fail(path + ": mixed face orientation: " + std::to_string(n_ccw) + " faces counter-clockwise (first on line " +
         std::to_string(first_ccw) + "), " + std::to_string(n_cw) + " clockwise (first on line " +
         std::to_string(first_cw) + ")");
  }
  if (n_cw > 0) {
    for (Index f = 0; f < nf; ++f) std::swap(m.F(f, 1), m.F(f, 2));
  }
  for (Index v = 0; v < nv; ++v) {
    if (!used[v]) {
      fail(path + ": line " + std::to_string(d.vertex_lines[v]) + ": vertex " + std::to_string(v + 1) +
           " is used by no face");
    }
  }
  // Boundary edges: used by exactly one face.
  std::unordered_map<std::uint64_t, int> count;
  count.reserve(static_cast<std::size_t>(3 * nf));
  for (Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) ++count[edge_key(m.F(f, c), m.F(f, (c + 1) % 3))];
  }
  for (Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      const int k = count[edge_key(m.F(f, c), m.F(f, (c + 1) % 3))];
      if (k == 1) m.fused[m.F(f, c)] = m.fused[m.F(f, (c + 1) % 3)] = 1;
      if (k > 2) {
        fail(path + ": line " + std::to_string(d.face_lines[f]) + ": face " + std::to_string(f + 1) +
             " has an edge shared by " + std::to_string(k) + " faces (non-manifold)");
      }
    }
  }
  for (const auto& l : d.lines) {
    for (const int v : l) m.fused[v] = 1;
  }
  return m;
}

namespace {
// The faces of a sheet OBJ: group `wall`, then group `tube`, 1-based indices.
void write_faces_by_group(const SheetMesh& m, TextWriter& w) {
  for (const bool wall : {true, false}) {
    w << (wall ? "g wall\n" : "g tube\n");
    for (Index f = 0; f < m.num_faces(); ++f)
      if (m.is_wall_face(f) == wall) w << "f " << m.F(f, 0) + 1 << ' ' << m.F(f, 1) + 1 << ' ' << m.F(f, 2) + 1 << '\n';
  }
}
}  // namespace

void write_sheet_positions_obj(const MatX3& P, const SheetMesh& m, const std::string& header, std::ostream& out) {
  TextWriter w(out);
  w << "# " << header << "\n# units: mm\n";
  for (Index v = 0; v < P.rows(); ++v) w << "v " << P(v, 0) << ' ' << P(v, 1) << ' ' << P(v, 2) << '\n';
  write_faces_by_group(m, w);
}

void write_sheet_obj(const SheetMesh& m, std::ostream& out) {
  const Index nv = m.num_vertices(), nf = m.num_faces();
  TextWriter w(out);
  for (Index v = 0; v < nv; ++v) w << "v " << m.V(v, 0) << ' ' << m.V(v, 1) << " 0\n";
  write_faces_by_group(m, w);
  std::vector<char> covered(static_cast<std::size_t>(nv), 0);
  for (Index f = 0; f < nf; ++f)
    if (m.is_wall_face(f)) covered[m.F(f, 0)] = covered[m.F(f, 1)] = covered[m.F(f, 2)] = 1;
  // Edge -> (number of faces, number of tube faces).
  std::unordered_map<std::uint64_t, std::pair<int, int>> info;
  info.reserve(static_cast<std::size_t>(3 * nf));
  std::vector<std::pair<int, int>> order;
  for (Index f = 0; f < nf; ++f) {
    const bool tube = !m.is_wall_face(f);
    for (int c = 0; c < 3; ++c) {
      const int a = m.F(f, c), b = m.F(f, (c + 1) % 3);
      auto [it, fresh] = info.emplace(edge_key(a, b), std::make_pair(0, 0));
      if (fresh) order.emplace_back(std::min(a, b), std::max(a, b));
      ++it->second.first;
      if (tube) ++it->second.second;
    }
  }
  for (const auto& [a, b] : order) {
    const auto& [k, kt] = info[edge_key(a, b)];
    if (k == 1) covered[a] = covered[b] = 1;
  }
  for (const auto& [a, b] : order) {
    const auto& [k, kt] = info[edge_key(a, b)];
    if (k == 2 && kt == 2 && m.fused[a] && m.fused[b]) {
      w << "l " << a + 1 << ' ' << b + 1 << '\n';
      covered[a] = covered[b] = 1;
    }
  }
  for (Index v = 0; v < nv; ++v) {
    if (m.fused[v] && !covered[v]) w << "l " << v + 1 << ' ' << v + 1 << '\n';
  }
  w.flush();
  if (!out) throw Error(ErrorKind::Output, "write_sheet_obj: stream write failed");
}

}  // namespace inflatable::sheet
