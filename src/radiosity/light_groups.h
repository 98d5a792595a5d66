// Light groups: one solution per group of emitters on one shared mesh and link set, combined
// linearly to relight without iterating.
//
// The transfer B = E + rho (H_direct + F B) on fixed links is linear in the emission E and the
// direct light H_direct of luminaires, sun and sky. Each light group g of the scene
// (Scene::lightGroups: the emitting materials, luminaires, sun and sky of a JSON "light_groups"
// entry, or one emitting material, one luminaire, the sun, or the sky with its ground) emits
// E_g and gives the direct light H_direct,g (DirectLight with the group's sources alone, from the
// same points and rays as the solve's own estimate, so that the groups' add up to it to
// round-off); solving once per group on the final links of a solve gives B_g, and any mix of
// weights w_g (one per channel) then has the radiosity
//   B(w) = sum_g w_g B_g,   the solution for sum_g w_g E_g and sum_g w_g H_direct,g on the
//                           same links,
// and so have the irradiances H, Hleaf and the energy report. A mix costs one pass over the
// elements per group (no rays, no iterations). The links were refined for the sum of all groups
// at weight 1 (the solve's own emission), so every group's light is resolved where its share of
// the emitted power asks it to be (the oracle's threshold is relative to the total).
//
// Each group's solve iterates to the solver's tolerance (SolverOptions::tolerance), so a mix
// agrees with a fresh iteration for its emission to within that tolerance, and to round-off when
// both are iterated to a tight one (tests/test_light_groups.cpp: 1e-9 at tolerance 1e-13).
// The ground below the horizon is lit by the sun and the sky; it belongs to the sky's group
// (the sky's estimate weighs its rays by the radiance of sky and ground together), so scaling
// the sun alone leaves the ground's light as it was.
// A renderer that draws the luminaires', the sun's and the sky's light itself (render.h) takes
// the mix's weights of them from the solver (setGroupWeights, and a loaded solution's).
#pragma once

#include "radiosity/solver.h"

#include <functional>
#include <string>
#include <vector>

namespace hrad {

// Solves every light group of the solver's scene on the current links (after Solver::solve())
// and stores them in state().groups. The solver's own arrays (its solution for all groups at
// weight 1) are left as they were; the group solves' iterations and time are added to its
// stats. A scene with a single group takes the solver's solution as that group's, without
// iterating. Throws hrad::Error for a solver whose luminaires, sun or sky were relit by a mix.
// Each group is iterated (Solver::iterate) to the solver's tolerance, or solved by `solveGroup`
// when given (called with the group's emission, direct light and first radiosities in the
// solver's state; the energy report is computed after it): the exact solve, so that the groups
// of an exact solution add up to it to round-off.
using GroupSolve = std::function<void(Solver &solver)>;
void solveLightGroups(Solver &solver, const GroupSolve &solveGroup = {});

// The index of the group named `name` in `groups`, or -1.
int findLightGroup(const std::vector<GroupSolution> &groups, const std::string &name);
// "a, b, c": the groups' names, for messages.
std::string lightGroupNames(const std::vector<GroupSolution> &groups);

// Weights per group and channel (groups' order): the mix the combinations below make, relative
// to the groups' own solutions. All 1 is the solution the groups were solved from;
// GroupSolution::weight keeps the weights of the mix a state holds.
using GroupWeights = std::vector<RGB>;

// The radiosity of the mix: per element (interior elements: area averages of their leaves, as
// Solver::radiosity), W/m^2. `weights` has one entry per group; `B` is resized. For an
// interactive viewer that shades by element: the cost is groups x elements multiply-adds.
void combineRadiosity(const std::vector<GroupSolution> &groups, const GroupWeights &weights,
                      std::vector<RGB> &B);

// The whole state of the mix in `state` (whose groups are its own): per-patch emission,
// per-element B, H, Hleaf, the radiosity spread over each element's leaves (`elements`: the
// hierarchy's, Hierarchy::elements(), or a decoded file's), the emitted power and the energy
// report. Throws hrad::Error when the weights do not match the groups, are negative or not
// finite, or make a value that is not (the state is then not a solution: discard it).
void combineLightGroups(const std::vector<Element> &elements, const GroupWeights &weights,
                        SolverState &state);

// The weights of the luminaires, the sun and the sky that the groups' weights give them (1 for
// a light in no group), for DirectLight::setWeights.
SourceWeights groupSourceWeights(const std::vector<GroupSolution> &groups, size_t luminaires);

// For a viewer or renderer holding a solver (a loaded solution, loadSolution): sets the group
// weights, after which every accessor the renderer reads (radiosity, irradiance, emission,
// radiositySpread, energy, and the luminaires', sun's and sky's light) gives the mix. Cheap
// enough to call per frame.
void setGroupWeights(Solver &solver, const GroupWeights &weights);

}  // namespace hrad
