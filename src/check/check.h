// Model validation (hrad check): geometric and material findings about a loaded scene.
//
// checkScene inspects Scene::input, the polygons as read (before the loader splits non-planar
// faces or drops degenerate ones), and merges in the loader's Scene::diagnostics. Every finding
// is a Diagnostic with a stable code (listed in docs/check.md) and the face's object, input face
// index and file:line; the same fact is reported once. Lengths are in scene units; tolerances
// are relative to the scene extent E (diagonal of the input's bounding box) or to the face size
// (diagonal of the face's bounding box).
#pragma once

#include "scene/scene.h"

#include <cstddef>
#include <iosfwd>
#include <string>
#include <vector>

namespace hrad {

struct CheckOptions {
  // Two points closer than relTolerance * E are the same point (welding, T-junctions,
  // coplanarity). Range 1e-9..1e-3, default 1e-5: larger forgives sloppier models but merges
  // genuinely distinct features.
  double relTolerance = 1e-5;
  // A face is non-planar when a vertex is farther than planarity * (face size) from the best-fit
  // plane. Default 1e-6, the loader's planarity invariant for patches.
  double planarity = 1e-6;
  // Slivers: smallest corner angle below sliverAngleDeg (default 1 degree), or
  // (face size)^2 / area above sliverAspect (default 1000; a 1 x 1000 strip). Lower values
  // report fewer faces.
  double sliverAngleDeg = 1.0;
  double sliverAspect = 1000.0;
  // An emitter closer to a parallel surface than both emitterGapScene * E and
  // emitterGapEmitter * (emitter size) is reported. Defaults 1e-2 and 0.1.
  double emitterGapScene = 1e-2;
  double emitterGapEmitter = 0.1;
  // A connected part of an object is "mostly closed" when at most this fraction of its edges
  // are open (used by one face and not resting on another surface). Default 0.2.
  double openFraction = 0.2;
};

struct CheckReport {
  std::string scene;                 // the scene's path
  std::vector<Diagnostic> findings;  // grouped by code, then by file position
  size_t faces = 0, vertices = 0, objects = 0, materials = 0;
  double extent = 0.0;  // E, scene units
  // Triangles the faces were cut into for the checks between faces (their work grows with it)
  size_t triangles = 0;
  size_t errors = 0, warnings = 0, infos = 0;

  // 0 when clean (infos only), 1 with warnings only, 2 with errors.
  int exitCode() const { return errors > 0 ? 2 : warnings > 0 ? 1 : 0; }
};

CheckReport checkScene(const Scene &scene, const CheckOptions &options = {});

// Human-readable text grouped by finding code: a heading with the count, then one line per
// finding (at most maxPerCode of them, 0 for all), then the totals.
std::string formatReport(const CheckReport &report, size_t maxPerCode = 0);

// The same facts as a JSON document (scene, counts, findings with code, severity, message, file,
// line, object, face, value).
std::string reportToJson(const CheckReport &report);
// The same document written to a stream as it is laid out (no copy of it in memory).
void writeReportJson(const CheckReport &report, std::ostream &os);

// "error", "warning" or "info".
const char *severityName(Severity s);

}  // namespace hrad
