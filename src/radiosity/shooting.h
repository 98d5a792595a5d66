// Progressive refinement ("shooting") on the element hierarchy and its links.
//
// Each leaf keeps unshot radiosity U (W/m^2), initially its emission E plus its reflected direct
// light rho * H_direct from luminaires, sun and sky (Solver::directLight). A shot picks the root
// patch P with the most unshot power sum A |lum(U)| over its leaves and sends it along every link
// whose source lies in P's subtree: the receiver r gains dH = F * (area average of U over the
// source) of irradiance, pushed down to r's leaves, where B and U grow by rho * gatherScale * dH.
// P's unshot radiosity is then zero. Invariant: B = E + rho * Hleaf on every leaf (Hleaf holds
// H_direct), and B - U is what the links have delivered so far, so at U = 0 the solution is the
// gather solver's fixed point B = E + rho * (H_direct + gatherScale * sum F B_source).
//
// Links are refined with the gather solver's oracle between rounds. After a refinement the
// residual of the new links, U = (E + M B) - B, becomes the unshot radiosity (it may be negative;
// shooting it solves the correction equation), so no work is thrown away. A round ends when the
// remaining unshot power sum A |lum(U)| falls below `tolerance` times the emitted power (the
// patches' emission, the luminaires' power and the daylight arriving on the surfaces, as
// SolverState::emittedLuminance counts it).
#pragma once

#include "radiosity/solver.h"

#include <cstdint>
#include <functional>
#include <memory>

namespace hrad {

struct ShootOptions {
  // Stop a round when the remaining unshot power is below this fraction of the emitted power.
  // Range (0, 1); default 1e-4. Lower: more shots (each costs one patch's links), more accurate.
  double tolerance = 1e-4;
  // Call `snapshot` every this many shots (0: never). Interior radiosities are pulled up first,
  // so the solver's arrays are a usable intermediate solution.
  uint64_t snapshotEvery = 0;
  std::function<void(const Solver &solver, uint64_t shot)> snapshot;
  // Hard limit on the number of shots over all rounds (closed rooms with rho near 1 need many).
  uint64_t maxShots = 10'000'000;
};

struct ShootStats {
  uint64_t shots = 0;
  int rounds = 0;                  // shooting rounds (one per refinement pass that split links)
  double remainingFraction = 0.0;  // unshot power / emitted power when the last round stopped
  bool converged = false;
};

// Shooting as the iteration method of Solver::solve(IterationMethod &).
class ShootingSolver : public IterationMethod {
 public:
  explicit ShootingSolver(const ShootOptions &options);
  ~ShootingSolver() override;

  // Links, refines and solves `solver` (freshly constructed, instead of Solver::solve()). Honours
  // options().cancel: stops at the next shot, then leaves every array consistent with the links.
  static ShootStats solve(Solver &solver, const ShootOptions &options);

  void start(Solver &solver) override;
  void refined(Solver &solver) override;
  void finish(Solver &solver) override;
  const ShootStats &stats() const { return stats_; }

 private:
  struct State;
  void round(Solver &solver);
  void prepare(Solver &solver);
  void residualFromJacobiStep(Solver &solver);
  void pullUnshot(const Solver &solver, uint32_t id);
  void zeroUnshot(const Solver &solver, uint32_t id);
  double pushDown(Solver &solver, uint32_t id, const PushedLight &down);
  // Shoots the patch with the most unshot power along every link leaving its subtree
  void shoot(Solver &solver, uint32_t shooter);
  // Shoots until the remaining unshot power is below tolerance; returns that remaining fraction.
  double shootRound(Solver &solver);

  // Unshot power beyond this multiple of the emitted power: the solve diverges
  static constexpr double kDivergedFraction = 1e6;

  ShootOptions options_;
  ShootStats stats_;
  std::unique_ptr<State> st_;
  double shootSeconds_ = 0.0;
};

}  // namespace hrad
