#include "radiosity/refine.h"

#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <span>

namespace hrad {

// The occluders (shaft culling) that the estimates of one round of refinement found, kept while
// the pairs split from them are estimated in the next round. Per chunk of kChunk candidates
// (filled by one thread, in order): a pool of the lists, and for each candidate whose occluders
// were found and that is split its index and the end of its list. Candidates without (every
// candidate of a scene whose links are kept at the roots) cost nothing.
class RoundOccluders {
 public:
  static constexpr size_t kChunk = 16;
  void reset(size_t n) {
    const size_t chunks = (n + kChunk - 1) / kChunk;
    entries_.assign(chunks, {});
    pools_.assign(chunks, {});
  }
  // Candidate i's occluders, if found; the candidates of a chunk are set in order
  void set(size_t i, bool found, std::span<const uint32_t> list) {
    if (!found) return;
    std::vector<uint32_t> &pool = pools_[i / kChunk];
    pool.insert(pool.end(), list.begin(), list.end());
    entries_[i / kChunk].push_back({uint32_t(i), uint32_t(pool.size())});
  }
  // Candidate i's occluders in `list`, or false if they were not found
  bool find(size_t i, std::span<const uint32_t> &list) const {
    const std::vector<Entry> &e = entries_[i / kChunk];
    auto it = std::lower_bound(e.begin(), e.end(), uint32_t(i),
                               [](const Entry &a, uint32_t b) { return a.index < b; });
    if (it == e.end() || it->index != i) return false;
    const uint32_t begin = it == e.begin() ? 0 : (it - 1)->end;
    list = {pools_[i / kChunk].data() + begin, it->end - begin};
    return true;
  }
  bool empty() const {
    for (const std::vector<Entry> &e : entries_)
      if (!e.empty()) return false;
    return true;
  }

 private:
  struct Entry {
    uint32_t index, end;
  };
  std::vector<std::vector<Entry>> entries_;
  std::vector<std::vector<uint32_t>> pools_;
};

namespace {
template <class C>
Link makeLink(const C &c, const LinkEstimate &e) {
  return Link{c.receiver,
              c.source,
              float(e.F),
              float(e.kernelSpread),
              float(e.visibilitySpread),
              float(e.slope.x),
              float(e.slope.y),
              float(e.sourceSlope.x),
              float(e.sourceSlope.y)};
}
}  // namespace

void growElementArrays(const Hierarchy &h, SolverState &s, EnclosureWeights &enclosure,
                       const SurfaceTextures *textures) {
  size_t old = s.B.size(), n = h.size();
  if (textures && s.elementReflectance.size() < n) {
    // Each new element's own footprint in its texture
    const size_t from = s.elementReflectance.size();
    s.elementReflectance.resize(n), s.elementCoverage.resize(n);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(from, n, 256), [&](const tbb::blocked_range<size_t> &r) {
          mesh::Region scratch;
          for (size_t id = r.begin(); id != r.end(); ++id) {
            const Element &e = h[uint32_t(id)];
            const Patch &P = h.scene().patches[e.patch];
            if (!textures->textured(P)) {
              s.elementReflectance[id] = s.reflectance[e.patch];
              s.elementCoverage[id] = 1.0;
              continue;
            }
            const TexelMean m = textures->mean(P, h.region(uint32_t(id), scratch).rings);
            s.elementReflectance[id] = m.reflectance;
            s.elementCoverage[id] = m.coverage;
          }
        });
    // A textured patch's own reflectance is its root's mean
    for (size_t p = from; p < std::min(n, h.patchCount()); ++p)
      if (textures->textured(h.scene().patches[p])) s.reflectance[p] = s.elementReflectance[p];
  }
  s.B.resize(n), s.H.resize(n, RGB(0.0)), s.Hleaf.resize(n, RGB(0.0));
  s.Hdirect.resize(n, RGB(0.0)), s.HdirectDaylight.resize(n, RGB(0.0)), s.directDone.resize(n, 0);
  s.directPointCount.resize(n, 0);
  s.FleafSum.resize(n, 0.0), s.spread.resize(n, 0.0);
  s.enclosed.resize(n, 0);
  s.receiveScale.resize(n, 1.0), s.sendScale.resize(n, 1.0);
  enclosure.raysClosed.resize(n, -1);
  enclosure.share.resize(n, 0.0f), enclosure.H.resize(n, 0.0f);
  if (!s.importance.empty()) s.importance.resize(n, 0.0f);
  // New elements start with their parent's values (what a push would give them)
  for (size_t id = old; id < n; ++id) {
    uint32_t parent = h[uint32_t(id)].parent;
    if (parent == kInvalidId) continue;
    s.B[id] = s.B[parent];
    s.Hleaf[id] = s.Hleaf[parent];
    s.Hdirect[id] = s.Hdirect[parent], s.HdirectDaylight[id] = s.HdirectDaylight[parent];
    enclosure.share[id] = enclosure.share[parent], enclosure.H[id] = enclosure.H[parent];
    if (!s.importance.empty()) s.importance[id] = s.importance[parent];
  }
}

RefinementPass::RefinementPass(const Scene &scene, const SolverOptions &options,
                               const Visibility &visibility, Hierarchy &hierarchy,
                               SolverState &state, ClusterLinks &clusters,
                               EnclosureWeights &enclosure, double threshold, bool initial)
    : scene_(scene),
      options_(options),
      visibility_(visibility),
      hierarchy_(hierarchy),
      state_(state),
      clusters_(clusters),
      enclosure_(enclosure),
      initial_(initial),
      threshold_(threshold),
      label_(initial ? std::string("linking")
                     : "refining pass " + std::to_string(state.stats.refinePasses + 1)),
      progress_(label_, 0) {}

RefinementPass::~RefinementPass() = default;

RefinementPass::Action RefinementPass::decide(const Link &l, RefineReason &why) const {
  const Element &r = hierarchy_[l.receiver];
  const Element &s = hierarchy_[l.source];
  constexpr double kTie = Solver::kTie;
  const double minArea = state_.minArea;
  const bool canR = r.area > minArea * (1.0 + kTie) && r.depth < Hierarchy::kMaxDepth;
  const bool canS = s.area > minArea * (1.0 + kTie) && s.depth < Hierarchy::kMaxDepth;
  const double Bs = luminance(state_.B[l.source]);
  // The source radiosity a form-factor error is weighed by. An enclosed leaf's gathered light
  // is divided by its form-factor sum, so an error dF of this link moves its irradiance H by
  // dF (B_s - H): a dark source (a black ceiling over a lit wall) matters there as much as a
  // source of radiosity H, however little light it sends. Never less than B_s.
  const double share = enclosure_.share[l.receiver];
  const double Bf = Bs + share * std::max(0.0, double(enclosure_.H[l.receiver]) - 2.0 * Bs);
  const bool sourceEmits = maxComponent(state_.emission[s.patch]) > 0.0;
  auto larger = [&](bool preferReceiver) {
    if (canR && (!canS || r.area >= s.area * (1.0 - kTie) ||
                 (preferReceiver && r.area * 16.0 >= s.area * (1.0 - kTie))))
      return Action::SplitReceiver;
    return canS ? Action::SplitSource : Action::Keep;
  };

  // A view-dependent solve weighs the error by the receiver's importance density (importance.h):
  // 0 where no view reaches, about 1 where a view sees the receiver
  const bool weighed = !state_.importance.empty();
  const double importance = weighed ? double(state_.importance[l.receiver]) : 1.0;
  Action action = Action::Keep;
  if (options_.oracle == OracleKind::BFA) {
    double err = Bs * double(l.F) * r.area;
    if (weighed) err *= importance;
    if (err <= threshold_) return Action::Keep;
    why = l.visibilitySpread > 0.0f
              ? RefineReason::Shadow
              : (sourceEmits ? RefineReason::NearLight : RefineReason::Gradient);
    action = larger(false);
  } else {
    const double rho = std::max(luminance(state_.reflectance[r.patch]),
                                Solver::kMinErrorReflectance);  // Solver::errorReflectance
    // An enclosed source's light is scaled to reach its receivers whole (balanceEnclosures), so
    // an error dF of this link also moves A_r dF B_s of it onto the source's other receivers,
    // of about the source's reflectance: weighed so even when the receiver is black
    // The same holds for light the link carries at the source's mean radiosity where the part
    // the receiver sees is darker or brighter (a lamp's black back under a ceiling it shadows)
    const double rhoSent = enclosure_.share[l.source] * luminance(state_.reflectance[s.patch]);
    const double weight = std::max(rho * Bf, rhoSent * Bs);
    const double eK = weight * r.area * double(l.kernelSpread);
    const double eV = weight * r.area * double(l.visibilitySpread);
    const double eB = std::max(rho, rhoSent) * r.area * double(l.F) * state_.spread[l.source];
    if (weighed ? importance * (eK + eV + eB) <= threshold_ : eK + eV + eB <= threshold_)
      return Action::Keep;
    if (eV >= eK && eV >= eB) {
      // A shadow boundary crosses the receiver: split it to resolve the boundary in the mesh,
      // and the source when it is much larger (for a better visibility estimate)
      why = RefineReason::Shadow;
      action = larger(true);
    } else if (eK >= eB) {
      // Subdividing the source does not reduce the kernel's variation over the receiver
      why = sourceEmits ? RefineReason::NearLight : RefineReason::Gradient;
      action = canR ? Action::SplitReceiver : Action::Keep;
    } else {
      why = RefineReason::Gradient;
      action = canS ? Action::SplitSource : (canR ? Action::SplitReceiver : Action::Keep);
    }
  }
  if (action == Action::Keep) why = RefineReason::MinArea;
  return action;
}

bool RefinementPass::split(const Link &l, uint32_t parent, Action a, RefineReason why,
                           std::vector<Candidate> &out) {
  uint32_t e = a == Action::SplitReceiver ? l.receiver : l.source;
  if (hierarchy_[e].isLeaf() && hierarchy_[e].reason == RefineReason::None)
    hierarchy_.setReason(e, why);
  int n = e < planOf_.size() && planOf_[e] >= 0
              ? hierarchy_.applySubdivision(e, std::move(plans_[size_t(planOf_[e])]))
              : hierarchy_.subdivide(e);
  if (n == 0) return false;
  uint32_t first = hierarchy_[e].firstChild;
  for (int i = 0; i < n; ++i) {
    uint32_t c = first + uint32_t(i);
    const bool clear = l.visibilitySpread == 0.0f;
    out.push_back(a == Action::SplitReceiver ? Candidate::splitFrom(c, l.source, parent, clear)
                                             : Candidate::splitFrom(l.receiver, c, parent, clear));
  }
  ++splits_;
  return true;
}

void RefinementPass::markMinArea(uint32_t r) {
  if (hierarchy_[r].isLeaf() && hierarchy_[r].reason == RefineReason::None)
    hierarchy_.setReason(r, RefineReason::MinArea);
}

void RefinementPass::planSplits(const std::vector<Link> &links, const std::vector<Action> &actions,
                                CancelPoll &poll) {
  std::vector<uint32_t> toSplit;
  planOf_.assign(hierarchy_.size(), -1);
  for (size_t i = 0; i < links.size(); ++i) {
    if (actions[i] == Action::Keep) continue;
    uint32_t e = actions[i] == Action::SplitReceiver ? links[i].receiver : links[i].source;
    if (hierarchy_[e].isLeaf() && planOf_[e] < 0) {
      planOf_[e] = int32_t(toSplit.size());
      toSplit.push_back(e);
    }
  }
  plans_.assign(toSplit.size(), Hierarchy::Subdivision{});
  tbb::parallel_for(tbb::blocked_range<size_t>(0, toSplit.size(), 16), [&](const auto &range) {
    for (size_t j = range.begin(); j != range.end() && !poll.stop(); ++j)
      plans_[j] = hierarchy_.planSubdivision(toSplit[j]);
  });
}

void RefinementPass::resolve(std::vector<Link> &links, const std::vector<uint32_t> *origin,
                             bool keepAll, std::vector<Candidate> &out) {
  // The decisions (read-only) and the children's geometry are computed in parallel first;
  // subdivisions are then applied in order, so ids do not depend on the thread count
  const size_t n = links.size();
  std::vector<Action> actions(n, Action::Keep);
  std::vector<RefineReason> reasons(n, RefineReason::None);
  CancelPoll poll(options_.cancel);
  if (!keepAll)
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const auto &range) {
      for (size_t i = range.begin(); i != range.end(); ++i) {
        if (i % 256 == 0 && poll.stop()) return;
        actions[i] = decide(links[i], reasons[i]);
      }
    });
  if (!poll.stopped()) planSplits(links, actions, poll);
  if (poll.stopped()) {
    // Cancelled before anything was split: every estimate kept, as at the end of a round
    std::fill(actions.begin(), actions.end(), Action::Keep);
    std::fill(reasons.begin(), reasons.end(), RefineReason::None);
    planOf_.clear();
    plans_.clear();
    state_.stats.cancelled = true;
  }
  const size_t splitting = size_t(
      std::count_if(actions.begin(), actions.end(), [](Action a) { return a != Action::Keep; }));
  out.reserve(out.size() + 4 * splitting);  // (at most four children each)
  size_t w = 0;                             // links kept so far (never ahead of i)
  for (size_t i = 0; i < n; ++i) {
    const Link &l = links[i];
    bool kept = actions[i] == Action::Keep;
    if (kept && reasons[i] == RefineReason::MinArea) markMinArea(l.receiver);
    if (!kept)
      kept = !split(l, origin ? (*origin)[i] : Candidate::kNoParent, actions[i], reasons[i], out);
    if (kept) links[w++] = l;
  }
  links.resize(w);
  planOf_.clear();
  plans_.clear();
  growElementArrays(hierarchy_, state_, enclosure_,
                    visibility_.textures().empty() ? nullptr : &visibility_.textures());
}

void RefinementPass::linkAndEstimate(std::vector<ClusterLinks::NodePair> refined,
                                     const std::vector<double> &radiosity,
                                     const std::vector<double> *bound,
                                     std::vector<ClusterLink> &out) {
  const std::vector<double> power = clusters_.nodePower(radiosity);
  std::vector<ClusterLink> fresh;
  std::vector<ClusterLinks::NodePair> roots;
  CancelPoll poll(options_.cancel);
  while (!refined.empty()) {
    fresh.clear();
    progress_.restart(label_ + ": grouping patches", 0);
    clusters_.link(refined, power, threshold_, fresh, roots, &poll, &progress_);
    refined.clear();
    // Links without visibility cannot be kept
    if (!fresh.empty())
      progress_.restart(label_ + ": " + std::to_string(fresh.size()) + " cluster links",
                        fresh.size());
    state_.stats.clusterVisibilityDraws +=
        clusters_.estimateVisibility(fresh, radiosity, visibility_, &poll, &progress_);
    poll.throwIfStopped();
    for (const ClusterLink &l : fresh) {
      if (!ClusterLinks::farFieldHolds(l) || !clusters_.visibleEnough(l, power, threshold_) ||
          (bound && clusters_.normalizationMatters(l, *bound, threshold_)))
        refined.push_back({l.receiver, l.source});
      else
        out.push_back(l);
    }
  }
  for (const ClusterLinks::NodePair &p : roots) work_.push_back({p.first, p.second});
}

void RefinementPass::linkRoots() {
  const auto &patches = scene_.patches;
  state_.links.clear();  // links from root pairs again
  if (options_.clusters && clusters_.tree().size() > 1) {
    state_.clusterLinks.clear();
    clusters_.clearHistory();
    linkAndEstimate({{ClusterTree::root(), ClusterTree::root()}},
                    clusters_.patchRadiosity(state_, true), nullptr, state_.clusterLinks);
  } else {
    CancelPoll poll(options_.cancel);
    for (uint32_t r = 0; r < patches.size(); ++r) {
      if (poll.stop()) throw Interrupted();
      for (uint32_t s = 0; s < patches.size(); ++s)
        if (r != s && mayExchange(patches[r], patches[s])) work_.push_back({r, s});
    }
  }
}

void RefinementPass::reweighLinks() {
  // Before the element links split leaves (whose children are not classified as enclosed until
  // the end of the pass)
  const std::vector<double> bound =
      state_.clusterLinks.empty() ? std::vector<double>() : clusters_.normalizationBound(state_);
  resolve(state_.links, nullptr, false, work_);
  // Cancelled while deciding: every link kept, and the cluster links as they are
  if (state_.clusterLinks.empty() || state_.stats.cancelled) return;
  // Cluster links re-weighed with the new radiosities: kept, or split into their children
  const std::vector<double> radiosity = clusters_.patchRadiosity(state_, false);
  const std::vector<double> power = clusters_.nodePower(radiosity);
  std::vector<ClusterLink> next;
  std::vector<ClusterLinks::NodePair> refined;
  for (const ClusterLink &l : state_.clusterLinks) {
    if (clusters_.acceptable(l.receiver, l.source, power, threshold_) &&
        clusters_.visibleEnough(l, power, threshold_) &&
        !clusters_.normalizationMatters(l, bound, threshold_))
      next.push_back(l);
    else
      refined.push_back({l.receiver, l.source});
  }
  splits_ += refined.size();
  // Cluster links go to `next`, element-link candidates after the resolved ones in work_
  linkAndEstimate(std::move(refined), radiosity, &bound, next);
  // Again the visibility of links whose sources' radiosities moved out of proportion with
  // those their visibility was drawn by (the first pass draws by a guess). Cancelled, the
  // links not reached keep the visibility they had: consistent, only drawn by older radiosities
  CancelPoll poll(options_.cancel);
  if (!next.empty())
    progress_.restart(label_ + ": " + std::to_string(next.size()) + " cluster links", next.size());
  state_.stats.clusterVisibilityDraws +=
      clusters_.estimateVisibility(next, radiosity, visibility_, &poll, &progress_);
  if (poll.stopped()) state_.stats.cancelled = true;
  state_.clusterLinks.swap(next);
}

std::vector<Link> RefinementPass::estimateRound(RoundOccluders &occ, const RoundOccluders &parents,
                                                Scratch &scratch, std::vector<uint8_t> &arrives) {
  OracleParams params;
  params.visibilitySamples = options_.visibilitySamples;
  params.shaftCulling = options_.shaftCulling;
  params.listedRays = options_.listedRays;
  // Estimate every candidate in parallel (results depend only on the ids), straight into the
  // links they become (the estimates themselves are twice the size); one thread per chunk of
  // candidates, which keeps their occluders
  std::vector<Link> estimated(work_.size());
  std::vector<uint8_t> clear(work_.size(), 0);
  arrives.assign(work_.size(), 0);
  const size_t chunks = (work_.size() + RoundOccluders::kChunk - 1) / RoundOccluders::kChunk;
  CancelPoll poll(options_.cancel);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks), [&](const auto &range) {
    OracleScratch &s = scratch.local();
    const size_t end = std::min(work_.size(), range.end() * RoundOccluders::kChunk);
    for (size_t i = range.begin() * RoundOccluders::kChunk; i < end; ++i) {
      // Polled, and counted, once per chunk (a range can hold many chunks)
      if (i % RoundOccluders::kChunk == 0) {
        if (poll.stop()) return;
        progress_.update(std::min(RoundOccluders::kChunk, end - i));
      }
      const Candidate &c = work_[i];
      // The decision rule, so the oracle can stop once a link is certain to be split
      const SplitTest test = [&](const LinkEstimate &e) {
        RefineReason why = RefineReason::None;
        return int(decide(makeLink(c, e), why));
      };
      std::span<const uint32_t> parentList;
      const bool inherits =
          c.parent() != Candidate::kNoParent && parents.find(c.parent(), parentList);
      const LinkEstimate e = estimateLink(hierarchy_, visibility_, c.receiver, c.source, params, s,
                                          options_.inheritVisibility && c.parentUnoccluded(),
                                          inherits ? &parentList : nullptr, test);
      estimated[i] = makeLink(c, e);
      arrives[i] = e.F > 0.0;
      clear[i] = e.shaftClear;
      // Kept only for the pairs split from it: an estimate that did not stop early is kept
      const bool handDown = e.occludersKnown && e.stoppedEarly;
      occ.set(i, handDown,
              handDown ? std::span<const uint32_t>(s.occluders) : std::span<const uint32_t>());
    }
  });
  // Stopped with candidates left: no consistent set of links can be made of this round
  poll.throwIfStopped();
  state_.stats.linkEstimates += work_.size();
  state_.stats.clearEstimates += uint64_t(std::count(clear.begin(), clear.end(), uint8_t(1)));
  return estimated;
}

size_t RefinementPass::run() {
  if (initial_)
    linkRoots();
  else
    reweighLinks();
  clusters_.index(state_.clusterLinks);

  Scratch scratch;
  // Each round's occluders, kept while the pairs split from its estimates are estimated
  RoundOccluders occluders[2];
  std::vector<uint32_t> origin;  // per estimated link: its candidate's index in the round
  std::vector<uint8_t> arrives;
  for (unsigned round = 0; !work_.empty(); ++round) {
    HRAD_CHECK(work_.size() < Candidate::kNoParent);
    RoundOccluders &occ = occluders[round & 1];
    occ.reset(work_.size());
    progress_.restart(label_ + ", round " + std::to_string(round + 1) + ": " +
                          std::to_string(work_.size()) + " pairs",
                      work_.size());
    std::vector<Link> estimated = estimateRound(occ, occluders[(round + 1) & 1], scratch, arrives);

    // Decide in order, so element ids are assigned the same way on every run; the decisions
    // are those the oracle's split test made. Once cancelled, every estimated candidate is kept
    // as it is (an estimate stopped early too): a coarser but consistent set of links.
    const bool cancelled = options_.cancel && options_.cancel->load();
    if (cancelled) state_.stats.cancelled = true;
    std::vector<Candidate> next;
    // The children's parents (by index in this round) only where some occluders were found
    const bool handDown = !occ.empty();
    origin.clear();
    size_t m = 0;
    for (size_t i = 0; i < work_.size(); ++i)
      if (arrives[i]) {  // F = 0: nothing arrives, no link
        estimated[m++] = estimated[i];
        if (handDown) origin.push_back(uint32_t(i));
      }
    estimated.resize(m);
    std::vector<uint8_t>().swap(arrives);
    resolve(estimated, handDown ? &origin : nullptr, cancelled, next);
    // Kept until the pass ends: without the room of the candidates split or not arriving
    if (estimated.capacity() > 2 * estimated.size()) estimated.shrink_to_fit();
    added_.push_back(std::move(estimated));
    work_.swap(next);
  }
  progress_.done();
  mergeLinks();
  return splits_;
}

void RefinementPass::mergeLinks() {
  // state.links is sorted by receiver (it was built so, or loaded so) and has only lost links
  // since. The new links go after a receiver's old ones, in their order: a counting sort of the
  // old links followed by the new, so gathers sum in the same order as ever
  std::vector<Link> &links = state_.links;
  std::vector<uint32_t> &offset = state_.linkOffset;
  const size_t n = hierarchy_.size();
  offset.assign(n + 1, 0);
  size_t added = 0;
  for (const Link &l : links) ++offset[l.receiver + 1];
  for (const std::vector<Link> &round : added_) {
    for (const Link &l : round) ++offset[l.receiver + 1];
    added += round.size();
  }
  for (size_t i = 0; i < n; ++i) offset[i + 1] += offset[i];
  if (added == 0) {
    if (links.capacity() > links.size()) links.shrink_to_fit();
    return;
  }
  // Exactly sized: no growth slack while the links are kept (until the next pass)
  std::vector<Link> merged(links.size() + added);
  std::vector<uint32_t> next(offset.begin(), offset.end() - 1);
  for (const Link &l : links) merged[next[l.receiver]++] = l;
  for (const std::vector<Link> &round : added_)
    for (const Link &l : round) merged[next[l.receiver]++] = l;
  links.swap(merged);
}

}  // namespace hrad
