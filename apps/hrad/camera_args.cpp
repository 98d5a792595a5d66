#include "camera_args.h"
#include "solve_args.h"

#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "render/importance.h"

#include <cmath>
#include <sstream>

namespace hrad::cli {

void addCameraOptions(CLI::App *cmd, CameraArgs &a) {
  cmd->add_option("--camera", a.camera, "a camera of the scene file, by name");
  cmd->add_option("--width", a.width, "image width in pixels")->check(CLI::Range(1, 32768));
  cmd->add_option("--height", a.height, "image height in pixels")->check(CLI::Range(1, 32768));
  cmd->add_option("--eye", a.eye, "camera position X,Y,Z (overrides the scene's camera)");
  cmd->add_option("--target", a.target, "camera target X,Y,Z");
  cmd->add_option("--up", a.up, "camera up direction X,Y,Z");
  cmd->add_option("--fov", a.fov, "vertical field of view in degrees")
      ->check(finiteNumber())
      ->check(CLI::Range(0.001, 179.999));
}

void checkImageFits(const PinholeCamera &camera, double bytesPerPixel) {
  const double memory = double(physicalMemoryBytes());
  const double pixels = double(camera.width()) * double(camera.height());
  if (memory <= 0.0 || pixels * bytesPerPixel <= memory) return;
  throw Error("--width " + std::to_string(camera.width()) + " --height " +
              std::to_string(camera.height()) + " needs at least " +
              numberText(pixels * bytesPerPixel / double(1ull << 30)) +
              " GiB for the image, more than this machine's " +
              numberText(memory / double(1ull << 30)) + " GiB of memory: give a smaller size");
}

Vec3 parseVec3(const std::string &text, const char *option) {
  std::stringstream ss(text);
  std::string field;
  Vec3 v(0.0);
  int k = 0;
  bool ok = true;
  while (ok && std::getline(ss, field, ',')) {
    char *end = nullptr;
    double x = std::strtod(field.c_str(), &end);
    ok = k < 3 && end != field.c_str() && !*end && std::isfinite(x);
    if (ok) v[k++] = x;
  }
  if (!ok || k != 3)
    throw Error(std::string(option) + " expects X,Y,Z (three numbers), got '" + text + "'");
  return v;
}

bool usesAutoCamera(const CameraArgs &a, const Scene &scene) {
  return a.camera.empty() && !scene.render.camera && scene.cameras.empty();
}

PinholeCamera resolveCamera(const CameraArgs &a, const Scene &scene, const Visibility *vis) {
  const Camera cam = resolveCameraRecord(a, scene, vis);
  return PinholeCamera(cam, cam.width, cam.height);
}

Camera resolveCameraRecord(const CameraArgs &a, const Scene &scene, const Visibility *vis) {
  auto find = [&](const std::string &name) {
    if (const Camera *cam = scene.findCamera(name)) return *cam;
    std::string names;
    for (const Camera &cam : scene.cameras) names += (names.empty() ? "" : ", ") + cam.name;
    throw Error(FileLoc{scene.path}, "no camera named '" + name + "' in the scene (cameras: " +
                                         (names.empty() ? "none" : names) + ")");
  };
  std::optional<Camera> picked;
  if (!a.camera.empty())
    picked = find(a.camera);
  else if (scene.render.camera)
    picked = find(*scene.render.camera);
  else if (!scene.cameras.empty())
    picked = scene.cameras.front();

  int fw = 512, fh = 512;
  if (picked && picked->width > 0 && picked->height > 0)
    fw = picked->width, fh = picked->height;
  else if (scene.render.width && scene.render.height)
    fw = *scene.render.width, fh = *scene.render.height;
  int w = fw, h = fh;
  if (a.width && a.height)
    w = *a.width, h = *a.height;
  else if (a.width)
    w = *a.width, h = std::max(1, int(std::lround(double(*a.width) * fh / fw)));
  else if (a.height)
    h = *a.height, w = std::max(1, int(std::lround(double(*a.height) * fw / fh)));

  const double aspect = double(w) / double(h);
  Camera cam =
      picked ? *picked
             : (vis ? frameScene(*vis, scene.bounds, aspect) : frameBounds(scene.bounds, aspect));
  if (a.eye) cam.eye = parseVec3(*a.eye, "--eye");
  if (a.target) cam.target = parseVec3(*a.target, "--target");
  if (a.up) cam.up = parseVec3(*a.up, "--up");
  if (a.fov) cam.vfovDeg = *a.fov;
  cam.width = w, cam.height = h;
  return cam;
}

void addImportanceView(const Solver &solver, const Camera &record, ViewImportance &out) {
  const PinholeCamera camera(record, record.width, record.height);
  addViewImportance(solver.scene(), solver.visibility(), record, camera, out);
}

std::string describeView(const Camera &v) {
  char text[512];
  std::snprintf(text, sizeof text,
                "'%s' (eye %g,%g,%g, target %g,%g,%g, up %g,%g,%g, fov %g, %d x %d)",
                v.name.c_str(), v.eye.x, v.eye.y, v.eye.z, v.target.x, v.target.y, v.target.z,
                v.up.x, v.up.y, v.up.z, v.vfovDeg, v.width, v.height);
  return text;
}

void refineForCameras(Solver &solver, const std::vector<std::string> &names) {
  if (names.empty()) return;
  ViewImportance views;
  for (const std::string &name : names) {
    CameraArgs args;
    args.camera = name;
    addImportanceView(solver, resolveCameraRecord(args, solver.scene()), views);
  }
  std::string list;
  for (const Camera &v : views.views) list += (list.empty() ? "" : ", ") + describeView(v);
  solver.setViewImportance(std::move(views));
  logInfo("refining for what " + list + " sees (view importance)");
}

void warnIfOtherView(const Solver &solver, const Camera &view, const std::string &path) {
  const std::vector<Camera> &views = solver.state().views;
  if (views.empty()) return;
  for (const Camera &v : views)
    if (sameView(v, view)) return;
  std::string list;
  for (const Camera &v : views) list += (list.empty() ? "" : ", ") + describeView(v);
  logWarning(path + " was refined for what " + list + " sees, not for the view " +
             describeView(view) +
             ": what only this view sees may be coarse (solve the scene for it, or with "
             "--view-independent)");
}

}  // namespace hrad::cli
