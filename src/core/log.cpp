#include "core/log.h"

#include <unistd.h>

#include <cstdio>
#include <mutex>

namespace hrad {

namespace {
std::atomic<bool> gQuiet{false};
std::mutex gOutputMutex;
}  // namespace

void setQuiet(bool q) {
  gQuiet = q;
}
bool quiet() {
  return gQuiet;
}

void logInfo(const std::string &message) {
  if (gQuiet) return;
  std::lock_guard<std::mutex> lock(gOutputMutex);
  std::fprintf(stderr, "%s\n", message.c_str());
}

void logWarning(const std::string &message) {
  std::lock_guard<std::mutex> lock(gOutputMutex);
  std::fprintf(stderr, "warning: %s\n", message.c_str());
}

Progress::Progress(std::string label, uint64_t total)
    : label_(std::move(label)),
      total_(total ? total : 1),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() {
  done();
}

void Progress::update(uint64_t n) {
  uint64_t d = done_.fetch_add(n) + n;
  if (gQuiet) return;
  int percent = int(100.0 * double(std::min(d, total_)) / double(total_));
  int last = lastPercent_.load();
  if (percent == last) return;
  auto elapsed = std::chrono::steady_clock::now() - start_;
  if (elapsed < std::chrono::seconds(1)) return;
  // A log file gets the final line only, not every redraw
  static const bool terminal = ::isatty(STDERR_FILENO) != 0;
  if (!terminal) {
    shown_ = true;
    return;
  }
  if (lastPercent_.compare_exchange_strong(last, percent)) draw(false);
}

void Progress::done() {
  if (finished_) return;
  finished_ = true;
  if (shown_) draw(true);
}

void Progress::draw(bool final) {
  std::lock_guard<std::mutex> lock(gOutputMutex);
  uint64_t d = final ? total_ : std::min(done_.load(), total_);
  int percent = int(100.0 * double(d) / double(total_));
  constexpr int kWidth = 30;
  int filled = percent * kWidth / 100;
  std::string bar(size_t(filled), '#');
  bar.resize(kWidth, ' ');
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "\r%s [%s] %3d%% %.1fs%s", label_.c_str(), bar.c_str(), percent, seconds,
               final ? "\n" : "");
  std::fflush(stderr);
  shown_ = true;
}

}  // namespace hrad
