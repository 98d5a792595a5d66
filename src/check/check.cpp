#include "check/check.h"

#include "check/sight.h"
#include "core/union_find.h"
#include "mesh/intersect3d.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numeric>
#include <ostream>
#include <set>
#include <sstream>
#include <string_view>
#include <tuple>
#include <unordered_map>

namespace hrad {

namespace {

// Finding codes in report order; codes of the loader that are not listed sort after them.
const char *const kCodeOrder[] = {
    "degenerate-face", "repeated-vertex",   "self-intersecting-face", "non-planar",
    "sliver-face",     "duplicate-face",    "coincident-face",        "intersecting-faces",
    "t-junction",      "open-boundary",     "single-sided-sheet",     "emitter-facing-away",
    "emitter-gap",     "reflectance-range", "specular-material",      "ignored-key"};

int codeRank(const std::string &code) {
  for (size_t i = 0; i < std::size(kCodeOrder); ++i)
    if (code == kCodeOrder[i]) return int(i);
  return int(std::size(kCodeOrder));
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string point(const Vec3 &p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.6g, %.6g, %.6g)", p.x, p.y, p.z);
  return buf;
}

std::string percent(double fraction) {
  return num(100.0 * fraction) + "%";
}

// One input face, cleaned of consecutive repeated vertices, with its plane.
struct Face {
  std::vector<Vec3> pts;
  std::vector<uint32_t> ids;  // welded vertex ids of pts
  Bounds3 box;
  Vec3 normal{0.0}, centroid{0.0};
  double area = 0.0, size = 0.0, deviation = 0.0;
  bool valid = false;      // finite, in range, >= 3 distinct vertices, area > 0
  bool duplicate = false;  // same vertices as an earlier face: left out of later checks
  bool crossing = false;   // a large face whose edges cross: not triangulated, left out likewise
  bool emitter = false, twoSided = false;
  bool triangulate = false;  // valid and not crossing itself: cut into tris
  std::vector<mesh::FaceTriangle> tris;
};

struct Edge {
  uint32_t a, b;  // welded ids, a < b
  std::vector<uint32_t> faces;
};

uint64_t edgeKey(uint32_t a, uint32_t b) {
  return (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
}

Bounds3 grown(Bounds3 b, double by) {
  if (b.empty()) return b;
  b.lo -= Vec3(by);
  b.hi += Vec3(by);
  return b;
}

class Checker {
 public:
  Checker(const Scene &scene, const CheckOptions &options) : scene_(scene), opt_(options) {}

  CheckReport run() {
    prepare();
    checkFaces();
    checkDuplicates();
    checkCoincident();
    checkCrossing();
    checkTJunctions();
    checkOpenBoundaries();
    checkThinSheets();
    checkEmitters();
    return finish();
  }

 private:
  // Scene extent, vertex welding and per-face geometry
  void prepare() {
    const auto &positions = scene_.input.positions;
    Bounds3 all;
    for (const Vec3 &p : positions)
      if (isFinite(p)) all.extend(p);
    extent_ = all.extent();
    tol_ = opt_.relTolerance * extent_;
    weld(all);

    // The faces are prepared and triangulated in parallel, a block at a time, their findings
    // kept per face and then taken in face order: the same for any number of threads
    faces_.resize(scene_.input.faces.size());
    constexpr size_t kBlock = 8192;
    std::vector<std::vector<Diagnostic>> findings(std::min(faces_.size(), kBlock));
    for (size_t start = 0; start < faces_.size(); start += kBlock) {
      const size_t count = std::min(kBlock, faces_.size() - start);
      tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 64), [&](const auto &range) {
        for (size_t k = range.begin(); k != range.end(); ++k) {
          const auto f = uint32_t(start + k);
          findings[k].clear();
          prepareFace(f, findings[k]);
          if (faces_[f].triangulate) faces_[f].tris = mesh::triangulateFace(faces_[f].pts, f);
        }
      });
      for (size_t k = 0; k < count; ++k)
        for (Diagnostic &d : findings[k]) found_.push_back(std::move(d));
    }
    for (const Face &face : faces_) triangles_ += face.tris.size();
  }

  void weld(const Bounds3 &all) {
    const auto &positions = scene_.input.positions;
    welded_.assign(positions.size(), kInvalidId);
    double cell = tol_ > 0.0 ? tol_ : 1.0;
    auto key = [&](int64_t x, int64_t y, int64_t z) {
      return uint64_t(x) * 73856093u ^ uint64_t(y) * 19349663u ^ uint64_t(z) * 83492791u;
    };
    std::unordered_multimap<uint64_t, uint32_t> grid;
    for (size_t i = 0; i < positions.size(); ++i) {
      const Vec3 &p = positions[i];
      if (!isFinite(p)) {
        welded_[i] = uint32_t(weldedPos_.size());
        weldedPos_.push_back(p);
        continue;
      }
      Vec3 g = (p - all.lo) / cell;
      int64_t cx = int64_t(std::floor(g.x)), cy = int64_t(std::floor(g.y)),
              cz = int64_t(std::floor(g.z));
      uint32_t found = kInvalidId;
      for (int dx = -1; dx <= 1 && found == kInvalidId; ++dx)
        for (int dy = -1; dy <= 1 && found == kInvalidId; ++dy)
          for (int dz = -1; dz <= 1 && found == kInvalidId; ++dz) {
            auto range = grid.equal_range(key(cx + dx, cy + dy, cz + dz));
            for (auto it = range.first; it != range.second; ++it)
              if (glm::length(weldedPos_[it->second] - p) <= tol_) {
                found = it->second;
                break;
              }
          }
      if (found == kInvalidId) {
        found = uint32_t(weldedPos_.size());
        weldedPos_.push_back(p);
        grid.emplace(key(cx, cy, cz), found);
      }
      welded_[i] = found;
    }
  }

  // Prepares face f; its findings go to `out`
  void prepareFace(uint32_t f, std::vector<Diagnostic> &out) {
    const InputFace &in = scene_.input.faces[f];
    Face &face = faces_[f];
    const auto &positions = scene_.input.positions;
    if (in.material < scene_.materials.size()) {
      const Material &m = scene_.materials[in.material];
      face.emitter = m.isEmitter();
      face.twoSided = m.twoSided;
    }
    for (uint32_t v : in.vertices) {
      if (v >= positions.size()) {
        addTo(out, Severity::Error, "degenerate-face", f, double(v),
              describe(f) + " refers to vertex " + std::to_string(v + 1) + " but only " +
                  std::to_string(positions.size()) + " exist");
        return;
      }
      if (!isFinite(positions[v])) {
        addTo(
            out, Severity::Warning, "degenerate-face", f, 0.0,
            describe(f) + " has a vertex with a NaN or infinite coordinate " + point(positions[v]));
        return;
      }
    }

    // Repeated vertices, then drop consecutive repeats
    std::vector<uint32_t> ids;
    for (uint32_t v : in.vertices) ids.push_back(welded_[v]);
    std::vector<uint32_t> sorted = ids;
    std::sort(sorted.begin(), sorted.end());
    size_t distinct = size_t(std::unique(sorted.begin(), sorted.end()) - sorted.begin());
    if (distinct < ids.size())
      addTo(out, Severity::Warning, "repeated-vertex", f, double(ids.size() - distinct),
            describe(f) + " repeats " + std::to_string(ids.size() - distinct) + " of its " +
                std::to_string(ids.size()) + " vertices (same index or same position within " +
                num(tol_) + ")");
    for (size_t i = 0; i < ids.size(); ++i) {
      if (!face.ids.empty() && face.ids.back() == ids[i]) continue;
      face.ids.push_back(ids[i]);
      face.pts.push_back(positions[in.vertices[i]]);
    }
    while (face.ids.size() > 1 && face.ids.front() == face.ids.back()) {
      face.ids.pop_back();
      face.pts.pop_back();
    }
    for (const Vec3 &p : face.pts) face.box.extend(p);
    face.size = face.box.extent();

    // Area and plane
    Vec3 areaVec(0.0);
    for (size_t i = 0, n = face.pts.size(); i < n; ++i)
      areaVec += glm::cross(face.pts[i], face.pts[(i + 1) % n]);
    face.area = 0.5 * glm::length(areaVec);
    face.normal = mesh::newellNormal(face.pts);
    for (const Vec3 &p : face.pts) face.centroid += p / double(face.pts.size());
    if (distinct < 3 || face.area <= 1e-10 * face.size * face.size || face.normal == Vec3(0.0)) {
      addTo(out, Severity::Warning, "degenerate-face", f, face.area,
            describe(f) + " has zero area (" + std::to_string(distinct) +
                " distinct vertices, area " + num(face.area) + ")");
      return;
    }
    for (const Vec3 &p : face.pts)
      face.deviation = std::max(face.deviation, std::abs(glm::dot(p - face.centroid, face.normal)));
    face.valid = true;
    // The triangulation of a large face adds a vertex where its edges cross, and a face can
    // cross itself at every pair of edges (a star polygon): O(n^2) vertices and triangles. Such
    // a face is reported and left out instead (the loader drops it)
    if (face.pts.size() > mesh::kMaxEarClipFaceVertices && mesh::outlineCrossesItself(face.pts)) {
      face.crossing = true;
      addTo(out, Severity::Warning, "self-intersecting-face", f, 0.0,
            describe(f) + " crosses itself: two of its " + std::to_string(face.pts.size()) +
                " edges cross; it is left out of the checks between faces (the loader drops it)");
      return;
    }
    face.triangulate = true;
  }

  // Non-planar and sliver faces
  void checkFaces() {
    for (uint32_t f = 0; f < faces_.size(); ++f) {
      const Face &face = faces_[f];
      if (!face.valid) continue;
      if (face.deviation > opt_.planarity * face.size) reportNonPlanar(f);
      reportSliver(f);
    }
  }

  void reportNonPlanar(uint32_t f) {
    const Face &face = faces_[f];
    double corner = 0.0;
    const size_t n = face.pts.size();
    if (n <= 64) {
      for (size_t i = 0; i < n; ++i) {
        std::vector<Vec3> others = face.pts;
        others.erase(others.begin() + long(i));
        Vec3 normal = mesh::newellNormal(others), c(0.0);
        for (const Vec3 &p : others) c += p / double(others.size());
        corner = std::max(corner, std::abs(glm::dot(face.pts[i] - c, normal)));
      }
    } else {
      // The same in O(n): dropping vertex i replaces edges (i-1, i), (i, i+1) of Newell's sum
      // by (i-1, i+1), and its share of the centroid
      auto term = [](const Vec3 &a, const Vec3 &b) {
        return Vec3((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x),
                    (a.x - b.x) * (a.y + b.y));
      };
      Vec3 total(0.0), sum(0.0);
      for (size_t i = 0; i < n; ++i) {
        total += term(face.pts[i], face.pts[(i + 1) % n]);
        sum += face.pts[i];
      }
      for (size_t i = 0; i < n; ++i) {
        const Vec3 &prev = face.pts[(i + n - 1) % n], &p = face.pts[i],
                   &next = face.pts[(i + 1) % n];
        Vec3 normal = total - term(prev, p) - term(p, next) + term(prev, next);
        double len = glm::length(normal);
        if (!(len > 0.0) || !std::isfinite(len)) continue;
        Vec3 c = (sum - p) / double(n - 1);
        corner = std::max(corner, std::abs(glm::dot(p - c, normal / len)));
      }
    }
    add(Severity::Warning, "non-planar", f, face.deviation,
        describe(f) + " is not planar: its vertices lie up to " + num(face.deviation) +
            " from the best-fit plane (" + percent(face.deviation / face.size) +
            " of the face size " + num(face.size) + "); a corner is " + num(corner) +
            " off the plane of the other vertices");
  }

  void reportSliver(uint32_t f) {
    const Face &face = faces_[f];
    const size_t n = face.pts.size();
    double minAngle = 180.0;
    for (size_t i = 0; i < n; ++i) {
      Vec3 a = face.pts[(i + n - 1) % n] - face.pts[i], b = face.pts[(i + 1) % n] - face.pts[i];
      double c = glm::dot(a, b) / (glm::length(a) * glm::length(b));
      minAngle = std::min(minAngle, std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / kPi);
    }
    double aspect = face.size * face.size / face.area;
    if (minAngle >= opt_.sliverAngleDeg && aspect <= opt_.sliverAspect) return;
    add(Severity::Warning, "sliver-face", f, minAngle,
        describe(f) + " is a sliver: smallest corner angle " + num(minAngle) +
            " degrees, size^2/area " + num(aspect) + " (thresholds " + num(opt_.sliverAngleDeg) +
            " degrees, " + num(opt_.sliverAspect) + ")");
  }

  // Faces with the same vertex set as an earlier face
  void checkDuplicates() {
    std::map<std::vector<uint32_t>, uint32_t> first;
    for (uint32_t f = 0; f < faces_.size(); ++f) {
      Face &face = faces_[f];
      if (!face.valid) continue;
      std::vector<uint32_t> key = face.ids;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = first.emplace(key, f);
      if (inserted) continue;
      face.duplicate = true;
      uint32_t g = it->second;
      bool same = glm::dot(face.normal, faces_[g].normal) > 0.0;
      add(same ? Severity::Warning : Severity::Info, "duplicate-face", f, face.area,
          describe(f) + " duplicates " + describeOther(g) + ": same " + std::to_string(key.size()) +
              " vertices, " +
              (same ? "same orientation" : "back to back (a two-sided sheet, fine if intended)"));
    }
  }

  bool inPlaneOf(const Face &plane, const Face &other) const {
    double limit = tol_ + plane.deviation + other.deviation;
    for (const Vec3 &p : other.pts)
      if (std::abs(glm::dot(p - plane.centroid, plane.normal)) > limit) return false;
    return true;
  }

  double overlapArea(const Face &a, const Face &b, const Vec3 &normal) const {
    return mesh::coplanarOverlapArea(a.tris, b.tris, normal);
  }

  // Distinct faces in one plane overlapping with positive area
  void checkCoincident() {
    std::vector<Bounds3> boxes(faces_.size());
    for (size_t f = 0; f < faces_.size(); ++f)
      if (usable(uint32_t(f))) boxes[f] = grown(faces_[f].box, tol_);
    // The overlaps in parallel, then reported in pair order
    const std::vector<mesh::IndexPair> pairs = mesh::overlappingBoxes(boxes);
    std::vector<double> overlaps(pairs.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, pairs.size(), 256), [&](const auto &range) {
      for (size_t k = range.begin(); k != range.end(); ++k) {
        const Face &a = faces_[pairs[k].first], &b = faces_[pairs[k].second];
        overlaps[k] = inPlaneOf(a, b) && inPlaneOf(b, a) ? overlapArea(a, b, a.normal) : -1.0;
      }
    });
    for (size_t k = 0; k < pairs.size(); ++k) {
      const auto [f, g] = pairs[k];
      const Face &a = faces_[f], &b = faces_[g];
      if (overlaps[k] < 0.0) continue;
      const double overlap = overlaps[k];
      double smaller = std::min(a.area, b.area);
      if (overlap <= 1e-6 * smaller) continue;
      coincident_.insert({f, g});
      bool same = glm::dot(a.normal, b.normal) > 0.0;
      add(same ? Severity::Warning : Severity::Info, "coincident-face", g, overlap,
          describe(g) + " overlaps " + describeOther(f) + " in the same plane: overlap area " +
              num(overlap) + " (" + percent(std::min(1.0, overlap / smaller)) +
              " of the smaller face), " +
              (same ? "same orientation" : "back to back (a two-sided sheet, fine if intended)"));
    }
  }

  // Faces whose interiors cross (exact test on their triangles), deeper than the tolerance
  void checkCrossing() {
    std::vector<mesh::FaceTriangle> tris;
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f)) tris.insert(tris.end(), faces_[f].tris.begin(), faces_[f].tris.end());
    // A pair of triangles matters unless its faces coincide (they are reported as such) or every
    // point of its intersection is provably within the tolerance of one face's outline (the depth
    // below would not pass it): bounds in doubles, with a slack far above their rounding errors
    double scale = extent_;
    for (const mesh::FaceTriangle &t : tris)
      for (const Vec3 &p : t.v)
        scale = std::max({scale, std::abs(p.x), std::abs(p.y), std::abs(p.z)});
    const double slack = 1e-9 * scale;
    auto matters = [&](const mesh::FaceTriangle &a, const mesh::FaceTriangle &b) {
      if (coincident_.count({a.face, b.face})) return false;
      if (!(tol_ > 0.0)) return true;
      const double reach = std::min(outlineReach(a, b, faces_[a.face], slack),
                                    outlineReach(b, a, faces_[b.face], slack));
      return !(reach + slack <= tol_);
    };
    for (const mesh::FaceCrossing &c : mesh::crossingFaces(tris, matters)) {
      if (coincident_.count({c.a, c.b})) continue;
      double depth = 0.0;
      for (const auto &piece : c.pieces)
        for (const Vec3 &p : {piece[0], 0.5 * (piece[0] + piece[1]), piece[1]})
          depth = std::max(
              depth, std::min(outlineDistance(p, faces_[c.a]), outlineDistance(p, faces_[c.b])));
      if (depth <= tol_) continue;
      add(Severity::Warning, "intersecting-faces", c.b, depth,
          describe(c.b) + " intersects " + describeOther(c.a) + ": their interiors cross, up to " +
              num(depth) + " from the faces' outlines (light leaks through the cut)");
    }
  }

  // An upper bound on the distance to the outline of `face` (which t is part of) of every point of
  // triangle t that lies in the plane of triangle o: t is clipped to the slab within `slack` of
  // that plane, and the distance to one outline edge, a convex function, is largest at a corner
  // of the clipped part. Infinity when no bound is found cheaply.
  static double outlineReach(const mesh::FaceTriangle &t, const mesh::FaceTriangle &o,
                             const Face &face, double slack) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    const size_t n = face.pts.size();
    if (n > 64) return kInf;
    const Vec3 normal = glm::cross(o.v[1] - o.v[0], o.v[2] - o.v[0]);
    const double len = glm::length(normal);
    if (!(len > 0.0) || !std::isfinite(len)) return kInf;
    const Vec3 unit = normal / len;
    std::array<Vec3, 8> ring, next;
    size_t count = 3;
    for (int k = 0; k < 3; ++k) ring[size_t(k)] = t.v[size_t(k)];
    // Keeps the part of the ring where side * (height - offset) <= 0
    auto clip = [&](double side, double offset) {
      size_t m = 0;
      for (size_t i = 0; i < count; ++i) {
        const Vec3 &p = ring[i], &q = ring[(i + 1) % count];
        const double fp = side * (glm::dot(unit, p - o.v[0]) - offset),
                     fq = side * (glm::dot(unit, q - o.v[0]) - offset);
        if (fp <= 0.0) next[m++] = p;
        if ((fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0))
          next[m++] = p + (fp / (fp - fq)) * (q - p);
      }
      count = m;
      ring = next;
    };
    clip(1.0, slack);
    clip(-1.0, -slack);
    if (count == 0) return kInf;
    double best = kInf;
    for (size_t i = 0; i < n; ++i) {
      const Vec3 &a = face.pts[i], d = face.pts[(i + 1) % n] - a;
      double far = 0.0;
      for (size_t k = 0; k < count; ++k) {
        const Vec3 &p = ring[k];
        const double s =
            std::clamp(glm::dot(p - a, d) / std::max(glm::dot(d, d), 1e-300), 0.0, 1.0);
        far = std::max(far, glm::length(a + s * d - p));
      }
      best = std::min(best, far);
    }
    return std::isfinite(best) ? best : kInf;
  }

  // Distance from p to the outline of a face
  static double outlineDistance(const Vec3 &p, const Face &face) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0, n = face.pts.size(); i < n; ++i) {
      const Vec3 &a = face.pts[i], d = face.pts[(i + 1) % n] - a;
      double t = std::clamp(glm::dot(p - a, d) / std::max(glm::dot(d, d), 1e-300), 0.0, 1.0);
      best = std::min(best, glm::length(a + t * d - p));
    }
    return best;
  }

  // Edges of the usable faces, keyed by welded end points
  void buildEdges() {
    std::unordered_map<uint64_t, uint32_t> index;
    for (uint32_t f = 0; f < faces_.size(); ++f) {
      if (!usable(f)) continue;
      const auto &ids = faces_[f].ids;
      for (size_t i = 0, n = ids.size(); i < n; ++i) {
        uint32_t a = ids[i], b = ids[(i + 1) % n];
        auto [it, inserted] = index.emplace(edgeKey(a, b), uint32_t(edges_.size()));
        if (inserted) edges_.push_back({std::min(a, b), std::max(a, b), {}});
        auto &owners = edges_[it->second].faces;
        if (std::find(owners.begin(), owners.end(), f) == owners.end()) owners.push_back(f);
      }
    }
  }

  // A vertex of one face inside an edge of another
  void checkTJunctions() {
    buildEdges();
    std::vector<std::vector<uint32_t>> vertexFaces(weldedPos_.size());
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f))
        for (uint32_t v : faces_[f].ids)
          if (vertexFaces[v].empty() || vertexFaces[v].back() != f) vertexFaces[v].push_back(f);

    std::vector<Bounds3> vertexBoxes(weldedPos_.size()), edgeBoxes(edges_.size());
    for (size_t v = 0; v < weldedPos_.size(); ++v)
      if (!vertexFaces[v].empty()) {
        vertexBoxes[v].extend(weldedPos_[v]);
        vertexBoxes[v] = grown(vertexBoxes[v], tol_);
      }
    for (size_t e = 0; e < edges_.size(); ++e) {
      edgeBoxes[e].extend(weldedPos_[edges_[e].a]);
      edgeBoxes[e].extend(weldedPos_[edges_[e].b]);
    }
    for (auto [v, e] : mesh::overlappingBoxes(vertexBoxes, edgeBoxes)) {
      const Edge &edge = edges_[e];
      if (v == edge.a || v == edge.b) continue;
      bool sameFace = false;
      for (uint32_t f : vertexFaces[v])
        sameFace |= std::find(edge.faces.begin(), edge.faces.end(), f) != edge.faces.end();
      if (sameFace) continue;
      const Vec3 &p = weldedPos_[v], &a = weldedPos_[edge.a], &b = weldedPos_[edge.b];
      Vec3 d = b - a;
      double t = glm::dot(p - a, d) / glm::dot(d, d);
      if (!(t > 0.0 && t < 1.0)) continue;
      double dist = glm::length(a + t * d - p);
      if (dist > tol_ || glm::length(p - a) <= tol_ || glm::length(p - b) <= tol_) continue;
      uint32_t g = edge.faces.front(), f = vertexFaces[v].front();
      add(Severity::Warning, "t-junction", g, dist,
          describe(g) + " has vertex " + point(p) + " of " + describeOther(f) +
              " inside its edge " + point(a) + " - " + point(b) + " (" + percent(t) +
              " along it, " + num(dist) +
              " off it): split the edge there so that the faces share vertices");
    }
  }

  // True if point p lies on face f (within tolerance of its plane and inside its outline)
  bool onFace(const Vec3 &p, const Face &face) const {
    if (std::abs(glm::dot(p - face.centroid, face.normal)) > tol_ + face.deviation) return false;
    Vec3 u = glm::normalize(
        glm::cross(face.normal, std::abs(face.normal.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0)));
    Vec3 w = glm::cross(face.normal, u);
    Vec2 q(glm::dot(p, u), glm::dot(p, w));
    bool inside = false;
    for (size_t i = 0, n = face.pts.size(); i < n; ++i) {
      Vec2 a(glm::dot(face.pts[i], u), glm::dot(face.pts[i], w));
      Vec2 b(glm::dot(face.pts[(i + 1) % n], u), glm::dot(face.pts[(i + 1) % n], w));
      Vec2 d = b - a;
      double t = std::clamp(glm::dot(q - a, d) / std::max(glm::dot(d, d), 1e-300), 0.0, 1.0);
      if (glm::length(a + t * d - q) <= tol_) return true;
      if ((a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) / (b.y - a.y) * d.x)
        inside = !inside;
    }
    return inside;
  }

  // Parts of an object that are closed but for a few edges used by one face only
  void checkOpenBoundaries() {
    UnionFind parts(faces_.size());
    for (const Edge &e : edges_)
      for (size_t i = 1; i < e.faces.size(); ++i)
        if (scene_.input.faces[e.faces[i]].object == scene_.input.faces[e.faces[0]].object)
          parts.unite(e.faces[0], e.faces[i]);

    // Open edges of each part (edges shared with another object count as open for it)
    struct Part {
      std::set<uint32_t> faces;
      size_t edges = 0;
      std::vector<std::pair<uint32_t, uint32_t>> open;  // (edge, owning face)
    };
    std::map<uint32_t, Part> byRoot;
    for (uint32_t e = 0; e < edges_.size(); ++e) {
      std::map<uint32_t, std::vector<uint32_t>> perPart;
      for (uint32_t f : edges_[e].faces) perPart[parts.find(f)].push_back(f);
      for (auto &[root, owners] : perPart) {
        Part &part = byRoot[root];
        part.edges++;
        part.faces.insert(owners.begin(), owners.end());
        if (owners.size() == 1) part.open.push_back({e, owners[0]});
      }
    }

    // Open edges resting on another face are capped (a box standing on the floor)
    std::vector<std::pair<uint32_t, uint32_t>> candidates;
    for (auto &[root, part] : byRoot)
      if (part.faces.size() >= 4 && !part.open.empty() &&
          double(part.open.size()) <= 0.5 * double(part.edges))
        candidates.insert(candidates.end(), part.open.begin(), part.open.end());
    std::vector<Bounds3> edgeBoxes(candidates.size()), faceBoxes(faces_.size());
    for (size_t i = 0; i < candidates.size(); ++i) {
      edgeBoxes[i].extend(weldedPos_[edges_[candidates[i].first].a]);
      edgeBoxes[i].extend(weldedPos_[edges_[candidates[i].first].b]);
      edgeBoxes[i] = grown(edgeBoxes[i], tol_);
    }
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f)) faceBoxes[f] = faces_[f].box;
    std::set<std::pair<uint32_t, uint32_t>> capped;
    for (auto [i, f] : mesh::overlappingBoxes(edgeBoxes, faceBoxes)) {
      auto [e, owner] = candidates[i];
      if (f == owner || capped.count(candidates[i])) continue;
      const Vec3 &a = weldedPos_[edges_[e].a], &b = weldedPos_[edges_[e].b];
      if (onFace(a, faces_[f]) && onFace(b, faces_[f]) && onFace(0.5 * (a + b), faces_[f]))
        capped.insert(candidates[i]);
    }

    for (auto &[root, part] : byRoot) {
      size_t openCount = 0;
      for (const auto &oe : part.open) openCount += !capped.count(oe);
      sheets_.push_back(
          {std::vector<uint32_t>(part.faces.begin(), part.faces.end()), openCount, part.edges});
    }
    for (auto &[root, part] : byRoot) {
      if (part.faces.size() < 4) continue;
      std::vector<std::pair<uint32_t, uint32_t>> open;
      for (const auto &oe : part.open)
        if (!capped.count(oe)) open.push_back(oe);
      if (open.empty() || double(open.size()) > opt_.openFraction * double(part.edges)) continue;
      auto [e, f] = open.front();
      add(Severity::Warning, "open-boundary", f, double(open.size()),
          "object '" + objectName(f) + "' looks like a closed solid but " +
              std::to_string(open.size()) + " of the " + std::to_string(part.edges) +
              " edges of its " + std::to_string(part.faces.size()) +
              " connected faces are used by one face only, e.g. edge " +
              point(weldedPos_[edges_[e].a]) + " - " + point(weldedPos_[edges_[e].b]) + " of " +
              describe(f));
    }
  }

  // Open sheets of single-sided faces whose back is seen: thin geometry (a leaf, a panel, a
  // table top, a sign) modelled as one layer, black and absorbing on its back. The back of a
  // sheet's largest faces is tested for a clear line of sight to what lies behind it: emitters
  // and luminaires (the back is lit), cameras (it shows black), and the front of other faces (it
  // shows black in their light). The sun and the sky are not counted: they see the outside of
  // every room. Parts that are closed but for a few edges are open-boundary's.
  void checkThinSheets() {
    struct Observer {
      Vec3 p;
      uint32_t face;  // kInvalidId for a luminaire or camera
      std::string what;
    };
    std::vector<Observer> lights, viewers;
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f) && faces_[f].emitter)
        lights.push_back({faces_[f].centroid, f, "emitter " + describe(f)});
    for (const light::Luminaire &l : scene_.luminaires)
      lights.push_back(
          {l.position, kInvalidId, "luminaire '" + l.name + "' at " + point(l.position)});
    for (const Camera &c : scene_.cameras)
      viewers.push_back({c.eye, kInvalidId, "camera '" + c.name + "'"});
    // other geometry: up to 256 faces spread over the model, largest first in each stretch
    std::vector<uint32_t> usableFaces;
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f) && !faces_[f].emitter) usableFaces.push_back(f);
    const size_t stretch = std::max<size_t>(1, (usableFaces.size() + 255) / 256);
    for (size_t i = 0; i < usableFaces.size(); i += stretch) {
      uint32_t best = usableFaces[i];
      for (size_t k = i; k < std::min(usableFaces.size(), i + stretch); ++k)
        if (faces_[usableFaces[k]].area > faces_[best].area) best = usableFaces[k];
      viewers.push_back({faces_[best].centroid, best, describe(best)});
    }

    std::vector<mesh::FaceTriangle> tris;
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f)) tris.insert(tris.end(), faces_[f].tris.begin(), faces_[f].tris.end());
    const check_detail::SightLines sight(std::move(tris), extent_);

    std::vector<uint32_t> sheetOf(faces_.size(), kInvalidId);
    for (uint32_t k = 0; k < sheets_.size(); ++k)
      for (uint32_t f : sheets_[k].faces) sheetOf[f] = k;

    // the first observer that sees the back of face f, or nullptr; at most 16 lines of sight
    // are tested per face
    auto backSeenBy = [&](uint32_t f, const std::vector<Observer> &observers,
                          int &budget) -> const Observer * {
      const Face &face = faces_[f];
      const Vec3 p = face.centroid - (tol_ + face.deviation) * face.normal;
      for (const Observer &o : observers) {
        if (budget <= 0) return nullptr;
        if (glm::dot(o.p - face.centroid, face.normal) >= -(tol_ + face.deviation)) continue;
        if (o.face != kInvalidId) {
          if (sheetOf[o.face] == sheetOf[f]) continue;
          const Face &other = faces_[o.face];
          if (!other.twoSided && glm::dot(p - other.centroid, other.normal) <= 0.0) continue;
        }
        --budget;
        if (sight.clear(p, o.p, f, o.face)) return &o;
      }
      return nullptr;
    };

    struct Finding {
      uint32_t face = 0;
      size_t sheets = 0, faces = 0;
      std::string seenBy;
    };
    // the open single-sided sheets, the 4096 largest of them
    std::vector<std::pair<double, uint32_t>> candidates;
    for (uint32_t k = 0; k < sheets_.size(); ++k) {
      const Sheet &sheet = sheets_[k];
      if (sheet.open == 0) continue;
      if (sheet.faces.size() >= 4 && double(sheet.open) <= opt_.openFraction * double(sheet.edges))
        continue;
      bool single = true;
      double area = 0.0;
      for (uint32_t f : sheet.faces) {
        // (a black sheet is black on both sides anyway)
        const uint32_t m = scene_.input.faces[f].material;
        const bool black = m < scene_.materials.size() &&
                           maxComponent(scene_.materials[m].reflectance) <= 1e-3 &&
                           !scene_.materials[m].diffuseMap.present();
        single &= !faces_[f].twoSided && !faces_[f].emitter && !black;
        area += faces_[f].area;
      }
      if (single) candidates.push_back({-area, k});
    }
    std::sort(candidates.begin(), candidates.end());
    candidates.resize(std::min<size_t>(candidates.size(), 4096));
    std::sort(candidates.begin(), candidates.end(),
              [](const auto &a, const auto &b) { return a.second < b.second; });

    std::map<uint32_t, Finding> byObject;
    for (const auto &[negArea, k] : candidates) {
      const Sheet &sheet = sheets_[k];
      std::vector<uint32_t> order = sheet.faces;
      std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
        return faces_[a].area != faces_[b].area ? faces_[a].area > faces_[b].area : a < b;
      });
      order.resize(std::min<size_t>(order.size(), 2));
      const Observer *seen = nullptr;
      uint32_t at = order.front();
      for (uint32_t f : order) {
        int budget = 16;
        seen = backSeenBy(f, lights, budget);
        if (!seen) seen = backSeenBy(f, viewers, budget);
        if (seen) {
          at = f;
          break;
        }
      }
      if (!seen) continue;
      Finding &finding = byObject[scene_.input.faces[at].object];
      if (finding.sheets++ == 0) {
        finding.face = at;
        finding.seenBy = seen->what;
      }
      finding.faces += sheet.faces.size();
    }
    for (const auto &[object, finding] : byObject)
      add(Severity::Warning, "single-sided-sheet", finding.face, double(finding.sheets),
          "object '" + objectName(finding.face) + "' looks like thin single-sided geometry: " +
              (finding.sheets == 1 ? std::string("an open sheet of ")
                                   : std::to_string(finding.sheets) + " open sheets, ") +
              std::to_string(finding.faces) + (finding.faces == 1 ? " face" : " faces") +
              ", whose back is seen (the back of " + describe(finding.face) + " by " +
              finding.seenBy +
              "); a single-sided face is black and absorbs all light on its back: if it is a "
              "panel, a leaf or a table top, make its material two-sided (JSON \"two_sided\": "
              "true, glTF doubleSided)");
  }

  // Emitters that light nothing, and emitters in a thin gap next to a parallel surface
  void checkEmitters() {
    std::vector<uint32_t> emitters;
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f) && faces_[f].emitter) emitters.push_back(f);
    if (emitters.empty()) return;

    std::vector<uint32_t> away;
    for (uint32_t e : emitters)
      if (!seesGeometry(e, 1.0) && (!faces_[e].twoSided || !seesGeometry(e, -1.0)))
        away.push_back(e);
    Severity awaySeverity = away.size() == emitters.size() ? Severity::Error : Severity::Warning;
    for (uint32_t e : away)
      add(awaySeverity, "emitter-facing-away", e, 0.0,
          "emitter " + describe(e) + " faces away from all other geometry: no vertex of " +
              "another face lies in front of its plane, so its light reaches nothing" +
              (awaySeverity == Severity::Error ? " (and neither does any other emitter's)" : ""));

    std::vector<Bounds3> emitterBoxes(emitters.size()), faceBoxes(faces_.size());
    std::vector<double> limits(emitters.size());
    for (size_t i = 0; i < emitters.size(); ++i) {
      const Face &face = faces_[emitters[i]];
      limits[i] = std::min(opt_.emitterGapScene * extent_, opt_.emitterGapEmitter * face.size);
      emitterBoxes[i] = grown(face.box, limits[i]);
    }
    for (uint32_t f = 0; f < faces_.size(); ++f)
      if (usable(f)) faceBoxes[f] = faces_[f].box;

    struct Gap {
      double gap = 0.0;
      uint32_t face = 0;
      size_t count = 0;
    };
    std::map<size_t, Gap> nearest;
    const double cosParallel = std::cos(1.0 * kPi / 180.0);
    for (auto [i, f] : mesh::overlappingBoxes(emitterBoxes, faceBoxes)) {
      uint32_t e = emitters[i];
      if (f == e) continue;
      const Face &em = faces_[e], &other = faces_[f];
      if (std::abs(glm::dot(em.normal, other.normal)) < cosParallel) continue;
      double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0.0;
      for (const Vec3 &p : em.pts) {
        double d = glm::dot(p - other.centroid, other.normal);
        lo = std::min(lo, d);
        hi = std::max(hi, d);
        sum += std::abs(d);
      }
      if (lo < 0.0 && hi > 0.0) continue;
      double gap = sum / double(em.pts.size());
      if (gap <= tol_ + other.deviation + em.deviation || gap >= limits[i]) continue;
      if (overlapArea(em, other, other.normal) <= 1e-6 * std::min(em.area, other.area)) continue;
      Gap &g = nearest[i];
      if (g.count == 0 || gap < g.gap) {
        g.gap = gap;
        g.face = f;
      }
      g.count++;
    }
    for (auto &[i, g] : nearest) {
      uint32_t e = emitters[i];
      const Face &em = faces_[e];
      bool behind = glm::dot(faces_[g.face].centroid - em.centroid, em.normal) < 0.0;
      std::string side = em.twoSided ? "next to" : behind ? "behind" : "in front of";
      add(Severity::Warning, "emitter-gap", e, g.gap,
          "emitter " + describe(e) + " is " + num(g.gap) + " from the parallel " +
              describeOther(g.face) + " " + side + " it (" + percent(g.gap / extent_) +
              " of the scene extent, " + percent(g.gap / em.size) + " of the emitter size)" +
              (g.count > 1 ? "; " + std::to_string(g.count - 1) + " more faces that close" : "") +
              ": a thin gap the solver has to resolve; move the light onto the surface or " +
              "away from it");
    }
  }

  // True if some vertex of another face lies on the given side of emitter e's plane
  // The farthest vertex in front of (or behind) an emitter's plane is the one farthest along
  // its normal: found once per distinct normal over all vertices, so a block world's thousands
  // of axis-aligned emitters scan the scene six times, not once each (which cost minutes for
  // the ones facing out of it). The emitter's own vertices lie within its deviation of its
  // plane and never count.
  bool seesGeometry(uint32_t e, double side) {
    const Face &em = faces_[e];
    auto [it, inserted] = extremes_.try_emplace({em.normal.x, em.normal.y, em.normal.z});
    if (inserted) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (uint32_t f = 0; f < faces_.size(); ++f) {
        if (!usable(f)) continue;
        for (const Vec3 &p : faces_[f].pts) {
          double d = glm::dot(p, em.normal);
          if (d > hi) hi = d, it->second.second = p;
          if (d < lo) lo = d, it->second.first = p;
        }
      }
    }
    const Vec3 &p = side > 0.0 ? it->second.second : it->second.first;
    return side * glm::dot(p - em.centroid, em.normal) > tol_ + em.deviation;
  }

  bool usable(uint32_t f) const {
    return faces_[f].valid && !faces_[f].duplicate && !faces_[f].crossing;
  }

  std::string objectName(uint32_t f) const {
    uint32_t o = scene_.input.faces[f].object;
    return o < scene_.objects.size() ? scene_.objects[o] : std::string();
  }

  std::string materialName(uint32_t f) const {
    uint32_t m = scene_.input.faces[f].material;
    return m < scene_.materials.size() ? scene_.materials[m].name : std::string();
  }

  // "face 12 (object 'box', material 'white')"
  std::string describe(uint32_t f) const {
    std::string s = "face " + std::to_string(f) + " (object '" + objectName(f) + "'";
    std::string m = materialName(f);
    if (!m.empty()) s += ", material '" + m + "'";
    return s + ")";
  }

  // Like describe, with the file position of a face other than the reported one
  std::string describeOther(uint32_t f) const {
    std::string s = describe(f);
    s.pop_back();
    return s + ", " + scene_.input.faces[f].loc.str() + ")";
  }

  void add(Severity severity, const char *code, uint32_t f, double value, std::string message) {
    addTo(found_, severity, code, f, value, std::move(message));
  }

  void addTo(std::vector<Diagnostic> &out, Severity severity, const char *code, uint32_t f,
             double value, std::string message) const {
    Diagnostic d;
    d.severity = severity;
    d.code = code;
    d.message = std::move(message);
    d.loc = scene_.input.faces[f].loc;
    d.object = objectName(f);
    d.face = f;
    d.value = value;
    out.push_back(std::move(d));
  }

  // Merge with the loader's findings, order and count
  CheckReport finish() {
    CheckReport report;
    report.scene = scene_.path;
    report.faces = scene_.input.faces.size();
    report.vertices = scene_.input.positions.size();
    report.objects = scene_.objects.size();
    // the materials read (the loader's black backs of emitters are not the model's)
    report.materials = size_t(std::count_if(scene_.materials.begin(), scene_.materials.end(),
                                            [](const Material &m) { return !m.emitterBack; }));
    report.extent = extent_;
    report.triangles = triangles_;

    // A loader finding is known when a check finding of its code names the same face (or, for
    // one about no face, the same file line). The loader's findings are few (capped per code)
    // and the check's may be hundreds of thousands: index the former, scan the latter once
    const std::vector<Diagnostic> &loaded = scene_.diagnostics;
    std::map<std::pair<std::string_view, int64_t>, std::vector<size_t>> byFace;
    std::map<std::tuple<std::string_view, std::string_view, int>, std::vector<size_t>> byLine;
    for (size_t i = 0; i < loaded.size(); ++i) {
      const Diagnostic &d = loaded[i];
      if (d.face >= 0)
        byFace[{d.code, d.face}].push_back(i);
      else if (d.loc.line > 0)
        byLine[{d.code, d.loc.file, d.loc.line}].push_back(i);
    }
    std::vector<bool> known(loaded.size(), false);
    for (const Diagnostic &m : found_) {
      auto f = byFace.find({m.code, m.face});
      if (f != byFace.end())
        for (size_t i : f->second) known[i] = true;
      auto l = byLine.find({m.code, m.loc.file, m.loc.line});
      if (l != byLine.end())
        for (size_t i : l->second) known[i] = true;
    }
    std::vector<Diagnostic> all = std::move(found_);
    for (size_t i = 0; i < loaded.size(); ++i)
      if (!known[i]) all.push_back(loaded[i]);
    // Stable order by code rank, code, file, line and face: an order of indices (ties by
    // index), each code's rank found once per finding rather than once per comparison
    std::vector<int> rank(all.size());
    for (size_t i = 0; i < all.size(); ++i) rank[i] = codeRank(all[i].code);
    std::vector<uint32_t> order(all.size());
    std::iota(order.begin(), order.end(), 0u);
    // (a total order: the same result sorted in parallel)
    tbb::parallel_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) {
      const Diagnostic &a = all[x], &b = all[y];
      if (rank[x] != rank[y]) return rank[x] < rank[y];
      if (a.code != b.code) return a.code < b.code;
      if (a.loc.file != b.loc.file) return a.loc.file < b.loc.file;
      if (a.loc.line != b.loc.line) return a.loc.line < b.loc.line;
      if (a.face != b.face) return a.face < b.face;
      return x < y;
    });
    report.findings.reserve(all.size());
    for (uint32_t i : order) {
      Diagnostic &d = all[i];
      bool repeat = !report.findings.empty() && report.findings.back().code == d.code &&
                    report.findings.back().message == d.message &&
                    report.findings.back().loc.file == d.loc.file &&
                    report.findings.back().loc.line == d.loc.line;
      if (repeat) continue;
      report.findings.push_back(std::move(d));
      const Severity severity = report.findings.back().severity;
      (severity == Severity::Error     ? report.errors
       : severity == Severity::Warning ? report.warnings
                                       : report.infos)++;
    }
    return report;
  }

  const Scene &scene_;
  const CheckOptions &opt_;
  double extent_ = 0.0, tol_ = 0.0;
  size_t triangles_ = 0;
  std::vector<uint32_t> welded_;  // input position -> welded id
  std::vector<Vec3> weldedPos_;
  std::vector<Face> faces_;
  std::vector<Edge> edges_;
  // Connected parts of objects (faces joined by shared edges), with their open edges (not
  // resting on another face) and all edges, from checkOpenBoundaries
  struct Sheet {
    std::vector<uint32_t> faces;
    size_t open = 0, edges = 0;
  };
  std::vector<Sheet> sheets_;
  std::set<std::pair<uint32_t, uint32_t>> coincident_;
  std::vector<Diagnostic> found_;
  // Per emitter normal: the vertices least and farthest along it, for seesGeometry
  std::map<std::array<double, 3>, std::pair<Vec3, Vec3>> extremes_;
};

}  // namespace

const char *severityName(Severity s) {
  switch (s) {
    case Severity::Error:
      return "error";
    case Severity::Warning:
      return "warning";
    default:
      return "info";
  }
}

CheckReport checkScene(const Scene &scene, const CheckOptions &options) {
  return Checker(scene, options).run();
}

std::string formatReport(const CheckReport &report, size_t maxPerCode) {
  std::string out = "hrad check: " + report.scene + "\n";
  out += "  " + std::to_string(report.faces) + " faces, " + std::to_string(report.vertices) +
         " vertices, " + std::to_string(report.objects) + " objects, " +
         std::to_string(report.materials) + " materials, extent " + num(report.extent) + "\n";
  for (size_t i = 0; i < report.findings.size();) {
    const std::string &code = report.findings[i].code;
    size_t end = i;
    size_t counts[3] = {0, 0, 0};
    while (end < report.findings.size() && report.findings[end].code == code)
      counts[int(report.findings[end++].severity)]++;
    std::string tally;
    const char *names[3] = {"info", "warning", "error"};
    for (int s = 2; s >= 0; --s)
      if (counts[s])
        tally += (tally.empty() ? "" : ", ") + std::to_string(counts[s]) + " " + names[s] +
                 (counts[s] > 1 && s > 0 ? "s" : "");
    out += "\n" + code + " (" + tally + ")\n";
    for (size_t k = i; k < end; ++k) {
      if (maxPerCode > 0 && k - i == maxPerCode) {
        out += "  ... and " + std::to_string(end - k) + " more (in the JSON report)\n";
        break;
      }
      const Diagnostic &d = report.findings[k];
      out += "  " + d.loc.str() + ": " + severityName(d.severity) + ": " + d.message + "\n";
    }
    i = end;
  }
  const char *verdict = report.exitCode() == 0   ? "clean"
                        : report.exitCode() == 1 ? "usable, with warnings"
                                                 : "errors: fix them before solving";
  out += "\n" + std::to_string(report.errors) + " errors, " + std::to_string(report.warnings) +
         " warnings, " + std::to_string(report.infos) + " notes: " + verdict + "\n";
  return out;
}

namespace {

// One finding as dump(2) lays it out inside the findings array (indented by four more spaces)
std::string findingJson(const Diagnostic &d) {
  const nlohmann::ordered_json f = {
      {"code", d.code},       {"severity", severityName(d.severity)},
      {"message", d.message}, {"file", d.loc.file},
      {"line", d.loc.line},   {"object", d.object},
      {"face", d.face},       {"value", std::isfinite(d.value) ? d.value : 0.0}};
  std::string out;
  for (char c : f.dump(2)) {
    out += c;
    if (c == '\n') out += "    ";
  }
  return out;
}

}  // namespace

void writeReportJson(const CheckReport &report, std::ostream &os) {
  nlohmann::ordered_json j;
  j["scene"] = report.scene;
  j["exitCode"] = report.exitCode();
  j["summary"] = {{"faces", report.faces},       {"vertices", report.vertices},
                  {"objects", report.objects},   {"materials", report.materials},
                  {"extent", report.extent},     {"errors", report.errors},
                  {"warnings", report.warnings}, {"infos", report.infos}};
  nlohmann::ordered_json counts = nlohmann::ordered_json::object();
  for (const Diagnostic &d : report.findings) counts[d.code] = counts.value(d.code, 0) + 1;
  j["counts"] = counts;
  j["findings"] = nlohmann::ordered_json::array();
  const std::string whole = j.dump(2);
  if (report.findings.empty()) {
    os << whole << "\n";
    return;
  }
  // The findings one by one into the text, laid out as dump(2) lays out the whole document: a
  // tree of hundreds of thousands of findings took more memory than the model did. They are
  // written as they are laid out (in parallel, a block at a time), not gathered in one string
  const std::string empty = "\"findings\": []";
  const size_t at = whole.rfind(empty);
  HRAD_CHECK(at != std::string::npos);
  os.write(whole.data(), std::streamsize(at));
  os << "\"findings\": [";
  constexpr size_t kBlock = 4096;
  std::vector<std::string> texts(std::min(kBlock, report.findings.size()));
  for (size_t start = 0; start < report.findings.size(); start += kBlock) {
    const size_t count = std::min(kBlock, report.findings.size() - start);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 64), [&](const auto &range) {
      for (size_t k = range.begin(); k != range.end(); ++k)
        texts[k] = findingJson(report.findings[start + k]);
    });
    for (size_t k = 0; k < count; ++k) os << (start + k == 0 ? "\n    " : ",\n    ") << texts[k];
  }
  os << "\n  ]" << whole.substr(at + empty.size()) << "\n";
}

std::string reportToJson(const CheckReport &report) {
  std::ostringstream os;
  writeReportJson(report, os);
  return os.str();
}

}  // namespace hrad
