// Helpers shared by the test executables: scenes written to a private temporary folder.
#pragma once

#include <stdlib.h>
#include <unistd.h>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace hrad::test {

// A fresh folder under the system temp dir, removed when the process ends.
inline const std::filesystem::path &tempDir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("hrad-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  static const struct Cleanup {
    ~Cleanup() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } cleanup;
  return dir;
}

// Writes `content` to tempDir()/name and returns the full path.
inline std::string writeFile(const std::string &name, const std::string &content) {
  std::filesystem::path p = tempDir() / name;
  std::filesystem::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary);
  out << content;
  return p.string();
}

inline std::string sourceDir() {
  return HRAD_SOURCE_DIR;
}

// A fresh directory under the system temp dir for one test, removed when it ends.
class TempDir {
 public:
  explicit TempDir(const std::string &prefix = "hrad-test") {
    std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed: " + tmpl);
    dir_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  TempDir(const TempDir &) = delete;
  TempDir &operator=(const TempDir &) = delete;

  std::string path(const std::string &name) const { return (dir_ / name).string(); }
  // Writes `content` to name (creating its folders) and returns the full path
  std::string write(const std::string &name, const std::string &content) const {
    std::filesystem::path p = dir_ / name;
    std::filesystem::create_directories(p.parent_path());
    std::ofstream out(p, std::ios::binary);
    out << content;
    return p.string();
  }
  // Copies tests/data/dataFile into the directory and returns its path
  std::string copy(const std::string &dataFile) const {
    std::filesystem::path to = dir_ / dataFile;
    std::filesystem::copy_file(std::filesystem::path(HRAD_SOURCE_DIR) / "tests" / "data" / dataFile,
                               to);
    return to.string();
  }

 private:
  std::filesystem::path dir_;
};

}  // namespace hrad::test

#include <glm/glm.hpp>
#include <map>
#include <sstream>
#include <vector>

namespace hrad::test {

// Builds an OBJ + MTL pair in memory: materials by name (Kd, Ke), polygons by vertex lists.
class ObjBuilder {
 public:
  void material(const std::string &name, glm::dvec3 kd, glm::dvec3 ke = glm::dvec3(0.0)) {
    std::ostringstream m;
    m.precision(17);
    m << "newmtl " << name << "\nKd " << kd.x << ' ' << kd.y << ' ' << kd.z << "\nKe " << ke.x
      << ' ' << ke.y << ' ' << ke.z << "\n";
    mtl_ += m.str();
  }
  void polygon(const std::string &material, const std::vector<glm::dvec3> &verts) {
    std::ostringstream o;
    o.precision(17);
    o << "usemtl " << material << "\n";
    for (const auto &v : verts)
      o << "v " << v.x * scale_ << ' ' << v.y * scale_ << ' ' << v.z * scale_ << "\n";
    o << "f";
    for (size_t i = 0; i < verts.size(); ++i) o << ' ' << (nv_ + 1 + int(i));
    o << "\n";
    nv_ += int(verts.size());
    obj_ += o.str();
  }
  // Axis-aligned rectangle in a plane: corners o, o+u, o+u+v, o+v (front: u x v).
  void rect(const std::string &material, glm::dvec3 o, glm::dvec3 u, glm::dvec3 v) {
    polygon(material, {o, o + u, o + u + v, o + v});
  }
  void setScale(double s) { scale_ = s; }
  // Writes name.obj and name.mtl into the test temp dir; returns the OBJ path.
  std::string write(const std::string &name) const {
    writeFile(name + ".mtl", mtl_);
    return writeFile(name + ".obj", "mtllib " + name + ".mtl\n" + obj_);
  }

 private:
  std::string obj_, mtl_;
  int nv_ = 0;
  double scale_ = 1.0;
};

// A closed box [0,s]^3 whose six faces face inwards, each split into n x n quads.
// The closed box of addClosedBox below with the material of each quad chosen by
// material(face, i, j) (faces in its order: floor, ceiling, z=0, z=s, x=0, x=s)
template <class MaterialOf>
void addClosedBoxOf(ObjBuilder &b, MaterialOf material, double s, int n) {
  using V = glm::dvec3;
  struct Face {
    V o, u, v;
  };
  const Face faces[6] = {
      {V(0, 0, 0), V(0, 0, s), V(s, 0, 0)},  // floor y=0, normal +y
      {V(0, s, 0), V(s, 0, 0), V(0, 0, s)},  // ceiling y=s, normal -y
      {V(0, 0, 0), V(s, 0, 0), V(0, s, 0)},  // z=0, normal +z
      {V(0, 0, s), V(0, s, 0), V(s, 0, 0)},  // z=s, normal -z
      {V(0, 0, 0), V(0, s, 0), V(0, 0, s)},  // x=0, normal +x
      {V(s, 0, 0), V(0, 0, s), V(0, s, 0)},  // x=s, normal -x
  };
  for (int k = 0; k < 6; ++k)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const Face &f = faces[k];
        b.rect(material(k, i, j), f.o + f.u * (double(i) / n) + f.v * (double(j) / n),
               f.u / double(n), f.v / double(n));
      }
}

inline void addClosedBox(ObjBuilder &b, const std::string &material, double s, int n) {
  addClosedBoxOf(
      b, [&](int, int, int) { return material; }, s, n);
}

}  // namespace hrad::test

namespace hrad::test {
// |a - b| / max(|a|, |b|): doctest's Approx adds 1 to the scale, which makes small values pass.
inline double relDiff(double a, double b) {
  double m = std::max(std::abs(a), std::abs(b));
  return m > 0.0 ? std::abs(a - b) / m : 0.0;
}

// Deterministic uniform numbers in [0, 1) for randomised tests (a 64-bit LCG, top 53 bits).
class Uniform {
 public:
  explicit Uniform(uint64_t seed) : state_(seed) {}
  double operator()() {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    return double(state_ >> 11) * 0x1.0p-53;
  }

 private:
  uint64_t state_;
};
}  // namespace hrad::test
