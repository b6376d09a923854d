#include "inflatable/flatten/stretch_range.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "inflatable/core/error.hpp"

namespace inflatable::flatten {

namespace {
constexpr double kTwoOverPi = 2.0 / M_PI;
}

double stretch_from_wall_fraction(double f) { return 1.0 / (kTwoOverPi * (1.0 - f) + f); }

double wall_fraction_from_stretch(double s) { return (1.0 / s - kTwoOverPi) / (1.0 - kTwoOverPi); }

StretchRange stretch_range(const ChannelGeometry& g, const std::string& source) {
  StretchRange r;
  const double seam_fraction = g.min_seam_mm / g.spacing_mm;
  r.wall_fraction_max = g.wall_fraction_max;
  r.wall_fraction_min = std::max(g.wall_fraction_min, seam_fraction);
  r.seam_limited = seam_fraction > g.wall_fraction_min;
  if (!(r.wall_fraction_min <= r.wall_fraction_max)) {
    std::ostringstream m;
    m << source << ": /channels: the smallest wall fraction ("
      << (r.seam_limited ? "min_seam_mm / spacing_mm = " : "wall_fraction_min = ") << r.wall_fraction_min
      << ") exceeds wall_fraction_max = " << r.wall_fraction_max << "; widen the spacing or the wall range";
    throw_config(m.str());
  }
  r.sigma_min = stretch_from_wall_fraction(r.wall_fraction_max);
  r.sigma_max = stretch_from_wall_fraction(r.wall_fraction_min);
  return r;
}

}  // namespace inflatable::flatten
