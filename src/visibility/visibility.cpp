#include "visibility/visibility.h"

#include "core/error.h"
#include "mesh/polygon2d.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include <vector>

namespace hrad {

namespace {

// Segment ends are pulled in by this distance, relative to the normalised scene (unit extent).
constexpr double kRelativeEpsilon = 2e-6;

void embreeError(void *, RTCError code, const char *message) {
  if (code == RTC_ERROR_NONE) return;
  throw Error(std::string("Embree error ") + std::to_string(int(code)) + ": " +
              (message ? message : ""));
}

}  // namespace

namespace {

// What the filter functions of the cut-out geometry read (its user data).
struct CutOutGeometry {
  const Scene *scene = nullptr;
  const SurfaceTextures *textures = nullptr;
  const std::vector<uint32_t> *triPatch = nullptr;  // of this geometry
  Vec3 center{0.0};
  double scale = 1.0;
};

// Rejects the hits that land in a hole, for intersection and occlusion queries alike.
void cutOutFilter(const RTCFilterFunctionNArguments *args) {
  const auto *g = static_cast<const CutOutGeometry *>(args->geometryUserPtr);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const uint32_t patch = (*g->triPatch)[RTCHitN_primID(args->hit, args->N, i)];
    const float t = RTCRayN_tfar(args->ray, args->N, i);
    const Vec3 o(RTCRayN_org_x(args->ray, args->N, i), RTCRayN_org_y(args->ray, args->N, i),
                 RTCRayN_org_z(args->ray, args->N, i));
    const Vec3 d(RTCRayN_dir_x(args->ray, args->N, i), RTCRayN_dir_y(args->ray, args->N, i),
                 RTCRayN_dir_z(args->ray, args->N, i));
    const Vec3 p = (o + double(t) * d) / g->scale + g->center;
    const Patch &P = g->scene->patches[patch];
    if (!g->textures->opaqueAt(P, P.to2D(p))) args->valid[i] = 0;
  }
}

}  // namespace

struct Visibility::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<uint32_t> triPatch;        // Embree primitive id -> patch index
  std::vector<uint32_t> cutOutTriPatch;  // the same for the cut-out geometry (geometry 1)
  CutOutGeometry cutOut;
  unsigned cutOutGeomID = RTC_INVALID_GEOMETRY_ID;
  std::vector<Vec3> patchNormal;
  std::vector<uint32_t> backPatch;  // patch seen from behind: its reversed copy, or itself
  std::vector<RGB> patchTransmittance;
  std::vector<double> patchPass;  // Visibility::passThrough
  bool glass = false;             // some patch transmits: the scene takes context filter functions

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

Visibility::Visibility(const Scene &scene)
    : impl_(std::make_unique<Impl>()),
      shafts_(scene),
      textures_(std::make_shared<const SurfaceTextures>(scene)) {
  if (!textures_->empty()) {
    std::vector<uint8_t> holed(scene.patches.size(), 0);
    bool any = false;
    for (size_t p = 0; p < holed.size(); ++p) {
      holed[p] = textures_->hasHoles(scene.patches[p]) ? 1 : 0;
      any = any || holed[p];
    }
    if (any) holed_ = std::move(holed);
  }
  // Normalise coordinates
  center_ = scene.bounds.center();
  double extent = scene.bounds.extent();
  scale_ = extent > 0.0 ? 1.0 / extent : 1.0;
  epsilon_ = kRelativeEpsilon * (extent > 0.0 ? extent : 1.0);

  // Device, scene, one triangle geometry of all patches
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw Error("cannot create an Embree device");
  rtcSetDeviceErrorFunction(impl_->device, embreeError, nullptr);
  impl_->scene = rtcNewScene(impl_->device);
  for (const Patch &p : scene.patches) {
    const RGB t = glm::clamp(scene.materialOf(p).transmittance, RGB(0.0), RGB(1.0));
    impl_->patchTransmittance.push_back(t);
    const RGB rho = glm::clamp(scene.materialOf(p).reflectance, RGB(0.0), RGB(1.0));
    impl_->patchPass.push_back(
        maxComponent(t) > 0.0 ? std::clamp(luminance(t), 0.0, 1.0 - maxComponent(rho)) : 0.0);
    if (maxComponent(t) > 0.0) impl_->glass = true;
  }
  rtcSetSceneFlags(impl_->scene,
                   impl_->glass ? RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION
                                : RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);

  // Reversed copies of two-sided faces: a hit on the back of a patch belongs to its copy
  std::vector<uint32_t> &back = impl_->backPatch;
  back.resize(scene.patches.size());
  for (uint32_t p = 0; p < back.size(); ++p) back[p] = p;
  std::unordered_map<uint32_t, std::vector<uint32_t>> frontsOfFace;
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    if (!scene.patches[p].reversed) frontsOfFace[scene.patches[p].face].push_back(p);
  auto centroid = [](const Patch &patch) {
    Vec3 c(0.0);
    for (const Vec3 &v : patch.vertices) c += v;
    return c / double(patch.vertices.size());
  };
  for (uint32_t q = 0; q < scene.patches.size(); ++q) {
    const Patch &copy = scene.patches[q];
    if (!copy.reversed) continue;
    double best = std::numeric_limits<double>::infinity();
    for (uint32_t p : frontsOfFace[copy.face]) {
      double d = glm::length(centroid(scene.patches[p]) - centroid(copy));
      if (d < best) best = d, back[p] = q;
    }
  }

  std::vector<float> vertices, cutVertices;
  std::vector<uint32_t> indices, cutIndices;
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const Patch &patch = scene.patches[p];
    impl_->patchNormal.push_back(patch.normal);
    if (patch.reversed) continue;  // the front copy already blocks light
    const bool cut = holed(p);
    std::vector<float> &vs = cut ? cutVertices : vertices;
    std::vector<uint32_t> &is = cut ? cutIndices : indices;
    for (const mesh::Triangle2 &t : mesh::triangulatePolygon(patch.polygon)) {
      for (const Vec2 &q : t) {
        Vec3 v = (patch.to3D(q) - center_) * scale_;
        is.push_back(uint32_t(vs.size() / 3));
        vs.insert(vs.end(), {float(v.x), float(v.y), float(v.z)});
      }
      (cut ? impl_->cutOutTriPatch : impl_->triPatch).push_back(p);
    }
  }
  auto attach = [&](const std::vector<float> &verts, const std::vector<uint32_t> &idx, size_t nTris,
                    bool cut) {
    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree reads vertices with 16-byte loads: one float of padding at the end.
    auto *vb = static_cast<float *>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                            RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                            verts.size() / 3 + 1));
    std::copy(verts.begin(), verts.end(), vb);
    auto *ib = static_cast<uint32_t *>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nTris));
    std::copy(idx.begin(), idx.end(), ib);
    if (cut) {
      impl_->cutOut = {&scene, textures_.get(), &impl_->cutOutTriPatch, center_, scale_};
      rtcSetGeometryUserData(geom, &impl_->cutOut);
      rtcSetGeometryIntersectFilterFunction(geom, cutOutFilter);
      rtcSetGeometryOccludedFilterFunction(geom, cutOutFilter);
    }
    rtcCommitGeometry(geom);
    const unsigned id = rtcAttachGeometry(impl_->scene, geom);
    if (cut) impl_->cutOutGeomID = id;
    rtcReleaseGeometry(geom);
  };
  // Geometry 0: the opaque patches (all of them in a scene without cut-outs), 1: the cut-outs
  if (!impl_->triPatch.empty()) attach(vertices, indices, impl_->triPatch.size(), false);
  if (!impl_->cutOutTriPatch.empty())
    attach(cutVertices, cutIndices, impl_->cutOutTriPatch.size(), true);
  rtcCommitScene(impl_->scene);
}

Visibility::~Visibility() = default;

void Visibility::visible(std::span<const Segment> segments, std::span<uint8_t> out) const {
  HRAD_CHECK(out.size() >= segments.size());
  constexpr size_t kChunk = 64;
  RTCRay rays[kChunk];
  const double eps = kRelativeEpsilon;
  for (size_t base = 0; base < segments.size(); base += kChunk) {
    size_t n = std::min(kChunk, segments.size() - base);
    for (size_t i = 0; i < n; ++i) {
      const Segment &s = segments[base + i];
      Vec3 a = (s.from - center_) * scale_;
      Vec3 d = (s.to - s.from) * scale_;
      double len = glm::length(d);
      RTCRay &r = rays[i];
      r.org_x = float(a.x), r.org_y = float(a.y), r.org_z = float(a.z);
      r.dir_x = float(d.x), r.dir_y = float(d.y), r.dir_z = float(d.z);
      r.time = 0.f;
      r.mask = 0xffffffffu;
      r.id = uint32_t(i);
      r.flags = 0;
      if (len <= 2.0 * eps) {
        // Endpoints closer than the shrink distance: nothing can lie between them.
        r.tnear = 1.f, r.tfar = 0.f;
      } else {
        r.tnear = float(eps / len);
        r.tfar = float(1.0 - eps / len);
      }
    }
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded1M(impl_->scene, &context, rays, unsigned(n), sizeof(RTCRay));
    for (size_t i = 0; i < n; ++i)
      out[base + i] = rays[i].tfar == -std::numeric_limits<float>::infinity() ? 0 : 1;
    rays_.fetch_add(n, std::memory_order_relaxed);
  }
}

void Visibility::visible(std::span<const Segment> segments, std::span<uint8_t> out,
                         std::span<const uint32_t> occluders) const {
  if (!testsListed(occluders)) return visible(segments, out);
  HRAD_CHECK(out.size() >= segments.size());
  shafts_.segmentsVisible(occluders, segments, epsilon_, out);
  rays_.fetch_add(segments.size(), std::memory_order_relaxed);
}

bool Visibility::visible(const Vec3 &from, const Vec3 &to) const {
  Segment s{from, to};
  uint8_t v = 0;
  visible(std::span<const Segment>(&s, 1), std::span<uint8_t>(&v, 1));
  return v != 0;
}

namespace {
// An occlusion query that looks through glass: the context filter multiplies the transmittance
// of each transmitting patch it meets (once per patch: a ray may meet two triangles of one
// patch on their shared edge, and Embree may report a hit more than once) and rejects the hit,
// so traversal goes on; an opaque hit is accepted and ends the query.
struct GlassContext {
  RTCIntersectContext context;  // first: Embree hands this pointer to the filter
  const std::vector<uint32_t> *triPatch;
  const std::vector<uint32_t> *cutOutTriPatch;
  unsigned cutOutGeomID;
  const std::vector<RGB> *patchTransmittance;
  const std::vector<double> *patchPass;
  RGB T{1.0};
  double pass = 1.0;  // the product of Visibility::passThrough
  static constexpr int kSeen = 16;
  uint32_t seen[kSeen];
  int seenCount = 0;
};

void glassFilter(const RTCFilterFunctionNArguments *args) {
  auto *g = reinterpret_cast<GlassContext *>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const uint32_t prim = RTCHitN_primID(args->hit, args->N, i);
    const uint32_t patch = RTCHitN_geomID(args->hit, args->N, i) == g->cutOutGeomID
                               ? (*g->cutOutTriPatch)[prim]
                               : (*g->triPatch)[prim];
    const RGB &t = (*g->patchTransmittance)[patch];
    if (!(maxComponent(t) > 0.0)) continue;  // opaque: the ray is blocked
    args->valid[i] = 0;
    bool seen = false;
    for (int k = 0; k < g->seenCount; ++k) seen = seen || g->seen[k] == patch;
    if (seen) continue;
    if (g->seenCount < GlassContext::kSeen) g->seen[g->seenCount++] = patch;
    g->T *= t;
    g->pass *= (*g->patchPass)[patch];
  }
}
}  // namespace

bool Visibility::glassRay(const Vec3 &a, const Vec3 &d, double tnear, double tfar, RGB &T,
                          double &pass) const {
  RTCRay r;
  r.org_x = float(a.x), r.org_y = float(a.y), r.org_z = float(a.z);
  r.dir_x = float(d.x), r.dir_y = float(d.y), r.dir_z = float(d.z);
  r.tnear = float(tnear), r.tfar = float(tfar);
  r.time = 0.f, r.mask = 0xffffffffu, r.id = 0, r.flags = 0;
  GlassContext g;
  rtcInitIntersectContext(&g.context);
  if (impl_->glass) g.context.filter = glassFilter;
  g.triPatch = &impl_->triPatch, g.patchTransmittance = &impl_->patchTransmittance;
  g.patchPass = &impl_->patchPass;
  g.cutOutTriPatch = &impl_->cutOutTriPatch, g.cutOutGeomID = impl_->cutOutGeomID;
  rtcOccluded1(impl_->scene, &g.context, &r);
  T = g.T, pass = g.pass;
  return r.tfar != -std::numeric_limits<float>::infinity();
}

bool Visibility::hasGlass() const {
  return impl_->glass;
}

double Visibility::passThrough(uint32_t patch) const {
  return impl_->patchPass[patch];
}

bool Visibility::anyGlass(std::span<const uint32_t> occluders) const {
  if (!impl_->glass) return false;
  for (uint32_t o : occluders)
    if (maxComponent(impl_->patchTransmittance[shafts_.patchOf(o)]) > 0.0) return true;
  return false;
}

void Visibility::passedFractions(std::span<const Segment> segments, std::span<double> out) const {
  HRAD_CHECK(out.size() >= segments.size());
  if (!impl_->glass) {
    // One occlusion stream, as visible() casts it
    std::vector<uint8_t> open(segments.size());
    visible(segments, open);
    for (size_t i = 0; i < segments.size(); ++i) out[i] = open[i] ? 1.0 : 0.0;
    return;
  }
  // One query each: the context's product belongs to one ray
  for (size_t i = 0; i < segments.size(); ++i) {
    const Segment &s = segments[i];
    const Vec3 a = (s.from - center_) * scale_;
    const Vec3 d = (s.to - s.from) * scale_;
    const double len = glm::length(d);
    if (len <= 2.0 * kRelativeEpsilon) {
      out[i] = 1.0;  // nothing can lie between the ends
      continue;
    }
    RGB T;
    double pass;
    out[i] =
        glassRay(a, d, kRelativeEpsilon / len, 1.0 - kRelativeEpsilon / len, T, pass) ? pass : 0.0;
  }
  rays_.fetch_add(segments.size(), std::memory_order_relaxed);
}

RGB Visibility::transmittance(const Vec3 &from, const Vec3 &to) const {
  if (!impl_->glass) return RGB(visible(from, to) ? 1.0 : 0.0);
  const Vec3 a = (from - center_) * scale_;
  const Vec3 d = (to - from) * scale_;
  const double len = glm::length(d);
  if (len <= 2.0 * kRelativeEpsilon) return RGB(1.0);
  RGB T;
  double pass;
  const bool open = glassRay(a, d, kRelativeEpsilon / len, 1.0 - kRelativeEpsilon / len, T, pass);
  rays_.fetch_add(1, std::memory_order_relaxed);
  return open ? T : RGB(0.0);
}

RGB Visibility::transmittanceToInfinity(const Vec3 &origin, const Vec3 &dir) const {
  const double dirLen = glm::length(dir);
  if (!(dirLen > 0.0)) return RGB(0.0);
  const Vec3 u = dir / dirLen;
  const Vec3 a = (origin - center_) * scale_;
  RGB T;
  double pass;
  const bool open =
      glassRay(a, u, kRelativeEpsilon, std::numeric_limits<double>::infinity(), T, pass);
  rays_.fetch_add(1, std::memory_order_relaxed);
  return open ? T : RGB(0.0);
}

RayHit Visibility::intersect(const Vec3 &origin, const Vec3 &dir, double tmin, double tmax) const {
  RayHit result;
  double dirLen = glm::length(dir);
  if (!(dirLen > 0.0)) return result;
  Vec3 u = dir / dirLen;
  Vec3 a = (origin - center_) * scale_;
  RTCRayHit rh;
  rh.ray.org_x = float(a.x), rh.ray.org_y = float(a.y), rh.ray.org_z = float(a.z);
  rh.ray.dir_x = float(u.x), rh.ray.dir_y = float(u.y), rh.ray.dir_z = float(u.z);
  rh.ray.tnear = float(std::max(tmin * scale_, 0.0));
  rh.ray.tfar = std::isfinite(tmax) ? float(tmax * scale_) : std::numeric_limits<float>::infinity();
  rh.ray.time = 0.f;
  rh.ray.mask = 0xffffffffu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcIntersect1(impl_->scene, &context, &rh);
  rays_.fetch_add(1, std::memory_order_relaxed);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return result;
  result.hit = true;
  result.patch = rh.hit.geomID == impl_->cutOutGeomID ? impl_->cutOutTriPatch[rh.hit.primID]
                                                      : impl_->triPatch[rh.hit.primID];
  result.t = double(rh.ray.tfar) / scale_;
  result.point = origin + result.t * u;
  result.frontFace = glm::dot(impl_->patchNormal[result.patch], u) < 0.0;
  if (!result.frontFace && impl_->backPatch[result.patch] != result.patch) {
    result.patch = impl_->backPatch[result.patch];
    result.frontFace = true;
  }
  return result;
}

}  // namespace hrad
