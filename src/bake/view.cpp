// Light-map lookups and the view of the baked scene.
#include "bake/bake.h"

#include "core/cancel.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace hrad {

RGB sampleLightMap(const LightMap &map, uint32_t patch, const Vec3 &p) {
  const uint32_t ci = map.atlas.chartOf[patch];
  const Chart &c = map.atlas.charts[ci];
  const Image &page = map.pages[size_t(c.page)];
  const Vec2 pc = map.atlas.toPage(ci, c.to2D(p)) - Vec2(0.5);
  const int x0 = int(std::floor(pc.x)), y0 = int(std::floor(pc.y));
  const double fx = pc.x - x0, fy = pc.y - y0;
  auto texel = [&](int x, int y) {
    return page.pixel(std::clamp(x, 0, page.width - 1), std::clamp(y, 0, page.height - 1));
  };
  return (1.0 - fy) * ((1.0 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0)) +
         fy * ((1.0 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1));
}

Image renderLightMapView(const LightMap &map, const Solver &solver, const PinholeCamera &camera,
                         int spp) {
  const int k = std::max(1, int(std::lround(std::sqrt(double(spp)))));
  const bool irradiance = map.options.quantity == BakeQuantity::Irradiance;
  const Visibility &vis = solver.visibility();
  const SurfaceTextures *textures = solver.textures();
  Image img(camera.width(), camera.height());
  tbb::parallel_for(0, img.height, [&](int y) {
    if (cancelRequested()) return;  // Ctrl-C: thrown below, once the workers stop
    for (int x = 0; x < img.width; ++x) {
      RGB sum(0.0);
      for (int sy = 0; sy < k; ++sy)
        for (int sx = 0; sx < k; ++sx) {
          Ray ray = camera.generateRay(x + (sx + 0.5) / k, y + (sy + 0.5) / k);
          RayHit hit = vis.intersect(ray.origin, ray.dir);
          if (!hit.hit || !hit.frontFace) continue;
          RGB v = sampleLightMap(map, hit.patch, hit.point);
          if (irradiance) {
            // An irradiance map shown as an engine would: times the texel's reflectance
            const Patch &P = solver.scene().patches[hit.patch];
            const RGB rho = textures && textures->textured(P)
                                ? textures->at(P, P.to2D(hit.point)).reflectance
                                : solver.reflectance(hit.patch);
            v = solver.emission(hit.patch) + rho * v;
          }
          sum += v * kInvPi;
        }
      img.setPixel(x, y, sum / double(k * k));
    }
  });
  throwIfCancelled();
  return img;
}

}  // namespace hrad
