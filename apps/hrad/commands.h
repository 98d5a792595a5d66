// The hrad subcommands. Each add*Command registers its options on the app and sets a callback that
// stores the command's exit code in `exitCode` (0 ok, 1 warnings, 2 errors / bad input).
#pragma once

#include <CLI/CLI.hpp>

namespace hrad::cli {

void addCheckCommand(CLI::App &app, int &exitCode);
void addSolveCommands(CLI::App &app, int &exitCode);  // solve, probe
void addRenderCommand(CLI::App &app, int &exitCode);
void addMeshCommand(CLI::App &app, int &exitCode);  // mesh: exports for inspection

}  // namespace hrad::cli
