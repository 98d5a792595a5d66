#include "image/image.h"

#include "core/error.h"

namespace hrad {

std::vector<std::string> layerChannelNames(int channels) {
  switch (channels) {
    case 1:
      return {"Y"};
    case 2:
      return {"R", "G"};
    case 3:
      return {"R", "G", "B"};
    case 4:
      return {"R", "G", "B", "A"};
    default:
      HRAD_CHECK(channels >= 1 && channels <= 4);
  }
  return {};
}

Image::Image(int w, int h) : width(w), height(h) {
  HRAD_CHECK(w >= 0 && h >= 0);
  rgb.assign(3 * pixelCount(), 0.0f);
}

Layer &Image::addLayer(const std::string &name, int channels, bool alwaysFloat) {
  HRAD_CHECK(!name.empty() && name.find('.') == std::string::npos);
  HRAD_CHECK(channels >= 1 && channels <= 4);
  Layer layer{name, channels, std::vector<float>(size_t(channels) * pixelCount(), 0.0f),
              alwaysFloat};
  if (Layer *existing = findLayer(name)) {
    *existing = std::move(layer);
    return *existing;
  }
  layers.push_back(std::move(layer));
  return layers.back();
}

const Layer *Image::findLayer(const std::string &name) const {
  for (const Layer &l : layers)
    if (l.name == name) return &l;
  return nullptr;
}

Layer *Image::findLayer(const std::string &name) {
  for (Layer &l : layers)
    if (l.name == name) return &l;
  return nullptr;
}

RGB Image::mean() const {
  RGB sum(0.0);
  size_t n = pixelCount();
  if (n == 0) return sum;
  for (size_t i = 0; i < n; ++i) sum += RGB(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]);
  return sum / double(n);
}

double Image::layerMean(const std::string &name, int channel) const {
  const Layer *layer = findLayer(name);
  if (!layer) throw Error("image has no layer '" + name + "'");
  if (channel < 0 || channel >= layer->channels)
    throw Error("layer '" + name + "' has no channel " + std::to_string(channel));
  size_t n = pixelCount();
  if (n == 0) return 0.0;
  double sum = 0.0;
  for (size_t i = 0; i < n; ++i) sum += layer->data[i * size_t(layer->channels) + size_t(channel)];
  return sum / double(n);
}

void Image::checkInvariants() const {
  HRAD_CHECK(width >= 0 && height >= 0);
  HRAD_CHECK(rgb.size() == 3 * pixelCount());
  for (const Layer &l : layers) {
    HRAD_CHECK(l.channels >= 1 && l.channels <= 4);
    HRAD_CHECK(l.data.size() == size_t(l.channels) * pixelCount());
  }
}

}  // namespace hrad
