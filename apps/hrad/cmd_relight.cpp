// hrad relight, and the solver choice of hrad solve (--solver gather|shoot|exact, --save).
#include "commands.h"
#include "outputs.h"
#include "solve_args.h"

#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "radiosity/exact.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace hrad::cli {

void addSolverChoiceOptions(CLI::App *cmd, SolverChoice &c) {
  cmd->add_option("--solver", c.kind,
                  "gather (default: hierarchical Jacobi), shoot (progressive refinement) or exact "
                  "(gather's links, then a direct solve of the leaf system)")
      ->check(CLI::IsMember({"gather", "shoot", "exact"}));
  cmd->add_option("--shoot-tolerance", c.shootTolerance,
                  "shoot: stop when the unshot power is below this fraction of the emitted power "
                  "(default " +
                      numberText(c.shootTolerance) + ")")
      ->check(finiteNumber())
      ->check(CLI::Range(1e-12, 0.5));
  cmd->add_option("--snapshot-every", c.snapshotEvery,
                  "shoot: write the element CSV every N shots as <stem>_shotNNNN.csv (needs "
                  "--export-elements)");
  cmd->add_option(
      "--exact-max-leaves", c.exactMaxLeaves,
      "exact: refuse systems with more leaves (default " + std::to_string(c.exactMaxLeaves) + ")");
  cmd->add_option("--save", c.savePath,
                  "save the solution (.hrad) for hrad relight and hrad render");
}

void runSolverChoice(Solver &solver, const SolverChoice &c, const std::string &elementsCsv) {
  if (c.snapshotEvery > 0 && (c.kind != "shoot" || elementsCsv.empty()))
    throw Error("--snapshot-every needs --solver shoot and --export-elements");
  // Before solving: these solve emitting polygons only
  if (c.kind == "shoot") solver.requirePatchLightsOnly("shooting (--solver shoot)");
  if (c.kind == "exact") solver.requirePatchLightsOnly("the exact solve (--solver exact)");
  if (!c.savePath.empty()) solver.requirePatchLightsOnly("a saved solution (--save)");
  if (c.kind == "shoot") {
    ShootOptions so;
    so.tolerance = c.shootTolerance;
    so.snapshotEvery = c.snapshotEvery;
    std::filesystem::path stem = std::filesystem::path(elementsCsv).replace_extension();
    so.snapshot = [&](const Solver &s, uint64_t shot) {
      char suffix[32];
      std::snprintf(suffix, sizeof suffix, "_shot%04llu.csv", (unsigned long long)shot);
      writeElementsCSV(s, stem.string() + suffix);
    };
    ShootStats st = ShootingSolver::solve(solver, so);
    logInfo("shooting: " + std::to_string(st.shots) + " shots in " + std::to_string(st.rounds) +
            " rounds, unshot power " + std::to_string(st.remainingFraction) +
            " of the emitted power");
    if (!st.converged && !solver.stats().cancelled)
      logWarning("shooting stopped after " + std::to_string(st.shots) +
                 " shots before reaching --shoot-tolerance");
  } else {
    solver.solve();
    if (c.kind == "exact") {
      if (solver.stats().cancelled) {
        logWarning("interrupted: the exact solve was skipped");
      } else {
        ExactOptions eo;
        eo.maxLeaves = c.exactMaxLeaves;
        ExactStats st = ExactSolver::solve(solver, eo);
        char buf[256];
        std::snprintf(buf, sizeof buf,
                      "exact: %zu leaves, %s, %.3f s, relative residual %.2g, about %.1f MiB",
                      st.leaves, st.dense ? "dense LU" : "sparse BiCGSTAB", st.seconds, st.residual,
                      double(st.bytes) / double(1 << 20));
        logInfo(buf);
      }
    }
  }
  printSolveSummary(solver);
  refuseImpossibleBalance(solver);
  if (!c.savePath.empty()) {
    // An interrupted gather may stop between a refinement and its gather
    if (solver.stats().cancelled) makeConsistent(solver);
    saveSolution(solver, c.savePath);
  }
}

namespace {

struct RelightCommand {
  std::string solution, scene, elementsCsv, statsJson;
  std::vector<std::string> emissions;
  SolveArgs env;
};

struct EmissionChange {
  uint32_t material = 0;
  bool scale = false;
  RGB value{0.0};
};

EmissionChange parseEmission(const std::string &spec, const Scene &scene) {
  auto fail = [&](const std::string &what) {
    throw Error("--emission '" + spec + "': " + what +
                " (expected NAME=SCALE or NAME=R,G,B with NAME a material)");
  };
  size_t eq = spec.rfind('=');
  if (eq == std::string::npos || eq == 0) fail("no NAME=");
  const std::string name = spec.substr(0, eq);
  EmissionChange c;
  bool found = false;
  for (uint32_t m = 0; m < scene.materials.size() && !found; ++m)
    if (scene.materials[m].name == name) c.material = m, found = true;
  if (!found) {
    std::string known;
    for (const Material &m : scene.materials) known += (known.empty() ? "" : ", ") + m.name;
    fail("no material '" + name + "' in the scene (materials: " + known + ")");
  }
  std::vector<double> values;
  std::stringstream ss(spec.substr(eq + 1));
  std::string field;
  while (std::getline(ss, field, ',')) {
    char *end = nullptr;
    double v = std::strtod(field.c_str(), &end);
    if (field.empty() || end == field.c_str() || *end || !std::isfinite(v) || v < 0.0)
      fail("'" + field + "' is not a non-negative number");
    values.push_back(v);
  }
  if (values.size() == 1) {
    c.scale = true;
    c.value = RGB(values[0]);
  } else if (values.size() == 3) {
    c.value = RGB(values[0], values[1], values[2]);
  } else {
    fail("give one scale or three radiance values");
  }
  return c;
}

// Emitted power per material (luminance, W) and the patch of each material that emits it.
std::vector<double> materialPower(const Solver &s) {
  std::vector<double> power(s.scene().materials.size(), 0.0);
  for (uint32_t p = 0; p < s.scene().patches.size(); ++p)
    power[s.scene().patches[p].material] += s.hierarchy()[p].area * luminance(s.emission(p));
  return power;
}

}  // namespace

void addRelightCommand(CLI::App &app, int &exitCode) {
  auto cmd = std::make_shared<RelightCommand>();
  CLI::App *relight = app.add_subcommand(
      "relight", "re-solve a saved solution (hrad solve --save) for new emissions, on its mesh");
  relight->add_option("solution", cmd->solution, "saved solution (.hrad)")->required();
  relight
      ->add_option("--emission", cmd->emissions,
                   "NAME=SCALE scales material NAME's Ke; NAME=R,G,B sets it (radiance); "
                   "repeatable")
      ->required();
  relight->add_option("--scene", cmd->scene,
                      "the scene file, if it moved since the solve (its patches must not change)");
  relight->add_option("--export-elements", cmd->elementsCsv, "write one CSV row per leaf element");
  relight->add_option("--stats", cmd->statsJson, "write counts, timings and energy as JSON");
  relight->add_option("--threads", cmd->env.threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  relight->add_flag("--quiet,-q", cmd->env.quiet, "no progress or summary on stderr");
  relight->callback([cmd, &exitCode]() {
    SolveEnvironment env(cmd->env);
    Timer loadTimer;
    LoadedSolution sol = loadSolution(cmd->solution, cmd->scene, env.cancel());
    const double loadSeconds = loadTimer.seconds();
    Solver &solver = *sol.solver;
    const Scene &scene = *sol.scene;
    guardOutputs(scene, {{"--export-elements", cmd->elementsCsv}, {"--stats", cmd->statsJson}},
                 {cmd->solution});
    noteLoaderWarnings(scene);
    const double solveSeconds = solver.stats().secondsTotal;

    // New emissions, by material name
    std::vector<double> before = materialPower(solver);
    for (const std::string &spec : cmd->emissions) {
      EmissionChange c = parseEmission(spec, scene);
      RGB radiance = c.value;
      if (c.scale) {
        // The current radiance of the material (all its patches share it)
        RGB current(0.0);
        for (uint32_t p = 0; p < scene.patches.size(); ++p)
          if (scene.patches[p].material == c.material) current = solver.emission(p) / kPi;
        if (maxComponent(current) <= 0.0)
          logWarning("--emission '" + spec + "': material '" + scene.materials[c.material].name +
                     "' does not emit, so scaling it has no effect (give R,G,B to light it)");
        radiance = current * c.value.r;
      }
      // pi * L * area must stay a finite number of watts, for this material and for all
      double area = 0.0;
      for (uint32_t p = 0; p < scene.patches.size(); ++p)
        if (scene.patches[p].material == c.material) area += solver.hierarchy()[p].area;
      const RGB power = kPi * radiance * area;
      if (!std::isfinite(power.r) || !std::isfinite(power.g) || !std::isfinite(power.b))
        throw Error("--emission '" + spec + "': material '" + scene.materials[c.material].name +
                    "' would emit a power that is not a finite number of watts (pi * L * area "
                    "overflows); give a smaller emission");
      solver.setMaterialEmission(c.material, radiance);
    }
    RGB totalPower(0.0);
    for (uint32_t p = 0; p < scene.patches.size(); ++p)
      totalPower += solver.emission(p) * solver.hierarchy()[p].area;
    if (!std::isfinite(totalPower.r) || !std::isfinite(totalPower.g) ||
        !std::isfinite(totalPower.b))
      throw Error(
          "--emission: the emitters' total power is not a finite number of watts (pi * L "
          "* area summed overflows); give smaller emissions");

    // The mesh was refined for the old emissions, relative to their total: warn when a
    // material's share of the emitted power grew a lot (or it was dark)
    std::vector<double> after = materialPower(solver);
    double totalBefore = 0.0, totalAfter = 0.0;
    for (size_t m = 0; m < before.size(); ++m) totalBefore += before[m], totalAfter += after[m];
    for (size_t m = 0; m < after.size() && totalAfter > 0.0; ++m) {
      double shareBefore = totalBefore > 0.0 ? before[m] / totalBefore : 0.0;
      double shareAfter = after[m] / totalAfter;
      const std::string &name = scene.materials[m].name;
      if (after[m] > 0.0 && before[m] <= 0.0)
        logWarning("material '" + name +
                   "' was dark when the mesh was refined and now emits: its shadows and "
                   "near-field falloff are not resolved; a fresh hrad solve is advisable");
      else if (shareAfter > 4.0 * shareBefore)
        logWarning("material '" + name + "' now emits " + std::to_string(shareAfter / shareBefore) +
                   " times its share of the power when the mesh was refined; a fresh hrad solve "
                   "is advisable");
    }

    Timer relightTimer;
    solver.iterateOnly();
    const double relightSeconds = relightTimer.seconds();
    printSolveSummary(solver);
    refuseImpossibleBalance(solver);
    if (!quiet()) {
      std::fprintf(stderr,
                   "relit in %.3f s (loading %.3f s); the original solve took %.3f s: %.1fx "
                   "faster\n",
                   relightSeconds, loadSeconds, solveSeconds,
                   relightSeconds > 0.0 ? solveSeconds / relightSeconds : 0.0);
    }
    if (!cmd->elementsCsv.empty()) writeElementsCSV(solver, cmd->elementsCsv);
    if (!cmd->statsJson.empty()) writeStatsJSON(solver, cmd->statsJson, loadSeconds);
    exitCode = solver.stats().cancelled ? 130 : 0;
  });
}

}  // namespace hrad::cli
