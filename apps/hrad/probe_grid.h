// hrad probe --grid: the points of a calculation plane (a rectangle or a polygon at a height,
// cell centres at a spacing) and the summary lighting designers read off it.
#pragma once

#include "core/math.h"
#include "scene/scene.h"

#include <string>
#include <vector>

namespace hrad::cli {

struct GridSpec {
  std::vector<double> outline;  // horizontal coordinates: 2 corners of a rectangle, or >= 3
                                // vertices of a polygon (u1, v1, u2, v2, ...)
  double height = 0.0;          // along the site's up axis, scene units
  double spacing = 0.0;         // between points, scene units (> 0)
};

// The cell centres of a square lattice of `spacing` over the outline's bounds that lie inside
// it, at `height`, facing up. The horizontal coordinates are the scene coordinates other than
// the up axis in order (x and z for y up), so the site's up must be a coordinate axis. Throws
// hrad::Error for a malformed spec or a plane with no point.
std::vector<Vec3> gridPoints(const GridSpec &spec, const Scene &scene, Vec3 &normal);

struct GridSummary {
  double minLux = 0.0, meanLux = 0.0, maxLux = 0.0;
  double uniformity = 0.0;  // U0 = Emin / Emean
  // Daylight factor 100 E / E_h of the unobstructed sky, when the scene is lit by an overcast
  // sky alone
  bool daylightFactor = false;
  double minDf = 0.0, meanDf = 0.0;
};
GridSummary summarizeGrid(const std::vector<double> &lux, const Scene &scene);

}  // namespace hrad::cli
