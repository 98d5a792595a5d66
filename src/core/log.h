// Diagnostics on stderr: warnings, information and a progress display.
//
// Progress is shown for tasks that run longer than a second: redrawn in place on a terminal, as
// one final line when stderr is a file or pipe; setQuiet(true) silences everything but warnings
// and errors.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace hrad {

void setQuiet(bool quiet);
bool quiet();

void logInfo(const std::string &message);
void logWarning(const std::string &message);

// A progress bar on stderr: "label [#####     ] 52%". Thread-safe update(); shown only once the
// task has run for more than a second, and never when quiet.
class Progress {
 public:
  Progress(std::string label, uint64_t total);
  ~Progress();
  Progress(const Progress &) = delete;
  Progress &operator=(const Progress &) = delete;

  void update(uint64_t done = 1);
  void done();

 private:
  void draw(bool final);

  std::string label_;
  uint64_t total_;
  std::atomic<uint64_t> done_{0};
  std::atomic<int> lastPercent_{-1};
  std::chrono::steady_clock::time_point start_;
  bool finished_ = false;
  std::atomic<bool> shown_{false};
};

}  // namespace hrad
