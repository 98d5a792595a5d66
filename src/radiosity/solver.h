// The hierarchical radiosity solver: oracle-driven linking and push-pull gathering.
//
// Solves B = E + rho H, H = sum over links of F B_source, on the element hierarchy:
//   1. Link every pair of root patches that may exchange light, except where a patch gathers
//      from a far group of patches along one cluster link (cluster.h); refine each candidate
//      link with the oracle (oracle.h): keep it, or split the receiver or the source and recurse.
//   2. Gather along all links (parallel over receivers), push the gathered irradiance down to the
//      leaves, set leaf radiosity B = E + rho H, pull area-weighted averages up. Repeat (Jacobi,
//      with geometric extrapolation once the decay rate is stable) until the estimated remaining
//      change of total power is below `tolerance`.
//   3. Re-weigh every link's error with the new radiosities and refine again; repeat 2-3 until no
//      link is split.
// Results depend only on the scene and the options: sample positions are seeded by element ids,
// parallel loops write disjoint slots, and sums are taken in a fixed order, so any thread count
// gives bit-identical output.
//
// Knobs are dimensionless: eps is relative to the scene's emitted power, minArea to its total
// area, so a scaled scene gives the same mesh and the same irradiance.
#pragma once

#include "hierarchy/hierarchy.h"
#include "radiosity/cluster.h"
#include "radiosity/oracle.h"
#include "visibility/visibility.h"

#include <atomic>
#include <memory>
#include <string>
#include <vector>

namespace hrad {

enum class OracleKind { Error, BFA };

struct SolverOptions {
  // Link error threshold, relative to the emitted power. Range (0, 0.1]; typical 1e-4..1e-3.
  // Lower: more elements and links, slower, more accurate.
  double eps = 5e-5;
  // Smallest element area, relative to the total surface area. Range (0, 1); typical 1e-5.
  // Lower: sharper shadows and near-light falloff, more elements.
  double minArea = 1e-5;
  OracleKind oracle = OracleKind::Error;
  // Rays from each of the 4 receiver points to the source per link estimate. Range 1..256;
  // typical 8 (32 rays per link). Higher: fewer missed shadow boundaries, slower linking.
  int visibilitySamples = 8;
  // true: a pair split from a link none of whose rays was blocked casts half of its samples first
  // (4 of 8 per receiver point) and is taken as unoccluded if they are all clear too (each level
  // adds fresh rays). 19-31% fewer rays, but occluders that block a small part of a pair are
  // missed more often (up to 1.5x the leaf error under a thin pole); off by default.
  // See docs/algorithms.md.
  bool inheritVisibility = false;
  // Shaft culling (visibility/shaft.h, oracle.h): a pair of elements with no patch between them
  // is unoccluded without rays, and so are the pairs split from it; the pairs split from one
  // with occluders test only those. Exact where the rays are (they would all be clear); off only
  // to measure what it saves.
  bool shaftCulling = true;
  // With shaft culling: the segments of a pair whose occluders are known are tested against
  // those patches alone, exactly in double precision instead of with Embree's single-precision
  // triangles (OracleParams::listedRays). Off only to measure what it saves.
  bool listedRays = true;
  // Stop iterating when the estimated remaining relative change of total power is below this.
  double tolerance = 1e-4;
  // Energy-conserving normalisation in enclosures: a leaf whose whole hemisphere is covered by
  // front faces has a true form-factor sum of exactly 1; its gathered irradiance is divided by the
  // hierarchy's form-factor sum, so closed rooms conserve energy exactly even for reflectances
  // near 1. A leaf is enclosed when all of 16 stratified cosine-weighted rays from each leaf
  // near it (below its ancestor two levels up) hit a front face.
  bool normalizeEnclosed = true;
  // Link groups of root patches that exchange negligible light once, through a bounding-volume
  // hierarchy over the patches (cluster.h), instead of every pair of root patches: links and
  // memory then grow about linearly with the polygon count instead of quadratically. Scenes
  // whose patches all exchange more than that (the Cornell box) form no cluster link and get
  // the same mesh and links either way.
  bool clusters = true;
  int maxRefinePasses = 6;
  int maxIterations = 100000;
  // Set to true from another thread (or a signal handler) to stop at the next iteration.
  std::atomic<bool> *cancel = nullptr;
};

// A link: `receiver` gathers F * B[source], spread over the receiver in proportion to
// factorAt(): a point at offset d from the receiver's centroid (patch frame, in units of the
// scene's extent: Hierarchy::centroidOffset) gets
// F * factorAt(d) * B[source]. The factor is 1 + slope . d, the linear part of the unoccluded
// kernel's variation over the receiver (oracle.h); it averages to 1 over the receiver and is
// >= 0 on it. Likewise the source's leaves contribute in proportion to sourceWeightAt(), so the
// link carries sourceValue(B, first moment of B) instead of the source's mean. 36 bytes.
struct Link {
  uint32_t receiver;
  uint32_t source;
  float F;
  float kernelSpread;
  float visibilitySpread;
  float slopeX = 0.0f, slopeY = 0.0f;              // per scene extent, receiver patch frame
  float sourceSlopeX = 0.0f, sourceSlopeY = 0.0f;  // the same over the source, in its frame

  double factorAt(const Vec2 &d) const { return 1.0 + double(slopeX) * d.x + double(slopeY) * d.y; }
  // Weight of the source's point at offset d from its centroid in what the link carries
  double sourceWeightAt(const Vec2 &d) const {
    return 1.0 + double(sourceSlopeX) * d.x + double(sourceSlopeY) * d.y;
  }
  // What the link carries from a source with mean radiosity B and first moment M
  template <class V, class M>
  V sourceValue(const V &B, const M &moment) const {
    return B + double(sourceSlopeX) * moment.x + double(sourceSlopeY) * moment.y;
  }
};

// First moment of a quantity v over an element about its centroid, per unit area:
// (1/A) * integral of v(q) (q - c) dq, in the patch frame (x and y parts). Leaves hold v
// constant, so theirs is 0.
template <class V>
struct Moment {
  V x{0.0}, y{0.0};
};

// Adds a child's share to its parent's moment: the child's own moment plus its mean value at
// its centroid's offset d from the parent's, weighted by the child's fraction w of the area.
template <class V>
void addChildMoment(Moment<V> &parent, const Moment<V> &child, const V &childValue, double w,
                    const Vec2 &d) {
  parent.x += w * (child.x + d.x * childValue);
  parent.y += w * (child.y + d.y * childValue);
}

// Moments of every element from per-element values (leaves: their value; interior: the area
// average of their leaves), bottom-up (children have larger ids than their parents).
template <class V>
void firstMoments(const Hierarchy &h, const std::vector<V> &value, std::vector<Moment<V>> &out) {
  const uint32_t n = uint32_t(h.size());
  out.assign(n, Moment<V>{});
  for (uint32_t id = n; id-- > 0;) {
    const uint32_t p = h[id].parent;
    if (p == kInvalidId) continue;
    addChildMoment(out[p], out[id], value[id], h[id].area / h[p].area, h.centroidOffset(p, id));
  }
}

// Irradiance on its way down the hierarchy: linear over an element in the element's patch
// frame (value at the element's centroid and gradient), with the form-factor sum alike. The
// mean of a linear function over a region is its value at the centroid, so each child receives
// its exact share and the children's area-weighted sum is the parent's.
struct PushedLight {
  RGB H{0.0}, Hx{0.0}, Hy{0.0};
  double F = 0.0;
  Vec2 Fg{0.0};

  // Adds a link's delivery F * factorAt(.) * Bs
  void add(const Link &l, const RGB &Bs) {
    const double f = double(l.F), gx = f * double(l.slopeX), gy = f * double(l.slopeY);
    H += f * Bs, Hx += gx * Bs, Hy += gy * Bs;
    F += f, Fg += Vec2(gx, gy);
  }
  PushedLight &operator+=(const PushedLight &o) {
    H += o.H, Hx += o.Hx, Hy += o.Hy;
    F += o.F, Fg += o.Fg;
    return *this;
  }
  // The same function seen from a point at offset d from the centroid (a child's centroid)
  PushedLight shifted(const Vec2 &d) const {
    PushedLight p = *this;
    p.H += d.x * Hx + d.y * Hy;
    p.F += glm::dot(Fg, d);
    return p;
  }
};

struct EnergyBalance {
  RGB emitted{0.0};   // sum E A, W
  RGB absorbed{0.0};  // sum (1 - rho) H A over leaves
  // Light leaving through openings or onto back faces: sum over leaves that are not enclosed of
  // B A (1 - the fraction of their light the links carry to receivers)
  RGB escaped{0.0};
  RGB unconverged{0.0};  // estimated power still to be added by further iterations
};

struct SolveStats {
  double secondsLinking = 0.0, secondsSolving = 0.0, secondsTotal = 0.0;
  // The part of secondsLinking spent classifying new leaves as enclosed (the rays of
  // SolverOptions::normalizeEnclosed; not kept in solution files)
  double secondsEnclosure = 0.0;
  uint64_t rays = 0;
  uint64_t linkEstimates = 0;
  // Of those, estimates of pairs with nothing between them (shaft culling): no rays (not kept
  // in solution files)
  uint64_t clearEstimates = 0;
  // Visible fractions of cluster links drawn (16 pairs of points each): the geometric one when a
  // link is made, and the transfer's whenever its source's radiosities moved out of proportion
  // (not kept in solution files)
  uint64_t clusterVisibilityDraws = 0;
  int refinePasses = 0;
  int iterations = 0;
  bool converged = false;
  bool cancelled = false;
};

class SolutionFile;
class ShootingSolver;
class ExactSolver;

class Solver {
 public:
  Solver(const Scene &scene, const SolverOptions &options);
  ~Solver();

  void solve();

  // Re-solves with the current links and mesh (no refinement): for new emissions (relighting).
  void iterateOnly();
  // Sets the emitted radiance of every patch made of `material` (W sr^-1 m^-2).
  void setMaterialEmission(uint32_t material, const RGB &radiance);
  // The factor a leaf's gathered irradiance is multiplied by (1/form-factor sum for enclosed
  // leaves, see normalizeEnclosed; else 1). Part of the operator the iterative solver applies.
  double gatherScale(uint32_t id) const;

  const Scene &scene() const { return *scene_; }
  const Hierarchy &hierarchy() const { return hierarchy_; }
  const Visibility &visibility() const { return *visibility_; }
  const SolverOptions &options() const { return options_; }
  const std::vector<Link> &links() const { return links_; }
  // The hierarchy over the root patches and the links between its nodes (cluster.h).
  const ClusterTree &clusters() const { return clusters_; }
  const std::vector<ClusterLink> &clusterLinks() const { return clusterLinks_; }
  // Cluster links gathered by root patch `patch` (they land on its root element):
  // clusterLinks()[clusterLinkBegin(patch) .. clusterLinkEnd(patch)).
  uint32_t clusterLinkBegin(uint32_t patch) const {
    return clusterLinks_.empty() ? 0 : clusterLinkOffset_[clusters_.leafOf(patch)];
  }
  uint32_t clusterLinkEnd(uint32_t patch) const {
    return clusterLinks_.empty() ? 0 : clusterLinkOffset_[clusters_.leafOf(patch) + 1];
  }
  uint32_t clusterLinkCount(uint32_t patch) const {
    return clusterLinkEnd(patch) - clusterLinkBegin(patch);
  }
  // The form factor a cluster link gives its receiving patch: the sum over the source's patches
  // of its factor for each (the geometric visibility times the kernel scale times f_s).
  double clusterFormFactor(const ClusterLink &l) const;
  // The cluster links as links between root patches (one per pair of patches, F the far-field
  // factor, no slopes): the same transfer, for the exact solve (shooting finds each shooting
  // patch's share as it shoots, sourcePatchFactor in cluster.h).
  std::vector<Link> expandClusterLinks() const;
  // Links gathered by element id: links()[linkBegin(id) .. linkEnd(id)).
  uint32_t linkBegin(uint32_t id) const { return linkOffset_[id]; }
  uint32_t linkEnd(uint32_t id) const { return linkOffset_[id + 1]; }

  // Radiosity of an element (area average over its leaves), including emission, W/m^2.
  const RGB &radiosity(uint32_t id) const { return B_[id]; }
  // Total irradiance arriving at a leaf (its own links and its ancestors'), W/m^2.
  const RGB &irradiance(uint32_t id) const { return Hleaf_[id]; }
  // Sum of the form factors a leaf gathers on (its own links and its ancestors'): the fraction
  // of the light leaving the leaf that reaches other surfaces, by reciprocity.
  double formFactorSum(uint32_t id) const { return FleafSum_[id]; }
  // True if the leaf's hemisphere is closed by front faces (see normalizeEnclosed).
  bool enclosed(uint32_t id) const { return enclosed_[id] == 1; }
  RGB emission(uint32_t id) const;
  RGB reflectance(uint32_t id) const;
  // The reflectance the error oracle weighs the element's errors by: its luminance, but no less
  // than kMinErrorReflectance, so that the irradiance of black and dark surfaces (the exported
  // irradiance, the absorbed power) is as accurate as that of a dark grey one instead of
  // resting on one coarse link (a black floor under a small lamp: mean irradiance 83% low).
  static constexpr double kMinErrorReflectance = 0.1;
  double errorReflectance(uint32_t id) const;
  // Radiosity spread (max - min luminance) over the element's leaves.
  double radiositySpread(uint32_t id) const { return spread_[id]; }

  const EnergyBalance &energy() const { return energy_; }
  const SolveStats &stats() const { return stats_; }
  size_t memoryBytes() const;

 private:
  // A pair to estimate. 12 bytes: a pairwise first pass holds one per pair of root patches.
  struct Candidate {
    static constexpr uint32_t kNoParent = 0x7fffffffu;
    uint32_t receiver, source;
    // The index of the estimate this pair was split from among the previous round's candidates
    // (whose occluders it tests, RoundOccluders in solver.cpp), or kNoParent; the top bit is set
    // when none of that link's rays was blocked
    uint32_t parentBits = kNoParent;

    static Candidate splitFrom(uint32_t r, uint32_t s, uint32_t parent, bool unoccluded) {
      return {r, s, parent | (unoccluded ? 0x80000000u : 0u)};
    }
    uint32_t parent() const { return parentBits & kNoParent; }
    bool parentUnoccluded() const { return (parentBits & 0x80000000u) != 0; }
  };
  enum class Action { Keep, SplitReceiver, SplitSource };
  // One refinement pass: the initial one links root pairs; later ones re-weigh existing links.
  // Returns the number of links split.
  size_t refinePass(bool initial);
  Action decide(const Link &l, RefineReason &why) const;
  // Fills enclosedShare_ and enclosedH_ from the leaves' current irradiance and enclosure.
  void normalizationWeights();
  // Adds a refinement pass's new links (round by round) to links_, which keeps its order by
  // receiver, and rebuilds the index linkOffset_.
  void mergeLinks(const std::vector<std::vector<Link>> &fresh);
  // Cluster links: from the node pairs in `pairs`, links pairs the rule accepts (new links are
  // appended to `out`, without visibility yet) and splits the others, down to pairs of single
  // patches, which become candidates. `initial`: radiosities are not known yet (a bound is
  // used instead).
  void linkClusters(std::vector<std::pair<uint32_t, uint32_t>> pairs, bool initial,
                    std::vector<ClusterLink> &out, std::vector<Candidate> &candidates);
  bool clusterAcceptable(uint32_t r, uint32_t s, const std::vector<double> &power) const;
  // Luminance of each patch's radiosity (`initial`: a bound from the emitted power), and of
  // the power leaving each cluster node
  std::vector<double> clusterRadiosity(bool initial) const;
  std::vector<double> clusterPower(const std::vector<double> &radiosity) const;
  // Estimates the visibility of links not estimated yet, and again for those whose source's
  // radiosities changed in proportion by more than kClusterReweigh since their last estimate
  void estimateClusterVisibility(std::vector<ClusterLink> &links,
                                 const std::vector<double> &radiosity);
  // Per cluster node: 1 if the ratio of `radiosity` to `reference` (1 everywhere if null) over
  // its patches varies by at most a factor 1 + kClusterReweigh, so that light drawn by either
  // is distributed alike (within kClusterReweigh / 2 in total variation)
  std::vector<uint8_t> proportionalNodes(const std::vector<double> &radiosity,
                                         const std::vector<double> *reference) const;
  static constexpr double kClusterReweigh = 0.1;
  // Per root patch, A H (luminance) if some leaf of it is normalised by its form-factor sum,
  // else 0; and whether a cluster link's form factor, partly occluded, could move such a
  // patch's normalised light by more than the error threshold (it is then split)
  std::vector<double> normalizationBound() const;
  // Whether a cluster link's scale (closed form over far-field sum, ClusterLink::scale) is
  // within a factor kClusterScaleRange of 1; it is split otherwise
  bool clusterFarFieldHolds(const ClusterLink &l) const;
  static constexpr float kClusterScaleRange = 2.0f;
  bool normalizationMatters(const ClusterLink &l, const std::vector<double> &bound) const;
  void buildClusterIndex();
  // Adds the cluster links' irradiance (and form-factor sums) to the root patches
  void gatherClusters(std::vector<PushedLight> &gathered);

  // One Jacobi step: gather along every link, push down to the leaves (B = E + rho H there),
  // pull area averages up
  void gatherPushPull();
  RGB pushPullElement(uint32_t id, const PushedLight &down,
                      const std::vector<PushedLight> &gathered, double &bmin, double &bmax);
  void pullUp(uint32_t id);
  void iterate();
  void computeEnergy();
  void classifyEnclosedLeaves();
  void growArrays();

  friend class SolutionFile;  // saves and restores the hierarchy, links and radiosities
  // Progressive refinement and the direct solve of the leaf system, on the same links and arrays
  friend class ShootingSolver;
  friend class ExactSolver;

  const Scene *scene_;
  SolverOptions options_;
  Hierarchy hierarchy_;
  std::unique_ptr<Visibility> visibility_;
  std::vector<Link> links_;
  std::vector<uint32_t> linkOffset_;
  ClusterTree clusters_;
  std::vector<ClusterLink> clusterLinks_;    // by receiver node
  std::vector<uint32_t> clusterLinkOffset_;  // per node, into clusterLinks_
  std::vector<double> clusterF_;             // per patch, its cluster links' form factors
  // Patch radiosities (luminance) cluster visibilities were drawn by, by generation
  // (ClusterLink::weights)
  std::vector<std::vector<double>> clusterWeights_;
  std::vector<RGB> B_, H_, Hleaf_;
  std::vector<double> FleafSum_, spread_;
  std::vector<int8_t> enclosed_;  // per leaf: 1 enclosed by front faces (normalised), else 0
  // Per element, for the error oracle (decide): the area share of its leaves that are enclosed
  // and their mean irradiance (luminance), as of the last gather (normalizationWeights)
  std::vector<float> enclosedShare_, enclosedH_;
  // per leaf: 1 if its own rays all hit front faces, 0 if not, -1 untested
  std::vector<int8_t> raysClosed_;
  std::vector<RGB> emission_, reflectance_;  // per patch
  double emittedLuminance_ = 0.0;            // luminance of the emitted power, W
  double minArea_ = 0.0;                     // absolute, scene units^2
  EnergyBalance energy_;
  SolveStats stats_;
};

OracleKind parseOracle(const std::string &name);

}  // namespace hrad
