// Fixtures of the solver tests that compare solvers and files: a small open room with two
// emitters, fast options, and the arrays and bytes they compare.
#pragma once

#include "radiosity/solver.h"
#include "scene/readers.h"
#include "test_util.h"

#include <doctest/doctest.h>

#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

namespace hrad::test {

using V = glm::dvec3;

// Light over a floor, with an occluder and a red and a green wall (an open room).
inline std::string roomScene() {
  ObjBuilder b;
  b.material("light", V(0.0), V(10.0, 8.0, 6.0));
  b.material("lamp2", V(0.0), V(0.0));
  b.material("white", V(0.7));
  b.material("red", V(0.6, 0.1, 0.1));
  b.material("green", V(0.1, 0.5, 0.1));
  b.rect("white", V(-2, 0, -2), V(0, 0, 4), V(4, 0, 0));          // floor, faces +y
  b.rect("light", V(-0.4, 2, -0.4), V(0.8, 0, 0), V(0, 0, 0.8));  // faces -y
  b.rect("lamp2", V(1.5, 1, -0.3), V(0, 0, 0.6), V(0, 0.6, 0));   // on the green wall, faces -x
  b.rect("white", V(-0.5, 1, -0.5), V(1, 0, 0), V(0, 0, 1));      // occluder bottom, faces -y
  b.rect("red", V(-2, 0, -2), V(0, 2, 0), V(0, 0, 4));            // x = -2, faces +x
  b.rect("green", V(2, 0, -2), V(0, 0, 4), V(0, 2, 0));           // x = 2, faces -x
  return b.write("toolbox_room");
}

inline SolverOptions testOptions() {
  SolverOptions o;
  o.eps = 2e-3;
  o.minArea = 1e-4;
  o.visibilitySamples = 2;
  o.tolerance = 1e-6;
  return o;
}

inline std::vector<RGB> radiosities(const Solver &s) {
  std::vector<RGB> out;
  for (uint32_t id = 0; id < s.hierarchy().size(); ++id) out.push_back(s.radiosity(id));
  return out;
}

inline double meanLeafLuminance(const Solver &s) {
  double sum = 0.0, area = 0.0;
  for (uint32_t id : s.hierarchy().leaves()) {
    sum += s.hierarchy()[id].area * luminance(s.radiosity(id));
    area += s.hierarchy()[id].area;
  }
  return sum / area;
}

inline uint32_t materialId(const Scene &scene, const std::string &name) {
  for (uint32_t m = 0; m < scene.materials.size(); ++m)
    if (scene.materials[m].name == name) return m;
  FAIL("no material " << name);
  return 0;
}

inline std::string readBytes(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

inline void writeBytes(const std::string &path, const std::string &bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

inline std::string tempPath(const std::string &name) {
  return (tempDir() / name).string();
}

// Two closed cubes of side 2, [0, 2] and [2, 4] in x, whose shared wall x = 2 is one thin-glass
// pane (two-sided: its front faces the lit room, its reversed copy the other): the lit room's
// ceiling emits, its other faces reflect `rho`; the far room's faces reflect `farRho`. The pane
// reflects `paneRho` and transmits `tau`. Returns the JSON scene's path.
inline std::string glassRooms(const std::string &name, double rho, double farRho, double paneRho,
                              const RGB &tau) {
  ObjBuilder b;
  b.material("lamp", V(rho), V(1.0, 1.0, 1.0));
  b.material("near", V(rho));
  b.material("far", V(farRho));
  b.material("pane", V(paneRho));
  const double s = 2.0;
  auto room = [&](double x0, const std::string &m, const std::string &ceiling, bool lit) {
    b.rect(m, V(x0, 0, 0), V(0, 0, s), V(s, 0, 0));        // floor, +y
    b.rect(ceiling, V(x0, s, 0), V(s, 0, 0), V(0, 0, s));  // ceiling, -y
    b.rect(m, V(x0, 0, 0), V(s, 0, 0), V(0, s, 0));        // z = 0, +z
    b.rect(m, V(x0, 0, s), V(0, s, 0), V(s, 0, 0));        // z = s, -z
    if (lit)
      b.rect(m, V(x0, 0, 0), V(0, s, 0), V(0, 0, s));  // x = x0, +x
    else
      b.rect(m, V(x0 + s, 0, 0), V(0, 0, s), V(0, s, 0));  // x = x0 + s, -x
  };
  room(0.0, "near", "lamp", true);
  room(s, "far", "far", false);
  b.rect("pane", V(s, 0, 0), V(0, 0, s), V(0, s, 0));  // x = 2, facing -x (the lit room)
  b.write(name);
  std::ostringstream json;
  json.precision(17);
  json << R"({"hrad_scene": 1, "geometry": [{"file": ")" << name << R"(.obj"}],
    "materials": {"pane": {"reflectance": )"
       << paneRho << R"(, "transmittance": [)" << tau.r << ", " << tau.g << ", " << tau.b
       << R"(], "two_sided": true}}})";
  return writeFile(name + ".json", json.str());
}

}  // namespace hrad::test
