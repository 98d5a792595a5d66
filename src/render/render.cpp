#include "render/render.h"

#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"
#include "core/random.h"
#include "core/sampling.h"
#include "core/stats.h"
#include "mesh/polygon2d.h"
#include "radiosity/formfactor.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <span>

namespace hrad {

namespace {

constexpr int kTileSize = 16;

}  // namespace

struct Renderer::Emitter {
  uint32_t patch = 0;
  RGB E{0.0};                 // emitted radiosity, W/m^2
  std::vector<Vec3> corners;  // 3 per triangle, 3D
  std::vector<double> cdf;    // cumulative triangle areas, last = 1

  Vec3 samplePoint(double u, double v) const {
    size_t t = size_t(std::lower_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
    t = std::min(t, cdf.size() - 1);
    double lo = t ? cdf[t - 1] : 0.0, w = cdf[t] - lo;
    double a = w > 0.0 ? std::clamp((u - lo) / w, 0.0, 1.0) : 0.5;
    double s = std::sqrt(a);
    const Vec3 *c = &corners[3 * t];
    return (1.0 - s) * c[0] + s * (1.0 - v) * c[1] + s * v * c[2];
  }
};

const char *renderModeName(RenderMode mode) {
  switch (mode) {
    case RenderMode::Flat:
      return "flat";
    case RenderMode::Smooth:
      return "smooth";
    case RenderMode::Gather:
      return "gather";
  }
  return "?";
}

RenderMode parseRenderMode(const std::string &name, const FileLoc &loc) {
  if (name == "flat") return RenderMode::Flat;
  if (name == "smooth") return RenderMode::Smooth;
  if (name == "gather") return RenderMode::Gather;
  throw Error(loc, "unknown render mode '" + name + "' (expected flat, smooth or gather)");
}

int defaultSpp(RenderMode mode) {
  return mode == RenderMode::Gather ? 8 : 4;
}

Renderer::Renderer(const Solver &solver, const RenderOptions &options)
    : solver_(&solver), options_(options) {
  Timer timer;
  if (options_.spp == 0) options_.spp = defaultSpp(options_.mode);
  if (options_.spp < 1 || options_.spp > 1 << 16)
    throw Error(FileLoc{solver.scene().path},
                "samples per pixel must be in [1, 65536], got " + std::to_string(options_.spp));
  if (options_.gatherRays < 1 || options_.gatherRays > 1 << 16 || options_.shadowRays < 1 ||
      options_.shadowRays > 1 << 16 || options_.penumbraRays < 0 || options_.penumbraRays > 1 << 16)
    throw Error(FileLoc{solver.scene().path},
                "gather and shadow rays per pixel must be in [1, 65536], penumbra rays in [0, "
                "65536]");
  if (options_.filterRadius < 0 || options_.filterRadius > 16)
    throw Error(FileLoc{solver.scene().path},
                "the indirect filter radius must be in [0, 16] pixels");
  if (options_.mode != RenderMode::Flat) smooth_ = std::make_unique<SmoothRadiosity>(solver);
  if (options_.mode != RenderMode::Gather) {
    secondsSetup_ = timer.seconds();
    return;
  }

  // Emitter tables: triangles with an area CDF for stratified shadow-ray targets
  const Scene &scene = solver.scene();
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    RGB E = solver.emission(p);
    if (!(maxComponent(E) > 0.0)) continue;
    const Patch &P = scene.patches[p];
    Emitter e;
    e.patch = p;
    e.E = E;
    double total = 0.0;
    for (const mesh::Triangle2 &T : mesh::triangulatePolygon(P.polygon)) {
      double a = 0.5 * std::abs(cross2(T[1] - T[0], T[2] - T[0]));
      if (!(a > 0.0)) continue;
      for (const Vec2 &q : T) e.corners.push_back(P.to3D(q));
      total += a;
      e.cdf.push_back(total);
    }
    if (e.cdf.empty()) continue;
    for (double &c : e.cdf) c /= total;
    e.cdf.back() = 1.0;
    emitters_.push_back(std::move(e));
  }
  secondsSetup_ = timer.seconds();
}

Renderer::~Renderer() = default;

const RGB *Renderer::texturedReflectance(uint32_t patch, const Vec3 &p, RGB &out) const {
  const SurfaceTextures *textures = solver_->textures();
  if (!textures) return nullptr;
  const Patch &P = solver_->scene().patches[patch];
  if (!textures->textured(P)) return nullptr;
  out = textures->at(P, P.to2D(p)).reflectance;
  return &out;
}

RGB Renderer::surfaceRadiosity(uint32_t patch, const Vec3 &p, RGB *irradiance,
                               uint32_t *leaf) const {
  Vec2 q = solver_->scene().patches[patch].to2D(p);
  if (smooth_ && options_.mode != RenderMode::Flat) {
    SmoothRadiosity::Value v = smooth_->lookup(patch, q);
    if (irradiance) *irradiance = v.irradiance;
    if (leaf) *leaf = v.leaf;
    return v.radiosity;
  }
  uint32_t id = solver_->hierarchy().findLeaf(patch, q);
  if (irradiance) *irradiance = solver_->irradiance(id);
  if (leaf) *leaf = id;
  return solver_->radiosity(id);
}

RGB Renderer::openingFace(const Vec3 &origin, const Vec3 &dir, const RayHit &hit) const {
  const DirectLight &direct = solver_->directLight();
  if (!direct.hasOpenings()) return RGB(0.0);
  const double tMax =
      hit.hit ? hit.t + solver_->visibility().epsilon() : std::numeric_limits<double>::infinity();
  return direct.openingRadiance(origin, glm::normalize(dir), tMax);
}

RGB Renderer::reflectedRadiance(const Vec3 &origin, const Vec3 &dir, int depth, bool camera) const {
  const Visibility &vis = solver_->visibility();
  // Near contact: a hit closer than the ray epsilon (a wall meeting this one at a corner) is
  // used as it is; only hits on a patch whose plane holds the origin are self-intersections.
  const double eps = vis.epsilon();
  const Scene &scene = solver_->scene();
  auto selfHit = [&](const RayHit &h) {
    const Patch &P = scene.patches[h.patch];
    return h.t < eps && std::abs(glm::dot(origin - P.origin, P.normal)) < eps;
  };
  RayHit hit = vis.intersect(origin, dir, 0.0);
  for (int retry = 0; retry < 4 && hit.hit && selfHit(hit); ++retry)
    hit = vis.intersect(origin, dir, std::max(hit.t * 1.0001, 1e-3 * eps));
  if (camera) {
    const RGB face = openingFace(origin, dir, hit);
    if (maxComponent(face) > 0.0) return face;
  }
  // A ray that leaves the model sees the sky or the ground (black without daylight)
  const DirectLight &direct = solver_->directLight();
  if (!hit.hit) return direct.hasDaylight() ? direct.skyRadiance(glm::normalize(dir)) : RGB(0.0);
  // Thin glass passes its transmittance of what lies beyond (up to 4 panes deep)
  const RGB tau = scene.materialOf(scene.patches[hit.patch]).transmittance;
  RGB beyond(0.0);
  if (maxComponent(tau) > 0.0 && depth < 4)
    beyond = tau * reflectedRadiance(hit.point + eps * glm::normalize(dir), dir, depth + 1, camera);
  if (!hit.frontFace) return beyond;
  // The smooth field when there is one (gather, smooth), else the leaf's value
  Vec2 q = solver_->scene().patches[hit.patch].to2D(hit.point);
  RGB B = smooth_ ? smooth_->lookup(hit.patch, q).radiosity
                  : solver_->radiosity(solver_->hierarchy().findLeaf(hit.patch, q));
  return glm::max(B - solver_->emission(hit.patch), RGB(0.0)) * kInvPi + beyond;
}

struct Renderer::Hit {
  bool front = false;  // false: a miss or the back of a one-sided patch (black)
  uint32_t patch = kInvalidId;
  Vec3 p{0.0}, n{0.0};
};

// What shading one pixel needs besides its hits, reused from pixel to pixel by one thread
struct Renderer::ShadeScratch {
  std::vector<RGB> rho;             // per hit: the reflectance of its patch (or its texel)
  RGB texel{0.0};                   // texturedReflectance()'s answer
  std::vector<uint32_t> perm;       // the order in which the hits take the pixel's rays
  std::vector<uint32_t> group;      // per hit: the index of its patch among the pixel's patches
  std::vector<double> kernel;       // per hit: the unoccluded kernel to the current emitter
  std::vector<double> sumW, sumWV;  // per patch group: shadow-ray weights, and the visible ones
  int groups = 0;
};

void Renderer::shade(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch,
                     RGB &radiance, RGB &irradiance, IndirectParts *parts) const {
  radiance = irradiance = RGB(0.0);
  if (parts) *parts = IndirectParts{};
  int front = 0;
  for (int k = 0; k < count; ++k) front += hits[k].front;
  if (front == 0) return;
  const double invCount = 1.0 / count;

  if (options_.mode != RenderMode::Gather) {
    for (int k = 0; k < count; ++k) {
      if (!hits[k].front) continue;
      RGB H;
      RGB B = surfaceRadiosity(hits[k].patch, hits[k].p, &H, nullptr);
      // A textured surface: its texel's reflectance of the solution's irradiance there
      if (const RGB *rho = texturedReflectance(hits[k].patch, hits[k].p, scratch.texel))
        B = solver_->emission(hits[k].patch) + *rho * H;
      radiance += B * (kInvPi * invCount);
      irradiance += H * invCount;
    }
    return;
  }

  // Emission of the hits, and their reflectance for the gathered light (a textured surface's
  // texel's)
  scratch.rho.resize(size_t(count));
  for (int k = 0; k < count; ++k) {
    if (!hits[k].front) continue;
    radiance += solver_->emission(hits[k].patch) * (kInvPi * invCount);
    const RGB *rho = texturedReflectance(hits[k].patch, hits[k].p, scratch.texel);
    scratch.rho[size_t(k)] = rho ? *rho : solver_->reflectance(hits[k].patch);
  }
  // The hits grouped by patch, for the shadow rays' ratio estimator
  scratch.group.assign(size_t(count), 0);
  scratch.groups = 0;
  for (int k = 0; k < count; ++k) {
    if (!hits[k].front) continue;
    int g = 0;
    while (g < k && !(hits[g].front && hits[g].patch == hits[k].patch)) ++g;
    scratch.group[size_t(k)] = g < k ? scratch.group[size_t(g)] : uint32_t(scratch.groups++);
  }
  scratch.kernel.resize(size_t(count));
  for (size_t e = 0; e < emitters_.size(); ++e)
    directLight(hits, count, seed, e, scratch, radiance, irradiance);
  if (!solver_->directLight().empty())
    pointAndSunLight(hits, count, seed, scratch, radiance, irradiance);
  indirectLight(hits, count, seed, scratch, radiance, irradiance, parts);
}

void Renderer::directLight(const Hit *hits, int count, uint64_t seed, size_t e,
                           ShadeScratch &scratch, RGB &radiance, RGB &irradiance) const {
  // E * F * R per hit, F the closed-form kernel and R the kernel-weighted visible fraction of the
  // emitter, a ratio estimator pooled over the hits of one patch in the pixel: shadow ray j goes
  // from hit perm[j] % count to the j-th stratified point of the emitter. Points behind the
  // receiver's tangent plane get weight 0, as they are not part of F.
  const Visibility &vis = solver_->visibility();
  const Emitter &em = emitters_[e];
  const Patch &P = solver_->scene().patches[em.patch];
  std::vector<double> &kernel = scratch.kernel, &sumW = scratch.sumW, &sumWV = scratch.sumWV;
  bool any = false;
  for (int k = 0; k < count; ++k) {
    kernel[size_t(k)] = hits[k].front && hits[k].patch != em.patch
                            ? pointToPolygon(hits[k].p, hits[k].n, P.vertices, P.normal)
                            : 0.0;
    any = any || kernel[size_t(k)] > 0.0;
  }
  if (!any) return;
  sumW.assign(size_t(scratch.groups), 0.0);
  sumWV.assign(size_t(scratch.groups), 0.0);
  const int S = options_.shadowRays, Sp = options_.penumbraRays;
  const double eps = vis.epsilon();
  uint64_t h = hashIds(seed, e, 1);
  uint32_t s0 = uint32_t(h), s1 = uint32_t(h >> 32);
  std::vector<uint32_t> &perm = scratch.perm;
  shuffle(perm, S, hashIds(seed, e, 2));
  // A penumbra (the first S rays of the pixel both clear and blocked) takes more rays: the
  // sequence goes on to Sp points, which with the first S are stratified over the emitter
  // (through thin glass: also rays that pass different fractions, the least and largest)
  int open = 0, blocked = 0, total = S;
  double lowest = 1.0, highest = 0.0;
  for (int j = 0;; ++j) {
    if (j == total) {
      if (total != S || !((open > 0 && blocked > 0) || highest > lowest) || Sp <= S) break;
      total = Sp;
      shuffle(perm, Sp - S, hashIds(seed, e, 5));
    }
    int k = int(perm[size_t(j < S ? j : j - S)] % uint32_t(count));
    if (!(kernel[size_t(k)] > 0.0)) continue;
    Vec3 y = em.samplePoint(radicalInverse2(uint32_t(j), s0), sobol2(uint32_t(j), s1));
    Vec3 d = y - hits[k].p;
    double r2 = glm::dot(d, d);
    double cosX = glm::dot(d, hits[k].n), cosY = -glm::dot(d, P.normal);
    if (!(cosX > 0.0 && cosY > 0.0 && r2 > 0.0)) continue;
    double w = cosX * cosY / (r2 * r2);
    sumW[scratch.group[size_t(k)]] += w;
    // Both ends lifted off their planes by the ray epsilon, so that a grazing segment (a point
    // near a corner to an emitter on the adjacent wall) does not hit either plane
    Vec3 from = hits[k].p + eps * hits[k].n, to = y + eps * P.normal;
    if (vis.hasGlass()) {
      // Through thin glass, the fraction the panes pass, as the solve's links carry it
      const Segment segment{from, to};
      double v = 0.0;
      vis.passedFractions(std::span<const Segment>(&segment, 1), std::span<double>(&v, 1));
      sumWV[scratch.group[size_t(k)]] += w * v;
      lowest = std::min(lowest, v), highest = std::max(highest, v);
      if (v == 1.0)
        ++open;
      else
        ++blocked;
    } else if (vis.visible(from, to)) {
      sumWV[scratch.group[size_t(k)]] += w;
      ++open;
    } else {
      ++blocked;
    }
  }
  // A patch without an informative ray (all its targets behind it) takes the pixel's fraction
  double allW = 0.0, allWV = 0.0;
  for (int g = 0; g < scratch.groups; ++g) allW += sumW[size_t(g)], allWV += sumWV[size_t(g)];
  double pixelR = allW > 0.0 ? allWV / allW : 1.0;
  const double invCount = 1.0 / count;
  for (int k = 0; k < count; ++k) {
    double F = kernel[size_t(k)];
    if (!(F > 0.0)) continue;
    double W = sumW[scratch.group[size_t(k)]];
    double R = W > 0.0 ? sumWV[scratch.group[size_t(k)]] / W : pixelR;
    RGB H = em.E * (F * R * invCount);
    irradiance += H;
    radiance += scratch.rho[size_t(k)] * H * kInvPi;
  }
}

void Renderer::pointAndSunLight(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch,
                                RGB &radiance, RGB &irradiance) const {
  // Per hit: one shadow ray to each luminaire and the pixel's shadow rays, shared out among the
  // hits, to the sun's disc and to each luminous opening. The sky comes with the gather rays that
  // leave the model.
  DirectSampling sampling;
  sampling.skyRays = 0;
  sampling.sunRays = std::max(1, options_.shadowRays / count);
  sampling.openingPoints = sampling.sunRays;
  const double invCount = 1.0 / count;
  for (int k = 0; k < count; ++k) {
    if (!hits[k].front) continue;
    const DirectSample s = solver_->directLight().at(hits[k].p, hits[k].n, sampling,
                                                     hashIds(seed, uint64_t(k), 7), hits[k].patch);
    const RGB H = (s.luminaires + s.sun) * invCount;
    irradiance += H;
    radiance += scratch.rho[size_t(k)] * H * kInvPi;
  }
}

void Renderer::indirectLight(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch,
                             RGB &radiance, RGB &irradiance, IndirectParts *parts) const {
  // Gather ray j leaves hit perm[j] % count in the j-th stratified direction
  const int G = options_.gatherRays;
  uint64_t h = hashIds(seed, 3);
  uint32_t g0 = uint32_t(h), g1 = uint32_t(h >> 32);
  std::vector<uint32_t> &perm = scratch.perm;
  shuffle(perm, G, hashIds(seed, 4));
  // With parts: the patches of the hits, if there are no more than two
  uint32_t partPatch[2] = {kInvalidId, kInvalidId};
  bool apart = parts != nullptr;
  for (int k = 0; k < count && apart; ++k) {
    const uint32_t p = hits[k].patch;
    if (!hits[k].front || p == partPatch[0] || p == partPatch[1]) continue;
    if (partPatch[0] == kInvalidId)
      partPatch[0] = p;
    else if (partPatch[1] == kInvalidId)
      partPatch[1] = p;
    else
      apart = false;
  }
  RGB partSum[2] = {RGB(0.0), RGB(0.0)}, partRho[2] = {RGB(0.0), RGB(0.0)};
  int partRays[2] = {0, 0};
  for (int j = 0; j < G; ++j) {
    int k = int(perm[size_t(j)] % uint32_t(count));
    if (!hits[k].front) continue;
    Vec3 t, b;
    basisAround(hits[k].n, t, b);
    Vec3 d =
        cosineDirection(radicalInverse2(uint32_t(j), g0), sobol2(uint32_t(j), g1), hits[k].n, t, b);
    RGB L = reflectedRadiance(hits[k].p, d);
    irradiance += L * (kPi / G);
    if (apart) {
      const int s = hits[k].patch == partPatch[0] ? 0 : 1;
      partSum[s] += L * kPi, ++partRays[s];
      partRho[s] += scratch.rho[size_t(k)];
    } else {
      radiance += scratch.rho[size_t(k)] * L / double(G);
    }
  }
  if (!apart) return;
  for (int s = 0; s < 2; ++s) {
    if (partRays[s] == 0) continue;
    IndirectPart &part = (*parts)[size_t(s)];
    part.patch = partPatch[s];
    part.share = float(double(partRays[s]) / G);
    for (int c = 0; c < 3; ++c) part.H[size_t(c)] = float(partSum[s][c] / partRays[s]);
    // A textured patch's part reflects with its own hits' texels
    const SurfaceTextures *textures = solver_->textures();
    part.textured = textures && textures->textured(solver_->scene().patches[part.patch]);
    if (part.textured)
      for (int c = 0; c < 3; ++c) part.rho[size_t(c)] = float(partRho[s][c] / partRays[s]);
  }
}

Renderer::Sample Renderer::trace(const Ray &ray, uint64_t seed) const {
  Sample out;
  RayHit rh = solver_->visibility().intersect(ray.origin, ray.dir);
  if (!rh.hit) return out;
  out.hit = true;
  const Patch &P = solver_->scene().patches[rh.patch];
  out.leaf = solver_->hierarchy().findLeaf(rh.patch, P.to2D(rh.point));
  Hit hit;
  hit.front = rh.frontFace;
  hit.patch = rh.patch;
  hit.p = rh.point;
  hit.n = P.normal;
  ShadeScratch scratch;
  shade(&hit, 1, seed, scratch, out.radiance, out.irradiance);
  return out;
}

void Renderer::filterIndirect(Image &img, const std::vector<IndirectParts> &parts) const {
  const int W = img.width, Hgt = img.height, r = options_.filterRadius;
  Layer *irrLayer = img.findLayer("irradiance");
  tbb::parallel_for(0, Hgt, [&](int y) {
    for (int x = 0; x < W; ++x) {
      size_t i = img.index(x, y);
      for (const IndirectPart &part : parts[i]) {
        if (part.patch == kInvalidId) continue;
        RGB sum(0.0);
        double weight = 0.0;
        for (int v = std::max(0, y - r); v <= std::min(Hgt - 1, y + r); ++v)
          for (int u = std::max(0, x - r); u <= std::min(W - 1, x + r); ++u)
            for (const IndirectPart &other : parts[img.index(u, v)]) {
              if (other.patch != part.patch) continue;
              sum += double(other.share) * RGB(other.H[0], other.H[1], other.H[2]);
              weight += other.share;
            }
        const RGB Hind = sum / weight;
        const RGB rho = part.textured ? RGB(part.rho[0], part.rho[1], part.rho[2])
                                      : solver_->reflectance(part.patch);
        img.setPixel(x, y, img.pixel(x, y) + double(part.share) * rho * Hind * kInvPi);
        if (irrLayer)
          for (int c = 0; c < 3; ++c)
            irrLayer->at(x, y, W, c) += float(part.share * (Hind[c] - part.H[size_t(c)]));
      }
    }
  });
}

void Renderer::renderPixel(const PinholeCamera &camera, int x, int y, const PixelTargets &out,
                           std::vector<Hit> &hits, ShadeScratch &scratch) const {
  const Visibility &vis = solver_->visibility();
  const Scene &scene = solver_->scene();
  const int W = out.img->width, spp = options_.spp;
  // Primary rays through a scrambled (0,2)-sequence over the pixel footprint
  uint64_t seed = hashIds(uint64_t(y) * uint64_t(W) + uint64_t(x), 0x5eed);
  uint32_t s0 = uint32_t(seed), s1 = uint32_t(seed >> 32);
  // What the camera sees past its hits: the sky where a ray leaves the model, the
  // transmittance of what lies beyond where it meets thin glass
  const bool daylight = solver_->directLight().hasDaylight();
  RGB through(0.0);
  for (int k = 0; k < spp; ++k) {
    Ray ray = camera.generateRay(x + radicalInverse2(uint32_t(k), s0), y + sobol2(uint32_t(k), s1));
    RayHit rh = vis.intersect(ray.origin, ray.dir);
    Hit &hit = hits[size_t(k)];
    // A luminous opening in front of the surface (or flush with it) shows its face
    const RGB face = openingFace(ray.origin, ray.dir, rh);
    if (maxComponent(face) > 0.0) {
      through += face, hit.front = false;
      continue;
    }
    if (!rh.hit && daylight) through += solver_->directLight().skyRadiance(glm::normalize(ray.dir));
    if (rh.hit && vis.hasGlass()) {
      const RGB tau = scene.materialOf(scene.patches[rh.patch]).transmittance;
      if (maxComponent(tau) > 0.0)
        through += tau * reflectedRadiance(rh.point + vis.epsilon() * glm::normalize(ray.dir),
                                           ray.dir, 1, /*camera=*/true);
    }
    hit.front = rh.hit && rh.frontFace;
    if (!hit.front) continue;
    hit.patch = rh.patch;
    hit.p = rh.point;
    hit.n = scene.patches[rh.patch].normal;
  }
  RGB L, H;
  size_t i = out.img->index(x, y);
  shade(hits.data(), spp, seed, scratch, L, H, out.parts ? &(*out.parts)[i] : nullptr);
  if (maxComponent(through) > 0.0) L += through / double(spp);
  out.img->setPixel(x, y, L);
  if (out.irradiance)
    for (int c = 0; c < 3; ++c) out.irradiance->at(x, y, W, c) = float(H[c]);
  if (!out.element && !out.depth && !out.normal) return;
  // Id, depth and normal at the pixel centre
  Ray ray = camera.generateRay(x + 0.5, y + 0.5);
  RayHit rh = vis.intersect(ray.origin, ray.dir);
  const Patch *P = rh.hit ? &scene.patches[rh.patch] : nullptr;
  if (out.element)
    out.element->at(x, y, W, 0) =
        P ? float(solver_->hierarchy().findLeaf(rh.patch, P->to2D(rh.point))) : -1.0f;
  if (out.depth) out.depth->at(x, y, W, 0) = P ? float(rh.t) : 0.0f;
  if (out.normal)
    for (int c = 0; c < 3; ++c) out.normal->at(x, y, W, c) = P ? float(P->normal[c]) : 0.0f;
}

Image Renderer::render(const PinholeCamera &camera, RenderStats *stats) const {
  Timer timer;
  const Visibility &vis = solver_->visibility();
  uint64_t raysBefore = vis.raysCast();
  const int W = camera.width(), Hgt = camera.height(), spp = options_.spp;
  Image img(W, Hgt);
  if (options_.irradianceLayer) img.addLayer("irradiance", 3);
  if (options_.elementLayer) img.addLayer("element", 1, /*alwaysFloat=*/true);
  if (options_.depthLayer) img.addLayer("depth", 1, /*alwaysFloat=*/true);
  if (options_.normalLayer) img.addLayer("normal", 3);

  // Gather with a filter: the indirect irradiance of each pixel is kept apart by the patch its
  // rays left (pixels on more than two patches keep theirs), then averaged over the window's
  // pixels on the same patch
  bool filter = options_.mode == RenderMode::Gather && options_.filterRadius > 0;
  std::vector<IndirectParts> parts(filter ? img.pixelCount() : 0);
  const PixelTargets out{&img,
                         img.findLayer("irradiance"),
                         img.findLayer("element"),
                         img.findLayer("depth"),
                         img.findLayer("normal"),
                         filter ? &parts : nullptr};

  const int tilesX = (W + kTileSize - 1) / kTileSize, tilesY = (Hgt + kTileSize - 1) / kTileSize;
  Progress progress(std::string("render (") + renderModeName(options_.mode) + ")",
                    options_.progress ? uint64_t(W) * uint64_t(Hgt) : 0);
  if (!options_.progress) progress.done();
  const tbb::blocked_range<int> allTiles(0, tilesX * tilesY, 1);
  tbb::parallel_for(allTiles, [&](const tbb::blocked_range<int> &r) {
    std::vector<Hit> hits(static_cast<size_t>(spp));
    ShadeScratch scratch;
    for (int tile = r.begin(); tile < r.end(); ++tile) {
      int x0 = (tile % tilesX) * kTileSize, y0 = (tile / tilesX) * kTileSize;
      int x1 = std::min(W, x0 + kTileSize), y1 = std::min(Hgt, y0 + kTileSize);
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
          if (cancelRequested()) return;  // Ctrl-C: thrown below, once the workers stop
          renderPixel(camera, x, y, out, hits, scratch);
        }
      if (options_.progress) progress.update(uint64_t(x1 - x0) * uint64_t(y1 - y0));
    }
  });
  throwIfCancelled();
  progress.done();
  if (filter) filterIndirect(img, parts);
  if (stats) {
    stats->secondsSetup = secondsSetup_;
    stats->secondsRender = timer.seconds();
    stats->rays = vis.raysCast() - raysBefore;
    stats->spp = spp;
  }
  return img;
}

}  // namespace hrad
