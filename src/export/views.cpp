#include "export/views.h"

#include "core/error.h"
#include "image/falsecolor.h"
#include "image/png.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>

namespace hrad {

DiagView parseDiagView(const std::string &name) {
  if (name == "wireframe") return DiagView::Wireframe;
  if (name == "depth") return DiagView::Depth;
  if (name == "links") return DiagView::Links;
  if (name == "error") return DiagView::Error;
  throw Error("unknown view '" + name + "' (expected wireframe, depth, links or error)");
}

const char *diagViewName(DiagView view) {
  switch (view) {
    case DiagView::Wireframe:
      return "wireframe";
    case DiagView::Depth:
      return "depth";
    case DiagView::Links:
      return "links";
    case DiagView::Error:
      return "error";
  }
  return "?";
}

namespace {

// Screen-space distance (pixels) from raster point px to the outline of leaf `id`, measured
// between px and the projection of the outline point nearest (in the patch frame) to q
double outlineDistance(const Hierarchy &h, const PinholeCamera &camera, uint32_t id, const Vec2 &q,
                       const Vec2 &px, mesh::Region &scratch) {
  const Patch &P = h.patchOf(id);
  double best = std::numeric_limits<double>::infinity();
  for (const mesh::Ring &ring : h.region(id, scratch).rings)
    for (size_t i = 0; i < ring.size(); ++i) {
      const Vec2 &a = ring[i], &b = ring[(i + 1) % ring.size()];
      Vec2 ab = b - a;
      double len2 = glm::dot(ab, ab);
      double t = len2 > 0.0 ? std::clamp(glm::dot(q - a, ab) / len2, 0.0, 1.0) : 0.0;
      std::optional<Vec2> r = camera.project(P.to3D(a + t * ab));
      if (r) best = std::min(best, glm::length(*r - px));
    }
  return best;
}

}  // namespace

DiagImage renderDiagnosticView(const Diagnostics &d, const PinholeCamera &camera, DiagView view,
                               double lineHalfWidth) {
  const Solver &s = *d.solver;
  const Hierarchy &h = s.hierarchy();
  const Visibility &vis = s.visibility();
  const int w = camera.width(), ht = camera.height();
  DiagImage out;
  out.width = w, out.height = ht;
  out.edge.assign(size_t(w) * size_t(ht), 0);
  out.element.assign(size_t(w) * size_t(ht), kInvalidId);

  // Primary rays: hit leaf and edge mask
  tbb::parallel_for(0, ht, [&](int y) {
    mesh::Region scratch;
    for (int x = 0; x < w; ++x) {
      Vec2 px(x + 0.5, y + 0.5);
      Ray ray = camera.generateRay(px.x, px.y);
      RayHit hit = vis.intersect(ray.origin, ray.dir);
      if (!hit.hit) continue;
      const Patch &P = s.scene().patches[hit.patch];
      Vec2 q = P.to2D(hit.point);
      uint32_t leaf = h.findLeaf(hit.patch, q);
      size_t i = size_t(y) * size_t(w) + size_t(x);
      out.element[i] = leaf;
      out.edge[i] = outlineDistance(h, camera, leaf, q, px, scratch) <= lineHalfWidth;
    }
  });

  if (view == DiagView::Wireframe) {
    out.image = Image(w, ht);
    for (int y = 0; y < ht; ++y)
      for (int x = 0; x < w; ++x) {
        size_t i = size_t(y) * size_t(w) + size_t(x);
        if (out.element[i] == kInvalidId) continue;
        RGB c =
            glm::clamp(s.radiosity(out.element[i]) * (kInvPi * d.displayScale), RGB(0.0), RGB(1.0));
        // Lines contrast with the patch: dark on light patches, light on dark ones
        if (out.edge[i]) {
          RGB patch = s.radiosity(h[out.element[i]].patch) * (kInvPi * d.displayScale);
          c = RGB(luminance(patch) > 0.1 ? 0.0 : 0.6);
        }
        out.image.setPixel(x, y, c);
      }
    return out;
  }

  std::vector<float> values(out.element.size(), std::numeric_limits<float>::quiet_NaN());
  bool anyPositive = false;
  for (size_t i = 0; i < values.size(); ++i) {
    uint32_t id = out.element[i];
    if (id == kInvalidId) continue;
    values[i] = view == DiagView::Depth   ? float(h[id].depth)
                : view == DiagView::Links ? float(d.totalLinks[id])
                                          : d.errorPath[id];
    anyPositive |= values[i] > 0.0f;
  }
  const bool logScale = view == DiagView::Error && anyPositive;
  const char *label = view == DiagView::Depth   ? "element depth"
                      : view == DiagView::Links ? "links (own + ancestors)"
                                                : "error / threshold";
  out.image = falseColor(values, w, ht, 0.0, 0.0, logScale, label);
  for (int y = 0; y < ht; ++y)
    for (int x = 0; x < w; ++x)
      if (out.edge[size_t(y) * size_t(w) + size_t(x)])
        out.image.setPixel(x, y, out.image.pixel(x, y) * 0.3);
  return out;
}

}  // namespace hrad
