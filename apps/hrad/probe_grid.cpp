#include "probe_grid.h"

#include "core/error.h"
#include "light/photometry.h"

#include <algorithm>
#include <cmath>

namespace hrad::cli {

namespace {
// The even-odd rule
bool inside(const std::vector<Vec2> &poly, const Vec2 &p) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 &a = poly[i], &b = poly[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}
}  // namespace

std::vector<Vec3> gridPoints(const GridSpec &spec, const Scene &scene, Vec3 &normal) {
  const Vec3 up = scene.daylight.frame.up();
  int axis = -1;
  for (int a = 0; a < 3; ++a)
    if (std::abs(std::abs(up[a]) - 1.0) < 1e-12) axis = a;
  if (axis < 0)
    throw Error(
        "--grid needs the site's up to be a coordinate axis (the grid's coordinates are "
        "the other two)");
  const int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
  if (spec.outline.size() % 2 != 0 || spec.outline.size() < 4)
    throw Error(
        "--grid takes the 2 corners of a rectangle or the vertices of a polygon as "
        "pairs of numbers, got " +
        std::to_string(spec.outline.size()) + " numbers");
  if (!(spec.spacing > 0.0 && std::isfinite(spec.spacing)))
    throw Error("--spacing must be positive and finite");
  std::vector<Vec2> poly;
  for (size_t i = 0; i < spec.outline.size(); i += 2)
    poly.emplace_back(spec.outline[i], spec.outline[i + 1]);
  if (poly.size() == 2)
    poly = {poly[0], Vec2(poly[1].x, poly[0].y), poly[1], Vec2(poly[0].x, poly[1].y)};
  Vec2 lo(1e300), hi(-1e300);
  for (const Vec2 &p : poly) lo = glm::min(lo, p), hi = glm::max(hi, p);
  const double nu = std::floor((hi.x - lo.x) / spec.spacing),
               nv = std::floor((hi.y - lo.y) / spec.spacing);
  if (nu * nv > 1e7) throw Error("--grid: more than 10 million points at this spacing");
  // The lattice centred on the bounds
  const Vec2 start =
      0.5 * (lo + hi) - 0.5 * spec.spacing * Vec2(std::max(0.0, nu - 1.0), std::max(0.0, nv - 1.0));
  std::vector<Vec3> points;
  for (int j = 0; j < int(std::max(1.0, nv)); ++j)
    for (int i = 0; i < int(std::max(1.0, nu)); ++i) {
      const Vec2 q = start + spec.spacing * Vec2(i, j);
      if (!inside(poly, q)) continue;
      Vec3 x(0.0);
      x[u] = q.x, x[v] = q.y, x[axis] = spec.height * up[axis];
      points.push_back(x);
    }
  if (points.empty()) throw Error("--grid: no point of the lattice lies inside the outline");
  normal = up;
  return points;
}

GridSummary summarizeGrid(const std::vector<double> &lux, const Scene &scene) {
  GridSummary s;
  if (lux.empty()) return s;
  s.minLux = *std::min_element(lux.begin(), lux.end());
  s.maxLux = *std::max_element(lux.begin(), lux.end());
  double sum = 0.0;
  for (double e : lux) sum += e;
  s.meanLux = sum / double(lux.size());
  s.uniformity = s.meanLux > 0.0 ? s.minLux / s.meanLux : 0.0;
  const auto &sky = scene.daylight.sky;
  // The daylight factor is the overcast sky's alone
  const bool skyAlone =
      !scene.daylight.sun && scene.luminaires.empty() && !(luminance(scene.emittedPower()) > 0.0);
  if (sky && skyAlone && std::string(sky->name()) == "overcast") {
    const double Eh = sky->horizontalIlluminance();
    s.daylightFactor = Eh > 0.0;
    if (s.daylightFactor) s.minDf = 100.0 * s.minLux / Eh, s.meanDf = 100.0 * s.meanLux / Eh;
  }
  return s;
}

}  // namespace hrad::cli
