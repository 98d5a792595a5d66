#include "commands.h"
namespace hrad::cli {
void addCheckCommand(CLI::App &, int &) {}
}  // namespace hrad::cli
