#include "radiosity/shooting.h"

#include "core/error.h"
#include "core/stats.h"

#include <algorithm>
#include <cmath>

namespace hrad {

namespace {
double luminanceAbs(const RGB &c) {
  return luminance(glm::abs(c));
}
}  // namespace

// Unshot radiosity, gather scales and the links grouped by the root patch of their source.
struct ShootingSolver::State {
  std::vector<RGB> U, Ubar;
  std::vector<Moment<RGB>> Umoment;  // first moments of the unshot radiosity
  std::vector<PushedLight> dH;       // irradiance shot to each element, not yet pushed down
  std::vector<double> g, patchUnshot;
  std::vector<uint32_t> bySourceOffset, bySource;
  // Cluster links by source node: a shooting patch sends along those of its node's ancestors,
  // each patch's share found on the way (sourcePatchFactor), so they are never expanded into
  // one link per pair of patches (memory that grows with the square of the patch count)
  std::vector<uint32_t> clusterBySourceOffset, clusterBySource, clusterShot;
  std::vector<uint32_t> touched;
  std::vector<uint8_t> isTouched;
  double emitted = 0.0;  // luminance of the emitted power, W
};

void ShootingSolver::prepare(Solver &s, State &st) {
  const Hierarchy &h = s.hierarchy_;
  const size_t n = h.size(), nPatches = h.patchCount();
  st.U.resize(n, RGB(0.0));
  st.Ubar.assign(n, RGB(0.0));
  st.Umoment.assign(n, Moment<RGB>{});
  st.dH.assign(n, PushedLight{});
  st.g.assign(n, 1.0);
  for (uint32_t id = 0; id < n; ++id)
    if (h[id].isLeaf()) st.g[id] = s.gatherScale(id);
  // Counting sorts of the links by source patch and of the cluster links by source node, in
  // link order
  auto countingSort = [](size_t keys, size_t count, auto &&keyOf, std::vector<uint32_t> &offset,
                         std::vector<uint32_t> &order) {
    offset.assign(keys + 1, 0);
    for (uint32_t k = 0; k < count; ++k) ++offset[keyOf(k) + 1];
    for (size_t i = 0; i < keys; ++i) offset[i + 1] += offset[i];
    order.assign(count, 0);
    std::vector<uint32_t> fill(offset.begin(), offset.end() - 1);
    for (uint32_t k = 0; k < count; ++k) order[fill[keyOf(k)]++] = k;
  };
  countingSort(
      nPatches, s.links_.size(), [&](uint32_t k) { return h[s.links_[k].source].patch; },
      st.bySourceOffset, st.bySource);
  countingSort(
      s.clusters_.size(), s.clusterLinks_.size(),
      [&](uint32_t k) { return s.clusterLinks_[k].source; }, st.clusterBySourceOffset,
      st.clusterBySource);
  st.isTouched.assign(nPatches, 0);
  st.touched.clear();
  st.patchUnshot.assign(nPatches, 0.0);
  for (uint32_t id = 0; id < n; ++id)
    if (h[id].isLeaf()) st.patchUnshot[h[id].patch] += h[id].area * luminanceAbs(st.U[id]);
  st.emitted = 0.0;
  for (uint32_t p = 0; p < nPatches; ++p) st.emitted += h[p].area * luminance(s.emission_[p]);
}

// One Jacobi step B' = E + M B with the current links; the change B' - B is the new unshot
// radiosity (the residual of B for the links).
void ShootingSolver::residualFromJacobiStep(Solver &s, State &st) {
  const Hierarchy &h = s.hierarchy_;
  std::vector<RGB> Bold(s.B_.begin(), s.B_.end());
  s.gatherPushPull();
  st.U.assign(h.size(), RGB(0.0));
  for (uint32_t id = 0; id < h.size(); ++id)
    if (h[id].isLeaf()) st.U[id] = s.B_[id] - Bold[id];
}

// Interior radiosities, leaf irradiance, spreads: one gather and push-pull on the links.
void ShootingSolver::finishRound(Solver &s) {
  for (uint32_t p = 0; p < s.hierarchy_.patchCount(); ++p) s.pullUp(p);
  s.gatherPushPull();
}

// Area averages and first moments (as firstMoments()) of the unshot radiosity below `id`.
void ShootingSolver::pullUnshot(const Solver &s, State &st, uint32_t id) {
  const Hierarchy &h = s.hierarchy_;
  const Element &e = h[id];
  if (e.isLeaf()) {
    st.Ubar[id] = st.U[id];
    st.Umoment[id] = Moment<RGB>{};
    return;
  }
  RGB acc(0.0);
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    pullUnshot(s, st, c);
    acc += h[c].area * st.Ubar[c];
  }
  st.Ubar[id] = acc / e.area;
  Moment<RGB> m;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    addChildMoment(m, st.Umoment[c], st.Ubar[c], h[c].area / e.area, h.centroidOffset(id, c));
  st.Umoment[id] = m;
}

void ShootingSolver::zeroUnshot(const Solver &s, State &st, uint32_t id) {
  const Element &e = s.hierarchy_[id];
  if (e.isLeaf()) {
    st.U[id] = RGB(0.0);
    return;
  }
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) zeroUnshot(s, st, c);
}

// Pushes gathered irradiance down to the leaves below `id`; returns their unshot power.
double ShootingSolver::pushDown(Solver &s, State &st, uint32_t id, const PushedLight &down) {
  const Element &e = s.hierarchy_[id];
  PushedLight acc = down;
  acc += st.dH[id];
  st.dH[id] = PushedLight{};
  const RGB Hacc = acc.H;
  if (e.isLeaf()) {
    if (Hacc != RGB(0.0)) {
      RGB dHleaf = st.g[id] * Hacc;
      RGB dB = s.reflectance_[e.patch] * dHleaf;
      s.Hleaf_[id] += dHleaf;
      s.B_[id] += dB;
      st.U[id] += dB;
    }
    return e.area * luminanceAbs(st.U[id]);
  }
  double power = 0.0;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    power += pushDown(s, st, c, acc.shifted(s.hierarchy_.centroidOffset(id, c)));
  return power;
}

double ShootingSolver::shootRound(Solver &s, State &st, const ShootOptions &o, ShootStats &stats) {
  const Hierarchy &h = s.hierarchy_;
  const uint32_t nPatches = uint32_t(h.patchCount());
  if (!(st.emitted > 0.0)) return 0.0;
  for (;;) {
    double remaining = 0.0;
    uint32_t shooter = 0;
    for (uint32_t p = 0; p < nPatches; ++p) {
      remaining += st.patchUnshot[p];
      if (st.patchUnshot[p] > st.patchUnshot[shooter]) shooter = p;
    }
    const double fraction = remaining / st.emitted;
    if (fraction <= o.tolerance) return fraction;
    if (stats.shots >= o.maxShots) return fraction;
    if (s.options_.cancel && s.options_.cancel->load()) {
      s.stats_.cancelled = true;
      return fraction;
    }

    // Shoot the patch's unshot radiosity along every link leaving its subtree
    pullUnshot(s, st, shooter);
    zeroUnshot(s, st, shooter);
    st.patchUnshot[shooter] = 0.0;
    for (uint32_t k = st.bySourceOffset[shooter]; k < st.bySourceOffset[shooter + 1]; ++k) {
      const Link &l = s.links_[st.bySource[k]];
      st.dH[l.receiver].add(l, l.sourceValue(st.Ubar[l.source], st.Umoment[l.source]));
      uint32_t q = h[l.receiver].patch;
      if (!st.isTouched[q]) st.isTouched[q] = 1, st.touched.push_back(q);
    }
    // The cluster links whose source holds the shooter, in link order: each as the patch link
    // r <- shooter with F = V k f_shooter (cluster.h), constant over the receiver
    st.clusterShot.clear();
    for (uint32_t a = s.clusters_.leafOf(shooter); a != kInvalidId; a = s.clusters_[a].parent)
      for (uint32_t k = st.clusterBySourceOffset[a]; k < st.clusterBySourceOffset[a + 1]; ++k)
        st.clusterShot.push_back(st.clusterBySource[k]);
    std::sort(st.clusterShot.begin(), st.clusterShot.end());
    for (uint32_t k : st.clusterShot) {
      const ClusterLink &cl = s.clusterLinks_[k];
      const uint32_t r = s.clusters_.patches(cl.receiver)[0];
      const double f = sourcePatchFactor(s.clusters_, *s.scene_, cl.source, shooter, h[r].centroid,
                                         s.scene_->patches[r].normal);
      if (!(f > 0.0)) continue;
      const Link l{r, shooter, float(cl.factor() * f), 0.0f, 0.0f};
      st.dH[r].add(l, st.Ubar[shooter]);
      if (!st.isTouched[r]) st.isTouched[r] = 1, st.touched.push_back(r);
    }
    std::sort(st.touched.begin(), st.touched.end());
    for (uint32_t q : st.touched) {
      st.patchUnshot[q] = pushDown(s, st, q, PushedLight{});
      st.isTouched[q] = 0;
    }
    st.touched.clear();
    ++stats.shots;

    if (o.snapshotEvery > 0 && o.snapshot && stats.shots % o.snapshotEvery == 0) {
      for (uint32_t p = 0; p < nPatches; ++p) s.pullUp(p);
      o.snapshot(s, stats.shots);
    }
  }
}

ShootStats ShootingSolver::solve(Solver &s, const ShootOptions &o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("--shoot-tolerance must be in (0, 1), got " + std::to_string(o.tolerance));
  Timer total;
  uint64_t rays0 = s.visibility_->raysCast();
  ShootStats stats;
  State st;
  double shootSeconds = 0.0;
  auto round = [&]() {
    Timer t;
    prepare(s, st);
    stats.remainingFraction = shootRound(s, st, o, stats);
    ++stats.rounds;
    finishRound(s);
    shootSeconds += t.seconds();
  };

  s.refinePass(true);
  s.stats_.refinePasses = 1;
  // Before any light has moved, the unshot radiosity is the emission (and B = E)
  st.U.assign(s.hierarchy_.size(), RGB(0.0));
  for (uint32_t id = 0; id < s.hierarchy_.size(); ++id)
    if (s.hierarchy_[id].isLeaf()) st.U[id] = s.emission(id);
  round();
  for (int pass = 1; pass < s.options_.maxRefinePasses; ++pass) {
    if (s.stats_.cancelled) break;
    size_t splits = s.refinePass(false);
    ++s.stats_.refinePasses;
    if (splits == 0) break;
    Timer t;
    residualFromJacobiStep(s, st);
    shootSeconds += t.seconds();
    round();
  }
  stats.converged = !s.stats_.cancelled && stats.remainingFraction <= o.tolerance;

  // Unconverged power: what is still unshot, as an RGB power
  RGB unshot(0.0);
  for (uint32_t id = 0; id < s.hierarchy_.size(); ++id)
    if (s.hierarchy_[id].isLeaf()) unshot += s.hierarchy_[id].area * glm::abs(st.U[id]);
  s.computeEnergy();
  s.energy_.unconverged = unshot;
  s.stats_.iterations = int(std::min<uint64_t>(stats.shots, uint64_t(INT32_MAX)));
  s.stats_.converged = stats.converged;
  s.stats_.secondsSolving += shootSeconds;
  s.stats_.rays = s.visibility_->raysCast() - rays0;
  s.stats_.secondsTotal = total.seconds();
  return stats;
}

}  // namespace hrad
