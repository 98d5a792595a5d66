// View importance: refinement weighed by what a camera sees (radiosity/importance.h), the views
// a saved solution records, and the CLI around them.
#include "cli_util.h"
#include "radiosity/solution_file.h"
#include "render/importance.h"
#include "scene/readers.h"
#include "test_util.h"

#include <doctest/doctest.h>

#include <fstream>

using namespace hrad;
using V = glm::dvec3;

namespace {

// A closed 2 m box room facing inward at x0, lit by a 0.4 m ceiling light.
void addRoom(test::ObjBuilder &b, double x0) {
  const double s = 2.0;
  b.rect("white", V(x0, 0, 0), V(0, 0, s), V(s, 0, 0));                 // floor, faces +y
  b.rect("white", V(x0, s, 0), V(s, 0, 0), V(0, 0, s));                 // ceiling, faces -y
  b.rect("red", V(x0, 0, 0), V(0, s, 0), V(0, 0, s));                   // x = x0, faces +x
  b.rect("white", V(x0 + s, 0, 0), V(0, 0, s), V(0, s, 0));             // faces -x
  b.rect("white", V(x0, 0, 0), V(s, 0, 0), V(0, s, 0));                 // z = 0, faces +z
  b.rect("white", V(x0, 0, s), V(0, s, 0), V(s, 0, 0));                 // z = s, faces -z
  b.rect("light", V(x0 + 0.8, 1.99, 0.8), V(0.4, 0, 0), V(0, 0, 0.4));  // faces -y
}

// Two closed rooms side by side: A at x in [0, 2], B at x in [3, 5].
std::string twoRooms() {
  test::ObjBuilder b;
  b.material("light", V(0.0), V(10.0));
  b.material("white", V(0.7));
  b.material("red", V(0.6, 0.1, 0.1));
  addRoom(b, 0.0);
  addRoom(b, 3.0);
  return b.write("importance_two_rooms");
}

// A camera in room A looking across it
Camera cameraInA() {
  Camera c;
  c.name = "a";
  c.eye = V(0.3, 1.0, 0.3);
  c.target = V(1.8, 0.7, 1.8);
  c.vfovDeg = 70.0;
  c.width = 64, c.height = 48;
  return c;
}

SolverOptions options() {
  SolverOptions o;
  o.eps = 2e-4;
  o.minArea = 1e-4;
  return o;
}

void refineFor(Solver &s, const Camera &c) {
  ViewImportance v;
  addViewImportance(s.scene(), s.visibility(), c, PinholeCamera(c, c.width, c.height), v);
  s.setViewImportance(std::move(v));
}

// Leaves of the patches whose centroid has x below (room A) and above (room B) 2.5
std::pair<size_t, size_t> leavesPerRoom(const Solver &s) {
  size_t a = 0, b = 0;
  for (uint32_t id : s.hierarchy().leaves())
    (s.hierarchy()[s.hierarchy()[id].patch].centroid.x < 2.5 ? a : b) += 1;
  return {a, b};
}

}  // namespace

TEST_CASE("importance: the seen room refines, the unseen one stays at its root patches") {
  const Scene scene = loadScene(twoRooms());
  Solver viewIndependent(scene, options());
  viewIndependent.solve();
  Solver seen(scene, options());
  refineFor(seen, cameraInA());
  seen.solve();

  const auto [aVI, bVI] = leavesPerRoom(viewIndependent);
  const auto [aSeen, bSeen] = leavesPerRoom(seen);
  MESSAGE("leaves in rooms A and B: view-independent " << aVI << ", " << bVI << "; for the view "
                                                       << aSeen << ", " << bSeen);
  // Room B (7 patches and its lamp's black back) is seen along no link: its patches are not split
  CHECK(bSeen == 8);
  CHECK(bVI > 20 * 8);
  // Room A is refined about as much as without importance (the view sees most of it, the
  // walls near the camera more finely)
  CHECK(aSeen > aVI / 2);
  // The importance of B is zero and that of the surfaces the camera sees about 1 and more
  const std::vector<float> &y = seen.state().importance;
  REQUIRE(y.size() == seen.hierarchy().size());
  double seenArea = 0.0, seenSum = 0.0;
  for (uint32_t id : seen.hierarchy().leaves()) {
    const Element &e = seen.hierarchy()[id];
    if (seen.hierarchy()[e.patch].centroid.x > 2.5) {
      CHECK(y[id] == 0.0f);
    } else if (y[id] > 0.0f) {
      seenArea += e.area, seenSum += e.area * y[id];
    }
  }
  CHECK(seenSum / seenArea > 0.5);
  // Both rooms still get their light: the closed rooms absorb what they emit, B's too (its
  // lamp's black back included), within 1% in both solves
  for (const Solver *s : {&seen, &viewIndependent})
    CHECK(test::relDiff(luminance(s->energy().absorbed), luminance(s->energy().emitted)) < 0.01);
  CHECK(seen.state().views.size() == 1);
  CHECK(viewIndependent.state().views.empty());
  CHECK(viewIndependent.state().importance.empty());
}

TEST_CASE("importance: a scaled scene gives the same mesh for the same view") {
  test::ObjBuilder b1, b2;
  for (test::ObjBuilder *b : {&b1, &b2}) {
    b->material("light", V(0.0), V(10.0));
    b->material("white", V(0.7));
    b->material("red", V(0.6, 0.1, 0.1));
  }
  b2.setScale(1000.0);
  addRoom(b1, 0.0), addRoom(b1, 3.0);
  addRoom(b2, 0.0), addRoom(b2, 3.0);
  const Scene s1 = loadScene(b1.write("importance_unit")), s2 = loadScene(b2.write("importance_k"));
  Camera c2 = cameraInA();
  c2.eye *= 1000.0, c2.target *= 1000.0;
  Solver a(s1, options()), b(s2, options());
  refineFor(a, cameraInA());
  refineFor(b, c2);
  a.solve();
  b.solve();
  CHECK(a.hierarchy().size() == b.hierarchy().size());
  CHECK(a.links().size() == b.links().size());
}

TEST_CASE("importance: the views a solution was refined for round-trip through the file") {
  const Scene scene = loadScene(twoRooms());
  Solver s(scene, options());
  Camera c = cameraInA();
  c.up = V(0.1, 1.0, 0.0);
  refineFor(s, c);
  s.solve();
  const std::string path = (test::tempDir() / "importance_views.hrad").string();
  saveSolution(s, path);
  LoadedSolution loaded = loadSolution(path);
  const std::vector<Camera> &views = loaded.solver->state().views;
  REQUIRE(views.size() == 1);
  CHECK(views[0].name == "a");
  CHECK(views[0].eye == c.eye);
  CHECK(views[0].target == c.target);
  CHECK(views[0].up == c.up);
  CHECK(views[0].vfovDeg == c.vfovDeg);
  CHECK(views[0].width == 64);
  CHECK(views[0].height == 48);
  CHECK(sameView(views[0], c));
  Camera other = c;
  other.target.x += 0.01;
  CHECK_FALSE(sameView(views[0], other));
  other = c;
  other.width = 128, other.height = 96;  // the same view at another size
  CHECK(sameView(views[0], other));
  // And the radiosities are those of the solve
  for (uint32_t id = 0; id < s.hierarchy().size(); ++id)
    REQUIRE(loaded.solver->radiosity(id) == s.radiosity(id));

  // A view-independent solution records none
  Solver vi(scene, options());
  vi.solve();
  saveSolution(vi, path);
  CHECK(loadSolution(path).solver->state().views.empty());
}

TEST_CASE("importance: rendering a saved solution from another view warns") {
  const std::string obj = twoRooms();
  const std::string json = test::writeFile("importance_two_rooms.json", R"({
    "hrad_scene": 1,
    "geometry": [{"file": "importance_two_rooms.obj"}],
    "cameras": {
      "a": {"eye": [0.3, 1.0, 0.3], "target": [1.8, 0.7, 1.8], "fov": 70, "width": 32, "height": 24},
      "b": {"eye": [3.3, 1.0, 0.3], "target": [4.8, 0.7, 1.8], "fov": 70, "width": 32, "height": 24}
    },
    "solver": {"eps": 2e-4, "min_area": 1e-4}
  })");
  const std::string dir = test::tempDir().string();
  const std::string sol = dir + "/importance_a.hrad";
  test::Run solve = test::runHrad("solve " + json + " --camera a --save " + sol);
  REQUIRE(solve.exitCode == 0);
  CHECK(solve.output.find("refining for what 'a'") != std::string::npos);
  const std::string png = dir + "/importance_view.png";
  test::Run same = test::runHrad("render " + sol + " -q --camera a --mode flat -o " + png);
  CHECK(same.exitCode == 0);
  CHECK(same.output.find("was refined for") == std::string::npos);
  test::Run other = test::runHrad("render " + sol + " -q --camera b --mode flat -o " + png);
  CHECK(other.exitCode == 0);
  CHECK(other.output.find(sol + " was refined for what 'a'") != std::string::npos);
  CHECK(other.output.find("not for the view 'b'") != std::string::npos);
  // A camera the scene lacks is an error naming those it has
  test::Run missing = test::runHrad("solve " + json + " -q --camera c");
  CHECK(missing.exitCode != 0);
  CHECK(missing.output.find("no camera named 'c' in the scene (cameras: a, b)") !=
        std::string::npos);

  // render refines for its camera unless --view-independent, which solves as hrad solve does
  const std::string stats = dir + "/importance_stats.json";
  auto elements = [&](const std::string &args) {
    test::Run r = test::runHrad(args + " --stats " + stats);
    REQUIRE(r.exitCode == 0);
    std::ifstream in(stats);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = text.find("\"elements\":");
    REQUIRE(at != std::string::npos);
    return std::stol(text.substr(at + 11));
  };
  const long solved = elements("solve " + json + " -q");
  const long independent =
      elements("render " + json + " -q --camera a --mode flat --view-independent -o " + png);
  const long forView = elements("render " + json + " -q --camera a --mode flat -o " + png);
  CHECK(independent == solved);
  CHECK(forView < solved);
}
