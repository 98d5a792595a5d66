#include "render/importance.h"

#include <algorithm>
#include <cmath>

namespace hrad {

void addViewImportance(const Scene &scene, const Visibility &vis, const Camera &record,
                       const PinholeCamera &camera, ViewImportance &out) {
  const int W = camera.width(), H = camera.height();
  const double s = std::min(1.0, std::sqrt(double(kMaxImportanceRays) / (double(W) * H)));
  const int gw = std::max(1, int(std::floor(W * s))), gh = std::max(1, int(std::floor(H * s)));
  // A grid cell's area on the image plane at unit distance
  const double t = camera.tanHalfVfov(), aspect = double(W) / double(H);
  const double cell = (2.0 * t * aspect / gw) * (2.0 * t / gh);
  const double eps = vis.epsilon();
  const size_t first = out.samples.size();
  double seenArea = 0.0, weights = 0.0;
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i) {
      const Ray ray = camera.generateRay((i + 0.5) * W / gw, (j + 0.5) * H / gh);
      const double cosAxis = glm::dot(ray.dir, camera.forward());
      const double solidAngle = cell * cosAxis * cosAxis * cosAxis;
      Vec3 origin = ray.origin;
      double through = 1.0;
      for (int pane = 0; pane <= 4; ++pane) {
        const RayHit hit = vis.intersect(origin, ray.dir);
        if (!hit.hit) break;
        const Patch &P = scene.patches[hit.patch];
        if (hit.frontFace) {
          const double d = glm::length(hit.point - ray.origin);
          const double cosSurface = std::max(0.05, std::abs(glm::dot(ray.dir, P.normal)));
          seenArea += through * solidAngle * d * d / cosSurface;
          weights += through;
          out.samples.push_back({hit.patch, P.to2D(hit.point), through});
        }
        through *= luminance(scene.materialOf(P).transmittance);
        if (!(through > 0.0)) break;
        origin = hit.point + eps * ray.dir;
      }
    }
  const double scale = weights > 0.0 ? seenArea / weights : 0.0;
  for (size_t k = first; k < out.samples.size(); ++k) out.samples[k].weight *= scale;
  Camera view = record;
  view.width = W, view.height = H;
  out.views.push_back(view);
}

}  // namespace hrad
