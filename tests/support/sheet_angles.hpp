// Triangle angles of a flat sheet mesh, for the mesher, trace and simulate tests.
#pragma once
#include <algorithm>
#include <cmath>

#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::testing {

// Smallest corner angle of face f (degrees), by the same atan2 formula as trace's sheet checks.
inline double min_angle_deg(const sheet::SheetMesh& m, Index f) {
  double best = 180;
  for (int k = 0; k < 3; ++k) {
    const Vec2 a = m.V.row(m.F(f, k)), b = m.V.row(m.F(f, (k + 1) % 3)), c = m.V.row(m.F(f, (k + 2) % 3));
    const Vec2 u = b - a, v = c - a;
    best = std::min(best, std::atan2(std::abs(u.x() * v.y() - u.y() * v.x()), u.dot(v)) * 180 / M_PI);
  }
  return best;
}

// Smallest corner angle over the wall faces (180 when there are none).
inline double min_wall_angle_deg(const sheet::SheetMesh& m) {
  double best = 180;
  for (Index f = 0; f < m.num_faces(); ++f)
    if (m.is_wall_face(f)) best = std::min(best, min_angle_deg(m, f));
  return best;
}

}  // namespace inflatable::testing
