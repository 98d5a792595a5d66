// Image: a linear RGB raster plus optional named layers (irradiance, element id, depth, normal).
//
// Units: `rgb` holds linear radiance L (W sr^-1 m^-2) unless the producer says otherwise (a
// false-colour view stores display colours decoded to linear, so writePNG shows them as is).
// Layout: row-major, top row first, x to the right; 3 floats per pixel (R, G, B). A Layer holds
// `channels` interleaved floats per pixel in the same order.
// Invariants: width, height >= 0; rgb.size() == 3 * width * height; every layer's
// data.size() == channels * width * height. No file-format types appear here: exr.h and png.h do
// the I/O.
#pragma once

#include "core/color.h"

#include <cstddef>
#include <string>
#include <vector>

namespace hrad {

// An extra per-pixel quantity stored beside the RGB radiance. In an EXR file the layer "name" with
// 3 channels is stored as channels name.R, name.G, name.B (see layerChannelNames).
struct Layer {
  std::string name;         // e.g. "irradiance", "element", "depth", "normal"; non-empty, no '.'
  int channels = 1;         // 1..4 floats per pixel
  std::vector<float> data;  // channels * width * height, interleaved
  // Keep 32-bit floats even when the file is written as half (ids, depth): half floats hold
  // integers exactly only up to 2048.
  bool alwaysFloat = false;

  float &at(int x, int y, int width, int c) {
    return data[(size_t(y) * size_t(width) + size_t(x)) * size_t(channels) + size_t(c)];
  }
  float at(int x, int y, int width, int c) const {
    return data[(size_t(y) * size_t(width) + size_t(x)) * size_t(channels) + size_t(c)];
  }
};

// EXR channel suffixes of a layer with n channels: 1 -> Y; 2 -> R G; 3 -> R G B; 4 -> R G B A.
std::vector<std::string> layerChannelNames(int channels);

struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;     // 3 * width * height, linear
  std::vector<Layer> layers;  // optional, names unique

  Image() = default;
  // A black image; width, height >= 0.
  Image(int w, int h);

  size_t pixelCount() const { return size_t(width) * size_t(height); }
  size_t index(int x, int y) const { return size_t(y) * size_t(width) + size_t(x); }

  RGB pixel(int x, int y) const {
    const float *p = &rgb[3 * index(x, y)];
    return {p[0], p[1], p[2]};
  }
  void setPixel(int x, int y, const RGB &c) {
    float *p = &rgb[3 * index(x, y)];
    p[0] = float(c.r);
    p[1] = float(c.g);
    p[2] = float(c.b);
  }

  // Appends a zero-filled layer (replacing one of the same name) and returns it. The reference
  // is invalidated by the next addLayer (layers is a vector): add all layers, then fill them.
  Layer &addLayer(const std::string &name, int channels, bool alwaysFloat = false);
  const Layer *findLayer(const std::string &name) const;
  Layer *findLayer(const std::string &name);

  // Mean of rgb per channel over all pixels, accumulated in double; 0 for an empty image.
  RGB mean() const;
  // Mean of one channel of a layer; throws hrad::Error if the layer or channel does not exist.
  double layerMean(const std::string &name, int channel) const;

  // HRAD_CHECKs the size invariants above.
  void checkInvariants() const;
};

}  // namespace hrad
