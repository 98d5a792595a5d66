// hrad relight, and the solver choice of hrad solve (--solver gather|shoot|exact, --save).
#include "commands.h"
#include "outputs.h"
#include "solve_args.h"

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "radiosity/exact.h"
#include "radiosity/light_groups.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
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
  }
  ExactOptions eo;
  eo.maxLeaves = c.exactMaxLeaves;
  bool exact = false;
  if (c.kind != "shoot") {
    solver.solve();
    if (c.kind == "exact") {
      if (solver.stats().cancelled) {
        logWarning("interrupted: the exact solve was skipped");
      } else {
        ExactStats st = ExactSolver::solve(solver, eo);
        exact = true;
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
    if (solver.stats().cancelled)
      makeConsistent(solver);
    else if (exact)
      // Each group solved exactly too, so that they add up to the exact solution
      solveLightGroups(solver, [&](Solver &s) {
        const double total = s.state().stats.secondsTotal;  // (counted by solveLightGroups)
        ExactSolver::solve(s, eo);
        s.state().stats.secondsTotal = total;
      });
    else
      solveLightGroups(solver);  // (each group's light on the final links)
    saveSolution(solver, c.savePath);
  }
}

namespace {

struct RelightCommand {
  std::string solution, scene, elementsCsv, statsJson, savePath;
  std::vector<std::string> emissions;
  SolveArgs env;
};

// One --emission: NAME and its one scale or three values
struct EmissionSpec {
  std::string spec, name;
  std::vector<double> values;
};

[[noreturn]] void failEmission(const std::string &spec, const std::string &what) {
  throw Error("--emission '" + spec + "': " + what +
              " (expected NAME=SCALE or NAME=R,G,B with NAME a light group or a material)");
}

EmissionSpec parseSpec(const std::string &spec) {
  size_t eq = spec.rfind('=');
  if (eq == std::string::npos || eq == 0) failEmission(spec, "no NAME=");
  EmissionSpec e{spec, spec.substr(0, eq), {}};
  std::stringstream ss(spec.substr(eq + 1));
  std::string field;
  while (std::getline(ss, field, ',')) {
    char *end = nullptr;
    double v = std::strtod(field.c_str(), &end);
    if (field.empty() || end == field.c_str() || *end || !std::isfinite(v) || v < 0.0)
      failEmission(spec, "'" + field + "' is not a non-negative number");
    e.values.push_back(v);
  }
  if (e.values.size() != 1 && e.values.size() != 3)
    failEmission(spec, "give one scale or three radiance values");
  return e;
}

// The group weights the specs ask for, or nothing when one names no group of the file, or sets
// a channel of a group's radiance that the group does not emit (both need a new solve)
std::optional<GroupWeights> groupWeights(const std::vector<EmissionSpec> &specs,
                                         const std::vector<GroupSolution> &groups) {
  if (groups.empty()) return std::nullopt;
  // From the mix the file holds (1 after a solve): scales multiply it, radiances replace it
  GroupWeights w;
  for (const GroupSolution &g : groups) w.push_back(g.weight);
  for (const EmissionSpec &e : specs) {
    const int g = findLightGroup(groups, e.name);
    if (g < 0) return std::nullopt;
    const GroupSolution &gs = groups[size_t(g)];
    if (e.values.size() == 1) {
      w[size_t(g)] *= RGB(e.values[0]);
    } else if (!gs.material) {
      w[size_t(g)] *= RGB(e.values[0], e.values[1], e.values[2]);  // per channel
    } else {
      // A material's new radiance: weights from the radiance it was solved with
      RGB L(0.0);
      for (const RGB &E : gs.emission)
        if (maxComponent(E) > 0.0) L = E / kPi;
      for (int c = 0; c < 3; ++c) {
        if (L[c] > 0.0)
          w[size_t(g)][c] = e.values[size_t(c)] / L[c];
        else if (e.values[size_t(c)] > 0.0)
          return std::nullopt;
        else
          w[size_t(g)][c] = 0.0;
      }
    }
  }
  return w;
}

// pi * L * area must stay a finite number of watts, for each group named and for all
void checkMixedPower(const std::vector<EmissionSpec> &specs, const SolutionFile::Contents &c,
                     const GroupWeights &w) {
  const std::vector<GroupSolution> &groups = c.state.groups;
  auto power = [&](size_t g) {
    RGB sum(0.0);
    for (size_t p = 0; p < groups[g].emission.size(); ++p)
      sum += c.elements[p].area * (w[g] * groups[g].emission[p]);
    return sum;
  };
  auto finite = [](const RGB &v) {
    return std::isfinite(v.r) && std::isfinite(v.g) && std::isfinite(v.b);
  };
  for (const EmissionSpec &e : specs)
    if (!finite(power(size_t(findLightGroup(groups, e.name)))))
      throw Error("--emission '" + e.spec + "': light group '" + e.name +
                  "' would emit a power that is not a finite number of watts (pi * L * area "
                  "overflows); give a smaller emission");
  RGB total(0.0);
  for (size_t g = 0; g < groups.size(); ++g) total += power(g);
  if (!finite(total))
    throw Error(
        "--emission: the emitters' total power is not a finite number of watts (pi * L "
        "* area summed overflows); give smaller emissions");
}

// A material, or the materials of a light group of the scene, and the change --emission asks of
// them: a scale of their radiance, or a new radiance (a material), or a scale per channel (a
// group of several)
struct EmissionChange {
  std::vector<uint32_t> materials;
  bool scale = false;
  RGB value{0.0};
};

EmissionChange resolveEmission(const EmissionSpec &e, const Scene &scene,
                               const std::vector<GroupSolution> &groups) {
  EmissionChange c;
  c.scale = e.values.size() == 1;
  c.value = c.scale ? RGB(e.values[0]) : RGB(e.values[0], e.values[1], e.values[2]);
  for (uint32_t m = 0; m < scene.materials.size(); ++m)
    if (scene.materials[m].name == e.name) {
      c.materials = {m};
      return c;
    }
  for (const LightGroup &g : scene.lightGroups)
    if (g.name == e.name) {
      if (!g.luminaires.empty() || g.sun || g.sky)
        failEmission(e.spec, "light group '" + e.name +
                                 "' holds luminaires, the sun or the sky, which a mix of the "
                                 "solution's light groups relights, and the solution has " +
                                 (groups.empty() ? std::string("none")
                                                 : "only these: " + lightGroupNames(groups)));
      c.materials = g.materials;
      c.scale = true;  // (three values: per channel)
      return c;
    }
  std::string known;
  for (const Material &m : scene.materials) known += (known.empty() ? "" : ", ") + m.name;
  failEmission(e.spec, "no light group or material '" + e.name + "' (light groups of " +
                           (groups.empty() ? std::string("the scene: ") : "the solution: ") +
                           (groups.empty() ? [&] {
                             std::string names;
                             for (const LightGroup &g : scene.lightGroups)
                               names += (names.empty() ? "" : ", ") + g.name;
                             return names;
                           }()
                                           : lightGroupNames(groups)) +
                           "; materials: " + known + ")");
}

// Emitted power per material (luminance, W) and the patch of each material that emits it.
std::vector<double> materialPower(const Solver &s) {
  std::vector<double> power(s.scene().materials.size(), 0.0);
  for (uint32_t p = 0; p < s.scene().patches.size(); ++p)
    power[s.scene().patches[p].material] += s.hierarchy()[p].area * luminance(s.emission(p));
  return power;
}

// New emissions on the loaded solver's links, iterated (the changes light groups cannot mix)
void iterateNewEmissions(Solver &solver, const std::vector<EmissionSpec> &specs,
                         const std::vector<GroupSolution> &groups) {
  const Scene &scene = solver.scene();
  std::vector<double> before = materialPower(solver);
  for (const EmissionSpec &spec : specs) {
    const EmissionChange c = resolveEmission(spec, scene, groups);
    for (uint32_t material : c.materials) {
      // The current radiance of the material (all its patches share it)
      RGB current(0.0);
      for (uint32_t p = 0; p < scene.patches.size(); ++p)
        if (scene.patches[p].material == material) current = solver.emission(p) / kPi;
      RGB radiance = c.value;
      if (c.scale) {
        if (maxComponent(current) <= 0.0)
          logWarning("--emission '" + spec.spec + "': material '" + scene.materials[material].name +
                     "' does not emit, so scaling it has no effect (give R,G,B to light it)");
        radiance = current * c.value;
      }
      // pi * L * area must stay a finite number of watts, for this material and for all
      double area = 0.0;
      for (uint32_t p = 0; p < scene.patches.size(); ++p)
        if (scene.patches[p].material == material) area += solver.hierarchy()[p].area;
      const RGB power = kPi * radiance * area;
      if (!std::isfinite(power.r) || !std::isfinite(power.g) || !std::isfinite(power.b))
        throw Error("--emission '" + spec.spec + "': material '" + scene.materials[material].name +
                    "' would emit a power that is not a finite number of watts (pi * L * area "
                    "overflows); give a smaller emission");
      solver.setMaterialEmission(material, radiance);
    }
  }
  RGB totalPower(0.0);
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    totalPower += solver.emission(p) * solver.hierarchy()[p].area;
  if (!std::isfinite(totalPower.r) || !std::isfinite(totalPower.g) || !std::isfinite(totalPower.b))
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
  solver.iterateOnly();
}

// The mesh was refined for the groups at weight 1: warns when a group's share of the emitted
// power grows more than 4x (or a dark group emits), as the iterated path does for materials
void warnShareGrowth(const std::vector<Element> &elements, const std::vector<GroupSolution> &groups,
                     const GroupWeights &w) {
  std::vector<double> before(groups.size(), 0.0), after(groups.size(), 0.0);
  double totalBefore = 0.0, totalAfter = 0.0;
  for (size_t g = 0; g < groups.size(); ++g) {
    for (size_t p = 0; p < groups[g].emission.size(); ++p) {
      before[g] += elements[p].area * luminance(groups[g].emission[p]);
      after[g] += elements[p].area * luminance(w[g] * groups[g].emission[p]);
    }
    totalBefore += before[g], totalAfter += after[g];
  }
  for (size_t g = 0; g < groups.size() && totalAfter > 0.0; ++g) {
    const double shareBefore = totalBefore > 0.0 ? before[g] / totalBefore : 0.0;
    const double shareAfter = after[g] / totalAfter;
    if (after[g] > 0.0 && shareAfter > 4.0 * shareBefore)
      logWarning("light group '" + groups[g].name + "' now emits " +
                 (shareBefore > 0.0 ? std::to_string(shareAfter / shareBefore) + " times"
                                    : std::string("more than")) +
                 " its share of the power when the mesh was refined; a fresh hrad solve is "
                 "advisable");
  }
}

// The one-line account of a mix, and its energy balance
void printMixSummary(const SolutionFile::Contents &c, const GroupWeights &w, double mixSeconds,
                     double readSeconds) {
  if (quiet()) return;
  const EnergyBalance &e = c.state.energy;
  const double emitted = luminance(e.emitted);
  auto pct = [&](const RGB &v) { return emitted > 0.0 ? 100.0 * luminance(v) / emitted : 0.0; };
  std::string mix;
  for (size_t g = 0; g < w.size(); ++g) {
    char part[128];
    if (w[g].r == w[g].g && w[g].g == w[g].b)
      std::snprintf(part, sizeof part, "%s x %g", c.state.groups[g].name.c_str(), w[g].r);
    else
      std::snprintf(part, sizeof part, "%s x (%g, %g, %g)", c.state.groups[g].name.c_str(), w[g].r,
                    w[g].g, w[g].b);
    mix += (mix.empty() ? "" : ", ") + std::string(part);
  }
  std::fprintf(stderr,
               "relit by mixing %zu light groups (%s) in %.3f ms, without iterating (reading the "
               "solution %.3f s)\n  emitted power %.6g W: %.2f%% absorbed, %.2f%% escaped\n",
               w.size(), mix.c_str(), 1e3 * mixSeconds, readSeconds, emitted, pct(e.absorbed),
               pct(e.escaped));
}

}  // namespace

void addRelightCommand(CLI::App &app, int &exitCode) {
  auto cmd = std::make_shared<RelightCommand>();
  CLI::App *relight = app.add_subcommand(
      "relight",
      "new emissions on a saved solution (hrad solve --save): a mix of its light groups, or a "
      "re-solve on its mesh");
  relight->add_option("solution", cmd->solution, "saved solution (.hrad)")->required();
  relight
      ->add_option("--emission", cmd->emissions,
                   "NAME=SCALE scales light group or material NAME; NAME=R,G,B sets material "
                   "NAME's radiance, or weighs the channels of a group of several materials; "
                   "repeatable")
      ->required();
  relight->add_option("--scene", cmd->scene,
                      "the scene file, if it moved since the solve (its patches must not change)");
  relight->add_option("--export-elements", cmd->elementsCsv, "write one CSV row per leaf element");
  relight->add_option("--stats", cmd->statsJson, "write counts, timings and energy as JSON");
  relight->add_option("--save", cmd->savePath,
                      "save the relit solution (.hrad, for hrad render and hrad relight)");
  relight->add_option("--threads", cmd->env.threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  relight->add_flag("--quiet,-q", cmd->env.quiet, "no progress or summary on stderr");
  relight->callback([cmd, &exitCode]() {
    SolveEnvironment env(cmd->env);
    Timer loadTimer;
    std::vector<EmissionSpec> specs;
    for (const std::string &spec : cmd->emissions) specs.push_back(parseSpec(spec));
    std::unique_ptr<SolutionFile::Contents> contents = readSolution(cmd->solution);
    const std::optional<GroupWeights> weights = groupWeights(specs, contents->state.groups);
    if (weights) checkMixedPower(specs, *contents, *weights);
    if (weights && cmd->elementsCsv.empty() && cmd->statsJson.empty()) {
      // A mix of the groups: no scene, no visibility, no iterations
      const double readSeconds = loadTimer.seconds();
      protectInput(cmd->solution);
      if (!cmd->savePath.empty()) checkNotAnInput(cmd->savePath, "--save " + cmd->savePath);
      warnShareGrowth(contents->elements, contents->state.groups, *weights);
      Timer mixTimer;
      combineLightGroups(contents->elements, *weights, contents->state);
      printMixSummary(*contents, *weights, mixTimer.seconds(), readSeconds);
      if (!cmd->savePath.empty()) writeSolution(*contents, cmd->savePath);
      exitCode = 0;
      return;
    }
    const std::vector<GroupSolution> groups = contents->state.groups;
    LoadedSolution sol =
        loadSolution(std::move(*contents), cmd->solution, cmd->scene, env.cancel());
    const double loadSeconds = loadTimer.seconds();
    Solver &solver = *sol.solver;
    const Scene &scene = *sol.scene;
    guardOutputs(scene,
                 {{"--export-elements", cmd->elementsCsv},
                  {"--stats", cmd->statsJson},
                  {"--save", cmd->savePath}},
                 {cmd->solution});
    noteLoaderWarnings(scene);
    const double solveSeconds = solver.stats().secondsTotal;
    Timer relightTimer;
    if (weights)
      setGroupWeights(solver, *weights);
    else
      iterateNewEmissions(solver, specs, groups);
    const double relightSeconds = relightTimer.seconds();
    printSolveSummary(solver);
    refuseImpossibleBalance(solver);
    if (!quiet()) {
      std::fprintf(stderr,
                   "relit %s in %.3f s (loading %.3f s); the original solve took %.3f s: %.1fx "
                   "faster\n",
                   weights ? "by mixing its light groups" : "by iterating", relightSeconds,
                   loadSeconds, solveSeconds,
                   relightSeconds > 0.0 ? solveSeconds / relightSeconds : 0.0);
    }
    if (!cmd->elementsCsv.empty()) writeElementsCSV(solver, cmd->elementsCsv);
    if (!cmd->statsJson.empty()) writeStatsJSON(solver, cmd->statsJson, loadSeconds);
    if (!cmd->savePath.empty() && !solver.stats().cancelled) {
      // Iterated: the groups are solved again for the new emission
      if (!weights) solveLightGroups(solver);
      saveSolution(solver, cmd->savePath);
    }
    exitCode = solver.stats().cancelled ? 130 : 0;
  });
}

}  // namespace hrad::cli
