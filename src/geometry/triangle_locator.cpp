#include "inflatable/geometry/triangle_locator.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace inflatable::geometry {

namespace {

Vec2 closest_on_segment(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 d = b - a;
  const double L2 = d.squaredNorm();
  const double t = L2 > 0 ? std::clamp((p - a).dot(d) / L2, 0.0, 1.0) : 0.0;
  return a + t * d;
}

}  // namespace

TriangleLocator::TriangleLocator(const MatX2& V, const MatX3i& F) : V_(V), F_(F) {
  Eigen::AlignedBox2d box;
  double sum = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      box.extend(Vec2(V.row(F(f, k))));
      sum += (V.row(F(f, k)) - V.row(F(f, (k + 1) % 3))).norm();
    }
  }
  if (F.rows() == 0) return;
  lo_ = box.min();
  h_ = std::max(2.0 * sum / (3.0 * static_cast<double>(F.rows())), 1e-12 * (1 + box.diagonal().norm()));
  nx_ = static_cast<long>(box.sizes().x() / h_) + 1;
  ny_ = static_cast<long>(box.sizes().y() / h_) + 1;
  std::vector<Index> count(static_cast<std::size_t>(nx_ * ny_) + 1, 0);
  auto cells = [&](Index f, long& x0, long& x1, long& y0, long& y1) {
    Eigen::AlignedBox2d b;
    for (int k = 0; k < 3; ++k) b.extend(Vec2(V.row(F(f, k))));
    x0 = std::clamp(static_cast<long>((b.min().x() - lo_.x()) / h_), 0L, nx_ - 1);
    x1 = std::clamp(static_cast<long>((b.max().x() - lo_.x()) / h_), 0L, nx_ - 1);
    y0 = std::clamp(static_cast<long>((b.min().y() - lo_.y()) / h_), 0L, ny_ - 1);
    y1 = std::clamp(static_cast<long>((b.max().y() - lo_.y()) / h_), 0L, ny_ - 1);
  };
  for (Index f = 0; f < F.rows(); ++f) {
    long x0, x1, y0, y1;
    cells(f, x0, x1, y0, y1);
    for (long y = y0; y <= y1; ++y)
      for (long x = x0; x <= x1; ++x) ++count[static_cast<std::size_t>(y * nx_ + x) + 1];
  }
  start_.assign(count.size(), 0);
  for (std::size_t i = 1; i < count.size(); ++i) start_[i] = start_[i - 1] + count[i];
  items_.resize(static_cast<std::size_t>(start_.back()));
  std::vector<Index> fill(start_.begin(), start_.end() - 1);
  for (Index f = 0; f < F.rows(); ++f) {
    long x0, x1, y0, y1;
    cells(f, x0, x1, y0, y1);
    for (long y = y0; y <= y1; ++y)
      for (long x = x0; x <= x1; ++x) items_[static_cast<std::size_t>(fill[static_cast<std::size_t>(y * nx_ + x)]++)] = f;
  }
}

Location TriangleLocator::closest_in_face(Index f, const Vec2& p) const {
  const Vec2 a = V_.row(F_(f, 0)), b = V_.row(F_(f, 1)), c = V_.row(F_(f, 2));
  const double den = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
  Location L;
  L.face = f;
  if (den != 0) {
    const double l1 = ((p - a).x() * (c - a).y() - (p - a).y() * (c - a).x()) / den;
    const double l2 = ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / den;
    const double l0 = 1 - l1 - l2;
    if (l0 >= 0 && l1 >= 0 && l2 >= 0) {
      L.bary = Vec3(l0, l1, l2);
      return L;
    }
  }
  // Outside: the closest point on the three edges.
  const Vec2 q[3] = {closest_on_segment(p, a, b), closest_on_segment(p, b, c), closest_on_segment(p, c, a)};
  int best = 0;
  for (int k = 1; k < 3; ++k) {
    if ((q[k] - p).squaredNorm() < (q[best] - p).squaredNorm()) best = k;
  }
  const Vec2 s = best == 0 ? b - a : best == 1 ? c - b : a - c;
  const Vec2 o = best == 0 ? a : best == 1 ? b : c;
  const double t = s.squaredNorm() > 0 ? std::clamp((q[best] - o).dot(s) / s.squaredNorm(), 0.0, 1.0) : 0.0;
  Vec3 bary = Vec3::Zero();
  bary[best] = 1 - t;
  bary[(best + 1) % 3] = t;
  L.bary = bary;
  L.distance = (q[best] - p).norm();
  return L;
}

Location TriangleLocator::locate(const Vec2& p) const {
  Location best;
  best.distance = std::numeric_limits<double>::infinity();
  if (F_.rows() == 0) return best;
  if (!p.allFinite()) return best;
  const long cx = static_cast<long>(std::clamp(std::floor((p.x() - lo_.x()) / h_), -1e9, 1e9));
  const long cy = static_cast<long>(std::clamp(std::floor((p.y() - lo_.y()) / h_), -1e9, 1e9));
  // Rings around p's cell until every grid cell was visited (p may lie outside the grid).
  const long out_x = std::max({0L, -cx, cx - (nx_ - 1)}), out_y = std::max({0L, -cy, cy - (ny_ - 1)});
  const long reach = std::max(nx_, ny_) + std::max(out_x, out_y);
  auto visit = [&](long x, long y) {  // one cell; true when p was found inside a face
    if (x < 0 || x >= nx_ || y < 0 || y >= ny_) return false;
    const std::size_t cell = static_cast<std::size_t>(y * nx_ + x);
    for (Index i = start_[cell]; i < start_[cell + 1]; ++i) {
      const Location L = closest_in_face(items_[static_cast<std::size_t>(i)], p);
      if (L.distance < best.distance || (L.distance == best.distance && L.face < best.face)) best = L;
      if (best.distance == 0) return true;
    }
    return false;
  };
  // Rings r of cells around (cx, cy) (only their cells inside the grid); stop once a ring lies farther
  // than the best distance so far.
  for (long r = std::max(out_x, out_y); r <= reach; ++r) {  // nearer rings hold no grid cell
    if (r > 0 && best.face >= 0 && (static_cast<double>(r) - 1.0) * h_ > best.distance) break;
    if (r == 0) {
      if (visit(cx, cy)) return best;
      continue;
    }
    const long x0 = std::max(cx - r, 0L), x1 = std::min(cx + r, nx_ - 1);
    const long y0 = std::max(cy - r + 1, 0L), y1 = std::min(cy + r - 1, ny_ - 1);
    for (const long y : {cy - r, cy + r}) {
      if (y < 0 || y >= ny_) continue;
      for (long x = x0; x <= x1; ++x) {
        if (visit(x, y)) return best;
      }
    }
    for (const long x : {cx - r, cx + r}) {
      if (x < 0 || x >= nx_) continue;
      for (long y = y0; y <= y1; ++y) {
        if (visit(x, y)) return best;
      }
    }
  }
  return best;
}

}  // namespace inflatable::geometry
