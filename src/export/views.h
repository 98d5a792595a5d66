// Diagnostic images of the leaf mesh: primary rays through a pinhole camera, each hit looked up
// in the element quadtree (Hierarchy::findLeaf on the hit patch).
//
// Views:
//   wireframe  the leaves flat-shaded with their radiance (display colours as in diagnostics.h),
//              with leaf edges drawn where the pixel centre is within lineHalfWidth pixels (in
//              screen space) of the hit leaf's outline; the outline includes patch borders
//   depth      false colour of the hit leaf's quadtree depth
//   links      false colour of its links, own plus ancestors' (Diagnostics::totalLinks)
//   error      false colour of its error_path (log scale), error / threshold
// False-colour views carry a legend (image/falsecolor.h) and darken the edge pixels.
// Deterministic: one ray per pixel centre, no sampling.
#pragma once

#include "export/diagnostics.h"
#include "image/image.h"
#include "render/camera.h"

#include <cstdint>
#include <string>
#include <vector>

namespace hrad {

enum class DiagView { Wireframe, Depth, Links, Error };
// "wireframe", "depth", "links" or "error"; throws hrad::Error otherwise.
DiagView parseDiagView(const std::string &name);
const char *diagViewName(DiagView view);

struct DiagImage {
  // Display colours decoded to linear: write with writePNG(path, image, ToneMap{}). False-colour
  // views are wider than the camera's raster (legend on the right).
  Image image;
  int width = 0, height = 0;      // the camera's raster
  std::vector<uint8_t> edge;      // width * height: 1 where a leaf edge is drawn
  std::vector<uint32_t> element;  // width * height: the hit leaf, kInvalidId for background
};

// lineHalfWidth: pixels, range (0, 4], default 0.75 (lines about 1.5 px wide). Wider lines read
// better in small images but merge in finely meshed regions.
DiagImage renderDiagnosticView(const Diagnostics &d, const PinholeCamera &camera, DiagView view,
                               double lineHalfWidth = 0.75);

}  // namespace hrad
