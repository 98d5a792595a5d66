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
  std::vector<Moment<RGB>> Umoment;          // first moments of the unshot radiosity
  std::vector<PushedLight> dH;               // irradiance shot to each element, not yet pushed down
  std::vector<double> g, sent, patchUnshot;  // gather and send scales (Solver::gatherScale)
  std::vector<uint32_t> bySourceOffset, bySource;
  // Cluster links by source node: a shooting patch sends along those of its node's ancestors,
  // each patch's share found on the way (sourcePatchFactor), so they are never expanded into
  // one link per pair of patches (memory that grows with the square of the patch count)
  std::vector<uint32_t> clusterBySourceOffset, clusterBySource, clusterShot;
  std::vector<uint32_t> touched;
  std::vector<uint8_t> isTouched;
  double emitted = 0.0;  // luminance of the emitted power, W
};

ShootingSolver::ShootingSolver(const ShootOptions &options)
    : options_(options), st_(std::make_unique<State>()) {}

ShootingSolver::~ShootingSolver() = default;

void ShootingSolver::prepare(Solver &s) {
  State &st = *st_;
  const Hierarchy &h = s.hierarchy();
  const size_t n = h.size(), nPatches = h.patchCount();
  st.U.resize(n, RGB(0.0));
  st.Ubar.assign(n, RGB(0.0));
  st.Umoment.assign(n, Moment<RGB>{});
  st.dH.assign(n, PushedLight{});
  st.g.assign(n, 1.0), st.sent.assign(n, 1.0);
  for (uint32_t id = 0; id < n; ++id)
    if (h[id].isLeaf()) st.g[id] = s.gatherScale(id), st.sent[id] = s.sendScale(id);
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
  const std::vector<Link> &links = s.links();
  const std::vector<ClusterLink> &clusterLinks = s.clusterLinks();
  countingSort(
      nPatches, links.size(), [&](uint32_t k) { return h[links[k].source].patch; },
      st.bySourceOffset, st.bySource);
  countingSort(
      s.clusters().size(), clusterLinks.size(), [&](uint32_t k) { return clusterLinks[k].source; },
      st.clusterBySourceOffset, st.clusterBySource);
  st.isTouched.assign(nPatches, 0);
  st.touched.clear();
  st.patchUnshot.assign(nPatches, 0.0);
  for (uint32_t id = 0; id < n; ++id)
    if (h[id].isLeaf()) st.patchUnshot[h[id].patch] += h[id].area * luminanceAbs(st.U[id]);
  // The emitted power: the patches' emission, the luminaires' power and the daylight arriving
  // on the surfaces (0 without luminaires, sun or sky), as the gather's threshold counts it
  st.emitted = 0.0;
  for (uint32_t p = 0; p < nPatches; ++p)
    st.emitted += h[p].area * luminance(s.state().emission[p]);
  st.emitted += s.state().directLuminance;
}

// One Jacobi step B' = E + M B with the current links; the change B' - B is the new unshot
// radiosity (the residual of B for the links).
void ShootingSolver::residualFromJacobiStep(Solver &s) {
  const Hierarchy &h = s.hierarchy();
  const std::vector<RGB> &B = s.state().B;
  std::vector<RGB> Bold(B.begin(), B.end());
  s.gatherPushPull();
  st_->U.assign(h.size(), RGB(0.0));
  for (uint32_t id = 0; id < h.size(); ++id)
    if (h[id].isLeaf()) st_->U[id] = B[id] - Bold[id];
}

// Area averages and first moments (as firstMoments()) of the unshot radiosity below `id`, as
// the links send it (times the leaves' send scales).
void ShootingSolver::pullUnshot(const Solver &s, uint32_t id) {
  State &st = *st_;
  const Hierarchy &h = s.hierarchy();
  const Element &e = h[id];
  if (e.isLeaf()) {
    st.Ubar[id] = st.sent[id] * st.U[id];
    st.Umoment[id] = Moment<RGB>{};
    return;
  }
  RGB acc(0.0);
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    pullUnshot(s, c);
    acc += h[c].area * st.Ubar[c];
  }
  st.Ubar[id] = acc / e.area;
  Moment<RGB> m;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    addChildMoment(m, st.Umoment[c], st.Ubar[c], h[c].area / e.area, h.centroidOffset(id, c));
  st.Umoment[id] = m;
}

void ShootingSolver::zeroUnshot(const Solver &s, uint32_t id) {
  const Element &e = s.hierarchy()[id];
  if (e.isLeaf()) {
    st_->U[id] = RGB(0.0);
    return;
  }
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) zeroUnshot(s, c);
}

// Pushes gathered irradiance down to the leaves below `id`; returns their unshot power.
double ShootingSolver::pushDown(Solver &s, uint32_t id, const PushedLight &down) {
  State &st = *st_;
  const Element &e = s.hierarchy()[id];
  PushedLight acc = down;
  acc += st.dH[id];
  st.dH[id] = PushedLight{};
  const RGB Hacc = acc.H;
  if (e.isLeaf()) {
    if (Hacc != RGB(0.0)) {
      SolverState &state = s.state();
      RGB dHleaf = st.g[id] * Hacc;
      RGB dB = state.reflectanceOf(id, e.patch) * dHleaf;
      state.Hleaf[id] += dHleaf;
      state.B[id] += dB;
      st.U[id] += dB;
    }
    return e.area * luminanceAbs(st.U[id]);
  }
  double power = 0.0;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    power += pushDown(s, c, acc.shifted(s.hierarchy().centroidOffset(id, c)));
  return power;
}

void ShootingSolver::shoot(Solver &s, uint32_t shooter) {
  State &st = *st_;
  const Hierarchy &h = s.hierarchy();
  const ClusterTree &tree = s.clusters();
  pullUnshot(s, shooter);
  zeroUnshot(s, shooter);
  st.patchUnshot[shooter] = 0.0;
  for (uint32_t k = st.bySourceOffset[shooter]; k < st.bySourceOffset[shooter + 1]; ++k) {
    const Link &l = s.links()[st.bySource[k]];
    st.dH[l.receiver].add(l, l.sourceValue(st.Ubar[l.source], st.Umoment[l.source]));
    uint32_t q = h[l.receiver].patch;
    if (!st.isTouched[q]) st.isTouched[q] = 1, st.touched.push_back(q);
  }
  // The cluster links whose source holds the shooter, in link order: each as the patch link
  // r <- shooter with F = V k f_shooter (cluster.h), constant over the receiver
  st.clusterShot.clear();
  for (uint32_t a = tree.leafOf(shooter); a != kInvalidId; a = tree[a].parent)
    for (uint32_t k = st.clusterBySourceOffset[a]; k < st.clusterBySourceOffset[a + 1]; ++k)
      st.clusterShot.push_back(st.clusterBySource[k]);
  std::sort(st.clusterShot.begin(), st.clusterShot.end());
  const auto &patches = s.scene().patches;
  auto shootTo = [&](uint32_t r, double f, const ClusterLink &cl) {
    if (!(f > 0.0)) return;
    const Link l{r, shooter, float(cl.factor() * f), 0.0f, 0.0f};
    st.dH[r].add(l, st.Ubar[shooter]);
    if (!st.isTouched[r]) st.isTouched[r] = 1, st.touched.push_back(r);
  };
  for (uint32_t k : st.clusterShot) {
    const ClusterLink &cl = s.clusterLinks()[k];
    const ClusterLinks::Frame rf = s.clusterLinkData().frame(cl.receiver);
    if (tree[cl.receiver].isLeaf()) {
      shootTo(tree.patches(cl.receiver)[0],
              sourcePatchFactor(tree, s.scene(), cl.source, shooter, rf.c, rf.n), cl);
      continue;
    }
    // A group: every member takes its normal's share of the shooter's piece (as it gathers)
    PieceKernel K;
    const uint32_t q = sourcePatchPiece(tree, cl.source, shooter, rf.c, rf.n, K);
    if (q == kInvalidId) continue;
    const Patch &P = patches[shooter];
    const Vec3 delta = tree[tree.leafOf(shooter)].center - tree[q].center;
    for (uint32_t r : tree.patches(cl.receiver))
      shootTo(r, K.withNormal(patches[r].normal).patch(P.area, P.normal, delta), cl);
  }
  std::sort(st.touched.begin(), st.touched.end());
  for (uint32_t q : st.touched) {
    st.patchUnshot[q] = pushDown(s, q, PushedLight{});
    st.isTouched[q] = 0;
  }
  st.touched.clear();
}

double ShootingSolver::shootRound(Solver &s) {
  State &st = *st_;
  const uint32_t nPatches = uint32_t(s.hierarchy().patchCount());
  if (!(st.emitted > 0.0)) return 0.0;
  for (;;) {
    double remaining = 0.0;
    uint32_t shooter = 0;
    for (uint32_t p = 0; p < nPatches; ++p) {
      remaining += st.patchUnshot[p];
      if (st.patchUnshot[p] > st.patchUnshot[shooter]) shooter = p;
    }
    const double fraction = remaining / st.emitted;
    // Light that is passed on grows without bound when the links send back more than arrives
    // (each shot then adds more unshot power than it takes)
    if (!std::isfinite(fraction) || fraction > kDivergedFraction)
      throw s.divergenceError("after " + std::to_string(stats_.shots) +
                              " shots the unshot power is " +
                              (std::isfinite(fraction) ? std::to_string(fraction) + " times"
                                                       : std::string("not a finite multiple of")) +
                              " the emitted power");
    if (fraction <= options_.tolerance) return fraction;
    if (stats_.shots >= options_.maxShots) return fraction;
    if (s.options().cancel && s.options().cancel->load()) {
      s.state().stats.cancelled = true;
      return fraction;
    }
    shoot(s, shooter);
    ++stats_.shots;
    if (options_.snapshotEvery > 0 && options_.snapshot &&
        stats_.shots % options_.snapshotEvery == 0) {
      for (uint32_t p = 0; p < nPatches; ++p) s.pullUp(p);
      options_.snapshot(s, stats_.shots);
    }
  }
}

void ShootingSolver::round(Solver &s) {
  Timer t;
  prepare(s);
  stats_.remainingFraction = shootRound(s);
  ++stats_.rounds;
  // Interior radiosities, leaf irradiance, spreads: one gather and push-pull on the links
  for (uint32_t p = 0; p < s.hierarchy().patchCount(); ++p) s.pullUp(p);
  s.gatherPushPull();
  shootSeconds_ += t.seconds();
}

void ShootingSolver::start(Solver &s) {
  // Before any light has moved along the links, the unshot radiosity is the emission (and
  // B = E); with luminaires, sun or sky, every leaf's emission plus its reflected direct light,
  // B = E + rho H_direct (the leaves the first linking made have their own direct light by now)
  const Hierarchy &h = s.hierarchy();
  SolverState &state = s.state();
  const bool direct = !s.directLight().empty();
  st_->U.assign(h.size(), RGB(0.0));
  for (uint32_t id = 0; id < h.size(); ++id) {
    if (!h[id].isLeaf()) continue;
    if (direct) {
      state.Hleaf[id] = state.Hdirect[id];
      state.B[id] = s.emission(id) + s.reflectance(id) * state.Hdirect[id];
    }
    st_->U[id] = direct ? state.B[id] : s.emission(id);
  }
  if (direct)
    for (uint32_t p = 0; p < h.patchCount(); ++p) s.pullUp(p);
  round(s);
}

void ShootingSolver::refined(Solver &s) {
  Timer t;
  residualFromJacobiStep(s);
  shootSeconds_ += t.seconds();
  round(s);
}

void ShootingSolver::finish(Solver &s) {
  SolverState &state = s.state();
  stats_.converged = !state.stats.cancelled && stats_.remainingFraction <= options_.tolerance;
  // Unconverged power: what is still unshot, as an RGB power (kept by the energy report)
  RGB unshot(0.0);
  for (uint32_t id = 0; id < s.hierarchy().size(); ++id)
    if (s.hierarchy()[id].isLeaf()) unshot += s.hierarchy()[id].area * glm::abs(st_->U[id]);
  state.energy.unconverged = unshot;
  state.stats.iterations = int(std::min<uint64_t>(stats_.shots, uint64_t(INT32_MAX)));
  state.stats.converged = stats_.converged;
  state.stats.secondsSolving += shootSeconds_;
}

ShootStats ShootingSolver::solve(Solver &s, const ShootOptions &o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("the shooting tolerance must be in (0, 1), got " + std::to_string(o.tolerance));
  ShootingSolver shooting(o);
  s.solve(shooting);
  return shooting.stats();
}

}  // namespace hrad
