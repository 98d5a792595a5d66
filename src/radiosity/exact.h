// The exact (direct) solve of the leaf-level system the links define: the reference the
// iterative solvers are checked against.
//
// With leaves i, j and links l = (a <- s), the gather solver's fixed point is, per channel,
//   B_i = E_i + rho_i H_direct,i + rho_i g_i sum over links l whose receiver a is i or an
//         ancestor of i of F_l sum over leaves j of s of (A_j / A_s) B_j,
// g_i = Solver::gatherScale(i), H_direct,i the leaf's direct light from luminaires, sun and sky
// (SolverState::Hdirect, 0 without them). That is (I - diag(rho) M) B = b, b = E + rho H_direct,
// with M_ij = g_i sum F_l A_j/A_s,
// assembled from the final links and solved directly: dense LU (Eigen::PartialPivLU, in place)
// up to `denseMaxLeaves` leaves, sparse BiCGSTAB beyond. Note that hierarchical links couple whole
// subtrees, so even the "sparse" matrix has up to leaves^2 entries: the size limits matter.
#pragma once

#include "radiosity/solver.h"

#include <cstddef>
#include <cstdint>

namespace hrad {

struct ExactOptions {
  // Refuse systems with more leaves (hrad::Error naming the count and the memory needed).
  // Default 20000. Memory grows with leaves^2; time with leaves^3 (dense).
  size_t maxLeaves = 20000;
  // Dense LU up to this many leaves, sparse iterative beyond. Default 4000 (128 MB per matrix).
  size_t denseMaxLeaves = 4000;
  // Refuse when the estimated memory exceeds this many bytes. Default 8 GiB.
  size_t maxBytes = size_t(8) << 30;
  // Relative residual at which the sparse solver stops. Range (0, 1e-6]; default 1e-13.
  double sparseTolerance = 1e-13;
};

struct ExactStats {
  size_t leaves = 0;
  size_t entries = 0;  // matrix entries stored (dense: leaves^2)
  size_t bytes = 0;    // estimated memory of the system
  bool dense = true;
  int iterations = 0;     // sparse solver iterations (largest over the channels); 0 for dense
  double residual = 0.0;  // largest relative residual |b - A B| / |b| over the channels
  double seconds = 0.0;
};

class ExactSolver {
 public:
  // Replaces the solver's radiosities by the exact solution for its current links and mesh
  // (after Solver::solve(), or a loaded solution); irradiance and energy are updated to match.
  // Throws hrad::Error when the system is larger than the options allow.
  static ExactStats solve(Solver &solver, const ExactOptions &options);
  // The leaf count and the memory the system would need, without solving.
  static ExactStats estimate(const Solver &solver, const ExactOptions &options);
};

}  // namespace hrad
