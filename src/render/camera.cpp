#include "render/camera.h"

#include "core/error.h"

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

Camera frameBounds(const Bounds3 &bounds, double aspect) {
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
  cam.eye = center + distance * glm::normalize(Vec3(0.3, 0.4, 1.0));
  cam.target = center;
  cam.up = Vec3(0.0, 1.0, 0.0);
  return cam;
}

}  // namespace hrad
