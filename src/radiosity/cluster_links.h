// The solver's cluster links: which groups of patches a patch gathers from along one link
// (cluster.h gives the tree, the pieces and the far field), their visibility, their gather and
// their share of each source patch's light in the energy report.
//
// ClusterLinks owns the tree over the root patches and what the solver keeps of the links
// between its nodes: the index by receiving patch, each patch's form-factor sum over its cluster
// links (found by the first gather after the links change) and the history of radiosities the
// links' visibilities were drawn by. The links themselves are part of the solver's state
// (SolverState::clusterLinks), passed in where they are read or changed.
//
// Linking: from node pairs, the receiver node is split down to single patches, then the source;
// a pair (patch r, node S) becomes a link when it is in the far field and negligible
// (acceptable()); a pair of single patches becomes a root pair for the element links. A link is
// split again where its kernel scale is far from 1 (farFieldHolds()) or, in later passes, where
// its partly occluded form factor could move a normalised receiver's light by more than the
// threshold (normalizationMatters()). docs/algorithms.md gives the rules and their reasons.
#pragma once

#include "core/cancel.h"
#include "core/log.h"
#include "radiosity/cluster.h"
#include "radiosity/link.h"
#include "visibility/visibility.h"

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace hrad {

struct SolverState;
struct NodeLight;
struct GroupField;

class ClusterLinks {
 public:
  using NodePair = std::pair<uint32_t, uint32_t>;  // (receiver node, source node)

  ClusterLinks() = default;
  // `groups`: links may land on groups of patches (SolverOptions::clusterGroups)
  ClusterLinks(const Scene &scene, const Hierarchy &hierarchy, bool groups = false);

  const ClusterTree &tree() const { return tree_; }

  // Sorts `links` by receiver node and indexes them; forgets the patches' form-factor sums (the
  // next gather finds them again).
  void index(std::vector<ClusterLink> &links);
  // Forgets the radiosities earlier visibilities were drawn by (a new initial linking)
  void clearHistory() { weights_.clear(); }

  // The form factor a link gives its receiving patch (geometric visibility x scale x sum f_s;
  // for a group of receivers, the area-weighted mean over its patches)
  double formFactor(const ClusterLink &l) const;
  // The form factor link l gives patch `patch` of its receiver, alone (a group's share is its
  // normal's; the gather clamps a group's summed light instead)
  double formFactor(const ClusterLink &l, uint32_t patch) const;
  // The indexed links that reach root patch `patch`: its own node's, then its groups', upwards
  std::vector<uint32_t> linksReaching(uint32_t patch) const;
  uint32_t countReaching(uint32_t patch) const;
  // How many of `links` land on a group of patches
  size_t groupLinkCount(const std::vector<ClusterLink> &links) const {
    return size_t(std::count_if(links.begin(), links.end(),
                                [&](const ClusterLink &l) { return !tree_[l.receiver].isLeaf(); }));
  }
  // f plus the form factors of the patch's indexed links, as gather() counts them (found there
  // once per change of the links; before that gather, link by link)
  double addFormFactors(const std::vector<ClusterLink> &links, uint32_t patch, double f) const;
  // The links as links between root patches (F the far-field factor of each pair, no slopes)
  std::vector<Link> expand(const std::vector<ClusterLink> &links) const;

  // Luminance of each patch's radiosity; `initial`: before the first gather, a bound from the
  // emitted power (the radiosity of a closed room of the mean reflectance lit uniformly)
  std::vector<double> patchRadiosity(const SolverState &state, bool initial) const;
  // Luminance of the power leaving each node's patches
  std::vector<double> nodePower(const std::vector<double> &radiosity) const;
  // A view-dependent solve's importance (importance.h): per element, the density (empty: none).
  // Each receiving node's errors are then weighed by the largest density of its root patches,
  // in acceptable(), visibleEnough() and normalizationMatters().
  void setImportance(const std::vector<float> &perElement);
  // Far apart and negligible against `threshold` (W): a pair that one link may join
  bool acceptable(uint32_t r, uint32_t s, const std::vector<double> &power, double threshold) const;
  // Where a receiving node gathers from: a patch's centroid and normal, or a group's center and
  // the axis of its normal cone
  struct Frame {
    Vec3 c, n;
  };
  Frame frame(uint32_t node) const;
  // Whether node r may receive from node s along one link: a single patch, or a group whose
  // every normal faces every point of s
  bool receives(uint32_t r, uint32_t s) const;
  // ... and, `whole` false, from the source's center alone
  bool receives(uint32_t r, uint32_t s, bool whole) const;
  // Whether a link's estimated visibility lets it stand: all or nothing, or the whole transfer
  // negligible (a partly occluded link is split otherwise)
  bool visibleEnough(const ClusterLink &l, const std::vector<double> &power,
                     double threshold) const;
  // The most power (luminance, W) node s can bring to node r: A_r P_s / (pi d_min^2)
  double transferBound(uint32_t r, uint32_t s, const std::vector<double> &power) const;
  // The relative error of the far field between nodes r and s, at most 1
  double farFieldError(uint32_t r, uint32_t s) const;
  // From the node pairs in `pairs` (which are split), links the pairs acceptable() takes
  // (appended to `out`, without visibility yet) and splits the others down to pairs of single
  // patches, appended to `rootPairs` in the order of the pairwise loop (receiver, then source).
  // Throws Interrupted once `poll` says stop (polled every few thousand pairs, when `progress`
  // advances).
  void link(const std::vector<NodePair> &pairs, const std::vector<double> &power, double threshold,
            std::vector<ClusterLink> &out, std::vector<NodePair> &rootPairs,
            CancelPoll *poll = nullptr, Progress *progress = nullptr) const;
  // Estimates the visibility of links not estimated yet, and again for those whose source's
  // radiosities changed in proportion by more than kReweigh since their last estimate.
  // Returns the number of visible fractions drawn. Once `poll` says stop, the links not reached
  // are left as they were (poll->stopped() tells); `progress` advances by one per link.
  uint64_t estimateVisibility(std::vector<ClusterLink> &links, const std::vector<double> &radiosity,
                              const Visibility &visibility, CancelPoll *poll = nullptr,
                              Progress *progress = nullptr);
  // Whether a link's kernel scale (closed form over far-field sum, ClusterLink::scale) is within
  // a factor kScaleRange of 1; it is split otherwise
  static bool farFieldHolds(const ClusterLink &l) {
    return l.scale >= 1.0f / kScaleRange && l.scale <= kScaleRange;
  }
  // Per root patch, A H (luminance) if some leaf of it is normalised by its form-factor sum, else
  // 0; and whether a link's form factor, partly occluded, could move such a patch's normalised
  // light by more than `threshold` (it is then split)
  std::vector<double> normalizationBound(const SolverState &state) const;
  bool normalizationMatters(const ClusterLink &l, const std::vector<double> &bound,
                            double threshold) const;

  // Adds the indexed links' irradiance to the root patches' `gathered` (and their form-factor
  // sums) and to H (if given), from the patches' radiosities B (per element: the root patches'
  // entries are read). `geometric`: with each link's geometric visibility instead of the
  // transfer's (what a form-factor sum weighted by B is made of)
  void gather(const std::vector<ClusterLink> &links, const std::vector<RGB> &B, std::vector<RGB> *H,
              std::vector<PushedLight> &gathered, bool geometric = false);
  // Adds to carried[patch] the fraction of each source patch's light the links carry to their
  // receivers (the energy report's source side), each receiving patch's share weighted by
  // receiverScale[patch] (the mean gather scale of its leaves; null: 1); `geometric`: with the
  // links' geometric visibility instead of the transfer's
  void addCarried(const std::vector<ClusterLink> &links, const std::vector<double> *receiverScale,
                  std::vector<double> &carried, bool geometric = false) const;

  // The unoccluded far-field form factor from node s to node r, area-weighted over r's patches
  double meanFarField(uint32_t r, uint32_t s) const;

  // What the tree and the per-node and per-patch arrays take
  size_t memoryBytes() const;

  static constexpr double kReweigh = 0.1;
  static constexpr float kScaleRange = 2.0f;

 private:
  // The importance weight of receiving node r (1 without importance)
  double weight(uint32_t r) const { return weight_.empty() ? 1.0 : weight_[r]; }
  // Per node: 1 if the ratio of `radiosity` to `reference` (1 everywhere if null) over its
  // patches varies by at most a factor 1 + kReweigh, so that light drawn by either is
  // distributed alike (within kReweigh / 2 in total variation)
  std::vector<uint8_t> proportionalNodes(const std::vector<double> &radiosity,
                                         const std::vector<double> *reference) const;
  // The visible fraction of 16 pairs of points from receiving patch pr to link l's source, the
  // source's points drawn by the light they send (byPower) or by f (estimateVisibility)
  struct Piece {
    uint32_t node;
    Vec3 u;
    double power, geometry;  // cumulative over the pieces so far
  };
  struct DrawScratch {
    std::vector<Piece> pieces;
    std::vector<Vec3> pt, origins, quad;
    std::vector<Segment> segments;
    std::vector<double> weights;
    std::vector<uint8_t> visible;
    std::vector<double> passed;               // in scenes with thin glass
    std::vector<uint32_t> receivers;          // the patch of each receiving point
    std::vector<std::vector<Vec3>> polygons;  // the receiving patch's outline
  };
  // What the indexed links of groups of patches bring each patch (light, form factor), from
  // the patches' light per node
  void gatherGroups(const std::vector<ClusterLink> &links, const NodeLight &light, bool formFactors,
                    bool geometric, std::vector<RGB> &H, std::vector<double> &F) const;
  // A receiver of one normal with the source's box wholly behind its plane (link())
  bool behind(uint32_t r, uint32_t s) const;
  // fn(node) for every node that holds the patch and may receive: its spatial ancestors and
  // the class nodes among their classes
  template <class Fn>
  void forEachReceiverOf(uint32_t patch, Fn &&fn) const;
  // The field of one group's link (light from `light` if given, and the form factor if
  // `formFactors`), unscaled by the link's factors
  GroupField groupField(const ClusterLink &l, const NodeLight *light, bool formFactors) const;
  // ClusterLink::scale: the closed form over the far field `farField` (at the receiver's frame)
  double kernelScale(const ClusterLink &l, double farField, uint64_t seed, DrawScratch &d) const;
  // Whether nodes r and s are both small against the distance between their centers (the
  // first far-field rule), and whether patch r receives from s by the rule for small sources
  // alone (acceptable())
  bool bothSmall(uint32_t r, uint32_t s) const;
  bool smallSourceOnly(uint32_t r, uint32_t s) const;
  // The mean form factor from patch `receiver` to node s's patches by reciprocity: each source
  // patch's closed form to the receiver's outline from its quadrature points, weighed by area
  double reciprocalFormFactor(uint32_t receiver, uint32_t s, DrawScratch &d) const;
  float visibleFraction(uint32_t r, bool byPower, uint64_t seed, const std::vector<Vec3> &moment,
                        const Visibility &visibility, DrawScratch &scratch) const;

  const Scene *scene_ = nullptr;
  const Hierarchy *hierarchy_ = nullptr;
  ClusterTree tree_;
  bool groups_ = false;               // links may land on groups of patches
  bool groupReceivers_ = false;       // some indexed link lands on a group of patches
  std::vector<uint8_t> groupBelow_;   // per node: a group's link at it or below
  std::vector<uint32_t> classRoots_;  // class nodes that are no class node's child
  std::vector<uint32_t> offset_;      // per node + 1, into the indexed links
  std::vector<double> F_;             // per patch, its cluster links' form factors (empty: to find)
  // Patch radiosities (luminance) visibilities were drawn by, by generation
  // (ClusterLink::weights)
  std::vector<std::vector<double>> weights_;
  // Per node: the largest importance density of its root patches (setImportance; empty: none)
  std::vector<double> weight_;
};

}  // namespace hrad
