// The hrad subcommands. Each add*Command registers its options on the app and sets a callback that
// stores the command's exit code in `exitCode` (0 ok, 1 warnings, 2 errors / bad input).
#pragma once

#include <CLI/CLI.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

namespace hrad {
class Solver;
}

namespace hrad::cli {

void addCheckCommand(CLI::App &app, int &exitCode);
void addSolveCommands(CLI::App &app, int &exitCode);  // solve, probe
void addRenderCommand(CLI::App &app, int &exitCode);
void addRelightCommand(CLI::App &app, int &exitCode);
void addMeshCommand(CLI::App &app, int &exitCode);  // mesh: exports for inspection
void addBakeCommand(CLI::App &app, int &exitCode);  // bake: light maps

// hrad solve's choice of solver and --save (cmd_relight.cpp).
struct SolverChoice {
  std::string kind = "gather";  // gather, shoot or exact
  double shootTolerance = 1e-4;
  uint64_t snapshotEvery = 0;
  size_t exactMaxLeaves = 20000;
  std::string savePath;
};
void addSolverChoiceOptions(CLI::App *cmd, SolverChoice &choice);
// Solves with the chosen solver (shoot snapshots go next to `elementsCsv`), prints the summary,
// refuses an impossible energy balance (refuseImpossibleBalance), then saves if asked.
void runSolverChoice(Solver &solver, const SolverChoice &choice, const std::string &elementsCsv);

}  // namespace hrad::cli
