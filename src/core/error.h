// Errors: invariants vs. user mistakes.
//
// A user mistake (bad file, bad option) throws hrad::Error carrying a FileLoc; the CLI prints
// "file:line: error: message" and exits non-zero. Internal invariants use HRAD_CHECK, which
// aborts with the failed condition: those are bugs, never input problems.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace hrad {

// A place in an input file. line and column are 1-based; 0 means "unknown / whole file".
struct FileLoc {
  std::string file;
  int line = 0;
  int column = 0;

  std::string str() const;
};

class Error : public std::runtime_error {
 public:
  Error(FileLoc loc, const std::string &message);
  explicit Error(const std::string &message) : Error(FileLoc{}, message) {}

  const FileLoc &loc() const { return loc_; }
  const std::string &message() const { return message_; }

 private:
  FileLoc loc_;
  std::string message_;
};

[[noreturn]] void checkFailed(const char *cond, const char *file, int line);

}  // namespace hrad

#define HRAD_CHECK(cond)                                         \
  do {                                                           \
    if (!(cond)) ::hrad::checkFailed(#cond, __FILE__, __LINE__); \
  } while (0)
