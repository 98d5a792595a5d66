// Display output: tone mapping of linear radiance to 8-bit sRGB PNG (through stb), and reading
// PNG back for tests.
//
// Tone mapping is a pure scale followed by the exact piecewise sRGB transfer curve (IEC 61966-2-1)
// and a clamp to [0, 1]; bytes are round(255 * v), no dithering, so output is deterministic.
// Non-finite input maps to 0 (NaN) or 255 (+inf). The false-colour views live in falsecolor.h.
#pragma once

#include "image/falsecolor.h"
#include "image/image.h"

#include <cstdint>
#include <string>
#include <vector>

namespace hrad {

// scale = 2^exposureEV * (autoExposure ? autoKey / Lavg : 1), where Lavg is the log-average
// (geometric mean) of the Rec. 709 luminance over pixels with luminance > 0 (Reinhard et al.
// 2002). The log-average is robust to a few very bright pixels (a visible light source), so the
// scene's typical surface lands near mid-grey. An image without positive pixels gets scale 2^EV.
struct ToneMap {
  double exposureEV = 0.0;    // any real; +1 doubles the linear values before encoding
  bool autoExposure = false;  // default off: absolute radiance, comparable between renders
  double autoKey = 0.18;      // (0, 1]; the linear value Lavg maps to. 0.18: photographic grey
};

// The sRGB transfer function and its inverse on [0, 1] (inputs outside are clamped).
// Linear segment 12.92 x below 0.0031308, 1.055 x^(1/2.4) - 0.055 above.
double srgbEncode(double linear);
double srgbDecode(double encoded);
// round(255 * srgbEncode(clamp(linear, 0, 1))); NaN -> 0, +inf -> 255.
uint8_t linearToSRGB8(double linear);

// The linear factor the tone map applies to every channel of img.
double exposureScale(const Image &img, const ToneMap &toneMap);
// 3 bytes per pixel, row-major, top row first.
std::vector<uint8_t> toneMapToSRGB8(const Image &img, const ToneMap &toneMap);

// Writes the tone-mapped RGB atomically. Throws hrad::Error naming path on failure or for an
// empty image.
void writePNG(const std::string &path, const Image &img, const ToneMap &toneMap);

// Reads an 8-bit PNG (grey, grey+alpha, RGB or RGBA; alpha ignored) and decodes sRGB to linear,
// so readPNG of a file written with ToneMap{} re-encodes to the same bytes. Throws hrad::Error
// naming path for a missing or invalid file.
Image readPNG(const std::string &path);

}  // namespace hrad
