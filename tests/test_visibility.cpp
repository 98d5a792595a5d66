// Shaft culling: the patches that may block light between two polygons, found without rays.
#include <doctest/doctest.h>

#include "hierarchy/hierarchy.h"
#include "radiosity/oracle.h"
#include "radiosity/solver.h"
#include "test_util.h"

#include <algorithm>
#include <set>

using namespace hrad;

namespace {

using V = Vec3;
using Rings = std::vector<std::vector<Vec3>>;

// Patches of the occluders found between rings a and b (all patches tested)
std::set<uint32_t> blockers(const Visibility &vis, const Rings &a, const Vec3 &na, const Rings &b,
                            const Vec3 &nb) {
  std::vector<uint32_t> ids;
  REQUIRE(vis.occluders(a, na, b, nb, nullptr, ids));
  std::set<uint32_t> patches;
  for (uint32_t id : ids) patches.insert(vis.shafts().patchOf(id));
  return patches;
}

// Square [x0, x1] x [z0, z1] at height y, facing +y (up) or -y
Rings square(double x0, double x1, double z0, double z1, double y, bool up) {
  if (up) return {{V(x0, y, z0), V(x0, y, z1), V(x1, y, z1), V(x1, y, z0)}};
  return {{V(x0, y, z0), V(x1, y, z0), V(x1, y, z1), V(x0, y, z1)}};
}

}  // namespace

TEST_CASE("a shaft between two squares holds what lies between them and nothing beside it") {
  test::ObjBuilder b;
  b.material("white", V(0.5), V(1.0));
  b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // 0: floor [0,1]^2, faces +y
  b.rect("white", V(2, 1, 0), V(1, 0, 0), V(0, 0, 1));  // 1: ceiling x in [2,3], faces -y
  // 2: in the pair's bounding box at y = 0.5 but beside the hull (whose section there is
  // x in [1, 2]): above the floor, not on the way to the ceiling
  b.rect("white", V(0, 0.5, 0), V(0.9, 0, 0), V(0, 0, 1));
  // 3: across the hull at mid-height
  b.rect("white", V(1.2, 0.5, 0.2), V(0.6, 0, 0), V(0, 0, 0.6));
  Scene scene = loadScene(b.write("shaft_slanted"));
  Visibility vis(scene);
  const V up(0, 1, 0), down(0, -1, 0);
  const Rings floor = square(0, 1, 0, 1, 0, true), ceiling = square(2, 3, 0, 1, 1, false);
  CHECK(blockers(vis, floor, up, ceiling, down) == std::set<uint32_t>{3});
  CHECK(blockers(vis, ceiling, down, floor, up) == std::set<uint32_t>{3});
  // Parts of the pair that see past the occluder: nothing between them
  const Rings corner = square(0, 0.1, 0, 0.1, 0, true), far = square(2.9, 3, 0.9, 1, 1, false);
  CHECK(blockers(vis, corner, up, square(2, 2.1, 0.9, 1, 1, false), down).empty());
  CHECK(blockers(vis, square(0, 0.1, 0.9, 1, 0, true), up, far, down).empty());
  // Occluders among a given list only
  std::vector<uint32_t> all, among;
  REQUIRE(vis.occluders(floor, up, ceiling, down, nullptr, all));
  const std::span<const uint32_t> allSpan(all);
  REQUIRE(vis.occluders(corner, up, square(2, 2.1, 0.9, 1, 1, false), down, &allSpan, among));
  CHECK(among.empty());
}

TEST_CASE("walls that only touch a shaft do not block it") {
  // A closed unit room, faces inward
  test::ObjBuilder b;
  b.material("white", V(0.5), V(1.0));
  b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // floor, +y
  b.rect("white", V(0, 1, 0), V(1, 0, 0), V(0, 0, 1));  // ceiling, -y
  b.rect("white", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));  // x = 0, +x
  b.rect("white", V(1, 0, 0), V(0, 0, 1), V(0, 1, 0));  // x = 1, -x
  b.rect("white", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));  // z = 0, +z
  b.rect("white", V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));  // z = 1, -z
  Scene scene = loadScene(b.write("shaft_room"));
  Visibility vis(scene);
  const V up(0, 1, 0), down(0, -1, 0), east(1, 0, 0), west(-1, 0, 0);
  // Floor and ceiling cells in the same corner: two walls run along the shaft's sides
  CHECK(
      blockers(vis, square(0, 0.25, 0, 0.25, 0, true), up, square(0, 0.25, 0, 0.25, 1, false), down)
          .empty());
  // A floor cell and the wall cell standing on its edge
  const Rings wall = {{V(0, 0, 0), V(0, 0.25, 0), V(0, 0.25, 0.25), V(0, 0, 0.25)}};
  CHECK(blockers(vis, square(0, 0.25, 0, 0.25, 0, true), up, wall, east).empty());
  // Opposite walls and the whole floor and ceiling: nothing inside the room
  const Rings other = {{V(1, 0, 0), V(1, 0, 1), V(1, 1, 1), V(1, 1, 0)}};
  CHECK(blockers(vis, wall, east, other, west).empty());
}

namespace {

struct RayCheck {
  int pairs = 0, clear = 0, blockedRays = 0, childPairs = 0;
  int listedRays = 0, listedBlocked = 0, listedDisagree = 0;
};

// For every pair of `receivers` and `sources` (elements of h), the occluders found, and for every
// fifth pair those of the receiver's children among them: every ray between stratified points of
// the two elements (lifted off their planes, as the oracle's are) that something blocks must hit
// a listed patch. The exact test of the segments against the listed patches alone
// (ShaftCuller::segmentsVisible) is compared with Embree's answers on the same segments.
RayCheck checkRaysHitOccluders(Hierarchy &h, const Visibility &vis,
                               const std::vector<uint32_t> &receivers,
                               const std::vector<uint32_t> &sources) {
  RayCheck out;
  Rings ra, rb;
  std::vector<Vec3> xs, ys;
  std::vector<uint32_t> list, childList;
  auto raysAgree = [&](uint32_t r, uint32_t s, const std::vector<uint32_t> &ids) {
    // By face: a ray that meets a listed patch from behind reports its reversed copy (the black
    // back of an emitter, or the back of a two-sided face)
    std::set<uint32_t> faces;
    for (uint32_t id : ids) faces.insert(h.scene().patches[vis.shafts().patchOf(id)].face);
    const Patch &R = h.patchOf(r), &S = h.patchOf(s);
    h.stratified(r, 8, r * 7919u + s, xs);
    h.stratified(s, 8, s * 104729u + r, ys);
    bool agree = true;
    std::vector<Segment> segments;
    for (size_t k = 0; k < xs.size(); ++k) {
      const Vec3 &x0 = xs[k], &y0 = ys[(3 * k + 1) % ys.size()];
      if (kernelWeight(x0, R.normal, y0, S.normal) <= 0.0) continue;
      const Vec3 x = x0 + vis.epsilon() * R.normal, y = y0 + vis.epsilon() * S.normal;
      segments.push_back({x, y});
      const Vec3 d = y - x;
      const double len = glm::length(d);
      const RayHit hit = vis.intersect(x, d, vis.epsilon(), len - vis.epsilon());
      if (!hit.hit) continue;
      ++out.blockedRays;
      agree = agree && faces.count(h.scene().patches[hit.patch].face) == 1;
    }
    std::vector<uint8_t> embree(segments.size()), listed(segments.size());
    vis.visible(segments, embree);
    vis.shafts().segmentsVisible(ids, segments, vis.epsilon(), listed);
    for (size_t k = 0; k < segments.size(); ++k) {
      ++out.listedRays;
      out.listedBlocked += listed[k] == 0;
      out.listedDisagree += listed[k] != embree[k];
    }
    return agree;
  };
  for (uint32_t r : receivers)
    for (uint32_t s : sources) {
      if (h[r].patch == h[s].patch || !mayExchange(h.patchOf(r), h.patchOf(s))) continue;
      h.polygons3D(r, ra), h.polygons3D(s, rb);
      const Vec3 &nr = h.patchOf(r).normal, &ns = h.patchOf(s).normal;
      if (!vis.occluders(ra, nr, rb, ns, nullptr, list)) continue;
      ++out.pairs;
      out.clear += list.empty();
      CAPTURE(r);
      CAPTURE(s);
      CHECK(raysAgree(r, s, list));
      if ((r + s) % 5 != 0) continue;
      if (h[r].isLeaf()) h.subdivide(r);
      for (int c = 0; c < h[r].childCount; ++c) {
        const uint32_t rc = h[r].firstChild + uint32_t(c);
        h.polygons3D(rc, ra);
        const std::span<const uint32_t> listSpan(list);
        if (!vis.occluders(ra, nr, rb, ns, &listSpan, childList)) continue;
        ++out.childPairs;
        for (uint32_t id : childList) CHECK(std::count(list.begin(), list.end(), id) == 1);
        CHECK(raysAgree(rc, s, childList));
      }
    }
  return out;
}

// The children of every element in `ids`
std::vector<uint32_t> childrenOf(Hierarchy &h, const std::vector<uint32_t> &ids) {
  std::vector<uint32_t> out;
  for (uint32_t id : ids) {
    if (h[id].isLeaf()) h.subdivide(id);
    for (int c = 0; c < h[id].childCount; ++c) out.push_back(h[id].firstChild + uint32_t(c));
  }
  return out;
}

}  // namespace

TEST_CASE("every ray blocked between two elements hits one of their occluders") {
  SUBCASE("a room with two boxes floating in it and one standing on the floor") {
    test::ObjBuilder b;
    b.material("white", V(0.5), V(1.0));
    b.rect("white", V(0, 0, 0), V(0, 0, 2), V(2, 0, 0));
    b.rect("white", V(0, 2, 0), V(2, 0, 0), V(0, 0, 2));
    b.rect("white", V(0, 0, 0), V(0, 2, 0), V(0, 0, 2));
    b.rect("white", V(2, 0, 0), V(0, 0, 2), V(0, 2, 0));
    b.rect("white", V(0, 0, 0), V(2, 0, 0), V(0, 2, 0));
    b.rect("white", V(0, 0, 2), V(0, 2, 0), V(2, 0, 0));
    auto box = [&](V lo, V size) {  // faces outward
      const V x(size.x, 0, 0), y(0, size.y, 0), z(0, 0, size.z);
      b.rect("white", lo, x, z);      // bottom, -y
      b.rect("white", lo + y, z, x);  // top, +y
      b.rect("white", lo, z, y);      // -x
      b.rect("white", lo + x, y, z);  // +x
      b.rect("white", lo, y, x);      // -z
      b.rect("white", lo + z, x, y);  // +z
    };
    box(V(0.3, 0.6, 0.4), V(0.5, 0.3, 0.6));
    box(V(1.1, 1.2, 0.9), V(0.4, 0.5, 0.4));
    box(V(1.2, 0.0, 0.2), V(0.5, 0.7, 0.3));  // on the floor: its base touches it
    Scene scene = loadScene(b.write("shaft_boxes"));
    Visibility vis(scene);
    Hierarchy h(scene);
    std::vector<uint32_t> roots(h.patchCount());
    for (uint32_t p = 0; p < h.patchCount(); ++p) roots[p] = p;
    const std::vector<uint32_t> elements = childrenOf(h, roots);
    const RayCheck c = checkRaysHitOccluders(h, vis, elements, elements);
    // Not vacuous: pairs of both kinds, and rays that something blocked
    CHECK(c.pairs > 1000);
    CHECK(c.clear > c.pairs / 10);
    CHECK(c.clear < c.pairs * 9 / 10);
    CHECK(c.blockedRays > 1000);
    CHECK(c.childPairs > 100);
    CHECK(c.listedDisagree == 0);
    CHECK(c.listedBlocked > 1000);
  }
  SUBCASE("non-convex patches: elements taken by their hull, in one ring or several") {
    test::ObjBuilder b;
    b.material("white", V(0.5), V(1.0));
    // An L-shaped floor (faces +y), a ceiling, and a U-shaped plate hovering between (faces -y)
    b.polygon("white", {V(0, 0, 0), V(0, 0, 2), V(1, 0, 2), V(1, 0, 1), V(2, 0, 1), V(2, 0, 0)});
    b.rect("white", V(0, 2, 0), V(2, 0, 0), V(0, 0, 2));
    b.polygon("white", {V(0.2, 1, 0.2), V(1.8, 1, 0.2), V(1.8, 1, 0.8), V(1.4, 1, 0.8),
                        V(1.4, 1, 0.5), V(0.6, 1, 0.5), V(0.6, 1, 0.8), V(0.2, 1, 0.8)});
    b.rect("white", V(0.5, 0.4, 1.2), V(0, 0, 0.5), V(0.4, 0, 0));  // a small tile, faces +y
    Scene scene = loadScene(b.write("shaft_nonconvex"));
    Visibility vis(scene);
    Hierarchy h(scene);
    std::vector<uint32_t> roots(h.patchCount());
    for (uint32_t p = 0; p < h.patchCount(); ++p) roots[p] = p;
    std::vector<uint32_t> elements = childrenOf(h, roots);
    const std::vector<uint32_t> deeper = childrenOf(h, elements);
    elements.insert(elements.end(), roots.begin(), roots.end());
    elements.insert(elements.end(), deeper.begin(), deeper.end());
    const RayCheck c = checkRaysHitOccluders(h, vis, elements, elements);
    CHECK(c.pairs > 200);
    CHECK(c.clear > 0);
    CHECK(c.blockedRays > 100);
    // The U-shaped plate and the L-shaped floor are tested as triangles
    CHECK(c.listedDisagree == 0);
    CHECK(c.listedBlocked > 100);
  }
  SUBCASE("the Cornell box: whole walls, which touch the floor's plane, to small floor cells") {
    // (a wall's vertices on the floor's plane, some on either side of a cell's edge, are at
    // angles pi apart about the edge: an angle comparison by cross products took them as equal
    // and turned a plane the wrong way, losing the short block from between a wall and the
    // floor behind it)
    Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
    Visibility vis(scene);
    Hierarchy h(scene);
    std::vector<uint32_t> roots(h.patchCount());
    for (uint32_t p = 0; p < h.patchCount(); ++p) roots[p] = p;
    const std::vector<uint32_t> cells = childrenOf(h, childrenOf(h, childrenOf(h, roots)));
    const RayCheck c = checkRaysHitOccluders(h, vis, roots, cells);
    CHECK(c.pairs > 5000);
    CHECK(c.clear > c.pairs / 10);
    CHECK(c.blockedRays > 1000);
    CHECK(c.listedDisagree == 0);
    CHECK(c.listedBlocked > 1000);
  }
}

namespace {

// The scene solved at eps 2e-4 with shaft culling (first) and without (second). With culling, the
// segments of pairs whose occluders are known are tested against those alone, exactly
// (SolverOptions::listedRays); without, every segment goes to Embree: the same links show that
// neither the culling nor the exact test changes an answer.
struct CulledAndNot {
  Solver on, off;
  explicit CulledAndNot(const Scene &scene) : on(scene, options(true)), off(scene, options(false)) {
    on.solve();
    off.solve();
  }
  static SolverOptions options(bool culling) {
    SolverOptions o;
    o.eps = 2e-4;
    o.shaftCulling = culling;
    return o;
  }
  // Links of the two solves that differ in their elements or form factor
  size_t differentLinks() const {
    REQUIRE(on.links().size() == off.links().size());
    size_t n = 0;
    for (size_t i = 0; i < on.links().size(); ++i) {
      const Link &a = on.links()[i], &b = off.links()[i];
      n += a.receiver != b.receiver || a.source != b.source || a.F != b.F;
    }
    return n;
  }
};

}  // namespace

TEST_CASE("shaft culling changes no estimate where the rays see the same, with fewer rays") {
  // An emitting ceiling over a floor with a small two-sided occluder between: every ray is
  // steep, so the rays' answers are those of exact geometry
  test::ObjBuilder b;
  b.material("white", V(0.6));
  b.material("light", V(0.0), V(1.0));
  b.material("grey", V(0.3));
  b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));
  b.rect("light", V(0, 1, 0), V(1, 0, 0), V(0, 0, 1));
  b.rect("grey", V(0.35, 0.5, 0.4), V(0.3, 0, 0), V(0, 0, 0.2));  // faces down
  b.rect("grey", V(0.35, 0.5, 0.4), V(0, 0, 0.2), V(0.3, 0, 0));  // faces up
  Scene scene = loadScene(b.write("shaft_solver"));
  const CulledAndNot s(scene);
  REQUIRE(s.on.hierarchy().size() == s.off.hierarchy().size());
  CHECK(s.differentLinks() == 0);
  for (uint32_t id : s.on.hierarchy().leaves())
    CHECK(s.on.irradiance(id).r == s.off.irradiance(id).r);
  // Every receiver point sees all of its source here: a clear estimate saves all its 4 x 8 rays
  CHECK(s.on.stats().clearEstimates > 100);
  CHECK(s.off.stats().clearEstimates == 0);
  CHECK(s.off.stats().rays - s.on.stats().rays ==
        uint64_t(4 * s.off.options().visibilitySamples) * s.on.stats().clearEstimates);
}

TEST_CASE("the Cornell box gets the same links with and without shaft culling") {
  // Its walls meet the floor and the blocks stand on it: segments leave surfaces at grazing
  // angles, which single-precision triangles would block unless their ends are lifted off them
  // (oracle.h, appendWeightedSegments); with the lift the rays agree with exact geometry
  Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  const CulledAndNot s(scene);
  CHECK(s.differentLinks() == 0);
  CHECK(s.on.stats().clearEstimates > s.on.stats().linkEstimates / 4);
  CHECK(s.on.stats().rays < s.off.stats().rays);
}
