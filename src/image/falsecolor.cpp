#include "image/falsecolor.h"

#include "core/error.h"
#include "image/png.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wsign-compare"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop

namespace hrad {

namespace {

// matplotlib's viridis (sRGB-encoded), interpolated from its 256-entry table at t = i / 32
constexpr int kViridisSegments = 32;
constexpr std::array<std::array<double, 3>, kViridisSegments + 1> kViridis = {{
    {0.267004, 0.004874, 0.329415}, {0.276987, 0.050151, 0.375542}, {0.282302, 0.094624, 0.417024},
    {0.282902, 0.135449, 0.453035}, {0.278919, 0.174879, 0.482972}, {0.270788, 0.213324, 0.506643},
    {0.259266, 0.250672, 0.524378}, {0.245374, 0.286704, 0.536971}, {0.230223, 0.321297, 0.545488},
    {0.214836, 0.354470, 0.551027}, {0.199995, 0.386377, 0.554533}, {0.186132, 0.417256, 0.556682},
    {0.173302, 0.447386, 0.557850}, {0.161265, 0.477036, 0.558125}, {0.149668, 0.506440, 0.557329},
    {0.138415, 0.535767, 0.555090}, {0.128148, 0.565107, 0.550893}, {0.120875, 0.594465, 0.544158},
    {0.120325, 0.623765, 0.534308}, {0.130961, 0.652859, 0.520817}, {0.155378, 0.681539, 0.503240},
    {0.192974, 0.709556, 0.481231}, {0.241467, 0.736626, 0.454543}, {0.298636, 0.762445, 0.423019},
    {0.362859, 0.786695, 0.386589}, {0.432985, 0.809056, 0.345271}, {0.508094, 0.829231, 0.299221},
    {0.587266, 0.846982, 0.248871}, {0.669358, 0.862217, 0.195444}, {0.752867, 0.875089, 0.142650},
    {0.835913, 0.886110, 0.102462}, {0.916550, 0.896130, 0.100822}, {0.993248, 0.906157, 0.143936},
}};

RGB viridisNode(int i) {
  return {kViridis[i][0], kViridis[i][1], kViridis[i][2]};
}

// The value range and its mapping to colormap coordinate t in [0, 1].
struct Scale {
  double lo, hi;
  bool log;

  double t(double v) const {
    if (log) {
      if (!(v > 0.0)) return 0.0;
      return std::clamp((std::log(v) - std::log(lo)) / (std::log(hi) - std::log(lo)), 0.0, 1.0);
    }
    return std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  }
};

Scale chooseScale(const std::vector<float> &values, double lo, double hi, bool logScale) {
  if (lo < hi) {
    if (logScale && lo <= 0.0)
      throw Error("false colour: a log scale needs a positive lower bound (got " +
                  std::to_string(lo) + ")");
    return {lo, hi, logScale};
  }
  // Automatic range from the finite (positive, for log) values
  double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
  for (float v : values) {
    if (!std::isfinite(v) || (logScale && !(v > 0.0f))) continue;
    vmin = std::min(vmin, double(v));
    vmax = std::max(vmax, double(v));
  }
  if (vmin > vmax) return logScale ? Scale{1.0, 10.0, true} : Scale{0.0, 1.0, false};
  if (vmin == vmax)
    return logScale ? Scale{vmin / std::sqrt(10.0), vmax * std::sqrt(10.0), true}
                    : Scale{vmin - 0.5, vmax + 0.5, false};
  return {vmin, vmax, logScale};
}

// The smallest of 1, 2, 5 times a power of ten that is >= x > 0.
double niceCeil(double x) {
  double p = std::pow(10.0, std::floor(std::log10(x)));
  double f = x / p;
  return (f <= 1.0 + 1e-9 ? 1.0 : f <= 2.0 + 1e-9 ? 2.0 : f <= 5.0 + 1e-9 ? 5.0 : 10.0) * p;
}

// Round tick values inside [lo, hi], at most maxTicks (>= 2) of them.
std::vector<double> chooseTicks(const Scale &s, int maxTicks) {
  std::vector<double> ticks;
  double slack = 1e-9 * (s.hi - s.lo);
  if (!s.log) {
    double step = niceCeil((s.hi - s.lo) / double(maxTicks - 1));
    for (double k = std::ceil((s.lo - slack) / step); k * step <= s.hi + slack; k += 1.0)
      ticks.push_back(std::abs(k) < 0.5 ? 0.0 : k * step);
  } else {
    // Decades, thinned to fit; or 1-2-5 values when the range spans less than two decades
    int d0 = int(std::ceil(std::log10(s.lo) - 1e-9)), d1 = int(std::floor(std::log10(s.hi) + 1e-9));
    int count = d1 - d0 + 1;
    if (count >= 2) {
      int stride = (count + maxTicks - 1) / maxTicks;
      for (int d = d0; d <= d1; d += stride) ticks.push_back(std::pow(10.0, d));
    } else {
      for (int d = d0 - 1; d <= d1; ++d)
        for (double m : {1.0, 2.0, 5.0}) {
          double v = m * std::pow(10.0, d);
          if (v >= s.lo * (1 - 1e-9) && v <= s.hi * (1 + 1e-9)) ticks.push_back(v);
        }
      if (int(ticks.size()) > maxTicks) ticks.clear();
    }
  }
  if (ticks.size() < 2) ticks = {s.lo, s.hi};
  return ticks;
}

std::string formatTick(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// stb_easy_font covers printable ASCII only.
std::string printable(const std::string &text) {
  std::string out = text;
  for (char &c : out)
    if (c < 32 || c > 126) c = '?';
  return out;
}

int textWidth(const std::string &text) {
  std::string t = printable(text);
  return stb_easy_font_width(t.data());
}

// Draws text with its top-left corner at (x, y), each font unit a scale x scale block.
void drawText(Image &img, int x, int y, int scale, const std::string &text, const RGB &linear) {
  std::string t = printable(text);
  std::vector<char> buffer(400 * (t.size() + 1));
  int quads = stb_easy_font_print(0.0f, 0.0f, t.data(), nullptr, buffer.data(), int(buffer.size()));
  for (int q = 0; q < quads; ++q) {
    const float *v0 = reinterpret_cast<const float *>(buffer.data() + 64 * q);
    const float *v2 = reinterpret_cast<const float *>(buffer.data() + 64 * q + 32);
    int x0 = x + scale * int(std::lround(v0[0])), x1 = x + scale * int(std::lround(v2[0]));
    int y0 = y + scale * int(std::lround(v0[1])), y1 = y + scale * int(std::lround(v2[1]));
    for (int py = std::max(y0, 0); py < std::min(y1, img.height); ++py)
      for (int px = std::max(x0, 0); px < std::min(x1, img.width); ++px)
        img.setPixel(px, py, linear);
  }
}

RGB displayToLinear(const RGB &c) {
  return {srgbDecode(c.r), srgbDecode(c.g), srgbDecode(c.b)};
}

}  // namespace

RGB viridis(double t) {
  double x = std::clamp(std::isnan(t) ? 0.0 : t, 0.0, 1.0) * kViridisSegments;
  int i = std::min(int(x), kViridisSegments - 1);
  double f = x - i;
  return (1.0 - f) * viridisNode(i) + f * viridisNode(i + 1);
}

double viridisInverse(const RGB &srgb) {
  double bestT = 0.0, bestDist = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kViridisSegments; ++i) {
    RGB a = viridisNode(i), d = viridisNode(i + 1) - a;
    double f = std::clamp(glm::dot(srgb - a, d) / glm::dot(d, d), 0.0, 1.0);
    RGB e = a + f * d - srgb;
    double dist = glm::dot(e, e);
    if (dist < bestDist) {
      bestDist = dist;
      bestT = (i + f) / kViridisSegments;
    }
  }
  return bestT;
}

Image falseColor(const std::vector<float> &values, int w, int h, double lo, double hi,
                 bool logScale, const std::string &unitLabel) {
  HRAD_CHECK(w >= 1 && h >= 1 && values.size() == size_t(w) * size_t(h));
  Scale scale = chooseScale(values, lo, hi, logScale);

  // Legend layout, in output pixels
  int s = h >= 512 ? 2 : 1;
  int outHeight = std::max(h, 80);
  int margin = 6 * s, barWidth = 12 * s, tickLength = 4 * s, lineHeight = 12 * s;
  int barTop = margin + lineHeight, barBottom = outHeight - margin - 4 * s;
  int barHeight = barBottom - barTop;
  int maxTicks = std::max(2, barHeight / lineHeight);
  std::vector<double> ticks = chooseTicks(scale, maxTicks);
  int labelWidth = 0;
  for (double v : ticks) labelWidth = std::max(labelWidth, textWidth(formatTick(v)));
  int panelWidth = std::max(margin + barWidth + tickLength + 4 * s + s * labelWidth + margin,
                            2 * margin + s * textWidth(unitLabel));

  Image img(w + panelWidth, outHeight);
  // Map area: NaN is "no data" (black)
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float v = values[size_t(y) * size_t(w) + size_t(x)];
      if (!std::isnan(v)) img.setPixel(x, y, displayToLinear(viridis(scale.t(v))));
    }

  // Colour bar, high values on top
  int barX = w + margin;
  for (int y = barTop; y < barBottom; ++y) {
    RGB c = displayToLinear(viridis(1.0 - (y + 0.5 - barTop) / barHeight));
    for (int x = barX; x < barX + barWidth; ++x) img.setPixel(x, y, c);
  }

  // Ticks, labels and the unit
  const RGB white(1.0);
  for (double v : ticks) {
    int y = std::clamp(barTop + int(std::lround((1.0 - scale.t(v)) * barHeight)), barTop,
                       barBottom - s);
    for (int dy = 0; dy < s; ++dy)
      for (int x = barX + barWidth; x < barX + barWidth + tickLength; ++x)
        img.setPixel(x, y + dy, white);
    drawText(img, barX + barWidth + tickLength + 4 * s, y - 4 * s, s, formatTick(v), white);
  }
  drawText(img, w + margin, margin, s, unitLabel, white);
  return img;
}

}  // namespace hrad
