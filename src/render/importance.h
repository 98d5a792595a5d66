// The primary rays of a view as initial importance (radiosity/importance.h): where each ray
// meets a front face, weighted so that the view's direct importance density averages 1 over
// the area it sees.
//
// The rays are those of the camera's pixel centres on a grid of at most kMaxRays (the camera's
// resolution, scaled down keeping its aspect ratio when larger): importance needs the share of
// the image each element covers, not every pixel. A ray passes through thin glass (up to 4 panes,
// as the renderer shows what lies beyond), its weight times the glass's transmittance
// (luminance); back faces and misses are black in the image and add nothing. The seen area is
// the sum of the rays' footprints (solid angle times distance squared over the cosine at the
// surface, the cosine taken no smaller than 0.05 so grazing rays do not dominate).
#pragma once

#include "radiosity/importance.h"
#include "render/camera.h"
#include "visibility/visibility.h"

namespace hrad {

constexpr int kMaxImportanceRays = 65536;

// Appends the view's samples to out.samples and `record` (the camera as resolved, with its image
// size) to out.views. A view that meets no front face adds no sample.
void addViewImportance(const Scene &scene, const Visibility &vis, const Camera &record,
                       const PinholeCamera &camera, ViewImportance &out);

}  // namespace hrad
