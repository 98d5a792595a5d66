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

// A progress bar on stderr: "label [#####     ]  52% 3.1s, 2.9s left". Thread-safe update();
// shown only once the task has run for more than a second, and never when quiet. A task of
// several stages (the solver's linking rounds) restarts it for each: the bar, the percentage and
// the time left are the stage's, the one-second delay counts from the construction. A total of
// 0 is unknown: the line shows the label and the time only.
class Progress {
 public:
  Progress(std::string label, uint64_t total);
  ~Progress();
  Progress(const Progress &) = delete;
  Progress &operator=(const Progress &) = delete;

  void update(uint64_t done = 1);
  // Ends the current stage (its final line, if shown) and starts `label` with `total` items.
  // Not concurrently with update().
  void restart(std::string label, uint64_t total);
  // Ends the current stage; the final line shows how far it got.
  void done();

 private:
  void draw(bool final);
  void finishStage();

  std::string label_;
  uint64_t total_;
  std::atomic<uint64_t> done_{0};
  std::atomic<int> lastPercent_{-1};
  std::chrono::steady_clock::time_point start_, stageStart_;
  bool finished_ = false;
  std::atomic<bool> shown_{false};
};

// The line Progress draws: `done` of `total` items after `seconds` of the stage; the time left
// (extrapolated from the rate so far) unless `final` or nothing is done yet; no bar when `total`
// is 0 (unknown).
std::string progressLine(const std::string &label, uint64_t done, uint64_t total, double seconds,
                         bool final);

// What a stage of a Progress reached when it ended (done() or restart()), whether shown or not:
// for tests and tools that check a task reports all of its work.
struct ProgressStage {
  std::string label;
  uint64_t done = 0, total = 0;
};
// Called for every stage that ends, from the thread that ends it (null: none). Set it while no
// Progress exists.
void setProgressObserver(void (*observer)(const ProgressStage &));

}  // namespace hrad
