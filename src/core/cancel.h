// Cancellation and termination: what Ctrl-C and SIGTERM do, for every command.
//
// installSignalHandlers() (once, from main) routes SIGINT, SIGTERM and SIGHUP:
//   - SIGINT inside a CancelScope (a task that polls cancelRequested(), e.g. a solve, a render or
//     a bake) sets the cancellation flag: the task stops at its next poll, within about a second,
//     and throws Interrupted (or returns marked as cancelled), and nothing is written.
//   - a second SIGINT, a SIGINT outside any CancelScope, SIGTERM and SIGHUP end the process at
//     once: every registered TemporaryPath is removed first, then the signal's default action
//     runs (exit status 128 + signal number).
// Outputs are therefore complete or absent (core/atomic_file.h writes them beside and renames).
//
// Long-running code polls cancelRequested() (cheap: one relaxed atomic load) at least every few
// hundred milliseconds of work and then throws Interrupted, or calls throwIfCancelled().
#pragma once

#include "core/error.h"

#include <atomic>
#include <string>

namespace hrad {

// Installs the handlers described above (again, if something replaced them).
void installSignalHandlers();

// True once SIGINT was received inside a CancelScope (or requestCancel() was called).
bool cancelRequested();
// The flag itself, for APIs that take one (SolverOptions::cancel).
std::atomic<bool> *cancelFlag();
void requestCancel();

// Thrown by a task that stopped because of cancelRequested().
class Interrupted : public Error {
 public:
  Interrupted() : Error("interrupted") {}
};
inline void throwIfCancelled() {
  if (cancelRequested()) throw Interrupted();
}

// Polling a cancellation flag (null: never set) from the items of a long, possibly parallel,
// loop: each item (or chunk of a few items) asks stop() first and, once it is true, skips its
// work; after the loop throwIfStopped() throws Interrupted if any item was skipped. One relaxed
// atomic load per poll, so a poll every few microseconds of work costs nothing measurable; an
// unset flag changes nothing, so results do not depend on the polling (nor on the thread count).
class CancelPoll {
 public:
  explicit CancelPoll(const std::atomic<bool> *flag) : flag_(flag) {}
  bool stop() {
    if (!flag_ || !flag_->load(std::memory_order_relaxed)) return false;
    stopped_.store(true, std::memory_order_relaxed);
    return true;
  }
  // Whether some item was skipped
  bool stopped() const { return stopped_.load(std::memory_order_relaxed); }
  void throwIfStopped() const {
    if (stopped()) throw Interrupted();
  }

 private:
  const std::atomic<bool> *flag_;
  std::atomic<bool> stopped_{false};
};

// While one exists, a first SIGINT requests cancellation instead of ending the process. The
// outermost scope clears the flag when it opens.
class CancelScope {
 public:
  CancelScope();
  ~CancelScope();
  CancelScope(const CancelScope &) = delete;
  CancelScope &operator=(const CancelScope &) = delete;
};

// A file, or a directory with files (no subdirectories), that a signal ending the process removes
// (the directory's files, then the directory). Up to kMaxTemporaryPaths at a time (further ones
// are not registered), paths up to 4095 bytes.
class TemporaryPath {
 public:
  TemporaryPath(const std::string &path, bool directory);
  ~TemporaryPath();
  TemporaryPath(const TemporaryPath &) = delete;
  TemporaryPath &operator=(const TemporaryPath &) = delete;

 private:
  int slot_ = -1;
};
inline constexpr int kMaxTemporaryPaths = 64;

}  // namespace hrad
