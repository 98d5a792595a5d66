#include "commands.h"
namespace hrad::cli {
void addRenderCommand(CLI::App &, int &) {}
}  // namespace hrad::cli
