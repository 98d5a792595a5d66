// Shooting (progressive refinement): snapshots and interrupts.
#include <doctest/doctest.h>

#include "radiosity/exact.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "solver_fixtures.h"

#include <cmath>

using namespace hrad;
using namespace hrad::test;

TEST_CASE("shooting: snapshots, and an interrupt leaves consistent arrays") {
  Scene scene = loadScene(roomScene());
  std::atomic<bool> cancel{false};
  SolverOptions opts = testOptions();
  opts.cancel = &cancel;
  Solver s(scene, opts);
  ShootOptions so;
  so.tolerance = 1e-8;
  so.snapshotEvery = 3;
  std::vector<uint64_t> seen;
  so.snapshot = [&](const Solver &, uint64_t shot) {
    seen.push_back(shot);
    if (seen.size() == 2) cancel.store(true);
  };
  ShootStats st = ShootingSolver::solve(s, so);
  CHECK(s.stats().cancelled);
  CHECK_FALSE(st.converged);
  CHECK(seen == std::vector<uint64_t>{3, 6});
  CHECK(st.shots == 6);
  for (uint32_t id : s.hierarchy().leaves()) {
    RGB expect = s.emission(id) + s.reflectance(id) * s.irradiance(id);
    CHECK(s.radiosity(id) == expect);
  }
}

TEST_CASE("shooting: a daylit room starts from its first bounce, E + rho H_direct") {
  const Scene scene = loadScene(test::sourceDir() + "/scenes/daylit-room/daylit-room.json");
  SolverOptions opts = testOptions();
  opts.eps = 1e-2, opts.minArea = 1e-3, opts.direct.skyRays = 16;
  std::atomic<bool> cancel{false};
  opts.cancel = &cancel;
  Solver s(scene, opts);
  ShootOptions so;
  so.tolerance = 1e-8;
  so.snapshotEvery = 1;
  // The first snapshot: one patch has shot; every other leaf still holds its first bounce
  std::vector<RGB> first;
  so.snapshot = [&](const Solver &solver, uint64_t) {
    if (first.empty()) first = radiosities(solver);
    cancel.store(true);
  };
  ShootingSolver::solve(s, so);
  CHECK(s.stats().cancelled);
  const Hierarchy &h = s.hierarchy();
  size_t lit = 0, firstBounce = 0;
  for (uint32_t id : h.leaves()) {
    const RGB bounce = s.emission(id) + s.reflectance(id) * s.state().Hdirect[id];
    // Shooting only adds light to the first bounce (no negative residual yet)
    for (int c = 0; c < 3; ++c) CHECK(first[id][c] >= bounce[c] * (1.0 - 1e-12));
    if (luminance(bounce) > 0.0) ++lit;
    if (first[id] == bounce && luminance(bounce) > 0.0) ++firstBounce;
    // After the interrupt, the arrays are consistent: B = E + rho Hleaf, Hleaf holding H_direct
    CHECK(s.radiosity(id) == s.emission(id) + s.reflectance(id) * s.irradiance(id));
  }
  CHECK(lit > h.leafCount() / 2);
  CHECK(firstBounce > 0);  // the leaves nothing has shot to yet
}

TEST_CASE("shooting: a diverging solve is an error, never NaN") {
  // As the gather's case (test_solver.cpp): 200 coincident reflecting quads under a reflecting
  // lamp pass its light back 200 times over
  ObjBuilder b;
  b.material("lamp", V(0.5), V(10.0));
  b.material("white", V(0.8));
  b.rect("lamp", V(0, 0.2, 0), V(1, 0, 0), V(0, 0, 1));
  for (int i = 0; i < 200; ++i) b.rect("white", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));
  Scene scene = loadScene(b.write("diverging_shoot"));
  SolverOptions o;
  o.eps = 1e-2;
  Solver s(scene, o);
  try {
    ShootingSolver::solve(s, ShootOptions{});
    FAIL("a diverging shooting solve ended");
  } catch (const Error &e) {
    const std::string m = e.what();
    CHECK_MESSAGE(m.find("diverges") != std::string::npos, m);
    CHECK_MESSAGE(m.find("unshot power") != std::string::npos, m);
  }
}
