// Saved solutions (.hrad): the hierarchy, links and radiosities of a solve, for relighting and
// rendering without re-meshing or recomputing form factors.
//
// Format (little-endian, version 9; versions 2 to 8 are read too): a 24-byte header
//   "HRADSOL\0" | u32 version | u32 flags (0) | u32 section count | u32 reserved (0)
// then the sections, each a 24-byte header
//   char[4] tag | u32 reserved (0) | u64 payload size | u64 FNV-1a 64 of the payload
// followed by its payload: META (scene path and patch hash, options, stats, energy, the views
// the solve was refined for), ELEM (elements), REGN (clipped regions), LINK (links, the
// receiver index and the cluster links), RADI (per-element and per-patch arrays, and the light
// groups' solutions, light_groups.h). One field list per section (solution_file.cpp) both writes
// and reads it, and gives the least size of each record. Every byte is covered by a check: a
// corrupt, truncated, foreign or newer file is refused with an hrad::Error naming the file and
// the problem, and so is a file whose scene's patches (geometry, materials' names and
// reflectances) no longer hash to the saved value. A file whose checksums hold is checked for its
// values (finite, in range) and its structure (parents and children agree, simple rings, areas
// that add up, link indices) before a solver is built on it.
// Emission is not part of the hash: the solution keeps the emission it was solved with, and
// relighting changes it.
#pragma once

#include "radiosity/solver.h"

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace hrad {

// FNV-1a 64 of the patches' geometry and the materials' names and reflectances.
uint64_t scenePatchHash(const Scene &scene);

// Writes the solver's state to `path` atomically. Reloading it gives bit-identical arrays.
void saveSolution(const Solver &solver, const std::string &path);

// A loaded solution owns its scene (the solver points into it).
struct LoadedSolution {
  std::unique_ptr<Scene> scene;
  std::unique_ptr<Solver> solver;
  std::string scenePath;  // as stored in the file
};

// Loads the scene the solution was saved from (or `scenePath` if not empty), checks its hash and
// restores the solver. `cancel` becomes the solver's options().cancel.
LoadedSolution loadSolution(const std::string &path, const std::string &scenePath = "",
                            std::atomic<bool> *cancel = nullptr);

// Restores a solution on an already loaded scene (which must hash to the saved value).
std::unique_ptr<Solver> loadSolution(const std::string &path, const Scene &scene,
                                     std::atomic<bool> *cancel = nullptr);

// The scene path stored in a solution file (the file is fully checked).
std::string solutionScenePath(const std::string &path);

// One gather and push-pull with the current links, so every array matches them (after an
// interrupted solve, before saving).
void makeConsistent(Solver &solver);

// The format itself, for tests and tools that edit files.
class SolutionFile {
 public:
  // 4: cluster links' kernel scales over the far field to first order over each piece
  // 5: every option that changes the links (inheritVisibility, shaftCulling, listedRays)
  // 6: cluster links on groups of patches (clusterGroups)
  // 7: the views a solve was refined for (SolverState::views)
  // 8: the light groups' solutions (SolverState::groups, at the end of RADI)
  // 9: the direct light of luminaires, sun and sky per element and per light group, and the
  //    groups' luminaires, sun and sky
  static constexpr uint32_t kVersion = 9;
  // 2: the links' transfer slopes (version 1 is refused)
  static constexpr uint32_t kOldestVersion = 2;
  // What a file holds besides the solver state: the scene it was solved on
  struct Header {
    std::string scenePath;
    uint64_t sceneHash = 0;
    uint32_t patchCount = 0, materialCount = 0;
    uint32_t clusterNodes = 0;  // the size of the tree the cluster links index (rebuilt on load)
  };
  // A file's fields as decoded (and checked) or as a tool edits them
  struct Contents {
    Header header;
    SolverOptions options;
    std::vector<Element> elements;
    std::vector<mesh::Region> regions;
    SolverState state;
  };
  // The solver's file in format `version` (kOldestVersion .. kVersion)
  static std::string encode(const Solver &solver, uint32_t version = kVersion);
  // `c` as a file with valid checksums, whatever its fields hold (for tools and tests that edit
  // files: decode() then checks them). The per-element arrays of c.state must all have the size
  // of B, emission that of reflectance.
  static std::string encode(const Contents &c, uint32_t version = kVersion);
  // Checks the whole file; throws hrad::Error naming `path` on any problem.
  static std::unique_ptr<Contents> decode(std::string_view bytes, const std::string &path);
  static std::string scenePath(const Contents &c);
  static std::unique_ptr<Solver> restore(Contents &&c, const Scene &scene,
                                         std::atomic<bool> *cancel, const std::string &path);
};

// The whole file decoded and checked (SolutionFile::decode), without its scene: enough to combine
// its light groups (light_groups.h) and encode the result (writeSolution).
std::unique_ptr<SolutionFile::Contents> readSolution(const std::string &path);
// loadSolution of a file already read: restores `contents` (read from `path`) on its scene.
LoadedSolution loadSolution(SolutionFile::Contents &&contents, const std::string &path,
                            const std::string &scenePath, std::atomic<bool> *cancel);
// Writes decoded contents (edited, e.g. a light-group mix) to `path` atomically.
void writeSolution(const SolutionFile::Contents &contents, const std::string &path);

}  // namespace hrad
