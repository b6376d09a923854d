// CGAL is included only in this translation unit (slow to compile).
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "inflatable/core/error.hpp"
#include "inflatable/sheet/mesher.hpp"

namespace inflatable::sheet {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_2;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<int, K>;  // info: 1 = fused (after labelling)
using Fb0 = CGAL::Triangulation_face_base_with_info_2<int, K>;   // info: region id (-1 = none)
using Fb1 = CGAL::Constrained_triangulation_face_base_2<K, Fb0>;
using Fb = CGAL::Delaunay_mesh_face_base_2<K, Fb1>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;
using FaceH = CDT::Face_handle;
using VertexH = CDT::Vertex_handle;

// Refinement criteria: squared sine of the smallest angle >= B (B = sin^2(min angle)) and area <= A.
// Quality = (squared min sine, area / A) as in CGAL's size criteria (size() > 1: imperatively bad).
class AreaAngleCriteria : public CGAL::Delaunay_mesh_size_criteria_2<CDT> {
 public:
  using Base = CGAL::Delaunay_mesh_size_criteria_2<CDT>;
  using Quality = Base::Quality;
  AreaAngleCriteria(double sin2_bound, double area_bound)
      : Base(sin2_bound, 0.0), sin2_(sin2_bound), area_(area_bound) {}

  class Is_bad {
   public:
    Is_bad(double sin2, double area) : sin2_(sin2), area_(area) {}
    CGAL::Mesh_2::Face_badness operator()(const Quality q) const {
      if (q.size() > 1) return CGAL::Mesh_2::IMPERATIVELY_BAD;
      if (q.sine() < sin2_) return CGAL::Mesh_2::BAD;
      return CGAL::Mesh_2::NOT_BAD;
    }
    CGAL::Mesh_2::Face_badness operator()(const FaceH& fh, Quality& q) const {
      const Point& pa = fh->vertex(0)->point();
      const Point& pb = fh->vertex(1)->point();
      const Point& pc = fh->vertex(2)->point();
      const double a = CGAL::squared_distance(pb, pc), b = CGAL::squared_distance(pc, pa),
                   c = CGAL::squared_distance(pa, pb);
      const double area = 0.5 * std::abs((pb.x() - pa.x()) * (pc.y() - pa.y()) - (pb.y() - pa.y()) * (pc.x() - pa.x()));
      // The smallest angle is opposite the shortest edge: sin = 2 area / (product of the two others).
      double prod;
      if (a <= b && a <= c) {
        prod = b * c;
      } else if (b <= a && b <= c) {
        prod = a * c;
      } else {
        prod = a * b;
      }
      q.first = prod > 0 ? 4.0 * area * area / prod : 0.0;
      q.second = area_ > 0 ? area / area_ : 0.0;
      return operator()(q);
    }

   private:
    double sin2_, area_;
  };
  Is_bad is_bad_object() const { return Is_bad(sin2_, area_); }

 private:
  double sin2_, area_;
};

using Mesher = CGAL::Delaunay_mesher_2<CDT, AreaAngleCriteria>;

enum class Kind { Outside, Hole, Wall, Tube };

struct Region {
  Kind kind = Kind::Tube;
  bool seeded = false;     // holds a seed (fused/hole/tube)
  Vec2 rep{0, 0};          // a point well inside the region (centroid of its largest triangle)
  double rep_area = -1;
};

std::string fmt_point(const Vec2& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.6g, %.6g)", p.x(), p.y());
  return buf;
}

std::string src_name(const Layout& layout) { return layout.source.empty() ? std::string("LAYOUT") : layout.source; }

bool point_in_polygon(const std::vector<Vec2>& poly, const Vec2& p) {
  bool in = false;
  for (std::size_t i = 0, n = poly.size(), j = n - 1; i < n; j = i++) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
      if (p.x() < x) in = !in;
    }
  }
  return in;
}

struct Curve {
  std::string name;
  const Polyline* pl;
};

std::vector<Curve> all_curves(const Layout& layout) {
  std::vector<Curve> c;
  for (std::size_t i = 0; i < layout.boundary.size(); ++i) c.push_back({"boundary[" + std::to_string(i) + "]", &layout.boundary[i]});
  for (std::size_t i = 0; i < layout.walls.size(); ++i) c.push_back({"walls[" + std::to_string(i) + "]", &layout.walls[i]});
  return c;
}

struct Segment {
  int curve;
  int index;  // segment index within the curve
  Vec2 a, b;
};

std::vector<Segment> all_segments(const std::vector<Curve>& curves) {
  std::vector<Segment> segs;
  for (std::size_t c = 0; c < curves.size(); ++c) {
    const auto& pts = curves[c].pl->points;
    const std::size_t n = pts.size();
    const std::size_t m = curves[c].pl->closed ? n : (n > 0 ? n - 1 : 0);
    for (std::size_t i = 0; i < m; ++i) {
      const Vec2& a = pts[i];
      const Vec2& b = pts[(i + 1) % n];
      if (a == b) continue;
      segs.push_back({static_cast<int>(c), static_cast<int>(i), a, b});
    }
  }
  return segs;
}

// Two segments of the same curve that are neighbours in the curve (share a polyline vertex).
bool adjacent_in_curve(const Segment& s, const Segment& t, const std::vector<Curve>& curves) {
  if (s.curve != t.curve) return false;
  const int d = std::abs(s.index - t.index);
  if (d <= 1) return true;
  const Polyline& pl = *curves[s.curve].pl;
  return pl.closed && d == static_cast<int>(pl.points.size()) - 1;
}

}  // namespace

void validate_layout(const Layout& layout) {
  const std::string src = src_name(layout);
  if (layout.boundary.empty()) throw_input(src + ": layout has no boundary (sheet outline)");
  const std::vector<Curve> curves = all_curves(layout);
  for (const Curve& c : curves) {
    for (std::size_t i = 0; i < c.pl->points.size(); ++i) {
      if (!c.pl->points[i].allFinite()) throw_input(src + ": " + c.name + ".points[" + std::to_string(i) + "]: not a finite number");
    }
  }
  for (std::size_t i = 0; i < layout.boundary.size(); ++i) {
    if (!layout.boundary[i].closed) throw_input(src + ": boundary[" + std::to_string(i) + "]: open boundary (boundary loops must be closed)");
    if (layout.boundary[i].points.size() < 3) throw_input(src + ": boundary[" + std::to_string(i) + "]: a boundary loop needs at least 3 points");
  }
  for (const Curve& c : curves) {
    if (c.pl->points.size() < 2) throw_input(src + ": " + c.name + ": a curve needs at least 2 points");
  }

  // Crossings: uniform grid over the segments' bounding boxes.
  const std::vector<Segment> segs = all_segments(curves);
  Eigen::AlignedBox2d box;
  double total_len = 0;
  for (const Segment& s : segs) {
    box.extend(s.a);
    box.extend(s.b);
    total_len += (s.b - s.a).norm();
  }
  if (!segs.empty()) {
    const double diag = box.diagonal().norm();
    const double h = std::max(total_len / static_cast<double>(segs.size()), diag / 4096.0);
    const long nx = static_cast<long>(box.sizes().x() / h) + 1, ny = static_cast<long>(box.sizes().y() / h) + 1;
    std::unordered_map<long long, std::vector<int>> grid;
    grid.reserve(segs.size() * 2);
    auto cell_of = [&](const Vec2& p) {
      const long ix = std::clamp(static_cast<long>((p.x() - box.min().x()) / h), 0L, nx - 1);
      const long iy = std::clamp(static_cast<long>((p.y() - box.min().y()) / h), 0L, ny - 1);
      return std::make_pair(ix, iy);
    };
    for (std::size_t k = 0; k < segs.size(); ++k) {
      const Segment& s = segs[k];
      const int pieces = static_cast<int>((s.b - s.a).norm() / h) + 1;
      long long last = -1;
      for (int p = 0; p < pieces; ++p) {
        const Vec2 u = s.a + (s.b - s.a) * (static_cast<double>(p) / pieces);
        const Vec2 w = s.a + (s.b - s.a) * (static_cast<double>(p + 1) / pieces);
        const auto c0 = cell_of(u.cwiseMin(w)), c1 = cell_of(u.cwiseMax(w));
        for (long ix = std::max(0L, c0.first - 1); ix <= std::min(nx - 1, c1.first + 1); ++ix) {
          for (long iy = std::max(0L, c0.second - 1); iy <= std::min(ny - 1, c1.second + 1); ++iy) {
            const long long key = static_cast<long long>(ix) * ny + iy;
            auto& cell = grid[key];
            if (cell.empty() || cell.back() != static_cast<int>(k)) cell.push_back(static_cast<int>(k));
            last = key;
          }
        }
      }
      (void)last;
    }
    auto orient = [](const Vec2& p, const Vec2& q, const Vec2& r) {
      return static_cast<int>(CGAL::orientation(Point(p.x(), p.y()), Point(q.x(), q.y()), Point(r.x(), r.y())));
    };
    for (const auto& [key, cell] : grid) {
      (void)key;
      for (std::size_t i = 0; i < cell.size(); ++i) {
        for (std::size_t j = i + 1; j < cell.size(); ++j) {
          const Segment& s = segs[cell[i]];
          const Segment& t = segs[cell[j]];
          if (adjacent_in_curve(s, t, curves)) continue;
          const int o1 = orient(s.a, s.b, t.a), o2 = orient(s.a, s.b, t.b);
          const int o3 = orient(t.a, t.b, s.a), o4 = orient(t.a, t.b, s.b);
          bool bad = false;
          Vec2 where;
          if (o1 * o2 < 0 && o3 * o4 < 0) {
            bad = true;
            const Vec2 r = s.b - s.a, q = t.b - t.a;
            const double den = r.x() * q.y() - r.y() * q.x();
            const Vec2 d = t.a - s.a;
            const double lambda = den != 0 ? (d.x() * q.y() - d.y() * q.x()) / den : 0.5;
            where = s.a + lambda * r;
          } else if (o1 == 0 && o2 == 0) {
            // Collinear: overlap of positive length?
            const Vec2 dir = (s.b - s.a).normalized();
            double s0 = 0, s1 = (s.b - s.a).dot(dir);
            double t0 = (t.a - s.a).dot(dir), t1 = (t.b - s.a).dot(dir);
            if (t0 > t1) std::swap(t0, t1);
            const double lo = std::max(s0, t0), hi = std::min(s1, t1);
            if (hi > lo) {
              bad = true;
              where = s.a + 0.5 * (lo + hi) * dir;
            }
          }
          if (bad) {
            const std::string what = s.curve == t.curve ? curves[s.curve].name + " intersects itself"
                                                        : curves[s.curve].name + " and " + curves[t.curve].name + " cross";
            throw_input(src + ": " + what + " near " + fmt_point(where) + " (curves may only touch at points)");
          }
        }
      }
    }
  }

  // Seeds.
  const auto& outline = layout.boundary[0].points;
  auto check_seeds = [&](const std::vector<Vec2>& seeds, const char* kind, bool allow_in_hole_loop) {
    for (std::size_t i = 0; i < seeds.size(); ++i) {
      const std::string name = std::string(kind) + " seed " + std::to_string(i) + " at " + fmt_point(seeds[i]);
      if (!seeds[i].allFinite()) throw_input(src + ": " + std::string(kind) + " seed " + std::to_string(i) + ": not a finite number");
      if (!point_in_polygon(outline, seeds[i])) throw_input(src + ": " + name + " lies outside the sheet outline");
      if (!allow_in_hole_loop) {
        for (std::size_t b = 1; b < layout.boundary.size(); ++b) {
          if (point_in_polygon(layout.boundary[b].points, seeds[i])) {
            throw_input(src + ": " + name + " lies in the hole bounded by boundary[" + std::to_string(b) + "]");
          }
        }
      }
    }
  };
  check_seeds(layout.fused_seeds, "fused", false);
  check_seeds(layout.hole_seeds, "hole", true);
  check_seeds(layout.tube_seeds, "tube", false);
}

namespace {

// Labels the finite faces of `cdt` with region ids (face->info()) by flooding across unconstrained
// edges, and classifies each region from the layout outline, boundary hole loops and seeds.
std::vector<Region> classify_regions(CDT& cdt, const Layout& layout, bool check_conflicts) {
  const std::string src = src_name(layout);
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::vector<Region> regions;
  std::vector<FaceH> stack;
  // Region 0: everything connected to the unbounded face without crossing a curve. (Deciding this by
  // connectivity rather than by point-in-polygon keeps the slivers that inexact split points of boundary
  // segments can leave between the outline and the convex hull outside.)
  regions.emplace_back();
  regions[0].kind = Kind::Outside;
  {
    auto fc = cdt.incident_faces(cdt.infinite_vertex()), done = fc;
    do {
      for (int i = 0; i < 3; ++i) {
        if (fc->is_constrained(i)) continue;
        FaceH g = fc->neighbor(i);
        if (cdt.is_infinite(g) || g->info() >= 0) continue;
        g->info() = 0;
        stack.push_back(g);
      }
    } while (++fc != done);
    while (!stack.empty()) {
      FaceH f = stack.back();
      stack.pop_back();
      for (int i = 0; i < 3; ++i) {
        if (f->is_constrained(i)) continue;
        FaceH g = f->neighbor(i);
        if (cdt.is_infinite(g) || g->info() >= 0) continue;
        g->info() = 0;
        stack.push_back(g);
      }
    }
  }
  for (auto f0 = cdt.finite_faces_begin(); f0 != cdt.finite_faces_end(); ++f0) {
    if (f0->info() >= 0) continue;
    const int id = static_cast<int>(regions.size());
    regions.emplace_back();
    Region& r = regions.back();
    FaceH start = f0;
    start->info() = id;
    stack.push_back(start);
    while (!stack.empty()) {
      FaceH f = stack.back();
      stack.pop_back();
      const Point &a = f->vertex(0)->point(), &b = f->vertex(1)->point(), &c = f->vertex(2)->point();
      const double area = 0.5 * ((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
      if (area > r.rep_area) {
        r.rep_area = area;
        r.rep = Vec2((a.x() + b.x() + c.x()) / 3.0, (a.y() + b.y() + c.y()) / 3.0);
      }
      for (int i = 0; i < 3; ++i) {
        if (f->is_constrained(i)) continue;
        FaceH g = f->neighbor(i);
        if (cdt.is_infinite(g) || g->info() >= 0) continue;
        g->info() = id;
        stack.push_back(g);
      }
    }
  }
  for (Region& r : regions) {
    if (r.kind == Kind::Outside) continue;
    if (!point_in_polygon(layout.boundary[0].points, r.rep)) {
      r.kind = Kind::Outside;
      continue;
    }
    for (std::size_t b = 1; b < layout.boundary.size(); ++b) {
      if (point_in_polygon(layout.boundary[b].points, r.rep)) r.kind = Kind::Hole;
    }
  }
  struct SeedRef {
    const char* kind;
    std::size_t index;
  };
  std::vector<int> seed_owner(regions.size(), -1);
  std::vector<SeedRef> owners;
  FaceH hint;
  auto apply = [&](const std::vector<Vec2>& seeds, Kind kind, const char* name) {
    for (std::size_t i = 0; i < seeds.size(); ++i) {
      CDT::Locate_type lt;
      int li = 0;
      FaceH f = cdt.locate(Point(seeds[i].x(), seeds[i].y()), lt, li, hint);
      if (lt == CDT::OUTSIDE_CONVEX_HULL || lt == CDT::OUTSIDE_AFFINE_HULL || cdt.is_infinite(f)) {
        throw_input(src + ": " + name + " seed " + std::to_string(i) + " at " + fmt_point(seeds[i]) + " lies outside the sheet outline");
      }
      const bool on_curve = (lt == CDT::VERTEX && cdt.are_there_incident_constraints(f->vertex(li))) ||
                            (lt == CDT::EDGE && f->is_constrained(li));
      if (on_curve && check_conflicts) {
        throw_input(src + ": " + name + " seed " + std::to_string(i) + " at " + fmt_point(seeds[i]) + " lies on a curve (move it inside a region)");
      }
      hint = f;
      Region& r = regions[f->info()];
      if (r.kind == Kind::Outside) {
        throw_input(src + ": " + name + " seed " + std::to_string(i) + " at " + fmt_point(seeds[i]) + " lies outside the sheet outline");
      }
      if (r.kind == Kind::Hole && kind == Kind::Hole && !r.seeded) {
        // a hole seed inside a boundary hole loop: redundant, fine
      }
      if (r.seeded && r.kind != kind && check_conflicts) {
        const SeedRef& o = owners[seed_owner[f->info()]];
        throw_input(src + ": region near " + fmt_point(r.rep) + " holds conflicting seeds (" + o.kind + " seed " +
                    std::to_string(o.index) + " and " + name + " seed " + std::to_string(i) + ")");
      }
      if (!r.seeded && r.kind == Kind::Hole && kind != Kind::Hole && check_conflicts) {
        throw_input(src + ": " + name + " seed " + std::to_string(i) + " at " + fmt_point(seeds[i]) + " lies in a hole of the sheet");
      }
      if (!r.seeded) {
        seed_owner[f->info()] = static_cast<int>(owners.size());
        owners.push_back({name, i});
      }
      r.seeded = true;
      r.kind = kind;
    }
  };
  apply(layout.fused_seeds, Kind::Wall, "fused");
  apply(layout.hole_seeds, Kind::Hole, "hole");
  apply(layout.tube_seeds, Kind::Tube, "tube");
  return regions;
}

Kind kind_of(const std::vector<Region>& regions, const FaceH& f) { return regions[f->info()].kind; }

}  // namespace

namespace {

// Inserts every layout polyline as constraints (box: their bounding box).
void insert_layout(CDT& cdt, const Layout& layout, Eigen::AlignedBox2d& box) {
  std::vector<Point> pts;
  std::vector<std::pair<std::size_t, std::size_t>> cons;
  for (const Curve& c : all_curves(layout)) {
    const auto& p = c.pl->points;
    const std::size_t base = pts.size();
    for (const Vec2& q : p) {
      pts.emplace_back(q.x(), q.y());
      box.extend(q);
    }
    const std::size_t n = p.size();
    const std::size_t m = c.pl->closed ? n : n - 1;
    for (std::size_t i = 0; i < m; ++i) {
      if (p[i] != p[(i + 1) % n]) cons.emplace_back(base + i, base + (i + 1) % n);
    }
  }
  cdt.insert_constraints(pts.begin(), pts.end(), cons.begin(), cons.end());
}

struct PointHash {
  std::size_t operator()(const std::pair<double, double>& p) const {
    return std::hash<double>()(p.first) * 1000003u ^ std::hash<double>()(p.second);
  }
};

}  // namespace

LayoutSegmentation segment_layout(const Layout& layout) {
  validate_layout(layout);
  CDT cdt;
  Eigen::AlignedBox2d box;
  insert_layout(cdt, layout, box);
  Layout unseeded = layout;
  unseeded.fused_seeds.clear();
  unseeded.hole_seeds.clear();
  unseeded.tube_seeds.clear();
  const std::vector<Region> regions = classify_regions(cdt, unseeded, false);
  // Boundary edges: both endpoints consecutive points of one boundary loop.
  std::unordered_map<std::pair<double, double>, std::vector<std::pair<int, int>>, PointHash> where;
  for (std::size_t b = 0; b < layout.boundary.size(); ++b) {
    const auto& pts = layout.boundary[b].points;
    for (std::size_t i = 0; i < pts.size(); ++i) where[{pts[i].x(), pts[i].y()}].emplace_back(static_cast<int>(b), static_cast<int>(i));
  }
  auto on_boundary = [&](const Point& p, const Point& q) {
    auto ip = where.find({p.x(), p.y()}), iq = where.find({q.x(), q.y()});
    if (ip == where.end() || iq == where.end()) return false;
    for (const auto& [bp, i] : ip->second) {
      for (const auto& [bq, j] : iq->second) {
        if (bp != bq) continue;
        const int n = static_cast<int>(layout.boundary[static_cast<std::size_t>(bp)].points.size());
        if ((i + 1) % n == j || (j + 1) % n == i) return true;
      }
    }
    return false;
  };
  LayoutSegmentation out;
  std::vector<int> id(regions.size(), -1);
  for (std::size_t r = 0; r < regions.size(); ++r) {
    if (regions[r].kind == Kind::Outside) continue;
    id[r] = static_cast<int>(out.regions.size());
    LayoutRegion lr;
    lr.hole = regions[r].kind == Kind::Hole;
    lr.seed = regions[r].rep;
    out.regions.push_back(lr);
  }
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    const int r = id[static_cast<std::size_t>(f->info())];
    if (r < 0) continue;
    const Point &a = f->vertex(0)->point(), &b = f->vertex(1)->point(), &c = f->vertex(2)->point();
    const double area = 0.5 * ((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
    LayoutRegion& lr = out.regions[static_cast<std::size_t>(r)];
    lr.area += area;
    lr.centroids.emplace_back((a.x() + b.x() + c.x()) / 3.0, (a.y() + b.y() + c.y()) / 3.0);
    lr.areas.push_back(area);
  }
  for (auto e = cdt.finite_edges_begin(); e != cdt.finite_edges_end(); ++e) {
    if (!e->first->is_constrained(e->second)) continue;
    const FaceH f = e->first, g = f->neighbor(e->second);
    const int ra = cdt.is_infinite(f) ? -1 : id[static_cast<std::size_t>(f->info())];
    const int rb = cdt.is_infinite(g) ? -1 : id[static_cast<std::size_t>(g->info())];
    if (ra < 0 && rb < 0) continue;
    const Point& p = f->vertex(CDT::cw(e->second))->point();
    const Point& q = f->vertex(CDT::ccw(e->second))->point();
    LayoutInterface li;
    li.a = ra;
    li.b = rb;
    li.p = Vec2(p.x(), p.y());
    li.q = Vec2(q.x(), q.y());
    li.boundary = on_boundary(p, q);
    const double len = std::hypot(q.x() - p.x(), q.y() - p.y());
    if (ra >= 0) out.regions[static_cast<std::size_t>(ra)].perimeter += len;
    if (rb >= 0 && rb != ra) out.regions[static_cast<std::size_t>(rb)].perimeter += len;
    if (li.boundary) {
      if (ra >= 0) out.regions[static_cast<std::size_t>(ra)].touches_boundary = true;
      if (rb >= 0) out.regions[static_cast<std::size_t>(rb)].touches_boundary = true;
    }
    out.interfaces.push_back(li);
  }
  return out;
}

SheetMesh mesh_layout(const Layout& layout, const MeshingOptions& options) {
  validate_layout(layout);
  const std::string src = src_name(layout);
  if (!(options.max_area_mm2 >= 0) || !std::isfinite(options.max_area_mm2)) {
    throw_config("meshing: max_area_mm2 = " + std::to_string(options.max_area_mm2) + " must be >= 0 (0 = auto)");
  }
  if (!(options.min_angle_deg >= 0 && options.min_angle_deg <= 30)) {
    throw_config("meshing: min_angle_deg = " + std::to_string(options.min_angle_deg) + " must be in [0, 30]");
  }
  if (!(options.spurious_edge_min_rel_length >= 0) || !std::isfinite(options.spurious_edge_min_rel_length)) {
    throw_config("meshing: spurious_edge_min_rel_length must be >= 0");
  }

  // 1. Constrained Delaunay triangulation of every polyline.
  CDT cdt;
  Eigen::AlignedBox2d box;
  insert_layout(cdt, layout, box);

  // 2. Regions and their kinds (errors for conflicting seeds).
  std::vector<Region> regions = classify_regions(cdt, layout, true);

  // 3. Refinement of the channels (and walls if they may have interior vertices).
  const double max_area = options.max_area_mm2 > 0 ? options.max_area_mm2 : box.sizes().prod() / 5000.0;
  const double deg = std::acos(-1.0) / 180.0;
  const double sin2 = std::pow(std::sin(options.min_angle_deg * deg), 2);
  const bool walls_for_angle = options.wall_min_angle && !options.wall_interior_vertices;
  auto refine = [&](bool walls, double area_bound) {
    for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) {
      bool in = false;
      if (!cdt.is_infinite(f)) {
        const Kind k = kind_of(regions, f);
        in = k == Kind::Tube || (k == Kind::Wall && walls);
      }
      f->set_in_domain(in);
    }
    Mesher mesher(cdt, AreaAngleCriteria(sin2, area_bound));
    mesher.init(true);
    mesher.refine_mesh();
    regions = classify_regions(cdt, layout, false);
  };
  if (walls_for_angle) refine(true, 0.0);  // angle only, walls and tubes
  refine(options.wall_interior_vertices, max_area);

  // 4. No interior wall vertices: remove Steiner points that landed strictly inside a wall region.
  if (!options.wall_interior_vertices && !walls_for_angle) {
    std::vector<VertexH> interior;
    for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) {
      if (cdt.are_there_incident_constraints(v)) continue;
      bool all_wall = true;
      auto fc = cdt.incident_faces(v), done = fc;
      do {
        if (cdt.is_infinite(fc) || kind_of(regions, fc) != Kind::Wall) all_wall = false;
      } while (++fc != done && all_wall);
      if (all_wall) interior.push_back(v);
    }
    if (!interior.empty()) {
      for (VertexH v : interior) cdt.remove(v);
      regions = classify_regions(cdt, layout, false);
    }
  }

  // Steps 5-8 can leave a refined triangle below the angle bound (6 and 8 insert points after the
  // refinement): then refine again and repeat them (five times at most).
  auto min_tube_sin2 = [&]() {
    double worst = 1;
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      const Kind k = kind_of(regions, f);
      if (k != Kind::Tube && !(k == Kind::Wall && (walls_for_angle || options.wall_interior_vertices))) continue;
      const Point &pa = f->vertex(0)->point(), &pb = f->vertex(1)->point(), &pc = f->vertex(2)->point();
      const double a2 = CGAL::squared_distance(pb, pc), b2 = CGAL::squared_distance(pc, pa), c2 = CGAL::squared_distance(pa, pb);
      const double area = 0.5 * std::abs((pb.x() - pa.x()) * (pc.y() - pa.y()) - (pb.y() - pa.y()) * (pc.x() - pa.x()));
      const double prod = (a2 <= b2 && a2 <= c2) ? b2 * c2 : (b2 <= c2 ? a2 * c2 : a2 * b2);
      if (prod > 0) worst = std::min(worst, 4.0 * area * area / prod);
    }
    return worst;
  };
  auto is_tube = [&](const FaceH& f) { return !cdt.is_infinite(f) && kind_of(regions, f) == Kind::Tube; };
  auto insert_unfused = [&](const Vec2& p, FaceH hint, int region) {
    VertexH v = cdt.insert(Point(p.x(), p.y()), hint);
    v->info() = 0;
    auto fc = cdt.incident_faces(v), done = fc;
    do {
      if (!cdt.is_infinite(fc)) fc->info() = region;
    } while (++fc != done);
  };
  auto pos = [](const VertexH& v) { return Vec2(v->point().x(), v->point().y()); };
  for (int quality_pass = 0;; ++quality_pass) {
  // 5. Fused flags: on a constraint or in a wall region.
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) {
    int fused = cdt.are_there_incident_constraints(v) ? 1 : 0;
    if (!fused) {
      auto fc = cdt.incident_faces(v), done = fc;
      do {
        if (!cdt.is_infinite(fc) && kind_of(regions, fc) == Kind::Wall) fused = 1;
      } while (++fc != done && !fused);
    }
    v->info() = fused;
  }

  // 6. Spuriously fused tube edges (ALGORITHMS.md 3.5 step 4): split long unconstrained tube edges that join
  // two fused vertices at their midpoints (the new vertex is unfused). Every edge created by a Delaunay
  // insertion is incident to the new vertex, so one pass suffices.
  {
    double sum = 0;
    std::size_t count = 0;
    for (auto e = cdt.finite_edges_begin(); e != cdt.finite_edges_end(); ++e) {
      if (!is_tube(e->first) && !is_tube(e->first->neighbor(e->second))) continue;
      sum += (pos(e->first->vertex(CDT::cw(e->second))) - pos(e->first->vertex(CDT::ccw(e->second)))).norm();
      ++count;
    }
    const double min_len = options.spurious_edge_min_rel_length * (count > 0 ? sum / static_cast<double>(count) : 0.0);
    std::vector<std::pair<VertexH, VertexH>> split;
    for (auto e = cdt.finite_edges_begin(); e != cdt.finite_edges_end(); ++e) {
      if (e->first->is_constrained(e->second) || !is_tube(e->first)) continue;
      VertexH a = e->first->vertex(CDT::cw(e->second)), b = e->first->vertex(CDT::ccw(e->second));
      if (a->info() && b->info() && (pos(a) - pos(b)).norm() > min_len) split.emplace_back(a, b);
    }
    for (const auto& [a, b] : split) {
      FaceH f;
      int i = 0;
      if (!cdt.is_edge(a, b, f, i)) continue;
      insert_unfused(0.5 * (pos(a) + pos(b)), f, f->info());
    }
  }

  // 7. Unseeded channel regions without any unfused vertex are too thin to inflate.
  {
    std::vector<char> has_unfused(regions.size(), 0), has_faces(regions.size(), 0);
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      if (!is_tube(f)) continue;
      has_faces[f->info()] = 1;
      for (int i = 0; i < 3; ++i) {
        if (!f->vertex(i)->info()) has_unfused[f->info()] = 1;
      }
    }
    for (std::size_t r = 0; r < regions.size(); ++r) {
      if (has_faces[r] && !has_unfused[r] && !regions[r].seeded) {
        throw_input(src + ": region near " + fmt_point(regions[r].rep) +
                    " has no seed and is too thin to be an air channel (add a fused seed or widen it)");
      }
    }
  }

  // 8. Remaining tube triangles with three fused corners: split the longest unconstrained edge (or insert
  // the centroid when all three edges are curves).
  {
    std::vector<std::array<VertexH, 3>> bad;
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      if (is_tube(f) && f->vertex(0)->info() && f->vertex(1)->info() && f->vertex(2)->info()) {
        bad.push_back({f->vertex(0), f->vertex(1), f->vertex(2)});
      }
    }
    for (const auto& t : bad) {
      FaceH f;
      if (!cdt.is_face(t[0], t[1], t[2], f)) continue;
      int best = -1;
      double best_len = -1;
      for (int i = 0; i < 3; ++i) {
        if (f->is_constrained(i)) continue;
        const double len = (pos(f->vertex(CDT::cw(i))) - pos(f->vertex(CDT::ccw(i)))).norm();
        if (len > best_len) best_len = len, best = i;
      }
      const Vec2 p = best >= 0 ? Vec2(0.5 * (pos(f->vertex(CDT::cw(best))) + pos(f->vertex(CDT::ccw(best)))))
                               : Vec2((pos(t[0]) + pos(t[1]) + pos(t[2])) / 3.0);
      insert_unfused(p, f, f->info());
    }
  }

    if (quality_pass >= 5 || min_tube_sin2() >= sin2 * (1 - 1e-9)) break;
    if (walls_for_angle) refine(true, 0.0);
    refine(options.wall_interior_vertices, max_area);
  }

  // 9. Output: tube and wall faces, compacted vertices.
  SheetMesh out;
  std::vector<Vec2> V;
  std::vector<char> fused;
  std::vector<std::array<int, 3>> F;
  // info: -2 = fused and not yet numbered, -1 = unfused and not yet numbered, >= 0: output index.
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) v->info() = v->info() ? -2 : -1;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    const Kind k = kind_of(regions, f);
    if (k != Kind::Tube && k != Kind::Wall) continue;
    std::array<int, 3> tri{};
    bool all_fused = true;
    for (int i = 0; i < 3; ++i) {
      VertexH v = f->vertex(i);
      if (v->info() < 0) {
        fused.push_back(v->info() == -2 ? 1 : 0);
        v->info() = static_cast<int>(V.size());
        V.push_back(pos(v));
      }
      tri[i] = v->info();
      all_fused = all_fused && fused[tri[i]];
    }
    if (k == Kind::Tube && all_fused) {
      throw_internal("mesher: tube triangle near " + fmt_point((V[tri[0]] + V[tri[1]] + V[tri[2]]) / 3.0) +
                     " still has three fused corners");
    }
    if (k == Kind::Wall && !all_fused) throw_internal("mesher: wall triangle with an unfused corner");
    F.push_back(tri);
  }
  if (F.empty()) throw_input(src + ": the layout has no sheet area (every region is a hole)");
  out.V.resize(static_cast<Index>(V.size()), 2);
  for (std::size_t i = 0; i < V.size(); ++i) out.V.row(static_cast<Index>(i)) = V[i].transpose();
  out.F.resize(static_cast<Index>(F.size()), 3);
  for (std::size_t i = 0; i < F.size(); ++i) {
    for (int c = 0; c < 3; ++c) out.F(static_cast<Index>(i), c) = F[i][c];
  }
  out.fused = std::move(fused);
  return out;
}

}  // namespace inflatable::sheet
