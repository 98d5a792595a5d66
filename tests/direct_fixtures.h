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

inline double lux(const RGB &E) {
  return light::photometricFromRadiometric(E);
}

}  // namespace hrad::test
