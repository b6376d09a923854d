// flatten.svg: the flat map 1:1 in mm, faces coloured by sigma_0 on a continuous ramp (blue below the
// admissible range, cyan at sigma_min, green inside, yellow at sigma_max, red above), short black strokes
// along the channel direction on a grid of half the channel spacing, and a colour bar with the range
// marked. Opens in any browser or Inkscape.
#pragma once
#include <ostream>

#include "inflatable/core/types.hpp"
#include "inflatable/flatten/stretch_range.hpp"

namespace inflatable::flatten {

void write_flatten_svg(std::ostream& out, const MatX2& uv, const MatX3i& F, const VecX& sigma0, const VecX& angle,
                       const StretchRange& range, double spacing_mm);

}  // namespace inflatable::flatten
