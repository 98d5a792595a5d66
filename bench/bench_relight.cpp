// bench_relight: relighting a saved solution against solving the scene (default: the Cornell box).
//
//   bench_relight [scene] [--repeat N]
//
// Figures (each timing is the minimum over --repeat runs, default 3: the machine is shared):
//   solve: Solver::solve() at the default options (the "high" preset), wall seconds;
//   save / load: saveSolution and loadSolution(path, scene) of that solution, and the file size;
//   relight: on the loaded solution, every emitter's Ke scaled by 2 and then set to a warmer
//     colour, each followed by Solver::iterateOnly() (what hrad relight does after loading);
//   ratio: solve / relight, and solve / (load + relight).
// The relit radiosities are checked against the live solver relit the same way (bit-identical).
#include "bench_util.h"
#include "core/stats.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"

#include <unistd.h>
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>

using namespace hrad;

namespace {

using bench::cpuModel;
using bench::minSeconds;

// Scales every emitting material by 2, then sets it to a warm white, re-solving after each.
void relight(Solver &s) {
  const Scene &scene = s.scene();
  for (int step = 0; step < 2; ++step) {
    for (uint32_t m = 0; m < scene.materials.size(); ++m) {
      if (!scene.materials[m].isEmitter()) continue;
      RGB L = step == 0 ? 2.0 * scene.materials[m].emission
                        : luminance(scene.materials[m].emission) * RGB(1.2, 1.0, 0.7);
      s.setMaterialEmission(m, L);
    }
    s.iterateOnly();
  }
}

}  // namespace

int main(int argc, char **argv) {
  std::string scenePath = std::string(HRAD_SOURCE_DIR) + "/scenes/cornell-box/cornell-box.json";
  int repeat = 3;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
      repeat = std::max(1, std::atoi(argv[++i]));
    else
      scenePath = argv[i];
  }
  char host[256] = "unknown";
  gethostname(host, sizeof host - 1);
  std::printf("machine: %s, %s, %u hardware threads\n", host, cpuModel().c_str(),
              std::thread::hardware_concurrency());
  std::printf("command:");
  for (int i = 0; i < argc; ++i) std::printf(" %s", argv[i]);
  std::printf("\nscene: %s\n", scenePath.c_str());

  Scene scene = loadScene(scenePath);
  SolverOptions options;
  std::unique_ptr<Solver> solved;
  double solveSeconds = minSeconds(repeat, [&]() {
    solved = std::make_unique<Solver>(scene, options);
    solved->solve();
  });
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("bench_relight_" + std::to_string(getpid()) + ".hrad"))
                               .string();
  double saveSeconds = minSeconds(repeat, [&]() { saveSolution(*solved, path); });
  const auto fileBytes = std::filesystem::file_size(path);
  std::unique_ptr<Solver> loaded;
  double loadSeconds = minSeconds(repeat, [&]() { loaded = loadSolution(path, scene); });
  // The relight alone, each time on a freshly loaded solution
  double relightSeconds = std::numeric_limits<double>::infinity();
  for (int i = 0; i < repeat; ++i) {
    loaded = loadSolution(path, scene);
    Timer t;
    relight(*loaded);
    relightSeconds = std::min(relightSeconds, t.seconds());
  }
  relight(*solved);
  bool identical = true;
  for (uint32_t id = 0; id < solved->hierarchy().size(); ++id)
    identical = identical && solved->radiosity(id) == loaded->radiosity(id);
  std::filesystem::remove(path);

  std::printf("mesh: %zu patches, %zu leaves, %zu links\n", solved->hierarchy().patchCount(),
              solved->hierarchy().leafCount(), solved->links().size());
  std::printf("solve    %9.4f s\n", solveSeconds);
  std::printf("save     %9.4f s  (%.1f MiB)\n", saveSeconds, double(fileBytes) / (1 << 20));
  std::printf("load     %9.4f s\n", loadSeconds);
  std::printf("relight  %9.4f s  (2 emission changes, each with iterateOnly)\n", relightSeconds);
  std::printf("ratio    solve / relight = %.1f, solve / (load + relight) = %.1f\n",
              solveSeconds / relightSeconds, solveSeconds / (loadSeconds + relightSeconds));
  std::printf("relit radiosities identical to the live solver: %s\n", identical ? "yes" : "NO");
  return identical ? 0 : 1;
}
