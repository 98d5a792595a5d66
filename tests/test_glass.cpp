// Thin glass on the element links: light reflected in one room passes a glass partition into the
// next at the pane's pass-through (Visibility::passThrough), the rooms stay enclosed, and the
// energy report counts the light where it lands.
#include <doctest/doctest.h>

#include "radiosity/formfactor.h"
#include "radiosity/solver.h"
#include "solver_fixtures.h"
#include "visibility/visibility.h"

#include <cmath>
#include <utility>

using namespace hrad;
using namespace hrad::test;

namespace {

SolverOptions glassOptions() {
  SolverOptions o;
  o.eps = 1e-3;
  o.minArea = 1e-4;
  o.tolerance = 1e-7;
  return o;
}

// Power (per channel) a set of leaves gathers, A H summed, and the patches they are on
struct Gathered {
  RGB power{0.0};
  double area = 0.0;
};

template <class Pred>
Gathered gathered(const Solver &s, Pred onPatch) {
  Gathered g;
  const Hierarchy &h = s.hierarchy();
  for (uint32_t id : h.leaves()) {
    if (!onPatch(h[id].patch)) continue;
    g.power += h[id].area * s.irradiance(id);
    g.area += h[id].area;
  }
  return g;
}

bool isMaterial(const Solver &s, uint32_t patch, const std::string &name) {
  const Scene &scene = s.scene();
  return scene.materials[scene.patches[patch].material].name == name;
}

}  // namespace

TEST_CASE("glass: a pane passes its transmittance of the room's light into a black room") {
  // The far room is black: all that reaches it is absorbed there, and it is exactly what the
  // pane passes of the light that falls on its front (the far side of the pane gets nothing)
  const double tau = 0.6;
  const Scene scene = loadScene(glassRooms("glass_black", 0.5, 0.0, 0.0, RGB(tau)));
  Solver s(scene, glassOptions());
  REQUIRE(s.visibility().hasGlass());
  s.solve();
  CHECK(s.stats().converged);
  const auto pane = [&](uint32_t p) {
    return isMaterial(s, p, "pane") && !scene.patches[p].reversed;
  };
  const auto far = [&](uint32_t p) { return isMaterial(s, p, "far"); };
  const Gathered onPane = gathered(s, pane), inFar = gathered(s, far);
  REQUIRE(luminance(onPane.power) > 0.0);
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    if (isMaterial(s, p, "pane")) CHECK(s.visibility().passThrough(p) == doctest::Approx(tau));
  // Form-factor quadrature and the enclosure normalisation: within a percent
  CHECK(relDiff(inFar.power.g, tau * onPane.power.g) < 0.01);
  // Every channel alike (grey glass)
  CHECK(relDiff(inFar.power.r, inFar.power.b) < 1e-9);
  // The far side of the pane sees only the black room
  const Gathered back = gathered(
      s, [&](uint32_t p) { return isMaterial(s, p, "pane") && scene.patches[p].reversed; });
  CHECK(luminance(back.power) == 0.0);
}

TEST_CASE("glass: links wholly through one pane are uniformly visible at its pass-through") {
  // The far room's links to the lamp (the lit room's ceiling) all cross the pane and nothing
  // else: F = tau times the unoccluded factor, no shadow boundary (visibilitySpread 0)
  const double tau = 0.7;
  const Scene scene = loadScene(glassRooms("glass_uniform", 0.5, 0.5, 0.1, RGB(tau)));
  Solver s(scene, glassOptions());
  s.solve();
  const Hierarchy &h = s.hierarchy();
  size_t through = 0;
  for (const Link &l : s.links()) {
    if (!isMaterial(s, h[l.source].patch, "lamp") || !isMaterial(s, h[l.receiver].patch, "far"))
      continue;
    ++through;
    CHECK(l.visibilitySpread == 0.0f);
    REQUIRE(l.F > 0.0f);
    // The unoccluded factor at the receiver's quadrature points, as the oracle takes it
    std::vector<Vec3> points;
    std::vector<std::vector<Vec3>> polys;
    h.quadrature(l.receiver, 4, points);
    h.polygons3D(l.source, polys);
    double f = 0.0;
    for (const Vec3 &x : points)
      f += pointToPolygons(x, h.patchOf(l.receiver).normal, polys, h.patchOf(l.source).normal);
    f /= double(points.size());
    CHECK(relDiff(double(l.F), tau * f) < 1e-6);
  }
  CHECK(through > 0);
}

TEST_CASE("glass: rooms closed by glass are enclosed, and a sealed pair balances") {
  // Sealed: nothing escapes; the pane absorbs 1 - rho - tau of what it receives
  const Scene scene = loadScene(glassRooms("glass_sealed", 0.6, 0.7, 0.1, RGB(0.7)));
  Solver s(scene, glassOptions());
  s.solve();
  for (uint32_t id : s.hierarchy().leaves()) CHECK(s.enclosed(id));
  const EnergyBalance &e = s.energy();
  const double emitted = luminance(e.emitted);
  REQUIRE(emitted > 0.0);
  CHECK(luminance(e.escaped) < 1e-6 * emitted);
  CHECK(std::abs(luminance(e.emitted - e.absorbed - e.escaped)) < 1e-5 * emitted);
  // The pane's share of the absorbed power: 0.2 of all it gathers, on both sides
  const Gathered pane = gathered(s, [&](uint32_t p) { return isMaterial(s, p, "pane"); });
  RGB rest(0.0);
  for (uint32_t id : s.hierarchy().leaves()) {
    const uint32_t p = s.hierarchy()[id].patch;
    if (isMaterial(s, p, "pane")) continue;
    rest += s.hierarchy()[id].area * (RGB(1.0) - s.reflectance(id)) * s.irradiance(id);
  }
  CHECK(relDiff(luminance(e.absorbed), luminance(rest + 0.2 * pane.power)) < 1e-9);
  CHECK(luminance(pane.power) > 0.0);
}

TEST_CASE("glass: a room whose only opening is glazed is not enclosed where light leaves") {
  // The far room lacks its end wall x = 4: what passes the pane into it partly leaves the model,
  // so the lit room sees through glass to an opening and is not normalised as closed
  ObjBuilder b;
  b.material("lamp", V(0.5), V(1.0));
  b.material("wall", V(0.5));
  b.material("pane", V(0.1));
  const double s = 2.0;
  b.rect("wall", V(0, 0, 0), V(0, 0, s), V(s, 0, 0));  // floor
  b.rect("lamp", V(0, s, 0), V(s, 0, 0), V(0, 0, s));  // ceiling
  b.rect("wall", V(0, 0, 0), V(s, 0, 0), V(0, s, 0));  // z = 0
  b.rect("wall", V(0, 0, s), V(0, s, 0), V(s, 0, 0));  // z = s
  b.rect("wall", V(0, 0, 0), V(0, s, 0), V(0, 0, s));  // x = 0
  b.rect("pane", V(s, 0, 0), V(0, 0, s), V(0, s, 0));  // x = 2, a window to the outside
  b.write("glass_window");
  const Scene scene = loadScene(writeFile("glass_window.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "glass_window.obj"}],
    "materials": {"pane": {"reflectance": 0.1, "transmittance": 0.8}}})"));
  Solver solver(scene, glassOptions());
  solver.solve();
  // (the pane's own hemisphere is the room: closed)
  size_t enclosed = 0, pane = 0;
  for (uint32_t id : solver.hierarchy().leaves()) {
    const bool glass = isMaterial(solver, solver.hierarchy()[id].patch, "pane");
    enclosed += !glass && solver.enclosed(id) ? 1 : 0;
    pane += glass && solver.enclosed(id) ? 1 : 0;
  }
  CHECK(enclosed == 0);
  CHECK(pane > 0);
  // What passes the window leaves: the escaped power is what the pane's front passes
  const Gathered window =
      gathered(solver, [&](uint32_t p) { return isMaterial(solver, p, "pane"); });
  const EnergyBalance &e = solver.energy();
  const double emitted = luminance(e.emitted);
  CHECK(std::abs(luminance(e.emitted - e.absorbed - e.escaped)) < 1e-5 * emitted);
  CHECK(relDiff(luminance(e.escaped), 0.8 * luminance(window.power)) < 0.01);
}

TEST_CASE("glass: a coloured pane passes the luminance of its transmittance in every channel") {
  // The links carry one number: tau = (0.8, 0.6, 0.4) passes luminance(tau) = 0.62808 of each
  // channel of the light reflected onto it (the direct light of luminaires, sun and sky passes
  // each channel's own transmittance, direct.h)
  const RGB tau(0.8, 0.6, 0.4);
  const Scene scene = loadScene(glassRooms("glass_colour", 0.5, 0.0, 0.05, tau));
  Solver s(scene, glassOptions());
  s.solve();
  const double pass = luminance(tau);
  CHECK(pass == doctest::Approx(0.62808));
  const Gathered onPane = gathered(
      s, [&](uint32_t p) { return isMaterial(s, p, "pane") && !scene.patches[p].reversed; });
  const Gathered inFar = gathered(s, [&](uint32_t p) { return isMaterial(s, p, "far"); });
  for (int c = 0; c < 3; ++c) {
    CAPTURE(c);
    CHECK(relDiff(inFar.power[c], pass * onPane.power[c]) < 0.01);
  }
  // Energy: the pane absorbs 1 - 0.05 - 0.62808 of the light it gathers in every channel
  const EnergyBalance &e = s.energy();
  for (int c = 0; c < 3; ++c)
    CHECK(std::abs(e.emitted[c] - e.absorbed[c] - e.escaped[c]) < 1e-5 * e.emitted[c]);
}

TEST_CASE("glass: a pane that reflects a channel it passes little of is capped to conserve it") {
  // tau (0.1, 0.9, 0.1) with rho (0.9, 0.05, 0.9): luminance(tau) = 0.67 would pass more of the
  // red and blue than the 0.1 the pane's reflectance leaves: capped at 1 - 0.9
  ObjBuilder b;
  b.material("pane", V(0.9, 0.05, 0.9));
  b.material("lamp", V(0.0), V(1.0));
  b.rect("pane", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));
  b.rect("lamp", V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));
  b.write("glass_capped");
  const Scene scene = loadScene(writeFile("glass_capped.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "glass_capped.obj"}],
    "materials": {"pane": {"transmittance": [0.1, 0.9, 0.1]}}})"));
  const Visibility vis(scene);
  CHECK(vis.hasGlass());
  CHECK(vis.passThrough(0) == doctest::Approx(0.1));
}

TEST_CASE("glass: a sunlit ground outside lights a room through its window, t of the opening") {
  // A black room [0, 2]^3 whose wall x = 2 is a window, a grey ground outside it under a uniform
  // sky. What the room's ceiling gathers from the ground (its irradiance less its direct light)
  // is t times what it gathers with the window open: the ground's light is the same either way (the
  // black room sends nothing back), and the links through the pane carry t of it
  auto solveRoom = [](bool glazed) {
    ObjBuilder b;
    b.material("room", V(0.0));
    b.material("ground", V(0.5));
    b.material("pane", V(0.0));
    const double s = 2.0;
    b.rect("room", V(0, 0, 0), V(0, 0, s), V(s, 0, 0));              // floor
    b.rect("room", V(0, s, 0), V(s, 0, 0), V(0, 0, s));              // ceiling
    b.rect("room", V(0, 0, 0), V(s, 0, 0), V(0, s, 0));              // z = 0
    b.rect("room", V(0, 0, s), V(0, s, 0), V(s, 0, 0));              // z = s
    b.rect("room", V(0, 0, 0), V(0, s, 0), V(0, 0, s));              // x = 0
    if (glazed) b.rect("pane", V(s, 0, 0), V(0, 0, s), V(0, s, 0));  // x = 2, facing in
    b.rect("ground", V(s, 0, -4), V(0, 0, 10), V(8, 0, 0));          // outside, facing up
    const std::string name = glazed ? "glass_ground_pane" : "glass_ground_open";
    b.write(name);
    const Scene scene = loadScene(writeFile(name + ".json", R"({"hrad_scene": 1,
      "geometry": [{"file": ")" + name + R"(.obj"}],
      "materials": {"pane": {"reflectance": 0, "transmittance": 0.7}},
      "sky": {"type": "uniform", "zenith_luminance": 1000}})"));
    // Refined down to the smallest elements wherever light arrives, so that both solves have
    // about the same mesh (at eps 1e-3 their meshes differ and so does the quadrature: 1.4%)
    SolverOptions o = glassOptions();
    o.eps = 1e-7, o.minArea = 1e-3;
    Solver solver(scene, o);
    solver.solve();
    RGB ceiling(0.0);
    const Hierarchy &h = solver.hierarchy();
    for (uint32_t id : h.leaves())
      if (h[id].patch == 1)
        ceiling += h[id].area * (solver.irradiance(id) - solver.state().Hdirect[id]);
    const EnergyBalance &e = solver.energy();
    return std::make_pair(ceiling,
                          luminance(e.emitted - e.absorbed - e.escaped) / luminance(e.emitted));
  };
  const auto [open, openBalance] = solveRoom(false);
  const auto [glazed, glazedBalance] = solveRoom(true);
  REQUIRE(open.g > 0.0);
  CHECK(relDiff(glazed.g, 0.7 * open.g) < 0.005);
  CHECK(std::abs(openBalance) < 1e-5);
  CHECK(std::abs(glazedBalance) < 1e-5);
}
