#include "render/camera.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>

namespace hrad {

PinholeCamera::PinholeCamera(const Camera &params, int width, int height)
    : eye_(params.eye),
      width_(width > 0 ? width : params.width),
      height_(height > 0 ? height : params.height) {
  std::string what = params.name.empty() ? "camera" : "camera '" + params.name + "'";
  if (width_ <= 0 || height_ <= 0)
    throw Error(params.loc, what + ": resolution must be positive (got " + std::to_string(width_) +
                                "x" + std::to_string(height_) + ")");
  if (!(params.vfovDeg > 0.0 && params.vfovDeg < 180.0))
    throw Error(params.loc, what + ": vertical field of view must be in (0, 180) degrees (got " +
                                std::to_string(params.vfovDeg) + ")");
  Vec3 view = params.target - params.eye;
  if (!isFinite(view) || !isFinite(params.up) || glm::length(view) == 0.0)
    throw Error(params.loc, what + ": eye and target must be distinct finite points");
  forward_ = glm::normalize(view);
  Vec3 side = glm::cross(forward_, params.up);
  if (glm::length(side) <= 1e-9 * glm::length(params.up))
    throw Error(params.loc, what + ": up vector is zero or parallel to the view direction");
  right_ = glm::normalize(side);
  up_ = glm::cross(right_, forward_);
  tanHalfVfov_ = std::tan(0.5 * params.vfovDeg * kPi / 180.0);
  aspect_ = double(width_) / double(height_);
}

Ray PinholeCamera::generateRay(double px, double py) const {
  double sx = (2.0 * px / width_ - 1.0) * tanHalfVfov_ * aspect_;
  double sy = (1.0 - 2.0 * py / height_) * tanHalfVfov_;
  return {eye_, glm::normalize(forward_ + sx * right_ + sy * up_)};
}

std::optional<Vec2> PinholeCamera::project(const Vec3 &p) const {
  Vec3 d = p - eye_;
  double z = glm::dot(d, forward_);
  if (!(z > 0.0)) return std::nullopt;
  double sx = glm::dot(d, right_) / z, sy = glm::dot(d, up_) / z;
  return Vec2(0.5 * width_ * (1.0 + sx / (tanHalfVfov_ * aspect_)),
              0.5 * height_ * (1.0 - sy / tanHalfVfov_));
}

namespace {

// frameBounds' view along `dir` (from the centre towards the eye)
Camera frameFrom(const Bounds3 &bounds, double aspect, const Vec3 &dir) {
  HRAD_CHECK(aspect > 0.0);
  Camera cam;
  cam.name = "auto";
  cam.vfovDeg = 40.0;
  bool usable = !bounds.empty() && isFinite(bounds.lo) && isFinite(bounds.hi);
  Vec3 center = usable ? bounds.center() : Vec3(0.0);
  double radius = usable ? 0.5 * bounds.extent() : 0.0;
  if (!(radius > 0.0)) radius = 1.0;

  // Distance at which the sphere's tangent cone fits the narrower field of view
  double halfV = 0.5 * cam.vfovDeg * kPi / 180.0;
  double halfH = std::atan(std::tan(halfV) * aspect);
  double distance = radius / std::sin(std::min(halfV, halfH));
  cam.eye = center + distance * glm::normalize(dir);
  cam.target = center;
  cam.up = Vec3(0.0, 1.0, 0.0);
  return cam;
}

// What a grid of the camera's rays meets: the share of all rays that meet the front of a
// surface, and the share of those that meet any surface.
struct Seen {
  double front = 0.0, frontOfHits = 0.0;
};
Seen look(const Visibility &vis, const Camera &params, double aspect) {
  constexpr int kW = 32, kH = 24;
  const int w = std::max(1, int(std::lround(kH * aspect)));
  PinholeCamera cam(params, std::min(w, 4 * kW), kH);
  int front = 0, hits = 0;
  for (int j = 0; j < cam.height(); ++j)
    for (int i = 0; i < cam.width(); ++i) {
      const Ray ray = cam.generateRay(i + 0.5, j + 0.5);
      const RayHit hit = vis.intersect(ray.origin, ray.dir);
      hits += hit.hit;
      front += hit.hit && hit.frontFace;
    }
  Seen seen;
  seen.front = double(front) / double(cam.width() * cam.height());
  seen.frontOfHits = hits > 0 ? double(front) / double(hits) : 0.0;
  return seen;
}

}  // namespace

Camera frameBounds(const Bounds3 &bounds, double aspect) {
  return frameFrom(bounds, aspect, Vec3(0.3, 0.4, 1.0));
}

Camera frameScene(const Visibility &vis, const Bounds3 &bounds, double aspect) {
  const Camera framed = frameBounds(bounds, aspect);
  const bool usable =
      !bounds.empty() && isFinite(bounds.lo) && isFinite(bounds.hi) && bounds.extent() > 0.0;
  if (!usable) return framed;
  // From outside: frameBounds' direction, else the best of it turned by 90, 180 and 270
  // degrees about +y, if most of what it sees are front faces
  const Seen seen = look(vis, framed, aspect);
  if (seen.frontOfHits >= 0.5) return framed;
  std::optional<Camera> turned;
  double turnedShare = 0.5;
  for (const Vec3 &dir : {Vec3(1.0, 0.4, -0.3), Vec3(-0.3, 0.4, -1.0), Vec3(-1.0, 0.4, 0.3)}) {
    const Camera outside = frameFrom(bounds, aspect, dir);
    const double share = look(vis, outside, aspect).frontOfHits;
    if (share >= turnedShare) turned = outside, turnedShare = share;
  }
  if (turned) return *turned;
  // From inside, across the bounds along +x, -x, +z or -z
  Camera best = framed;
  double bestShare = seen.front;
  const Vec3 c = bounds.center(), size = bounds.hi - bounds.lo;
  const Vec3 eyeLevel = c + Vec3(0.0, 0.1 * size.y, 0.0);
  for (const Vec3 &axis : {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 0, 1), Vec3(0, 0, -1)}) {
    const Vec3 offset = 0.4 * glm::dot(size, glm::abs(axis)) * axis;
    if (!(glm::length(offset) > 0.0)) continue;
    Camera inside = framed;
    inside.eye = eyeLevel - offset;
    inside.target = c + offset;
    inside.vfovDeg = 60.0;
    const double share = look(vis, inside, aspect).front;
    if (share > bestShare) best = inside, bestShare = share;
  }
  return best;
}

}  // namespace hrad
