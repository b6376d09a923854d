#include "inflatable/geometry/polyline.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <tuple>
#include <unordered_map>

#include "inflatable/core/error.hpp"

namespace inflatable::geometry {

namespace {

using std::size_t;

size_t uz(Index i) { return static_cast<size_t>(i); }

// Segments closer than this conflict during simplification and point removal (mm).
constexpr double kConflictTolerance = 1e-9;

// ---- exact orientation -----------------------------------------------------------------------------------

// a + b = x + y exactly, |y| <= ulp(x) / 2 (Knuth's two-sum; needs round-to-nearest, no reassociation).
void two_sum(double a, double b, double& x, double& y) {
  x = a + b;
  const double bv = x - a;
  const double av = x - bv;
  y = (a - av) + (b - bv);
}

// A nonoverlapping expansion (sum of doubles of increasing magnitude) grown one double at a time.
struct Expansion {
  std::array<double, 16> e{};
  int m = 0;
  void add(double b) {
    double q = b;
    int k = 0;
    for (int i = 0; i < m; ++i) {
      double s, h;
      two_sum(q, e[static_cast<size_t>(i)], s, h);
      q = s;
      if (h != 0) e[static_cast<size_t>(k++)] = h;
    }
    if (q != 0 || k == 0) e[static_cast<size_t>(k++)] = q;
    m = k;
  }
  void add_product(double x, double y) {  // x * y exactly, as two doubles
    const double p = x * y;
    add(std::fma(x, y, -p));
    add(p);
  }
  int sign() const {
    const double top = e[static_cast<size_t>(m - 1)];
    return (top > 0) - (top < 0);
  }
};

int orient_exact(const Vec2& a, const Vec2& b, const Vec2& c) {
  Expansion s;
  s.add_product(a.x(), b.y());
  s.add_product(-a.y(), b.x());
  s.add_product(b.x(), c.y());
  s.add_product(-b.y(), c.x());
  s.add_product(c.x(), a.y());
  s.add_product(-c.y(), a.x());
  return s.sign();
}

// Sign of the signed area of (a, b, c): +1 counterclockwise, -1 clockwise, 0 collinear. Exact.
int orient(const Vec2& a, const Vec2& b, const Vec2& c) {
  const double detl = (a.x() - c.x()) * (b.y() - c.y());
  const double detr = (a.y() - c.y()) * (b.x() - c.x());
  const double det = detl - detr;
  const double bound = 3.3306690738754716e-16 * (std::fabs(detl) + std::fabs(detr));  // Shewchuk's ccwerrboundA
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return orient_exact(a, b, c);
}

bool in_box(const Vec2& p, const Vec2& a, const Vec2& b) {
  return std::min(a.x(), b.x()) <= p.x() && p.x() <= std::max(a.x(), b.x()) && std::min(a.y(), b.y()) <= p.y() &&
         p.y() <= std::max(a.y(), b.y());
}

bool on_segment(const Vec2& p, const Vec2& a, const Vec2& b) { return orient(a, b, p) == 0 && in_box(p, a, b); }

// Closed segments ab and cd have a common point (exact).
bool segments_intersect(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  if (o1 * o2 < 0 && o3 * o4 < 0) return true;
  return (o1 == 0 && in_box(c, a, b)) || (o2 == 0 && in_box(d, a, b)) || (o3 == 0 && in_box(a, c, d)) ||
         (o4 == 0 && in_box(b, c, d));
}

bool near_segment(const Vec2& p, const Vec2& a, const Vec2& b, double tol) {
  return tol > 0 ? point_segment_distance(p, a, b) <= tol : on_segment(p, a, b);
}

// The conflict rule of the header: segments ab and cd intersect or come within tol, except that a common
// endpoint is allowed as long as the segments do not overlap beyond it.
bool segments_conflict(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d, double tol) {
  const bool ac = a == c, ad = a == d, bc = b == c, bd = b == d;
  if (ac || ad || bc || bd) {
    if ((ac && bd) || (ad && bc)) return a != b;  // the same segment twice
    if (!(ac || ad) && near_segment(a, c, d, tol)) return true;
    if (!(bc || bd) && near_segment(b, c, d, tol)) return true;
    if (!(ac || bc) && near_segment(c, a, b, tol)) return true;
    if (!(ad || bd) && near_segment(d, a, b, tol)) return true;
    return false;
  }
  if (segments_intersect(a, b, c, d)) return true;
  if (tol <= 0) return false;
  return point_segment_distance(a, c, d) <= tol || point_segment_distance(b, c, d) <= tol ||
         point_segment_distance(c, a, b) <= tol || point_segment_distance(d, a, b) <= tol;
}

// ---- uniform grid ----------------------------------------------------------------------------------------

// A uniform grid of square cells; a segment covers every cell its r-neighbourhood meets (conservatively).
struct Grid {
  double x0 = 0, y0 = 0, h = 1;
  std::int64_t ny = 1;

  Grid(double xmin, double ymin, double ymax, double cell) {
    h = cell;
    x0 = xmin - h;
    y0 = ymin - h;
    ny = static_cast<std::int64_t>(std::floor((ymax - y0) / h)) + 3;
  }
  std::int64_t key(std::int64_t ix, std::int64_t iy) const { return ix * ny + iy; }
  std::int64_t cx(double x) const { return static_cast<std::int64_t>(std::floor((x - x0) / h)); }
  std::int64_t cy(double y) const { return static_cast<std::int64_t>(std::floor((y - y0) / h)); }

  template <class F>
  void cover_box(double xa, double ya, double xb, double yb, F&& emit) const {
    const std::int64_t ix1 = cx(xb), iy1 = cy(yb);
    for (std::int64_t ix = cx(xa); ix <= ix1; ++ix)
      for (std::int64_t iy = cy(ya); iy <= iy1; ++iy) emit(key(ix, iy));
  }

  template <class F>
  void cover_segment(const Vec2& a, const Vec2& b, double r, F&& emit) const {
    r += 1e-9 * h;  // margin against rounding in the cell computations
    const double xlo = std::min(a.x(), b.x()), xhi = std::max(a.x(), b.x());
    const double dx = b.x() - a.x();
    if (std::fabs(dx) <= 1e-12 * h) {
      cover_box(xlo - r, std::min(a.y(), b.y()) - r, xhi + r, std::max(a.y(), b.y()) + r, emit);
      return;
    }
    const double slope = (b.y() - a.y()) / dx;
    const std::int64_t ix1 = cx(xhi + r);
    for (std::int64_t ix = cx(xlo - r); ix <= ix1; ++ix) {
      const double cx0 = x0 + static_cast<double>(ix) * h, cx1 = cx0 + h;
      const double s0 = std::clamp(cx0 - r, xlo, xhi), s1 = std::clamp(cx1 + r, xlo, xhi);
      const double y_0 = a.y() + (s0 - a.x()) * slope, y_1 = a.y() + (s1 - a.x()) * slope;
      const std::int64_t iy1 = cy(std::max(y_0, y_1) + r);
      for (std::int64_t iy = cy(std::min(y_0, y_1) - r); iy <= iy1; ++iy) emit(key(ix, iy));
    }
  }
};

// A flat list of segments of many curves.
struct SegmentList {
  std::vector<Vec2> a, b;
  std::vector<Index> curve, seg, nseg;  // nseg: number of segments of the curve
  std::vector<char> closed;
  size_t size() const { return a.size(); }
  void add(Index c, Index s, Index ns, bool cl, const Vec2& p, const Vec2& q) {
    a.push_back(p);
    b.push_back(q);
    curve.push_back(c);
    seg.push_back(s);
    nseg.push_back(ns);
    closed.push_back(cl ? 1 : 0);
  }
  bool adjacent(size_t i, size_t j) const {
    if (curve[i] != curve[j]) return false;
    const Index d = std::abs(seg[i] - seg[j]);
    return d == 1 || (closed[i] && d == nseg[i] - 1);
  }
};

Index segment_count(const Curve& c) {
  const Index n = static_cast<Index>(c.points.size());
  if (c.closed) return n >= 2 ? n : 0;
  return std::max<Index>(n - 1, 0);
}

const Vec2& seg_end(const Curve& c, Index s) {
  const size_t n = c.points.size();
  return c.points[(uz(s) + 1) % n];
}

// Pairs i < j of segments whose tol-neighbourhoods share a grid cell (a superset of the pairs within tol);
// with `dirty`, only pairs with at least one dirty segment.
std::vector<std::pair<size_t, size_t>> candidate_pairs(const SegmentList& L, double tol,
                                                       const std::vector<char>* dirty = nullptr) {
  std::vector<std::pair<size_t, size_t>> out;
  if (L.size() < 2) return out;
  double xmin = L.a[0].x(), xmax = xmin, ymin = L.a[0].y(), ymax = ymin, ext = 0;
  for (size_t i = 0; i < L.size(); ++i) {
    for (const Vec2* p : {&L.a[i], &L.b[i]}) {
      xmin = std::min(xmin, p->x());
      xmax = std::max(xmax, p->x());
      ymin = std::min(ymin, p->y());
      ymax = std::max(ymax, p->y());
    }
    ext += std::max(std::fabs(L.b[i].x() - L.a[i].x()), std::fabs(L.b[i].y() - L.a[i].y()));
  }
  const double span = std::max(xmax - xmin, ymax - ymin);
  double h = ext / static_cast<double>(L.size());
  h = std::max({h, 2 * tol, span * 1e-6, 1e-12});
  const Grid g(xmin, ymin, ymax, h);
  std::vector<std::pair<std::int64_t, std::uint32_t>> cells;
  cells.reserve(L.size() * 4);
  for (size_t i = 0; i < L.size(); ++i)
    g.cover_segment(L.a[i], L.b[i], tol, [&](std::int64_t k) { cells.emplace_back(k, static_cast<std::uint32_t>(i)); });
  std::sort(cells.begin(), cells.end());
  std::vector<std::uint64_t> pairs;
  for (size_t s = 0; s < cells.size();) {
    size_t e = s + 1;
    while (e < cells.size() && cells[e].first == cells[s].first) ++e;
    for (size_t i = s; i < e; ++i)
      for (size_t j = i + 1; j < e; ++j) {
        if (cells[i].second == cells[j].second) continue;
        if (dirty && !(*dirty)[cells[i].second] && !(*dirty)[cells[j].second]) continue;
        const std::uint64_t lo = std::min(cells[i].second, cells[j].second),
                            hi = std::max(cells[i].second, cells[j].second);
        pairs.push_back(lo << 32 | hi);
      }
    s = e;
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  out.reserve(pairs.size());
  for (std::uint64_t p : pairs) out.emplace_back(static_cast<size_t>(p >> 32), static_cast<size_t>(p & 0xffffffffu));
  return out;
}

void check_fixed(const Curve& c, const char* who) {
  if (!c.fixed.empty() && c.fixed.size() != c.points.size())
    throw_internal(std::string(who) + ": curve has " + std::to_string(c.points.size()) + " points but " +
                   std::to_string(c.fixed.size()) + " fixed flags");
}

// Cumulative arclength at each point; a closed curve gets one more entry, the total length.
std::vector<double> cumulative_length(const Curve& c) {
  const size_t n = c.points.size();
  std::vector<double> cum(n == 0 ? 0 : n + (c.closed ? 1 : 0), 0.0);
  for (size_t i = 1; i < n; ++i) cum[i] = cum[i - 1] + (c.points[i] - c.points[i - 1]).norm();
  if (c.closed && n > 0) cum[n] = cum[n - 1] + (c.points[0] - c.points[n - 1]).norm();
  return cum;
}

// ---- simplification --------------------------------------------------------------------------------------

// One curve being simplified. Input indices are "unwrapped" for closed curves: u in [0, n], u = n is point 0.
struct Simplifier {
  const Curve* in = nullptr;
  Index n = 0;
  bool closed = false;
  std::vector<double> cum;  // arclength; closed: n + 1 entries
  double length = 0;
  std::vector<char> keep, prot;
  double tol = 0, max_edge = 0;

  const Vec2& pt(Index u) const { return in->points[uz(u % n)]; }
  double arc(Index u) const { return u < n ? cum[uz(u)] : cum[uz(u - n)] + length; }
  bool active() const { return closed ? n >= 3 : n >= 2; }

  // Farthest input point strictly inside span (a, b) from the chord; -1 if the span has no inside.
  Index farthest_inside(Index a, Index b, double* dist = nullptr) const {
    const Vec2 &A = pt(a), &B = pt(b);
    double best = -1;
    Index m = -1;
    for (Index u = a + 1; u < b; ++u) {
      const double d = point_segment_distance(pt(u), A, B);
      if (d > best) {
        best = d;
        m = u;
      }
    }
    if (dist) *dist = best;
    return m;
  }

  // Douglas-Peucker on span (a, b), then splits of chords longer than max_edge at input points.
  void refine(Index a0, Index b0) {
    std::vector<std::pair<Index, Index>> stack{{a0, b0}};
    while (!stack.empty()) {
      const auto [a, b] = stack.back();
      stack.pop_back();
      if (b - a < 2) continue;
      double d = 0;
      Index m = farthest_inside(a, b, &d);
      if (d <= tol) {
        const double chord = (pt(b) - pt(a)).norm();
        if (chord <= max_edge) continue;
        const double k = std::ceil(chord / max_edge);
        const double target = arc(a) + (arc(b) - arc(a)) * std::floor(k / 2) / k;
        Index lo = a + 1, hi = b - 1;  // first u in [a+1, b-1] with arc(u) >= target, then the nearer neighbour
        while (lo < hi) {
          const Index mid = lo + (hi - lo) / 2;
          if (arc(mid) < target)
            lo = mid + 1;
          else
            hi = mid;
        }
        m = lo;
        if (m > a + 1 && target - arc(m - 1) < arc(m) - target) --m;
      }
      keep[uz(m % n)] = 1;
      stack.emplace_back(a, m);
      stack.emplace_back(m, b);
    }
  }

  // Kept indices in order, the closing point (n) appended for a closed curve.
  std::vector<Index> kept_sequence() const {
    std::vector<Index> k;
    for (Index i = 0; i < n; ++i)
      if (keep[uz(i)]) k.push_back(i);
    if (closed) k.push_back(n);
    return k;
  }

  void init(const Curve& c, const SimplifyOptions& opt) {
    in = &c;
    n = static_cast<Index>(c.points.size());
    closed = c.closed;
    tol = opt.tolerance;
    max_edge = opt.max_edge;
    cum = cumulative_length(c);
    length = n > 0 ? cum.back() : 0;
    keep.assign(uz(n), 0);
    prot.assign(uz(n), 0);
    if (!active()) {
      std::fill(keep.begin(), keep.end(), 1);
      return;
    }
    for (Index i = 0; i < n; ++i)
      if (!c.fixed.empty() && c.fixed[uz(i)]) prot[uz(i)] = 1;
    prot[0] = 1;
    if (closed) {
      Index far = 1;
      double best = -1;
      for (Index i = 1; i < n; ++i) {
        const double d = (c.points[uz(i)] - c.points[0]).squaredNorm();
        if (d > best) {
          best = d;
          far = i;
        }
      }
      prot[uz(far)] = 1;
    } else {
      prot[uz(n - 1)] = 1;
    }
    keep = prot;
    std::vector<Index> k = kept_sequence();
    for (size_t i = 0; i + 1 < k.size(); ++i) refine(k[i], k[i + 1]);
    if (closed) {  // a thin sliver may still have two points: add the farthest from its chord
      k = kept_sequence();
      if (k.size() < 4) {
        Index best_m = -1;
        size_t best_i = 0;
        double best = -1;
        for (size_t i = 0; i + 1 < k.size(); ++i) {
          double d = 0;
          const Index m = farthest_inside(k[i], k[i + 1], &d);
          if (m >= 0 && d > best) {
            best = d;
            best_m = m;
            best_i = i;
          }
        }
        if (best_m >= 0) {
          keep[uz(best_m)] = 1;
          refine(k[best_i], best_m);
          refine(best_m, k[best_i + 1]);
        }
      }
    }
    if (opt.min_edge > 0) merge_short(opt.min_edge);
  }

  void merge_short(double min_edge) {
    const std::vector<Index> k = kept_sequence();
    const size_t real = closed ? k.size() - 1 : k.size();
    size_t total = real;
    const size_t floor_count = closed ? 3 : 2;
    std::vector<Index> r{k[0]};
    for (size_t t = 1; t < k.size(); ++t) {
      const Index cur = k[t], prv = r.back();
      const bool cur_free = cur < n && !prot[uz(cur)];
      if (total > floor_count && (pt(cur) - pt(prv)).norm() < min_edge) {
        if (cur_free && t + 1 < k.size() && (pt(k[t + 1]) - pt(prv)).norm() <= max_edge) {
          --total;
          continue;
        }
        if (!prot[uz(prv % n)] && r.size() >= 2 && (pt(cur) - pt(r[r.size() - 2])).norm() <= max_edge) {
          r.back() = cur;
          --total;
          continue;
        }
      }
      r.push_back(cur);
    }
    std::fill(keep.begin(), keep.end(), 0);
    for (Index u : r) keep[uz(u % n)] = 1;
  }

  // The output curve; spans[s] is the input span (unwrapped) of output segment s.
  Curve output(std::vector<std::pair<Index, Index>>& spans) const {
    Curve out;
    out.closed = closed;
    spans.clear();
    const bool has_fixed = !in->fixed.empty();
    if (!active()) {
      out = *in;
      for (Index s = 0; s < segment_count(out); ++s) spans.emplace_back(s, s + 1);
      return out;
    }
    const std::vector<Index> k = kept_sequence();
    for (size_t i = 0; i < k.size(); ++i) {
      const Index u = k[i];
      if (i + 1 == k.size() && closed) break;  // the closing point is point 0
      out.points.push_back(pt(u));
      if (has_fixed) out.fixed.push_back(in->fixed[uz(u % n)]);
      if (i + 1 == k.size()) break;
      const Index v = k[i + 1];
      const Vec2 &A = pt(u), &B = pt(v);
      const double chord = (B - A).norm();
      if (v == u + 1 && chord > max_edge) {
        const Index pieces = static_cast<Index>(std::ceil(chord / max_edge));
        for (Index q = 1; q < pieces; ++q) {
          out.points.push_back(A + (B - A) * (static_cast<double>(q) / static_cast<double>(pieces)));
          if (has_fixed) out.fixed.push_back(0);
        }
        for (Index q = 0; q < pieces; ++q) spans.emplace_back(u, v);
      } else {
        spans.emplace_back(u, v);
      }
    }
    return out;
  }
};

}  // namespace

// ---- public functions ------------------------------------------------------------------------------------

double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double l2 = ab.squaredNorm();
  if (l2 <= 0) return (p - a).norm();
  const double t = std::clamp((p - a).dot(ab) / l2, 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

double curve_length(const Curve& c) {
  const std::vector<double> cum = cumulative_length(c);
  return cum.empty() ? 0.0 : cum.back();
}

PolylinePoint closest_point(const Curve& c, const Vec2& p) {
  if (c.points.empty()) throw_internal("closest_point: empty curve");
  PolylinePoint best;
  best.point = c.points[0];
  best.distance = (p - c.points[0]).norm();
  double along = 0;
  bool first = true;
  for (Index s = 0; s < segment_count(c); ++s) {
    const Vec2 &a = c.points[uz(s)], &b = seg_end(c, s);
    const Vec2 ab = b - a;
    const double l2 = ab.squaredNorm();
    const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    const Vec2 q = t <= 0 ? a : t >= 1 ? b : Vec2(a + t * ab);  // exact vertices at the ends
    const double d = (p - q).norm();
    if (first || d < best.distance) {
      best.point = q;
      best.segment = s;
      best.t = t;
      best.arclength = along + t * std::sqrt(l2);
      best.distance = d;
      first = false;
    }
    along += std::sqrt(l2);
  }
  return best;
}

namespace {

// The point at arclength s in [0, L] given the cumulative segment lengths cum of c.
Vec2 point_on(const Curve& c, const std::vector<double>& cum, double s) {
  const Index ns = segment_count(c);
  // last segment whose start is <= s
  Index k = static_cast<Index>(std::upper_bound(cum.begin(), cum.begin() + ns, s) - cum.begin()) - 1;
  k = std::clamp<Index>(k, 0, ns - 1);
  const double len = cum[uz(k + 1)] - cum[uz(k)];
  const double t = len > 0 ? std::clamp((s - cum[uz(k)]) / len, 0.0, 1.0) : 0.0;
  const Vec2 &a = c.points[uz(k)], &b = seg_end(c, k);
  return a + t * (b - a);
}

}  // namespace

Vec2 point_at_arclength(const Curve& c, double s) {
  if (c.points.empty()) throw_internal("point_at_arclength: empty curve");
  const std::vector<double> cum = cumulative_length(c);
  const double L = cum.back();
  if (!(L > 0)) return c.points[0];
  if (c.closed) {
    s = std::fmod(s, L);
    if (s < 0) s += L;
  } else {
    s = std::clamp(s, 0.0, L);
  }
  return point_on(c, cum, s);
}

Curve resample_uniform(const Curve& c, double target_edge) {
  if (!(target_edge > 0))
    throw_internal("resample_uniform: target_edge must be > 0, got " + std::to_string(target_edge));
  if (c.points.empty()) throw_internal("resample_uniform: empty curve");
  check_fixed(c, "resample_uniform");
  const Index n = static_cast<Index>(c.points.size());
  if (n == 1) return c;
  const std::vector<double> cum = cumulative_length(c);
  const double L = cum.back();
  const bool has_fixed = !c.fixed.empty();
  const auto is_fixed = [&](Index i) { return has_fixed && c.fixed[uz(i % n)] != 0; };
  const auto count = [&](double len) {
    return std::max<Index>(1, static_cast<Index>(std::llround(len / target_edge)));
  };
  const auto at = [&](Index u) { return u < n ? cum[uz(u)] : cum[uz(u - n)] + L; };  // unwrapped arclength

  // Break points (unwrapped indices) and segment counts of the pieces between them.
  std::vector<Index> breaks;
  for (Index i = 0; i < n; ++i)
    if (is_fixed(i) || (!c.closed && (i == 0 || i == n - 1))) breaks.push_back(i);
  std::vector<Index> counts;
  if (c.closed) {
    if (breaks.empty()) {
      breaks = {0, n};
      counts = {std::max<Index>(3, static_cast<Index>(std::llround(L / target_edge)))};
    } else {
      breaks.push_back(breaks.front() + n);
      for (size_t i = 0; i + 1 < breaks.size(); ++i) counts.push_back(count(at(breaks[i + 1]) - at(breaks[i])));
      Index total = 0;
      for (Index k : counts) total += k;
      for (; total < 3; ++total) {
        size_t longest = 0;
        for (size_t i = 1; i < counts.size(); ++i)
          if (at(breaks[i + 1]) - at(breaks[i]) > at(breaks[longest + 1]) - at(breaks[longest])) longest = i;
        ++counts[longest];
      }
    }
  } else {
    for (size_t i = 0; i + 1 < breaks.size(); ++i) counts.push_back(count(cum[uz(breaks[i + 1])] - cum[uz(breaks[i])]));
  }

  Curve out;
  out.closed = c.closed;
  for (size_t i = 0; i + 1 < breaks.size(); ++i) {
    const double s0 = at(breaks[i]), s1 = at(breaks[i + 1]);
    out.points.push_back(c.points[uz(breaks[i] % n)]);
    if (has_fixed) out.fixed.push_back(c.fixed[uz(breaks[i] % n)]);
    const Index m = counts[i];
    for (Index q = 1; q < m; ++q) {
      double s = s0 + (s1 - s0) * static_cast<double>(q) / static_cast<double>(m);
      if (s > L) s -= L;
      out.points.push_back(point_on(c, cum, std::clamp(s, 0.0, L)));
      if (has_fixed) out.fixed.push_back(0);
    }
  }
  if (!c.closed) {
    out.points.push_back(c.points.back());
    if (has_fixed) out.fixed.push_back(c.fixed.back());
  }
  return out;
}

std::vector<std::pair<SegmentRef, SegmentRef>> find_crossings(const std::vector<Curve>& curves,
                                                              double touch_tolerance) {
  SegmentList L;
  for (size_t ci = 0; ci < curves.size(); ++ci) {
    const Curve& c = curves[ci];
    const Index ns = segment_count(c);
    for (Index s = 0; s < ns; ++s) L.add(static_cast<Index>(ci), s, ns, c.closed, c.points[uz(s)], seg_end(c, s));
  }
  std::vector<std::pair<SegmentRef, SegmentRef>> out;
  for (const auto& [i, j] : candidate_pairs(L, touch_tolerance)) {
    if (L.adjacent(i, j)) continue;
    if (!segments_conflict(L.a[i], L.b[i], L.a[j], L.b[j], touch_tolerance)) continue;
    SegmentRef r1{L.curve[i], L.seg[i]}, r2{L.curve[j], L.seg[j]};
    if (std::make_pair(r2.curve, r2.segment) < std::make_pair(r1.curve, r1.segment)) std::swap(r1, r2);
    out.emplace_back(r1, r2);
  }
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) {
    return std::make_tuple(x.first.curve, x.first.segment, x.second.curve, x.second.segment) <
           std::make_tuple(y.first.curve, y.first.segment, y.second.curve, y.second.segment);
  });
  return out;
}

std::vector<Curve> simplify_curves(const std::vector<Curve>& curves, const SimplifyOptions& opt, SimplifyStats* stats) {
  if (!(opt.max_edge > 0)) throw_internal("simplify_curves: max_edge must be > 0, got " + std::to_string(opt.max_edge));
  if (!(opt.tolerance >= 0))
    throw_internal("simplify_curves: tolerance must be >= 0, got " + std::to_string(opt.tolerance));
  for (const Curve& c : curves) check_fixed(c, "simplify_curves");

  const size_t nc = curves.size();
  std::vector<Simplifier> S(nc);
  std::vector<Curve> out(nc);
  std::vector<std::vector<std::pair<Index, Index>>> spans(nc);
  std::vector<std::vector<char>> prev_keep(nc);  // keep flags of the previous round (empty: all new)
  SimplifyStats st;
  for (size_t c = 0; c < nc; ++c) {
    S[c].init(curves[c], opt);
    st.points_in += static_cast<Index>(curves[c].points.size());
  }

  std::vector<char> changed(nc, 1);
  while (true) {
    SegmentList L;
    std::vector<char> dirty;
    for (size_t c = 0; c < nc; ++c) {
      if (changed[c]) out[c] = S[c].output(spans[c]);
      const Index ns = segment_count(out[c]);
      for (Index s = 0; s < ns; ++s) {
        L.add(static_cast<Index>(c), s, ns, out[c].closed, out[c].points[uz(s)], seg_end(out[c], s));
        bool d = true;
        if (!prev_keep[c].empty()) {
          const auto [u, v] = spans[c][uz(s)];
          const Index n = S[c].n;
          d = !(prev_keep[c][uz(u % n)] && prev_keep[c][uz(v % n)]);
        }
        dirty.push_back(d ? 1 : 0);
      }
    }
    std::vector<std::tuple<size_t, Index, Index>> repair;  // (curve, input span) of segments to split
    for (const auto& [i, j] : candidate_pairs(L, kConflictTolerance, &dirty)) {
      if (L.adjacent(i, j)) continue;
      if (!segments_conflict(L.a[i], L.b[i], L.a[j], L.b[j], kConflictTolerance)) continue;
      bool any = false;
      for (size_t x : {i, j}) {
        const size_t c = uz(L.curve[x]);
        if (!S[c].active()) continue;
        const auto [u, v] = spans[c][uz(L.seg[x])];
        if (v - u >= 2) {
          repair.emplace_back(c, u, v);
          any = true;
        }
      }
      if (!any) ++st.unresolved_conflicts;
    }
    if (repair.empty()) break;
    std::sort(repair.begin(), repair.end());
    repair.erase(std::unique(repair.begin(), repair.end()), repair.end());
    std::fill(changed.begin(), changed.end(), 0);
    for (size_t c = 0; c < nc; ++c) prev_keep[c] = S[c].keep;
    for (const auto& [c, u, v] : repair) {  // spans of one curve are disjoint: repairs do not interfere
      Simplifier& s = S[c];
      const Index m = s.farthest_inside(u, v);
      if (m < 0) continue;
      s.keep[uz(m % s.n)] = 1;
      s.refine(u, m);
      s.refine(m, v);
      changed[c] = 1;
      ++st.crossing_repairs;
    }
  }
  for (const Curve& c : out) st.points_out += static_cast<Index>(c.points.size());
  if (stats) *stats = st;
  return out;
}

Index remove_points_near_other_curves(std::vector<Curve>& curves, double distance) {
  if (!(distance > 0)) return 0;
  struct Work {
    Index n = 0;
    std::vector<Index> prv, nxt;
    std::vector<char> alive;
    Index count = 0;
    std::vector<double> cum;
    double length = 0;
  };
  struct Entry {
    size_t curve;
    Index i, j;
  };
  const size_t nc = curves.size();
  std::vector<Work> W(nc);
  bool any_point = false;
  double xmin = 0, xmax = 0, ymin = 0, ymax = 0, ext = 0;
  Index nseg = 0;
  for (size_t c = 0; c < nc; ++c) {
    const Curve& cv = curves[c];
    check_fixed(cv, "remove_points_near_other_curves");
    Work& w = W[c];
    w.n = static_cast<Index>(cv.points.size());
    w.prv.resize(uz(w.n));
    w.nxt.resize(uz(w.n));
    w.alive.assign(uz(w.n), 1);
    w.count = w.n;
    w.cum = cumulative_length(cv);
    w.length = w.n > 0 ? w.cum.back() : 0;
    for (Index i = 0; i < w.n; ++i) {
      w.prv[uz(i)] = i > 0 ? i - 1 : (cv.closed ? w.n - 1 : -1);
      w.nxt[uz(i)] = i + 1 < w.n ? i + 1 : (cv.closed ? 0 : -1);
      const Vec2& p = cv.points[uz(i)];
      if (!any_point) {
        xmin = xmax = p.x();
        ymin = ymax = p.y();
        any_point = true;
      }
      xmin = std::min(xmin, p.x());
      xmax = std::max(xmax, p.x());
      ymin = std::min(ymin, p.y());
      ymax = std::max(ymax, p.y());
    }
    for (Index s = 0; s < segment_count(cv); ++s) {
      const Vec2 d = seg_end(cv, s) - cv.points[uz(s)];
      ext += std::max(std::fabs(d.x()), std::fabs(d.y()));
      ++nseg;
    }
  }
  if (nseg == 0) return 0;
  const double span = std::max(xmax - xmin, ymax - ymin);
  const double h = std::max({ext / static_cast<double>(nseg), distance, span * 1e-6, 1e-12});
  const Grid g(xmin, ymin, ymax, h);
  std::unordered_map<std::int64_t, std::vector<Entry>> cells;
  const auto insert = [&](size_t c, Index i, Index j) {
    const Vec2 &a = curves[c].points[uz(i)], &b = curves[c].points[uz(j)];
    g.cover_segment(a, b, kConflictTolerance, [&](std::int64_t k) { cells[k].push_back({c, i, j}); });
  };
  for (size_t c = 0; c < nc; ++c)
    for (Index s = 0; s < segment_count(curves[c]); ++s) insert(c, s, (s + 1) % W[c].n);
  const auto valid = [&](const Entry& e) { return W[e.curve].alive[uz(e.i)] && W[e.curve].nxt[uz(e.i)] == e.j; };
  // Arclength separation between point k and segment (i, j) of the same curve, in the original parametrization.
  const auto separation = [&](const Work& w, bool closed, Index k, Index i, Index j) {
    const double s = w.cum[uz(k)], si = w.cum[uz(i)], sj = w.cum[uz(j)];
    if (!closed) return s < si ? si - s : (s > sj ? s - sj : 0.0);
    const bool inside = i < j ? (s >= si && s <= sj) : (s >= si || s <= sj);
    if (inside) return 0.0;
    const auto cyc = [&](double x, double y) { return std::min(std::fabs(x - y), w.length - std::fabs(x - y)); };
    return std::min(cyc(s, si), cyc(s, sj));
  };

  Index removed = 0;
  std::vector<std::int64_t> keys;
  for (bool progress = true; progress;) {
    progress = false;
    for (size_t c = 0; c < nc; ++c) {
      Curve& cv = curves[c];
      Work& w = W[c];
      for (Index k = 0; k < w.n; ++k) {
        if (!w.alive[uz(k)]) continue;
        if (!cv.fixed.empty() && cv.fixed[uz(k)]) continue;
        if (!cv.closed && (k == 0 || k == w.n - 1)) continue;
        if (cv.closed && w.count <= 3) break;
        const Vec2& p = cv.points[uz(k)];
        bool near = false;
        keys.clear();
        g.cover_box(p.x() - distance, p.y() - distance, p.x() + distance, p.y() + distance,
                    [&](std::int64_t key) { keys.push_back(key); });
        for (std::int64_t key : keys) {
          const auto it = cells.find(key);
          if (it == cells.end()) continue;
          for (const Entry& e : it->second) {
            if (!valid(e)) continue;
            if (e.curve == c && (e.i == k || e.j == k || separation(w, cv.closed, k, e.i, e.j) <= 2 * distance))
              continue;
            const Curve& other = curves[e.curve];
            if (point_segment_distance(p, other.points[uz(e.i)], other.points[uz(e.j)]) < distance) {
              near = true;
              break;
            }
          }
          if (near) break;
        }
        if (!near) continue;
        const Index a = w.prv[uz(k)], b = w.nxt[uz(k)];
        const Vec2 &A = cv.points[uz(a)], &B = cv.points[uz(b)];
        bool conflict = false;
        keys.clear();
        g.cover_segment(A, B, kConflictTolerance, [&](std::int64_t key) { keys.push_back(key); });
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        for (std::int64_t key : keys) {
          const auto it = cells.find(key);
          if (it == cells.end()) continue;
          for (const Entry& e : it->second) {
            if (!valid(e)) continue;
            if (e.curve == c && (e.i == k || e.j == k)) continue;  // the two segments being replaced
            const Curve& other = curves[e.curve];
            if (segments_conflict(A, B, other.points[uz(e.i)], other.points[uz(e.j)], kConflictTolerance)) {
              conflict = true;
              break;
            }
          }
          if (conflict) break;
        }
        if (conflict) continue;
        w.alive[uz(k)] = 0;
        w.nxt[uz(a)] = b;
        w.prv[uz(b)] = a;
        --w.count;
        insert(c, a, b);
        ++removed;
        progress = true;
      }
    }
  }

  for (size_t c = 0; c < nc; ++c) {
    Curve& cv = curves[c];
    const Work& w = W[c];
    if (w.count == w.n) continue;
    Curve r;
    r.closed = cv.closed;
    for (Index i = 0; i < w.n; ++i) {
      if (!w.alive[uz(i)]) continue;
      r.points.push_back(cv.points[uz(i)]);
      if (!cv.fixed.empty()) r.fixed.push_back(cv.fixed[uz(i)]);
    }
    cv = std::move(r);
  }
  return removed;
}

}  // namespace inflatable::geometry
