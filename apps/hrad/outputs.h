// Files the solve-based commands write: the per-leaf element CSV and the stats JSON.
#pragma once

#include "radiosity/solver.h"

#include <string>
#include <vector>

namespace hrad::cli {

// One row per leaf element: patch,object,material,element,depth,reason,area,cx,cy,cz,nx,ny,nz,
// rad_r,rad_g,rad_b,irr_r,irr_g,irr_b,links,links_total. Written atomically.
void writeElementsCSV(const Solver &solver, const std::string &path);

// Counts, time per phase, rays, peak memory and the energy balance as JSON. Written atomically.
void writeStatsJSON(const Solver &solver, const std::string &path, double secondsLoading);

// An output file and the option that names it, e.g. {"--stats", "s.json"}.
struct NamedOutput {
  std::string option, path;
};

// Protects every file the scene's loader read (Scene::inputFiles) and `extraInputs` against
// being written (core/atomic_file.h), then checks the outputs now, so that an output naming an
// input fails before any work, with the option in the message.
void guardOutputs(const Scene &scene, const std::vector<NamedOutput> &outputs,
                  const std::vector<std::string> &extraInputs = {});

// "N warnings; `hrad check` lists them" on stderr (unless quiet) when loading found warnings.
void noteLoaderWarnings(const Scene &scene);
// On stderr (unless quiet): each photometric file's flux, integrated from its table, beside the
// lumens it states, and the sun's azimuth and elevation.
void noteLightSources(const Scene &scene);

}  // namespace hrad::cli
