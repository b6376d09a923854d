// Layout: the 2D design of an inflatable, in millimetres. It is what `trace` writes and `simulate` reads
// (layout.json), and what a hand-drawn curve file is converted to.
//
// A layout is a planar straight-line graph of polylines: the sheet boundary loops (the outermost closed
// loop is the sheet outline; further boundary loops bound holes) and the wall (fusing) curves, which are
// generic polylines (open or closed) - walls are NOT assumed to be stripes. The polylines cut the sheet
// into regions. Each region is classified by the seed points it contains: a fused (wall) region, a hole,
// or (default, also when it holds a tube seed) an air channel. A curve with channel on both sides is a
// zero-width fusing line.
#pragma once
#include <string>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

struct Polyline {
  std::vector<Vec2> points;  // in order; for a closed polyline the first point is NOT repeated at the end
  bool closed = false;
};

struct Layout {
  std::vector<Polyline> boundary;  // sheet boundary loops (closed); boundary[0] is the outer outline
  std::vector<Polyline> walls;     // wall / fusing curves (open or closed)
  std::vector<Vec2> fused_seeds;   // one point inside each fused region
  std::vector<Vec2> hole_seeds;    // one point inside each hole (cut-out)
  std::vector<Vec2> tube_seeds;    // optional: points inside air channels (unseeded regions are channels)
  double spacing_mm = 0.0;         // channel spacing the layout was traced for (0 = unknown)
  std::string source;              // file the layout came from (for error messages)
};

}  // namespace inflatable::sheet
