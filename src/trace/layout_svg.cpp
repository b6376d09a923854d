#include "inflatable/trace/layout_svg.hpp"

#include <Eigen/Geometry>
#include <cstdio>
#include <string>

namespace inflatable::trace {

void write_layout_svg(std::ostream& out, const sheet::Layout& layout, const sheet::SheetMesh& sheet,
                      const std::vector<std::array<double, 2>>& gaps) {
  Eigen::AlignedBox2d box;
  for (const auto& b : layout.boundary)
    for (const Vec2& p : b.points) box.extend(p);
  for (Index v = 0; v < sheet.num_vertices(); ++v) box.extend(Vec2(sheet.V.row(v)));
  const double margin = 5.0;
  const Vec2 lo = box.min() - Vec2::Constant(margin), hi = box.max() + Vec2::Constant(margin);
  const double W = hi.x() - lo.x(), H = hi.y() - lo.y();
  char buf[256];
  auto X = [&](double x) { return x - lo.x(); };
  auto Y = [&](double y) { return hi.y() - y; };
  std::snprintf(buf, sizeof buf,
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.3fmm\" height=\"%.3fmm\" viewBox=\"0 0 %.4f %.4f\">\n",
                W, H, W, H);
  out << buf;
  out << "<title>inflatable layout (units: mm, 1:1)</title>\n";
  out << "<rect x=\"0\" y=\"0\" width=\"" << W << "\" height=\"" << H << "\" fill=\"white\"/>\n";
  // Walls: one path of all wall triangles (a hairline stroke of the same colour hides seams).
  out << "<path id=\"walls\" fill=\"#1f4e8c\" stroke=\"#1f4e8c\" stroke-width=\"0.05\" stroke-linejoin=\"round\" d=\"";
  for (Index f = 0; f < sheet.num_faces(); ++f) {
    if (!sheet.is_wall_face(f)) continue;
    std::snprintf(buf, sizeof buf, "M%.3f %.3fL%.3f %.3fL%.3f %.3fZ", X(sheet.V(sheet.F(f, 0), 0)), Y(sheet.V(sheet.F(f, 0), 1)),
                  X(sheet.V(sheet.F(f, 1), 0)), Y(sheet.V(sheet.F(f, 1), 1)), X(sheet.V(sheet.F(f, 2), 0)),
                  Y(sheet.V(sheet.F(f, 2), 1)));
    out << buf;
  }
  out << "\"/>\n";
  auto polyline = [&](const sheet::Polyline& pl, const char* style) {
    out << "<path " << style << " d=\"";
    for (std::size_t i = 0; i < pl.points.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%s%.3f %.3f", i == 0 ? "M" : "L", X(pl.points[i].x()), Y(pl.points[i].y()));
      out << buf;
    }
    out << (pl.closed ? "Z\"/>\n" : "\"/>\n");
  };
  out << "<g id=\"wall_curves\">\n";
  for (const auto& w : layout.walls) polyline(w, "fill=\"none\" stroke=\"#0b2545\" stroke-width=\"0.15\"");
  out << "</g>\n<g id=\"boundary\">\n";
  for (const auto& b : layout.boundary) polyline(b, "fill=\"none\" stroke=\"black\" stroke-width=\"0.4\"");
  out << "</g>\n<g id=\"gaps\">\n";
  const double r = layout.spacing_mm > 0 ? 0.5 * layout.spacing_mm : 5.0;
  for (const auto& g : gaps) {
    std::snprintf(buf, sizeof buf, "<circle cx=\"%.3f\" cy=\"%.3f\" r=\"%.3f\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"0.4\"/>\n",
                  X(g[0]), Y(g[1]), r);
    out << buf;
  }
  out << "</g>\n</svg>\n";
}

}  // namespace inflatable::trace
