// The exact solve: the reference the iterative solvers are checked against, closed forms,
// the sparse path and its size limits.
#include <doctest/doctest.h>

#include "direct_fixtures.h"
#include "radiosity/exact.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "solver_fixtures.h"

#include <cmath>

using namespace hrad;
using namespace hrad::test;

namespace {

// emitted - absorbed - escaped, relative to the emitted power (luminance)
double balanceError(const EnergyBalance &e) {
  return std::abs(luminance(e.emitted - e.absorbed - e.escaped)) / luminance(e.emitted);
}

// The iterative solvers against the exact solve on their own links; with luminaires, sun or sky
// (`balance` > 0) each solver's energy report balances within `balance` of the emitted power.
void checkAgreement(const Scene &scene, const SolverOptions &o, double balance = 0.0) {
  {
    Solver s(scene, o);
    s.solve();
    if (balance > 0.0) CHECK(balanceError(s.energy()) < balance);
    std::vector<RGB> gathered = radiosities(s);
    ExactStats st = ExactSolver::solve(s, ExactOptions{});
    CHECK(st.residual < 1e-10);
    const double floor = 1e-6 * meanLeafLuminance(s);
    double worst = 0.0;
    for (uint32_t id : s.hierarchy().leaves()) {
      double a = luminance(gathered[id]), b = luminance(s.radiosity(id));
      worst = std::max(worst, std::abs(a - b) / std::max(std::abs(b), floor));
    }
    CAPTURE(st.leaves);
    if (balance > 0.0)
      MESSAGE("gather vs exact: " << st.leaves << " leaves, worst relative " << worst
                                  << ", balance " << balanceError(s.energy()));
    CHECK(worst < 1e-3);
    if (balance > 0.0) {
      CHECK(s.energy().unconverged == RGB(0.0));
      CHECK(balanceError(s.energy()) < balance);
    }
  }
  {
    Solver s(scene, o);
    ShootOptions so;
    so.tolerance = 1e-6;
    ShootStats sst = ShootingSolver::solve(s, so);
    CHECK(sst.converged);
    const double shotBalance = balanceError(s.energy());
    if (balance > 0.0) CHECK(shotBalance < balance);
    std::vector<RGB> shot = radiosities(s);
    ExactSolver::solve(s, ExactOptions{});
    const double mean = meanLeafLuminance(s);
    double worst = 0.0;
    for (uint32_t id : s.hierarchy().leaves())
      worst = std::max(worst, std::abs(luminance(shot[id]) - luminance(s.radiosity(id))));
    CAPTURE(sst.shots);
    if (balance > 0.0)
      MESSAGE("shoot vs exact: " << sst.shots << " shots, worst " << worst / mean
                                 << " of the mean, balance " << shotBalance);
    CHECK(worst < 1e-3 * mean);
  }
}

void checkAgreement(const std::string &scenePath) {
  CAPTURE(scenePath);
  checkAgreement(loadScene(scenePath), testOptions());
}

}  // namespace

TEST_CASE("gather, shoot and exact agree on a hand-built room") {
  checkAgreement(roomScene());
}

TEST_CASE("gather, shoot and exact agree on the bundled scenes") {
  const std::string dir = test::sourceDir() + "/scenes/";
  for (const char *name :
       {"furnace/furnace.obj", "parallel-plates/parallel-plates.obj", "shadow/shadow.obj",
        "light-leak/light-leak.obj", "cornell-box/cornell-box.json"})
    checkAgreement(dir + name);
}

TEST_CASE("gather, shoot and exact agree on a room lit by a sun, a sky and a luminaire") {
  // The window room (a closed box with a 1 m^2 opening, a coloured floor) under a sun and a
  // uniform sky, a point luminaire inside
  test::writeWindowRoom("exact_day_room", 0.6);
  const Scene scene = test::loadJson("exact_day", "exact_day_room", R"(,
    "materials": {"floor": {"reflectance": [0.7, 0.5, 0.3]}},
    "sun": {"direction": [0.3, 0.6, -1], "illuminance": 80000},
    "sky": {"type": "uniform", "zenith_luminance": 5000},
    "luminaires": [{"type": "point", "position": [3, 2.5, 3], "intensity": 2000}])");
  REQUIRE(!scene.luminaires.empty());
  checkAgreement(scene, testOptions(), 5e-3);
}

TEST_CASE("gather, shoot and exact agree on the daylit room (sun, clear sky, glass)") {
  const Scene scene = loadScene(test::sourceDir() + "/scenes/daylit-room/daylit-room.json");
  SolverOptions o = testOptions();
  o.eps = 1e-2;
  o.minArea = 1e-3;
  o.direct.skyRays = 16;
  checkAgreement(scene, o, 5e-3);
}

TEST_CASE("gather, shoot and exact agree on two rooms through a glass partition") {
  // The links through the pane carry its pass-through (Visibility::passThrough) to every solver
  // alike, and each balances: the sealed pair loses nothing
  const Scene scene = loadScene(glassRooms("exact_glass", 0.6, 0.5, 0.1, RGB(0.8, 0.7, 0.6)));
  checkAgreement(scene, testOptions(), 1e-4);
}

TEST_CASE("exact: the furnace closed form B = E / (1 - rho)") {
  test::ObjBuilder b;
  b.material("wall", V(0.9), V(1.0 / kPi));
  test::addClosedBox(b, "wall", 1.0, 2);
  Scene scene = loadScene(b.write("toolbox_furnace"));
  Solver s(scene, testOptions());
  s.solve();
  ExactSolver::solve(s, ExactOptions{});
  for (uint32_t id : s.hierarchy().leaves()) CHECK(test::relDiff(s.radiosity(id).g, 10.0) < 1e-9);
}

TEST_CASE("exact: the sparse path agrees with the dense one") {
  Scene scene = loadScene(roomScene());
  Solver a(scene, testOptions()), b(scene, testOptions());
  a.solve(), b.solve();
  ExactOptions sparse;
  sparse.denseMaxLeaves = 0;
  ExactStats st = ExactSolver::solve(b, sparse);
  CHECK_FALSE(st.dense);
  ExactSolver::solve(a, ExactOptions{});
  for (uint32_t id : a.hierarchy().leaves())
    CHECK(test::relDiff(luminance(a.radiosity(id)), luminance(b.radiosity(id))) < 1e-9);
}

TEST_CASE("exact: a too large system is refused with its size") {
  Scene scene = loadScene(roomScene());
  Solver s(scene, testOptions());
  s.solve();
  ExactOptions o;
  o.maxLeaves = 10;
  const std::string count = std::to_string(s.hierarchy().leafCount());
  try {
    ExactSolver::solve(s, o);
    FAIL("no error");
  } catch (const Error &e) {
    std::string m = e.what();
    CAPTURE(m);
    CHECK(m.find(count + " leaves") != std::string::npos);
    CHECK(m.find("bytes") != std::string::npos);
  }
  o = ExactOptions{};
  o.maxBytes = 1000;
  CHECK_THROWS_AS(ExactSolver::solve(s, o), Error);
}
