#include "inflatable/mesh/subdivision.hpp"

#include <cmath>
#include <string>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/mesh/mesh_topology.hpp"

namespace inflatable::mesh {
namespace {

constexpr double kPi = 3.14159265358979323846;

double loop_beta(int n) {
  const double c = 0.375 + 0.25 * std::cos(2.0 * kPi / n);
  return (0.625 - c * c) / n;
}

TriMesh subdivide_once(const TriMesh& m) {
  const MeshEdges E = mesh_edges(m.F);
  const Index nv = m.V.rows(), ne = E.size();
  TriMesh out;
  out.V.resize(nv + ne, 3);

  // Neighbour sums and counts: all neighbours, and boundary neighbours.
  MatX3 sum = MatX3::Zero(nv, 3), bsum = MatX3::Zero(nv, 3);
  std::vector<int> valence(static_cast<std::size_t>(nv), 0), bcount(static_cast<std::size_t>(nv), 0);
  for (Index e = 0; e < ne; ++e) {
    const auto& fs = E.faces[static_cast<std::size_t>(e)];
    const int a = E.vertices[static_cast<std::size_t>(e)][0], b = E.vertices[static_cast<std::size_t>(e)][1];
    if (fs.size() > 2)
      throw Error(ErrorKind::Input, "loop_subdivide: non-manifold edge (" + std::to_string(a) + ", " + std::to_string(b) +
                                        ") is shared by " + std::to_string(fs.size()) + " faces");
    sum.row(a) += m.V.row(b);
    sum.row(b) += m.V.row(a);
    ++valence[static_cast<std::size_t>(a)];
    ++valence[static_cast<std::size_t>(b)];
    if (fs.size() == 1) {
      bsum.row(a) += m.V.row(b);
      bsum.row(b) += m.V.row(a);
      ++bcount[static_cast<std::size_t>(a)];
      ++bcount[static_cast<std::size_t>(b)];
      out.V.row(nv + e) = 0.5 * (m.V.row(a) + m.V.row(b));
    } else {
      // Opposite corners: the vertex of each face that is neither a nor b.
      Vec3 opp = Vec3::Zero();
      for (const int f : fs)
        for (int k = 0; k < 3; ++k)
          if (m.F(f, k) != a && m.F(f, k) != b) opp += m.V.row(m.F(f, k)).transpose();
      out.V.row(nv + e) = 0.375 * (m.V.row(a) + m.V.row(b)) + 0.125 * opp.transpose();
    }
  }
  for (Index v = 0; v < nv; ++v) {
    const int n = valence[static_cast<std::size_t>(v)], nb = bcount[static_cast<std::size_t>(v)];
    if (nb == 2)
      out.V.row(v) = 0.75 * m.V.row(v) + 0.125 * bsum.row(v);
    else if (nb == 0 && n > 0)
      out.V.row(v) = (1.0 - n * loop_beta(n)) * m.V.row(v) + loop_beta(n) * sum.row(v);
    else
      out.V.row(v) = m.V.row(v);  // unreferenced, or a non-manifold boundary vertex
  }

  out.F.resize(4 * m.F.rows(), 3);
  for (Index f = 0; f < m.F.rows(); ++f) {
    const auto& fe = E.face_edges[static_cast<std::size_t>(f)];
    const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
    const int ab = static_cast<int>(nv) + fe[0], bc = static_cast<int>(nv) + fe[1], ca = static_cast<int>(nv) + fe[2];
    out.F.row(4 * f + 0) << a, ab, ca;
    out.F.row(4 * f + 1) << ab, b, bc;
    out.F.row(4 * f + 2) << ca, bc, c;
    out.F.row(4 * f + 3) << ab, bc, ca;
  }
  return out;
}

}  // namespace

TriMesh loop_subdivide(const TriMesh& mesh, int levels) {
  if (levels < 0) throw_config("loop_subdivide: levels must be >= 0 (got " + std::to_string(levels) + ")");
  TriMesh m = mesh;
  for (int l = 0; l < levels; ++l) m = subdivide_once(m);
  return m;
}

}  // namespace inflatable::mesh
