#include "radiosity/cluster_links.h"

#include "core/random.h"
#include "radiosity/oracle.h"
#include "radiosity/solver.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>

namespace hrad {

namespace {
// Counting sort of links by receiver (stable: each receiver's links keep their order), with
// offset[r] .. offset[r + 1] the links of receiver r among n
template <class L>
void sortByReceiver(std::vector<L> &links, size_t n, std::vector<uint32_t> &offset) {
  offset.assign(n + 1, 0);
  for (const L &l : links) ++offset[l.receiver + 1];
  for (size_t i = 0; i < n; ++i) offset[i + 1] += offset[i];
  std::vector<L> sorted(links.size());
  std::vector<uint32_t> next(offset.begin(), offset.end() - 1);
  for (const L &l : links) sorted[next[l.receiver]++] = l;
  links.swap(sorted);
}
}  // namespace

ClusterLinks::ClusterLinks(const Scene &scene, const Hierarchy &hierarchy)
    : scene_(&scene), hierarchy_(&hierarchy), tree_(scene, hierarchy) {
  offset_.assign(tree_.size() + 1, 0);
}

size_t ClusterLinks::memoryBytes() const {
  return tree_.size() * (sizeof(ClusterNode) + 2 * sizeof(glm::dmat3) + sizeof(double) +
                         2 * sizeof(uint32_t)) +
         F_.capacity() * sizeof(double);
}

void ClusterLinks::index(std::vector<ClusterLink> &links) {
  sortByReceiver(links, tree_.size(), offset_);
  // The patches' form-factor sums over their cluster links, to be found by the next gather
  F_.clear();
}

std::vector<double> ClusterLinks::patchRadiosity(const SolverState &state, bool initial) const {
  // Luminance of each patch's radiosity. Before the first gather only emission and the direct
  // light of luminaires, sun and sky are known (B = E + rho H_direct): each patch is given
  // B + rho * (emitted power / area) / (1 - mean rho), the radiosity of a closed room of that
  // mean reflectance lit uniformly.
  const auto &patches = scene_->patches;
  std::vector<double> B(patches.size());
  if (!initial) {
    for (uint32_t p = 0; p < patches.size(); ++p) B[p] = std::max(0.0, luminance(state.B[p]));
    return B;
  }
  double rhoMean = 0.0, area = 0.0;
  for (uint32_t p = 0; p < patches.size(); ++p) {
    rhoMean += patches[p].area * luminance(state.reflectance[p]);
    area += patches[p].area;
  }
  rhoMean = area > 0.0 ? std::min(rhoMean / area, 0.999) : 0.0;
  const double ambient = area > 0.0 ? state.emittedLuminance / area / (1.0 - rhoMean) : 0.0;
  for (uint32_t p = 0; p < patches.size(); ++p)
    B[p] = std::max(0.0, luminance(state.B[p]) + luminance(state.reflectance[p]) * ambient);
  return B;
}

std::vector<double> ClusterLinks::nodePower(const std::vector<double> &radiosity) const {
  // Luminance of the power leaving each node's patches
  std::vector<double> power(tree_.size(), 0.0);
  for (uint32_t id = uint32_t(tree_.size()); id-- > 0;) {  // children after their parents
    const ClusterNode &n = tree_[id];
    if (n.isLeaf()) {
      const uint32_t p = tree_.patches(id)[0];
      power[id] = scene_->patches[p].area * radiosity[p];
    } else {
      power[id] = power[n.child[0]] + power[n.child[1]];
    }
  }
  return power;
}

bool ClusterLinks::acceptable(uint32_t r, uint32_t s, const std::vector<double> &power,
                              double threshold) const {
  const ClusterNode &R = tree_[r], &S = tree_[s];
  if (r == s) return false;
  constexpr double kTie = Solver::kTie;
  const double dc = glm::length(R.center - S.center);
  if (!(R.radius + S.radius <= ClusterTree::kFarField * dc * (1.0 - kTie))) return false;
  const double dmin = tree_.boxDistance(r, s);
  if (!(dmin > kTie / hierarchy_->inverseExtent())) return false;
  // The power that can arrive, not only what is reflected: a black receiver's irradiance (a
  // sensor plane) is an output too
  return R.area * power[s] / (kPi * dmin * dmin) <= threshold * (1.0 - kTie);
}

void ClusterLinks::link(const std::vector<NodePair> &pairs, const std::vector<double> &power,
                        double threshold, std::vector<ClusterLink> &out,
                        std::vector<NodePair> &rootPairs, CancelPoll *poll,
                        Progress *progress) const {
  const auto &patches = scene_->patches;
  std::vector<NodePair> roots;
  // The pairs given are split (the caller decided so); the pairs that produces are tested
  std::vector<NodePair> stack;
  // Receivers are split down to single patches first: a cluster link always lands on one
  // patch, with its own visibility and kernel (a group of receivers would share a visibility
  // that can be wrong for a patch hidden from the source, such as a ceiling just above a lamp)
  auto splitPair = [&](uint32_t r, uint32_t s) {
    const ClusterNode &R = tree_[r], &S = tree_[s];
    if (!R.isLeaf()) {
      stack.push_back({R.child[1], s}), stack.push_back({R.child[0], s});
    } else if (!S.isLeaf()) {
      stack.push_back({r, S.child[1]}), stack.push_back({r, S.child[0]});
    } else {
      const uint32_t pr = tree_.patches(r)[0], ps = tree_.patches(s)[0];
      if (pr != ps && mayExchange(patches[pr], patches[ps])) roots.push_back({pr, ps});
    }
  };
  for (auto it = pairs.rbegin(); it != pairs.rend(); ++it) splitPair(it->first, it->second);
  for (uint64_t pops = 0; !stack.empty(); ++pops) {
    if (pops % 4096 == 0) {
      if (poll && poll->stop()) throw Interrupted();
      if (progress) progress->update(4096);
    }
    const auto [r, s] = stack.back();
    stack.pop_back();
    if (tree_[r].isLeaf() && !tree_[s].isLeaf() && acceptable(r, s, power, threshold)) {
      // Far apart and negligible: one link, unless nothing of the source faces the receiver
      const uint32_t pr = tree_.patches(r)[0];
      if (farFieldSum(tree_, s, (*hierarchy_)[pr].centroid, patches[pr].normal) > 0.0)
        out.push_back(ClusterLink{r, s});
      continue;
    }
    splitPair(r, s);
  }
  // Root pairs in the order of the pairwise loop, so element ids do not depend on the tree
  std::sort(roots.begin(), roots.end());
  rootPairs.insert(rootPairs.end(), roots.begin(), roots.end());
}

float ClusterLinks::visibleFraction(uint32_t pr, bool byPower, uint64_t seed,
                                    const std::vector<Vec3> &moment, const Visibility &visibility,
                                    DrawScratch &d) const {
  constexpr int kPairs = 16;
  const auto &patches = scene_->patches;
  d.segments.clear(), d.weights.clear();
  const Patch &R = patches[pr];
  auto upTo = [&](size_t j) { return byPower ? d.pieces[j].power : d.pieces[j].geometry; };
  hierarchy_->stratified(pr, 0, kPairs, seed, d.origins);  // the k-th is the k-th alone
  // The draws rise with k (one per stratum), so the piece holding each is found by one scan of
  // the cumulative weights for all of them
  size_t j = 0;
  for (int k = 0; k < kPairs; ++k) {
    const double v =
        (double(k) + hashToUnit(hashIds(seed, k, 1))) / kPairs * upTo(d.pieces.size() - 1);
    while (j + 1 < d.pieces.size() && upTo(j) <= v) ++j;
    const double below = j > 0 ? upTo(j - 1) : 0.0, w = upTo(j) - below;
    const double vj = w > 0.0 ? std::clamp((v - below) / w, 0.0, 1.0 - 0x1.0p-53) : 0.0;
    const Vec3 &u = d.pieces[j].u;
    const uint32_t ps = drawPatch(tree_, d.pieces[j].node, vj, [&](uint32_t c) {
      return glm::dot(byPower ? moment[c] : tree_[c].areaNormal, u);
    });
    hierarchy_->stratified(ps, k, 1, seed ^ 0x5eedu, d.pt);
    appendWeightedSegments(d.origins[size_t(k)], R.normal, d.pt, patches[ps].normal,
                           visibility.epsilon(), d.segments, d.weights);
  }
  if (d.segments.empty()) return 1.0f;
  d.visible.resize(d.segments.size());
  visibility.visible(d.segments, d.visible);
  double wv = 0.0, wsum = 0.0;
  for (size_t k = 0; k < d.segments.size(); ++k) {
    wsum += d.weights[k];
    if (d.visible[k]) wv += d.weights[k];
  }
  return wsum > 0.0 ? float(wv / wsum) : 1.0f;
}

uint64_t ClusterLinks::estimateVisibility(std::vector<ClusterLink> &links,
                                          const std::vector<double> &radiosity,
                                          const Visibility &visibility, CancelPoll *poll,
                                          Progress *progress) {
  // Kernel-weighted visible fractions of 16 pairs of points each: the source's patches drawn in
  // proportion to the light they send to the receiver (f B_s, cluster.h) for the transfer, whose
  // bright parts may be hidden or not unlike the rest (a lit spot of ceiling just above a lamp
  // is hidden from the floor by the lamp), and in proportion to f for the form-factor sum. The
  // draws go through the source's pieces and then down the tree (drawPatch), so a link costs
  // its pieces and the tree's depth, not one term per patch.
  const auto &patches = scene_->patches;
  // sum A_s B_s n_s (luminance) of every node and its first moment about the node's center: a
  // piece's light toward a point is K.sum of those (PieceKernel)
  std::vector<Vec3> moment(tree_.size(), Vec3(0.0));
  std::vector<glm::dmat3> first(tree_.size(), glm::dmat3(0.0));
  for (uint32_t id = uint32_t(tree_.size()); id-- > 0;) {
    const ClusterNode &n = tree_[id];
    if (n.isLeaf()) {
      const uint32_t p = tree_.patches(id)[0];
      moment[id] = patches[p].area * radiosity[p] * patches[p].normal;
    } else {
      moment[id] = moment[n.child[0]] + moment[n.child[1]];
      for (uint32_t c : n.child)
        first[id] += first[c] + glm::outerProduct(moment[c], tree_[c].center - n.center);
    }
  }
  // Links drawn by earlier radiosities keep their visibility where the source's radiosities
  // have stayed in proportion to those (a visible fraction drawn by weights within a factor
  // 1 + kReweigh of each other moves by at most kReweigh / 2, far below the noise of 16 pairs);
  // a source of uniform radiosity takes the geometric fraction
  uint8_t generation = ClusterLink::kWeightsUnknown;
  if (!weights_.empty() && weights_.back() == radiosity) {
    generation = uint8_t(weights_.size() - 1);
  } else if (weights_.size() < ClusterLink::kWeightsGeometric) {
    generation = uint8_t(weights_.size());
    weights_.push_back(radiosity);
  }
  std::vector<std::vector<uint8_t>> proportional(weights_.size());
  for (const ClusterLink &l : links)
    if (l.weights < weights_.size() && l.weights != generation && proportional[l.weights].empty())
      proportional[l.weights] = proportionalNodes(radiosity, &weights_[l.weights]);
  const std::vector<uint8_t> uniform = proportionalNodes(radiosity, nullptr);
  std::atomic<uint64_t> visibilityDraws{0};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, links.size(), 16), [&](const auto &range) {
    DrawScratch d;
    uint64_t draws = 0, counted = 0;
    // (a range can be much larger than the grain size: polled per link, counted per 64)
    for (size_t i = range.begin(); i != range.end(); ++i) {
      if (poll && poll->stop()) break;
      if (progress && ++counted == 64) progress->update(counted), counted = 0;
      ClusterLink &l = links[i];
      const uint32_t pr = tree_.patches(l.receiver)[0];
      const Patch &R = patches[pr];
      d.pieces.clear();
      double power = 0.0, geometry = 0.0;
      forEachSourcePiece(tree_, l.source, (*hierarchy_)[pr].centroid, R.normal,
                         [&](uint32_t q, const PieceKernel &K) {
                           power += std::max(0.0, K.sum(moment[q], first[q]));
                           geometry += pieceFormFactor(tree_, q, K);
                           d.pieces.push_back({q, K.u, power, geometry});
                         });
      if (!(geometry > 0.0)) {
        l.visibility = l.geometricVisibility = 1.0f;
        continue;
      }
      const uint64_t seed = hashIds(l.receiver, l.source, 0xc1u);
      // Geometry does not change: once, when the link is made
      if (l.geometricVisibility < 0.0f) {
        l.geometricVisibility = visibleFraction(pr, false, seed, moment, visibility, d);
        ++draws;
        // 2x2 points over the receiver, as element links, unless it is small against the
        // distance (the centroid is then within (radius / distance)^2 < 1e-3 of their mean)
        const ClusterNode &Rn = tree_[l.receiver];
        const double dc = glm::length(tree_[l.source].center - (*hierarchy_)[pr].centroid);
        hierarchy_->quadrature(pr, Rn.radius > 0.03 * dc ? 4 : 1, d.quad);
        double exact = 0.0;
        for (const Vec3 &x : d.quad) exact += closedFormSum(tree_, *scene_, l.source, x, R.normal);
        l.scale = float(exact / double(d.quad.size()) / geometry);
      }
      if (!(power > 0.0)) {
        l.visibility = l.geometricVisibility, l.weights = ClusterLink::kWeightsUnknown;
      } else if (l.weights < proportional.size() &&
                 (l.weights == generation ||
                  (!proportional[l.weights].empty() && proportional[l.weights][l.source]))) {
        // drawn by these radiosities, or by radiosities in proportion to these: kept
      } else if (uniform[l.source]) {
        l.visibility = l.geometricVisibility, l.weights = ClusterLink::kWeightsGeometric;
      } else {
        l.visibility = visibleFraction(pr, true, seed, moment, visibility, d),
        l.weights = generation;
        ++draws;
      }
    }
    visibilityDraws += draws;
    if (progress && counted > 0) progress->update(counted);
  });
  return visibilityDraws.load();
}

std::vector<double> ClusterLinks::normalizationBound(const SolverState &state) const {
  // A_r H_r (luminance) of each root patch with a leaf whose gathered light is normalised by its
  // form-factor sum (Solver::classifyEnclosedLeaves), else 0
  const Hierarchy &h = *hierarchy_;
  const uint32_t P = uint32_t(h.patchCount());
  std::vector<double> out(P, 0.0);
  std::vector<uint8_t> normalised(P, 0);
  for (uint32_t id = 0; id < h.size(); ++id) {
    const Element &e = h[id];
    if (!e.isLeaf()) continue;
    out[e.patch] += e.area * std::max(0.0, luminance(state.Hleaf[id]));
    if (state.enclosed[id] == 1) normalised[e.patch] = 1;
  }
  for (uint32_t p = 0; p < P; ++p)
    if (!normalised[p]) out[p] = 0.0;
  return out;
}

bool ClusterLinks::normalizationMatters(const ClusterLink &l, const std::vector<double> &bound,
                                        double threshold) const {
  // A cluster link's form factor reaches every leaf of its receiver alike, but with partial
  // visibility some leaves see the source and others do not, and a normalised leaf's whole
  // irradiance moves with the error of its form-factor sum: up to A_r H_r F_unoccluded watts
  if (!(l.geometricVisibility > 0.0f && l.geometricVisibility < 1.0f)) return false;
  const uint32_t r = tree_.patches(l.receiver)[0];
  if (!(bound[r] > 0.0)) return false;
  const Patch &R = scene_->patches[r];
  const double unoccluded =
      double(l.scale) * farFieldSum(tree_, l.source, (*hierarchy_)[r].centroid, R.normal);
  return bound[r] * unoccluded > threshold;
}

std::vector<uint8_t> ClusterLinks::proportionalNodes(const std::vector<double> &radiosity,
                                                     const std::vector<double> *reference) const {
  // Per node the range of radiosity / reference over its patches; a patch dark in one and not
  // in the other makes the node not proportional, one dark in both counts for nothing
  const uint32_t nodes = uint32_t(tree_.size());
  std::vector<double> lo(nodes, std::numeric_limits<double>::infinity()), hi(nodes, 0.0);
  std::vector<uint8_t> out(nodes, 1);
  for (uint32_t id = nodes; id-- > 0;) {  // children after their parents
    const ClusterNode &n = tree_[id];
    if (n.isLeaf()) {
      const uint32_t p = tree_.patches(id)[0];
      const double b = radiosity[p], ref = reference ? (*reference)[p] : 1.0;
      if (b > 0.0 && ref > 0.0)
        lo[id] = hi[id] = b / ref;
      else if (b > 0.0 || ref > 0.0)
        out[id] = 0;
      continue;
    }
    const uint32_t a = n.child[0], b = n.child[1];
    lo[id] = std::min(lo[a], lo[b]), hi[id] = std::max(hi[a], hi[b]);
    out[id] = out[a] && out[b] && hi[id] <= lo[id] * (1.0 + kReweigh);
  }
  return out;
}

namespace {
// Per node the sums m = A_s B_s n_s (columns R, G, B) and, per channel, the first moment
// N = sum A_s B_s n_s delta_s^T about the node's center: a whole piece sends K.sum(m, N) toward
// a receiver (PieceKernel). For a node of one normal n, m = n S^T and N = n D^T with
// S = sum A_s B_s and D = sum A_s B_s delta_s, which is all such a node keeps
struct NodeLight {
  struct Flat {
    RGB S{0.0};
    std::array<Vec3, 3> D{Vec3(0.0), Vec3(0.0), Vec3(0.0)};
  };
  struct Mixed {
    glm::dmat3 m{0.0};
    std::array<glm::dmat3, 3> N{glm::dmat3(0.0), glm::dmat3(0.0), glm::dmat3(0.0)};
  };
  std::vector<Flat> flat;
  std::vector<Mixed> mixed;

  NodeLight(const ClusterTree &tree, const Scene &scene, const std::vector<RGB> &B)
      : flat(tree.size()), mixed(tree.size()) {
    for (uint32_t id = uint32_t(tree.size()); id-- > 0;) {  // children before their parents
      const ClusterNode &n = tree[id];
      if (n.isLeaf()) {
        const uint32_t p = tree.patches(id)[0];
        flat[id].S = scene.patches[p].area * B[p];
        continue;
      }
      if (tree[id].oneNormal()) {
        Flat &L = flat[id];
        for (uint32_t c : n.child) {
          const Flat &C = flat[c];
          const Vec3 dc = tree[c].center - n.center;
          L.S += C.S;
          for (int ch = 0; ch < 3; ++ch) L.D[ch] += C.D[ch] + C.S[ch] * dc;
        }
      } else {
        Mixed &L = mixed[id];
        for (uint32_t c : n.child) {
          const glm::dmat3 mc = momentOf(tree, c);
          const Vec3 dc = tree[c].center - n.center;
          L.m += mc;
          for (int ch = 0; ch < 3; ++ch)
            L.N[ch] += (tree[c].oneNormal() ? glm::outerProduct(tree[c].coneAxis, flat[c].D[ch])
                                            : mixed[c].N[ch]) +
                       glm::outerProduct(mc[ch], dc);
        }
      }
    }
  }
  glm::dmat3 momentOf(const ClusterTree &tree, uint32_t id) const {
    if (!tree[id].oneNormal()) return mixed[id].m;
    const Vec3 &n = tree[id].coneAxis;
    return glm::dmat3(n * flat[id].S.r, n * flat[id].S.g, n * flat[id].S.b);
  }
  // What piece q sends toward the receiver of kernel K
  RGB sent(const ClusterTree &tree, uint32_t q, const PieceKernel &K) const {
    if (tree[q].oneNormal()) {
      // k u . m - w . D with m = n S^T, N = n D^T
      const Vec3 &n = tree[q].coneAxis;
      const Flat &L = flat[q];
      const double ku = K.k * glm::dot(n, K.u);
      const Vec3 w = K.flatWeight(n);
      return RGB(std::max(0.0, ku * L.S.r - glm::dot(w, L.D[0])),
                 std::max(0.0, ku * L.S.g - glm::dot(w, L.D[1])),
                 std::max(0.0, ku * L.S.b - glm::dot(w, L.D[2])));
    }
    const Mixed &L = mixed[q];
    return RGB(std::max(0.0, K.sum(L.m[0], L.N[0])), std::max(0.0, K.sum(L.m[1], L.N[1])),
               std::max(0.0, K.sum(L.m[2], L.N[2])));
  }
};
}  // namespace

void ClusterLinks::gather(const std::vector<ClusterLink> &links, const std::vector<RGB> &B,
                          std::vector<RGB> *H, std::vector<PushedLight> &gathered, bool geometric) {
  if (links.empty()) return;
  const auto &patches = scene_->patches;
  const NodeLight light(tree_, *scene_, B);
  // Each root patch gathers on the cluster links of its single-patch node, and sums their
  // form factors once after they change (formFactor(), through the same pieces)
  const bool formFactors = F_.empty();
  if (formFactors) F_.assign(patches.size(), 0.0);
  tbb::parallel_for(
      tbb::blocked_range<uint32_t>(0, uint32_t(patches.size()), 16), [&](const auto &range) {
        for (uint32_t p = range.begin(); p != range.end(); ++p) {
          const uint32_t a = tree_.leafOf(p);
          if (offset_[a] == offset_[a + 1]) continue;
          RGB Hp(0.0);
          double F = 0.0;
          for (uint32_t k = offset_[a]; k < offset_[a + 1]; ++k) {
            const ClusterLink &l = links[k];
            RGB h(0.0);
            double f = 0.0;
            forEachSourcePiece(tree_, l.source, (*hierarchy_)[p].centroid, patches[p].normal,
                               [&](uint32_t q, const PieceKernel &K) {
                                 if (formFactors) f += pieceFormFactor(tree_, q, K);
                                 h += light.sent(tree_, q, K);
                               });
            Hp += (geometric ? l.geometricFactor() : l.factor()) * h;
            F += l.geometricFactor() * f;
          }
          if (formFactors) F_[p] = F;
          gathered[p].H += Hp, gathered[p].F += F_[p];
          if (H) (*H)[p] += Hp;
        }
      });
}

double ClusterLinks::formFactor(const ClusterLink &l) const {
  const uint32_t r = tree_.patches(l.receiver)[0];
  const double f =
      farFieldSum(tree_, l.source, (*hierarchy_)[r].centroid, scene_->patches[r].normal);
  return l.geometricFactor() * f;
}

double ClusterLinks::addFormFactors(const std::vector<ClusterLink> &links, uint32_t patch,
                                    double f) const {
  if (!F_.empty()) return f + F_[patch];
  for (uint32_t k = begin(patch); k < end(patch); ++k) f += formFactor(links[k]);
  return f;
}

std::vector<Link> ClusterLinks::expand(const std::vector<ClusterLink> &links) const {
  std::vector<Link> out;
  const auto &patches = scene_->patches;
  for (const ClusterLink &l : links) {
    const uint32_t r = tree_.patches(l.receiver)[0];
    forEachSourcePatch(tree_, *scene_, l.source, (*hierarchy_)[r].centroid, patches[r].normal,
                       [&](uint32_t s, double f) {
                         out.push_back(Link{r, s, float(l.factor() * f), 0.0f, 0.0f});
                       });
  }
  return out;
}

void ClusterLinks::addCarried(const std::vector<ClusterLink> &links,
                              const std::vector<double> *receiverScale,
                              std::vector<double> &carried, bool geometric) const {
  // A cluster link carries A_r F(r <- s) / A_s of each source patch's light (cluster.h): with
  // the transfer's factor, so that what the sources send adds up to what the receivers gather.
  // Patch s at delta from the center of a piece q gets A_r V k n_s . (k_q u_q + L_q delta)
  // (PieceKernel), so the pieces collect A_r V k k_q u_q and A_r V k L_q, and each patch takes
  // its normal's share of what its node and the node's ancestors collected, moved to its center.
  if (links.empty()) return;
  std::vector<Vec3> collected(tree_.size(), Vec3(0.0));
  std::vector<glm::dmat3> slope(tree_.size(), glm::dmat3(0.0));
  for (const ClusterLink &l : links) {
    const uint32_t r = tree_.patches(l.receiver)[0];
    const Patch &R = scene_->patches[r];
    const double scale = R.area * (geometric ? l.geometricFactor() : l.factor()) *
                         (receiverScale ? (*receiverScale)[r] : 1.0);
    forEachSourcePiece(tree_, l.source, (*hierarchy_)[r].centroid, R.normal,
                       [&](uint32_t q, const PieceKernel &K) {
                         collected[q] += scale * K.k * K.u;
                         slope[q] += scale * K.gradient();
                       });
  }
  for (uint32_t q = 0; q < tree_.size(); ++q) {  // parents before their children
    const ClusterNode &node = tree_[q];
    if (node.parent != kInvalidId) {
      const uint32_t p = node.parent;
      collected[q] += collected[p] + slope[p] * (node.center - tree_[p].center);
      slope[q] += slope[p];
    }
    if (node.isLeaf()) {
      const uint32_t s = tree_.patches(q)[0];
      carried[s] += std::max(0.0, glm::dot(scene_->patches[s].normal, collected[q]));
    }
  }
}

}  // namespace hrad
