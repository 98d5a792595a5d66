// Helpers shared by the benchmark programs: the machine description and repeated timing.
#pragma once

#include "core/stats.h"

#include <algorithm>
#include <fstream>
#include <limits>
#include <string>

namespace hrad::bench {

// The CPU model from /proc/cpuinfo ("unknown" elsewhere).
inline std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

// The shortest wall time of `repeat` runs of f (the machine is shared: the minimum is the figure).
template <class F>
double minSeconds(int repeat, F &&f) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < repeat; ++i) {
    Timer t;
    f();
    best = std::min(best, t.seconds());
  }
  return best;
}

}  // namespace hrad::bench
