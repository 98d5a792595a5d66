#include "scene/texturing.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

namespace hrad {

namespace {

// Index of the texel holding texture coordinate t' (already transformed) along an axis of n
// texels, wrapped; `flip`: the axis runs from v = 1 at index 0 (image rows).
int wrapIndex(double t, int n, bool flip) {
  double x = flip ? -t * n : t * n;
  x -= std::floor(x / n) * n;
  return std::clamp(int(x), 0, n - 1);
}

// Sutherland-Hodgman clip of a polygon to one side of an axis-parallel line: keeps
// sign * (p[axis] - at) >= 0. Exact in area for any simple polygon (concave ones may keep
// zero-area bridges, which add nothing).
void clipHalf(const std::vector<Vec2> &in, int axis, double at, double sign,
              std::vector<Vec2> &out) {
  out.clear();
  const size_t n = in.size();
  for (size_t i = 0; i < n; ++i) {
    const Vec2 &a = in[i], &b = in[(i + 1) % n];
    const double da = sign * (a[axis] - at), db = sign * (b[axis] - at);
    if (da >= 0.0) out.push_back(a);
    if ((da >= 0.0) != (db >= 0.0)) {
      const double t = da / (da - db);
      Vec2 p = a + t * (b - a);
      p[axis] = at;
      out.push_back(p);
    }
  }
}

double polygonArea(const std::vector<Vec2> &p) {
  double a = 0.0;
  for (size_t i = 0; i < p.size(); ++i) a += cross2(p[i], p[(i + 1) % p.size()]);
  return 0.5 * a;
}

// The texels of one axis that a range [lo, hi] (level-0 texel units, unwrapped) meets at a level
// whose texels are `step` level-0 texels wide: each one's unwrapped interval and its index.
struct Slab {
  double lo, hi;
  int index;
};
void slabs(double lo, double hi, int n0, int step, int nLevel, std::vector<Slab> &out) {
  out.clear();
  const int64_t t0 = int64_t(std::floor(lo / n0)), t1 = int64_t(std::floor(hi / n0));
  for (int64_t t = t0; t <= t1; ++t) {
    const double base = double(t) * n0;
    const int k0 = std::max(0, int(std::floor((lo - base) / step)));
    const int k1 = std::min(nLevel - 1, int(std::floor((hi - base) / step)));
    for (int k = k0; k <= k1; ++k)
      out.push_back({base + double(k) * step, base + double(std::min((k + 1) * step, n0)), k});
  }
}

}  // namespace

struct SurfaceTextures::Surface {
  int width = 0, height = 0;  // level 0
  Vec2 scale{1.0}, offset{0.0};
  bool holes = false;
  struct Level {
    int width, height, step;    // step: level-0 texels per texel side
    std::vector<float> texels;  // 4 per texel: rho * coverage (RGB), coverage
  };
  std::vector<Level> levels;

  Vec2 transformed(const Vec2 &uv) const { return uv * scale + offset; }

  TexelMean texel(int level, int x, int y) const {
    const Level &l = levels[size_t(level)];
    const float *t = &l.texels[4 * (size_t(y) * size_t(l.width) + size_t(x))];
    return {RGB(t[0], t[1], t[2]), double(t[3])};
  }

  void buildPyramid() {
    while (levels.back().width > 1 || levels.back().height > 1) {
      const Level &f = levels.back();
      Level c{(f.width + 1) / 2, (f.height + 1) / 2, f.step * 2, {}};
      c.texels.assign(4 * size_t(c.width) * size_t(c.height), 0.0f);
      // Children weighted by their extent in level-0 texels (the last row or column of a level
      // may be narrower)
      auto extent = [&](int k, int n0) {
        return double(std::min((k + 1) * f.step, n0) - k * f.step);
      };
      for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x) {
          double acc[4] = {0, 0, 0, 0}, w = 0.0;
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
              const int fx = 2 * x + dx, fy = 2 * y + dy;
              if (fx >= f.width || fy >= f.height) continue;
              const double a = extent(fx, width) * extent(fy, height);
              const float *t = &f.texels[4 * (size_t(fy) * size_t(f.width) + size_t(fx))];
              for (int k = 0; k < 4; ++k) acc[k] += a * t[k];
              w += a;
            }
          float *o = &c.texels[4 * (size_t(y) * size_t(c.width) + size_t(x))];
          for (int k = 0; k < 4; ++k) o[k] = float(acc[k] / w);
        }
      levels.push_back(std::move(c));
    }
  }
};

SurfaceTextures::SurfaceTextures(const Scene &scene) : scene_(&scene) {
  surfaceOf_.assign(scene.materials.size(), -1);
  // Materials that read the same maps the same way share one surface
  using Key = std::tuple<int32_t, double, double, double, double, int32_t, double, double, double,
                         double, bool, double, double, double, double>;
  std::map<Key, int32_t> shared;
  auto valid = [&](const TextureMap &m) {
    return m.texture >= 0 && size_t(m.texture) < scene.textures.size();
  };
  for (size_t mi = 0; mi < scene.materials.size(); ++mi) {
    const Material &m = scene.materials[mi];
    const bool diffuse = valid(m.diffuseMap), alpha = valid(m.alphaMap);
    const bool alphaFromDiffuse = !alpha && diffuse && m.alphaFromDiffuse;
    if (!diffuse && !alpha) continue;
    const RGB kd = glm::clamp(m.reflectance, RGB(0.0), RGB(1.0));
    Key key{diffuse ? m.diffuseMap.texture : -1,
            m.diffuseMap.scale.x,
            m.diffuseMap.scale.y,
            m.diffuseMap.offset.x,
            m.diffuseMap.offset.y,
            alpha ? m.alphaMap.texture : -1,
            m.alphaMap.scale.x,
            m.alphaMap.scale.y,
            m.alphaMap.offset.x,
            m.alphaMap.offset.y,
            alphaFromDiffuse,
            m.alphaCutoff,
            kd.r,
            kd.g,
            kd.b};
    if (auto it = shared.find(key); it != shared.end()) {
      surfaceOf_[mi] = it->second;
      continue;
    }
    const TextureMap &gridMap = diffuse ? m.diffuseMap : m.alphaMap;
    const Texture &grid = scene.textures[size_t(gridMap.texture)];
    auto s = std::make_unique<Surface>();
    s->width = grid.width;
    s->height = grid.height;
    s->scale = gridMap.scale;
    s->offset = gridMap.offset;
    Surface::Level l0{grid.width, grid.height, 1, {}};
    const size_t n = size_t(grid.width) * size_t(grid.height);
    l0.texels.resize(4 * n);
    const Texture *alphaTex = alpha ? &scene.textures[size_t(m.alphaMap.texture)] : nullptr;
    const bool sameGrid = alphaTex && alphaTex->width == grid.width &&
                          alphaTex->height == grid.height && m.alphaMap.scale == gridMap.scale &&
                          m.alphaMap.offset == gridMap.offset;
    for (int y = 0; y < grid.height; ++y)
      for (int x = 0; x < grid.width; ++x) {
        const size_t i = size_t(y) * size_t(grid.width) + size_t(x);
        RGB rho = kd;
        if (diffuse) rho *= RGB(grid.rgba[4 * i], grid.rgba[4 * i + 1], grid.rgba[4 * i + 2]);
        rho = glm::clamp(rho, RGB(0.0), RGB(kMaxTexturedReflectance));
        double cover = 1.0;
        if (alphaTex) {
          size_t j = i;
          if (!sameGrid) {
            // The alpha map's texel under this texel's centre
            const Vec2 t((x + 0.5) / grid.width, 1.0 - (y + 0.5) / grid.height);
            Vec2 uv = (t - gridMap.offset) / gridMap.scale;
            Vec2 ta = uv * m.alphaMap.scale + m.alphaMap.offset;
            j = size_t(wrapIndex(ta.y, alphaTex->height, true)) * size_t(alphaTex->width) +
                size_t(wrapIndex(ta.x, alphaTex->width, false));
          }
          cover = alphaTex->hasAlpha ? alphaTex->rgba[4 * j + 3] : alphaTex->rgba[4 * j];
        } else if (alphaFromDiffuse) {
          cover = grid.rgba[4 * i + 3];
        }
        const float mask = cover >= m.alphaCutoff ? 1.0f : 0.0f;
        s->holes = s->holes || mask == 0.0f;
        float *o = &l0.texels[4 * i];
        o[0] = float(rho.r) * mask, o[1] = float(rho.g) * mask, o[2] = float(rho.b) * mask;
        o[3] = mask;
      }
    s->levels.push_back(std::move(l0));
    s->buildPyramid();
    auto index = int32_t(surfaces_.size());
    surfaces_.push_back(std::move(s));
    shared.emplace(key, index);
    surfaceOf_[mi] = index;
  }
}

SurfaceTextures::~SurfaceTextures() = default;

bool SurfaceTextures::hasHoles(const Patch &patch) const {
  const int32_t s = surfaceOf_[patch.material];
  return s >= 0 && surfaces_[size_t(s)]->holes;
}

TexelMean SurfaceTextures::textureMean(const Patch &patch) const {
  const Surface &s = *surfaces_[size_t(surfaceOf_[patch.material])];
  return s.texel(int(s.levels.size()) - 1, 0, 0);
}

TexelMean SurfaceTextures::at(const Patch &patch, const Vec2 &q) const {
  const Surface &s = *surfaces_[size_t(surfaceOf_[patch.material])];
  if (!patch.hasUvs()) return textureMean(patch);
  const Vec2 t = s.transformed(patch.uvAt(q));
  return s.texel(0, wrapIndex(t.x, s.width, false), wrapIndex(t.y, s.height, true));
}

TexelMean SurfaceTextures::mean(const Patch &patch,
                                const std::vector<std::vector<Vec2>> &rings) const {
  const Surface &s = *surfaces_[size_t(surfaceOf_[patch.material])];
  if (!patch.hasUvs() || rings.empty()) return textureMean(patch);
  // The rings in level-0 texel units, unwrapped (y down the image)
  std::vector<std::vector<Vec2>> texel(rings.size());
  Vec2 lo(1e300), hi(-1e300);
  for (size_t r = 0; r < rings.size(); ++r)
    for (const Vec2 &q : rings[r]) {
      const Vec2 t = s.transformed(patch.uvAt(q));
      const Vec2 p(t.x * s.width, -t.y * s.height);
      texel[r].push_back(p);
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
  if (!(std::isfinite(lo.x) && std::isfinite(lo.y) && std::isfinite(hi.x) && std::isfinite(hi.y)))
    return textureMean(patch);
  const double extent = std::max(hi.x - lo.x, hi.y - lo.y);
  int level = 0;
  while (level + 1 < int(s.levels.size()) &&
         extent > kFootprintTexels * s.levels[size_t(level)].step)
    ++level;
  const Surface::Level &L = s.levels[size_t(level)];
  // A footprint over very many repeats of the texture: its mean is the texture's
  const double repeats = (hi.x - lo.x) / s.width * (hi.y - lo.y) / s.height;
  if (extent > kFootprintTexels * L.step && repeats > kFootprintTexels * kFootprintTexels)
    return textureMean(patch);

  std::vector<Slab> columns, rows;
  slabs(lo.x, hi.x, s.width, L.step, L.width, columns);
  std::vector<std::vector<Vec2>> inColumn;
  std::vector<Vec2> a, b;
  RGB rho(0.0);
  double cover = 0.0, total = 0.0;
  for (const Slab &c : columns) {
    inColumn.clear();
    double ylo = 1e300, yhi = -1e300;
    for (const std::vector<Vec2> &ring : texel) {
      clipHalf(ring, 0, c.lo, 1.0, a);
      clipHalf(a, 0, c.hi, -1.0, b);
      if (b.size() < 3) continue;
      for (const Vec2 &p : b) ylo = std::min(ylo, p.y), yhi = std::max(yhi, p.y);
      inColumn.push_back(b);
    }
    if (inColumn.empty()) continue;
    slabs(ylo, yhi, s.height, L.step, L.height, rows);
    for (const Slab &r : rows) {
      double area = 0.0;
      for (const std::vector<Vec2> &piece : inColumn) {
        clipHalf(piece, 1, r.lo, 1.0, a);
        clipHalf(a, 1, r.hi, -1.0, b);
        if (b.size() >= 3) area += polygonArea(b);
      }
      area = std::abs(area);
      if (area <= 0.0) continue;
      const TexelMean t = s.texel(level, c.index, r.index);
      rho += area * t.reflectance;
      cover += area * t.coverage;
      total += area;
    }
  }
  if (!(total > 0.0)) {
    // A degenerate map (every corner at one texture coordinate): the texel there
    const Vec2 t = s.transformed(patch.uvAt(rings[0][0]));
    return s.texel(0, wrapIndex(t.x, s.width, false), wrapIndex(t.y, s.height, true));
  }
  return {rho / total, cover / total};
}

size_t SurfaceTextures::memoryBytes() const {
  size_t bytes = surfaceOf_.size() * sizeof(int32_t);
  for (const auto &s : surfaces_)
    for (const Surface::Level &l : s->levels) bytes += l.texels.size() * sizeof(float);
  return bytes;
}

}  // namespace hrad
