// What the tests of direct light (luminaires, sun, sky) share: a JSON scene over one OBJ, quick
// solver options and illuminance in lux.
#pragma once

#include "test_util.h"

#include "light/photometry.h"
#include "radiosity/solver.h"
#include "scene/scene.h"

#include <string>

namespace hrad::test {

// A JSON scene `name`.json over `obj`.obj with `extra` members after its geometry
inline Scene loadJson(const std::string &name, const std::string &obj, const std::string &extra) {
  return loadScene(writeFile(name + ".json", "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"" +
                                                 obj + ".obj\"}]" + extra + "}"));
}

inline SolverOptions fastOptions() {
  SolverOptions o;
  o.eps = 1e-3;
  o.minArea = 1e-4;
  return o;
}

// A closed box room [0, 4] x [0, 3] x [0, 4] facing in, with a window x in [1.5, 2.5], y in
// [1, 2] in the wall z = 0; the sky is on the side z < 0
inline void writeWindowRoom(const std::string &name, double rho) {
  using V = glm::dvec3;
  ObjBuilder b;
  b.material("floor", V(rho));
  b.material("wall", V(rho));
  const double s = 4.0, h = 3.0;
  b.rect("floor", V(0, 0, 0), V(0, 0, s), V(s, 0, 0));
  b.rect("wall", V(0, h, 0), V(s, 0, 0), V(0, 0, s));  // ceiling, down
  b.rect("wall", V(0, 0, s), V(0, h, 0), V(s, 0, 0));  // z = s, -z
  b.rect("wall", V(0, 0, 0), V(0, h, 0), V(0, 0, s));  // x = 0, +x
  b.rect("wall", V(s, 0, 0), V(0, 0, s), V(0, h, 0));  // x = s, -x
  // The wall z = 0 (facing +z) around the window
  b.rect("wall", V(0, 0, 0), V(s, 0, 0), V(0, 1, 0));
  b.rect("wall", V(0, 2, 0), V(s, 0, 0), V(0, 1, 0));
  b.rect("wall", V(0, 1, 0), V(1.5, 0, 0), V(0, 1, 0));
  b.rect("wall", V(2.5, 1, 0), V(1.5, 0, 0), V(0, 1, 0));
  b.write(name);
}

inline double lux(const RGB &E) {
  return light::photometricFromRadiometric(E);
}

}  // namespace hrad::test
