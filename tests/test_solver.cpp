// The hierarchical solver: furnace, conservation, determinism, scale invariance, probes.
#include <doctest/doctest.h>

#include "radiosity/formfactor.h"
#include "radiosity/probe.h"
#include "radiosity/solver.h"
#include "test_util.h"

#include <tbb/global_control.h>

#include <cmath>
#include <fstream>
#include <sstream>

using namespace hrad;
using V = glm::dvec3;

namespace {

std::string furnaceScene(double rho, double ke, double scale = 1.0, const std::string &tag = "") {
  test::ObjBuilder b;
  b.material("wall", V(rho), V(ke));
  b.setScale(scale);
  test::addClosedBox(b, "wall", 1.0, 2);
  char name[128];
  std::snprintf(name, sizeof name, "furnace_%g_%g_%g%s", rho, ke, scale, tag.c_str());
  return b.write(name);
}

// A floor under an area light with a square occluder between them.
std::string shadowScene(double scale) {
  test::ObjBuilder b;
  b.material("light", V(0.0), V(10.0));
  b.material("white", V(0.6));
  b.material("black", V(0.0));
  b.setScale(scale);
  b.rect("white", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));        // floor, faces +y
  b.rect("light", V(-0.5, 3, -0.5), V(1, 0, 0), V(0, 0, 1));    // light, faces -y
  b.rect("black", V(-0.5, 1.5, -0.5), V(1, 0, 0), V(0, 0, 1));  // occluder bottom, faces -y
  b.rect("black", V(-0.5, 1.5, -0.5), V(0, 0, 1), V(1, 0, 0));  // occluder top, faces +y
  char name[64];
  std::snprintf(name, sizeof name, "shadow_%g", scale);
  return b.write(name);
}

// Every root patch subdivided once, and the children: pairs of varied sizes to estimate
std::vector<uint32_t> childrenOfRoots(Hierarchy &h) {
  std::vector<uint32_t> elements;
  for (uint32_t p = 0; p < h.patchCount(); ++p) {
    h.subdivide(p);
    for (uint32_t c = h[p].firstChild; c < h[p].firstChild + h[p].childCount; ++c)
      elements.push_back(c);
  }
  return elements;
}

}  // namespace

TEST_CASE("furnace: B = E / (1 - rho) on every element") {
  for (double rho : {0.0, 0.5, 0.9, 0.99, 0.999}) {
    CAPTURE(rho);
    Scene scene = loadScene(furnaceScene(rho, 1.0 / kPi));
    SolverOptions o;
    o.tolerance = 1e-6;
    Solver s(scene, o);
    s.solve();
    const double expected = 1.0 / (1.0 - rho);
    for (uint32_t id : s.hierarchy().leaves()) {
      REQUIRE(std::isfinite(s.radiosity(id).r));
      CHECK(test::relDiff(s.radiosity(id).r, expected) < 2e-3);
    }
    // Energy: all emitted power is absorbed in a closed box
    const EnergyBalance &e = s.energy();
    CHECK(test::relDiff(e.absorbed.r, e.emitted.r) < 3e-3);
  }
}

TEST_CASE("push-pull conserves power") {
  // The shadow scene, and the Cornell box, where links carry radiosity gradients across their
  // sources and deliver gradients across their receivers
  for (const std::string &path :
       {shadowScene(1.0), test::sourceDir() + "/scenes/cornell-box/cornell_box.obj"}) {
    CAPTURE(path);
    Scene scene = loadScene(path);
    SolverOptions o;
    o.eps = 5e-4;
    o.tolerance = 1e-10;          // converged: one more gather would not move power
    o.normalizeEnclosed = false;  // which rescales enclosed leaves after the push
    Solver s(scene, o);
    s.solve();
    const Hierarchy &h = s.hierarchy();
    // Every interior element's radiosity is the area average of its children
    for (uint32_t id = 0; id < h.size(); ++id) {
      const Element &e = h[id];
      if (e.isLeaf()) continue;
      RGB acc(0.0);
      double area = 0.0;
      for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
        acc += h[c].area * s.radiosity(c);
        area += h[c].area;
      }
      CHECK(test::relDiff(area, e.area) < 1e-12);
      CHECK(test::relDiff(acc.r / area, s.radiosity(id).r) < 1e-12);
    }
    // Power gathered on all links (what each carries from its source: Link::sourceValue) equals
    // the power arriving at the leaves after the push
    std::vector<double> B(h.size());
    for (uint32_t id = 0; id < h.size(); ++id) B[id] = s.radiosity(id).g;
    std::vector<Moment<double>> m;
    firstMoments(h, B, m);
    double gathered = 0.0, arrived = 0.0, plain = 0.0;
    for (const Link &l : s.links()) {
      gathered += h[l.receiver].area * double(l.F) * l.sourceValue(B[l.source], m[l.source]);
      plain += h[l.receiver].area * double(l.F) * B[l.source];
    }
    for (uint32_t id : s.hierarchy().leaves()) arrived += h[id].area * s.irradiance(id).g;
    CHECK(test::relDiff(arrived, gathered) < 1e-8);
    MESSAGE("gathered with source gradients / without: " << gathered / plain);
  }
}

TEST_CASE("identical results across runs and thread counts") {
  Scene scene = loadScene(shadowScene(1.0));
  auto run = [&](int threads) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, size_t(threads));
    Solver s(scene, SolverOptions{});
    // Nothing the solver sets up (Embree's device included) may lower the parallelism asked for
    CHECK(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) ==
          size_t(threads));
    s.solve();
    std::vector<double> out;
    for (uint32_t id = 0; id < s.hierarchy().size(); ++id) {
      out.push_back(s.radiosity(id).r);
      out.push_back(s.irradiance(id).b);
    }
    out.push_back(double(s.links().size()));
    return out;
  };
  auto a = run(1), b = run(2), c = run(2);
  CHECK(a.size() == b.size());
  CHECK(a == b);
  CHECK(b == c);
}

TEST_CASE("scale invariance: the same mesh and irradiance at 1e-3 and 1e3") {
  Scene s1 = loadScene(shadowScene(1.0));
  Solver a(s1, SolverOptions{});
  a.solve();
  for (double k : {1e-3, 1e3}) {
    CAPTURE(k);
    Scene sk = loadScene(shadowScene(k));
    Solver b(sk, SolverOptions{});
    b.solve();
    REQUIRE(b.hierarchy().size() == a.hierarchy().size());
    CHECK(b.links().size() == a.links().size());
    for (uint32_t id = 0; id < a.hierarchy().size(); ++id) {
      // Irradiance is power per area: the light's radiance is fixed, so it does not scale
      CHECK(test::relDiff(b.irradiance(id).r, a.irradiance(id).r) < 1e-6);
      CHECK(test::relDiff(b.hierarchy()[id].area, a.hierarchy()[id].area * k * k) < 1e-9);
    }
  }
}

TEST_CASE("scale invariance on the Cornell box: cut floors and diagonals through cell corners") {
  // The floor is cut along the blocks' feet into triangles and quads whose edges pass exactly
  // through quadtree cell corners; scaled by 1000 (not a power of two) those contacts are off by
  // the last bits of the coordinates. The mesh and the irradiance must not notice.
  const std::string dir = test::sourceDir() + "/scenes/cornell-box/";
  auto readText = [](const std::string &path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  const std::string obj = readText(dir + "cornell_box.obj");
  test::writeFile("scaled_cornell/cornell_box.mtl", readText(dir + "cornell_box.mtl"));
  auto scaled = [&](double k) {
    std::istringstream in(obj);
    std::ostringstream out;
    out.precision(17);
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("v ", 0) == 0) {
        std::istringstream v(line.substr(2));
        double x, y, z;
        v >> x >> y >> z;
        out << "v " << x * k << ' ' << y * k << ' ' << z * k << '\n';
      } else {
        out << line << '\n';
      }
    }
    return loadScene(test::writeFile("scaled_cornell/k" + std::to_string(k) + ".obj", out.str()));
  };
  Scene s1 = scaled(1.0);
  Solver a(s1, SolverOptions{});
  a.solve();
  for (double k : {1e-3, 1e3}) {
    CAPTURE(k);
    Scene sk = scaled(k);
    Solver b(sk, SolverOptions{});
    b.solve();
    REQUIRE(b.hierarchy().size() == a.hierarchy().size());
    CHECK(b.links().size() == a.links().size());
    double worst = 0.0;
    for (uint32_t id = 0; id < a.hierarchy().size(); ++id) {
      CHECK(b.hierarchy()[id].depth == a.hierarchy()[id].depth);
      const double ha = luminance(a.irradiance(id)), hb = luminance(b.irradiance(id));
      if (ha > 1e-9 * luminance(a.irradiance(0)) + 1e-300)
        worst = std::max(worst, test::relDiff(hb, ha));
    }
    MESSAGE("largest relative irradiance difference " << worst);
    // Links store F as a float: a last-bit difference of the double estimate can round to the
    // neighbouring float (6e-8 relative); anything beyond that is a different solution
    CHECK(worst < 1e-7);
  }
}

TEST_CASE("probe on the unshadowed floor matches the point-to-rectangle closed form") {
  Scene scene = loadScene(shadowScene(1.0));
  Solver s(scene, SolverOptions{});
  s.solve();
  ProbeOptions po;
  // A point far enough out that the occluder does not block the light: x = 3.0
  Vec3 x(3.0, 0.0, 0.0), n(0, 1, 0);
  std::vector<Vec3> light = {V(-0.5, 3, -0.5), V(0.5, 3, -0.5), V(0.5, 3, 0.5), V(-0.5, 3, 0.5)};
  double F = pointToPolygon(x, n, light, V(0, -1, 0));
  RGB direct = probeDirect(s, x, n, po);
  CHECK(test::relDiff(direct.r, kPi * 10.0 * F) < 1e-9);
  // Straight below the occluder's centre the light is hidden entirely
  CHECK(probeDirect(s, Vec3(0, 0, 0), n, po).r == 0.0);
}

TEST_CASE("a link's slopes predict how its receiver's and source's parts exchange light") {
  // A floor and a wall standing on its edge (near field: the kernel varies strongly)
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(1.0));
  b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // floor, faces +y
  b.rect("light", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));  // wall at x = 0, faces +x
  Scene scene = loadScene(b.write("slopes_corner"));
  Hierarchy h(scene);
  Visibility vis(scene);
  OracleParams params;
  OracleScratch scratch;
  const uint32_t floor = 0, wall = 1;
  REQUIRE(glm::dot(scene.patches[floor].normal, V(0, 1, 0)) > 0.99);
  const LinkEstimate parent = estimateLink(h, vis, floor, wall, params, scratch);
  REQUIRE(parent.F > 0.0);
  // Split both ends and estimate the children's links on their own
  REQUIRE(h.subdivide(floor) == 4);
  REQUIRE(h.subdivide(wall) == 4);
  Link l{floor,
         wall,
         float(parent.F),
         0.0f,
         0.0f,
         float(parent.slope.x),
         float(parent.slope.y),
         float(parent.sourceSlope.x),
         float(parent.sourceSlope.y)};
  double constErr = 0.0, linearErr = 0.0, share = 0.0;
  for (uint32_t c = h[floor].firstChild; c < h[floor].firstChild + h[floor].childCount; ++c) {
    const double own = estimateLink(h, vis, c, wall, params, scratch).F;
    const double predicted = parent.F * l.factorAt(h.centroidOffset(floor, c));
    constErr += std::abs(parent.F - own), linearErr += std::abs(predicted - own);
    share += h[c].area * l.factorAt(h.centroidOffset(floor, c));
  }
  MESSAGE("receiver children: constant error " << constErr << ", linear " << linearErr);
  CHECK(linearErr < 0.1 * constErr);
  CHECK(test::relDiff(share, h[floor].area) < 1e-12);  // the delivery averages to F
  // Source side: what each quarter of the wall sends to the whole floor, F(floor <- quarter)
  // per unit area of the quarter, against the wall's mean and the linear weight
  constErr = linearErr = share = 0.0;
  for (uint32_t c = h[wall].firstChild; c < h[wall].firstChild + h[wall].childCount; ++c) {
    const double own = estimateLink(h, vis, floor, c, params, scratch).F / h[c].area;
    const double mean = parent.F / h[wall].area;
    const double predicted = mean * l.sourceWeightAt(h.centroidOffset(wall, c));
    constErr += std::abs(mean - own), linearErr += std::abs(predicted - own);
    share += h[c].area * l.sourceWeightAt(h.centroidOffset(wall, c));
  }
  MESSAGE("source children: constant error " << constErr << ", linear " << linearErr);
  CHECK(linearErr < 0.1 * constErr);
  CHECK(test::relDiff(share, h[wall].area) < 1e-12);
}

TEST_CASE("energy report: emitted = absorbed + escaped with a black emitter that never refines") {
  // The light and the occluder are black (rho = 0), so the oracle never refines their incoming
  // links; the light's outgoing light is accounted for by the links that carry it (refined for
  // the floor), not by its own coarse gathering form factors.
  Scene scene = loadScene(shadowScene(1.0));
  Solver s(scene, SolverOptions{});
  s.solve();
  const EnergyBalance &e = s.energy();
  const double emitted = luminance(e.emitted), absorbed = luminance(e.absorbed),
               escaped = luminance(e.escaped);
  MESSAGE("absorbed " << absorbed / emitted << ", escaped " << escaped / emitted);
  CHECK(std::abs(emitted - absorbed - escaped) < 1e-3 * emitted);
  // An 8 x 8 floor under a 1 x 1 light 3 above: most light reaches the floor, much escapes
  CHECK(escaped > 0.3 * emitted);
  CHECK(absorbed > 0.3 * emitted);
}

TEST_CASE("a black ceiling over lit walls: the enclosure normalisation keeps the walls' tops") {
  // A closed 5 x 4 x 5 room: bright floor, grey walls, black ceiling, a light under the ceiling.
  // The walls' links to the black ceiling carry no light, but their form factors are part of
  // the sums an enclosed leaf's irradiance is divided by: left as coarse as their light allows,
  // they made the walls' top half metre 4.8% too bright.
  test::ObjBuilder b;
  b.material("floor", glm::dvec3(0.9));
  b.material("wall", glm::dvec3(0.5));
  b.material("ceiling", glm::dvec3(0.0));
  b.material("light", glm::dvec3(0.0), glm::dvec3(5.0));
  b.rect("floor", glm::dvec3(0, 0, 0), glm::dvec3(0, 0, 5), glm::dvec3(5, 0, 0));
  b.rect("ceiling", glm::dvec3(0, 4, 0), glm::dvec3(5, 0, 0), glm::dvec3(0, 0, 5));
  b.rect("wall", glm::dvec3(0, 0, 0), glm::dvec3(5, 0, 0), glm::dvec3(0, 4, 0));
  b.rect("wall", glm::dvec3(5, 0, 0), glm::dvec3(0, 0, 5), glm::dvec3(0, 4, 0));
  b.rect("wall", glm::dvec3(5, 0, 5), glm::dvec3(-5, 0, 0), glm::dvec3(0, 4, 0));
  b.rect("wall", glm::dvec3(0, 0, 5), glm::dvec3(0, 0, -5), glm::dvec3(0, 4, 0));
  b.rect("light", glm::dvec3(2, 3.9, 2), glm::dvec3(1, 0, 0), glm::dvec3(0, 0, 1));
  Scene scene = loadScene(b.write("black_ceiling"));
  Solver s(scene, SolverOptions{});
  s.solve();
  // The reference: finer, and without the normalisation (its form-factor sums are then only
  // what they weigh, and shrinking eps makes them exact)
  SolverOptions fine;
  fine.eps = 1e-5;
  fine.normalizeEnclosed = false;
  Solver ref(scene, fine);
  ref.solve();
  // Mean irradiance over a band of the walls, from 64 x 8 points per wall
  auto band = [&](const Solver &solver, double y0, double y1) {
    double sum = 0.0;
    int count = 0;
    for (uint32_t p = 2; p < 6; ++p) {
      const Patch &P = scene.patches[p];
      for (int i = 0; i < 64; ++i)
        for (int j = 0; j < 8; ++j) {
          const Vec3 x = P.vertices[0] + (i + 0.5) / 64.0 * (P.vertices[1] - P.vertices[0]) +
                         Vec3(0.0, y0 + (j + 0.5) / 8.0 * (y1 - y0), 0.0);
          const uint32_t leaf = solver.hierarchy().findLeaf(p, P.to2D(x));
          sum += luminance(solver.irradiance(leaf)), ++count;
        }
    }
    return sum / count;
  };
  for (auto [y0, y1] : {std::pair{3.5, 4.0}, std::pair{3.0, 3.5}, std::pair{0.0, 1.0}}) {
    CAPTURE(y0);
    const double h = band(s, y0, y1), hr = band(ref, y0, y1);
    MESSAGE("walls from " << y0 << " to " << y1 << ": " << h << ", reference " << hr);
    CHECK(test::relDiff(h, hr) < 0.01);
  }
}

TEST_CASE("staged estimates: a finished estimate equals the full one, a stopped one is split") {
  Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  Hierarchy h(scene);
  Visibility vis(scene);
  OracleParams params;
  params.visibilitySamples = 8;
  params.shaftCulling = false;  // the stages of the rays (test_shaft.cpp: what culling changes)
  OracleScratch scratch;
  // The roots' children: pairs of varied sizes, with and without shadows
  const std::vector<uint32_t> elements = childrenOfRoots(h);
  // A rule with the shape of Solver::decide: a threshold on three terms, split by the largest
  const double totalArea = scene.totalArea();
  const double threshold = 2e-4;
  auto rule = [&](uint32_t r) {
    return [&, r](const LinkEstimate &e) {
      const double a = h[r].area / totalArea;
      const double eK = a * e.kernelSpread, eV = a * e.visibilitySpread, eB = a * e.F * 0.5;
      if (eK + eV + eB <= threshold) return 0;
      if (eV >= eK && eV >= eB) return 1;
      return eK >= eB ? 2 : 3;
    };
  };
  int finished = 0, stopped = 0, stoppedPartial = 0, confirmed = 0, skipped = 0;
  for (uint32_t r : elements)
    for (uint32_t s : elements) {
      if (h[r].patch == h[s].patch || !mayExchange(h.patchOf(r), h.patchOf(s))) continue;
      const SplitTest test = rule(r);
      const LinkEstimate full = estimateLink(h, vis, r, s, params, scratch);
      const LinkEstimate staged = estimateLink(h, vis, r, s, params, scratch, false, nullptr, test);
      CAPTURE(r);
      CAPTURE(s);
      if (!staged.stoppedEarly) {
        ++finished;
        CHECK(staged.F == full.F);
        CHECK(staged.kernelSpread == full.kernelSpread);
        CHECK(staged.visibilitySpread == full.visibilitySpread);
        CHECK(staged.slope == full.slope);
        CHECK(staged.sourceSlope == full.sourceSlope);
        CHECK(staged.rays <= full.rays);
        if (staged.rays < full.rays) {
          // A partial link kept for any F skips the rest of its 2x2 samples: the 3x3
          // estimate replaces them
          ++skipped;
          CHECK(full.rays - staged.rays <= 4u * uint32_t(params.visibilitySamples / 2));
        }
        if (full.F > 0.0) CHECK(test(staged) == 0);
      } else {
        ++stopped;
        CHECK(test(staged) != 0);
        CHECK(staged.rays <= full.rays);
        if (staged.rays == full.rays) {
          // Stopped before the source slope: everything the rule reads is the full estimate's
          CHECK(staged.F == full.F);
          CHECK(staged.kernelSpread == full.kernelSpread);
          CHECK(staged.visibilitySpread == full.visibilitySpread);
          CHECK(test(full) == test(staged));
        } else {
          // Stopped on partial visibility (some rays clear, some blocked, which more rays
          // cannot undo), before or instead of the 3x3 re-estimate
          ++stoppedPartial;
          CHECK(staged.rays < full.rays);
          CHECK(staged.visibilitySpread > 0.0);
        }
      }
      // A pair known to be unoccluded from its parent: the same F (up to the rounding of the
      // visible fraction) from a quarter of the rays
      const bool reestimated = full.rays > 4u * uint32_t(params.visibilitySamples);
      if (full.F > 0.0 && !reestimated && full.F == full.unoccluded) {
        const LinkEstimate inherited = estimateLink(h, vis, r, s, params, scratch, true);
        CHECK(test::relDiff(inherited.F, full.F) < 1e-14);
        CHECK(inherited.visibilitySpread == 0.0);
        CHECK(inherited.rays <= full.rays);
        confirmed += inherited.rays < full.rays;
      }
    }
  MESSAGE(finished << " finished, " << stopped << " stopped (" << stoppedPartial << " partial), "
                   << confirmed << " confirmed unoccluded, " << skipped
                   << " re-estimated without the rest of their 2x2 samples");
  CHECK(finished > 100);
  CHECK(stopped > 100);
  CHECK(stoppedPartial > 10);
  CHECK(confirmed > 100);
  CHECK(skipped > 10);
}

TEST_CASE("staged estimates with shaft culling: only a split one searches the whole scene") {
  // A pair without its parent's occluders searches for them only once its estimate is split,
  // and then for the pairs split from it: the whole scene's list. A kept pair searches nothing
  // (its rays go to Embree).
  Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  Hierarchy h(scene);
  Visibility vis(scene);
  OracleParams params;
  params.visibilitySamples = 8;
  OracleScratch scratch;
  const std::vector<uint32_t> elements = childrenOfRoots(h);
  const double totalArea = scene.totalArea();
  std::vector<std::vector<Vec3>> ra, rb;
  std::vector<uint32_t> list;
  int splitKnown = 0, splitClear = 0, kept = 0;
  for (uint32_t r : elements)
    for (uint32_t s : elements) {
      if (h[r].patch == h[s].patch || !mayExchange(h.patchOf(r), h.patchOf(s))) continue;
      const SplitTest test = [&, r](const LinkEstimate &e) {
        const double a = h[r].area / totalArea;
        return a * (e.kernelSpread + e.visibilitySpread + 0.5 * e.F) > 2e-4 ? 1 : 0;
      };
      const LinkEstimate e = estimateLink(h, vis, r, s, params, scratch, false, nullptr, test);
      CAPTURE(r);
      CAPTURE(s);
      if (!e.stoppedEarly) {
        ++kept;
        CHECK(!e.occludersKnown);
        CHECK(!e.shaftClear);
        continue;
      }
      if (!e.occludersKnown) continue;  // nothing could be decided (no area in front)
      h.polygons3D(r, ra), h.polygons3D(s, rb);
      REQUIRE(vis.occluders(ra, h.patchOf(r).normal, rb, h.patchOf(s).normal, nullptr, list));
      CHECK(scratch.occluders == list);
      ++splitKnown;
      splitClear += list.empty();
    }
  MESSAGE(kept << " kept, " << splitKnown << " split with their occluders (" << splitClear
               << " clear)");
  CHECK(kept > 100);
  CHECK(splitKnown > 100);
  CHECK(splitClear > 10);
  CHECK(splitClear < splitKnown);
}

TEST_CASE("a diverging solve is an error naming its cause, never converged") {
  // 200 coincident reflecting quads under a reflecting lamp 0.2 above them: each quad passes the
  // lamp's light back, 200 times over, so the light grows without bound at every iteration
  test::ObjBuilder b;
  b.material("lamp", V(0.5), V(10.0));
  b.material("white", V(0.8));
  b.rect("lamp", V(0, 0.2, 0), V(1, 0, 0), V(0, 0, 1));                               // faces -y
  for (int i = 0; i < 200; ++i) b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // +y
  Scene scene = loadScene(b.write("diverging"));
  REQUIRE(scene.patches.size() == 201);
  SolverOptions o;
  o.eps = 1e-2;
  Solver s(scene, o);
  try {
    s.solve();
    FAIL("a diverging solve ended: converged " << s.stats().converged);
  } catch (const Error &e) {
    const std::string m = e.what();
    CHECK_MESSAGE(m.find("diverges") != std::string::npos, m);
    CHECK_MESSAGE(m.find("grows by a factor") != std::string::npos, m);
    CHECK_MESSAGE(m.find("coincide") != std::string::npos, m);
  }
  CHECK(!s.stats().converged);
}
