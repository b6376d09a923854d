#include "inflatable/mesh/mesh_validation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <Eigen/Geometry>

#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_topology.hpp"

namespace inflatable::mesh {
namespace {

std::string str(long long v) { return std::to_string(v); }

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Bounding box of the vertices referenced by F (zero box if none).
void referenced_bbox(const TriMesh& m, Vec3& lo, Vec3& hi) {
  lo = Vec3::Constant(HUGE_VAL);
  hi = Vec3::Constant(-HUGE_VAL);
  for (Index i = 0; i < m.F.size(); ++i) {
    const Vec3 p = m.V.row(m.F.data()[i]).transpose();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (m.F.size() == 0) lo = hi = Vec3::Zero();
}

double face_area(const TriMesh& m, Index f) {
  const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return 0.5 * (b - a).cross(c - a).norm();
}

// Corner k of face f such that the face traverses edge e from corner k to corner k+1.
int corner_of(const MeshEdges& E, int f, int e) {
  for (int k = 0; k < 3; ++k)
    if (E.face_edges[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] == e) return k;
  return -1;
}

}  // namespace

void validate_target_surface(const TriMesh& m, const std::string& path) {
  auto fail = [&](const std::string& msg) { throw Error(ErrorKind::Input, path + ": " + msg); };
  const Index nv = m.V.rows(), nf = m.F.rows();
  if (nf == 0) fail("mesh has no faces");
  for (Index v = 0; v < nv; ++v)
    if (!m.V.row(v).allFinite())
      fail("vertex " + str(v) + " has a non-finite coordinate (" + num(m.V(v, 0)) + ", " + num(m.V(v, 1)) + ", " +
           num(m.V(v, 2)) + ")");
  for (Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) < 0 || m.F(f, k) >= nv)
        fail("face " + str(f) + ": vertex index " + str(m.F(f, k)) + " out of range (mesh has " + str(nv) + " vertices)");
  auto corners = [&](Index f) {
    return "(" + str(m.F(f, 0)) + ", " + str(m.F(f, 1)) + ", " + str(m.F(f, 2)) + ")";
  };
  for (Index f = 0; f < nf; ++f) {
    const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
    if (a == b || a == c || b == c) fail("face " + str(f) + " repeats vertex " + str(a == b || a == c ? a : b) + " " + corners(f));
  }
  Vec3 lo, hi;
  referenced_bbox(m, lo, hi);
  const double min_area = 1e-12 * (hi - lo).squaredNorm();
  for (Index f = 0; f < nf; ++f)
    if (face_area(m, f) <= min_area) fail("face " + str(f) + " has zero area");
  std::map<std::array<int, 3>, Index> seen;
  for (Index f = 0; f < nf; ++f) {
    std::array<int, 3> key = {m.F(f, 0), m.F(f, 1), m.F(f, 2)};
    std::sort(key.begin(), key.end());
    const auto [it, inserted] = seen.emplace(key, f);
    if (!inserted)
      fail("faces " + str(it->second) + " and " + str(f) + " are duplicates (vertices " + str(key[0]) + ", " +
           str(key[1]) + ", " + str(key[2]) + ")");
  }
  const MeshEdges E = mesh_edges(m.F);
  for (std::size_t e = 0; e < E.vertices.size(); ++e) {
    const auto& fs = E.faces[e];
    if (fs.size() <= 2) continue;
    std::string list;
    for (std::size_t i = 0; i < fs.size(); ++i) list += (i ? ", " : "") + str(fs[i]);
    fail("non-manifold edge (" + str(E.vertices[e][0]) + ", " + str(E.vertices[e][1]) + ") is shared by " +
         str(static_cast<long long>(fs.size())) + " faces (" + list + ")");
  }
  const std::vector<int> fans = vertex_fan_counts(m.F, nv);
  for (Index v = 0; v < nv; ++v)
    if (fans[static_cast<std::size_t>(v)] > 1)
      fail("non-manifold vertex " + str(v) + ": its faces form " + str(fans[static_cast<std::size_t>(v)]) +
           " fans that meet only at the vertex");
  for (std::size_t e = 0; e < E.vertices.size(); ++e) {
    const auto& fs = E.faces[e];
    if (fs.size() != 2) continue;
    const int k0 = corner_of(E, fs[0], static_cast<int>(e)), k1 = corner_of(E, fs[1], static_cast<int>(e));
    if (m.F(fs[0], k0) == m.F(fs[1], k1))
      fail("faces " + str(fs[0]) + " and " + str(fs[1]) + " are inconsistently oriented (both traverse edge " +
           str(m.F(fs[0], k0)) + " -> " + str(m.F(fs[0], (k0 + 1) % 3)) + ")");
  }
  const FaceComponents comps = connected_components(m.F);
  if (comps.count > 1) fail(str(comps.count) + " connected components; flatten needs one piece");
  const int loops = static_cast<int>(boundary_loops(m.F, E).size());
  if (loops == 0) fail("closed surface; cut it open first");
  const int g = genus(euler_characteristic(m.F, E), loops, 1);
  if (g > 0) fail("genus " + str(g) + "; cut it open first");
}

SurfaceReport surface_report(const TriMesh& m) {
  SurfaceReport r;
  r.num_vertices = m.V.rows();
  r.num_faces = m.F.rows();
  if (m.F.size() > 0 && (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.V.rows()))
    throw_internal("surface_report: face vertex index out of range");
  const MeshEdges E = mesh_edges(m.F);
  r.unreferenced_vertices = r.num_vertices - count_referenced_vertices(m.F);
  r.num_edges = E.size();
  for (Index e = 0; e < E.size(); ++e) r.boundary_edges += E.is_boundary(e);
  r.boundary_loops = static_cast<int>(boundary_loops(m.F, E).size());
  r.components = connected_components(m.F).count;
  r.euler = euler_characteristic(m.F, E);
  r.genus = genus(r.euler, r.boundary_loops, r.components);
  for (Index f = 0; f < m.F.rows(); ++f) r.area += face_area(m, f);
  referenced_bbox(m, r.bbox_min, r.bbox_max);
  return r;
}

std::string describe(const SurfaceReport& r) {
  const Vec3 d = r.bbox_max - r.bbox_min;
  std::ostringstream os;
  os << r.num_vertices << " vertices";
  if (r.unreferenced_vertices > 0) os << " (" << r.unreferenced_vertices << " unreferenced)";
  os << ", " << r.num_faces << " faces, " << r.num_edges << " edges, " << r.boundary_loops << " boundary loop"
     << (r.boundary_loops == 1 ? "" : "s") << " (" << r.boundary_edges << " edges), " << r.components << " component"
     << (r.components == 1 ? "" : "s") << ", euler " << r.euler << ", genus " << r.genus << ", area " << num(r.area)
     << ", bbox " << num(d.x()) << " x " << num(d.y()) << " x " << num(d.z());
  return os.str();
}

}  // namespace inflatable::mesh
