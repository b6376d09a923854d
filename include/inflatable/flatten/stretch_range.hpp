// Admissible stretch range of the flattening from the channel geometry (paper sec. 3.1-3.2, ALGORITHMS.md
// 2.1). A channel network with wall-centre spacing S (mm) and wall (fused) width d contracts across the
// channels by ((2/pi) w + d) / (w + d), w = S - d; the flattening's stretch sigma_0 is its reciprocal:
//   sigma_0(f) = 1 / ((2/pi)(1 - f) + f),  f = d / S the wall fraction.
// (In the canonical units of the stripe texture, spacing 2 pi and wall width c = 2 pi f, this is
// 2 pi / (c + (2/pi)(2 pi - c)).) Wider walls contract less, so sigma_min comes from the largest wall
// fraction and sigma_max from the smallest one; the smallest usable fraction is also bounded below by the
// fabrication's minimum seam width d_min / S. Zero-width walls give the absolute limit pi / 2.
#pragma once
#include <string>

namespace inflatable::flatten {

double stretch_from_wall_fraction(double f);  // f in [0, 1]
double wall_fraction_from_stretch(double s);  // inverse, s in [1, pi/2]

struct ChannelGeometry {
  double spacing_mm = 20.0;        // wall centre to wall centre
  double min_seam_mm = 1.0;        // narrowest fused seam the fabrication can make
  double wall_fraction_min = 0.1;  // allowed wall widths as fractions of the spacing
  double wall_fraction_max = 0.2;
};

struct StretchRange {
  double sigma_min = 1, sigma_max = 1;
  double wall_fraction_min = 0, wall_fraction_max = 0;  // effective (after the seam bound)
  bool seam_limited = false;                            // the minimum seam raised wall_fraction_min
};

// Throws Error(Config) naming the rule when the geometry is inconsistent (e.g. min > max after the seam
// bound, or the seam wider than the largest allowed wall).
StretchRange stretch_range(const ChannelGeometry& g, const std::string& source);

}  // namespace inflatable::flatten
