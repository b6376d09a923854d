// Point location in a planar triangle mesh: a uniform bucket grid over the triangles' bounding boxes.
// locate(p) returns the triangle containing p with its barycentric coordinates; points outside the mesh
// (e.g. on a boundary edge up to round-off) get the nearest triangle, with the barycentric coordinates of
// the closest point of that triangle (clamped, summing to 1) and its distance. A non-finite p (or an
// empty mesh) gives face -1.
#pragma once
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::geometry {

struct Location {
  Index face = -1;
  Vec3 bary = Vec3::Zero();
  double distance = 0;  // 0 when p lies inside (or on) the face
};

class TriangleLocator {
 public:
  TriangleLocator(const MatX2& V, const MatX3i& F);
  Location locate(const Vec2& p) const;

 private:
  Location closest_in_face(Index f, const Vec2& p) const;
  const MatX2& V_;
  const MatX3i& F_;
  Vec2 lo_ = Vec2::Zero();
  double h_ = 1;
  long nx_ = 1, ny_ = 1;
  std::vector<Index> start_, items_;  // CSR buckets
};

}  // namespace inflatable::geometry
