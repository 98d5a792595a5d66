// Camera options shared by the commands that make images (render, mesh --image, bake views).
#pragma once

#include "radiosity/solver.h"
#include "render/camera.h"
#include "scene/scene.h"

#include <CLI/CLI.hpp>

#include <optional>
#include <string>
#include <vector>

namespace hrad::cli {

struct CameraArgs {
  std::string camera;  // a camera of the scene file, by name
  std::optional<int> width, height;
  std::optional<double> fov;
  std::optional<std::string> eye, target, up;
};

void addCameraOptions(CLI::App *cmd, CameraArgs &args);

// The camera by precedence: --camera NAME, the scene's render.camera, its first camera, else a
// view of the scene (frameScene with `vis`, which looks into a closed room from inside; without
// it frameBounds' view from outside); then --eye/--target/--up/--fov override its fields. The
// size: the command line, else the camera's, else the scene's render settings, else 512 x 512
// (when only one of width and height is given, the other keeps the fallback's aspect ratio).
PinholeCamera resolveCamera(const CameraArgs &args, const Scene &scene,
                            const Visibility *vis = nullptr);
// The same camera as a record (name, eye, target, up, fov), with the resolved width and height
Camera resolveCameraRecord(const CameraArgs &args, const Scene &scene,
                           const Visibility *vis = nullptr);
// True when neither the command line nor the scene names a camera (resolveCamera then frames
// the scene itself, and does better once it is given the scene's visibility).
bool usesAutoCamera(const CameraArgs &args, const Scene &scene);

// Adds the view `record` (a resolved camera, with its size) to `out`: its primary rays through
// the solver's scene (render/importance.h).
void addImportanceView(const Solver &solver, const Camera &record, ViewImportance &out);
// Sets the solver to refine for the scene's cameras named in `names` (each at its own size, else
// the scene's render size, else 512 x 512), and says so on stderr (unless quiet). Throws
// hrad::Error naming the scene's cameras when one is not among them. No names: nothing changes.
void refineForCameras(Solver &solver, const std::vector<std::string> &names);
// "'main' (eye X,Y,Z, target X,Y,Z, up X,Y,Z, fov F, W x H)" for messages
std::string describeView(const Camera &view);
// Warns when a saved solution was refined for views (SolverState::views) and `view` is not one
// of them (sameView): what it sees may be coarse. `path` names the solution file.
void warnIfOtherView(const Solver &solver, const Camera &view, const std::string &path);

// Throws hrad::Error (naming --width and --height) when an image of the camera's size, at
// bytesPerPixel (a lower bound of what the command keeps per pixel), cannot fit in memory.
void checkImageFits(const PinholeCamera &camera, double bytesPerPixel);

// "X,Y,Z" as three finite numbers; `option` names the option in the error message.
Vec3 parseVec3(const std::string &text, const char *option);

}  // namespace hrad::cli
