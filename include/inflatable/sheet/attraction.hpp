// Target attraction ("fictitious force", ALGORITHMS.md 1.6) for one vertex:
//   E = weight/2 ||x - target||^2,  grad = weight (x - target),  hess = weight I.
// x, target in mm; weight = fitting weight * vertex area (computed by the caller; N/mm^3 so that E is in N mm).
// The target (closest point) is treated as fixed here; the caller adds any dP/dx sensitivity term.
// Does not throw; no heap allocation.
#pragma once
#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

double attraction_vertex(const Vec3& x, const Vec3& target, double weight, Vec3* grad, Mat3* hess);

}  // namespace inflatable::sheet
