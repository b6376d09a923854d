// Deployed position of a rest-plane point: barycentric interpolation in the sheet triangle containing it
// (the one with the largest smallest barycentric coordinate, so points on edges are found too).
#pragma once
#include <algorithm>

#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::testing {

inline Vec3 deployed_point(const sheet::SheetMesh& m, const MatX3& P, const Vec2& p) {
  Index best = 0;
  double best_min = -1e300;
  Vec3 bary = Vec3::Zero();
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Vec2 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const double den = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    const double l1 = ((p - a).x() * (c - a).y() - (p - a).y() * (c - a).x()) / den;
    const double l2 = ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / den;
    const double mn = std::min({1 - l1 - l2, l1, l2});
    if (mn > best_min) {
      best_min = mn;
      best = f;
      bary = Vec3(1 - l1 - l2, l1, l2);
    }
  }
  return bary[0] * P.row(m.F(best, 0)).transpose() + bary[1] * P.row(m.F(best, 1)).transpose() +
         bary[2] * P.row(m.F(best, 2)).transpose();
}

}  // namespace inflatable::testing
