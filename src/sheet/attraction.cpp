// Target attraction of one vertex (see attraction.hpp).
#include "inflatable/sheet/attraction.hpp"

namespace inflatable::sheet {

double attraction_vertex(const Vec3& x, const Vec3& target, double weight, Vec3* grad, Mat3* hess) {
  const Vec3 d = x - target;
  if (grad) *grad = weight * d;
  if (hess) *hess = weight * Mat3::Identity();
  return 0.5 * weight * d.squaredNorm();
}

}  // namespace inflatable::sheet
