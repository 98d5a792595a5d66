#include "radiosity/cluster_links.h"

#include "core/random.h"
#include "radiosity/formfactor.h"
#include "radiosity/oracle.h"
#include "radiosity/solver.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <unordered_map>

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

// What the gathers read of the patches' light, per node (not in an unnamed namespace:
// ClusterLinks::gatherGroups takes it) Per node the sums m = A_s B_s n_s (columns R, G, B) and, per
// channel, the first moment N = sum A_s B_s n_s delta_s^T about the node's center: a whole piece
// sends K.sum(m, N) toward a receiver (PieceKernel). For a node of one normal n, m = n S^T and N =
// n D^T with S = sum A_s B_s and D = sum A_s B_s delta_s, which is all such a node keeps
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
      : flat(tree.oneNormalCount()), mixed(tree.size() - tree.oneNormalCount()) {
    for (uint32_t id : tree.bottomUp()) {  // children before their parents
      const ClusterNode &n = tree[id];
      if (n.isLeaf()) {
        const uint32_t p = tree.patches(id)[0];
        flat[tree.slot(id)].S = scene.patches[p].area * B[p];
        continue;
      }
      if (tree[id].oneNormal()) {
        Flat &L = flat[tree.slot(id)];
        for (uint32_t c : n.child) {
          const Flat &C = flat[tree.slot(c)];
          const Vec3 dc = tree[c].center - n.center;
          L.S += C.S;
          for (int ch = 0; ch < 3; ++ch) L.D[ch] += C.D[ch] + C.S[ch] * dc;
        }
      } else {
        Mixed &L = mixed[tree.slot(id)];
        for (uint32_t c : n.child) {
          const glm::dmat3 mc = momentOf(tree, c);
          const Vec3 dc = tree[c].center - n.center;
          L.m += mc;
          for (int ch = 0; ch < 3; ++ch)
            L.N[ch] +=
                (tree[c].oneNormal() ? glm::outerProduct(tree[c].coneAxis, flat[tree.slot(c)].D[ch])
                                     : mixed[tree.slot(c)].N[ch]) +
                glm::outerProduct(mc[ch], dc);
        }
      }
    }
  }
  glm::dmat3 momentOf(const ClusterTree &tree, uint32_t id) const {
    if (!tree[id].oneNormal()) return mixed[tree.slot(id)].m;
    const Vec3 &n = tree[id].coneAxis;
    return glm::dmat3(n * flat[tree.slot(id)].S.r, n * flat[tree.slot(id)].S.g,
                      n * flat[tree.slot(id)].S.b);
  }
  // What piece q sends toward the receiver of kernel K
  RGB sent(const ClusterTree &tree, uint32_t q, const PieceKernel &K) const {
    if (tree[q].oneNormal()) {
      // k u . m - w . D with m = n S^T, N = n D^T
      const Vec3 &n = tree[q].coneAxis;
      const Flat &L = flat[tree.slot(q)];
      const double ku = K.k * glm::dot(n, K.u);
      const Vec3 w = K.flatWeight(n);
      return RGB(std::max(0.0, ku * L.S.r - glm::dot(w, L.D[0])),
                 std::max(0.0, ku * L.S.g - glm::dot(w, L.D[1])),
                 std::max(0.0, ku * L.S.b - glm::dot(w, L.D[2])));
    }
    const Mixed &L = mixed[tree.slot(q)];
    return RGB(std::max(0.0, K.sum(L.m[0], L.N[0])), std::max(0.0, K.sum(L.m[1], L.N[1])),
               std::max(0.0, K.sum(L.m[2], L.N[2])));
  }
  // What piece q sends toward a group of receivers at K's point, per channel, as a linear
  // function of the receiver's normal (PieceKernel::normalWeight; unclamped)
  // Piece q's sums in channel ch as m and N (a node of one normal keeps S and D alone)
  void sums(const ClusterTree &tree, uint32_t q, int ch, Vec3 &m, glm::dmat3 &N) const {
    if (tree[q].oneNormal()) {
      const Vec3 &n = tree[q].coneAxis;
      m = n * flat[tree.slot(q)].S[ch], N = glm::outerProduct(n, flat[tree.slot(q)].D[size_t(ch)]);
    } else {
      m = mixed[tree.slot(q)].m[ch], N = mixed[tree.slot(q)].N[size_t(ch)];
    }
  }
  std::array<Vec3, 3> sentWeight(const ClusterTree &tree, uint32_t q, const PieceKernel &K) const {
    std::array<Vec3, 3> w;
    if (tree[q].oneNormal()) {
      const Vec3 &n = tree[q].coneAxis;
      const Flat &L = flat[tree.slot(q)];
      for (int ch = 0; ch < 3; ++ch) w[size_t(ch)] = K.flatNormalWeight(n, L.S[ch], L.D[ch]);
    } else {
      const Mixed &L = mixed[tree.slot(q)];
      for (int ch = 0; ch < 3; ++ch) w[size_t(ch)] = K.normalWeight(L.m[ch], L.N[ch]);
    }
    return w;
  }
};

// What a group of receivers gathers, as linear functions of a member's normal n (n . W), to
// first order in the member's position x about the group's center c: W(x) = W + G (x - c).
// Index 3 is the form-factor sum, 0-2 the light per channel.
struct GroupField {
  std::array<Vec3, 4> W{Vec3(0.0), Vec3(0.0), Vec3(0.0), Vec3(0.0)};
  std::array<glm::dmat3, 4> G{glm::dmat3(0.0), glm::dmat3(0.0), glm::dmat3(0.0), glm::dmat3(0.0)};
  // Adds o, taken about a point at offset delta from this field's own
  void addShifted(const GroupField &o, const Vec3 &delta) {
    for (size_t i = 0; i < 4; ++i) W[i] += o.W[i] + o.G[i] * delta, G[i] += o.G[i];
  }
};

ClusterLinks::ClusterLinks(const Scene &scene, const Hierarchy &hierarchy, bool groups)
    : scene_(&scene), hierarchy_(&hierarchy), tree_(scene, hierarchy), groups_(groups) {
  offset_.assign(tree_.size() + 1, 0);
  const uint32_t spatial = uint32_t(tree_.spatialSize()), n = uint32_t(tree_.size());
  std::vector<uint8_t> inner(n, 0);
  for (uint32_t q = spatial; q < n; ++q)
    for (uint32_t c : tree_[q].child) inner[c] = 1;
  for (uint32_t q = spatial; q < n; ++q)
    if (!inner[q]) classRoots_.push_back(q);
}

size_t ClusterLinks::memoryBytes() const {
  return tree_.memoryBytes() + F_.capacity() * sizeof(double);
}

void ClusterLinks::index(std::vector<ClusterLink> &links) {
  sortByReceiver(links, tree_.size(), offset_);
  // Which nodes hold a group's link, at them or below (the gather visits those)
  groupBelow_.assign(tree_.size(), 0);
  groupReceivers_ = false;
  for (const ClusterLink &l : links)
    if (!tree_[l.receiver].isLeaf()) groupBelow_[l.receiver] = 1, groupReceivers_ = true;
  for (uint32_t id : tree_.bottomUp())  // children before their parents
    if (!tree_[id].isLeaf())
      for (uint32_t c : tree_[id].child)
        if (groupBelow_[c]) groupBelow_[id] = 1;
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
  for (uint32_t id : tree_.bottomUp()) {  // children after their parents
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

void ClusterLinks::setImportance(const std::vector<float> &perElement) {
  weight_.clear();
  if (perElement.empty()) return;
  weight_.assign(tree_.size(), 0.0);
  for (uint32_t id : tree_.bottomUp()) {  // children before their parents
    const ClusterNode &n = tree_[id];
    weight_[id] = n.isLeaf() ? double(perElement[tree_.patches(id)[0]])
                             : std::max(weight_[n.child[0]], weight_[n.child[1]]);
  }
}

bool ClusterLinks::acceptable(uint32_t r, uint32_t s, const std::vector<double> &power,
                              double threshold) const {
  const ClusterNode &R = tree_[r], &S = tree_[s];
  if (r == s || !receives(r, s)) return false;
  constexpr double kTie = Solver::kTie;
  const double dc = glm::length(R.center - S.center);
  // Far field: both nodes small against the distance between their centers; or, for a single
  // patch receiving without groups, a source group of at most kSmallSourcePatches patches that
  // is small against that distance and against the patch. A large patch (a floor, a wall, a
  // long sliver of a tessellated model) beside many small faces is never in their groups' far
  // field by the first rule, so every such pair became an element link: 5.4 M root pairs for
  // the 6 854 patches of a cut of the grey-white room, each costing an estimate. The link is
  // still negligible as a whole (below); its pieces are taken from the receiver's centroid as
  // for any cluster link, its form factor by reciprocity (reciprocalFormFactor). Sources as
  // large as the receiver keep the first rule: let in, a lost-empire cut's balance went from
  // 1e-6 to -2e-4 and its error against a fine solve from 1.78% to 1.80%.
  const bool farField =
      bothSmall(r, s) ||
      (!groups_ && R.isLeaf() && S.radius <= ClusterTree::kFarField * dc * (1.0 - kTie) &&
       S.radius <= ClusterTree::kSmallSource * R.radius &&
       S.count <= ClusterTree::kSmallSourcePatches);
  if (!farField) return false;
  const double dmin = tree_.boxDistance(r, s);
  if (!(dmin > kTie / hierarchy_->inverseExtent())) return false;
  // The power that can arrive, not only what is reflected (a black receiver's irradiance, a
  // sensor plane, is an output too), weighed by the relative error of the far field where the
  // visibility is all or nothing; visibleEnough() holds partly occluded links to the power alone
  // Without groups of receivers, the transfer alone must be negligible
  // (weighed by the receiver's importance in a view-dependent solve)
  const double bound =
      weight_.empty() ? transferBound(r, s, power) : weight(r) * transferBound(r, s, power);
  if (!groups_) return bound <= threshold * (1.0 - kTie);
  return bound * farFieldError(r, s) <= threshold * (1.0 - kTie);
}

bool ClusterLinks::bothSmall(uint32_t r, uint32_t s) const {
  const ClusterNode &R = tree_[r], &S = tree_[s];
  return R.radius + S.radius <=
         ClusterTree::kFarField * glm::length(R.center - S.center) * (1.0 - Solver::kTie);
}

bool ClusterLinks::smallSourceOnly(uint32_t r, uint32_t s) const {
  return tree_[r].isLeaf() && !groups_ && !bothSmall(r, s);
}

double ClusterLinks::reciprocalFormFactor(uint32_t receiver, uint32_t s, DrawScratch &d) const {
  // A_r F(r <- S) = sum_s A_s F(s -> r): each source patch is small against the receiver, and
  // its form factor to the receiver's outline is a closed form from each of its quadrature
  // points. From the receiver's side the kernel varies across a receiver large against the
  // distance by more than a few points integrate: under a sheet of small quads hung over one
  // end of a strip 4 m long, pairwise linking's element links (2x2 points each) put the strip's
  // form factor to the sheet 23% high (tests/test_cluster.cpp).
  const auto &patches = scene_->patches;
  const Patch &R = patches[receiver];
  hierarchy_->polygons3D(receiver, d.polygons);
  const double offset = glm::dot(R.normal, (*hierarchy_)[receiver].centroid);
  double sum = 0.0;
  for (uint32_t p : tree_.patches(s)) {
    hierarchy_->quadrature(p, 4, d.quad);
    double f = 0.0;
    for (const Vec3 &x : d.quad)
      if (glm::dot(R.normal, x) > offset)  // (the receiver's front sees it)
        f += pointToPolygons(x, patches[p].normal, d.polygons, R.normal);
    sum += patches[p].area * f / double(d.quad.size());
  }
  return sum / (*hierarchy_)[receiver].area;
}

bool ClusterLinks::behind(uint32_t r, uint32_t s) const {
  // A receiver of one normal n (a patch, a class) sees nothing of a source whose box lies
  // wholly behind the plane through its lowest point along n (or in it, to rounding: a
  // scaled scene decides alike)
  const ClusterNode &R = tree_[r];
  if (!R.oneNormal()) return false;
  const Vec3 &n = R.coneAxis;
  const Bounds3 &S = tree_[s].bounds;
  return glm::dot(n, S.center()) + S.halfWidth(n) <= glm::dot(n, R.bounds.center()) -
                                                         R.bounds.halfWidth(n) +
                                                         1e-9 / hierarchy_->inverseExtent();
}

ClusterLinks::Frame ClusterLinks::frame(uint32_t node) const {
  const ClusterNode &n = tree_[node];
  if (!n.isLeaf()) return {n.center, n.coneAxis};
  const uint32_t p = tree_.patches(node)[0];
  return {(*hierarchy_)[p].centroid, scene_->patches[p].normal};
}

bool ClusterLinks::receives(uint32_t r, uint32_t s) const {
  return receives(r, s, true);
}

bool ClusterLinks::receives(uint32_t r, uint32_t s, bool whole) const {
  // A group receives as a whole only where every normal of it faces every point of the source:
  // the angle between its cone's axis and the direction to the source's center, plus the
  // cone's half-angle, plus the angle under which both nodes' reaches are seen, below 90
  // degrees (each member's light is then linear in its normal, PieceKernel::normalWeight)
  const ClusterNode &R = tree_[r], &S = tree_[s];
  if (R.isLeaf()) return true;
  if (!groups_) return false;
  if (!(R.coneCos > 0.0)) return false;
  const Vec3 d = S.center - R.center;
  const double dc = glm::length(d);
  if (!(dc > 0.0)) return false;
  const double seen = (tree_.reach(r) + (whole ? tree_.reach(s) : 0.0)) / dc;
  if (!(seen < 1.0)) return false;
  const double axis = std::acos(std::clamp(glm::dot(R.coneAxis, d) / dc, -1.0, 1.0));
  const double half = std::acos(std::min(1.0, R.coneCos));
  return axis + half + std::asin(seen) < 0.5 * kPi * (1.0 - 1e-6);
}

double ClusterLinks::transferBound(uint32_t r, uint32_t s, const std::vector<double> &power) const {
  const double dmin = tree_.boxDistance(r, s);
  return tree_[r].area * power[s] / (kPi * dmin * dmin);
}

double ClusterLinks::farFieldError(uint32_t r, uint32_t s) const {
  // The receiver takes one kernel for all of it (1 / d^2 and its cosine vary across it by
  // about 4 radius / d from end to end); the source's pieces are exact to first order, and their
  // second-order term is about (radius / d)^2 of the transfer, four times over for the kernel's
  // terms
  const ClusterNode &R = tree_[r], &S = tree_[s];
  const double dc = glm::length(R.center - S.center);
  const double a = R.radius / dc, b = S.radius / dc;
  return std::min(1.0, (R.isLeaf() ? 4.0 * a : 4.0 * a * a) + 4.0 * b * b);
}

bool ClusterLinks::visibleEnough(const ClusterLink &l, const std::vector<double> &power,
                                 double threshold) const {
  if (!groups_) return true;  // such links are negligible as a whole already (acceptable())
  // A partly occluded link shares one visible fraction over its receiver, wrong by up to the
  // whole transfer where a shadow edge crosses it, and that fraction is itself drawn from 16
  // pairs: such a link must be negligible as a whole, as an element link across a shadow
  // boundary must be
  auto partial = [](float v) { return v > 0.0f && v < 1.0f; };
  if (!partial(l.visibility) && !partial(l.geometricVisibility)) return true;
  return weight(l.receiver) * transferBound(l.receiver, l.source, power) <=
         threshold * (1.0 - Solver::kTie);
}

void ClusterLinks::link(const std::vector<NodePair> &pairs, const std::vector<double> &power,
                        double threshold, std::vector<ClusterLink> &out,
                        std::vector<NodePair> &rootPairs, CancelPoll *poll,
                        Progress *progress) const {
  const auto &patches = scene_->patches;
  // The pairs given are split (the caller decided so); the pairs that produces are tested.
  // Without groups of receivers the receiver is split first, down to single patches, so that
  // each patch links to the largest groups of sources it may
  struct Split {
    NodePair pair[ClusterTree::kMaxClasses];
    int count = 0;
  };
  auto split = [&](uint32_t r, uint32_t s, Split &out2, std::vector<NodePair> &roots) {
    const ClusterNode &R = tree_[r], &S = tree_[s];
    out2.count = 0;
    auto add = [&](uint32_t a, uint32_t b) { out2.pair[out2.count++] = {a, b}; };
    if (groups_ && !(R.isLeaf() && S.isLeaf())) {
      // Groups of receivers: a receiver of several normals first into its classes (no group
      // of mixed normals receives), then the larger of the two nodes into its children (the
      // receiver where it cannot take even the source's center), so that each link joins the
      // largest nodes it may
      const std::span<const uint32_t> classes = tree_.classes(r);
      if (!classes.empty()) {
        for (uint32_t c : classes) add(c, s);
      } else if (!R.isLeaf() &&
                 (S.isLeaf() || R.radius >= S.radius * (1.0 - 1e-9) || !receives(r, s, false))) {
        add(R.child[0], s), add(R.child[1], s);
      } else {
        add(r, S.child[0]), add(r, S.child[1]);
      }
    } else if (!R.isLeaf()) {
      add(R.child[0], s), add(R.child[1], s);
    } else if (!S.isLeaf()) {
      add(r, S.child[0]), add(r, S.child[1]);
    } else {
      const uint32_t pr = tree_.patches(r)[0], ps = tree_.patches(s)[0];
      if (pr != ps && mayExchange(patches[pr], patches[ps])) roots.push_back({pr, ps});
    }
  };
  // Whether a pair is settled: dropped or linked (else the caller splits it)
  auto test = [&](const NodePair &p, std::vector<ClusterLink> &links) {
    if (groups_ && behind(p.first, p.second)) return true;
    // (a single patch sends to a group on a cluster link, to a patch on an element link)
    const bool single = tree_[p.first].isLeaf() && tree_[p.second].isLeaf();
    if (!(single || (!groups_ && tree_[p.second].isLeaf())) &&
        acceptable(p.first, p.second, power, threshold)) {
      // Far apart and negligible: one link, unless nothing of the source faces the receiver
      // (from its centroid; other parts of a patch large against the distance may still see
      // it, and the pair is split then)
      const Frame f = frame(p.first);
      if (farFieldSum(tree_, p.second, f.c, f.n) > 0.0) {
        links.push_back(ClusterLink{p.first, p.second});
        return true;
      }
      return !smallSourceOnly(p.first, p.second);
    }
    return false;
  };
  // Breadth first until the pairs to test are many, then those in chunks in parallel, each
  // depth first; links and root pairs in the order of the chunks, so that the result does not
  // depend on the threads
  std::vector<NodePair> roots, frontier, next;
  Split parts;
  for (const NodePair &p : pairs) {
    split(p.first, p.second, parts, roots);
    frontier.insert(frontier.end(), parts.pair, parts.pair + parts.count);
  }
  constexpr size_t kWide = 16384, kChunk = 256;
  while (!frontier.empty() && frontier.size() < kWide) {
    if (poll && poll->stop()) throw Interrupted();
    if (progress) progress->update(frontier.size());
    next.clear();
    for (const NodePair &p : frontier) {
      if (test(p, out)) continue;
      split(p.first, p.second, parts, roots);
      next.insert(next.end(), parts.pair, parts.pair + parts.count);
    }
    frontier.swap(next);
  }
  const size_t chunks = (frontier.size() + kChunk - 1) / kChunk;
  std::vector<std::vector<ClusterLink>> chunkLinks(chunks);
  std::vector<std::vector<NodePair>> chunkRoots(chunks);
  std::atomic<bool> stopped{false};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks), [&](const auto &range) {
    std::vector<NodePair> stack;
    Split local;
    for (size_t c = range.begin(); c != range.end(); ++c) {
      if (stopped.load(std::memory_order_relaxed) || (poll && poll->stop())) {
        stopped = true;
        return;
      }
      const size_t end = std::min(frontier.size(), (c + 1) * kChunk);
      for (size_t i = end; i-- > c * kChunk;) stack.push_back(frontier[i]);
      uint64_t pops = 0;
      while (!stack.empty()) {
        const NodePair p = stack.back();
        stack.pop_back();
        if (++pops % 4096 == 0 && progress) progress->update(4096);
        if (test(p, chunkLinks[c])) continue;
        split(p.first, p.second, local, chunkRoots[c]);
        for (int k = local.count; k-- > 0;) stack.push_back(local.pair[k]);
      }
    }
  });
  if (stopped) throw Interrupted();
  size_t links = out.size(), rootCount = roots.size();
  for (size_t c = 0; c < chunks; ++c)
    links += chunkLinks[c].size(), rootCount += chunkRoots[c].size();
  out.reserve(links), roots.reserve(rootCount);
  for (size_t c = 0; c < chunks; ++c) {  // each chunk's freed once moved
    out.insert(out.end(), chunkLinks[c].begin(), chunkLinks[c].end());
    roots.insert(roots.end(), chunkRoots[c].begin(), chunkRoots[c].end());
    std::vector<ClusterLink>().swap(chunkLinks[c]);
    std::vector<NodePair>().swap(chunkRoots[c]);
  }
  // Root pairs in the order of the pairwise loop, so element ids do not depend on the tree
  std::sort(roots.begin(), roots.end());
  rootPairs.insert(rootPairs.end(), roots.begin(), roots.end());
}

float ClusterLinks::visibleFraction(uint32_t r, bool byPower, uint64_t seed,
                                    const std::vector<Vec3> &moment, const Visibility &visibility,
                                    DrawScratch &d) const {
  constexpr int kPairs = 16;
  const auto &patches = scene_->patches;
  d.segments.clear(), d.weights.clear();
  auto upTo = [&](size_t j) { return byPower ? d.pieces[j].power : d.pieces[j].geometry; };
  // The receiver's points: stratified over a single patch (the k-th is the k-th alone), or over
  // a group one patch per stratum, drawn by area down the tree
  d.receivers.assign(kPairs, 0);
  if (tree_[r].isLeaf()) {
    d.receivers.assign(kPairs, tree_.patches(r)[0]);
    hierarchy_->stratified(d.receivers[0], 0, kPairs, seed, d.origins);
  } else {
    d.origins.resize(kPairs);
    for (int k = 0; k < kPairs; ++k) {
      const double v = (double(k) + hashToUnit(hashIds(seed, k, 2))) / kPairs;
      const uint32_t p = drawPatch(tree_, r, v, [&](uint32_t c) { return tree_[c].area; });
      hierarchy_->stratified(p, k, 1, seed ^ 0x7eceu, d.pt);
      d.receivers[size_t(k)] = p, d.origins[size_t(k)] = d.pt[0];
    }
  }
  // The draws rise with k (one per stratum), so the piece holding each is found by one scan of
  // the cumulative weights for all of them
  size_t j = 0;
  uint32_t node[kPairs], piece[kPairs], source[kPairs];
  double at[kPairs];
  for (int k = 0; k < kPairs; ++k) {
    const double v =
        (double(k) + hashToUnit(hashIds(seed, k, 1))) / kPairs * upTo(d.pieces.size() - 1);
    while (j + 1 < d.pieces.size() && upTo(j) <= v) ++j;
    const double below = j > 0 ? upTo(j - 1) : 0.0, w = upTo(j) - below;
    at[k] = w > 0.0 ? std::clamp((v - below) / w, 0.0, 1.0 - 0x1.0p-53) : 0.0;
    node[k] = d.pieces[j].node, piece[k] = uint32_t(j);
  }
  // Down the tree from each piece, all draws together; then the points on the patches drawn,
  // their elements and frames fetched together first
  drawPatches(
      tree_, kPairs, node, at,
      [&](int k, uint32_t c) {
        return glm::dot(byPower ? moment[c] : tree_[c].areaNormal, d.pieces[piece[k]].u);
      },
      source);
  for (uint32_t ps : source) hierarchy_->prefetch(ps);
  for (int k = 0; k < kPairs; ++k) {
    const uint32_t ps = source[k];
    hierarchy_->stratified(ps, k, 1, seed ^ 0x5eedu, d.pt);
    appendWeightedSegments(d.origins[size_t(k)], patches[d.receivers[size_t(k)]].normal, d.pt,
                           patches[ps].normal, visibility.epsilon(), d.segments, d.weights);
  }
  if (d.segments.empty()) return 1.0f;
  if (visibility.hasGlass()) {
    // Through thin glass each pair carries the fraction the panes it crosses pass
    d.passed.resize(d.segments.size());
    visibility.passedFractions(d.segments, d.passed);
    double wv = 0.0, wsum = 0.0;
    for (size_t k = 0; k < d.segments.size(); ++k) {
      wsum += d.weights[k];
      wv += d.weights[k] * d.passed[k];
    }
    return wsum > 0.0 ? float(wv / wsum) : 1.0f;
  }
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
  for (uint32_t id : tree_.bottomUp()) {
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
      const Frame rf = frame(l.receiver);
      d.pieces.clear();
      double power = 0.0, geometry = 0.0;
      forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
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
        l.geometricVisibility = visibleFraction(l.receiver, false, seed, moment, visibility, d);
        ++draws;
        l.scale = float(kernelScale(l, geometry, seed, d));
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
        l.visibility = visibleFraction(l.receiver, true, seed, moment, visibility, d),
        l.weights = generation;
        ++draws;
      }
    }
    visibilityDraws += draws;
    if (progress && counted > 0) progress->update(counted);
  });
  return visibilityDraws.load();
}

double ClusterLinks::kernelScale(const ClusterLink &l, double farField, uint64_t seed,
                                 DrawScratch &d) const {
  const ClusterNode &Rn = tree_[l.receiver];
  const auto &patches = scene_->patches;
  if (Rn.isLeaf()) {
    // 2x2 points over the receiver, as element links, unless it is small against the
    // distance (the centroid is then within (radius / distance)^2 < 1e-3 of their mean)
    const uint32_t pr = tree_.patches(l.receiver)[0];
    // A receiver that is large against the distance, linked by the rule for small sources:
    // its mean form factor by reciprocity
    if (smallSourceOnly(l.receiver, l.source))
      return reciprocalFormFactor(pr, l.source, d) / farField;
    const double dc = glm::length(tree_[l.source].center - (*hierarchy_)[pr].centroid);
    hierarchy_->quadrature(pr, Rn.radius > 0.03 * dc ? 4 : 1, d.quad);
    double at[kMaxClosedFormPoints], exact = 0.0;
    closedFormSums(tree_, *scene_, l.source, d.quad, patches[pr].normal, at);
    for (size_t i = 0; i < d.quad.size(); ++i) exact += at[i];
    return exact / double(d.quad.size()) / farField;
  }
  // A group: the closed form against what the gather gives (its first-order field) at the
  // centroids of four of its patches, drawn by area one per stratum. Both vary alike across the
  // group to first order, so their ratio, which the group shares, varies only at second order
  // and sets the mean the field misses there (the curvature of 1 / d^2 over the group)
  constexpr int kDraws = 4;
  const GroupField field = groupField(l, nullptr, true);
  const Vec3 &c = tree_[l.receiver].center;
  double exact = 0.0, gathered = 0.0;
  for (int k = 0; k < kDraws; ++k) {
    const double v = (double(k) + hashToUnit(hashIds(seed, k, 3))) / kDraws;
    const uint32_t p = drawPatch(tree_, l.receiver, v, [&](uint32_t n) { return tree_[n].area; });
    // Over the patch's 2x2 quadrature points (the field's mean over a patch is its value at
    // the centroid; the closed form's is not)
    const Vec3 &n = patches[p].normal;
    hierarchy_->quadrature(p, 4, d.quad);
    double at[kMaxClosedFormPoints];
    closedFormSums(tree_, *scene_, l.source, d.quad, n, at);
    for (size_t i = 0; i < d.quad.size(); ++i) exact += at[i];
    gathered +=
        double(d.quad.size()) *
        std::max(0.0, glm::dot(n, field.W[3] + field.G[3] * ((*hierarchy_)[p].centroid - c)));
  }
  return gathered > 0.0 ? exact / gathered : 1.0;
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
  // Per node, the sum over its patches
  std::vector<double> node(tree_.size(), 0.0);
  for (uint32_t id : tree_.bottomUp()) {  // children before their parents
    const ClusterNode &n = tree_[id];
    node[id] = n.isLeaf() ? out[tree_.patches(id)[0]] : node[n.child[0]] + node[n.child[1]];
  }
  return node;
}

bool ClusterLinks::normalizationMatters(const ClusterLink &l, const std::vector<double> &bound,
                                        double threshold) const {
  // A cluster link's form factor reaches every leaf of its receiver alike, but with partial
  // visibility some leaves see the source and others do not, and a normalised leaf's whole
  // irradiance moves with the error of its form-factor sum: up to A_r H_r F_unoccluded watts
  if (!(l.geometricVisibility > 0.0f && l.geometricVisibility < 1.0f)) return false;
  if (!(bound[l.receiver] > 0.0)) return false;
  const double unoccluded = double(l.scale) * meanFarField(l.receiver, l.source);
  if (!weight_.empty()) return weight(l.receiver) * bound[l.receiver] * unoccluded > threshold;
  return bound[l.receiver] * unoccluded > threshold;
}

std::vector<uint8_t> ClusterLinks::proportionalNodes(const std::vector<double> &radiosity,
                                                     const std::vector<double> *reference) const {
  // Per node the range of radiosity / reference over its patches; a patch dark in one and not
  // in the other makes the node not proportional, one dark in both counts for nothing
  const uint32_t nodes = uint32_t(tree_.size());
  std::vector<double> lo(nodes, std::numeric_limits<double>::infinity()), hi(nodes, 0.0);
  std::vector<uint8_t> out(nodes, 1);
  for (uint32_t id : tree_.bottomUp()) {  // children after their parents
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

void ClusterLinks::gather(const std::vector<ClusterLink> &links, const std::vector<RGB> &B,
                          std::vector<RGB> *H, std::vector<PushedLight> &gathered, bool geometric) {
  if (links.empty()) return;
  const auto &patches = scene_->patches;
  const NodeLight light(tree_, *scene_, B);
  const bool formFactors = F_.empty();
  if (formFactors) F_.assign(patches.size(), 0.0);
  // What groups of receivers gather, shared out to their members
  std::vector<RGB> groupH;
  std::vector<double> groupF;
  if (groupReceivers_) gatherGroups(links, light, formFactors, geometric, groupH, groupF);
  // Each root patch gathers on the cluster links of its single-patch node, and sums their
  // form factors once after they change (formFactor(), through the same pieces)
  tbb::parallel_for(
      tbb::blocked_range<uint32_t>(0, uint32_t(patches.size()), 16), [&](const auto &range) {
        for (uint32_t p = range.begin(); p != range.end(); ++p) {
          const uint32_t a = tree_.leafOf(p);
          RGB Hp(0.0);
          double F = 0.0;
          if (groupReceivers_) {
            Hp = groupH[p], F = groupF[p];
          } else if (offset_[a] == offset_[a + 1]) {
            continue;
          }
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

double ClusterLinks::meanFarField(uint32_t r, uint32_t s) const {
  const Frame rf = frame(r);
  if (tree_[r].isLeaf()) return farFieldSum(tree_, s, rf.c, rf.n);
  // The area-weighted mean over the group: its area normal's share of the form-factor weight
  Vec3 w(0.0);
  forEachSourcePiece(tree_, s, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
    w += pieceFormFactorWeight(tree_, q, K);
  });
  return std::max(0.0, glm::dot(tree_[r].areaNormal, w)) / tree_[r].area;
}

GroupField ClusterLinks::groupField(const ClusterLink &l, const NodeLight *light,
                                    bool formFactors) const {
  // The pieces found from the group's frame, each piece's weights at the center and their
  // derivatives in the receiving point (normalWeightAndDerivative; the weights are smooth
  // there: the group lies wholly in front of the pieces)
  const Frame rf = frame(l.receiver);
  GroupField g;
  forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &) {
    const Vec3 &c = tree_[q].center;
    Vec3 m;
    glm::dmat3 N, J;
    if (light) {
      for (int ch = 0; ch < 3; ++ch) {
        light->sums(tree_, q, ch, m, N);
        g.W[size_t(ch)] += normalWeightAndDerivative(rf.c, c, m, N, J);
        g.G[size_t(ch)] += J;
      }
    }
    if (formFactors) {
      const ClusterNode &Q = tree_[q];
      const glm::dmat3 first = Q.oneNormal() ? glm::dmat3(0.0) : tree_.firstMoment(q);
      g.W[3] += normalWeightAndDerivative(rf.c, c, Q.areaNormal, first, J);
      g.G[3] += J;
    }
  });
  return g;
}

void ClusterLinks::gatherGroups(const std::vector<ClusterLink> &links, const NodeLight &light,
                                bool formFactors, bool geometric, std::vector<RGB> &H,
                                std::vector<double> &F) const {
  // Each group's links give it a field about its center: the pieces found from its frame, each
  // piece's weights at the center and their derivatives in the receiving point by central
  // differences (the weights are smooth there: the group lies wholly in front of the pieces).
  // The fields are handed down the tree, shifted to each child's center, and a member patch
  // takes its normal's share at its centroid.
  const auto &patches = scene_->patches;
  H.assign(patches.size(), RGB(0.0));
  F.assign(patches.size(), 0.0);
  auto own = [&](uint32_t a, GroupField &field) {
    for (uint32_t k = offset_[a]; k < offset_[a + 1]; ++k) {
      const ClusterLink &l = links[k];
      const GroupField g = groupField(l, &light, formFactors);
      const double factor = geometric ? l.geometricFactor() : l.factor(),
                   formFactor = l.geometricFactor();
      for (size_t i = 0; i < 4; ++i) {
        const double f = i < 3 ? factor : formFactor;
        field.W[i] += f * g.W[i], field.G[i] += f * g.G[i];
      }
    }
  };
  // Depth first from the root, skipping subtrees that neither hold a group's link nor inherit
  // one; large subtrees in parallel (each node's sum depends on its path alone)
  // The spatial tree from its root first; then each class tree from its top class nodes, which
  // hold disjoint sets of patches, taking the links of class nodes alone (the spatial nodes
  // below them gave theirs in the first visit)
  const uint32_t spatial = uint32_t(tree_.spatialSize());
  std::function<void(uint32_t, const GroupField &, bool, bool)> visit =
      [&](uint32_t a, const GroupField &inherited, bool any, bool classes) {
        if (!any && !groupBelow_[a]) return;
        const ClusterNode &n = tree_[a];
        GroupField total = inherited;
        if (!n.isLeaf() && offset_[a] != offset_[a + 1] && (!classes || a >= spatial))
          own(a, total), any = true;
        if (n.isLeaf()) {
          if (!any) return;
          const uint32_t p = tree_.patches(a)[0];
          const Vec3 &nr = patches[p].normal;
          const Vec3 delta = (*hierarchy_)[p].centroid - n.center;
          double v[4];
          for (size_t i = 0; i < 4; ++i)
            v[i] = std::max(0.0, glm::dot(nr, total.W[i] + total.G[i] * delta));
          H[p] += RGB(v[0], v[1], v[2]), F[p] += v[3];
          return;
        }
        GroupField child[2];
        for (int c = 0; c < 2; ++c) child[c].addShifted(total, tree_[n.child[c]].center - n.center);
        if (n.count > 4096)
          tbb::parallel_invoke([&] { visit(n.child[0], child[0], any, classes); },
                               [&] { visit(n.child[1], child[1], any, classes); });
        else
          visit(n.child[0], child[0], any, classes), visit(n.child[1], child[1], any, classes);
      };
  visit(ClusterTree::root(), GroupField{}, false, false);
  tbb::parallel_for(size_t(0), classRoots_.size(),
                    [&](size_t i) { visit(classRoots_[i], GroupField{}, false, true); });
}

template <class Fn>
void ClusterLinks::forEachReceiverOf(uint32_t patch, Fn &&fn) const {
  // Its spatial nodes, and the class nodes of its class below them
  const uint32_t spatial = uint32_t(tree_.spatialSize());
  for (uint32_t a = tree_.leafOf(patch); a != kInvalidId; a = tree_[a].parent) {
    fn(a);
    for (uint32_t c : tree_.classes(a))
      if (c >= spatial && tree_.nodeClass(c) == tree_.classOf(patch)) fn(c);
  }
}

double ClusterLinks::formFactor(const ClusterLink &l, uint32_t patch) const {
  if (tree_[l.receiver].isLeaf()) return formFactor(l);
  const Frame rf = frame(l.receiver);
  Vec3 w(0.0);
  forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
    w += pieceFormFactorWeight(tree_, q, K);
  });
  return l.geometricFactor() * std::max(0.0, glm::dot(scene_->patches[patch].normal, w));
}

std::vector<uint32_t> ClusterLinks::linksReaching(uint32_t patch) const {
  std::vector<uint32_t> out;
  if (offset_.empty()) return out;
  forEachReceiverOf(patch, [&](uint32_t a) {
    for (uint32_t k = offset_[a]; k < offset_[a + 1]; ++k) out.push_back(k);
  });
  return out;
}

uint32_t ClusterLinks::countReaching(uint32_t patch) const {
  uint32_t n = 0;
  if (offset_.empty()) return n;
  forEachReceiverOf(patch, [&](uint32_t a) { n += offset_[a + 1] - offset_[a]; });
  return n;
}

double ClusterLinks::formFactor(const ClusterLink &l) const {
  return l.geometricFactor() * meanFarField(l.receiver, l.source);
}

double ClusterLinks::addFormFactors(const std::vector<ClusterLink> &links, uint32_t patch,
                                    double f) const {
  if (!F_.empty()) return f + F_[patch];
  if (offset_.empty()) return f;
  // The links of the patch's own node, then its groups' (each reaching this patch by its
  // normal's share of their summed weight, as gather() shares them out)
  Vec3 w(0.0);
  forEachReceiverOf(patch, [&](uint32_t a) {
    for (uint32_t k = offset_[a]; k < offset_[a + 1]; ++k) {
      const ClusterLink &l = links[k];
      if (tree_[a].isLeaf()) {
        f += formFactor(l);
        continue;
      }
      const Frame rf = frame(a);
      forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
        w += l.geometricFactor() * pieceFormFactorWeight(tree_, q, K);
      });
    }
  });
  return f + std::max(0.0, glm::dot(scene_->patches[patch].normal, w));
}

std::vector<Link> ClusterLinks::expand(const std::vector<ClusterLink> &links) const {
  std::vector<Link> out;
  const auto &patches = scene_->patches;
  for (const ClusterLink &l : links) {
    const Frame rf = frame(l.receiver);
    if (tree_[l.receiver].isLeaf()) {
      const uint32_t r = tree_.patches(l.receiver)[0];
      forEachSourcePatch(tree_, *scene_, l.source, rf.c, rf.n, [&](uint32_t s, double f) {
        out.push_back(Link{r, s, float(l.factor() * f), 0.0f, 0.0f});
      });
      continue;
    }
    // A group: each member seen with its own normal from the group's frame, as gather() shares
    // the light out
    forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
      for (uint32_t r : tree_.patches(l.receiver)) {
        const PieceKernel Kr = K.withNormal(patches[r].normal);
        for (uint32_t s : tree_.patches(q)) {
          const Patch &P = patches[s];
          const double f =
              Kr.patch(P.area, P.normal, tree_[tree_.leafOf(s)].center - tree_[q].center);
          if (f > 0.0) out.push_back(Link{r, s, float(l.factor() * f), 0.0f, 0.0f});
        }
      }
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
  // Per node, sum A_r s_r n_r over its patches (for the links of groups)
  std::vector<Vec3> scaledNormal;
  if (groupReceivers_) {
    scaledNormal.assign(tree_.size(), Vec3(0.0));
    for (uint32_t id : tree_.bottomUp()) {  // children before their parents
      const ClusterNode &n = tree_[id];
      if (n.isLeaf()) {
        const uint32_t r = tree_.patches(id)[0];
        const Patch &P = scene_->patches[r];
        scaledNormal[id] = P.area * (receiverScale ? (*receiverScale)[r] : 1.0) * P.normal;
      } else {
        scaledNormal[id] = scaledNormal[n.child[0]] + scaledNormal[n.child[1]];
      }
    }
  }
  for (const ClusterLink &l : links) {
    // A group receives what its members' normals take, sum A_r s_r n_r . w (s_r the
    // receiving patch's scale): the kernel of that vector's direction, scaled by its length
    const Frame rf = frame(l.receiver);
    const ClusterNode &R = tree_[l.receiver];
    const double f = geometric ? l.geometricFactor() : l.factor();
    if (R.isLeaf()) {
      const uint32_t r = tree_.patches(l.receiver)[0];
      const double scale =
          scene_->patches[r].area * f * (receiverScale ? (*receiverScale)[r] : 1.0);
      forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K) {
        collected[q] += scale * K.k * K.u;
        slope[q] += scale * K.gradient();
      });
      continue;
    }
    const Vec3 &sn = scaledNormal[l.receiver];
    const double an = glm::length(sn);
    if (!(an > 0.0)) continue;
    const Vec3 n = sn / an;
    const double scale = an * f;
    forEachSourcePiece(tree_, l.source, rf.c, rf.n, [&](uint32_t q, const PieceKernel &K0) {
      const PieceKernel K = K0.withNormal(n);
      collected[q] += scale * K.k * K.u;
      slope[q] += scale * K.gradient();
    });
  }
  // Parents before their children (a class node's children have a spatial parent too)
  const std::vector<uint32_t> &order = tree_.bottomUp();
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const uint32_t q = *it;
    const ClusterNode &node = tree_[q];
    if (node.isLeaf()) {
      const uint32_t s = tree_.patches(q)[0];
      carried[s] += std::max(0.0, glm::dot(scene_->patches[s].normal, collected[q]));
      continue;
    }
    for (uint32_t c : node.child) {
      collected[c] += collected[q] + slope[q] * (tree_[c].center - node.center);
      slope[c] += slope[q];
    }
  }
}

}  // namespace hrad
