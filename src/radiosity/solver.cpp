// The solver's element arrays and its driver: refinement passes alternating with an iteration
// method (solve()), relighting (iterateOnly()), and the solver's accessors.
#include "radiosity/solver.h"

#include "radiosity/light_groups.h"

#include "core/error.h"
#include "core/stats.h"
#include "radiosity/refine.h"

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
  if (!(options_.eps > 0.0 && std::isfinite(options_.eps)))
    throw Error("the link error threshold eps must be positive and finite, got " +
                std::to_string(options_.eps));
  if (!(options_.minArea > 0.0 && options_.minArea < 1.0))
    throw Error("the smallest element area must be in (0, 1) of the total area, got " +
                std::to_string(options_.minArea));
  if (options_.visibilitySamples < 1 || options_.visibilitySamples > 256)
    throw Error("visibility samples must be in 1..256, got " +
                std::to_string(options_.visibilitySamples));
  visibility_ = std::make_unique<Visibility>(scene);
  direct_ = std::make_unique<DirectLight>(scene, *visibility_);
  if (options_.direct.skyRays < 0 || options_.direct.skyRays > 65536 ||
      options_.direct.sunRays < 0 || options_.direct.sunRays > 65536)
    throw Error("sky and sun rays must be in 0..65536, got " +
                std::to_string(options_.direct.skyRays) + " and " +
                std::to_string(options_.direct.sunRays));
  for (const Patch &p : scene.patches) {
    const Material &m = scene.materials[p.material];
    state_.emission.push_back(m.emittedRadiosity());
    state_.reflectance.push_back(glm::clamp(m.reflectance, RGB(0.0), RGB(1.0)));
  }
  state_.directLuminance = luminance(direct_->luminairePower());
  state_.emittedLuminance = luminance(scene.emittedPower()) + state_.directLuminance;
  totalArea_ = scene.totalArea();
  state_.minArea = options_.minArea * totalArea_;
  clusterLinks_ = ClusterLinks(scene, hierarchy_, options_.clusterGroups);
  growElementArrays(hierarchy_, state_, enclosure_, textures());
  for (uint32_t id = 0; id < hierarchy_.size(); ++id) state_.B[id] = emission(id);
}

Solver::Solver(const Scene &scene, const SolverOptions &options, std::vector<Element> elements,
               std::vector<mesh::Region> regions, SolverState state)
    : Solver(scene, options) {
  hierarchy_.restore(std::move(elements), std::move(regions));
  state_ = std::move(state);
  // The luminaires', sun's and sky's light at the weights of the mix the state holds
  if (!direct_->empty())
    direct_->setWeights(groupSourceWeights(state_.groups, scene.luminaires.size()));
  clusterLinks_.index(state_.clusterLinks);
  // Re-tested if the solution is refined further
  enclosure_ = EnclosureWeights{};
  growElementArrays(hierarchy_, state_, enclosure_, textures());
  balanceEnclosures();
  state_.energy.absorbedBack = backAbsorption();
}

Solver::~Solver() = default;

double Solver::errorReflectance(uint32_t id) const {
  return std::max(luminance(state_.reflectance[hierarchy_[id].patch]), kMinErrorReflectance);
}

double Solver::linkThreshold() const {
  return options_.eps * (state_.emittedLuminance > 0.0 ? state_.emittedLuminance : 1.0);
}

void Solver::setViewImportance(ViewImportance v) {
  state_.views = std::move(v.views);
  importanceSamples_ = std::move(v.samples);
  viewDependent_ = true;
}

void Solver::updateImportance() {
  std::vector<double> rho(state_.reflectance.size());
  for (size_t p = 0; p < rho.size(); ++p) rho[p] = luminance(state_.reflectance[p]);
  state_.importance = importanceDensity(hierarchy_, state_.links, rho, importanceSamples_);
  clusterLinks_.setImportance(state_.importance);
}

size_t Solver::refinePass(bool initial) {
  Timer timer;
  if (viewDependent_) updateImportance();
  if (!initial) normalizationWeights();
  RefinementPass pass(*scene_, options_, *visibility_, hierarchy_, state_, clusterLinks_,
                      enclosure_, linkThreshold(), initial);
  const size_t splits = pass.run();
  if (!direct_->empty()) updateDirect();
  Timer enclosure;
  classifyEnclosedLeaves();
  balanceEnclosures();
  state_.stats.secondsEnclosure += enclosure.seconds();
  state_.stats.secondsLinking += timer.seconds();
  return splits;
}

void Solver::solve() {
  JacobiIteration jacobi;
  solve(jacobi);
}

void Solver::solve(IterationMethod &method) {
  Timer total;
  const uint64_t rays0 = visibility_->raysCast();
  SolveStats &stats = state_.stats;
  state_.groups.clear();
  if (!direct_->empty()) refineDirect();
  refinePass(true);
  stats.refinePasses = 1;
  method.start(*this);
  for (int pass = 1; pass < options_.maxRefinePasses; ++pass) {
    if (stats.cancelled) break;
    const size_t splits = refinePass(false);
    ++stats.refinePasses;
    if (splits == 0) break;
    method.refined(*this);
  }
  method.finish(*this);
  computeEnergy();
  stats.rays = visibility_->raysCast() - rays0;
  stats.secondsTotal = total.seconds();
}

void Solver::iterateOnly() {
  Timer total;
  uint64_t rays0 = visibility_->raysCast();
  state_.stats.cancelled = false;
  iterate();
  computeEnergy();
  state_.stats.rays = visibility_->raysCast() - rays0;
  state_.stats.secondsTotal = total.seconds();
}

void Solver::setMaterialEmission(uint32_t material, const RGB &radiance) {
  for (uint32_t p = 0; p < scene_->patches.size(); ++p)
    if (scene_->patches[p].material == material) state_.emission[p] = kPi * radiance;
  state_.emittedLuminance = state_.directLuminance;
  for (uint32_t p = 0; p < scene_->patches.size(); ++p)
    state_.emittedLuminance += scene_->patches[p].area * luminance(state_.emission[p]);
}

size_t Solver::memoryBytes() const {
  size_t perElement = 5 * sizeof(RGB) + 1 + 2 * sizeof(double) + sizeof(uint32_t) +
                      2 * sizeof(int8_t) + 2 * sizeof(float);  // enclosure_.share, enclosure_.H
  return hierarchy_.memoryBytes() + state_.links.capacity() * sizeof(Link) +
         state_.clusterLinks.capacity() * sizeof(ClusterLink) + clusterLinks_.memoryBytes() +
         hierarchy_.size() * perElement;
}

}  // namespace hrad
