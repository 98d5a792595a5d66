// hrad bake: solve a scene and write its light maps (EXR/PNG pages, glTF, manifest).
#include "camera_args.h"
#include "commands.h"
#include "outputs.h"
#include "solve_args.h"

#include "bake/bake.h"
#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "image/exr.h"
#include "image/png.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

namespace hrad::cli {

namespace {

struct BakeCommand {
  std::string scene, output, quantity = "irradiance", mode = "smooth", view;
  std::optional<double> texelSize, texelsPerUnit;
  int padding = 2, maxPage = 2048, directSamples = 64, indirectSamples = 2, viewSpp = 4;
  std::optional<double> exposure;
  CameraArgs camera;
  std::vector<std::string> forCameras;  // refined for these views (view importance)
  SolveArgs solve;
};

void runBake(const BakeCommand &c, int &exitCode) {
  Timer total;
  BakeOptions bo;
  bo.quantity = parseBakeQuantity(c.quantity);
  bo.mode = parseBakeMode(c.mode);
  bo.padding = c.padding;
  bo.maxPage = c.maxPage;
  bo.probe = ProbeOptions{c.directSamples, c.indirectSamples};
  bo.progress = !c.solve.quiet;
  if (c.texelsPerUnit && !(*c.texelsPerUnit > 0.0))
    throw Error("--texels-per-unit must be positive");

  std::string viewExt = std::filesystem::path(c.view).extension().string();
  for (char &ch : viewExt) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  if (!c.view.empty() && viewExt != ".png" && viewExt != ".exr")
    throw Error(FileLoc{c.view}, "--view writes .png or .exr, got '" + viewExt + "'");

  SolveEnvironment env(c.solve);
  Scene scene = loadLitScene(c.scene, LoadOptions{env.cancel()});
  guardOutputs(scene, {{"--view", c.view}});
  checkLightMapDirectory(c.output);
  if (!c.view.empty()) {
    // The directory is replaced as a whole: a view inside it would be lost (or replace a page)
    std::error_code ec;
    namespace fs = std::filesystem;
    if (fs::weakly_canonical(fs::absolute(c.view), ec).parent_path() ==
        fs::weakly_canonical(fs::absolute(c.output), ec))
      throw Error(FileLoc{c.view}, "--view " + c.view + " is inside the output directory " +
                                       c.output +
                                       ", which a bake replaces as a whole: write it elsewhere");
  }
  noteLoaderWarnings(scene);
  noteLightSources(scene);
  std::optional<PinholeCamera> camera;
  if (!c.view.empty()) {
    camera = resolveCamera(c.camera, scene);
    checkImageFits(*camera, 3 * sizeof(float));
  }
  // Texel size: given, or from the density, or about a million texels over the whole surface
  if (c.texelSize)
    bo.texelSize = *c.texelSize;
  else if (c.texelsPerUnit)
    bo.texelSize = 1.0 / *c.texelsPerUnit;
  else
    bo.texelSize = std::sqrt(scene.totalArea() / double(1 << 20));
  // The atlas is checked before the solve, so a chart too large for a page fails fast
  buildAtlas(scene, bo.texelSize, bo.padding, bo.maxPage);

  std::unique_ptr<Solver> solved =
      solveScene(c.solve, scene, env, [&](Solver &s) { refineForCameras(s, c.forCameras); });
  if (!solved) {
    exitCode = 130;
    return;
  }
  const Solver &solver = *solved;
  if (camera && usesAutoCamera(c.camera, scene))
    camera = resolveCamera(c.camera, scene, &solver.visibility());

  Timer bakeTimer;
  LightMap map = bakeLightMap(solver, bo);
  double secondsBake = bakeTimer.seconds();
  std::vector<std::string> files = writeLightMap(map, solver, c.output);
  if (camera) {
    // The baked scene as an engine shows it: light-map lookups at the primary hits
    Image view = renderLightMapView(map, solver, *camera, c.viewSpp);
    if (viewExt == ".exr") {
      writeEXR(c.view, view, true);
    } else {
      ToneMap tm;
      tm.autoExposure = !c.exposure;
      tm.exposureEV = c.exposure.value_or(0.0);
      writePNG(c.view, view, tm);
    }
    files.push_back(c.view);
  }
  size_t covered = 0, texels = 0;
  for (size_t p = 0; p < map.pages.size(); ++p) {
    texels += map.state[p].size();
    for (uint8_t s : map.state[p]) covered += s == kTexelCovered;
  }
  char line[512];
  std::snprintf(line, sizeof line,
                "bake: %zu charts on %zu page(s), texel %.4g, %zu covered texels (%.0f%% of the "
                "pages), %s %s, %.2f s; %zu files in %s; total %.2f s",
                map.atlas.charts.size(), map.pages.size(), bo.texelSize, covered,
                texels ? 100.0 * double(covered) / double(texels) : 0.0,
                bakeQuantityName(bo.quantity), bakeModeName(bo.mode), secondsBake, files.size(),
                c.output.c_str(), total.seconds());
  logInfo(line);
  exitCode = 0;
}

}  // namespace

void addBakeCommand(CLI::App &app, int &exitCode) {
  auto bc = std::make_shared<BakeCommand>();
  CLI::App *cmd = app.add_subcommand("bake", "solve a scene and bake light maps (EXR, PNG, glTF)");
  cmd->add_option("scene", bc->scene, "scene (.obj, .gltf, .glb or .json)")->required();
  cmd->add_option("-o,--output", bc->output, "output directory (created if missing)")->required();
  auto *size = cmd->add_option("--texel-size", bc->texelSize,
                               "texel edge in scene units (default: ~1M texels in all)")
                   ->check(positiveNumber());
  cmd->add_option("--texels-per-unit", bc->texelsPerUnit, "texels per scene unit (1/texel size)")
      ->check(positiveNumber())
      ->excludes(size);
  cmd->add_option(
         "--padding", bc->padding,
         "free texels around each chart, dilated (default " + std::to_string(bc->padding) + ")")
      ->check(CLI::Range(0, 64));
  cmd->add_option("--max-page", bc->maxPage,
                  "largest page side in texels, a power of two (default " +
                      std::to_string(bc->maxPage) + ")")
      ->check(CLI::Range(16, 16384));
  cmd->add_option("--quantity", bc->quantity, "irradiance (default) or radiosity")
      ->check(CLI::IsMember({"irradiance", "radiosity"}));
  cmd->add_option("--mode", bc->mode,
                  "smooth (default: interpolated solution) or gather (final gather per texel)")
      ->check(CLI::IsMember({"smooth", "gather"}));
  cmd->add_option("--direct-samples", bc->directSamples,
                  "gather mode: shadow rays per texel per emitter (default " +
                      std::to_string(bc->directSamples) + ")")
      ->check(CLI::Range(1, 65536));
  cmd->add_option("--indirect-samples", bc->indirectSamples,
                  "gather mode: rays per texel per leaf (default " +
                      std::to_string(bc->indirectSamples) + ")")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--view", bc->view,
                  "also write the baked scene through the camera, from light-map lookups (.png "
                  "or .exr)");
  cmd->add_option("--view-spp", bc->viewSpp,
                  "--view: samples per pixel (default " + std::to_string(bc->viewSpp) + ")")
      ->check(CLI::Range(1, 1024));
  cmd->add_option("--exposure", bc->exposure, "--view PNG exposure in EV (default: automatic)")
      ->check(finiteNumber());
  addCameraOptions(cmd, bc->camera);
  cmd->add_option("--for-camera", bc->forCameras,
                  "refine for what this camera of the scene sees, directly or by reflection, and "
                  "leave the rest coarse in the maps (view importance; repeatable: all of them; "
                  "default: every surface alike)");
  addSolveOptions(cmd, bc->solve);
  cmd->callback([bc, &exitCode]() { runBake(*bc, exitCode); });
}

}  // namespace hrad::cli
