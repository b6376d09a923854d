#include "inflatable/flatten/flatten_svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

namespace inflatable::flatten {

namespace {

std::string rgb(double r, double g, double b) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", int(std::clamp(r, 0.0, 1.0) * 255 + 0.5),
                int(std::clamp(g, 0.0, 1.0) * 255 + 0.5), int(std::clamp(b, 0.0, 1.0) * 255 + 0.5));
  return buf;
}

// Continuous ramp over [sigma_min - span/2, sigma_max + span/2] (span = sigma_max - sigma_min): dark blue,
// cyan at sigma_min, green in the middle, yellow at sigma_max, red; clamped beyond.
std::string colour(double s, const StretchRange& r) {
  const double span = std::max(r.sigma_max - r.sigma_min, 1e-6);
  const double t = std::clamp((s - (r.sigma_min - 0.5 * span)) / (2.0 * span), 0.0, 1.0);
  static const double stops[5][3] = {{0.05, 0.15, 0.6}, {0.2, 0.8, 0.95}, {0.25, 0.7, 0.2}, {0.95, 0.85, 0.1}, {0.75, 0.05, 0.05}};
  const double x = 4.0 * t;
  const int k = std::min(3, static_cast<int>(x));
  const double u = x - k;
  return rgb(stops[k][0] + u * (stops[k + 1][0] - stops[k][0]), stops[k][1] + u * (stops[k + 1][1] - stops[k][1]),
             stops[k][2] + u * (stops[k + 1][2] - stops[k][2]));
}

}  // namespace

void write_flatten_svg(std::ostream& out, const MatX2& uv, const MatX3i& F, const VecX& sigma0, const VecX& angle,
                       const StretchRange& range, double spacing_mm) {
  const Vec2 lo = uv.colwise().minCoeff().transpose(), hi = uv.colwise().maxCoeff().transpose();
  const double margin = 0.05 * std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const double bar_h = 0.06 * (hi.y() - lo.y()) + 4.0;
  const double W = hi.x() - lo.x() + 2 * margin, H = hi.y() - lo.y() + 3 * margin + bar_h;
  // SVG y grows downwards: y_svg = hi.y + margin - v.
  auto X = [&](double u) { return u - lo.x() + margin; };
  auto Y = [&](double v) { return hi.y() + margin - v; };
  char buf[256];
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  std::snprintf(buf, sizeof buf,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.3fmm\" height=\"%.3fmm\" viewBox=\"0 0 %.4f %.4f\">\n",
                W, H, W, H);
  out << buf;
  out << "<title>inflatable flatten: sigma_0 and channel directions (units: mm, 1:1)</title>\n";
  out << "<g id=\"faces\" stroke-width=\"0.05\">\n";
  for (Index f = 0; f < F.rows(); ++f) {
    const std::string c = colour(sigma0[f], range);
    std::snprintf(buf, sizeof buf, "<path d=\"M%.3f %.3fL%.3f %.3fL%.3f %.3fZ\" fill=\"%s\" stroke=\"%s\"/>\n",
                  X(uv(F(f, 0), 0)), Y(uv(F(f, 0), 1)), X(uv(F(f, 1), 0)), Y(uv(F(f, 1), 1)), X(uv(F(f, 2), 0)),
                  Y(uv(F(f, 2), 1)), c.c_str(), c.c_str());
    out << buf;
  }
  out << "</g>\n";
  // One stroke per grid cell of half a spacing: the face whose centroid is nearest the cell centre.
  const double cell = 0.5 * spacing_mm;
  std::map<std::pair<long, long>, std::pair<double, Index>> best;
  for (Index f = 0; f < F.rows(); ++f) {
    const Vec2 ctr = (uv.row(F(f, 0)) + uv.row(F(f, 1)) + uv.row(F(f, 2))).transpose() / 3.0;
    const long i = static_cast<long>(std::floor((ctr.x() - lo.x()) / cell));
    const long j = static_cast<long>(std::floor((ctr.y() - lo.y()) / cell));
    const Vec2 cc(lo.x() + (i + 0.5) * cell, lo.y() + (j + 0.5) * cell);
    const double d = (ctr - cc).squaredNorm();
    auto it = best.find({i, j});
    if (it == best.end() || d < it->second.first) best[{i, j}] = {d, f};
  }
  out << "<g id=\"channel_directions\" stroke=\"#000000\" stroke-width=\"" << 0.04 * spacing_mm
      << "\" stroke-linecap=\"round\">\n";
  for (const auto& kv : best) {
    const Index f = kv.second.second;
    const Vec2 ctr = (uv.row(F(f, 0)) + uv.row(F(f, 1)) + uv.row(F(f, 2))).transpose() / 3.0;
    const Vec2 d = 0.35 * cell * Vec2(std::cos(angle[f]), std::sin(angle[f]));
    std::snprintf(buf, sizeof buf, "<line x1=\"%.3f\" y1=\"%.3f\" x2=\"%.3f\" y2=\"%.3f\"/>\n", X(ctr.x() - d.x()),
                  Y(ctr.y() - d.y()), X(ctr.x() + d.x()), Y(ctr.y() + d.y()));
    out << buf;
  }
  out << "</g>\n";
  // Colour bar: from sigma_min - span/2 to sigma_max + span/2, the range bounds marked at 1/4 and 3/4.
  const double span = range.sigma_max - range.sigma_min;
  const double bx = margin, by = H - margin - bar_h, bw = W - 2 * margin;
  const int steps = 60;
  out << "<g id=\"colour_bar\">\n";
  for (int k = 0; k < steps; ++k) {
    const double s = range.sigma_min - 0.5 * span + (k + 0.5) / steps * 2 * span;
    std::snprintf(buf, sizeof buf, "<rect x=\"%.3f\" y=\"%.3f\" width=\"%.3f\" height=\"%.3f\" fill=\"%s\"/>\n",
                  bx + k * bw / steps, by, bw / steps + 0.01, 0.5 * bar_h, colour(s, range).c_str());
    out << buf;
  }
  const double fs = 0.3 * bar_h;
  for (int k = 0; k < 2; ++k) {
    const double xk = bx + (k == 0 ? 0.25 : 0.75) * bw;
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.3f\" y1=\"%.3f\" x2=\"%.3f\" y2=\"%.3f\" stroke=\"#000\" stroke-width=\"%.3f\"/>"
                  "<text x=\"%.3f\" y=\"%.3f\" font-size=\"%.3f\" text-anchor=\"middle\" font-family=\"sans-serif\">"
                  "sigma_%s = %.4f</text>\n",
                  xk, by, xk, by + 0.6 * bar_h, 0.02 * bar_h, xk, by + 0.95 * bar_h, fs, k == 0 ? "min" : "max",
                  k == 0 ? range.sigma_min : range.sigma_max);
    out << buf;
  }
  out << "</g>\n</svg>\n";
}

}  // namespace inflatable::flatten
