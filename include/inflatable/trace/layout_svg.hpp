// layout.svg: the traced layout 1:1 in mm - wall regions filled (from the sheet mesh's wall triangles),
// wall curves stroked, the sheet boundary outlined, and every gap cut to open a sealed channel circled.
// Opens in any browser or Inkscape; y is flipped so the drawing is not mirrored.
#pragma once
#include <array>
#include <ostream>
#include <vector>

#include "inflatable/sheet/layout.hpp"
#include "inflatable/sheet/sheet_mesh.hpp"

namespace inflatable::trace {

void write_layout_svg(std::ostream& out, const sheet::Layout& layout, const sheet::SheetMesh& sheet,
                      const std::vector<std::array<double, 2>>& gaps);

}  // namespace inflatable::trace
