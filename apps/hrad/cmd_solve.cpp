// hrad solve, hrad probe.
#include "camera_args.h"
#include "commands.h"
#include "outputs.h"
#include "probe_grid.h"
#include "solve_args.h"

#include "core/atomic_file.h"
#include "core/cancel.h"
#include "core/csv.h"
#include "core/error.h"
#include "core/stats.h"
#include "light/photometry.h"
#include "radiosity/probe.h"
#include "scene/scene.h"

#include <tbb/parallel_for.h>

#include <cstdio>
#include <fstream>
#include <sstream>

namespace hrad::cli {

namespace {

struct SolveCommand {
  std::string scene, elementsCsv, statsJson;
  std::vector<std::string> cameras;  // refined for these views (view importance)
  SolveArgs solve;
  SolverChoice choice;
};

struct ProbeCommand {
  std::string scene, points, output;
  SolveArgs solve;
  int directSamples = 256;
  GridSpec grid;
};

struct ProbePoint {
  Vec3 x, n;
};

std::vector<ProbePoint> readProbePoints(const std::string &path) {
  std::ifstream in(path);
  if (!in) throw Error(FileLoc{path}, "cannot open points file");
  std::vector<ProbePoint> points;
  std::string line;
  int lineNo = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    if (!header) {
      std::string h;
      for (char c : line)
        if (c != ' ' && c != '\t') h += c;
      if (h != "x,y,z,nx,ny,nz")
        throw Error(FileLoc{path, lineNo},
                    "expected the header 'x,y,z,nx,ny,nz', got '" + line + "'");
      header = true;
      continue;
    }
    double v[6];
    std::stringstream ss(line);
    std::string field;
    int k = 0;
    while (std::getline(ss, field, ',')) {
      if (k >= 6) throw Error(FileLoc{path, lineNo}, "more than 6 columns");
      char *end = nullptr;
      v[k] = std::strtod(field.c_str(), &end);
      while (end && (*end == ' ' || *end == '\t')) ++end;
      if (end == field.c_str() || (end && *end) || !std::isfinite(v[k]))
        throw Error(FileLoc{path, lineNo, k + 1}, "not a finite number: '" + field + "'");
      ++k;
    }
    if (k != 6) throw Error(FileLoc{path, lineNo}, "expected 6 columns, got " + std::to_string(k));
    Vec3 n(v[3], v[4], v[5]);
    double len = glm::length(n);
    if (!(len > 0.0)) throw Error(FileLoc{path, lineNo}, "normal has zero length");
    points.push_back({Vec3(v[0], v[1], v[2]), n / len});
  }
  if (!header) throw Error(FileLoc{path}, "empty points file (expected header x,y,z,nx,ny,nz)");
  return points;
}

}  // namespace

void addSolveCommands(CLI::App &app, int &exitCode) {
  auto solveCmd = std::make_shared<SolveCommand>();
  CLI::App *solve = app.add_subcommand("solve", "solve a scene's radiosity");
  solve->add_option("scene", solveCmd->scene, "scene (.obj, .gltf, .glb or .json)")->required();
  solve->add_option("--export-elements", solveCmd->elementsCsv,
                    "write one CSV row per leaf element");
  solve->add_option("--stats", solveCmd->statsJson,
                    "write counts, timings, memory and energy as JSON");
  solve->add_option("--camera", solveCmd->cameras,
                    "refine for what this camera of the scene sees, directly or by reflection, "
                    "and leave the rest coarse (view importance; repeatable: all of them; "
                    "default: every surface alike)");
  addSolveOptions(solve, solveCmd->solve);
  addSolverChoiceOptions(solve, solveCmd->choice);
  solve->callback([solveCmd, &exitCode]() {
    SolveEnvironment env(solveCmd->solve);
    Timer loadTimer;
    Scene scene = loadLitScene(solveCmd->scene, LoadOptions{env.cancel()});
    double loadSeconds = loadTimer.seconds();
    guardOutputs(scene, {{"--export-elements", solveCmd->elementsCsv},
                         {"--stats", solveCmd->statsJson},
                         {"--save", solveCmd->choice.savePath}});
    noteLoaderWarnings(scene);
    noteLightSources(scene);
    SolverOptions options = resolveSolverOptions(solveCmd->solve, scene);
    options.cancel = env.cancel();
    Solver solver(scene, options);
    refineForCameras(solver, solveCmd->cameras);
    runSolverChoice(solver, solveCmd->choice, solveCmd->elementsCsv);
    if (!solveCmd->elementsCsv.empty()) writeElementsCSV(solver, solveCmd->elementsCsv);
    if (!solveCmd->statsJson.empty()) writeStatsJSON(solver, solveCmd->statsJson, loadSeconds);
    exitCode = solver.stats().cancelled ? 130 : 0;
  });

  auto probeCmd = std::make_shared<ProbeCommand>();
  CLI::App *probe = app.add_subcommand("probe", "irradiance at given points of a solved scene");
  probe->add_option("scene", probeCmd->scene, "scene (.obj, .gltf, .glb or .json)")->required();
  CLI::Option *pointsOpt =
      probe->add_option("--points", probeCmd->points, "CSV with header x,y,z,nx,ny,nz");
  CLI::Option *gridOpt =
      probe
          ->add_option("--grid", probeCmd->grid.outline,
                       "a calculation plane: u1,v1,u2,v2 (a rectangle's corners) or the vertices "
                       "of a polygon, in the horizontal scene coordinates (x,z for y up)")
          ->delimiter(',')
          ->check(finiteNumber());
  pointsOpt->excludes(gridOpt);
  probe->add_option("--height", probeCmd->grid.height, "--grid: its height along up (default 0)")
      ->check(finiteNumber());
  probe
      ->add_option("--spacing", probeCmd->grid.spacing,
                   "--grid: the distance between its points, scene units")
      ->check(positiveNumber());
  probe
      ->add_option("-o,--output", probeCmd->output,
                   "CSV: the points, irr_r,irr_g,irr_b (W/m^2), lux (and df, %, under an "
                   "overcast sky alone)")
      ->required();
  probe
      ->add_option(
          "--direct-samples", probeCmd->directSamples,
          "shadow rays per emitter (default " + std::to_string(probeCmd->directSamples) + ")")
      ->check(CLI::Range(1, 1 << 16));
  addSolveOptions(probe, probeCmd->solve);
  probe->callback([probeCmd, &exitCode]() {
    SolveEnvironment env(probeCmd->solve);
    const bool grid = !probeCmd->grid.outline.empty();
    if (!grid && probeCmd->points.empty()) throw Error("give --points or --grid");
    if (grid && !(probeCmd->grid.spacing > 0.0)) throw Error("--grid needs --spacing");
    std::vector<ProbePoint> points;
    if (!grid) points = readProbePoints(probeCmd->points);
    Scene scene = loadLitScene(probeCmd->scene, LoadOptions{env.cancel()});
    if (grid) {
      Vec3 n;
      for (const Vec3 &x : gridPoints(probeCmd->grid, scene, n)) points.push_back({x, n});
    }
    guardOutputs(scene, {{"--output", probeCmd->output}},
                 grid ? std::vector<std::string>{} : std::vector<std::string>{probeCmd->points});
    noteLoaderWarnings(scene);
    noteLightSources(scene);
    std::unique_ptr<Solver> solved = solveScene(probeCmd->solve, scene, env);
    if (!solved) {
      exitCode = 130;
      return;
    }
    const Solver &solver = *solved;
    ProbeOptions po;
    po.directSamples = probeCmd->directSamples;
    std::vector<RGB> irr(points.size());
    tbb::parallel_for(size_t(0), points.size(), [&](size_t i) {
      if (!cancelRequested()) irr[i] = probeIrradiance(solver, points[i].x, points[i].n, po);
    });
    throwIfCancelled();
    std::vector<double> lux(points.size());
    for (size_t i = 0; i < points.size(); ++i) lux[i] = light::photometricFromRadiometric(irr[i]);
    const GridSummary sum = summarizeGrid(lux, scene);
    const double Eh = sum.daylightFactor ? scene.daylight.sky->horizontalIlluminance() : 0.0;
    writeFileAtomically(probeCmd->output, [&](std::ostream &out) {
      out << "x,y,z,nx,ny,nz,irr_r,irr_g,irr_b,lux" << (sum.daylightFactor ? ",df\n" : "\n");
      char buf[320];
      for (size_t i = 0; i < points.size(); ++i) {
        const ProbePoint &p = points[i];
        std::snprintf(buf, sizeof buf, "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", p.x.x,
                      p.x.y, p.x.z, p.n.x, p.n.y, p.n.z, irr[i].r, irr[i].g, irr[i].b, lux[i]);
        out << buf;
        if (sum.daylightFactor) {
          std::snprintf(buf, sizeof buf, ",%.9g", 100.0 * lux[i] / Eh);
          out << buf;
        }
        out << '\n';
      }
    });
    if (grid) {
      std::printf(
          "grid: %zu points, illuminance min %.4g lx, mean %.4g lx, max %.4g lx, "
          "U0 = Emin/Emean %.3f\n",
          points.size(), sum.minLux, sum.meanLux, sum.maxLux, sum.uniformity);
      if (sum.daylightFactor)
        std::printf("daylight factor (overcast sky, E_h %.4g lx): mean %.3g %%, min %.3g %%\n", Eh,
                    sum.meanDf, sum.minDf);
    }
    exitCode = 0;
  });
}

}  // namespace hrad::cli
