// Loads a scene as every command does (OBJ/glTF/JSON reading, patches, contact splitting,
// emitter backs) and reports the time; optionally writes everything the load produced (the
// patches with every field in hexadecimal floating point, the input mesh, the diagnostics) so
// that two builds, or two thread counts, can be compared byte for byte with cmp.
//   bench_load SCENE [--threads N] [--dump FILE]
// See docs/benchmarks.md ("Loading and checking large models").
#include "core/error.h"
#include "scene/scene.h"

#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

namespace {

void put(std::FILE *f, double v) {
  std::fprintf(f, " %a", v);
}
void put(std::FILE *f, const hrad::Vec2 &v) {
  put(f, v.x), put(f, v.y);
}
void put(std::FILE *f, const hrad::Vec3 &v) {
  put(f, v.x), put(f, v.y), put(f, v.z);
}

void dump(const hrad::Scene &scene, std::FILE *f) {
  std::fprintf(f, "positions %zu\n", scene.input.positions.size());
  for (const hrad::Vec3 &p : scene.input.positions) put(f, p), std::fputc('\n', f);
  std::fprintf(f, "uvs %zu\n", scene.input.uvs.size());
  for (const hrad::Vec2 &t : scene.input.uvs) put(f, t), std::fputc('\n', f);
  std::fprintf(f, "faces %zu\n", scene.input.faces.size());
  for (const hrad::InputFace &face : scene.input.faces) {
    std::fprintf(f, "m%u o%u %s:%d:%d v", face.material, face.object, face.loc.file.c_str(),
                 face.loc.line, face.loc.column);
    for (uint32_t v : face.vertices) std::fprintf(f, " %u", v);
    std::fprintf(f, " t");
    for (uint32_t t : face.uvs) std::fprintf(f, " %u", t);
    std::fputc('\n', f);
  }
  std::fprintf(f, "materials %zu objects %zu\n", scene.materials.size(), scene.objects.size());
  for (const hrad::Material &m : scene.materials) {
    std::fprintf(f, "%s", m.name.c_str());
    put(f, m.reflectance.r), put(f, m.reflectance.g), put(f, m.reflectance.b);
    put(f, m.emission.r), put(f, m.emission.g), put(f, m.emission.b);
    std::fprintf(f, " %d %d\n", int(m.twoSided), int(m.emitterBack));
  }
  for (const std::string &o : scene.objects) std::fprintf(f, "%s\n", o.c_str());
  std::fprintf(f, "bounds");
  put(f, scene.bounds.lo), put(f, scene.bounds.hi);
  std::fprintf(f, "\npatches %zu\n", scene.patches.size());
  for (const hrad::Patch &p : scene.patches) {
    std::fprintf(f, "m%u o%u f%u r%d %s:%d:%d\n v", p.material, p.object, p.face, int(p.reversed),
                 p.loc.file.c_str(), p.loc.line, p.loc.column);
    for (const hrad::Vec3 &v : p.vertices) put(f, v);
    std::fprintf(f, "\n uv");
    for (const hrad::Vec2 &t : p.uvs) put(f, t);
    put(f, p.uvOrigin), put(f, p.uvDx), put(f, p.uvDy);
    std::fprintf(f, "\n frame");
    put(f, p.normal), put(f, p.origin), put(f, p.tangent), put(f, p.bitangent);
    std::fprintf(f, "\n q");
    for (const hrad::Vec2 &q : p.polygon) put(f, q);
    put(f, p.bounds2.lo), put(f, p.bounds2.hi), put(f, p.area);
    std::fputc('\n', f);
  }
  std::fprintf(f, "diagnostics %zu\n", scene.diagnostics.size());
  for (const hrad::Diagnostic &d : scene.diagnostics) {
    std::fprintf(f, "%d %s %s:%d:%d [%s] %lld", int(d.severity), d.code.c_str(), d.loc.file.c_str(),
                 d.loc.line, d.loc.column, d.object.c_str(), static_cast<long long>(d.face));
    put(f, d.value);
    std::fprintf(f, " %s\n", d.message.c_str());
  }
}

}  // namespace

int main(int argc, char **argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SCENE [--threads N] [--dump FILE]\n", argv[0]);
    return 2;
  }
  std::string dumpPath;
  int threads = 0;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--dump") == 0) dumpPath = argv[i + 1];
    if (std::strcmp(argv[i], "--threads") == 0) threads = std::atoi(argv[i + 1]);
  }
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  size_t(threads));
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const hrad::Scene scene = hrad::loadScene(argv[1]);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("loaded %zu faces into %zu patches in %.3f s\n", scene.input.faces.size(),
                scene.patches.size(), s);
    if (!dumpPath.empty()) {
      std::FILE *f = std::fopen(dumpPath.c_str(), "w");
      if (!f) {
        std::fprintf(stderr, "cannot write %s\n", dumpPath.c_str());
        return 1;
      }
      dump(scene, f);
      std::fclose(f);
    }
  } catch (const hrad::Error &e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
