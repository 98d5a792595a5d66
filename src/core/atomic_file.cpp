#include "core/atomic_file.h"

#include "core/error.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace hrad {

static std::string tempNameFor(const std::string &path) {
  std::filesystem::path p(path);
  std::string name(".");
  name.append(p.filename().string()).append(".tmp.").append(std::to_string(::getpid()));
  return (p.parent_path() / name).string();
}

void writeFileAtomicallyByName(const std::string &path,
                               const std::function<void(const std::string &)> &write) {
  std::string tmp = tempNameFor(path);
  try {
    write(tmp);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw Error(FileLoc{path}, "cannot write output file: " + ec.message());
  }
}

void writeFileAtomically(const std::string &path, const std::function<void(std::ostream &)> &write,
                         bool binary) {
  writeFileAtomicallyByName(path, [&](const std::string &tmp) {
    std::ofstream out(tmp, binary ? std::ios::binary : std::ios::out);
    if (!out) throw Error(FileLoc{path}, "cannot open output file for writing");
    write(out);
    out.flush();
    if (!out) throw Error(FileLoc{path}, "write failed (disk full?)");
  });
}

}  // namespace hrad
