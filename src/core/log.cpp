#include "core/log.h"

#include <unistd.h>

#include <algorithm>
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

namespace {
void (*gObserver)(const ProgressStage &) = nullptr;

bool stderrIsTerminal() {
  static const bool terminal = ::isatty(STDERR_FILENO) != 0;
  return terminal;
}

std::string seconds1(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1fs", s);
  return text;
}
}  // namespace

void setProgressObserver(void (*observer)(const ProgressStage &)) {
  gObserver = observer;
}

std::string progressLine(const std::string &label, uint64_t done, uint64_t total, double seconds,
                         bool final) {
  if (total == 0) return label + " " + seconds1(seconds);
  done = std::min(done, total);
  const int percent = int(100.0 * double(done) / double(total));
  constexpr int kWidth = 30;
  std::string bar(size_t(percent * kWidth / 100), '#');
  bar.resize(kWidth, ' ');
  char head[16];
  std::snprintf(head, sizeof head, "%3d%% ", percent);
  std::string line = label + " [" + bar + "] " + head + seconds1(seconds);
  if (!final && done > 0 && done < total)
    line += ", " + seconds1(seconds * double(total - done) / double(done)) + " left";
  return line;
}

Progress::Progress(std::string label, uint64_t total)
    : label_(std::move(label)),
      total_(total),
      start_(std::chrono::steady_clock::now()),
      stageStart_(start_) {}

Progress::~Progress() {
  done();
}

void Progress::update(uint64_t n) {
  uint64_t d = done_.fetch_add(n) + n;
  if (gQuiet) return;
  // Redrawn when the percentage changes, or (no total) every second
  const auto now = std::chrono::steady_clock::now();
  int percent = total_ > 0 ? int(100.0 * double(std::min(d, total_)) / double(total_))
                           : int(std::chrono::duration<double>(now - stageStart_).count());
  int last = lastPercent_.load();
  if (percent == last) return;
  if (now - start_ < std::chrono::seconds(1)) return;
  // A log file gets the final line only, not every redraw
  if (!stderrIsTerminal()) {
    shown_ = true;
    return;
  }
  if (lastPercent_.compare_exchange_strong(last, percent)) draw(false);
}

void Progress::finishStage() {
  if (shown_) draw(true);
  if (gObserver) gObserver(ProgressStage{label_, done_.load(), total_});
}

void Progress::restart(std::string label, uint64_t total) {
  if (!finished_) finishStage();
  finished_ = false;
  label_ = std::move(label);
  total_ = total;
  done_ = 0;
  lastPercent_ = -1;
  shown_ = false;
  stageStart_ = std::chrono::steady_clock::now();
}

void Progress::done() {
  if (finished_) return;
  finished_ = true;
  finishStage();
}

void Progress::draw(bool final) {
  std::lock_guard<std::mutex> lock(gOutputMutex);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - stageStart_).count();
  std::string line = progressLine(label_, done_.load(), total_, seconds, final);
  // Redrawn in place: padded so that a shorter line (the time left gone) covers the last one
  if (stderrIsTerminal()) line.resize(std::max<size_t>(line.size(), label_.size() + 60), ' ');
  std::fprintf(stderr, "\r%s%s", line.c_str(), final ? "\n" : "");
  std::fflush(stderr);
  shown_ = true;
}

}  // namespace hrad
