#include "bake/bake.h"

#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"
#include "render/smooth.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>

namespace hrad {

namespace {

bool insidePolygon(const std::vector<Vec2> &poly, const Vec2 &q) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 &a = poly[i], &b = poly[j];
    if ((a.y > q.y) != (b.y > q.y) && q.x < (b.x - a.x) * (q.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

Vec2 closestOnSegment(const Vec2 &a, const Vec2 &b, const Vec2 &q) {
  Vec2 d = b - a;
  double len2 = glm::dot(d, d);
  double t = len2 > 0.0 ? std::clamp(glm::dot(q - a, d) / len2, 0.0, 1.0) : 0.0;
  return a + t * d;
}

// The segment ab crosses the open box (lo, hi) (Liang-Barsky)
bool segmentHitsBox(const Vec2 &a, const Vec2 &b, const Vec2 &lo, const Vec2 &hi) {
  double t0 = 0.0, t1 = 1.0;
  Vec2 d = b - a;
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0) {
      if (a[k] <= lo[k] || a[k] >= hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    if (t0 >= t1) return false;
  }
  return true;
}

// The polygon and the box (lo, hi) overlap with positive area
bool overlapsBox(const std::vector<Vec2> &poly, const Vec2 &lo, const Vec2 &hi) {
  if (insidePolygon(poly, 0.5 * (lo + hi))) return true;
  for (size_t k = 0; k < poly.size(); ++k)
    if (segmentHitsBox(poly[k], poly[(k + 1) % poly.size()], lo, hi)) return true;
  return false;
}

// The polygon of the chart containing q, or -1
int containingPolygon(const Chart &c, const Vec2 &q) {
  for (size_t k = 0; k < c.polygons.size(); ++k)
    if (insidePolygon(c.polygons[k], q)) return int(k);
  return -1;
}

Vec2 vertexMean(const std::vector<Vec2> &poly) {
  Vec2 m(0.0);
  for (const Vec2 &v : poly) m += v;
  return m / double(poly.size());
}

}  // namespace

const char *bakeQuantityName(BakeQuantity q) {
  return q == BakeQuantity::Irradiance ? "irradiance" : "radiosity";
}
const char *bakeModeName(BakeMode m) {
  return m == BakeMode::Smooth ? "smooth" : "gather";
}
BakeQuantity parseBakeQuantity(const std::string &name) {
  if (name == "irradiance") return BakeQuantity::Irradiance;
  if (name == "radiosity") return BakeQuantity::Radiosity;
  throw Error("unknown bake quantity '" + name + "' (expected irradiance or radiosity)");
}
BakeMode parseBakeMode(const std::string &name) {
  if (name == "smooth") return BakeMode::Smooth;
  if (name == "gather") return BakeMode::Gather;
  throw Error("unknown bake mode '" + name + "' (expected smooth or gather)");
}

TexelSample texelSample(const Scene &scene, const Visibility *visibility, const Atlas &atlas,
                        uint32_t chart, int i, int j) {
  const Chart &c = atlas.charts[chart];
  const double s = atlas.texelSize;
  const Vec2 centre = atlas.texelCenter(chart, i, j);
  TexelSample out;

  // Coverage: the texel square (shrunk by a hair) overlaps a polygon of the chart
  const Vec2 half(0.5 * s * (1.0 - 1e-9));
  bool covered = false;
  for (size_t pk = 0; pk < c.polygons.size() && !covered; ++pk)
    covered = overlapsBox(c.polygons[pk], centre - half, centre + half);
  if (!covered) return out;

  // Outline edges within half a texel of the centre (the texel square touches them), and the
  // closest outline point
  struct Near {
    double d;
    Vec2 a0, a1, inward;
    int polygon;
  };
  std::vector<Near> near;
  Near closest{std::numeric_limits<double>::infinity(), {}, {}, {}, 0};
  for (size_t pk = 0; pk < c.polygons.size(); ++pk) {
    const auto &poly = c.polygons[pk];
    for (size_t e = 0; e < poly.size(); ++e) {
      if (!c.outline[pk][e]) continue;
      const Vec2 &a0 = poly[e], &a1 = poly[(e + 1) % poly.size()];
      Vec2 dir = a1 - a0;
      Near n{glm::length(closestOnSegment(a0, a1, centre) - centre), a0, a1,
             Vec2(-dir.y, dir.x) / std::max(glm::length(dir), 1e-300), int(pk)};
      if (n.d <= 0.5 * s * (1.0 + 1e-6)) near.push_back(n);
      if (n.d < closest.d) closest = n;
    }
  }
  int k = containingPolygon(c, centre);
  Vec2 q = centre;
  if (k < 0 || !near.empty()) {
    // Clamp onto every touched edge in turn (a corner texel lands on the corner), or onto the
    // closest one, then pull slightly inside
    if (near.empty()) near.push_back(closest);
    std::sort(near.begin(), near.end(), [](const Near &a, const Near &b) { return a.d < b.d; });
    Vec2 inward(0.0);
    for (const Near &n : near) {
      q = closestOnSegment(n.a0, n.a1, q);
      inward += n.inward;
    }
    const Vec2 b = q;
    // At least a few ray epsilons, so a gather there does not see through the neighbour's seam
    const double pull =
        std::min(0.25 * s, std::max(1e-3 * s, visibility ? 4.0 * visibility->epsilon() : 0.0));
    const int kb = near.front().polygon;
    if (glm::length(inward) > 0.0) q = b + pull * inward / glm::length(inward);
    k = containingPolygon(c, q);
    if (k < 0) {
      Vec2 toMean = vertexMean(c.polygons[size_t(kb)]) - b;
      q = b + pull * toMean / std::max(glm::length(toMean), 1e-300);
      k = containingPolygon(c, q);
    }
    if (k < 0) q = b, k = kb;
  }

  // Occlusion: from a point half a texel further inside the patch to the sample
  if (visibility) {
    const auto &poly = c.polygons[size_t(k)];
    Vec2 toMean = vertexMean(poly) - q;
    double dist = glm::length(toMean);
    Vec2 r = dist > 0.0 ? q + std::min(0.5 * s, dist) * toMean / dist : q;
    if (insidePolygon(poly, r) && dist > 0.0) {
      const Vec3 lift = c.normal * std::max(4.0 * visibility->epsilon(), 1e-3 * s);
      const Vec3 r3 = c.to3D(r) + lift;
      int step = 0;
      while (!visibility->visible(r3, c.to3D(q) + lift)) {
        q = 0.5 * (q + r);
        if (++step == 8) {
          q = r;
          break;
        }
      }
    }
  }

  // Onto the patch's own plane (a chart may join patches bent by up to a degree)
  out.patch = c.patches[size_t(k)];
  const Patch &P = scene.patches[out.patch];
  out.p = c.to3D(q);
  out.p -= glm::dot(out.p - P.origin, P.normal) * P.normal;
  out.q = P.to2D(out.p);
  return out;
}

void dilate(Image &page, std::vector<uint8_t> &state, int rings) {
  const int w = page.width, h = page.height;
  std::vector<uint32_t> front;
  std::vector<RGB> values;
  for (int ring = 0; ring < rings; ++ring) {
    front.clear(), values.clear();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        if (state[page.index(x, y)] != kTexelEmpty) continue;
        RGB sum(0.0);
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            int nx = x + dx, ny = y + dy;
            if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
            if (state[page.index(nx, ny)] == kTexelEmpty) continue;
            sum += page.pixel(nx, ny);
            ++n;
          }
        if (n == 0) continue;
        front.push_back(uint32_t(page.index(x, y)));
        values.push_back(sum / double(n));
      }
    if (front.empty()) break;
    for (size_t f = 0; f < front.size(); ++f) {
      page.setPixel(int(front[f] % uint32_t(w)), int(front[f] / uint32_t(w)), values[f]);
      state[front[f]] = kTexelDilated;
    }
  }
}

LightMap bakeLightMap(const Solver &solver, const BakeOptions &options) {
  const Scene &scene = solver.scene();
  LightMap map;
  map.options = options;
  map.atlas = buildAtlas(scene, options.texelSize, options.padding, options.maxPage);
  const Atlas &atlas = map.atlas;
  for (int side : atlas.pageSizes) {
    map.pages.emplace_back(side, side);
    map.state.emplace_back(size_t(side) * size_t(side), kTexelEmpty);
  }
  std::unique_ptr<SmoothRadiosity> smooth;
  if (options.mode == BakeMode::Smooth) smooth = std::make_unique<SmoothRadiosity>(solver);

  // One task per chart row; rows of a chart write disjoint texels
  struct Row {
    uint32_t chart;
    int j;
  };
  std::vector<Row> rows;
  map.samples.resize(atlas.charts.size());
  for (uint32_t ci = 0; ci < atlas.charts.size(); ++ci) {
    const Chart &c = atlas.charts[ci];
    map.samples[ci].resize(size_t(c.width) * size_t(c.height));
    for (int j = 0; j < c.height; ++j) rows.push_back({ci, j});
  }
  std::unique_ptr<Progress> progress;
  if (options.progress && options.mode == BakeMode::Gather)
    progress = std::make_unique<Progress>("bake", rows.size());
  const bool irradiance = options.quantity == BakeQuantity::Irradiance;
  const Visibility &vis = solver.visibility();
  const SurfaceTextures *textures = solver.textures();
  tbb::parallel_for(size_t(0), rows.size(), [&](size_t r) {
    const uint32_t ci = rows[r].chart;
    const int j = rows[r].j;
    const Chart &c = atlas.charts[ci];
    Image &page = map.pages[size_t(c.page)];
    for (int i = 0; i < c.width; ++i) {
      if (cancelRequested()) return;  // Ctrl-C: thrown below, once the workers stop
      TexelSample t = texelSample(scene, &vis, atlas, ci, i, j);
      map.samples[ci][size_t(j) * size_t(c.width) + size_t(i)] = t;
      if (t.patch == kInvalidId) continue;
      RGB value(0.0);
      // A radiosity map of a textured surface: the texture's mean reflectance over the texel
      // (over its opaque part on a cut-out) times the irradiance
      const Patch &P = scene.patches[t.patch];
      const bool textured = !irradiance && textures && textures->textured(P);
      RGB rho(0.0);
      if (textured) {
        const Vec2 centre = atlas.texelCenter(ci, i, j);
        const double h = 0.5 * atlas.texelSize;
        std::vector<std::vector<Vec2>> square(1);
        for (const Vec2 &d : {Vec2(-h, -h), Vec2(h, -h), Vec2(h, h), Vec2(-h, h)})
          square[0].push_back(P.to2D(c.to3D(centre + d)));
        const TexelMean m = textures->mean(P, square);
        rho = m.coverage > 0.0 ? m.reflectance / m.coverage : textures->at(P, t.q).reflectance;
      }
      if (smooth) {
        SmoothRadiosity::Value v = smooth->lookup(t.patch, t.q);
        value = irradiance ? v.irradiance
                : textured ? solver.emission(t.patch) + rho * v.irradiance
                           : v.radiosity;
      } else {
        const Vec3 n = P.normal;
        RGB H = probeIrradiance(solver, t.p + n * vis.epsilon(), n, options.probe);
        value = irradiance
                    ? H
                    : solver.emission(t.patch) + (textured ? rho : solver.reflectance(t.patch)) * H;
      }
      const int x = map.pixelX(ci, i), y = map.pixelY(ci, j);
      page.setPixel(x, y, value);
      map.state[size_t(c.page)][page.index(x, y)] = kTexelCovered;
    }
    if (progress) progress->update();
  });
  throwIfCancelled();
  if (progress) progress->done();

  for (size_t p = 0; p < map.pages.size(); ++p) dilate(map.pages[p], map.state[p], options.padding);
  return map;
}

}  // namespace hrad
