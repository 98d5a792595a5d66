// Cancelling a solve while it links (SolverOptions::cancel, what Ctrl-C sets): the initial
// linking of a large scene stops within a second with Interrupted, whether it is grouping patches
// for cluster links, drawing their visibility or estimating a round of element links. Runs alone
// (RUN_SERIAL in tests/CMakeLists.txt): it times how fast the flag is answered.
#include <doctest/doctest.h>

#include "core/cancel.h"
#include "radiosity/solver.h"
#include "scene/readers.h"
#include "test_util.h"

#include <atomic>
#include <chrono>
#include <thread>

using namespace hrad;
using V = glm::dvec3;

namespace {

// A closed unit room of n x n quads per face under a small light
std::string room(const std::string &name, int n) {
  test::ObjBuilder b;
  b.material("white", V(0.7));
  b.material("light", V(0.0), V(10.0));
  b.rect("light", V(0.4, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));
  test::addClosedBox(b, "white", 1.0, n);
  return b.write(name);
}

double secondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

TEST_CASE("solver: cancellation during the initial linking throws Interrupted within a second") {
  struct Case {
    const char *what;
    int n;
    bool clusters;
  };
  // 3457 patches on cluster links (seconds of grouping and visibility draws), and 865 patches
  // linked pairwise (a first round of 750 000 estimates)
  for (const Case &c : {Case{"clusters", 24, true}, Case{"pairwise", 12, false}}) {
    CAPTURE(c.what);
    Scene scene = loadScene(room(std::string("cancel_room_") + c.what, c.n));
    SolverOptions o;
    o.clusters = c.clusters;
    std::atomic<bool> cancel{true};
    o.cancel = &cancel;
    {  // Set before the solve: nothing is estimated
      Solver s(scene, o);
      CHECK_THROWS_AS(s.solve(), Interrupted);
      CHECK(s.stats().linkEstimates == 0);
      CHECK(s.stats().clusterVisibilityDraws == 0);
    }
    // Set from another thread once the linking is under way
    cancel = false;
    Solver s(scene, o);
    std::chrono::steady_clock::time_point set;
    std::thread interrupt([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      set = std::chrono::steady_clock::now();
      cancel = true;
    });
    bool interrupted = false;
    double answer = 0.0;
    try {
      s.solve();
    } catch (const Interrupted &) {
      answer = secondsSince(set);
      interrupted = true;
    }
    interrupt.join();
    CHECK(interrupted);
    CHECK(answer < 1.0);
    CHECK(s.stats().iterations == 0);
  }
}
