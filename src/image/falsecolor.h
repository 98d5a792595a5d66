// False-colour views of scalar fields (illuminance, depth, link counts, error) with a legend.
//
// Values map through viridis (perceptually uniform, monotonic in lightness, readable by
// colour-blind viewers; matplotlib's table sampled at 33 points, linear in between, max deviation
// 1.6/255). The result is an Image whose rgb holds the display colours *decoded to linear*, so
// writePNG(path, img, ToneMap{}) shows exactly the colormap; it is not radiance.
#pragma once

#include "core/color.h"
#include "image/image.h"

#include <string>
#include <vector>

namespace hrad {

// The viridis display (sRGB-encoded) colour at t in [0, 1] (clamped): dark purple -> yellow.
RGB viridis(double t);
// The t in [0, 1] whose viridis colour is nearest to an sRGB-encoded colour (for tests and for
// reading values back from a false-colour image).
double viridisInverse(const RGB &srgb);

// A false-colour image of values (w * h, row-major, top row first, w, h >= 1), with a legend
// panel to the right: the colour bar, tick labels (round numbers; decades on a log scale) and
// unitLabel on top, e.g. "irradiance W/m^2". The output is wider than w and at least 80 pixels
// tall (rows below h are background); text doubles in size for h >= 512.
//   lo, hi: the values mapped to the ends of the colormap; values outside are clamped. lo >= hi
//           (e.g. 0, 0) means the range of the finite values (positive ones on a log scale).
//   logScale: map log(value); needs lo > 0 when a range is given; values <= 0 show as the
//             lowest colour. Suits illuminance and error, which span decades.
// NaN values (no data: background) are black. Throws hrad::Error for logScale with lo <= 0 < hi.
Image falseColor(const std::vector<float> &values, int w, int h, double lo, double hi,
                 bool logScale, const std::string &unitLabel);

}  // namespace hrad
