// The Jacobi iteration: gather along every link, push the gathered light down, pull averages up.
#include "radiosity/solver.h"

#include "core/error.h"
#include "core/stats.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace hrad {

void Solver::gatherPushPull() {
  // What each element gathers, with its linear part (needed only on the way down: transient)
  std::vector<PushedLight> gathered(hierarchy_.size());
  // The radiosity the sources send: B, scaled on enclosed leaves (balanceEnclosures)
  std::vector<RGB> scaled;
  if (sendScaled_) sentRadiosity(scaled);
  const std::vector<RGB> &sent = sendScaled_ ? scaled : state_.B;
  std::vector<Moment<RGB>> moment;
  firstMoments(hierarchy_, sent, moment);
  tbb::parallel_for(
      tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.size()), 256), [&](const auto &range) {
        for (uint32_t id = range.begin(); id != range.end(); ++id) {
          PushedLight g;
          for (uint32_t k = state_.linkOffset[id]; k < state_.linkOffset[id + 1]; ++k) {
            const Link &l = state_.links[k];
            g.add(l, l.sourceValue(sent[l.source], moment[l.source]));
          }
          state_.H[id] = g.H;
          gathered[id] = g;
        }
      });
  clusterLinks_.gather(state_.clusterLinks, sent, &state_.H, gathered);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.patchCount()), 16),
                    [&](const auto &range) {
                      for (uint32_t p = range.begin(); p != range.end(); ++p) {
                        double bmin, bmax;
                        pushPullElement(p, PushedLight{}, gathered, bmin, bmax);
                      }
                    });
}

RGB Solver::pushPullElement(uint32_t id, const PushedLight &down,
                            const std::vector<PushedLight> &gathered, double &bmin, double &bmax) {
  const Element &e = hierarchy_[id];
  PushedLight total = down;
  total += gathered[id];
  RGB Htot = total.H;
  double Ftot = total.F;
  if (e.isLeaf()) {
    if (state_.enclosed[id] == 1) {
      const double g = state_.receiveScale[id];
      Htot *= g;
      Ftot *= g;
    }
    if (!direct_->empty()) Htot += state_.Hdirect[id];  // (not normalised: it is not gathered)
    state_.Hleaf[id] = Htot;
    state_.FleafSum[id] = Ftot;
    state_.B[id] = state_.emission[e.patch] + state_.reflectanceOf(id, e.patch) * Htot;
    bmin = bmax = luminance(state_.B[id]);
    state_.spread[id] = 0.0;
    return state_.B[id];
  }
  RGB acc(0.0);
  bmin = 1e300, bmax = -1e300;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    double cmin, cmax;
    acc += hierarchy_[c].area * pushPullElement(c, total.shifted(hierarchy_.centroidOffset(id, c)),
                                                gathered, cmin, cmax);
    bmin = std::min(bmin, cmin), bmax = std::max(bmax, cmax);
  }
  state_.B[id] = acc / e.area;
  state_.spread[id] = bmax - bmin;
  return state_.B[id];
}

// Recomputes interior radiosities as area averages of the leaves below `id` (after leaves moved).
void Solver::pullUp(uint32_t id) {
  const Element &e = hierarchy_[id];
  if (e.isLeaf()) return;
  RGB acc(0.0);
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    pullUp(c);
    acc += hierarchy_[c].area * state_.B[c];
  }
  state_.B[id] = acc / e.area;
}

Error Solver::divergenceError(const std::string &symptom) const {
  return Error("the solution diverges: " + symptom +
               ". The links send more light back than the surfaces receive: reflecting faces "
               "that coincide or overlap each pass on the same light (hrad check lists "
               "duplicate and coplanar overlapping faces), or a reflectance of 1 in a closed "
               "room");
}

namespace {
std::string growthSymptom(double lambda, int sweeps, int iterations) {
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "the reflected light grows by a factor %.4g per iteration (%d iterations in a "
                "row, %d in all)",
                lambda, sweeps, iterations);
  return buf;
}
std::string notFiniteSymptom(int iterations) {
  return "the radiosity is no longer a finite number after " + std::to_string(iterations) +
         " iterations";
}
}  // namespace

namespace {
// The total power (sum A B per channel) from sweep to sweep: its change, the decay rate lambda of
// the change, the estimated remaining change, and whether the rate has settled or grows. Also
// the light that moved, sum A |B - B_prev| over the leaves: a closed room keeps its total while
// light still moves between its surfaces (the total settled within 1e-13 while leaves were 2e-5
// off the fixed point), so the iteration ends when what is left of both is below the tolerance.
struct PowerHistory {
  RGB power{0.0}, delta{0.0}, prevDelta2{0.0}, prevLambda{-1.0};
  RGB moved{0.0};  // of the last sweep; 0 when unknown (the first, or after an extrapolation)
  int stable = 0, growing = 0;

  struct Sweep {
    RGB power, delta, lambda{0.0}, remaining{0.0}, moved{0.0};
    bool converged = true;
  };

  // The sweep that brought the total to `now` and moved `moved` (the it-th of this iterate()
  // call)
  Sweep observe(const RGB &now, const RGB &movedNow, int it, double tolerance) const {
    Sweep w{now, now - power};
    w.moved = movedNow;
    for (int c = 0; c < 3; ++c) {
      double l = std::abs(delta[c]) > 0.0 ? w.delta[c] / delta[c] : 0.0;
      w.lambda[c] = l;
      // (a ratio below 0, the change flipping its sign, bounds the rest by this change: an
      // alternating mode, or the rounding noise of a total at its fixed point, whose ratios
      // jump about, e.g. -126 after an extrapolation; counted as 1e6 changes, that noise kept a
      // 22 780-face cut iterating 42 more times on changes below 2e-7 of its total)
      double rem = l < 0.999999 ? w.delta[c] * l / (1.0 - l) : w.delta[c] * 1e6;
      if (it == 0) rem = w.delta[c];
      w.remaining[c] = rem;
      if (std::abs(rem) > tolerance * std::abs(now[c]) && std::abs(w.delta[c]) > 0.0)
        w.converged = false;
      // What is left to move: the same geometric estimate on the moved light (at least one more
      // sweep when its rate is unknown)
      const double lm = moved[c] > 0.0 ? movedNow[c] / moved[c] : 1.0;
      const double left = lm < 0.999999 ? movedNow[c] * lm / (1.0 - lm) : movedNow[c] * 1e6;
      if (left > tolerance * std::abs(now[c]) && movedNow[c] > 0.0) w.converged = false;
    }
    return w;
  }
  // A transfer whose light comes back larger (its spectral radius is 1 or more) has no
  // solution: each sweep adds at least what the sweep two before added (two: light going back
  // and forth between two groups of surfaces alternates between them), never settling. Counts
  // such sweeps in a row.
  int countGrowth(const Sweep &w, int it) {
    bool grows = it >= 2 && luminance(prevDelta2) > 0.0;
    for (int c = 0; c < 3; ++c)
      if (std::abs(w.delta[c]) > 1e-12 * std::abs(w.power[c]) &&
          !(w.delta[c] > 0.0 && w.delta[c] >= prevDelta2[c]))
        grows = false;
    growing = grows ? growing + 1 : 0;
    return growing;
  }
  // Geometric extrapolation is due once the decay rate has settled for two sweeps (within 1e-3,
  // in (0.5, 1), in every channel that still changes)
  bool extrapolationDue(const Sweep &w, int it) {
    bool settled = it >= 2;
    for (int c = 0; c < 3; ++c)
      if (!(w.lambda[c] > 0.5 && w.lambda[c] < 1.0 &&
            std::abs(w.lambda[c] - prevLambda[c]) < 1e-3 * w.lambda[c]))
        if (std::abs(w.delta[c]) > 1e-12 * std::abs(w.power[c])) settled = false;
    stable = settled ? stable + 1 : 0;
    return stable >= 2;
  }
  // The same over two sweeps: the rate's geometric mean over the last two, sqrt(lambda_k
  // lambda_{k-1}), settled for two sweeps (within 1e-3, in (0.5, 1)). A mode of negative
  // eigenvalue makes the rate alternate about the dominant one (by about 1e-3 on a 22 780-face
  // cut of the grey-white room, whose rate is 0.95), and the test above then waited 103 sweeps
  RGB mean{-1.0}, prevMean{-1.0};
  int stableMean = 0;
  bool meanExtrapolationDue(const Sweep &w, int it) {
    bool settled = it >= 3;
    for (int c = 0; c < 3; ++c) {
      const double a = w.lambda[c], b = prevLambda[c];
      mean[c] = a > 0.5 && a < 1.0 && b > 0.5 && b < 1.0 ? std::sqrt(a * b) : -1.0;
      if (!(mean[c] > 0.0 && prevMean[c] > 0.0 && std::abs(mean[c] - prevMean[c]) < 1e-3 * mean[c]))
        if (std::abs(w.delta[c]) > 1e-12 * std::abs(w.power[c])) settled = false;
    }
    stableMean = settled ? stableMean + 1 : 0;
    return stableMean >= 2;
  }
  void next(const Sweep &w) {
    delta = w.delta, prevLambda = w.lambda, power = w.power, moved = w.moved;
    prevMean = mean;
  }
  // After an extrapolation: the rates start again from the extrapolated total
  void restart(const RGB &total) {
    stable = stableMean = 0;
    mean = prevMean = RGB(-1.0);
    delta = prevDelta2 = moved = RGB(0.0);
    prevLambda = RGB(-1.0);
    power = total;
  }
};

// Moves every leaf on by its change over the last `sweeps` sweeps (1 or 2; `from` the leaves
// that many sweeps back) times lambda^s / (1 - lambda^s), the rest of a geometric series of
// ratio lambda (exact for a uniform mode, which dominates in bright enclosures). Over two
// sweeps, d_k + d_{k-1}, lambda is the rate's geometric mean over them, and the sum mostly
// cancels an alternating mode
void extrapolateLeaves(const Hierarchy &h, std::vector<RGB> &B, const std::vector<RGB> &from,
                       const RGB &lambda, int sweeps) {
  for (uint32_t id = 0; id < h.size(); ++id) {
    if (!h[id].isLeaf()) continue;
    RGB d = B[id] - from[id];
    for (int c = 0; c < 3; ++c) {
      if (!(lambda[c] > 0.5 && lambda[c] < 1.0)) continue;
      const double l = sweeps == 2 ? lambda[c] * lambda[c] : lambda[c];
      B[id][c] += d[c] * l / (1.0 - l);
    }
  }
}
}  // namespace

void Solver::iterate(bool extrapolate) {
  Timer timer;
  std::vector<RGB> Bprev(state_.B.begin(), state_.B.end()), Bprev2(Bprev);
  auto totalPower = [&]() {
    RGB p(0.0);
    for (uint32_t r = 0; r < hierarchy_.patchCount(); ++r) p += hierarchy_[r].area * state_.B[r];
    return p;
  };
  PowerHistory history;
  history.power = totalPower();
  state_.stats.converged = false;
  for (int it = 0; it < options_.maxIterations; ++it) {
    if (options_.cancel && options_.cancel->load()) {
      state_.stats.cancelled = true;
      break;
    }
    gatherPushPull();
    ++state_.stats.iterations;
    RGB moved(0.0);
    for (uint32_t id = 0; id < hierarchy_.size(); ++id)
      if (hierarchy_[id].isLeaf())
        moved += hierarchy_[id].area * glm::abs(state_.B[id] - Bprev[id]);
    const PowerHistory::Sweep w = history.observe(totalPower(), moved, it, options_.tolerance);
    if (!std::isfinite(w.power.r + w.power.g + w.power.b))
      throw divergenceError(notFiniteSymptom(it + 1));
    state_.energy.unconverged = w.remaining;
    if (history.countGrowth(w, it) >= kDivergingSweeps) {
      const double factor = std::sqrt(luminance(w.delta) / luminance(history.prevDelta2));
      throw divergenceError(growthSymptom(factor, kDivergingSweeps, it + 1));
    }
    history.prevDelta2 = history.delta;
    if (w.converged && it > 0) {
      state_.stats.converged = true;
      break;
    }
    // Over the last sweep where the rate has settled, else over two where its mean has
    const int sweeps = !extrapolate                          ? 0
                       : history.extrapolationDue(w, it)     ? 1
                       : history.meanExtrapolationDue(w, it) ? 2
                                                             : 0;
    if (sweeps > 0) {
      extrapolateLeaves(hierarchy_, state_.B, sweeps == 1 ? Bprev : Bprev2,
                        sweeps == 1 ? w.lambda : history.mean, sweeps);
      for (uint32_t p = 0; p < hierarchy_.patchCount(); ++p) pullUp(p);
      history.restart(totalPower());
    } else {
      history.next(w);
    }
    Bprev2.swap(Bprev);
    std::copy(state_.B.begin(), state_.B.end(), Bprev.begin());
  }
  state_.stats.secondsSolving += timer.seconds();
}

void JacobiIteration::start(Solver &solver) {
  solver.iterate();
}

void JacobiIteration::refined(Solver &solver) {
  solver.iterate();
}

void JacobiIteration::finish(Solver &solver) {
  // Leaves created by the last pass need a consistent gather
  if (!solver.stats().cancelled) solver.iterate();
}

}  // namespace hrad
