// Solver options shared by the commands that solve a scene (solve, probe, render, mesh, bake).
#pragma once

#include "radiosity/solver.h"

#include <CLI/CLI.hpp>

#include <functional>
#include <optional>
#include <string>

namespace hrad::cli {

struct SolveArgs {
  std::optional<double> eps, minArea, tolerance;
  std::optional<std::string> oracle, quality;
  std::optional<int> visibilitySamples;
  int threads = 0;
  bool quiet = false;
  bool noClusters = false;
  bool clusterGroups = false;
};

void addSolveOptions(CLI::App *cmd, SolveArgs &args);

// loadScene, then the pixels of an environment-map sky (Scene::environmentMap, read here:
// OpenEXR is not for the scene layer) into Scene::daylight.sky.
Scene loadLitScene(const std::string &path, const LoadOptions &options = {});

// "%g" of v, for help texts that show the code's defaults.
std::string numberText(double v);

// Refuses NaN, inf and out-of-range (1e999) numbers: add to every floating-point option.
const CLI::Validator &finiteNumber();
// Finite and > 0.
const CLI::Validator &positiveNumber();

// Command line over scene-file settings over the quality preset's values. Throws hrad::Error
// when the settings' element count bound cannot fit in this machine's memory.
SolverOptions resolveSolverOptions(const SolveArgs &args, const Scene &scene);

// Limits TBB to args.threads for its lifetime (0: all cores) and opens a CancelScope: a first
// Ctrl-C sets `cancel` (core/cancel.h), a second one ends the process.
class SolveEnvironment {
 public:
  explicit SolveEnvironment(const SolveArgs &args);
  ~SolveEnvironment();
  std::atomic<bool> *cancel();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Prints the one-paragraph solve summary (counts, times, energy balance) on stderr unless quiet.
// Also warns (even when quiet) when a converged solve's energy balance is off by more than
// kBalanceWarning of the emitted power.
void printSolveSummary(const Solver &solver);
constexpr double kBalanceWarning = 0.01;

// Throws (an Error naming the measured cause) when a solution absorbs and lets escape more power
// than is emitted: by more than kBalanceWarning when faces repeat others facing the same way
// (each copy receives the light again: the count and an example are named), by more than
// kBalanceError whatever the cause. Called after the summary, before any output is written.
void refuseImpossibleBalance(const Solver &solver);
constexpr double kBalanceError = 1.0;

// Resolves the options, solves `scene` (Ctrl-C routed through env) and prints the summary;
// `prepare` (if given) is called on the solver before it solves (to set the views it refines
// for). Returns null after an "interrupted" warning when the solve was interrupted: the caller
// then writes nothing and exits with 130.
std::unique_ptr<Solver> solveScene(const SolveArgs &args, const Scene &scene, SolveEnvironment &env,
                                   const std::function<void(Solver &)> &prepare = {});

}  // namespace hrad::cli
