// The hierarchical radiosity solver: oracle-driven linking and push-pull gathering.
//
// Solves B = E + rho H, H = sum over links of F B_source, on the element hierarchy:
//   1. Link every pair of root patches that may exchange light, except where a patch gathers
//      from a far group of patches along one cluster link (cluster_links.h); refine each
//      candidate link with the oracle (oracle.h): keep it, or split the receiver or the source
//      and recurse (refine.cpp).
//   2. Iterate on the links (gather.cpp: gather along all links, push the gathered irradiance
//      down to the leaves, set leaf radiosity B = E + rho H, pull area-weighted averages up,
//      with geometric extrapolation once the decay rate is stable; or shooting, shooting.h)
//      until the estimated remaining change of total power, and of the light moved between
//      leaves, is below `tolerance`.
//   3. Re-weigh every link's error with the new radiosities and refine again; repeat 2-3 until no
//      link is split. Then the energy report (energy.cpp).
// Results depend only on the scene and the options: sample positions are seeded by element ids,
// parallel loops write disjoint slots, and sums are taken in a fixed order, so any thread count
// gives bit-identical output.
//
// Knobs are dimensionless: eps is relative to the scene's emitted power, minArea to its total
// area, so a scaled scene gives the same mesh and the same irradiance.
//
// Where each stage lives: solver.cpp (this class, the driver), refine.cpp (link refinement),
// cluster_links.cpp (links from groups of patches), gather.cpp (Jacobi push-pull), energy.cpp
// (enclosures and the energy report).
#pragma once

#include "core/error.h"
#include "hierarchy/hierarchy.h"
#include "radiosity/cluster_links.h"
#include "radiosity/direct.h"
#include "radiosity/importance.h"
#include "radiosity/link.h"
#include "radiosity/oracle.h"
#include "visibility/visibility.h"

#include <atomic>
#include <memory>
#include <optional>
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
  // Stop iterating when the estimated remaining relative change of total power, and of the light
  // moved between leaves (sum A |dB|), is below this.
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
  // Cluster links may also land on groups of patches whose every normal faces the source (a
  // field to first order in the receiving point, shared out to the members), and the far
  // field's error, not only the transfer, decides a clear link (docs/algorithms.md, clusters).
  // Fewer links and less memory, for a slower gather: off by default
  bool clusterGroups = false;
  // Shadow rays of the direct light of luminaires, sun and sky at each sample point of an
  // element (direct.h); the points are 8 to 64 per element, more on larger ones.
  DirectSampling direct;
  int maxRefinePasses = 6;
  int maxIterations = 100000;
  // Set to true from another thread (or a signal handler) to stop within a second: iterations
  // stop at the next one (stats.cancelled, every array consistent with the links); a refinement
  // pass keeps the links estimated so far when it is set between two rounds of estimates, and
  // throws Interrupted when it is set during one (refine.h).
  std::atomic<bool> *cancel = nullptr;
};

struct EnergyBalance {
  // sum E A, W, plus the luminaires' power and the daylight arriving directly on the surfaces
  // (the sun's and the sky's light that enters the model, direct.h)
  RGB emitted{0.0};
  RGB absorbed{0.0};  // sum (1 - rho) H A over leaves
  // The part of `absorbed` on the black backs the loader gives one-sided emitters
  // (Material::emitterBack): sum H A over their leaves. Derived from the leaves (solution files
  // do not store it).
  RGB absorbedBack{0.0};
  // Light leaving through openings or onto back faces: sum over leaves that are not enclosed of
  // B A (1 - the fraction of their light the links carry to receivers), plus the luminaires'
  // light that meets no front face
  RGB escaped{0.0};
  RGB unconverged{0.0};  // estimated power still to be added by further iterations
};

// Where the links create or lose light (Solver::balanceCause): a leaf's links deliver
// sum over receivers A_i F_ij / A_j of what it sends (with the enclosure scales), which should be
// 1 where it is enclosed and at most 1 elsewhere (the rest escapes or falls on back faces).
struct BalanceCause {
  double created = 0.0;  // W (luminance): sum over leaves of B A (delivered - 1) where above 1
  double lost = 0.0;     // W: sum over enclosed leaves of B A (1 - delivered) where below 1
  uint32_t createdPatch = kInvalidId;  // the patch whose leaves create the most, or kInvalidId
  double createdByPatch = 0.0;         // W
  uint32_t lostPatch = kInvalidId;     // the patch whose enclosed leaves lose the most
  double lostByPatch = 0.0;            // W
  // Of what createdPatch's leaves send, the part (W) carried by cluster links whose two visible
  // fractions differ by more than kMixedVisibility: links from a group that holds the patch and
  // surfaces it hides (a lamp's black back hides the ceiling just above it), which see the
  // patch's light otherwise than their form-factor sums do, so that the send scales, found from
  // the form factors, do not balance that light
  double createdMixed = 0.0;
  static constexpr float kMixedVisibility = 0.05f;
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

// One light group's solution on the solver's links (radiosity/light_groups.h): the radiosity and
// irradiance its emission and its direct light alone give, at weight 1.
struct GroupSolution {
  std::string name;  // Scene::lightGroups' name
  // The group is the one material of that name (a group of its own, or a JSON group named after
  // its one material): `hrad relight --emission NAME=R,G,B` sets its radiance, where it weighs
  // the channels of a group of several materials
  bool material = false;
  std::vector<RGB> emission;     // per patch: E = pi L_e of the group's patches, 0 elsewhere
  std::vector<RGB> B, H, Hleaf;  // per element, as SolverState's
  // Its luminaires (indices into Scene::luminaires), and whether it holds the sun and the sky
  // (with the ground)
  std::vector<uint32_t> luminaires;
  bool sun = false, sky = false;
  // Per element, its direct light (as SolverState's Hdirect, HdirectDaylight); empty when the
  // scene has no luminaire, sun or sky
  std::vector<RGB> Hdirect, HdirectDaylight;
  // The luminaires' power and the daylight arriving on the surfaces (as EnergyBalance::emitted
  // counts them): what SolverState::directLuminance is the luminance of
  RGB directPower{0.0};
  EnergyBalance energy;
  // The weight of the group in the state's own arrays: 1 after a solve, the mix's weight after
  // combineLightGroups (so that relighting a relit file scales its current light)
  RGB weight{1.0};
};

// The solver's persistent state: all that a solve computes besides the element hierarchy, and
// all that a saved solution holds with it (solution_file.h). Per-element arrays are indexed by
// element id, per-patch arrays by patch.
struct SolverState {
  std::vector<Link> links;  // sorted by receiver
  std::vector<uint32_t>
      linkOffset;  // per element + 1: links of id are [offset[id], offset[id + 1])
  std::vector<ClusterLink> clusterLinks;  // sorted by receiver node (cluster_links.h)
  std::vector<RGB> B;                     // radiosity (interior: area average of the leaves)
  std::vector<RGB> H;                     // irradiance gathered by the element's own links
  std::vector<RGB> Hleaf;  // leaves: total irradiance (own links and ancestors', and direct)
  // Direct irradiance from luminaires, sun and sky (DirectLight::element), and its daylight
  // part; directDone: 2 once computed for the leaf from its own samples (1: from those the
  // refinement decided on)
  std::vector<RGB> Hdirect, HdirectDaylight;
  std::vector<uint8_t> directDone;
  // The number of points of each element's last direct estimate (DirectLight::element), so that
  // the light groups' direct light is drawn from the same points and rays (0: none yet)
  std::vector<uint16_t> directPointCount;
  std::vector<double> FleafSum;  // leaves: form-factor sum (own links and ancestors')
  std::vector<double> spread;    // radiosity spread (luminance) over the leaves below
  std::vector<int8_t> enclosed;  // leaves: 1 if enclosed by front faces (normalised)
  // Leaves: the balanced enclosure normalisation (Solver::balanceEnclosures): an enclosed leaf's
  // gathered light is multiplied by receiveScale, the light it sends by sendScale; 1 elsewhere.
  // Derived from the links and `enclosed` (not kept in solution files).
  std::vector<double> receiveScale, sendScale;
  std::vector<RGB> emission, reflectance;  // per patch: E = pi L_e, and rho clamped to [0, 1]
  // Scenes with textured materials (scene/texturing.h), per element: the mean over its own
  // footprint in the texture of reflectance times coverage, and of coverage (the opaque
  // fraction; holes reflect nothing). Untextured patches' elements hold the patch's values; a
  // textured patch's `reflectance` is its root's mean. Empty when no material is textured.
  // Derived from the scene (not kept in solution files).
  std::vector<RGB> elementReflectance;
  std::vector<double> elementCoverage;
  RGB reflectanceOf(uint32_t id, uint32_t patch) const {
    return elementReflectance.empty() ? reflectance[patch] : elementReflectance[id];
  }
  double coverageOf(uint32_t id) const {
    return elementCoverage.empty() ? 1.0 : elementCoverage[id];
  }
  double emittedLuminance = 0.0;  // luminance of the emitted power, W
  // Its part from the luminaires and the daylight (as estimated at the root patches)
  double directLuminance = 0.0;
  double minArea = 0.0;  // smallest element area, scene units^2
  EnergyBalance energy;
  SolveStats stats;
  // The views refinement weighed the links' errors for (Solver::setViewImportance; kept in
  // solution files), each as resolved: name, eye, target, up, field of view and image size.
  // Empty: a view-independent solve.
  std::vector<Camera> views;
  // Per element: the views' importance density (importance.h), as of the last refinement pass.
  // Empty when `views` is (not kept in solution files).
  std::vector<float> importance;
  // The light groups' solutions on these links (solveLightGroups, light_groups.h); empty when
  // not solved for, and cleared by a solve (whose links they no longer match)
  std::vector<GroupSolution> groups;
};

// Per element, what refinement reads of the enclosure normalisation (RefinementPass::decide): the
// area share of its leaves that are enclosed and their mean irradiance (luminance), as of the
// last gather (Solver::normalizationWeights); and per leaf whether its own enclosure rays all hit
// front faces (1), not (0), or were not cast yet (-1).
struct EnclosureWeights {
  std::vector<float> share, H;
  std::vector<int8_t> raysClosed;
};

// Grows the per-element arrays to the hierarchy's size; new elements start with their parent's
// values (what a push would give them).
// With textures (a textured scene): the new elements' footprint means too.
void growElementArrays(const Hierarchy &h, SolverState &state, EnclosureWeights &enclosure,
                       const SurfaceTextures *textures = nullptr);

class Solver;

// How a solve iterates on the links of each refinement pass: the Jacobi gather
// (JacobiIteration) or shooting (ShootingSolver). Solver::solve() links, calls start(), then
// refined() after each later pass that split links, and finish() after the last pass, before the
// energy report.
class IterationMethod {
 public:
  virtual ~IterationMethod() = default;
  virtual void start(Solver &solver) = 0;
  virtual void refined(Solver &solver) = 0;
  virtual void finish(Solver &solver) = 0;
};

// Jacobi iterations of gather and push-pull until converged (Solver::iterate()), after every pass,
// and once more after the last so that leaves made by it are consistent.
class JacobiIteration : public IterationMethod {
 public:
  void start(Solver &solver) override;
  void refined(Solver &solver) override;
  void finish(Solver &solver) override;
};

class Solver {
 public:
  Solver(const Scene &scene, const SolverOptions &options);
  // A solver over a saved state: `elements` and `regions` replace the hierarchy's
  // (Hierarchy::restore), `state` the arrays; the cluster tree is rebuilt from the scene.
  Solver(const Scene &scene, const SolverOptions &options, std::vector<Element> elements,
         std::vector<mesh::Region> regions, SolverState state);
  ~Solver();
  // The cluster links and the visibility point into the solver's own hierarchy and scene
  Solver(const Solver &) = delete;
  Solver &operator=(const Solver &) = delete;

  // Links, refines and iterates with the Jacobi gather, or with `method`. Throws Interrupted
  // when cancelled in the middle of linking (SolverOptions::cancel): the solver is then only to
  // be destroyed.
  void solve();
  void solve(IterationMethod &method);

  // Refines for the views of `v` instead of for every surface (before solve()): each link's
  // error is weighed by its receiver's importance density (importance.h), so what the views see,
  // directly or by reflection, is refined to eps and the rest stays coarse. The views are
  // recorded in state().views.
  void setViewImportance(ViewImportance v);

  // Re-solves with the current links and mesh (no refinement): for new emissions (relighting).
  void iterateOnly();
  // Sets the emitted radiance of every patch made of `material` (W sr^-1 m^-2).
  void setMaterialEmission(uint32_t material, const RGB &radiance);
  // The factors a leaf's gathered irradiance and its sent radiosity are multiplied by (the
  // balanced normalisation of enclosed leaves, see normalizeEnclosed and balanceEnclosures; else
  // 1). Part of the operator the iterative solver applies.
  double gatherScale(uint32_t id) const { return state_.receiveScale[id]; }
  double sendScale(uint32_t id) const { return state_.sendScale[id]; }

  // The steps the iteration methods are made of (gather.cpp, energy.cpp):
  // one Jacobi step: gather along every link, push down to the leaves (B = E + rho H there),
  // pull area averages up;
  void gatherPushPull();
  // Jacobi steps until the estimated remaining change of total power and of the light moved
  // (PowerHistory in gather.cpp) is below the tolerance
  // (or cancelled), with geometric extrapolation once the decay rate has settled;
  // `extrapolate` false: without the geometric extrapolation (slower; for solves that must end
  // on the fixed point whatever its modes, e.g. the light groups of luminaires, sun and sky)
  void iterate(bool extrapolate = true);
  // interior radiosities as area averages of the leaves below root patch `id` (after the leaves
  // moved);
  void pullUp(uint32_t id);
  // the energy report from the current arrays (energy() keeps its `unconverged`).
  void computeEnergy();
  // EnergyBalance::absorbedBack from the current arrays
  RGB backAbsorption() const;
  // The error of a solve whose light grows without bound (`symptom` says how it showed), with
  // the causes that fit. iterate() throws it once the power is not finite, or after
  // kDivergingSweeps sweeps in a row that each added more light than the one before.
  Error divergenceError(const std::string &symptom) const;
  static constexpr int kDivergingSweeps = 30;

  const Scene &scene() const { return *scene_; }
  const Hierarchy &hierarchy() const { return hierarchy_; }
  const Visibility &visibility() const { return *visibility_; }
  // Luminaires, sun and sky (empty() when the scene has none)
  const DirectLight &directLight() const { return *direct_; }
  // The weights of the luminaires', the sun's and the sky's light (DirectLight::setWeights): in
  // every direct estimate from now on, and in what the renderer reads of them
  void setSourceWeights(SourceWeights w) { direct_->setWeights(std::move(w)); }
  // The direct light of every leaf (state().Hdirect, HdirectDaylight) again with the current
  // weights, from the points and rays of its last estimate (SolverState::directPointCount), so
  // that a weight w gives w times the light. Throws hrad::Error if a leaf has no estimate yet.
  void recomputeDirect();
  const SolverOptions &options() const { return options_; }
  const SolverState &state() const { return state_; }
  // For the iteration methods: they move light on the links (B, Hleaf, energy, stats)
  SolverState &state() { return state_; }
  const std::vector<Link> &links() const { return state_.links; }
  // The hierarchy over the root patches and the links between its nodes (cluster_links.h).
  const ClusterTree &clusters() const { return clusterLinks_.tree(); }
  const ClusterLinks &clusterLinkData() const { return clusterLinks_; }
  const std::vector<ClusterLink> &clusterLinks() const { return state_.clusterLinks; }
  // The number of cluster links that reach root patch `patch` (they land on its root element):
  // its own and those of the groups of patches that hold it (ClusterLinks::linksReaching)
  uint32_t clusterLinkCount(uint32_t patch) const { return clusterLinks_.countReaching(patch); }
  // The cluster links as links between root patches (one per pair of patches, F the far-field
  // factor, no slopes): the same transfer, for the exact solve (shooting finds each shooting
  // patch's share as it shoots, sourcePatchFactor in cluster.h).
  std::vector<Link> expandClusterLinks() const { return clusterLinks_.expand(state_.clusterLinks); }
  // Links gathered by element id: links()[linkBegin(id) .. linkEnd(id)).
  uint32_t linkBegin(uint32_t id) const { return state_.linkOffset[id]; }
  uint32_t linkEnd(uint32_t id) const { return state_.linkOffset[id + 1]; }

  // Radiosity of an element (area average over its leaves), including emission, W/m^2.
  const RGB &radiosity(uint32_t id) const { return state_.B[id]; }
  // Total irradiance arriving at a leaf (its own links and its ancestors'), W/m^2.
  const RGB &irradiance(uint32_t id) const { return state_.Hleaf[id]; }
  // Sum of the form factors a leaf gathers on (its own links and its ancestors'): the fraction
  // of the light leaving the leaf that reaches other surfaces, by reciprocity.
  double formFactorSum(uint32_t id) const { return state_.FleafSum[id]; }
  // True if the leaf's hemisphere is closed by front faces (see normalizeEnclosed).
  bool enclosed(uint32_t id) const { return state_.enclosed[id] == 1; }
  RGB emission(uint32_t id) const { return state_.emission[hierarchy_[id].patch]; }
  RGB reflectance(uint32_t id) const { return state_.reflectanceOf(id, hierarchy_[id].patch); }
  // The opaque fraction of an element (1 but on cut-outs)
  double coverage(uint32_t id) const { return state_.coverageOf(id); }
  // The scene's textures, or null when no material is textured
  const SurfaceTextures *textures() const {
    return visibility_->textures().empty() ? nullptr : &visibility_->textures();
  }
  // The reflectance the error oracle weighs the element's errors by: its luminance, but no less
  // than kMinErrorReflectance, so that the irradiance of black and dark surfaces (the exported
  // irradiance, the absorbed power) is as accurate as that of a dark grey one instead of
  // resting on one coarse link (a black floor under a small lamp: mean irradiance 83% low).
  static constexpr double kMinErrorReflectance = 0.1;
  double errorReflectance(uint32_t id) const;
  // Radiosity spread (max - min luminance) over the element's leaves.
  double radiositySpread(uint32_t id) const { return state_.spread[id]; }
  // The error threshold of one link, in watts (luminance): eps times the emitted power (times 1
  // W when nothing emits)
  double linkThreshold() const;
  // Comparisons of areas and distances tolerate this relative round-off, so that a scaled scene
  // makes the same choices on ties (common in synthetic scenes and regular grids of patches)
  static constexpr double kTie = 1e-9;

  const EnergyBalance &energy() const { return state_.energy; }
  // What the links deliver against what the leaves send, for a balance warning that names where
  // the light is made or lost (one pass over the links)
  BalanceCause balanceCause() const;
  const SolveStats &stats() const { return state_.stats; }
  size_t memoryBytes() const;

 private:
  // The direct light of luminaires, sun and sky: refines the patches where it varies (before
  // the first linking, direct_solve.cpp), and computes it on leaves made since
  void refineDirect();
  void updateDirect();
  int directPoints(uint32_t id, double threshold) const;
  // state_.importance from the view samples and the current links (setViewImportance)
  void updateImportance();
  // One refinement pass: the initial one links root pairs; later ones re-weigh existing links.
  // Returns the number of links split.
  size_t refinePass(bool initial);
  // Fills enclosure_.share and enclosure_.H from the leaves' current irradiance and enclosure.
  void normalizationWeights();
  // Casts the enclosure rays of leaves not tested yet and sets state_.enclosed of every leaf.
  void classifyEnclosedLeaves();
  // Sets state_.receiveScale and state_.sendScale of the enclosed leaves so that each gathers
  // a form-factor sum of 1 and what each sends reaches the receivers whole (docs/algorithms.md,
  // enclosure normalisation).
  void balanceEnclosures();
  // Per element (leaves meaningful): the form-factor sum a leaf gathers, each source weighted
  // by the mean of `send` over it (per leaf), with each link's geometric visibility
  // `clusters` (per root patch): the cluster links' part, found here if null or empty (and
  // kept there if empty), else taken as given
  std::vector<double> gatheredFractions(const std::vector<double> &send,
                                        std::vector<double> *clusters = nullptr);
  // Per element (leaves meaningful): the fraction of a leaf's light that the links deliver to
  // receivers, each receiver leaf's share weighted by `receive` (per leaf; null: 1)
  // (`geometric`: the cluster links with their geometric visibility, as gatheredFractions;
  // `clusters` as there)
  std::vector<double> deliveredFractions(const std::vector<double> *receive, bool geometric = false,
                                         std::vector<double> *clusters = nullptr) const;
  // Per element, the mean over its leaves of the share of what arrives that each keeps:
  // `receive` (if given) times its received share (cut-outs, thin glass); empty where every
  // leaf keeps all (no `receive`, no cut-outs, no glass)
  std::vector<double> receivedMeans(const std::vector<double> *receive) const;
  // The share of what arrives at a leaf that it takes (the rest passes on to surfaces behind
  // it, on links of their own): its opaque fraction (cut-outs), times 1 - passThrough on thin
  // glass (Visibility::passThrough); 1 elsewhere
  double receivedShare(uint32_t id) const {
    const double c = state_.coverageOf(id);
    return visibility_->hasGlass() ? c * (1.0 - visibility_->passThrough(hierarchy_[id].patch)) : c;
  }
  // The radiosity the links carry: B times sendScale on the leaves, area averages above
  void sentRadiosity(std::vector<RGB> &out) const;
  RGB pushPullElement(uint32_t id, const PushedLight &down,
                      const std::vector<PushedLight> &gathered, double &bmin, double &bmax);

  const Scene *scene_;
  SolverOptions options_;
  Hierarchy hierarchy_;
  std::unique_ptr<Visibility> visibility_;
  std::unique_ptr<DirectLight> direct_;
  double totalArea_ = 0.0;  // of the scene's patches
  SolverState state_;
  ClusterLinks clusterLinks_;
  EnclosureWeights enclosure_;
  // The primary rays of the views refined for, and whether refinement weighs by importance
  std::vector<ImportanceSample> importanceSamples_;
  bool viewDependent_ = false;
  bool sendScaled_ = false;     // some leaf's sendScale is not 1
  bool receiveScaled_ = false;  // some leaf is enclosed
  // balanceEnclosures() stops when every enclosed leaf delivers its light within this of whole,
  // or after this many sweeps
  static constexpr double kBalanceTolerance = 1e-9;
  static constexpr int kBalanceSweeps = 100;
};

OracleKind parseOracle(const std::string &name);

}  // namespace hrad
