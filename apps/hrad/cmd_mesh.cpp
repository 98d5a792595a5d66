// hrad mesh: solve a scene, then export its leaf mesh, links, summary and diagnostic images.
#include "camera_args.h"
#include "commands.h"
#include "outputs.h"
#include "solve_args.h"

#include "check/check.h"
#include "core/error.h"
#include "core/log.h"
#include "export/export.h"
#include "export/views.h"
#include "image/png.h"
#include "scene/scene.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>
#include <sstream>

namespace hrad::cli {

namespace {

struct MeshCommand {
  std::string scene, linksOf, linksExport, image, view = "wireframe";
  std::vector<std::string> exports;
  CameraArgs camera;
  bool ascii = false;
  double lineWidth = 1.5;
  SolveArgs solve;
};

void runMesh(const MeshCommand &c, int &exitCode) {
  if (!c.linksOf.empty() && c.linksExport.empty())
    throw Error("--links-of needs --links-export FILE (.ply or .obj)");
  if (c.linksOf.empty() && !c.linksExport.empty())
    throw Error("--links-export needs --links-of ID or --links-of patch:P");
  if (c.exports.empty() && c.linksExport.empty() && c.image.empty())
    throw Error("nothing to write: give --export FILE, --links-export FILE or --image FILE");
  const DiagView view = parseDiagView(c.view);
  // Unknown formats fail before the solve, not after it
  auto extension = [](const std::string &path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char &ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
    return ext;
  };
  for (const std::string &path : c.exports)
    if (!std::set<std::string>{".ply", ".gltf", ".glb", ".json"}.count(extension(path)))
      throw Error(FileLoc{path}, "unknown export format '" + extension(path) +
                                     "' (expected .ply, .gltf, .glb or .json)");
  if (!c.linksExport.empty() && extension(c.linksExport) != ".ply" &&
      extension(c.linksExport) != ".obj")
    throw Error(FileLoc{c.linksExport}, "unknown link export format '" + extension(c.linksExport) +
                                            "' (expected .ply or .obj)");
  if (!c.image.empty() && extension(c.image) != ".png")
    throw Error(FileLoc{c.image}, "--image writes PNG: expected a .png path");

  SolveEnvironment env(c.solve);
  Scene scene = loadLitScene(c.scene, LoadOptions{env.cancel()});
  std::vector<NamedOutput> outputs{{"--links-export", c.linksExport}, {"--image", c.image}};
  for (const std::string &e : c.exports) outputs.push_back({"--export", e});
  guardOutputs(scene, outputs);
  noteLoaderWarnings(scene);
  noteLightSources(scene);
  // The view's RGB floats, element ids and edge mask (the size does not depend on the framing)
  if (!c.image.empty())
    checkImageFits(resolveCamera(c.camera, scene), 3 * sizeof(float) + sizeof(uint32_t) + 1);
  CheckReport report = checkScene(scene);
  std::unique_ptr<Solver> solved = solveScene(c.solve, scene, env);
  if (!solved) {
    exitCode = 130;
    return;
  }
  const Solver &solver = *solved;

  Diagnostics diag = analyze(solver, std::move(report));
  for (const std::string &path : c.exports) writeExport(diag, path, c.ascii);
  if (!c.linksOf.empty()) {
    LinkSelection links;
    try {
      links = selectLinks(solver, c.linksOf);
    } catch (const Error &e) {
      throw Error(std::string("--links-of: ") + e.what());
    }
    writeLinks(diag, links, c.linksExport, c.ascii);
    logInfo("links of " + c.linksOf + ": " + std::to_string(links.links.size()) +
            (links.clusterLinks.empty()
                 ? std::string()
                 : " and " + std::to_string(links.clusterLinks.size()) + " cluster links") +
            " written to " + c.linksExport);
  }
  if (!c.image.empty()) {
    PinholeCamera camera = resolveCamera(c.camera, scene, &solver.visibility());
    DiagImage img = renderDiagnosticView(diag, camera, view, 0.5 * c.lineWidth);
    writePNG(c.image, img.image, ToneMap{});
  }
  char line[256];
  std::snprintf(line, sizeof line,
                "mesh: %zu leaves of %zu elements, %zu links, %zu flagged patches",
                solver.hierarchy().leafCount(), solver.hierarchy().size(), solver.links().size(),
                size_t(std::count(diag.flagged.begin(), diag.flagged.end(), uint8_t(1))));
  logInfo(line);
  exitCode = 0;
}

}  // namespace

void addMeshCommand(CLI::App &app, int &exitCode) {
  auto mc = std::make_shared<MeshCommand>();
  CLI::App *cmd = app.add_subcommand(
      "mesh", "solve a scene and export the mesh, links and a summary for inspection");
  cmd->add_option("scene", mc->scene, "scene (.obj, .gltf, .glb or .json)")->required();
  cmd->add_option("--export", mc->exports,
                  "output, repeatable: .ply (leaf mesh with per-face data), .gltf/.glb (glTF 2.0 "
                  "with vertex colours), .json (summary)");
  cmd->add_flag("--ascii", mc->ascii, "PLY in ASCII instead of binary little-endian");
  cmd->add_option("--links-of", mc->linksOf,
                  "element id, or patch:P: export the links it gathers (with --links-export)");
  cmd->add_option("--links-export", mc->linksExport,
                  "the links of --links-of as segments: .ply (edges) or .obj (l lines)");
  cmd->add_option("--image", mc->image, "PNG of a diagnostic view (see --view)");
  cmd->add_option("--view", mc->view, "wireframe (default), depth, links or error")
      ->check(CLI::IsMember({"wireframe", "depth", "links", "error"}));
  cmd->add_option("--line-width", mc->lineWidth,
                  "wireframe line width in pixels (default " + numberText(mc->lineWidth) + ")")
      ->check(finiteNumber())
      ->check(CLI::Range(0.1, 8.0));
  addCameraOptions(cmd, mc->camera);
  addSolveOptions(cmd, mc->solve);
  cmd->callback([mc, &exitCode]() { runMesh(*mc, exitCode); });
}

}  // namespace hrad::cli
