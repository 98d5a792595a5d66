// Enclosures and the energy report: which leaves are closed by front faces (their gathered light
// is normalised by their form-factor sum), what the error oracle reads of that, and where the
// emitted power goes.
#include "radiosity/solver.h"

#include "core/random.h"
#include "core/sampling.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hrad {

void Solver::normalizationWeights() {
  const uint32_t n = uint32_t(hierarchy_.size());
  enclosure_.share.assign(n, 0.0f), enclosure_.H.assign(n, 0.0f);  // (a loaded solution has none)
  std::vector<double> area(n, 0.0), H(n, 0.0);  // enclosed leaves' area and A H below each
  for (uint32_t id = n; id-- > 0;) {            // children have larger ids than their parents
    const Element &e = hierarchy_[id];
    if (e.isLeaf() && state_.enclosed[id] == 1) {
      area[id] = e.area;
      // What the leaf gathers (the direct light is not normalised)
      const RGB gathered =
          direct_->empty() ? state_.Hleaf[id] : state_.Hleaf[id] - state_.Hdirect[id];
      H[id] = e.area * std::max(0.0, luminance(gathered));
    }
    enclosure_.share[id] = float(std::min(1.0, area[id] / e.area));
    enclosure_.H[id] = area[id] > 0.0 ? float(H[id] / area[id]) : 0.0f;
    if (e.parent != kInvalidId) area[e.parent] += area[id], H[e.parent] += H[id];
  }
}

void Solver::classifyEnclosedLeaves() {
  if (!options_.normalizeEnclosed) return;
  constexpr int kRays = 16;
  // Thin glass passes part of the light to what lies behind it, on links through it: a ray goes
  // on through the front faces of glass (up to kPanes of them), and the leaf is closed where
  // what it meets then is a front face (a glass room is closed only if the rooms beyond its
  // panes are). A pane's back (one-sided glass) is not closed: the light it takes is lost.
  constexpr int kPanes = 8;
  const bool glass = visibility_->hasGlass();
  auto firstOpaqueHit = [&](const Vec3 &o, const Vec3 &d) {
    RayHit hit = visibility_->intersect(o, d, 0.0);
    for (int pane = 0; glass && hit.hit && hit.frontFace; ++pane) {
      if (!(visibility_->passThrough(hit.patch) > 0.0)) break;
      if (pane == kPanes) return RayHit{};  // (taken as an opening)
      hit = visibility_->intersect(o, d, hit.t + 4.0 * visibility_->epsilon());
    }
    return hit;
  };
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.size()), 64),
                    [&](const auto &range) {
                      std::vector<Vec3> origins;
                      for (uint32_t id = range.begin(); id != range.end(); ++id) {
                        if (!hierarchy_[id].isLeaf() || enclosure_.raysClosed[id] != -1) continue;
                        const Patch &P = hierarchy_.patchOf(id);
                        hierarchy_.stratified(id, kRays, 0xe7c105edu, origins);
                        uint64_t h = hashIds(id, 0x9d1u);
                        int8_t closed = 1;
                        for (int k = 0; k < kRays && closed; ++k) {
                          // Cosine-weighted direction about the normal
                          double u = radicalInverse2(uint32_t(k), uint32_t(h)),
                                 v = sobol2(uint32_t(k), uint32_t(h >> 32));
                          Vec3 d = cosineDirectionPolar(u, v, P.normal, P.tangent, P.bitangent);
                          // Lift the origin off the plane so grazing rays cannot hit coplanar
                          // neighbours
                          Vec3 o = origins[size_t(k)] + 4.0 * visibility_->epsilon() * P.normal;
                          RayHit hit = firstOpaqueHit(o, d);
                          if (!hit.hit) {
                            // A ray may slip through the seam between two patches: an opening must
                            // be seen twice
                            Vec3 d2 = glm::normalize(d) + 1e-3 * (P.tangent - 0.5 * P.bitangent);
                            hit = firstOpaqueHit(o, d2);
                          }
                          if (!hit.hit || !hit.frontFace) closed = 0;
                        }
                        enclosure_.raysClosed[id] = closed;
                      }
                    });
  // Sixteen rays miss openings of a few percent (a room's open side seen at a grazing angle),
  // and a leaf wrongly taken as enclosed has its irradiance scaled up by the missing fraction.
  // Openings seen from a leaf are seen from its neighbours too: a leaf counts as enclosed only if
  // no ray escapes from any leaf below its ancestor kPool levels up (16 times its area).
  constexpr int kPool = 2;
  const uint32_t n = uint32_t(hierarchy_.size());
  std::vector<uint8_t> open(n, 0);
  for (uint32_t id = n; id-- > 0;) {  // children have larger ids than their parents
    const Element &e = hierarchy_[id];
    if (e.isLeaf()) open[id] = enclosure_.raysClosed[id] == 0;
    if (open[id] && e.parent != kInvalidId) open[e.parent] = 1;
  }
  for (uint32_t id = 0; id < n; ++id) {
    if (!hierarchy_[id].isLeaf()) continue;
    uint32_t a = id;
    for (int k = 0; k < kPool && hierarchy_[a].parent != kInvalidId; ++k) a = hierarchy_[a].parent;
    state_.enclosed[id] = open[a] ? 0 : 1;
  }
}

namespace {
// Per element, the area average over its leaves of a per-leaf value (children have larger ids
// than their parents, and their areas sum to the parent's)
template <class V>
void leafAverages(const Hierarchy &h, std::vector<V> &value) {
  for (uint32_t id = uint32_t(h.size()); id-- > 0;) {
    const Element &e = h[id];
    if (!e.isLeaf()) value[id] /= e.area;
    if (e.parent != kInvalidId) value[e.parent] += e.area * value[id];
  }
}
}  // namespace

void Solver::sentRadiosity(std::vector<RGB> &out) const {
  const uint32_t n = uint32_t(hierarchy_.size());
  out.assign(n, RGB(0.0));
  for (uint32_t id = 0; id < n; ++id)
    if (hierarchy_[id].isLeaf()) out[id] = state_.sendScale[id] * state_.B[id];
  leafAverages(hierarchy_, out);
}

std::vector<double> Solver::gatheredFractions(const std::vector<double> &send,
                                              std::vector<double> *clusters) {
  const uint32_t n = uint32_t(hierarchy_.size());
  std::vector<double> mean(n, 0.0);
  // A cut-out covers only its opaque fraction of the receiver's hemisphere (what lies behind
  // its holes is seen through them, on links of its own)
  // Thin glass covers the hemisphere as much but passes its share of the light to what lies
  // behind it, which the links reach through it: weighed 1 - passThrough, so that the sum of an
  // enclosed leaf is 1 still (docs/algorithms.md, enclosure normalisation)
  for (uint32_t id = 0; id < n; ++id)
    if (hierarchy_[id].isLeaf()) mean[id] = send[id] * receivedShare(id);
  leafAverages(hierarchy_, mean);
  std::vector<Moment<double>> moment;
  firstMoments(hierarchy_, mean, moment);
  std::vector<double> f(n, 0.0);
  std::vector<Vec2> gradient(n, Vec2(0.0));
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 256), [&](const auto &range) {
    for (uint32_t id = range.begin(); id != range.end(); ++id)
      for (uint32_t k = state_.linkOffset[id]; k < state_.linkOffset[id + 1]; ++k) {
        const Link &l = state_.links[k];
        const double v = double(l.F) * l.sourceValue(mean[l.source], moment[l.source]);
        f[id] += v;
        gradient[id] += v * Vec2(l.slopeX, l.slopeY);
      }
  });
  if (!state_.clusterLinks.empty()) {
    const uint32_t patches = uint32_t(hierarchy_.patchCount());
    if (!clusters || clusters->empty()) {
      std::vector<RGB> B(patches);
      for (uint32_t p = 0; p < patches; ++p) B[p] = RGB(mean[p]);
      std::vector<PushedLight> gathered(patches);
      clusterLinks_.gather(state_.clusterLinks, B, nullptr, gathered, true);
      std::vector<double> part(patches);
      for (uint32_t p = 0; p < patches; ++p) part[p] = gathered[p].H.r;
      if (clusters) *clusters = part;
      for (uint32_t p = 0; p < patches; ++p) f[p] += part[p];
    } else {
      for (uint32_t p = 0; p < patches; ++p) f[p] += (*clusters)[p];
    }
  }
  for (uint32_t id = 0; id < n; ++id) {  // parents have smaller ids
    const uint32_t p = hierarchy_[id].parent;
    if (p == kInvalidId) continue;
    f[id] += f[p] + glm::dot(gradient[p], hierarchy_.centroidOffset(p, id));
    gradient[id] += gradient[p];
  }
  return f;
}

std::vector<double> Solver::receivedMeans(const std::vector<double> *receive) const {
  const uint32_t n = uint32_t(hierarchy_.size());
  // A cut-out receiver takes only its opaque fraction of what arrives (the rest passes its holes
  // to the surfaces behind, which have links of their own), thin glass all but what it passes
  // (on links through it)
  const bool cutOuts = visibility_->hasCutOuts(), glass = visibility_->hasGlass();
  if (!receive && !cutOuts && !glass) return {};
  std::vector<double> mean(n, 0.0);
  for (uint32_t id = 0; id < n; ++id) {
    if (!hierarchy_[id].isLeaf()) continue;
    if (!receive && !glass)
      mean[id] = state_.elementCoverage[id];  // (coverage^1)
    else
      mean[id] = (receive ? (*receive)[id] : 1.0) * (cutOuts || glass ? receivedShare(id) : 1.0);
  }
  leafAverages(hierarchy_, mean);
  return mean;
}

std::vector<double> Solver::deliveredFractions(const std::vector<double> *receive, bool geometric,
                                               std::vector<double> *clusters) const {
  // A link l = (r <- s) carries A_r F_l w_l(j) A_j / A_s B_j from leaf j below s to the leaves
  // i below r in proportion to their factor r_l(i), each weighted by receive(i): the fraction is
  // the sum over the links of j and its ancestors of (A_r F_l / A_s) w_l(j) times the mean of
  // receive r_l over r, linear over s like the receiver side's delivery and pushed down the same
  // way (parents have smaller ids).
  const uint32_t n = uint32_t(hierarchy_.size());
  const std::vector<double> mean = receivedMeans(receive);
  std::vector<Moment<double>> moment;
  if (!mean.empty()) firstMoments(hierarchy_, mean, moment);
  receive = mean.empty() ? nullptr : &mean;
  std::vector<double> carried(n, 0.0);
  std::vector<Vec2> gradient(n, Vec2(0.0));
  for (const Link &l : state_.links) {
    double c = hierarchy_[l.receiver].area * double(l.F) / hierarchy_[l.source].area;
    if (receive) {
      const Moment<double> &m = moment[l.receiver];
      c *= mean[l.receiver] + double(l.slopeX) * m.x + double(l.slopeY) * m.y;
    }
    carried[l.source] += c;
    gradient[l.source] += c * Vec2(l.sourceSlopeX, l.sourceSlopeY);
  }
  // and the cluster links their share of each source patch's light (cluster_links.h)
  if (!clusters) {
    clusterLinks_.addCarried(state_.clusterLinks, receive ? &mean : nullptr, carried, geometric);
  } else if (!state_.clusterLinks.empty()) {
    const size_t patches = hierarchy_.patchCount();
    if (clusters->empty()) {
      clusters->assign(patches, 0.0);
      clusterLinks_.addCarried(state_.clusterLinks, receive ? &mean : nullptr, *clusters,
                               geometric);
    }
    for (size_t p = 0; p < patches; ++p) carried[p] += (*clusters)[p];
  }
  for (uint32_t id = 0; id < n; ++id) {
    const uint32_t p = hierarchy_[id].parent;
    if (p == kInvalidId) continue;
    carried[id] += carried[p] + glm::dot(gradient[p], hierarchy_.centroidOffset(p, id));
    gradient[id] += gradient[p];
  }
  return carried;
}

void Solver::balanceEnclosures() {
  // The hierarchy's form factors F carry quadrature errors of a percent or so. An enclosed leaf
  // i gathers a form-factor sum of exactly 1 (its hemisphere is covered by front faces), and
  // all the light an enclosed leaf j sends arrives somewhere: with gather scales g and send
  // scales h, the operator g_i F_ij h_j keeps both if
  //   g_i = 1 / sum_j F_ij h_j   and   h_j = 1 / sum_i (A_i / A_j) g_i F_ij,
  // which alternating updates (Sinkhorn's iteration) reach geometrically. Normalising the
  // receivers alone (h = 1) is exact only for uniform radiosity: light sent from a bright
  // source whose links deliver 1 + d of it gains d at every bounce, and in a bright enclosure
  // the error grows like d / (1 - rho).
  const uint32_t n = uint32_t(hierarchy_.size());
  state_.receiveScale.assign(n, 1.0), state_.sendScale.assign(n, 1.0);
  sendScaled_ = receiveScaled_ = false;
  std::vector<uint32_t> enclosed;
  for (uint32_t id = 0; id < n; ++id)
    if (hierarchy_[id].isLeaf() && state_.enclosed[id] == 1) enclosed.push_back(id);
  if (enclosed.empty()) return;
  receiveScaled_ = true;
  // Scales stay within [1/2, 2]: a sum farther off is that of links that are not meant to
  // carry the light whole (a black lamp back's few links, which carry nothing). Clamped, not
  // left at 1 as it once was: a leaf whose sum moved across the limit between sweeps switched
  // its scale on and off, and the sweeps cycled instead of converging (a lamp 1 cm under the
  // ceiling, 100 of them: a balance off by 5%)
  auto scale = [](double f) { return f > 0.0 ? std::clamp(1.0 / f, 0.5, 2.0) : 1.0; };
  auto clamped = [](double f) { return !(f > 0.5 && f < 2.0); };
  std::vector<double> &g = state_.receiveScale, &h = state_.sendScale;
  // Each leaf's own delivery is balanced: the links carry a coarse source's light to its leaves
  // with linear weights, so a leaf's share of what they deliver is 10-30% off its own light
  // even where a patch's is within 1e-5 (the integrating cube), and radiosity varying over the
  // patch then gains or loses light at every bounce. Every enclosed leaf has a send scale, black
  // ones too (a lamp's black back, whose radiosity is 0): without theirs, the gather scales of
  // their viewers must make up for what the links carry from them, and the sums over the other
  // leaves cannot all reach 1. What is left then biases every leaf's delivery the same way (in
  // a sealed box at rho 0.99 by 2e-5, created at every bounce: a balance off by 1.8e-3)
  //
  // What a delivery error d_j costs: leaf j's light gains d_j at every bounce, so with the
  // enclosure's radiosity about uniform the balance is off by about sum A_j |d_j| / (S (1 -
  // rho)), S the enclosed area and rho its mean reflectance. Each sweep costs about two gathers,
  // so a pass takes kBalanceSweepsPerPass, and more (up to kBalanceSweeps) only while that
  // estimate is above a hundredth of the solver's tolerance and still falls by 1% a sweep (the
  // radiosity is not uniform: the sealed box at rho 0.99 was off by 10 times the estimate): 100
  // lamps hung 1 cm under a ceiling fall about 4% a sweep for 20 sweeps, then 20%, and their
  // balance went from 1.9% after 8 sweeps to 1.5e-4. As the cluster links' part is held
  // through the sweeps (below), they cost the element links alone: on a 5 607-quad cut of
  // lost-empire about 75 sweeps a pass took 2% of the solve's CPU time
  constexpr int kBalanceSweepsPerPass = 8;
  double S = 0.0, rhoS = 0.0;
  for (uint32_t id : enclosed) {
    const Element &e = hierarchy_[id];
    S += e.area, rhoS += e.area * luminance(state_.reflectanceOf(id, e.patch));
  }
  const double amplification = 1.0 / std::max(1.0 - rhoS / S, 1e-6);
  const double settled = 0.01 * options_.tolerance;
  // The cluster links' part of both sums is found in the first sweep and kept through the
  // others, and the gather scales are found once more with it at the end. Cluster links join
  // distant groups, each bringing less than one link's threshold, so the scales' changes move
  // their part at second order; finding it again every sweep made the sweeps most of the time
  // of a large model's solve (a 23 684-quad cut of lost-empire: 62 of 128 s)
  std::vector<double> clusterF, clusterC;
  bool converged = false;
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0;; ++it) {
    const std::vector<double> F = gatheredFractions(h, converged ? nullptr : &clusterF);
    for (uint32_t id : enclosed) g[id] = scale(F[id]);
    if (converged) break;
    const std::vector<double> C = deliveredFractions(&g, true, &clusterC);
    double worst = 0.0, off = 0.0;
    for (uint32_t id : enclosed) {
      if (!clamped(C[id])) {
        const double d = std::abs(h[id] * C[id] - 1.0);
        worst = std::max(worst, d), off += hierarchy_[id].area * d;
      }
      h[id] = scale(C[id]);
    }
    const double estimate = off / S * amplification;
    const bool enough =
        it + 1 >= kBalanceSweepsPerPass && (estimate < settled || !(estimate < 0.99 * previous));
    previous = estimate;
    if (worst < kBalanceTolerance || enough || it + 1 == kBalanceSweeps) {
      if (clusterF.empty()) {  // (the gather scales' sums are not stale)
        const std::vector<double> Fh = gatheredFractions(h);
        for (uint32_t id : enclosed) g[id] = scale(Fh[id]);
        break;
      }
      converged = true;
    }
  }
  for (uint32_t id : enclosed) sendScaled_ = sendScaled_ || h[id] != 1.0;
}

BalanceCause Solver::balanceCause() const {
  const uint32_t n = uint32_t(hierarchy_.size());
  const std::vector<double> carried =
      deliveredFractions(receiveScaled_ ? &state_.receiveScale : nullptr);
  std::vector<double> created(hierarchy_.patchCount(), 0.0), lost(hierarchy_.patchCount(), 0.0);
  BalanceCause c;
  for (uint32_t id = 0; id < n; ++id) {
    const Element &el = hierarchy_[id];
    if (!el.isLeaf()) continue;
    const double sent = el.area * luminance(state_.B[id]);
    const double d = state_.sendScale[id] * carried[id] - 1.0;
    if (d > 0.0) created[el.patch] += sent * d, c.created += sent * d;
    if (d < 0.0 && state_.enclosed[id] == 1) lost[el.patch] -= sent * d, c.lost -= sent * d;
  }
  for (uint32_t p = 0; p < created.size(); ++p) {
    if (created[p] > c.createdByPatch) c.createdByPatch = created[p], c.createdPatch = p;
    if (lost[p] > c.lostByPatch) c.lostByPatch = lost[p], c.lostPatch = p;
  }
  if (c.createdPatch != kInvalidId && !state_.clusterLinks.empty()) {
    // What the patch's light takes on cluster links whose visible fractions differ (each
    // leaf takes its root's share: cluster links land on root patches)
    std::vector<ClusterLink> mixed;
    for (const ClusterLink &l : state_.clusterLinks)
      if (std::abs(l.visibility - l.geometricVisibility) > BalanceCause::kMixedVisibility)
        mixed.push_back(l);
    std::vector<double> share(hierarchy_.patchCount(), 0.0);
    const std::vector<double> mean = receivedMeans(receiveScaled_ ? &state_.receiveScale : nullptr);
    clusterLinks_.addCarried(mixed, mean.empty() ? nullptr : &mean, share, false);
    for (uint32_t id = 0; id < n; ++id) {
      const Element &el = hierarchy_[id];
      if (el.isLeaf() && el.patch == c.createdPatch)
        c.createdMixed +=
            el.area * luminance(state_.B[id]) * state_.sendScale[id] * share[el.patch];
    }
  }
  return c;
}

RGB Solver::backAbsorption() const {
  RGB absorbed(0.0);
  for (uint32_t id = 0; id < hierarchy_.size(); ++id) {
    const Element &el = hierarchy_[id];
    if (el.isLeaf() && scene_->materialOf(scene_->patches[el.patch]).emitterBack)
      absorbed += el.area * state_.Hleaf[id];
  }
  return absorbed;
}

void Solver::computeEnergy() {
  // The fraction of each leaf's outgoing light that the links carry to a receiver (source
  // side), with the receivers' gather scales. The links are refined by what their receivers
  // need, so this is accurate even for sources that are never refined as receivers (a black
  // emitter), unlike the leaf's own gathering sum.
  const uint32_t n = uint32_t(hierarchy_.size());
  const std::vector<double> carried =
      deliveredFractions(receiveScaled_ ? &state_.receiveScale : nullptr);

  EnergyBalance e;
  e.unconverged = state_.energy.unconverged;
  for (uint32_t id = 0; id < n; ++id) {
    const Element &el = hierarchy_[id];
    if (!el.isLeaf()) continue;
    RGB E = state_.emission[el.patch], rho = state_.reflectanceOf(id, el.patch);
    e.emitted += el.area * E;
    if (!direct_->empty()) e.emitted += el.area * state_.HdirectDaylight[id];
    const RGB tau = glm::clamp(scene_->materialOf(scene_->patches[el.patch]).transmittance,
                               RGB(0.0), RGB(1.0) - rho);
    if (maxComponent(tau) > 0.0) {
      // Thin glass passes tau of its direct light and passThrough of the light it gathers: both
      // go on to the surfaces behind it, whose direct light and links (which see through the
      // pane) have them already, or out of the model, where the senders' undelivered light
      // counts them (the daylight is counted as emitted once). The glass absorbs the rest of
      // what it does not reflect
      const RGB direct = state_.Hdirect[id], gathered = state_.Hleaf[id] - direct;
      e.emitted -= el.area * tau * state_.HdirectDaylight[id];
      // (on a cut-out, its opaque part: rho is its footprint's mean already)
      const double c = state_.coverageOf(id), pass = visibility_->passThrough(el.patch);
      e.absorbed += el.area * ((RGB(c) - rho) * state_.Hleaf[id] - c * tau * direct -
                               RGB(c * pass) * gathered);
    } else {
      // (a cut-out's holes pass their light on to the surfaces behind: only the opaque part of
      // the leaf absorbs)
      e.absorbed += el.area * (RGB(state_.coverageOf(id)) - rho) * state_.Hleaf[id];
    }
    // Nothing escapes from an enclosed leaf (its whole hemisphere is covered by front faces)
    if (state_.enclosed[id] != 1)
      e.escaped += el.area * state_.B[id] * (1.0 - state_.sendScale[id] * carried[id]);
  }
  e.escaped = glm::max(e.escaped, RGB(0.0));
  e.absorbedBack = backAbsorption();
  if (!direct_->scene().luminaires.empty()) {
    // The luminaires' power, and their light that meets no front face
    e.emitted += direct_->luminairePower();
    e.escaped += direct_->luminaireEscaped();
  }
  state_.energy = e;
}

}  // namespace hrad
