#include "commands.h"
namespace hrad::cli {
void addSolveCommands(CLI::App &, int &) {}
}  // namespace hrad::cli
