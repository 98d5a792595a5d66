// Light groups of luminaires, the sun and the sky: a mix equals a fresh solve of the scaled
// lights on the same links, a daylit solution survives the solution file (its image too), and
// hrad relight names the groups a file has.
#include <doctest/doctest.h>

#include "cli_util.h"
#include "direct_fixtures.h"
#include "radiosity/exact.h"
#include "radiosity/light_groups.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "render/render.h"
#include "solver_compare.h"
#include "solver_fixtures.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace fs = std::filesystem;
using namespace hrad;
using namespace hrad::test;

namespace {

const RGB kPanel(2.0, 1.5, 1.0);

// An open room: a floor, two walls, an occluder and an emitting panel on the red wall
void writeRoom(const std::string &name) {
  ObjBuilder b;
  b.material("panel", V(0.0), kPanel);
  b.material("white", V(0.7));
  b.material("red", V(0.6, 0.1, 0.1));
  b.material("green", V(0.1, 0.5, 0.1));
  b.rect("white", V(-2, 0, -2), V(0, 0, 4), V(4, 0, 0));           // floor, faces +y
  b.rect("panel", V(-1.9, 0.2, 1.0), V(0, 0.5, 0), V(0, 0, 0.5));  // faces +x
  b.rect("white", V(-0.5, 1, -0.5), V(1, 0, 0), V(0, 0, 1));       // occluder, faces -y
  b.rect("red", V(-2, 0, -2), V(0, 2, 0), V(0, 0, 4));             // x = -2, faces +x
  b.rect("green", V(2, 0, -2), V(0, 0, 4), V(0, 2, 0));            // x = 2, faces -x
  b.write(name);
}

// The room with a point luminaire of `intensity` cd above the occluder's corner
Scene roomWithLuminaire(const std::string &name, double intensity) {
  return loadJson(
      name, "dg_room",
      R"(, "luminaires": [{"type": "point", "position": [0.8, 1.8, 0.6], "intensity": )" +
          std::to_string(intensity) + "}]");
}

using test::leafIrradiances;
using test::worstRelative;

// A solver on `scene` over the links, mesh and state of `s` (without its groups), its direct
// light drawn again for that scene's lights
std::unique_ptr<Solver> sameLinks(const Solver &s, const Scene &scene) {
  SolverState state = s.state();
  state.groups.clear();
  auto out = std::make_unique<Solver>(scene, s.options(), s.hierarchy().elements(),
                                      s.hierarchy().regions(), std::move(state));
  return out;
}

void checkEnergy(const EnergyBalance &a, const EnergyBalance &b) {
  for (int c = 0; c < 3; ++c) {
    CHECK(std::abs(a.emitted[c] - b.emitted[c]) <= 1e-9 * b.emitted[c]);
    CHECK(std::abs(a.absorbed[c] - b.absorbed[c]) <= 1e-9 * b.absorbed[c]);
    CHECK(std::abs(a.escaped[c] - b.escaped[c]) <= 1e-9 * b.escaped[c]);
  }
}

SolverOptions daylitOptions() {
  SolverOptions o;
  o.eps = 0.02;
  o.minArea = 1e-3;
  o.visibilitySamples = 2;
  o.tolerance = 1e-13;  // both sides iterated to round-off
  o.direct.skyRays = 16;
  // (Cluster links weigh their visibility by the source's radiosities, so on them a mix of
  // unequal weights agrees with a fresh iteration to their re-weighing, not to round-off)
  o.clusters = false;
  return o;
}

// scenes/daylit-room with the sun's and the sky's illuminance scaled by `k`
std::string daylitRoom(const std::string &name, double k) {
  const fs::path obj =
      fs::absolute(fs::path(HRAD_SOURCE_DIR) / "scenes/daylit-room/daylit-room.obj");
  char text[1200];
  std::snprintf(text, sizeof text, R"({
  "hrad_scene": 1,
  "geometry": [{"file": "%s"}],
  "materials": {"glass": {"reflectance": 0.08, "transmittance": 0.78}},
  "site": {"up": [0, 1, 0], "north": [0, 0, -1], "ground_reflectance": 0.2},
  "sun": {"date": "2025-03-21", "time": "10:00", "timezone": 1,
          "latitude": 48.85, "longitude": 2.35, "illuminance": %.17g},
  "sky": {"type": "clear", "horizontal_illuminance": %.17g},
  "cameras": {"inside": {"eye": [4.6, 1.5, 0.3], "target": [2.3, 1.0, 4.0], "fov": 62,
                         "width": 48, "height": 32}}
})",
                obj.string().c_str(), 80000.0 * k, 15000.0 * k);
  return writeFile(name + ".json", text);
}

}  // namespace

TEST_CASE("direct groups: every luminaire, the sun and the sky are groups; JSON names them") {
  writeRoom("dg_room");
  const Scene scene = loadJson("dg_names", "dg_room", R"(,
    "luminaires": [{"type": "point", "position": [0, 1.8, 0], "intensity": 10},
                   {"type": "point", "position": [1, 1.8, 0], "intensity": 10},
                   {"type": "point", "position": [-1, 1.8, 0], "intensity": 10}],
    "sun": {"direction": [0.3, 1, 0.2], "illuminance": 1000},
    "sky": {"type": "uniform", "zenith_luminance": 1000},
    "light_groups": {"desk": ["luminaire 3", "panel"]})");
  REQUIRE(scene.lightGroups.size() == 5);
  CHECK(scene.lightGroups[0].name == "desk");
  CHECK(scene.lightGroups[0].luminaires == std::vector<uint32_t>{2});
  CHECK(scene.lightGroups[0].materials.size() == 1);
  CHECK(scene.lightGroups[1].name == "luminaire 1");
  CHECK(scene.lightGroups[2].name == "luminaire 2");
  CHECK(scene.lightGroups[3].name == "sun");
  CHECK(scene.lightGroups[3].sun);
  CHECK(scene.lightGroups[4].name == "sky");
  CHECK(scene.lightGroups[4].sky);
  auto refused = [&](const std::string &groups, const std::string &message) {
    try {
      loadJson("dg_refused", "dg_room",
               R"(, "luminaires": [{"type": "point", "position": [0, 1.8, 0], "intensity": 10}],
                  "light_groups": )" +
                   groups);
      FAIL("accepted " << groups);
    } catch (const Error &e) {
      CHECK_MESSAGE(std::string(e.what()).find(message) != std::string::npos, e.what());
    }
  };
  refused(R"({"a": ["luminaire 2"]})", "no luminaire, sun or sky of that name");
  refused(R"({"a": ["luminaire 2"]})", "luminaires, sun and sky: 'luminaire 1'");
  refused(R"({"a": ["sun"]})", "no material 'sun'");
  refused(R"({"a": ["luminaire 1"], "b": ["luminaire 1"]})", "already in group 'a'");
  refused(R"({"luminaire 1": ["panel"]})", "luminaire 1 is in no light group");
}

TEST_CASE("direct groups: a luminaire and a panel mixed equal a fresh solve on the same links") {
  writeRoom("dg_room");
  const Scene scene = roomWithLuminaire("dg_mix", 40.0);
  SolverOptions o = testOptions();
  o.tolerance = 1e-13;
  Solver s(scene, o);
  s.solve();
  const std::vector<RGB> solved = radiosities(s);
  solveLightGroups(s);
  const std::vector<GroupSolution> groups = s.state().groups;
  REQUIRE(groups.size() == 2);
  CHECK(groups[0].name == "panel");
  CHECK(groups[1].name == "luminaire 1");
  CHECK(groups[1].luminaires == std::vector<uint32_t>{0});
  CHECK(radiosities(s) == solved);
  const double scale = meanLeafLuminance(s);
  // The groups' direct light adds up to the solve's
  std::vector<RGB> direct, solvedDirect;
  for (uint32_t id : s.hierarchy().leaves()) {
    direct.push_back(groups[0].Hdirect[id] + groups[1].Hdirect[id]);
    solvedDirect.push_back(s.state().Hdirect[id]);
    CHECK(groups[0].Hdirect[id] == RGB(0.0));  // the panel's group has none
  }
  CHECK(worstRelative(direct, solvedDirect, scale) < 1e-12);
  std::vector<RGB> all;
  combineRadiosity(groups, GroupWeights(2, RGB(1.0)), all);
  CHECK(worstRelative(all, solved, scale) < 1e-9);

  // The panel coloured, the luminaire at 2.5 times its intensity: the fresh solve's luminaire
  // is 2.5 times as strong in its scene file, its direct light drawn again on the same links
  const GroupWeights w = {RGB(0.3, 1.0, 2.0), RGB(2.5)};
  setGroupWeights(s, w);
  const Scene brighter = roomWithLuminaire("dg_mix_bright", 100.0);
  auto fresh = sameLinks(s, brighter);
  fresh->setMaterialEmission(materialId(brighter, "panel"), w[0] * kPanel);
  fresh->recomputeDirect();
  fresh->iterateOnly();
  const double worst = worstRelative(radiosities(s), radiosities(*fresh), scale);
  MESSAGE("luminaire and panel: mix vs fresh solve, worst relative difference " << worst);
  CHECK(worst < 1e-9);
  CHECK(worstRelative(leafIrradiances(s), leafIrradiances(*fresh), scale) < 1e-9);
  checkEnergy(s.energy(), fresh->energy());
  // The luminaire off: the panel's light alone
  setGroupWeights(s, {RGB(1.0), RGB(0.0)});
  std::vector<RGB> panel;
  combineRadiosity(groups, {RGB(1.0), RGB(0.0)}, panel);
  CHECK(radiosities(s) == panel);
  CHECK(s.directLight().luminairePower() == RGB(0.0));
}

TEST_CASE("direct groups: the daylit room's sun and sky mixed equal a fresh solve") {
  const Scene scene = loadScene(daylitRoom("dg_daylit", 1.0));
  REQUIRE(scene.lightGroups.size() == 2);
  CHECK(scene.lightGroups[0].name == "sun");
  CHECK(scene.lightGroups[1].name == "sky");
  const SolverOptions o = daylitOptions();
  Solver s(scene, o);
  s.solve();
  solveLightGroups(s);
  REQUIRE(s.state().groups.size() == 2);
  const double scale = meanLeafLuminance(s);

  // Both at 0.6: the scene whose sun and sky are 0.6 times as bright (its ground too)
  setGroupWeights(s, GroupWeights(2, RGB(0.6)));
  const Scene dimmer = loadScene(daylitRoom("dg_daylit_dim", 0.6));
  auto fresh = sameLinks(s, dimmer);
  fresh->recomputeDirect();
  fresh->iterateOnly();
  double worst = worstRelative(radiosities(s), radiosities(*fresh), scale);
  MESSAGE("daylit room at 0.6: mix vs fresh solve, worst relative difference " << worst);
  CHECK(worst < 1e-9);
  checkEnergy(s.energy(), fresh->energy());

  // Apart: the sun halved, the sky coloured (the ground goes with the sky)
  const GroupWeights w = {RGB(0.5), RGB(1.7, 1.0, 0.4)};
  setGroupWeights(s, w);
  auto apart = sameLinks(s, scene);
  SourceWeights sw;
  sw.luminaires = {};
  sw.sun = w[0], sw.sky = w[1];
  apart->setSourceWeights(sw);
  apart->recomputeDirect();
  apart->iterateOnly();
  worst = worstRelative(radiosities(s), radiosities(*apart), scale);
  MESSAGE("daylit room, sun and sky apart: worst relative difference " << worst);
  CHECK(worst < 1e-9);
  CHECK(worstRelative(leafIrradiances(s), leafIrradiances(*apart), scale) < 1e-9);
  checkEnergy(s.energy(), apart->energy());
}

TEST_CASE("direct groups: the groups of an exact and of a shot daylit solution add up to it") {
  const Scene scene = loadScene(daylitRoom("dg_solvers", 1.0));
  const SolverOptions o = daylitOptions();
  {
    // Each group solved exactly too (as hrad solve --solver exact --save does)
    Solver s(scene, o);
    s.solve();
    ExactSolver::solve(s, ExactOptions{});
    const std::vector<RGB> exact = radiosities(s);
    solveLightGroups(s, [](Solver &g) { ExactSolver::solve(g, ExactOptions{}); });
    REQUIRE(s.state().groups.size() == 2);
    CHECK(radiosities(s) == exact);
    std::vector<RGB> all;
    combineRadiosity(s.state().groups, GroupWeights(2, RGB(1.0)), all);
    const double worst = worstRelative(all, exact, meanLeafLuminance(s));
    MESSAGE("daylit room, exact: the groups' sum vs the solution, worst relative " << worst);
    CHECK(worst < 1e-9);
    // Every group's energy report balances, and they add up to the solution's
    RGB emitted(0.0), absorbed(0.0), escaped(0.0);
    for (const GroupSolution &g : s.state().groups) {
      emitted += g.energy.emitted, absorbed += g.energy.absorbed, escaped += g.energy.escaped;
      CHECK(g.energy.unconverged == RGB(0.0));
    }
    for (int c = 0; c < 3; ++c) {
      CHECK(std::abs(emitted[c] - s.energy().emitted[c]) < 1e-9 * s.energy().emitted[c]);
      CHECK(std::abs(absorbed[c] - s.energy().absorbed[c]) < 1e-9 * s.energy().absorbed[c]);
      CHECK(std::abs(escaped[c] - s.energy().escaped[c]) < 1e-9 * s.energy().escaped[c]);
    }
  }
  {
    // Shooting: the groups are iterated on the shooter's links, to the shooting's tolerance
    Solver s(scene, o);
    ShootOptions so;
    so.tolerance = 1e-7;
    REQUIRE(ShootingSolver::solve(s, so).converged);
    const std::vector<RGB> shot = radiosities(s);
    solveLightGroups(s);
    std::vector<RGB> all;
    combineRadiosity(s.state().groups, GroupWeights(2, RGB(1.0)), all);
    const double mean = meanLeafLuminance(s);
    double worst = 0.0;
    for (uint32_t id : s.hierarchy().leaves())
      worst = std::max(worst, std::abs(luminance(all[id]) - luminance(shot[id])));
    MESSAGE("daylit room, shoot: the groups' sum vs the solution, worst " << worst / mean
                                                                          << " of the mean");
    CHECK(worst < 1e-3 * mean);
  }
}

TEST_CASE("direct groups: a saved daylit solution renders as the solved one, mixed or not") {
  const Scene scene = loadScene(daylitRoom("dg_render", 1.0));
  SolverOptions o = daylitOptions();
  o.tolerance = 1e-6;
  Solver s(scene, o);
  s.solve();
  solveLightGroups(s);
  const std::string path = tempPath("dg_render.hrad");
  saveSolution(s, path);
  auto loaded = loadSolution(path, scene);
  CHECK(radiosities(*loaded) == radiosities(s));
  CHECK(loaded->state().Hdirect == s.state().Hdirect);
  CHECK(loaded->state().groups.size() == 2);
  CHECK(loaded->state().directLuminance == s.state().directLuminance);
  const PinholeCamera camera(scene.cameras.at(0));
  for (RenderMode mode : {RenderMode::Smooth, RenderMode::Gather}) {
    CAPTURE(renderModeName(mode));
    RenderOptions ro;
    ro.mode = mode, ro.progress = false, ro.spp = 2, ro.gatherRays = 8, ro.shadowRays = 4;
    auto again = loadSolution(path, scene);
    const Image solved = Renderer(s, ro).render(camera);
    CHECK(Renderer(*again, ro).render(camera).rgb == solved.rgb);
    // A mix at half of every group is half the mix at 1 (the renderer's own sun and sky too)
    setGroupWeights(*again, GroupWeights(2, RGB(1.0)));
    const Image whole = Renderer(*again, ro).render(camera);
    setGroupWeights(*again, GroupWeights(2, RGB(0.5)));
    const Image half = Renderer(*again, ro).render(camera);
    bool halved = true;
    for (size_t i = 0; i < half.rgb.size(); ++i)
      halved = halved && half.rgb[i] == 0.5f * whole.rgb[i];
    CHECK(halved);
    // The mix saved without the scene (hrad relight) renders as the mix in memory
    auto contents = readSolution(path);
    const GroupWeights w = {RGB(0.0), RGB(2.0, 1.0, 1.0)};
    combineLightGroups(contents->elements, w, contents->state);
    writeSolution(*contents, tempPath("dg_render_mixed.hrad"));
    auto mixed = loadSolution(tempPath("dg_render_mixed.hrad"), scene);
    setGroupWeights(*again, w);
    CHECK(radiosities(*mixed) == radiosities(*again));
    CHECK(Renderer(*mixed, ro).render(camera).rgb == Renderer(*again, ro).render(camera).rgb);
    // The sun off: no sunlight in the image where it was
    CHECK(Renderer(*mixed, ro).render(camera).rgb != whole.rgb);
  }
  // Version 8 could not hold the direct light: a daylit scene refuses it
  writeBytes(tempPath("dg_render_v8.hrad"), SolutionFile::encode(s, 8));
  CHECK_THROWS_WITH_AS(loadSolution(tempPath("dg_render_v8.hrad"), scene),
                       doctest::Contains("holds no light of them"), Error);
}

TEST_CASE("hrad relight: a daylit solution's groups, and the groups it lacks named") {
  const std::string json = daylitRoom("dg_cli", 1.0);
  const std::string sol = tempPath("dg_cli.hrad"), png = tempPath("dg_cli.png");
  REQUIRE(runHrad("solve " + json + " -q --quality draft --save " + sol).exitCode == 0);
  Run mix = runHrad("relight " + sol + " --emission sun=0.5 --emission sky=1,1,2");
  CHECK(mix.exitCode == 0);
  CHECK(mix.output.find("relit by mixing 2 light groups") != std::string::npos);
  Run unknown = runHrad("relight " + sol + " -q --emission moon=2");
  CHECK(unknown.exitCode == 2);
  CHECK(unknown.output.find("no light group or material 'moon'") != std::string::npos);
  CHECK(unknown.output.find("light groups of the solution: sun, sky") != std::string::npos);
  Run render = runHrad("render " + sol + " -q -o " + png + " --spp 1");
  CHECK(render.exitCode == 0);
  CHECK(fs::exists(png));
  // Shooting and the exact solve take the sun and the sky too, and save their groups
  for (const char *solver : {"shoot", "exact"}) {
    CAPTURE(solver);
    const std::string saved = tempPath(std::string("dg_cli_") + solver + ".hrad");
    Run run =
        runHrad("solve " + json + " -q --quality draft --solver " + solver + " --save " + saved);
    CHECK_MESSAGE(run.exitCode == 0, run.output);
    Run relit = runHrad("relight " + saved + " --emission sun=0.5");
    CHECK(relit.exitCode == 0);
    CHECK(relit.output.find("relit by mixing 2 light groups") != std::string::npos);
  }
}
