// hrad check SCENE [--json report.json]: validates a model and reports its findings (see
// docs/check.md). Exit code 0 when clean, 1 with warnings only, 2 with errors or unreadable input.
#include "check/check.h"
#include "commands.h"
#include "core/atomic_file.h"
#include "outputs.h"
#include "scene/scene.h"

#include <tbb/global_control.h>
#include <chrono>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

namespace hrad::cli {

namespace {

struct CheckArgs {
  std::string scene;
  std::string json;
  size_t maxPerCode = 50;
  int threads = 0;
};

}  // namespace

void addCheckCommand(CLI::App &app, int &exitCode) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App *cmd = app.add_subcommand("check", "Validate a scene: geometry, emitters, materials");
  cmd->add_option("scene", args->scene, "Scene file (.obj with its MTL, or .json)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--json", args->json, "Also write the findings as JSON to this file");
  cmd->add_option("--max-per-code", args->maxPerCode,
                  "Findings listed per code on stdout (0: all; the JSON has all)")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads,
                  "Worker threads (0: all cores); the report is the same for any number")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->callback([args, &exitCode] {
    const size_t threads = args->threads > 0 ? size_t(args->threads)
                                             : std::max(1u, std::thread::hardware_concurrency());
    const tbb::global_control control(tbb::global_control::max_allowed_parallelism, threads);
    Scene scene = loadScene(args->scene);
    guardOutputs(scene, {{"--json", args->json}});
    scene.patches = {};  // the check reads the faces as read, not the patches made of them
    CheckReport report = checkScene(scene);
    std::fputs(formatReport(report, args->maxPerCode).c_str(), stdout);
    if (!args->json.empty()) {
      writeFileAtomically(args->json, [&](std::ostream &os) { writeReportJson(report, os); });
    }
    exitCode = report.exitCode();
  });
}

}  // namespace hrad::cli
