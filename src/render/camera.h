// Pinhole camera: raster positions to world-space rays, and back.
//
// Conventions (those of the Cornell box reference): right-handed world, image x axis (to the
// right) = normalize(cross(forward, up)), image y axis pointing down, top row first. So a camera
// looking along +z with up +y sees +x on the image LEFT. Raster space: px in [0, width),
// py in [0, height); the centre of pixel (i, j) is (i + 0.5, j + 0.5); (width/2, height/2) is on
// the optical axis. Square pixels: the horizontal field of view follows from the aspect ratio.
// The parameter record is hrad::Camera (scene/scene.h), so a scene's camera (eye, target, up,
// vertical fov in degrees) is used exactly as written.
#pragma once

#include "core/math.h"
#include "scene/scene.h"
#include "visibility/visibility.h"

#include <optional>

namespace hrad {

struct Ray {
  Vec3 origin{0.0};
  Vec3 dir{0.0, 0.0, 1.0};  // unit length
};

class PinholeCamera {
 public:
  // Uses params.width/height unless width/height (> 0) are given. Throws hrad::Error at
  // params.loc if eye == target, up is parallel to the view direction, vfov is not in (0, 180)
  // or the resolution is not positive.
  explicit PinholeCamera(const Camera &params, int width = 0, int height = 0);

  // The ray from the eye through raster point (px, py).
  Ray generateRay(double px, double py) const;
  // The raster position of a world point, or nothing if it is not in front of the eye.
  std::optional<Vec2> project(const Vec3 &p) const;

  int width() const { return width_; }
  int height() const { return height_; }
  const Vec3 &eye() const { return eye_; }
  const Vec3 &forward() const { return forward_; }  // unit
  const Vec3 &right() const { return right_; }      // unit, image +x
  const Vec3 &up() const { return up_; }            // unit, image -y, orthogonal to forward
  double tanHalfVfov() const { return tanHalfVfov_; }

 private:
  Vec3 eye_, forward_, right_, up_;
  int width_ = 0, height_ = 0;
  double tanHalfVfov_ = 0.0, aspect_ = 1.0;
};

// A camera framing bounds when the scene gives none: looks at the centre from the direction
// (0.3, 0.4, 1) (slightly from above and the side, +y up), far enough that the bounding sphere
// fits both fields of view. vfov 40 degrees; aspect = width / height > 0. Width and height are
// left 0 (the caller's resolution applies). Empty or degenerate bounds use a unit sphere.
Camera frameBounds(const Bounds3 &bounds, double aspect);

// A camera for a scene that gives none, chosen by what a grid of its rays meets (24 rows, 32
// columns at 4:3): frameBounds' view if at least half of the rays that meet a surface meet its
// front; else the best such of that view turned by 90, 180 and 270 degrees about +y (a box
// open on one side is seen through the opening); else, when every view from outside sees
// mostly back faces (a closed room), the view from inside whose rays meet most front faces, of
// four from a point a tenth of the height above the centre and 0.4 of the width or depth off
// it, looking across at 60 degrees along +x, -x, +z or -z. Name "auto".
Camera frameScene(const Visibility &vis, const Bounds3 &bounds, double aspect);

}  // namespace hrad
