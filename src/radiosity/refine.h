// One refinement pass of the solver (Solver::refinePass): the oracle's decision rule, the rounds
// of link estimates, the subdivisions they ask for and the merge of the new links. Internal to
// hrad_radiosity (solver.cpp and refine.cpp).
//
// A pass starts from candidates: the initial pass from every pair of root patches that may
// exchange light (or the root pairs the cluster links leave, cluster_links.h), a later pass from
// the existing links, re-weighed with the new radiosities (no rays). Candidates are estimated
// round by round, all of a round in parallel (an estimate depends only on the two ids), then
// decided in order, so element ids are assigned identically on every run: a kept link joins the
// round's links, a split one puts its children's pairs into the next round.
//
// Cancellation (SolverOptions::cancel) is polled between every few estimates. Set at the end of
// a round, or while its decisions are made, every estimate of the round is kept as it is: a
// coarser but consistent set of links, and stats.cancelled. Set while the estimates of a round
// (or of cluster links) are under way, the pass throws Interrupted within a second: the links
// are then incomplete and the solver's state is not to be used.
// Progress: one stage per round of estimates ("linking, round 3: 5120 pairs"; "refining pass 2,
// ..." for later passes), and one per batch of cluster links whose visibility is drawn.
#pragma once

#include "core/log.h"
#include "radiosity/solver.h"

#include <tbb/enumerable_thread_specific.h>

#include <cstdint>
#include <vector>

namespace hrad {

class RoundOccluders;

class RefinementPass {
 public:
  enum class Action { Keep, SplitReceiver, SplitSource };

  RefinementPass(const Scene &scene, const SolverOptions &options, const Visibility &visibility,
                 Hierarchy &hierarchy, SolverState &state, ClusterLinks &clusters,
                 EnclosureWeights &enclosure, double threshold, bool initial);
  ~RefinementPass();

  // Links (initial pass) or re-weighs and splits the links; merges the new links into
  // state.links. Returns the number of links split.
  size_t run();

  // The decision rule for a link (error or BF.A oracle, SolverOptions::oracle): keep it or split
  // one of its ends; `why` says why (a kept link is MinArea when it wanted a split).
  Action decide(const Link &l, RefineReason &why) const;

 private:
  // A pair to estimate. 12 bytes: a pairwise first pass holds one per pair of root patches.
  struct Candidate {
    static constexpr uint32_t kNoParent = 0x7fffffffu;
    uint32_t receiver, source;
    // The index of the estimate this pair was split from among the previous round's candidates
    // (whose occluders it tests, RoundOccluders), or kNoParent; the top bit is set when none of
    // that link's rays was blocked
    uint32_t parentBits = kNoParent;

    static Candidate splitFrom(uint32_t r, uint32_t s, uint32_t parent, bool unoccluded) {
      return {r, s, parent | (unoccluded ? 0x80000000u : 0u)};
    }
    uint32_t parent() const { return parentBits & kNoParent; }
    bool parentUnoccluded() const { return (parentBits & 0x80000000u) != 0; }
  };

  // The pass's first candidates: root pairs, or the existing links re-decided
  void linkRoots();
  void reweighLinks();
  // New cluster links from the node pairs `refined`, estimated at once: those whose far field
  // cannot stand for the closed form and, with `bound`, those whose form factor would move a
  // bright receiver's normalisation are split again, down to element links if need be
  void linkAndEstimate(std::vector<ClusterLinks::NodePair> refined,
                       const std::vector<double> &radiosity, const std::vector<double> *bound,
                       std::vector<ClusterLink> &out);
  // Estimates one round of candidates (work_) in parallel into the links they become; `occ`
  // receives the occluders found, `parents` holds those of the previous round
  using Scratch = tbb::enumerable_thread_specific<OracleScratch>;
  std::vector<Link> estimateRound(RoundOccluders &occ, const RoundOccluders &parents,
                                  Scratch &scratch, std::vector<uint8_t> &arrives);
  // Decides `links` in order, as if one by one: kept links stay in `links`, in their order,
  // split ones put their children's candidates into `out`. `origin` (if given): per link, its
  // index among the candidates of the round that estimated it. `keepAll`: no decisions (a
  // cancelled pass keeps every estimate; so does a pass cancelled while deciding, which sets
  // stats.cancelled)
  void resolve(std::vector<Link> &links, const std::vector<uint32_t> *origin, bool keepAll,
               std::vector<Candidate> &out);
  // Plans the subdivisions that `actions` ask for, in parallel (planOf_, plans_); stops early
  // once `poll` says stop
  void planSplits(const std::vector<Link> &links, const std::vector<Action> &actions,
                  CancelPoll &poll);
  // Splits the end of `l` that `a` names (false if it cannot be split) and adds the children's
  // pairs to `out`
  bool split(const Link &l, uint32_t parent, Action a, RefineReason why,
             std::vector<Candidate> &out);
  void markMinArea(uint32_t r);
  // Adds the pass's new links (round by round) to state.links, which keeps its order by
  // receiver, and rebuilds the index state.linkOffset
  void mergeLinks();

  const Scene &scene_;
  const SolverOptions &options_;
  const Visibility &visibility_;
  Hierarchy &hierarchy_;
  SolverState &state_;
  ClusterLinks &clusters_;
  EnclosureWeights &enclosure_;
  const bool initial_;
  const double threshold_;   // of one link, W (Solver::linkThreshold())
  const std::string label_;  // "linking" or "refining pass k"
  Progress progress_;
  // The pass's new links, round by round (state.links keeps its own in place)
  std::vector<std::vector<Link>> added_;
  std::vector<Candidate> work_;  // the candidates of the round being estimated
  size_t splits_ = 0;
  // Plans of the subdivisions the current decisions need (planned in parallel), by element
  std::vector<Hierarchy::Subdivision> plans_;
  std::vector<int32_t> planOf_;
};

}  // namespace hrad
