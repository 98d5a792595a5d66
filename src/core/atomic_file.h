// Atomic output: write to "path.tmp.<pid>", then rename over the destination, so a crash or
// Ctrl-C never leaves a half-written file behind.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace hrad {

// Calls write(stream) on a temporary file next to path and renames it into place if write returns
// normally and the stream is good. Throws hrad::Error naming the path otherwise.
void writeFileAtomically(const std::string &path, const std::function<void(std::ostream &)> &write,
                         bool binary = false);

// For writers that need a file name (OpenEXR, stb): write(tmpPath) must create tmpPath.
void writeFileAtomicallyByName(const std::string &path,
                               const std::function<void(const std::string &tmpPath)> &write);

}  // namespace hrad
