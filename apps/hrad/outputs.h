// Files the solve-based commands write: the per-leaf element CSV and the stats JSON.
#pragma once

#include "radiosity/solver.h"

#include <string>

namespace hrad::cli {

// One row per leaf element: patch,object,material,element,depth,reason,area,cx,cy,cz,nx,ny,nz,
// rad_r,rad_g,rad_b,irr_r,irr_g,irr_b,links,links_total. Written atomically.
void writeElementsCSV(const Solver &solver, const std::string &path);

// Counts, time per phase, rays, peak memory and the energy balance as JSON. Written atomically.
void writeStatsJSON(const Solver &solver, const std::string &path, double secondsLoading);

}  // namespace hrad::cli
