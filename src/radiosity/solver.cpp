#include "radiosity/solver.h"

#include "core/error.h"
#include "core/log.h"
#include "core/random.h"
#include "core/stats.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace hrad {

OracleKind parseOracle(const std::string &name) {
  if (name == "error") return OracleKind::Error;
  if (name == "bfa") return OracleKind::BFA;
  throw Error("unknown oracle '" + name + "' (expected error or bfa)");
}

Solver::Solver(const Scene &scene, const SolverOptions &options)
    : scene_(&scene), options_(options), hierarchy_(scene) {
  if (!(options_.eps > 0.0)) throw Error("--eps must be positive");
  if (!(options_.minArea > 0.0 && options_.minArea < 1.0))
    throw Error("--min-area must be in (0, 1)");
  if (options_.visibilitySamples < 1 || options_.visibilitySamples > 256)
    throw Error("visibility samples must be in 1..256");
  visibility_ = std::make_unique<Visibility>(scene);
  for (const Patch &p : scene.patches) {
    const Material &m = scene.materials[p.material];
    emission_.push_back(m.emittedRadiosity());
    reflectance_.push_back(glm::clamp(m.reflectance, RGB(0.0), RGB(1.0)));
  }
  emittedLuminance_ = luminance(scene.emittedPower());
  minArea_ = options_.minArea * scene.totalArea();
  growArrays();
  for (uint32_t id = 0; id < hierarchy_.size(); ++id) B_[id] = emission(id);
}

Solver::~Solver() = default;

RGB Solver::emission(uint32_t id) const {
  return emission_[hierarchy_[id].patch];
}
RGB Solver::reflectance(uint32_t id) const {
  return reflectance_[hierarchy_[id].patch];
}

void Solver::growArrays() {
  size_t old = B_.size(), n = hierarchy_.size();
  B_.resize(n), H_.resize(n, RGB(0.0)), Hleaf_.resize(n, RGB(0.0));
  FleafSum_.resize(n, 0.0), spread_.resize(n, 0.0);
  enclosed_.resize(n, 0);
  raysClosed_.resize(n, -1);
  // New elements start with their parent's values (what a push would give them)
  for (size_t id = old; id < n; ++id) {
    uint32_t parent = hierarchy_[uint32_t(id)].parent;
    if (parent == kInvalidId) continue;
    B_[id] = B_[parent];
    Hleaf_[id] = Hleaf_[parent];
  }
}

Solver::Action Solver::decide(const Link &l, RefineReason &why) const {
  const Element &r = hierarchy_[l.receiver];
  const Element &s = hierarchy_[l.source];
  const double threshold = options_.eps * (emittedLuminance_ > 0.0 ? emittedLuminance_ : 1.0);
  // Area comparisons tolerate round-off, so that a scaled scene makes the same choices on ties
  constexpr double kTie = 1e-9;
  const bool canR = r.area > minArea_ * (1.0 + kTie) && r.depth < Hierarchy::kMaxDepth;
  const bool canS = s.area > minArea_ * (1.0 + kTie) && s.depth < Hierarchy::kMaxDepth;
  const double Bs = luminance(B_[l.source]);
  const bool sourceEmits = maxComponent(emission_[s.patch]) > 0.0;
  auto larger = [&](bool preferReceiver) {
    if (canR && (!canS || r.area >= s.area * (1.0 - kTie) ||
                 (preferReceiver && r.area * 16.0 >= s.area * (1.0 - kTie))))
      return Action::SplitReceiver;
    return canS ? Action::SplitSource : Action::Keep;
  };

  Action action = Action::Keep;
  if (options_.oracle == OracleKind::BFA) {
    double err = Bs * double(l.F) * r.area;
    if (err <= threshold) return Action::Keep;
    why = l.visibilitySpread > 0.0f
              ? RefineReason::Shadow
              : (sourceEmits ? RefineReason::NearLight : RefineReason::Gradient);
    action = larger(false);
  } else {
    const double rho = luminance(reflectance_[r.patch]);
    const double eK = rho * r.area * Bs * double(l.kernelSpread);
    const double eV = rho * r.area * Bs * double(l.visibilitySpread);
    const double eB = rho * r.area * double(l.F) * spread_[l.source];
    if (eK + eV + eB <= threshold) return Action::Keep;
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

size_t Solver::refinePass(bool initial) {
  Timer timer;
  std::vector<Link> kept;
  std::vector<Candidate> work;
  size_t splits = 0;
  // Plans of the subdivisions the current decisions need (planned in parallel), by element
  std::vector<Hierarchy::Subdivision> plans;
  std::vector<int32_t> planOf;
  auto split = [&](const Link &l, Action a, RefineReason why, std::vector<Candidate> &out) {
    uint32_t e = a == Action::SplitReceiver ? l.receiver : l.source;
    if (hierarchy_[e].isLeaf() && hierarchy_[e].reason == RefineReason::None)
      hierarchy_.setReason(e, why);
    int n = e < planOf.size() && planOf[e] >= 0
                ? hierarchy_.applySubdivision(e, std::move(plans[size_t(planOf[e])]))
                : hierarchy_.subdivide(e);
    if (n == 0) return false;
    uint32_t first = hierarchy_[e].firstChild;
    for (int i = 0; i < n; ++i) {
      uint32_t c = first + uint32_t(i);
      const bool clear = l.visibilitySpread == 0.0f;
      out.push_back(a == Action::SplitReceiver ? Candidate{c, l.source, clear}
                                               : Candidate{l.receiver, c, clear});
    }
    ++splits;
    return true;
  };
  auto markMinArea = [&](uint32_t r) {
    if (hierarchy_[r].isLeaf() && hierarchy_[r].reason == RefineReason::None)
      hierarchy_.setReason(r, RefineReason::MinArea);
  };
  // Decides `links` in order, as if one by one: kept links go to `kept`, split ones put their
  // children's candidates into `out`. The decisions (read-only) and the children's geometry are
  // computed in parallel first; subdivisions are then applied in order, so ids do not depend on
  // the thread count.
  auto resolve = [&](const std::vector<Link> &links, bool keepAll, std::vector<Candidate> &out) {
    const size_t n = links.size();
    std::vector<Action> actions(n, Action::Keep);
    std::vector<RefineReason> reasons(n, RefineReason::None);
    if (!keepAll)
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const auto &range) {
        for (size_t i = range.begin(); i != range.end(); ++i)
          actions[i] = decide(links[i], reasons[i]);
      });
    std::vector<uint32_t> toSplit;
    planOf.assign(hierarchy_.size(), -1);
    for (size_t i = 0; i < n; ++i) {
      if (actions[i] == Action::Keep) continue;
      uint32_t e = actions[i] == Action::SplitReceiver ? links[i].receiver : links[i].source;
      if (hierarchy_[e].isLeaf() && planOf[e] < 0) {
        planOf[e] = int32_t(toSplit.size());
        toSplit.push_back(e);
      }
    }
    plans.assign(toSplit.size(), Hierarchy::Subdivision{});
    tbb::parallel_for(tbb::blocked_range<size_t>(0, toSplit.size(), 16), [&](const auto &range) {
      for (size_t j = range.begin(); j != range.end(); ++j)
        plans[j] = hierarchy_.planSubdivision(toSplit[j]);
    });
    for (size_t i = 0; i < n; ++i) {
      const Link &l = links[i];
      if (actions[i] == Action::Keep) {
        if (reasons[i] == RefineReason::MinArea) markMinArea(l.receiver);
        kept.push_back(l);
      } else if (!split(l, actions[i], reasons[i], out)) {
        kept.push_back(l);
      }
    }
    planOf.clear();
    plans.clear();
    growArrays();
  };

  if (initial) {
    const auto &patches = scene_->patches;
    for (uint32_t r = 0; r < patches.size(); ++r)
      for (uint32_t s = 0; s < patches.size(); ++s)
        if (r != s && mayExchange(patches[r], patches[s])) work.push_back({r, s});
  } else {
    resolve(links_, false, work);
  }

  OracleParams params;
  params.visibilitySamples = options_.visibilitySamples;
  tbb::enumerable_thread_specific<OracleScratch> scratch;
  std::vector<LinkEstimate> estimates;
  Progress progress(initial ? "linking" : "refining", 0);
  while (!work.empty()) {
    // Estimate every candidate in parallel (results depend only on the ids)
    estimates.assign(work.size(), LinkEstimate{});
    tbb::parallel_for(tbb::blocked_range<size_t>(0, work.size(), 64), [&](const auto &range) {
      OracleScratch &s = scratch.local();
      for (size_t i = range.begin(); i != range.end(); ++i) {
        // The decision rule below, so the oracle can stop once a link is certain to be split
        const SplitTest test = [&](const LinkEstimate &e) {
          RefineReason why = RefineReason::None;
          return int(decide(makeLink(work[i], e), why));
        };
        estimates[i] =
            estimateLink(hierarchy_, *visibility_, work[i].receiver, work[i].source, params, s,
                         options_.inheritVisibility && work[i].parentUnoccluded, test);
      }
    });
    stats_.linkEstimates += work.size();

    // Decide in order, so element ids are assigned the same way on every run; the decisions
    // are those the oracle's split test made. Once cancelled, every estimated candidate is kept
    // as it is (an estimate stopped early too): a coarser but consistent set of links.
    const bool cancelled = options_.cancel && options_.cancel->load();
    if (cancelled) stats_.cancelled = true;
    std::vector<Candidate> next;
    std::vector<Link> estimated;
    estimated.reserve(work.size());
    for (size_t i = 0; i < work.size(); ++i)
      if (estimates[i].F > 0.0) estimated.push_back(makeLink(work[i], estimates[i]));
    resolve(estimated, cancelled, next);  // F = 0: nothing arrives, no link
    work.swap(next);
  }
  links_.swap(kept);
  buildLinkIndex();  // also leaves links_ without growth slack (kept until the next pass)
  Timer enclosure;
  classifyEnclosedLeaves();
  stats_.secondsEnclosure += enclosure.seconds();
  stats_.secondsLinking += timer.seconds();
  return splits;
}

void Solver::classifyEnclosedLeaves() {
  if (!options_.normalizeEnclosed) return;
  constexpr int kRays = 16;
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.size()), 64),
                    [&](const auto &range) {
                      std::vector<Vec3> origins;
                      for (uint32_t id = range.begin(); id != range.end(); ++id) {
                        if (!hierarchy_[id].isLeaf() || raysClosed_[id] != -1) continue;
                        const Patch &P = hierarchy_.patchOf(id);
                        hierarchy_.stratified(id, kRays, 0xe7c105edu, origins);
                        uint64_t h = hashIds(id, 0x9d1u);
                        int8_t closed = 1;
                        for (int k = 0; k < kRays && closed; ++k) {
                          // Cosine-weighted direction about the normal
                          double u = radicalInverse2(uint32_t(k), uint32_t(h)),
                                 v = sobol2(uint32_t(k), uint32_t(h >> 32));
                          double r = std::sqrt(u), phi = 2.0 * kPi * v;
                          Vec3 d = r * std::cos(phi) * P.tangent + r * std::sin(phi) * P.bitangent +
                                   std::sqrt(std::max(0.0, 1.0 - u)) * P.normal;
                          // Lift the origin off the plane so grazing rays cannot hit coplanar
                          // neighbours
                          Vec3 o = origins[size_t(k)] + 4.0 * visibility_->epsilon() * P.normal;
                          RayHit hit = visibility_->intersect(o, d, 0.0);
                          if (!hit.hit) {
                            // A ray may slip through the seam between two patches: an opening must
                            // be seen twice
                            Vec3 d2 = glm::normalize(d) + 1e-3 * (P.tangent - 0.5 * P.bitangent);
                            hit = visibility_->intersect(o, d2, 0.0);
                          }
                          if (!hit.hit || !hit.frontFace) closed = 0;
                        }
                        raysClosed_[id] = closed;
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
    if (e.isLeaf()) open[id] = raysClosed_[id] == 0;
    if (open[id] && e.parent != kInvalidId) open[e.parent] = 1;
  }
  for (uint32_t id = 0; id < n; ++id) {
    if (!hierarchy_[id].isLeaf()) continue;
    uint32_t a = id;
    for (int k = 0; k < kPool && hierarchy_[a].parent != kInvalidId; ++k) a = hierarchy_[a].parent;
    enclosed_[id] = open[a] ? 0 : 1;
  }
}

void Solver::buildLinkIndex() {
  // Counting sort by receiver (stable: each receiver's links keep their order)
  const size_t n = hierarchy_.size();
  linkOffset_.assign(n + 1, 0);
  for (const Link &l : links_) ++linkOffset_[l.receiver + 1];
  for (size_t i = 0; i < n; ++i) linkOffset_[i + 1] += linkOffset_[i];
  std::vector<Link> sorted(links_.size());
  std::vector<uint32_t> next(linkOffset_.begin(), linkOffset_.end() - 1);
  for (const Link &l : links_) sorted[next[l.receiver]++] = l;
  links_.swap(sorted);
}

void Solver::gatherPushPull() {
  // What each element gathers, with its linear part (needed only on the way down: transient)
  std::vector<PushedLight> gathered(hierarchy_.size());
  std::vector<Moment<RGB>> moment;
  firstMoments(hierarchy_, B_, moment);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.size()), 256),
                    [&](const auto &range) {
                      for (uint32_t id = range.begin(); id != range.end(); ++id) {
                        PushedLight g;
                        for (uint32_t k = linkOffset_[id]; k < linkOffset_[id + 1]; ++k) {
                          const Link &l = links_[k];
                          g.add(l, l.sourceValue(B_[l.source], moment[l.source]));
                        }
                        H_[id] = g.H;
                        gathered[id] = g;
                      }
                    });
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(hierarchy_.patchCount()), 16),
                    [&](const auto &range) {
                      for (uint32_t p = range.begin(); p != range.end(); ++p) {
                        double bmin, bmax;
                        pushPullElement(p, PushedLight{}, gathered, bmin, bmax);
                      }
                    });
}

RGB Solver::pushPullElement(uint32_t id, const PushedLight &down,
                            const std::vector<PushedLight> &gathered, double &bmin, double &bmax) {
  const Element &e = hierarchy_[id];
  PushedLight total = down;
  total += gathered[id];
  RGB Htot = total.H;
  double Ftot = total.F;
  if (e.isLeaf()) {
    if (enclosed_[id] == 1 && Ftot > 0.5 && Ftot < 2.0) {
      Htot /= Ftot;
      Ftot = 1.0;
    }
    Hleaf_[id] = Htot;
    FleafSum_[id] = Ftot;
    B_[id] = emission_[e.patch] + reflectance_[e.patch] * Htot;
    bmin = bmax = luminance(B_[id]);
    spread_[id] = 0.0;
    return B_[id];
  }
  RGB acc(0.0);
  bmin = 1e300, bmax = -1e300;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    double cmin, cmax;
    acc += hierarchy_[c].area * pushPullElement(c, total.shifted(hierarchy_.centroidOffset(id, c)),
                                                gathered, cmin, cmax);
    bmin = std::min(bmin, cmin), bmax = std::max(bmax, cmax);
  }
  B_[id] = acc / e.area;
  spread_[id] = bmax - bmin;
  return B_[id];
}

// Recomputes interior radiosities as area averages of the leaves below `id` (after leaves moved).
void Solver::pullUp(uint32_t id) {
  const Element &e = hierarchy_[id];
  if (e.isLeaf()) return;
  RGB acc(0.0);
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) {
    pullUp(c);
    acc += hierarchy_[c].area * B_[c];
  }
  B_[id] = acc / e.area;
}

void Solver::iterate() {
  Timer timer;
  const size_t n = hierarchy_.size();
  std::vector<RGB> Bprev(B_.begin(), B_.end());
  auto totalPower = [&]() {
    RGB p(0.0);
    for (uint32_t r = 0; r < hierarchy_.patchCount(); ++r) p += hierarchy_[r].area * B_[r];
    return p;
  };
  RGB prevPower = totalPower();
  RGB prevDelta(0.0), prevLambda(-1.0);
  int stable = 0;
  stats_.converged = false;
  for (int it = 0; it < options_.maxIterations; ++it) {
    if (options_.cancel && options_.cancel->load()) {
      stats_.cancelled = true;
      break;
    }
    gatherPushPull();
    ++stats_.iterations;
    RGB power = totalPower();
    RGB delta = power - prevPower;
    RGB lambda(0.0), remaining(0.0);
    bool converged = true;
    for (int c = 0; c < 3; ++c) {
      double l = std::abs(prevDelta[c]) > 0.0 ? delta[c] / prevDelta[c] : 0.0;
      lambda[c] = l;
      double rem = (l >= 0.0 && l < 0.999999) ? delta[c] * l / (1.0 - l) : delta[c] * 1e6;
      if (it == 0) rem = delta[c];
      remaining[c] = rem;
      if (std::abs(rem) > options_.tolerance * std::abs(power[c]) && std::abs(delta[c]) > 0.0)
        converged = false;
    }
    energy_.unconverged = remaining;
    if (converged && it > 0) {
      stats_.converged = true;
      break;
    }
    // Geometric extrapolation once the decay rate has settled (exact for a uniform mode)
    bool settled = it >= 2;
    for (int c = 0; c < 3; ++c)
      if (!(lambda[c] > 0.5 && lambda[c] < 1.0 &&
            std::abs(lambda[c] - prevLambda[c]) < 1e-3 * lambda[c]))
        if (std::abs(delta[c]) > 1e-12 * std::abs(power[c])) settled = false;
    if (settled)
      ++stable;
    else
      stable = 0;
    if (stable >= 2) {
      for (uint32_t id = 0; id < n; ++id) {
        if (!hierarchy_[id].isLeaf()) continue;
        RGB d = B_[id] - Bprev[id];
        for (int c = 0; c < 3; ++c)
          if (lambda[c] > 0.5 && lambda[c] < 1.0) B_[id][c] += d[c] * lambda[c] / (1.0 - lambda[c]);
      }
      for (uint32_t p = 0; p < hierarchy_.patchCount(); ++p) pullUp(p);
      stable = 0;
      prevDelta = RGB(0.0);
      prevLambda = RGB(-1.0);
      prevPower = totalPower();
      std::copy(B_.begin(), B_.end(), Bprev.begin());
      continue;
    }
    prevDelta = delta;
    prevLambda = lambda;
    prevPower = power;
    std::copy(B_.begin(), B_.end(), Bprev.begin());
  }
  stats_.secondsSolving += timer.seconds();
}

void Solver::computeEnergy() {
  // The fraction of each leaf's outgoing light that the links carry to a receiver (source side):
  // a link l = (r <- s) carries A_r F_l w_l(j) A_j / A_s B_j from leaf j below s, so the fraction
  // is the sum over the links of j and its ancestors of (A_r F_l / A_s) w_l(j), linear over s
  // like the receiver side's delivery and pushed down the same way (parents have smaller ids).
  // The links are refined by what their receivers need, so this is accurate even for sources
  // that are never refined as receivers (a black emitter), unlike the leaf's own gathering sum.
  const uint32_t n = uint32_t(hierarchy_.size());
  std::vector<double> carried(n, 0.0);
  std::vector<Vec2> gradient(n, Vec2(0.0));
  for (const Link &l : links_) {
    const double c = hierarchy_[l.receiver].area * double(l.F) / hierarchy_[l.source].area;
    carried[l.source] += c;
    gradient[l.source] += c * Vec2(l.sourceSlopeX, l.sourceSlopeY);
  }
  for (uint32_t id = 0; id < n; ++id) {
    const uint32_t p = hierarchy_[id].parent;
    if (p == kInvalidId) continue;
    carried[id] += carried[p] + glm::dot(gradient[p], hierarchy_.centroidOffset(p, id));
    gradient[id] += gradient[p];
  }

  EnergyBalance e;
  e.unconverged = energy_.unconverged;
  for (uint32_t id = 0; id < n; ++id) {
    const Element &el = hierarchy_[id];
    if (!el.isLeaf()) continue;
    RGB E = emission_[el.patch], rho = reflectance_[el.patch];
    e.emitted += el.area * E;
    e.absorbed += el.area * (RGB(1.0) - rho) * Hleaf_[id];
    // Nothing escapes from an enclosed leaf (its whole hemisphere is covered by front faces)
    if (enclosed_[id] != 1) e.escaped += el.area * B_[id] * (1.0 - carried[id]);
  }
  e.escaped = glm::max(e.escaped, RGB(0.0));
  energy_ = e;
}

void Solver::solve() {
  Timer total;
  uint64_t rays0 = visibility_->raysCast();
  refinePass(true);
  stats_.refinePasses = 1;
  iterate();
  for (int pass = 1; pass < options_.maxRefinePasses; ++pass) {
    if (stats_.cancelled) break;
    size_t splits = refinePass(false);
    ++stats_.refinePasses;
    if (splits == 0) break;
    iterate();
  }
  // Leaves created by the last pass need a consistent gather
  if (!stats_.cancelled) iterate();
  computeEnergy();
  stats_.rays = visibility_->raysCast() - rays0;
  stats_.secondsTotal = total.seconds();
}

void Solver::iterateOnly() {
  Timer total;
  uint64_t rays0 = visibility_->raysCast();
  stats_.cancelled = false;
  iterate();
  computeEnergy();
  stats_.rays = visibility_->raysCast() - rays0;
  stats_.secondsTotal = total.seconds();
}

void Solver::setMaterialEmission(uint32_t material, const RGB &radiance) {
  for (uint32_t p = 0; p < scene_->patches.size(); ++p)
    if (scene_->patches[p].material == material) emission_[p] = kPi * radiance;
  emittedLuminance_ = 0.0;
  for (uint32_t p = 0; p < scene_->patches.size(); ++p)
    emittedLuminance_ += scene_->patches[p].area * luminance(emission_[p]);
}

double Solver::gatherScale(uint32_t id) const {
  if (enclosed_[id] != 1) return 1.0;
  double f = 0.0;
  for (uint32_t a = id; a != kInvalidId; a = hierarchy_[a].parent) {
    const Vec2 d = hierarchy_.centroidOffset(a, id);
    for (uint32_t k = linkOffset_[a]; k < linkOffset_[a + 1]; ++k)
      f += double(links_[k].F) * links_[k].factorAt(d);
  }
  return (f > 0.5 && f < 2.0) ? 1.0 / f : 1.0;
}

size_t Solver::memoryBytes() const {
  size_t perElement = 3 * sizeof(RGB) + 2 * sizeof(double) + sizeof(uint32_t) + 2 * sizeof(int8_t);
  return hierarchy_.memoryBytes() + links_.capacity() * sizeof(Link) +
         hierarchy_.size() * perElement;
}

}  // namespace hrad
