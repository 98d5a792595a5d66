// Light groups: a mix of the groups' solutions is the solution of the mixed emission on the same
// links, agrees with a fresh refined solve within its eps, survives the solution file, and the
// scene file's "light_groups" are resolved and checked.
#include <doctest/doctest.h>

#include "cli_util.h"
#include "radiosity/light_groups.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "solver_compare.h"
#include "solver_fixtures.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

using namespace hrad;
using namespace hrad::test;

namespace {

const RGB kLight(10.0, 8.0, 6.0), kLamp(3.0, 4.0, 5.0), kPanel(2.0);

// An open room lit by three emitting materials: a ceiling light, a lamp on the green wall and a
// panel on the red wall
void roomGeometry(ObjBuilder &b, const RGB &light, const RGB &lamp, const RGB &panel) {
  b.material("light", V(0.0), light);
  b.material("lamp2", V(0.0), lamp);
  b.material("panel", V(0.0), panel);
  b.material("white", V(0.7));
  b.material("red", V(0.6, 0.1, 0.1));
  b.material("green", V(0.1, 0.5, 0.1));
  b.rect("white", V(-2, 0, -2), V(0, 0, 4), V(4, 0, 0));           // floor, faces +y
  b.rect("light", V(-0.4, 2, -0.4), V(0.8, 0, 0), V(0, 0, 0.8));   // faces -y
  b.rect("lamp2", V(1.5, 1, -0.3), V(0, 0, 0.6), V(0, 0.6, 0));    // faces -x
  b.rect("panel", V(-1.9, 0.2, 1.0), V(0, 0.5, 0), V(0, 0, 0.5));  // faces +x
  b.rect("white", V(-0.5, 1, -0.5), V(1, 0, 0), V(0, 0, 1));       // occluder, faces -y
  b.rect("red", V(-2, 0, -2), V(0, 2, 0), V(0, 0, 4));             // x = -2, faces +x
  b.rect("green", V(2, 0, -2), V(0, 0, 4), V(0, 2, 0));            // x = 2, faces -x
}

std::string groupRoom(const std::string &name, const RGB &light = kLight, const RGB &lamp = kLamp,
                      const RGB &panel = kPanel) {
  ObjBuilder b;
  roomGeometry(b, light, lamp, panel);
  return b.write(name);
}

using test::leafIrradiances;
using test::worstRelative;

}  // namespace

TEST_CASE("light groups: every emitting material is a group of its own by default") {
  Scene scene = loadScene(groupRoom("lg_default"));
  REQUIRE(scene.lightGroups.size() == 3);
  CHECK(scene.lightGroups[0].name == "light");
  CHECK(scene.lightGroups[1].name == "lamp2");
  CHECK(scene.lightGroups[2].name == "panel");
  for (const LightGroup &g : scene.lightGroups) {
    REQUIRE(g.materials.size() == 1);
    CHECK(scene.materials[g.materials[0]].name == g.name);
  }
}

TEST_CASE("light groups: a mix equals a fresh solve of the mixed emission on the same links") {
  Scene scene = loadScene(groupRoom("lg_mix"));
  SolverOptions o = testOptions();
  o.tolerance = 1e-13;  // both sides iterated to round-off
  Solver s(scene, o);
  s.solve();
  const std::vector<RGB> solved = radiosities(s);
  solveLightGroups(s);
  const std::vector<GroupSolution> groups = s.state().groups;
  REQUIRE(groups.size() == 3);
  CHECK(radiosities(s) == solved);  // the solver's own solution is left as it was
  const double scale = meanLeafLuminance(s);

  // Weights 1: the solve itself
  std::vector<RGB> all;
  combineRadiosity(groups, GroupWeights(3, RGB(1.0)), all);
  CHECK(worstRelative(all, solved, scale) < 1e-9);

  // Dimmed, coloured and switched off
  const GroupWeights w = {RGB(0.3), RGB(2.0, 1.0, 0.5), RGB(0.0)};
  std::vector<RGB> mixed;
  combineRadiosity(groups, w, mixed);
  setGroupWeights(s, w);
  CHECK(radiosities(s) == mixed);
  const std::vector<RGB> mixedH = leafIrradiances(s);
  const EnergyBalance mixedEnergy = s.energy();

  Solver fresh(scene, o);
  fresh.solve();
  fresh.setMaterialEmission(materialId(scene, "light"), w[0] * kLight);
  fresh.setMaterialEmission(materialId(scene, "lamp2"), w[1] * kLamp);
  fresh.setMaterialEmission(materialId(scene, "panel"), w[2] * kPanel);
  fresh.iterateOnly();
  const double worst = worstRelative(mixed, radiosities(fresh), scale);
  MESSAGE("mix vs fresh solve on the same links: worst relative difference " << worst);
  CHECK(worst < 1e-9);
  CHECK(worstRelative(mixedH, leafIrradiances(fresh), scale) < 1e-9);
  for (int c = 0; c < 3; ++c) {
    CHECK(std::abs(mixedEnergy.emitted[c] - fresh.energy().emitted[c]) <=
          1e-9 * fresh.energy().emitted[c]);
    CHECK(std::abs(mixedEnergy.absorbed[c] - fresh.energy().absorbed[c]) <=
          1e-9 * fresh.energy().absorbed[c]);
  }
  for (uint32_t id = 0; id < s.hierarchy().size(); ++id)
    CHECK(std::abs(s.radiositySpread(id) - fresh.radiositySpread(id)) <=
          1e-9 * std::max(fresh.radiositySpread(id), 1e-6 * scale));

  // Weights that do not fit are refused
  CHECK_THROWS_AS(combineRadiosity(groups, GroupWeights(2, RGB(1.0)), mixed), Error);
  CHECK_THROWS_AS(combineRadiosity(groups, {RGB(1.0), RGB(-1.0), RGB(1.0)}, mixed), Error);
}

TEST_CASE("light groups: on cluster links too, a mix equals a fresh iteration on the same links") {
  // A closed room of 6 x 6 quads a face, two lamps of their own materials under its ceiling and
  // on a wall: enough patches for cluster links. A cluster link's visibility, drawn by its
  // source's radiosities when the links are made, belongs to the links: a mix of unequal
  // weights is the solution of the mixed emission on them, to round-off. (It was 1.7e-5 off
  // while the iteration stopped on the total power alone: a closed room keeps its total while
  // light still moves between its surfaces)
  ObjBuilder b;
  b.material("white", V(0.7));
  b.material("lampA", V(0.0), V(5.0));
  b.material("lampB", V(0.0), V(2.0, 3.0, 4.0));
  addClosedBox(b, "white", 1.0, 6);
  b.rect("lampA", V(0.4, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));  // faces -y
  b.rect("lampB", V(0.98, 0.3, 0.3), V(0, 0, 0.2), V(0, 0.2, 0));  // faces -x
  Scene scene = loadScene(b.write("lg_clusters"));
  SolverOptions o = testOptions();
  o.tolerance = 1e-13;
  Solver s(scene, o);
  s.solve();
  REQUIRE(!s.clusterLinks().empty());
  solveLightGroups(s);
  const std::vector<GroupSolution> groups = s.state().groups;
  REQUIRE(groups.size() == 2);
  // The groups add up to the solve (they would even short of their fixed points: each sweep is
  // linear, and their starts add up to the solution)
  std::vector<RGB> all;
  combineRadiosity(groups, GroupWeights(2, RGB(1.0)), all);
  CHECK(worstRelative(all, radiosities(s), meanLeafLuminance(s)) < 1e-9);
  const GroupWeights w = {RGB(0.2), RGB(3.0, 1.0, 0.5)};
  std::vector<RGB> mixed;
  combineRadiosity(groups, w, mixed);
  Solver fresh(scene, o);
  fresh.solve();
  REQUIRE(fresh.clusterLinks().size() == s.clusterLinks().size());
  fresh.setMaterialEmission(materialId(scene, "lampA"), w[0] * RGB(5.0));
  fresh.setMaterialEmission(materialId(scene, "lampB"), w[1] * RGB(2.0, 3.0, 4.0));
  fresh.iterateOnly();
  const double worst = worstRelative(mixed, radiosities(fresh), meanLeafLuminance(fresh));
  MESSAGE(s.clusterLinks().size() << " cluster links; mix vs fresh iteration: " << worst);
  CHECK(worst < 1e-9);
}

TEST_CASE("light groups: a mix agrees with a fresh solve refined for its emission within eps") {
  const GroupWeights w = {RGB(0.5), RGB(1.5, 1.0, 0.7), RGB(2.0)};
  Scene scene = loadScene(groupRoom("lg_refined"));
  const SolverOptions o = testOptions();
  Solver s(scene, o);
  s.solve();
  solveLightGroups(s);
  setGroupWeights(s, w);
  Scene mixedScene =
      loadScene(groupRoom("lg_refined_mixed", w[0] * kLight, w[1] * kLamp, w[2] * kPanel));
  Solver fresh(mixedScene, o);
  fresh.solve();
  // Per patch (root radiosity: the area average of its leaves) and in all, against the patch's
  // own light scale: the oracle bounds each link's error by eps times the emitted power
  const double emitted = luminance(fresh.energy().emitted);
  double worst = 0.0;
  for (uint32_t p = 0; p < s.hierarchy().patchCount(); ++p) {
    const double area = s.hierarchy()[p].area;
    worst =
        std::max(worst, area * std::abs(luminance(s.radiosity(p) - fresh.radiosity(p))) / emitted);
  }
  MESSAGE("mix vs refined solve: worst patch power difference " << worst << " of the emitted");
  CHECK(worst < o.eps);
  CHECK(std::abs(luminance(s.energy().absorbed - fresh.energy().absorbed)) < o.eps * emitted);
}

TEST_CASE("light groups: the solution file keeps them, older files load without them") {
  Scene scene = loadScene(groupRoom("lg_file"));
  Solver s(scene, testOptions());
  s.solve();
  solveLightGroups(s);
  const std::string path = tempPath("lg_file.hrad");
  saveSolution(s, path);
  auto loaded = loadSolution(path, scene);
  REQUIRE(loaded->state().groups.size() == 3);
  for (size_t g = 0; g < 3; ++g) {
    const GroupSolution &a = loaded->state().groups[g], &b = s.state().groups[g];
    CHECK(a.name == b.name);
    CHECK(a.material);
    CHECK(a.emission == b.emission);
    CHECK(a.B == b.B);
    CHECK(a.Hleaf == b.Hleaf);
  }
  const GroupWeights w = {RGB(1.0), RGB(0.0), RGB(3.0, 2.0, 1.0)};
  setGroupWeights(s, w);
  setGroupWeights(*loaded, w);
  CHECK(radiosities(*loaded) == radiosities(s));
  // The mix, saved and loaded, gives the same arrays
  auto contents = readSolution(path);
  combineLightGroups(contents->elements, w, contents->state);
  const std::string mixedPath = tempPath("lg_file_mixed.hrad");
  writeSolution(*contents, mixedPath);
  auto mixed = loadSolution(mixedPath, scene);
  CHECK(radiosities(*mixed) == radiosities(s));
  // Version 6, before light groups
  writeBytes(tempPath("lg_file_v6.hrad"), SolutionFile::encode(s, 6));
  auto old = loadSolution(tempPath("lg_file_v6.hrad"), scene);
  CHECK(old->state().groups.empty());
  CHECK(radiosities(*old) == radiosities(s));
  // A solve drops groups that no longer match its links
  s.solve();
  CHECK(s.state().groups.empty());
}

TEST_CASE("light groups: JSON \"light_groups\" are resolved and checked") {
  groupRoom("lg_json_room");
  auto json = [](const std::string &name, const std::string &groups) {
    return writeFile(
        "lg_json_" + name + ".json",
        "{\n  \"hrad_scene\": 1,\n  \"geometry\": [{\"file\": \"lg_json_room.obj\"}],\n"
        "  \"light_groups\": " +
            groups + "\n}\n");
  };
  Scene scene = loadScene(json("ok", R"({"walls": ["lamp2", "panel"]})"));
  REQUIRE(scene.lightGroups.size() == 2);
  CHECK(scene.lightGroups[0].name == "walls");
  CHECK(scene.lightGroups[0].materials.size() == 2);
  CHECK(scene.lightGroups[1].name == "light");  // the one left out, on its own
  auto refused = [&](const std::string &name, const std::string &groups, const std::string &what) {
    CAPTURE(groups);
    try {
      loadScene(json(name, groups));
      FAIL("no error");
    } catch (const Error &e) {
      CAPTURE(e.what());
      CHECK(std::string(e.what()).find(what) != std::string::npos);
      CHECK(std::string(e.what()).find("lg_json_" + name + ".json:4") != std::string::npos);
    }
  };
  refused("unknown", R"({"a": ["lamp3"]})", "no material 'lamp3'");
  refused("dark", R"({"a": ["white"]})", "does not emit");
  refused("twice", R"({"a": ["lamp2"], "b": ["lamp2", "panel"]})", "already in group 'a'");
  refused("clash", R"({"panel": ["lamp2"]})", "name of a material");
  refused("empty", R"({"a": []})", "non-empty array");

  // Solved and saved: the group mixes by its name, a material of it needs the iterated path
  Solver s(scene, testOptions());
  s.solve();
  solveLightGroups(s);
  REQUIRE(s.state().groups.size() == 2);
  CHECK_FALSE(s.state().groups[0].material);
  CHECK(s.state().groups[1].material);
}

TEST_CASE("hrad relight: mixes groups, names the groups it lacks, iterates other changes") {
  const std::string obj = groupRoom("lg_cli");
  const std::string sol = tempPath("lg_cli.hrad"), csv = tempPath("lg_cli.csv");
  REQUIRE(runHrad("solve " + obj + " -q --quality draft --save " + sol).exitCode == 0);
  Run mix = runHrad("relight " + sol + " --emission light=0.5 --emission lamp2=0,0,0");
  CHECK(mix.exitCode == 0);
  CHECK(mix.output.find("relit by mixing 3 light groups") != std::string::npos);
  Run unknown = runHrad("relight " + sol + " -q --emission lamp9=2");
  CHECK(unknown.exitCode == 2);
  CHECK(unknown.output.find("no light group or material 'lamp9'") != std::string::npos);
  CHECK(unknown.output.find("light groups of the solution: light, lamp2, panel") !=
        std::string::npos);
  // A material that was dark needs the links iterated
  Run dark = runHrad("relight " + sol + " --emission white=1,1,1 --export-elements " + csv);
  CHECK(dark.exitCode == 0);
  CHECK(dark.output.find("relit by iterating") != std::string::npos);
  CHECK(std::filesystem::exists(csv));
  // A group whose share of the power grows much beyond the mesh's is warned about
  Run grown = runHrad("relight " + sol + " --emission panel=40");
  CHECK(grown.exitCode == 0);
  CHECK(grown.output.find("light group 'panel' now emits") != std::string::npos);
  // A file from before light groups is relit by iterating
  auto contents = readSolution(sol);
  Scene scene = loadScene(obj);
  auto solver = SolutionFile::restore(std::move(*contents), scene, nullptr, sol);
  const std::string v6 = tempPath("lg_cli_v6.hrad");
  writeBytes(v6, SolutionFile::encode(*solver, 6));
  Run old = runHrad("relight " + v6 + " --emission light=0.5");
  CHECK(old.exitCode == 0);
  CHECK(old.output.find("relit by iterating") != std::string::npos);
  // A relit file records its mix: scaling it again scales its light
  const std::string half = tempPath("lg_cli_half.hrad"), back = tempPath("lg_cli_back.hrad");
  REQUIRE(runHrad("relight " + sol + " -q --emission light=0.5 --save " + half).exitCode == 0);
  REQUIRE(runHrad("relight " + half + " -q --emission light=2 --save " + back).exitCode == 0);
  auto solved = readSolution(sol), halved = readSolution(half), restored = readSolution(back);
  CHECK(halved->state.groups[0].weight == RGB(0.5));
  CHECK(restored->state.groups[0].weight == RGB(1.0));
  std::vector<RGB> all;
  combineRadiosity(solved->state.groups, GroupWeights(3, RGB(1.0)), all);
  CHECK(restored->state.B == all);
  CHECK(halved->state.B != all);
}
