// The light-map atlas: charts (groups of coplanar patches sharing one planar parameterization)
// packed into square texture pages.
//
// A root patch is planar, so its 2D frame is an exact, distortion-free parameterization. Patches
// that lie in the same plane (normals within 1 degree, offsets within 1e3 position tolerances:
// the halves of a slightly bent quad), have the same material and share an edge (two edges
// overlapping along a segment longer than the tolerance) on which no other surface stands are
// merged into one chart by union-find: a floor split into quads, or cut into pieces by contact
// splitting along the chords through a box's foot, is one chart without seams. Pieces on either
// side of a wall standing on their shared edge stay apart: in one chart, bilinear filtering would
// blend the texels on both sides and carry light under the wall. The chart's frame is that of its
// lowest-numbered patch, turned in its plane to the patch edge direction that gives the smallest
// bounding rectangle (an in-plane rotation: still exact and distortion-free).
//
// Units: frame coordinates and texelSize in scene units; page coordinates in texels (x to the
// right, y down, top row first: the glTF / image convention). A chart of W x H texels covers the
// frame rectangle [lo, lo + (W, H) * texelSize]; its texel (i, j) (j counted from the bottom of
// the frame, i.e. along the bitangent) is page pixel (x + i, y + H - 1 - j), so the page shows
// the chart as seen from its front. Each chart is surrounded by `padding` free texels.
// Invariants: charts' padded rectangles are disjoint and lie inside their page; every page side
// is a power of two no larger than maxPage; the packing is deterministic.
#pragma once

#include "core/math.h"
#include "scene/scene.h"

#include <cstdint>
#include <vector>

namespace hrad {

struct Chart {
  std::vector<uint32_t> patches;  // ascending; patches[0] provides the frame
  uint32_t material = 0;
  Vec3 origin{0.0}, tangent{1.0, 0.0, 0.0}, bitangent{0.0, 1.0, 0.0}, normal{0.0, 0.0, 1.0};
  // Per patch (same order as `patches`): its polygon in the chart frame, CCW, and per edge
  // (from vertex k to k + 1) whether it lies on the chart's outline (not shared with another
  // patch of this chart).
  std::vector<std::vector<Vec2>> polygons;
  std::vector<std::vector<uint8_t>> outline;
  Bounds2 bounds;               // of the polygons, in the frame
  int width = 0, height = 0;    // texels, >= 1
  int page = -1, x = 0, y = 0;  // top-left texel of the chart (inside the padding) in its page

  Vec3 to3D(const Vec2 &q) const { return origin + q.x * tangent + q.y * bitangent; }
  Vec2 to2D(const Vec3 &p) const {
    Vec3 d = p - origin;
    return {glm::dot(d, tangent), glm::dot(d, bitangent)};
  }
};

struct Atlas {
  double texelSize = 0.0;  // scene units per texel
  int padding = 0;         // free texels around each chart
  std::vector<Chart> charts;
  std::vector<uint32_t> chartOf;  // per patch
  std::vector<int> pageSizes;     // side of each page, texels

  // Continuous page coordinates (texels, y down) of chart-frame point q, and back.
  Vec2 toPage(uint32_t chart, const Vec2 &q) const;
  Vec2 fromPage(uint32_t chart, const Vec2 &pixel) const;
  // The frame point at the centre of chart texel (i, j), j counted from the frame's bottom.
  Vec2 texelCenter(uint32_t chart, int i, int j) const;
  // Normalised texture coordinates in [0, 1]^2 of a world point on a patch (glTF TEXCOORD_1).
  Vec2 uv(uint32_t patch, const Vec3 &p) const;
};

// Groups the scene's patches into charts (union-find as described above). `tolerance`: distance
// below which points coincide, scene units; <= 0 picks 1e-6 of the scene's bounding-box diagonal.
// Charts come ordered by their first patch.
std::vector<Chart> buildCharts(const Scene &scene, double tolerance = 0.0);

// Charts sized at texelSize (> 0, scene units) and packed into pages with a shelf packer sorted by
// height (ties: width, then chart index). maxPage: largest page side, a power of two in
// [16, 16384]; padding in [0, 64]. Throws hrad::Error naming the chart and suggesting a texel size
// if a chart does not fit in a page, or for parameters out of range.
Atlas buildAtlas(const Scene &scene, double texelSize, int padding, int maxPage);

// "<object>#<patch>" of the chart's first patch, for messages and names.
std::string chartName(const Scene &scene, const Chart &chart);

}  // namespace hrad
