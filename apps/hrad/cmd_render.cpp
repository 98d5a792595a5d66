// hrad render (stills of a solved scene), hrad compare (two EXR images, numbers for validation).
#include "camera_args.h"
#include "commands.h"
#include "outputs.h"
#include "radiosity/solution_file.h"
#include "solve_args.h"

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "image/exr.h"
#include "image/falsecolor.h"
#include "image/png.h"
#include "light/photometry.h"
#include "render/render.h"
#include "scene/scene.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

namespace hrad::cli {

namespace {

struct RenderCommand {
  std::string scene, mode, falseColor, statsJson;
  std::vector<std::string> outputs, layers;
  std::vector<double> falseColorRange;  // empty: the image's own range
  std::string falseColorOutput;         // the false colours to this PNG alone; empty: every PNG
  std::optional<int> spp;
  std::optional<double> exposure;
  CameraArgs camera;
  bool autoExposure = false, half = false, viewIndependent = false;
  int gatherRays = 16, shadowRays = 16, penumbraRays = 64, filterRadius = 2;
  SolveArgs solve;
};

struct CompareCommand {
  std::string a, b, errorImage;
};

enum class Format { EXR, PNG };

Format formatOf(const std::string &path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char &c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".exr") return Format::EXR;
  if (ext == ".png") return Format::PNG;
  throw Error(FileLoc{path}, "unknown output format '" + ext + "' (expected .exr or .png)");
}

void writeRenderStats(const std::string &path, const RenderCommand &c, const Solver &solver,
                      const RenderOptions &ro, const RenderStats &rs, const Image &img,
                      double secondsLoad, double secondsSolve, double secondsTotal) {
  const Hierarchy &h = solver.hierarchy();
  RGB mean = img.mean();
  nlohmann::json j;
  j["scene"] = c.scene;
  j["image"] = {{"width", img.width},
                {"height", img.height},
                {"mode", renderModeName(ro.mode)},
                {"spp", rs.spp},
                {"gather_rays", ro.gatherRays},
                {"shadow_rays", ro.shadowRays},
                {"penumbra_rays", ro.penumbraRays},
                {"filter_radius", ro.filterRadius},
                {"mean_radiance", {mean.r, mean.g, mean.b}}};
  j["outputs"] = c.outputs;
  j["counts"] = {{"patches", h.patchCount()},
                 {"elements", h.size()},
                 {"leaves", h.leafCount()},
                 {"links", solver.links().size()}};
  j["time_seconds"] = {{"load", secondsLoad},
                       {"solve", secondsSolve},
                       {"render_setup", rs.secondsSetup},
                       {"render", rs.secondsRender},
                       {"total", secondsTotal}};
  j["rays"] = {{"solve", solver.stats().rays}, {"render", rs.rays}};
  j["memory_bytes"] = {{"peak_rss", peakMemoryBytes()}, {"solver", solver.memoryBytes()}};
  writeFileAtomically(path, [&](std::ostream &out) { out << j.dump(2) << '\n'; });
}

void runRender(const RenderCommand &c, int &exitCode) {
  Timer total;
  std::vector<Format> formats;
  for (const std::string &o : c.outputs) formats.push_back(formatOf(o));
  bool wantIrr = false, wantId = false, wantDepth = false, wantNormal = false;
  for (const std::string &l : c.layers) {
    if (l == "irradiance")
      wantIrr = true;
    else if (l == "id" || l == "element")
      wantId = true;
    else if (l == "depth")
      wantDepth = true;
    else if (l == "normal")
      wantNormal = true;
    else
      throw Error(FileLoc{}, "unknown layer '" + l + "' (expected irradiance, id, depth, normal)");
  }

  if (!c.falseColorRange.empty() && c.falseColor.empty())
    throw Error(FileLoc{}, "--false-color-range needs --false-color");
  if (!c.falseColorOutput.empty() && c.falseColor.empty())
    throw Error(FileLoc{}, "--false-color-output needs --false-color");
  if (!c.falseColorOutput.empty() && formatOf(c.falseColorOutput) != Format::PNG)
    throw Error(FileLoc{c.falseColorOutput}, "--false-color-output must be a .png file");
  if (!c.falseColorRange.empty() && !(c.falseColorRange.size() == 2 && c.falseColorRange[0] > 0.0 &&
                                      c.falseColorRange[1] > c.falseColorRange[0]))
    throw Error(FileLoc{}, "--false-color-range takes LO,HI with 0 < LO < HI");
  SolveEnvironment env(c.solve);
  Timer loadTimer;
  // A saved solution (hrad solve --save) renders without solving again
  const bool savedSolution = std::filesystem::path(c.scene).extension() == ".hrad";
  LoadedSolution loaded;
  if (savedSolution)
    loaded = loadSolution(c.scene, "", env.cancel());
  else
    loaded.scene = std::make_unique<Scene>(loadLitScene(c.scene));
  Scene &scene = *loaded.scene;
  double secondsLoad = loadTimer.seconds();
  std::vector<NamedOutput> outputs{{"--stats", c.statsJson},
                                   {"--false-color-output", c.falseColorOutput}};
  for (const std::string &o : c.outputs) outputs.push_back({"--output", o});
  guardOutputs(scene, outputs, {c.scene});
  noteLoaderWarnings(scene);
  noteLightSources(scene);

  // Render settings: command line over the scene file over the defaults
  RenderOptions ro;
  if (!c.mode.empty())
    ro.mode = parseRenderMode(c.mode);
  else if (scene.render.mode)
    ro.mode = parseRenderMode(*scene.render.mode, FileLoc{scene.path});
  ro.spp = c.spp ? *c.spp : scene.render.spp.value_or(0);
  ro.gatherRays = c.gatherRays;
  ro.shadowRays = c.shadowRays;
  ro.penumbraRays = c.penumbraRays;
  ro.filterRadius = c.filterRadius;
  bool falseColour = !c.falseColor.empty();
  ro.irradianceLayer = wantIrr || falseColour;
  ro.elementLayer = wantId || falseColour;
  ro.depthLayer = wantDepth;
  ro.normalLayer = wantNormal;
  ro.progress = !c.solve.quiet;

  Camera view = resolveCameraRecord(c.camera, scene);
  PinholeCamera camera(view, view.width, view.height);
  // The rendered image and its EXR and PNG copies, RGB floats each, and the extra layers
  checkImageFits(camera, 3.0 * 3 * sizeof(float) +
                             sizeof(float) * ((wantIrr || falseColour ? 3 : 0) +
                                              (wantId || falseColour ? 1 : 0) +
                                              (wantDepth ? 1 : 0) + (wantNormal ? 3 : 0)));

  Timer solveTimer;
  if (savedSolution) {
    printSolveSummary(*loaded.solver);
    refuseImpossibleBalance(*loaded.solver);
  } else {
    // Refined for what the camera sees (view importance), unless --view-independent
    auto refineForView = [&](Solver &s) {
      if (c.viewIndependent) return;
      if (usesAutoCamera(c.camera, scene))
        view = resolveCameraRecord(c.camera, scene, &s.visibility());
      ViewImportance importance;
      addImportanceView(s, view, importance);
      s.setViewImportance(std::move(importance));
      logInfo("refining for what " + describeView(view) + " sees (view importance)");
    };
    loaded.solver = solveScene(c.solve, scene, env, refineForView);
    if (!loaded.solver) {
      exitCode = 130;
      return;
    }
  }
  const Solver &solver = *loaded.solver;
  double secondsSolve = solveTimer.seconds();
  // Checked before the solve; a camera of the scene's own choosing once its surfaces are known
  if (usesAutoCamera(c.camera, scene)) {
    view = resolveCameraRecord(c.camera, scene, &solver.visibility());
    camera = PinholeCamera(view, view.width, view.height);
  }
  if (savedSolution) warnIfOtherView(solver, view, c.scene);

  Renderer renderer(solver, ro);
  RenderStats rs;
  Image img = renderer.render(camera, &rs);

  // The EXR gets the requested layers only; PNGs the tone-mapped radiance or the false colours
  Image exr = img;
  std::erase_if(exr.layers, [&](const Layer &l) {
    return (l.name == "irradiance" && !wantIrr) || (l.name == "element" && !wantId);
  });
  Image png = img, falseImage;
  if (falseColour) {
    // irradiance: its luminance Y in W/m^2; illuminance: lux, 683 lm/W x Y (docs/lighting.md)
    const bool lux = c.falseColor == "illuminance";
    const double scale = lux ? light::kLumensPerWatt : 1.0;
    const Layer &irr = *img.findLayer("irradiance");
    const Layer &id = *img.findLayer("element");
    std::vector<float> values(img.pixelCount());
    for (size_t i = 0; i < values.size(); ++i)
      values[i] = id.data[i] < 0.0f
                      ? std::numeric_limits<float>::quiet_NaN()
                      : float(scale * luminance(RGB(irr.data[3 * i], irr.data[3 * i + 1],
                                                    irr.data[3 * i + 2])));
    const double lo = c.falseColorRange.empty() ? 0.0 : c.falseColorRange[0];
    const double hi = c.falseColorRange.empty() ? 0.0 : c.falseColorRange[1];
    falseImage = falseColor(values, img.width, img.height, lo, hi, true,
                            lux ? "illuminance lx" : "irradiance W/m^2");
    if (c.falseColorOutput.empty())
      png = falseImage;
    else
      writePNG(c.falseColorOutput, falseImage, ToneMap{});
  }
  // The -o PNGs: the still, tone-mapped, unless they show the false colours
  ToneMap tm;
  tm.exposureEV = c.exposure ? *c.exposure : scene.render.exposure.value_or(0.0);
  tm.autoExposure = c.autoExposure;
  if (falseColour && c.falseColorOutput.empty()) tm = ToneMap{};
  for (size_t i = 0; i < c.outputs.size(); ++i) {
    if (formats[i] == Format::EXR)
      writeEXR(c.outputs[i], exr, c.half);
    else
      writePNG(c.outputs[i], png, tm);
  }

  double seconds = total.seconds();
  if (!c.statsJson.empty())
    writeRenderStats(c.statsJson, c, solver, renderer.options(), rs, img, secondsLoad, secondsSolve,
                     seconds);
  char line[512];
  std::snprintf(line, sizeof line,
                "render: %dx%d %s, %d spp, %.2f s (setup %.2f s), %.3g Mrays; total %.2f s, peak "
                "memory %.1f MiB",
                camera.width(), camera.height(), renderModeName(renderer.options().mode), rs.spp,
                rs.secondsRender, rs.secondsSetup, double(rs.rays) * 1e-6, seconds,
                double(peakMemoryBytes()) / (1024.0 * 1024.0));
  logInfo(line);
  exitCode = 0;
}

// Per channel: means, ratio of means, RMSE and mean relative error |a - b| / b over the pixels
// where b is above 1e-3 of its mean (the rest are black in the reference: background). Pixels
// with a NaN or infinite channel in either image are counted, reported and left out of the
// figures, and fail the comparison (exit 1).
int runCompare(const CompareCommand &c) {
  protectInput(c.a);
  protectInput(c.b);
  if (!c.errorImage.empty()) checkNotAnInput(c.errorImage, "--error-image");
  Image a = readEXR(c.a), b = readEXR(c.b);
  if (a.width != b.width || a.height != b.height)
    throw Error(FileLoc{c.a}, "size " + std::to_string(a.width) + "x" + std::to_string(a.height) +
                                  " differs from " + c.b + " (" + std::to_string(b.width) + "x" +
                                  std::to_string(b.height) + ")");
  auto finitePixel = [](const Image &img, size_t i) {
    return std::isfinite(img.rgb[3 * i]) && std::isfinite(img.rgb[3 * i + 1]) &&
           std::isfinite(img.rgb[3 * i + 2]);
  };
  std::vector<uint8_t> valid(a.pixelCount());
  size_t badA = 0, badB = 0, validCount = 0;
  RGB ma(0.0), mb(0.0);
  for (size_t i = 0; i < valid.size(); ++i) {
    const bool fa = finitePixel(a, i), fb = finitePixel(b, i);
    badA += !fa, badB += !fb;
    valid[i] = fa && fb;
    if (!valid[i]) continue;
    ++validCount;
    for (int ch = 0; ch < 3; ++ch) ma[ch] += a.rgb[3 * i + ch], mb[ch] += b.rgb[3 * i + ch];
  }
  if (validCount > 0) ma /= double(validCount), mb /= double(validCount);
  std::printf("%-10s %12s %12s %10s %10s %12s %10s\n", "channel", "mean(a)", "mean(b)", "a/b",
              "rel.err", "rmse", "mean|rel|");
  const char *names[3] = {"R", "G", "B"};
  double sumRel = 0.0;
  for (int ch = 0; ch < 3; ++ch) {
    double se = 0.0, rel = 0.0;
    size_t n = 0;
    for (size_t i = 0; i < a.pixelCount(); ++i) {
      if (!valid[i]) continue;
      double va = a.rgb[3 * i + ch], vb = b.rgb[3 * i + ch];
      se += (va - vb) * (va - vb);
      if (vb > 1e-3 * mb[ch]) {
        rel += std::abs(va - vb) / vb;
        ++n;
      }
    }
    double rmse = std::sqrt(se / double(std::max<size_t>(1, validCount)));
    double meanRel = n ? rel / double(n) : 0.0;
    sumRel += meanRel;
    std::printf("%-10s %12.6g %12.6g %10.5f %+10.3f%% %12.6g %9.3f%%\n", names[ch], ma[ch], mb[ch],
                mb[ch] > 0.0 ? ma[ch] / mb[ch] : 0.0,
                mb[ch] > 0.0 ? 100.0 * (ma[ch] / mb[ch] - 1.0) : 0.0, rmse, 100.0 * meanRel);
  }
  std::printf("mean |relative error| over channels: %.3f%%\n", 100.0 * sumRel / 3.0);
  const bool failed = badA > 0 || badB > 0;
  for (auto [path, bad] : {std::pair{&c.a, badA}, {&c.b, badB}})
    if (bad > 0)
      std::printf("%s: %zu of %zu pixels are not finite (NaN or inf), left out of the figures\n",
                  path->c_str(), bad, a.pixelCount());
  if (failed)
    std::fprintf(stderr,
                 "hrad: error: the comparison fails: %zu non-finite pixels in %s, %zu in %s\n",
                 badA, c.a.c_str(), badB, c.b.c_str());
  if (c.errorImage.empty()) return failed ? 1 : 0;
  // Relative error of the luminance per pixel, false colour on a log scale
  std::vector<float> err(a.pixelCount());
  for (size_t i = 0; i < err.size(); ++i) {
    double la = luminance(a.pixel(int(i % size_t(a.width)), int(i / size_t(a.width))));
    double lb = luminance(b.pixel(int(i % size_t(b.width)), int(i / size_t(b.width))));
    err[i] = valid[i] && lb > 1e-3 * luminance(mb) ? float(std::abs(la - lb) / lb)
                                                   : std::numeric_limits<float>::quiet_NaN();
  }
  writePNG(c.errorImage, falseColor(err, a.width, a.height, 1e-3, 1.0, true, "|a-b|/b"), ToneMap{});
  return failed ? 1 : 0;
}

}  // namespace

void addRenderCommand(CLI::App &app, int &exitCode) {
  auto rc = std::make_shared<RenderCommand>();
  CLI::App *render = app.add_subcommand("render", "solve a scene and render a still image");
  render
      ->add_option("scene", rc->scene,
                   "scene (.obj, .gltf, .glb or .json) or a saved solution (.hrad)")
      ->required();
  render
      ->add_option("-o,--output", rc->outputs,
                   "output image, repeatable: .exr (linear radiance) or .png (tone-mapped sRGB)")
      ->required();
  addCameraOptions(render, rc->camera);
  render
      ->add_option("--spp", rc->spp,
                   "samples per pixel (default " + std::to_string(defaultSpp(RenderMode::Gather)) +
                       " for gather, " + std::to_string(defaultSpp(RenderMode::Flat)) +
                       " for flat, " + std::to_string(defaultSpp(RenderMode::Smooth)) +
                       " for smooth)")
      ->check(CLI::Range(1, 65536));
  render->add_option("--mode", rc->mode, "flat, smooth or gather (default)")
      ->check(CLI::IsMember({"flat", "smooth", "gather"}));
  render
      ->add_option("--gather-rays", rc->gatherRays,
                   "gather mode: hemisphere rays per pixel (default " +
                       std::to_string(rc->gatherRays) + "; more: less noise, slower)")
      ->check(CLI::Range(1, 65536));
  render
      ->add_option("--shadow-rays", rc->shadowRays,
                   "gather mode: shadow rays per pixel per emitter (default " +
                       std::to_string(rc->shadowRays) +
                       "; more: smoother "
                       "penumbrae, slower)")
      ->check(CLI::Range(1, 65536));
  render
      ->add_option("--penumbra-rays", rc->penumbraRays,
                   "gather mode: shadow rays in all per pixel per emitter where the first ones "
                   "find a penumbra (default " +
                       std::to_string(rc->penumbraRays) + "; 0: no more than --shadow-rays)")
      ->check(CLI::Range(0, 65536));
  render
      ->add_option("--filter-radius", rc->filterRadius,
                   "gather mode: average the indirect light over (2r+1)^2 pixels of the same "
                   "patch (default " +
                       std::to_string(rc->filterRadius) + "; 0: off)")
      ->check(CLI::Range(0, 16));
  auto *exposure = render->add_option("--exposure", rc->exposure, "PNG exposure in EV (default 0)")
                       ->check(finiteNumber());
  render
      ->add_flag("--auto-exposure", rc->autoExposure, "PNG exposure from the log-average luminance")
      ->excludes(exposure);
  render
      ->add_option("--false-color", rc->falseColor,
                   "PNG outputs show this quantity in false colour (log scale, with a legend): "
                   "irradiance (W/m^2, its luminance) or illuminance (lux)")
      ->check(CLI::IsMember({"irradiance", "illuminance"}));
  render
      ->add_option("--false-color-range", rc->falseColorRange,
                   "LO,HI: the values at the ends of the false-colour scale, in its unit "
                   "(default: the image's range)")
      ->delimiter(',')
      ->expected(2)
      ->check(finiteNumber());
  render->add_option("--false-color-output", rc->falseColorOutput,
                     "write the false colours to this PNG and keep the -o PNGs tone-mapped "
                     "(one solve for both)");
  render->add_option("--layers", rc->layers, "extra EXR layers: irradiance,id,depth,normal")
      ->delimiter(',');
  render->add_flag("--half", rc->half, "EXR in 16-bit half floats (ids and depth stay 32-bit)");
  render->add_option("--stats", rc->statsJson, "write counts, timings, rays and memory as JSON");
  render->add_flag("--view-independent", rc->viewIndependent,
                   "refine every surface of the scene alike (default: refine for what the camera "
                   "sees, directly or by reflection, and leave the rest coarse; not for a saved "
                   "solution, which is rendered as it was refined)");
  addSolveOptions(render, rc->solve);
  render->callback([rc, &exitCode]() { runRender(*rc, exitCode); });

  auto cc = std::make_shared<CompareCommand>();
  CLI::App *compare =
      app.add_subcommand("compare", "compare two EXR images (a against reference b)");
  compare->add_option("a", cc->a, "image to check (.exr)")->required();
  compare->add_option("b", cc->b, "reference image (.exr)")->required();
  compare->add_option("--error-image", cc->errorImage,
                      "PNG: per-pixel relative luminance error in false colour (log scale)");
  compare->callback([cc, &exitCode]() { exitCode = runCompare(*cc); });
}

}  // namespace hrad::cli
