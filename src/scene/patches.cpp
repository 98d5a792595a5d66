// Root patches from input faces: Newell plane, repeated-vertex and degeneracy removal, planarity
// split (ear clipping in the Newell plane), 2D frame, two-sided copies, black backs of emitters.
#include "scene/readers.h"

#include "core/box_tree.h"
#include "core/log.h"
#include "mesh/polygon2d.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>
#include <unordered_map>

namespace hrad::detail {
namespace {

// Newell's normal: twice the vector area of the polygon (exact for planar polygons, the
// least-squares-like average plane normal otherwise). Centred on the first vertex for precision.
Vec3 newellNormal(const std::vector<Vec3> &p) {
  Vec3 n(0.0);
  const Vec3 c = p[0];
  for (size_t i = 0; i < p.size(); ++i) {
    const Vec3 a = p[i] - c;
    const Vec3 b = p[(i + 1) % p.size()] - c;
    n.x += (a.y - b.y) * (a.z + b.z);
    n.y += (a.z - b.z) * (a.x + b.x);
    n.z += (a.x - b.x) * (a.y + b.y);
  }
  return n;
}

double orient(const Vec2 &a, const Vec2 &b, const Vec2 &c) {
  return cross2(b - a, c - a);
}

// p lies inside triangle abc grown by `margin` (a distance) along each edge.
bool nearTriangle(const Vec2 &a, const Vec2 &b, const Vec2 &c, const Vec2 &p, double margin) {
  return orient(a, b, p) >= -margin * glm::length(b - a) &&
         orient(b, c, p) >= -margin * glm::length(c - b) &&
         orient(c, a, p) >= -margin * glm::length(a - c);
}

// Shape quality of a triangle: 1 when equilateral, 0 when degenerate.
double shapeQuality(const Vec2 &a, const Vec2 &b, const Vec2 &c) {
  double edges = glm::dot(b - a, b - a) + glm::dot(c - b, c - b) + glm::dot(a - c, a - c);
  return edges > 0.0 ? 2.0 * std::sqrt(3.0) * orient(a, b, c) / edges : 0.0;
}

// Ear clipping of a simple counter-clockwise polygon, clipping the best-shaped ear each time so
// that no sliver is cut off along a nearly collinear chain; a fan for very large polygons or when
// no ear is found (numerically hopeless input).
std::vector<std::array<size_t, 3>> triangulate(const std::vector<Vec2> &p) {
  std::vector<std::array<size_t, 3>> tris;
  std::vector<size_t> idx(p.size());
  std::iota(idx.begin(), idx.end(), size_t(0));
  auto fan = [&]() {
    for (size_t k = 1; k + 1 < idx.size(); ++k) tris.push_back({idx[0], idx[k], idx[k + 1]});
  };
  if (p.size() > kMaxEarClipVertices) {
    // The constrained Delaunay triangulation (O(n log n)) keeps the input points exactly, so
    // each corner maps back to its vertex; a fan if one does not (it cannot for a simple ring)
    std::unordered_map<uint64_t, size_t> index;
    auto key = [](const Vec2 &q) {
      uint64_t x, y;
      std::memcpy(&x, &q.x, sizeof x);
      std::memcpy(&y, &q.y, sizeof y);
      return x * 0x9e3779b97f4a7c15ull ^ y;
    };
    for (size_t i = 0; i < p.size(); ++i) index.emplace(key(p[i]), i);
    for (const mesh::Triangle2 &t : mesh::triangulatePolygon(p)) {
      std::array<size_t, 3> corner{};
      for (int k = 0; k < 3; ++k) {
        auto it = index.find(key(t[size_t(k)]));
        if (it == index.end() || p[it->second] != t[size_t(k)]) {
          tris.clear();
          fan();
          return tris;
        }
        corner[size_t(k)] = it->second;
      }
      tris.push_back(corner);
    }
    if (tris.empty()) fan();
    return tris;
  }
  // The best ear no other vertex comes close to (a vertex just outside an ear would leave a
  // sliver behind), else the best ear at all.
  auto bestEar = [&](double closeRel) {
    const size_t m = idx.size();
    size_t best = m;
    double bestQuality = 0.0;
    for (size_t k = 0; k < m; ++k) {
      size_t a = idx[(k + m - 1) % m], b = idx[k], c = idx[(k + 1) % m];
      double quality = shapeQuality(p[a], p[b], p[c]);
      if (quality <= bestQuality) continue;  // reflex, collinear or worse than the best so far
      double margin = closeRel * std::max({glm::length(p[b] - p[a]), glm::length(p[c] - p[b]),
                                           glm::length(p[a] - p[c])});
      bool empty = true;
      for (size_t q : idx) {
        if (q == a || q == b || q == c || p[q] == p[a] || p[q] == p[b] || p[q] == p[c]) continue;
        if (nearTriangle(p[a], p[b], p[c], p[q], margin)) {
          empty = false;
          break;
        }
      }
      if (!empty) continue;
      best = k;
      bestQuality = quality;
    }
    return best;
  };
  while (idx.size() > 3) {
    const size_t m = idx.size();
    size_t best = bestEar(1e-3);
    if (best == m) best = bestEar(0.0);
    if (best == m) {
      fan();
      return tris;
    }
    tris.push_back({idx[(best + m - 1) % m], idx[best], idx[(best + 1) % m]});
    idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(best));
  }
  tris.push_back({idx[0], idx[1], idx[2]});
  return tris;
}

}  // namespace

// A patch on the given vertices (planar, CCW around their Newell normal). False if degenerate.
bool makePatch(const std::vector<Vec3> &vertices, double minArea, Patch &patch) {
  Vec3 n = newellNormal(vertices);
  double len = glm::length(n);
  if (!(0.5 * len > minArea) || !std::isfinite(len)) return false;
  patch.vertices = vertices;
  patch.normal = n / len;
  patch.origin = vertices[0];
  Vec3 t = vertices[1] - vertices[0];
  t -= glm::dot(t, patch.normal) * patch.normal;
  double tl = glm::length(t);
  if (!(tl > 0.0)) return false;
  patch.tangent = t / tl;
  patch.bitangent = glm::cross(patch.normal, patch.tangent);
  patch.polygon.clear();
  patch.polygon.reserve(vertices.size());
  patch.bounds2 = Bounds2{};
  double area2 = 0.0;
  for (const Vec3 &v : vertices) {
    patch.polygon.push_back(patch.to2D(v));
    patch.bounds2.extend(patch.polygon.back());
  }
  for (size_t i = 0; i < patch.polygon.size(); ++i)
    area2 += cross2(patch.polygon[i], patch.polygon[(i + 1) % patch.polygon.size()]);
  patch.area = 0.5 * area2;
  return patch.area > minArea && std::isfinite(patch.area);
}

bool fitUvMap(Patch &patch) {
  if (patch.uvs.empty()) return true;
  HRAD_CHECK(patch.uvs.size() == patch.polygon.size());
  // Least squares uv = a + M q, centred on the means for conditioning
  const size_t n = patch.polygon.size();
  Vec2 qm(0.0), um(0.0);
  for (size_t i = 0; i < n; ++i) {
    qm += patch.polygon[i];
    um += patch.uvs[i];
  }
  qm /= double(n);
  um /= double(n);
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  Vec2 sxu(0.0), syu(0.0);
  Vec2 uvLo = patch.uvs[0], uvHi = patch.uvs[0];
  for (size_t i = 0; i < n; ++i) {
    const Vec2 d = patch.polygon[i] - qm, e = patch.uvs[i] - um;
    sxx += d.x * d.x;
    sxy += d.x * d.y;
    syy += d.y * d.y;
    sxu += d.x * e;
    syu += d.y * e;
    uvLo = glm::min(uvLo, patch.uvs[i]);
    uvHi = glm::max(uvHi, patch.uvs[i]);
  }
  const double det = sxx * syy - sxy * sxy;
  if (!(std::abs(det) > 0.0) || !std::isfinite(det)) {
    patch.uvDx = patch.uvDy = Vec2(0.0);
  } else {
    patch.uvDx = (syy * sxu - sxy * syu) / det;
    patch.uvDy = (sxx * syu - sxy * sxu) / det;
  }
  patch.uvOrigin = um - qm.x * patch.uvDx - qm.y * patch.uvDy;
  const double uvExtent = std::max(uvHi.x - uvLo.x, uvHi.y - uvLo.y);
  const double tol = kUvAffineAbs + kUvAffineRel * uvExtent;
  for (size_t i = 0; i < n; ++i) {
    const Vec2 r = patch.uvAt(patch.polygon[i]) - patch.uvs[i];
    if (!(std::max(std::abs(r.x), std::abs(r.y)) <= tol)) return false;
  }
  return true;
}

void inheritUvs(const Patch &parent, Patch &piece) {
  piece.uvs.clear();
  if (!parent.hasUvs()) return;
  piece.uvs.reserve(piece.vertices.size());
  for (const Vec3 &v : piece.vertices) piece.uvs.push_back(parent.uvAt(v));
  fitUvMap(piece);
}

namespace {

// A planar piece of a face: its corners and their texture coordinates (parallel, or empty).
struct Piece {
  std::vector<Vec3> vertices;
  std::vector<Vec2> uvs;
};

// A warning about one input face, kept until the faces built in parallel are reported in order.
struct FaceWarning {
  std::string code, message;
  double value;
};

// Warns about one input face, naming it by index, line and object.
struct FaceReporter {
  const InputFace &face;
  size_t fi;
  const std::string &objectName;
  std::vector<FaceWarning> &out;

  void operator()(const std::string &code, const std::string &message, double value) const {
    out.push_back({code,
                   "face " + std::to_string(fi) + " (line " + std::to_string(face.loc.line) +
                       ") of " + inQuotes(objectName) + ": " + message,
                   value});
  }
};

// Copies the face's positions into pts and sets the extent of their box; false when a
// coordinate or the extent is not finite.
bool faceVertices(const Scene &scene, const InputFace &face, std::vector<Vec3> &pts,
                  std::vector<Vec2> &uvs, double &extent) {
  pts.clear();
  uvs.clear();
  Bounds3 box;
  bool finite = true;
  for (uint32_t v : face.vertices) {
    const Vec3 &p = scene.input.positions[v];
    finite = finite && isFinite(p);
    pts.push_back(p);
    box.extend(p);
  }
  if (face.uvs.size() == face.vertices.size()) {
    uvs.reserve(face.uvs.size());
    for (uint32_t t : face.uvs) {
      const Vec2 &uv = scene.input.uvs[t];
      finite = finite && std::isfinite(uv.x) && std::isfinite(uv.y);
      uvs.push_back(uv);
    }
  }
  extent = box.extent();
  return finite && std::isfinite(extent);
}

// Drop consecutive repeated vertices (also across the closing edge), and their uvs with them.
std::vector<Vec3> dropRepeatedVertices(const FaceReporter &report, const std::vector<Vec3> &pts,
                                       std::vector<Vec2> &uvs, double extent) {
  const double same = kRepeatedVertexRel * extent;
  size_t before = pts.size();
  std::vector<Vec3> kept;
  std::vector<Vec2> keptUvs;
  kept.reserve(pts.size());
  keptUvs.reserve(uvs.size());
  for (size_t i = 0; i < pts.size(); ++i)
    if (kept.empty() || glm::length(pts[i] - kept.back()) > same) {
      kept.push_back(pts[i]);
      if (!uvs.empty()) keptUvs.push_back(uvs[i]);
    }
  while (kept.size() > 1 && glm::length(kept.front() - kept.back()) <= same) {
    kept.pop_back();
    if (!keptUvs.empty()) keptUvs.pop_back();
  }
  uvs.swap(keptUvs);
  if (kept.size() < before)
    report("repeated-vertex",
           std::to_string(before - kept.size()) + " repeated consecutive vertices dropped",
           static_cast<double>(before - kept.size()));
  return kept;
}

// Distance to the Newell plane through the centroid, and the face seen in that plane.
double flattenFace(const std::vector<Vec3> &kept, const Vec3 &nh, std::vector<Vec2> &flat) {
  Vec3 centroid(0.0);
  for (const Vec3 &p : kept) centroid += p;
  centroid /= static_cast<double>(kept.size());
  double deviation = 0.0;
  for (const Vec3 &p : kept) deviation = std::max(deviation, std::abs(glm::dot(p - centroid, nh)));
  const Vec3 u = glm::normalize(std::abs(nh.x) > 0.9 ? glm::cross(nh, Vec3(0, 1, 0))
                                                     : glm::cross(nh, Vec3(1, 0, 0)));
  const Vec3 w = glm::cross(nh, u);
  flat.clear();
  for (const Vec3 &p : kept) flat.push_back({glm::dot(p - centroid, u), glm::dot(p - centroid, w)});
  return deviation;
}

// The face as one piece, or as triangles when it is not planar.
std::vector<Piece> planarPieces(const FaceReporter &report, std::vector<Vec3> &kept,
                                std::vector<Vec2> &uvs, const std::vector<Vec2> &flat,
                                double deviation, double extent) {
  std::vector<Piece> pieces;
  if (deviation > kNonPlanarRel * extent) {
    for (const auto &t : triangulate(flat)) {
      Piece piece{{kept[t[0]], kept[t[1]], kept[t[2]]}, {}};
      if (!uvs.empty()) piece.uvs = {uvs[t[0]], uvs[t[1]], uvs[t[2]]};
      pieces.push_back(std::move(piece));
    }
    report("non-planar",
           "not planar (a vertex is " + fmtNumber(deviation) + " off its plane, " +
               fmtNumber(deviation / extent) + " of the face's extent); split into " +
               std::to_string(pieces.size()) + " triangles",
           deviation);
  } else {
    pieces.push_back({std::move(kept), std::move(uvs)});
  }
  return pieces;
}

// Adds one planar piece of a face as a patch, and its back for a two-sided material.
void addPiecePatch(const Patch &proto, bool twoSided, double minArea, Piece &piece,
                   std::vector<Patch> &out) {
  Patch patch = proto;
  if (!makePatch(piece.vertices, minArea, patch)) return;  // a sliver of a split face
  patch.uvs = piece.uvs;
  fitUvMap(patch);
  if (!twoSided) {
    out.push_back(std::move(patch));
    return;
  }
  std::reverse(piece.vertices.begin(), piece.vertices.end());
  Patch back = patch;
  back.reversed = true;
  const bool hasBack = makePatch(piece.vertices, minArea, back);
  if (hasBack) inheritUvs(patch, back);
  out.push_back(std::move(patch));
  if (hasBack) out.push_back(std::move(back));
}

// Adds a patch per piece of face fi, and its back for a two-sided material. A piece whose
// texture coordinates are not an affine image of its plane is split into triangles, each of
// which maps affinely.
void addFacePatches(const Scene &scene, const InputFace &face, size_t fi, double minArea,
                    std::vector<Piece> &pieces, std::vector<Patch> &out) {
  const bool twoSided = scene.materials[face.material].twoSided;
  Patch proto;
  proto.material = face.material;
  proto.object = face.object;
  proto.face = static_cast<uint32_t>(fi);
  proto.loc = face.loc;
  for (Piece &piece : pieces) {
    if (piece.uvs.size() > 3) {
      Patch probe = proto;
      if (makePatch(piece.vertices, minArea, probe)) {
        probe.uvs = piece.uvs;
        if (!fitUvMap(probe)) {
          for (const auto &t : triangulate(probe.polygon)) {
            Piece tri{{piece.vertices[t[0]], piece.vertices[t[1]], piece.vertices[t[2]]},
                      {piece.uvs[t[0]], piece.uvs[t[1]], piece.uvs[t[2]]}};
            addPiecePatch(proto, twoSided, minArea, tri, out);
          }
          continue;
        }
      }
    }
    addPiecePatch(proto, twoSided, minArea, piece, out);
  }
}

// Checks face fi and appends its patches to `out`, or tells `warnings` why it is dropped.
void buildFacePatches(const Scene &scene, size_t fi, std::vector<Vec3> &pts,
                      std::vector<Vec2> &flat, std::vector<Patch> &out,
                      std::vector<FaceWarning> &warnings) {
  const InputFace &face = scene.input.faces[fi];
  const FaceReporter report{face, fi, scene.objects[face.object], warnings};

  double extent = 0.0;
  std::vector<Vec2> uvs;
  if (!faceVertices(scene, face, pts, uvs, extent)) {
    report("degenerate-face", "non-finite coordinates; dropped", 0.0);
    return;
  }
  std::vector<Vec3> kept = dropRepeatedVertices(report, pts, uvs, extent);
  if (kept.size() < 3) {
    report("degenerate-face", "fewer than 3 distinct vertices; dropped", 0.0);
    return;
  }

  const double minArea = kDegenerateAreaRel * extent * extent;
  const Vec3 n = newellNormal(kept);
  const double area = 0.5 * glm::length(n);
  if (!(area > minArea)) {
    report("degenerate-face", "zero area (" + fmtNumber(area) + "); dropped", area);
    return;
  }
  const Vec3 nh = glm::normalize(n);
  const double deviation = flattenFace(kept, nh, flat);
  if (kept.size() > 3 && !mesh::isSimplePolygon(flat)) {
    report("self-intersecting-face", "the polygon crosses or touches itself; dropped", 0.0);
    return;
  }
  std::vector<Piece> pieces = planarPieces(report, kept, uvs, flat, deviation, extent);
  addFacePatches(scene, face, fi, minArea, pieces, out);
}

}  // namespace

void buildPatches(Loader &loader) {
  Scene &scene = loader.scene;
  scene.patches.clear();
  scene.bounds = Bounds3{};
  const size_t n = scene.input.faces.size();
  scene.patches.reserve(n);

  // The faces are built in parallel, a block at a time, then their patches and warnings are
  // taken in face order: the same patches and warnings for any number of threads
  struct Built {
    std::vector<Patch> patches;
    std::vector<FaceWarning> warnings;
  };
  struct Scratch {
    std::vector<Vec3> pts;
    std::vector<Vec2> flat;
  };
  constexpr size_t kBlock = 4096;
  std::vector<Built> built(std::min(n, kBlock));
  tbb::enumerable_thread_specific<Scratch> scratch;
  Progress progress("building patches", n);
  for (size_t start = 0; start < n; start += kBlock) {
    loader.poll();
    const size_t count = std::min(kBlock, n - start);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 64), [&](const auto &range) {
      Scratch &s = scratch.local();
      for (size_t k = range.begin(); k != range.end(); ++k) {
        built[k].patches.clear();
        built[k].warnings.clear();
        buildFacePatches(scene, start + k, s.pts, s.flat, built[k].patches, built[k].warnings);
      }
    });
    for (size_t k = 0; k < count; ++k) {
      const size_t fi = start + k;
      const InputFace &face = scene.input.faces[fi];
      for (const FaceWarning &w : built[k].warnings)
        loader.diagnose(Severity::Warning, w.code, w.message, face.loc, scene.objects[face.object],
                        static_cast<int64_t>(fi), w.value);
      for (Patch &patch : built[k].patches) {
        for (const Vec3 &v : patch.vertices) scene.bounds.extend(v);
        scene.patches.push_back(std::move(patch));
      }
    }
    progress.update(count);
  }
}

}  // namespace hrad::detail

namespace hrad::detail {

void addEmitterBacks(Loader &loader) {
  Scene &scene = loader.scene;
  const double extent = scene.bounds.extent();
  if (!(extent > 0.0)) return;
  // A patch Q can see the back of emitter patch P when Q has a vertex behind P's plane and P has
  // one in front of Q's plane (farther than tol): a panel flush with its ceiling has nothing
  // behind it, a lamp hanging under it has, and the inside faces of a closed emitting box do
  // not face each other's backs. Occlusion is not tested: a back that is seen from nowhere only
  // adds a patch that receives nothing.
  const double tol = kNonPlanarRel * extent;
  // True if a vertex of q lies farther than tol on the `side` (+1 front, -1 back) of plane's plane
  auto onSide = [&](const Patch &plane, const Patch &q, double side) {
    for (const Vec3 &v : q.vertices)
      if (side * glm::dot(v - plane.origin, plane.normal) > tol) return true;
    return false;
  };
  // Candidates Q from a tree over the patches' boxes, entering only boxes that reach farther than
  // tol behind P's plane: the cost follows what lies behind each emitter, not the patch count
  const size_t n = scene.patches.size();
  auto needsBack = [&](const Patch &P) {
    const Material &m = scene.materials[P.material];
    return m.isEmitter() && !m.twoSided && !P.reversed;
  };
  // (a scene without one-sided emitters, such as one that fails for having none, needs no tree)
  if (std::none_of(scene.patches.begin(), scene.patches.end(), needsBack)) return;
  std::vector<Bounds3> boxes(n);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const auto &range) {
    for (size_t j = range.begin(); j != range.end(); ++j)
      for (const Vec3 &v : scene.patches[j].vertices) boxes[j].extend(v);
  });
  const BoxTree tree(boxes);
  boxes = {};
  auto backSeen = [&](size_t i) {
    const Patch &P = scene.patches[i];
    const Vec3 &nP = P.normal;
    const double offset = glm::dot(P.origin, nP);
    auto reachesBehind = [&](const Bounds3 &b) {
      const double lowest = glm::dot(b.center(), nP) - offset - b.halfWidth(nP);
      return lowest < -0.5 * tol;  // (looser than the exact test: rounding)
    };
    return tree.any(reachesBehind, [&](uint32_t j) {
      return j != i && onSide(P, scene.patches[j], -1.0) && onSide(scene.patches[j], P, 1.0);
    });
  };

  std::unordered_map<uint32_t, uint32_t> backMaterial;  // emitter material -> its black back
  std::vector<Patch> backs;
  for (size_t i = 0; i < n; ++i) {
    if (i % 256 == 0) loader.poll();
    const Patch &P = scene.patches[i];
    const Material &m = scene.materials[P.material];
    if (!needsBack(P) || !backSeen(i)) continue;
    auto [it, inserted] = backMaterial.try_emplace(P.material, 0u);
    if (inserted) {
      Material back;
      back.name = m.name + " (back)";
      back.emitterBack = true;
      back.loc = m.loc;
      it->second = uint32_t(scene.materials.size());
      scene.materials.push_back(std::move(back));
    }
    std::vector<Vec3> verts(P.vertices.rbegin(), P.vertices.rend());
    Patch back;
    back.material = it->second;
    back.object = P.object;
    back.face = P.face;
    back.reversed = true;
    back.loc = P.loc;
    if (makePatch(verts, 0.0, back)) backs.push_back(std::move(back));
  }
  if (backs.empty()) return;
  loader.diagnose(Severity::Info, "emitter-back",
                  std::to_string(backs.size()) +
                      (backs.size() == 1 ? " patch of a one-sided emitter faces other "
                                           "geometry with its back"
                                         : " patches of one-sided emitters face other "
                                           "geometry with their backs") +
                      ": each gets a black back, so the light "
                      "reaching it is absorbed there and reported apart (absorbed by back "
                      "faces), not lost",
                  FileLoc{scene.path}, {}, -1, double(backs.size()));
  scene.patches.reserve(scene.patches.size() + backs.size());  // (not twice the patches)
  for (Patch &b : backs) scene.patches.push_back(std::move(b));
}

}  // namespace hrad::detail
