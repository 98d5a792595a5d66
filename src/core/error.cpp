#include "core/error.h"

namespace hrad {

std::string FileLoc::str() const {
  std::string s = file.empty() ? std::string("<input>") : file;
  if (line > 0) {
    s.push_back(':');
    s.append(std::to_string(line));
    if (column > 0) {
      s.push_back(':');
      s.append(std::to_string(column));
    }
  }
  return s;
}

static std::string formatError(const FileLoc &loc, const std::string &message) {
  if (loc.file.empty() && loc.line == 0) return message;
  return loc.str() + ": " + message;
}

Error::Error(FileLoc loc, const std::string &message)
    : std::runtime_error(formatError(loc, message)), loc_(std::move(loc)), message_(message) {}

void checkFailed(const char *cond, const char *file, int line) {
  std::fprintf(stderr, "hrad: internal check failed: %s (%s:%d)\n", cond, file, line);
  std::abort();
}

}  // namespace hrad
