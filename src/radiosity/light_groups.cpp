#include "radiosity/light_groups.h"

#include "core/error.h"
#include "core/stats.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hrad {

namespace {

// The light groups of the solver's emission and direct light: the scene's groups, then one per
// material that emits in the solver and in no group (lit by relighting)
struct Groups {
  std::vector<LightGroup> groups;
  std::vector<std::vector<RGB>> E;  // per group, per patch
};

Groups groupEmissions(const Solver &solver) {
  const Scene &scene = solver.scene();
  const SolverState &s = solver.state();
  Groups out;
  out.groups = scene.lightGroups;
  std::vector<int> groupOf(scene.materials.size(), -1);
  for (size_t g = 0; g < out.groups.size(); ++g)
    for (uint32_t m : out.groups[g].materials) groupOf[m] = int(g);
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    if (!(maxComponent(s.emission[p]) > 0.0)) continue;
    const uint32_t m = scene.patches[p].material;
    if (groupOf[m] < 0) {
      groupOf[m] = int(out.groups.size());
      out.groups.push_back(LightGroup{scene.materials[m].name, {m}, {}, false, false});
    }
  }
  out.E.assign(out.groups.size(), std::vector<RGB>(scene.patches.size(), RGB(0.0)));
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    if (maxComponent(s.emission[p]) > 0.0)
      out.E[size_t(groupOf[scene.patches[p].material])][p] = s.emission[p];
  return out;
}

RGB patchPower(const Hierarchy &h, const std::vector<RGB> &emission) {
  RGB sum(0.0);
  for (uint32_t p = 0; p < emission.size(); ++p) sum += h[p].area * emission[p];
  return sum;
}

// The luminaires' power and the daylight arriving on the leaves (as the energy report counts it)
RGB directPower(const Solver &solver) {
  const Hierarchy &h = solver.hierarchy();
  const SolverState &s = solver.state();
  RGB sum = solver.directLight().luminairePower();
  if (solver.directLight().hasDaylight())
    for (uint32_t id = 0; id < h.size(); ++id)
      if (h[id].isLeaf()) sum += h[id].area * s.HdirectDaylight[id];
  return sum;
}

// The weights that light the sources of group `g` alone, at the weights `base` give them
SourceWeights sourcesOf(const LightGroup &g, const SourceWeights &base) {
  SourceWeights w;
  w.luminaires.assign(base.luminaires.size(), RGB(0.0));
  for (uint32_t l : g.luminaires) w.luminaires[l] = base.luminaires[l];
  w.sun = g.sun ? base.sun : RGB(0.0);
  w.sky = g.sky ? base.sky : RGB(0.0);
  return w;
}

}  // namespace

void solveLightGroups(Solver &solver, const GroupSolve &solveGroup) {
  Timer timer;
  const Hierarchy &h = solver.hierarchy();
  SolverState &s = solver.state();
  const Groups groups = groupEmissions(solver);
  const std::vector<std::vector<RGB>> &E = groups.E;
  const bool direct = !solver.directLight().empty();
  // A solution relit by a mix holds its sources at the mix's weights: their groups would be
  // solved at those, which the groups' weights (relative to the scene's lights) cannot say
  if (direct && !solver.directLight().unitWeights())
    throw Error(
        "the luminaires, sun or sky of this solution were relit by a mix of light groups: its "
        "light groups cannot be solved again on it (relight the solution saved by hrad solve, "
        "or solve the scene again)");
  auto solution = [&](size_t g) {
    const LightGroup &lg = groups.groups[g];
    const bool material =
        lg.singleMaterial() && solver.scene().materials[lg.materials[0]].name == lg.name;
    GroupSolution out;
    out.name = lg.name, out.material = material, out.emission = E[g];
    out.B = s.B, out.H = s.H, out.Hleaf = s.Hleaf;
    out.luminaires = lg.luminaires, out.sun = lg.sun, out.sky = lg.sky;
    if (direct) out.Hdirect = s.Hdirect, out.HdirectDaylight = s.HdirectDaylight;
    out.directPower = direct ? directPower(solver) : RGB(0.0);
    out.energy = s.energy;
    return out;
  };
  s.groups.clear();
  if (E.size() == 1) {
    s.groups.push_back(solution(0));
    return;
  }
  // The solver's solution, restored after the groups' solves
  const std::vector<RGB> emission = s.emission, B = s.B, H = s.H, Hleaf = s.Hleaf;
  const std::vector<RGB> Hdirect = s.Hdirect, HdirectDaylight = s.HdirectDaylight;
  const std::vector<double> spread = s.spread;
  const EnergyBalance energy = s.energy;
  const bool converged = s.stats.converged;
  const SourceWeights weights = solver.directLight().weights();
  const RGB total = patchPower(h, emission) + (direct ? directPower(solver) : RGB(0.0));
  for (size_t g = 0; g < E.size(); ++g) {
    // The group's own direct light, from the same points and rays as the solve's
    if (direct) {
      solver.setSourceWeights(sourcesOf(groups.groups[g], weights));
      solver.recomputeDirect();
    }
    // From the group's emission plus its share (by power, per channel) of the reflected light
    RGB share(0.0);
    const RGB power = patchPower(h, E[g]) + (direct ? directPower(solver) : RGB(0.0));
    for (int c = 0; c < 3; ++c) share[c] = total[c] > 0.0 ? power[c] / total[c] : 0.0;
    s.emission = E[g];
    // A group with luminaires, the sun or the sky starts from its first bounce: its share of the
    // power may be right while its light lies elsewhere than the others', and the iteration
    // stops on the change of the total power
    const LightGroup &lg = groups.groups[g];
    const bool lights = !lg.luminaires.empty() || lg.sun || lg.sky;
    for (uint32_t id = 0; id < h.size(); ++id) {
      if (!h[id].isLeaf()) continue;
      const uint32_t p = h[id].patch;
      s.B[id] = lights ? E[g][p] + s.reflectanceOf(id, p) * s.Hdirect[id]
                       : E[g][p] + share * (B[id] - emission[p]);
    }
    for (uint32_t p = 0; p < h.patchCount(); ++p) solver.pullUp(p);
    s.energy.unconverged = RGB(0.0);
    // (the extrapolation, exact for one mode, may end a group whose light is not in that mode
    // short of the fixed point, where the mix must agree with any solve of it)
    if (solveGroup)
      solveGroup(solver);
    else
      solver.iterate(!lights);
    solver.computeEnergy();
    const bool interrupted = s.stats.cancelled;
    s.groups.push_back(solution(g));
    if (interrupted) break;
  }
  if (direct) solver.setSourceWeights(weights);
  const bool cancelled = s.stats.cancelled;
  s.emission = emission, s.B = B, s.H = H, s.Hleaf = Hleaf, s.spread = spread, s.energy = energy;
  s.Hdirect = Hdirect, s.HdirectDaylight = HdirectDaylight;
  s.stats.converged = converged;
  // An interrupted group solve leaves groups that are not solutions: none are kept
  if (cancelled) s.groups.clear();
  s.stats.secondsTotal += timer.seconds();
}

int findLightGroup(const std::vector<GroupSolution> &groups, const std::string &name) {
  for (size_t g = 0; g < groups.size(); ++g)
    if (groups[g].name == name) return int(g);
  return -1;
}

std::string lightGroupNames(const std::vector<GroupSolution> &groups) {
  std::string out;
  for (const GroupSolution &g : groups) out += (out.empty() ? "" : ", ") + g.name;
  return out;
}

namespace {
void checkWeights(const std::vector<GroupSolution> &groups, const GroupWeights &weights) {
  if (weights.size() != groups.size())
    throw Error(std::to_string(weights.size()) + " light group weights for " +
                std::to_string(groups.size()) + " groups (" + lightGroupNames(groups) + ")");
  for (size_t g = 0; g < weights.size(); ++g)
    for (int c = 0; c < 3; ++c)
      if (!(weights[g][c] >= 0.0 && std::isfinite(weights[g][c])))
        throw Error("light group '" + groups[g].name +
                    "': its weight must be a finite number >= 0, got " +
                    std::to_string(weights[g][c]));
}

// out[i] = sum_g w_g (groups[g].*field)[i], in parallel over i
void mix(const std::vector<GroupSolution> &groups, const GroupWeights &w,
         std::vector<RGB> GroupSolution::*field, std::vector<RGB> &out) {
  const size_t n = groups.empty() ? 0 : (groups[0].*field).size();
  out.resize(n);
  auto run = [&](size_t begin, size_t end) {
    for (size_t i = begin; i != end; ++i) {
      RGB v(0.0);
      for (size_t g = 0; g < groups.size(); ++g) v += w[g] * (groups[g].*field)[i];
      out[i] = v;
    }
  };
  // (Threads pay off from about a million multiply-adds: waking them costs more below)
  if (n * groups.size() < (size_t(1) << 20)) return run(0, n);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14),
                    [&](const auto &range) { run(range.begin(), range.end()); });
}
}  // namespace

void combineRadiosity(const std::vector<GroupSolution> &groups, const GroupWeights &weights,
                      std::vector<RGB> &B) {
  checkWeights(groups, weights);
  mix(groups, weights, &GroupSolution::B, B);
}

void combineLightGroups(const std::vector<Element> &h, const GroupWeights &weights,
                        SolverState &s) {
  checkWeights(s.groups, weights);
  if (s.groups.empty()) return;
  mix(s.groups, weights, &GroupSolution::emission, s.emission);
  mix(s.groups, weights, &GroupSolution::B, s.B);
  mix(s.groups, weights, &GroupSolution::H, s.H);
  mix(s.groups, weights, &GroupSolution::Hleaf, s.Hleaf);
  // The direct light of luminaires, sun and sky (every group has it, or none)
  if (!s.groups[0].Hdirect.empty()) {
    mix(s.groups, weights, &GroupSolution::Hdirect, s.Hdirect);
    mix(s.groups, weights, &GroupSolution::HdirectDaylight, s.HdirectDaylight);
  }
  // The spread of the leaves' luminance below each element (children follow their parents)
  const uint32_t n = uint32_t(h.size());
  std::vector<double> lo(n, std::numeric_limits<double>::infinity()),
      hi(n, -std::numeric_limits<double>::infinity());
  for (uint32_t id = n; id-- > 0;) {
    const Element &e = h[id];
    if (e.isLeaf()) lo[id] = hi[id] = luminance(s.B[id]);
    s.spread[id] = e.isLeaf() ? 0.0 : hi[id] - lo[id];
    if (e.parent != kInvalidId)
      lo[e.parent] = std::min(lo[e.parent], lo[id]), hi[e.parent] = std::max(hi[e.parent], hi[id]);
  }
  // Weights that make a finite solution overflow (each group's values are at most 1e300,
  // solution_file.h): refused before anything is drawn from them
  for (size_t id = 0; id < n; ++id)
    if (!std::isfinite(s.B[id].r + s.B[id].g + s.B[id].b + s.Hleaf[id].r + s.Hleaf[id].g +
                       s.Hleaf[id].b + s.H[id].r + s.H[id].g + s.H[id].b))
      throw Error(
          "the light groups' weights make radiosities that are not finite numbers: give "
          "smaller weights");
  EnergyBalance e;
  for (size_t g = 0; g < s.groups.size(); ++g) {
    const EnergyBalance &eg = s.groups[g].energy;
    const RGB &w = weights[g];
    e.emitted += w * eg.emitted, e.absorbed += w * eg.absorbed;
    e.escaped += w * eg.escaped, e.unconverged += w * eg.unconverged;
  }
  s.energy = e;
  for (size_t g = 0; g < s.groups.size(); ++g) s.groups[g].weight = weights[g];
  if (!s.groups[0].Hdirect.empty()) {
    RGB direct(0.0);
    for (size_t g = 0; g < s.groups.size(); ++g) direct += weights[g] * s.groups[g].directPower;
    s.directLuminance = luminance(direct);
  }
  s.emittedLuminance = s.directLuminance;
  for (uint32_t p = 0; p < s.emission.size(); ++p)
    s.emittedLuminance += h[p].area * luminance(s.emission[p]);
}

SourceWeights groupSourceWeights(const std::vector<GroupSolution> &groups, size_t luminaires) {
  SourceWeights w;
  w.luminaires.assign(luminaires, RGB(1.0));
  for (const GroupSolution &g : groups) {
    for (uint32_t l : g.luminaires)
      if (l < luminaires) w.luminaires[l] = g.weight;
    if (g.sun) w.sun = g.weight;
    if (g.sky) w.sky = g.weight;
  }
  return w;
}

void setGroupWeights(Solver &solver, const GroupWeights &weights) {
  combineLightGroups(solver.hierarchy().elements(), weights, solver.state());
  solver.setSourceWeights(
      groupSourceWeights(solver.state().groups, solver.scene().luminaires.size()));
}

}  // namespace hrad
