#include "solve_args.h"

#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"
#include "core/stats.h"
#include "image/exr.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <tuple>
#include <unordered_map>
#include <vector>

namespace hrad::cli {

namespace {

struct Preset {
  const char *name;
  double eps, minArea;
  int visibilitySamples;
  bool inheritVisibility;  // SolverOptions::inheritVisibility: faster, less sure of small occluders
};
// Chosen from the error-vs-time sweep (bench/sweep.py); each preset's time and errors on the
// Cornell box are in docs/benchmarks.md. min-area did not bind at these eps in any swept scene;
// it caps the worst case. The two faster presets take unoccluded links' children as unoccluded
// after a few confirming rays (docs/algorithms.md); high and ultra cast every sample.
constexpr const char *kDefaultQuality = "high";
constexpr Preset kPresets[] = {
    {"draft", 1e-3, 1e-4, 2, true},
    {"medium", 2e-4, 3e-5, 4, true},
    {"high", 5e-5, 1e-5, 8, false},
    {"ultra", 2e-5, 3e-6, 8, false},
};

const Preset &presetNamed(const std::string &name) {
  for (const Preset &p : kPresets)
    if (name == p.name) return p;
  HRAD_CHECK(false);
}

// Below this eps (relative to the emitted power) the link errors asked for are beneath the
// rounding of the estimates: refinement stops only at min-area, linking every pair of leaves
constexpr double kMinUsefulEps = 1e-10;

// Refuses settings whose element (or, with a meaningless eps, link) count cannot fit in memory.
// Sound: an element is split only while its area exceeds minArea * totalArea, a child's cell is
// at least a quarter of its parent's, and cells of the leaves of a patch are disjoint inside its
// root cell (its 2D bounds), so leaves <= patches + 4 * sum(root cell area) / (min-area area) and
// elements <= 2 * leaves. Each element needs at least its Element and two RGB arrays' entries.
void checkMemoryBound(const SolverOptions &o, const Scene &scene, const SolveArgs &a) {
  const uint64_t memory = physicalMemoryBytes();
  if (memory == 0 || !(o.minArea > 0.0)) return;
  const double minArea = o.minArea * scene.totalArea();
  double cells = 0.0;
  for (const Patch &p : scene.patches) cells += p.bounds2.area();
  const double leaves = double(scene.patches.size()) + 4.0 * cells / minArea;
  const double elements = 2.0 * leaves;
  const double bytes = elements * double(sizeof(Element) + 2 * sizeof(RGB));
  auto gib = [](double b) { return numberText(b / double(1ull << 30)); };
  const char *minAreaFrom = a.minArea ? "--min-area" : "the min-area setting";
  if (bytes > double(memory)) {
    // The min-area at which the same bound needs half the memory
    const double fit = o.minArea * bytes / (0.5 * double(memory));
    throw Error(FileLoc{scene.path},
                std::string(minAreaFrom) + " " + numberText(o.minArea) + " allows up to " +
                    numberText(elements) + " elements, at least " + gib(bytes) +
                    " GiB, more than this machine's " + gib(double(memory)) +
                    " GiB of memory: use --min-area " + numberText(fit) + " or larger");
  }
  const double linkBytes = leaves * leaves * double(sizeof(Link));
  if (o.eps < kMinUsefulEps && linkBytes > double(memory))
    throw Error(FileLoc{scene.path},
                std::string(a.eps ? "--eps " : "the eps setting ") + numberText(o.eps) +
                    " asks for link errors below " + numberText(kMinUsefulEps) +
                    " of the emitted power, beneath the precision of the estimates: refinement "
                    "would link up to every pair of the " +
                    numberText(leaves) + " possible leaves (" + gib(linkBytes) +
                    " GiB of links, this machine has " + gib(double(memory)) + " GiB): use --eps " +
                    numberText(kMinUsefulEps) + " or larger, or a larger --min-area");
}

}  // namespace

std::string numberText(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

const CLI::Validator &finiteNumber() {
  static const CLI::Validator v(
      [](std::string &text) -> std::string {
        char *end = nullptr;
        const double x = std::strtod(text.c_str(), &end);
        if (end != text.c_str() && *end == '\0' && !std::isfinite(x))
          return "must be a finite number, got " + text;
        return {};
      },
      "");
  return v;
}

const CLI::Validator &positiveNumber() {
  static const CLI::Validator v(
      [](std::string &text) -> std::string {
        char *end = nullptr;
        const double x = std::strtod(text.c_str(), &end);
        if (end == text.c_str() || *end != '\0' || !(x > 0.0) || !std::isfinite(x))
          return "must be a positive finite number, got " + text;
        return {};
      },
      "");
  return v;
}

void addSolveOptions(CLI::App *cmd, SolveArgs &a) {
  const Preset &high = presetNamed(kDefaultQuality);
  const std::string preset = std::string("(default: the preset's, ") + kDefaultQuality + ": ";
  cmd->add_option("--eps", a.eps,
                  "link error threshold relative to the emitted power " + preset +
                      numberText(high.eps) + ")")
      ->check(positiveNumber());
  cmd->add_option("--min-area", a.minArea,
                  "smallest element area relative to the total area " + preset +
                      numberText(high.minArea) + ")")
      ->check(positiveNumber());
  cmd->add_option("--oracle", a.oracle, "refinement oracle: error (default) or bfa")
      ->check(CLI::IsMember({"error", "bfa"}));
  cmd->add_option("--quality", a.quality,
                  std::string("preset for eps, min-area and visibility samples (default ") +
                      kDefaultQuality + ")")
      ->check(CLI::IsMember({"draft", "medium", "high", "ultra"}));
  cmd->add_option("--visibility-samples", a.visibilitySamples,
                  "rays from each receiver point per link estimate " + preset +
                      std::to_string(high.visibilitySamples) + ")")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--tolerance", a.tolerance,
                  "relative power change at which iteration stops (default " +
                      numberText(SolverOptions{}.tolerance) + ")")
      ->check(positiveNumber());
  cmd->add_option("--threads", a.threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  cmd->add_flag("--no-clusters", a.noClusters,
                "link every pair of input polygons, never groups of them (slower on large scenes)");
  cmd->add_flag("--cluster-groups", a.clusterGroups,
                "let cluster links land on groups of patches too (fewer links and less memory, "
                "a slower gather; docs/algorithms.md)")
      ->excludes("--no-clusters");
  cmd->add_flag("--quiet,-q", a.quiet, "no progress or summary on stderr");
}

SolverOptions resolveSolverOptions(const SolveArgs &a, const Scene &scene) {
  SolverOptions o;
  std::string quality = a.quality ? *a.quality : scene.solver.quality.value_or(kDefaultQuality);
  const Preset *preset = nullptr;
  for (const Preset &p : kPresets)
    if (quality == p.name) preset = &p;
  if (!preset) throw Error(FileLoc{scene.path}, "unknown quality preset '" + quality + "'");
  o.eps = preset->eps;
  o.minArea = preset->minArea;
  o.visibilitySamples = preset->visibilitySamples;
  o.inheritVisibility = preset->inheritVisibility;
  auto pick = [](auto &dst, const auto &cli, const auto &file) {
    if (cli)
      dst = *cli;
    else if (file)
      dst = *file;
  };
  pick(o.eps, a.eps, scene.solver.eps);
  pick(o.minArea, a.minArea, scene.solver.minArea);
  pick(o.visibilitySamples, a.visibilitySamples, scene.solver.visibilitySamples);
  pick(o.tolerance, a.tolerance, scene.solver.tolerance);
  std::optional<std::string> oracle = a.oracle ? a.oracle : scene.solver.oracle;
  if (oracle) o.oracle = parseOracle(*oracle);
  o.clusters = !a.noClusters;
  o.clusterGroups = a.clusterGroups;
  checkMemoryBound(o, scene, a);
  return o;
}

struct SolveEnvironment::Impl {
  std::unique_ptr<tbb::global_control> control;
  CancelScope cancelScope;  // Ctrl-C cancels (core/cancel.h)
};

SolveEnvironment::SolveEnvironment(const SolveArgs &args) : impl_(std::make_unique<Impl>()) {
  setQuiet(args.quiet);
  size_t n =
      args.threads > 0 ? size_t(args.threads) : std::max(1u, std::thread::hardware_concurrency());
  impl_->control =
      std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, n);
}

SolveEnvironment::~SolveEnvironment() = default;

std::atomic<bool> *SolveEnvironment::cancel() {
  return cancelFlag();
}

Scene loadLitScene(const std::string &path, const LoadOptions &options) {
  Scene scene = loadScene(path, options);
  if (!scene.environmentMap) return scene;
  const EnvironmentMapSettings &env = *scene.environmentMap;
  Image map = readEXR(env.file);
  try {
    auto sky = std::make_shared<light::EnvironmentSky>(map.width, map.height, std::move(map.rgb),
                                                       env.rotationDeg);
    if (env.zenithLuminance) sky->setZenithLuminance(*env.zenithLuminance);
    if (env.horizontalIlluminance) sky->setHorizontalIlluminance(*env.horizontalIlluminance);
    scene.daylight.sky = std::move(sky);
  } catch (const Error &e) {
    throw Error(env.loc, "environment map " + env.file + ": " + e.message());
  }
  scene.inputFiles.push_back(env.file);
  return scene;
}

namespace {

// Patches that repeat an earlier patch's vertices facing the same way (a face given twice): each
// receives the light the other does, so the scene absorbs it once per copy. Back-to-back copies
// (a two-sided sheet) are not counted.
struct Duplicates {
  size_t count = 0;
  const Patch *first = nullptr, *copy = nullptr;  // an example
};

Duplicates coincidentDuplicates(const Scene &scene) {
  Duplicates out;
  std::unordered_map<uint64_t, std::vector<uint32_t>> byVertices;
  std::vector<std::vector<Vec3>> sorted(scene.patches.size());
  auto less = [](const Vec3 &a, const Vec3 &b) {
    return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z);
  };
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const Patch &P = scene.patches[p];
    sorted[p] = P.vertices;
    std::sort(sorted[p].begin(), sorted[p].end(), less);
    uint64_t h = 0xcbf29ce484222325ull;
    for (const Vec3 &v : sorted[p])
      for (double c : {v.x, v.y, v.z}) h = (h ^ std::hash<double>{}(c)) * 0x100000001b3ull;
    std::vector<uint32_t> &same = byVertices[h];
    for (uint32_t q : same)
      if (sorted[q] == sorted[p] && glm::dot(scene.patches[q].normal, P.normal) > 0.0) {
        if (out.count++ == 0) out.first = &scene.patches[q], out.copy = &P;
        break;
      }
    same.push_back(p);
  }
  return out;
}

// Why the solution is refused (see refuseImpossibleBalance), or empty
std::string impossibleBalance(const Solver &s) {
  const SolveStats &st = s.stats();
  const EnergyBalance &e = s.energy();
  const double emitted = luminance(e.emitted);
  if (st.cancelled || !(emitted > 0.0)) return {};
  // More power absorbed and escaped than emitted (some of it is the discretisation's error)
  const double excess = luminance(e.absorbed + e.escaped) / emitted - 1.0;
  if (!(excess > kBalanceWarning)) return {};
  const Duplicates d = coincidentDuplicates(s.scene());
  if (d.count == 0 && excess <= kBalanceError) return {};  // printSolveSummary warns
  auto fixed = [](const char *format, double v) {
    char text[32];
    std::snprintf(text, sizeof text, format, v);
    return std::string(text);
  };
  const std::string measured =
      "the solution absorbs " + fixed("%.0f", 100.0 * luminance(e.absorbed) / emitted) +
      "% and lets escape " + fixed("%.0f", 100.0 * luminance(e.escaped) / emitted) +
      "% of the emitted power, more than is emitted: it is wrong";
  if (d.count > 0)
    return measured + ". " + std::to_string(d.count) + " face" + (d.count == 1 ? "" : "s") +
           " repeat another face's vertices facing the same way (e.g. " + d.copy->loc.str() +
           " repeats " + d.first->loc.str() +
           "), so each copy receives the same light again; remove the duplicates "
           "(hrad check lists them as duplicate-face)";
  return measured +
         ". Faces that coincide or overlap in one plane each receive the same "
         "light (hrad check lists them as coincident-face and duplicate-face); "
         "reflectances near 1 multiply the form factors' errors";
}

}  // namespace

void refuseImpossibleBalance(const Solver &s) {
  const std::string why = impossibleBalance(s);
  if (!why.empty()) throw Error(FileLoc{s.scene().path}, why);
}

void printSolveSummary(const Solver &s) {
  const SolveStats &st = s.stats();
  const EnergyBalance &e = s.energy();
  double emitted = luminance(e.emitted);
  // Emitted = absorbed + escaped holds up to the discretisation; far off, the answer is too
  // (a warning even when quiet: the result files do not show it)
  const double off = emitted > 0.0 ? luminance(e.emitted - e.absorbed - e.escaped) / emitted : 0.0;
  // (not when the solution is refused for it: refuseImpossibleBalance says why)
  if (st.converged && std::abs(off) > kBalanceWarning && impossibleBalance(s).empty()) {
    double rho = 0.0;
    for (uint32_t p = 0; p < s.hierarchy().patchCount(); ++p)
      rho = std::max(rho, maxComponent(s.reflectance(p)));
    auto fixed = [](const char *format, double v) {
      char text[32];
      std::snprintf(text, sizeof text, format, v);
      return std::string(text);
    };
    std::string message = "the energy balance is off by " + fixed("%.1f", 100.0 * off) +
                          "% of the emitted power (emitted - absorbed - escaped): the "
                          "radiosities are that far off too. ";
    // Where the links make or lose the light, as measured
    const BalanceCause c = s.balanceCause();
    auto where = [&](uint32_t p) {
      const Patch &P = s.scene().patches[p];
      return "material '" + s.scene().materialOf(P).name + "' (" + P.loc.str() + ")";
    };
    const double pc = 100.0 / emitted;
    if (off < 0.0 && c.createdPatch != kInvalidId && c.created > -0.25 * off * emitted) {
      message += "Measured: the links deliver " + fixed("%.1f", pc * c.created) +
                 "% of the emitted power more than their sources send, the most (" +
                 fixed("%.1f", pc * c.createdByPatch) + "%) from the face of " +
                 where(c.createdPatch);
      if (c.createdMixed >= c.createdByPatch)
        // (measured: a lamp 5 cm under the ceiling of a closed room of 3 457 quads at
        // --quality draft, whose far receivers gathered it on such links, balance -5.8%)
        message += "; " + fixed("%.1f", pc * c.createdMixed) +
                   "% of the emitted power leaves it on links from groups of patches that hold "
                   "it and surfaces it hides, which see its light otherwise than their form "
                   "factors (a smaller --eps links it on its own). ";
      else
        message +=
            ": surfaces that overlap, intersect or nearly touch there receive the same "
            "light twice (hrad check). ";
    } else if (off > 0.0 && c.lostPatch != kInvalidId && c.lost > 0.25 * off * emitted)
      message +=
          "Measured: the links of closed surroundings deliver " + fixed("%.1f", pc * c.lost) +
          "% of the emitted power less than their sources send, the most (" +
          fixed("%.1f", pc * c.lostByPatch) + "%) from the face of " + where(c.lostPatch) + ". ";
    else if (std::abs(luminance(e.unconverged)) > 0.25 * std::abs(off) * emitted)
      message += "Measured: the iterations stopped with " +
                 fixed("%.2f", pc * std::abs(luminance(e.unconverged))) +
                 "% of the emitted power still to add (a smaller --tolerance). ";
    if (rho > 0.95)
      message += "Reflectances near 1 (here up to " + fixed("%.3f", rho) +
                 ") multiply the form factors' errors by up to 1/(1 - rho) = " +
                 fixed("%.0f", 1.0 / (1.0 - rho)) +
                 ", which a smaller --eps reduces only slowly: check that they are meant";
    else
      message += "Check the model (hrad check) or solve with a smaller --eps";
    logWarning(message);
  }
  if (quiet()) return;
  const Hierarchy &h = s.hierarchy();
  auto pct = [&](const RGB &v) { return emitted > 0.0 ? 100.0 * luminance(v) / emitted : 0.0; };
  std::string back;
  if (maxComponent(e.absorbedBack) > 0.0) {
    char text[64];
    std::snprintf(text, sizeof text, " (%.2f%% by the black backs of emitters)",
                  pct(e.absorbedBack));
    back = text;
  }
  std::fprintf(
      stderr,
      "solved: %zu patches, %zu elements, %zu leaves, %zu links (%zu between clusters), depth %d\n"
      "  %.3f s (linking %.3f s, iterating %.3f s), %d refine passes, %d iterations, %llu rays\n"
      "  emitted power %.6g W: %.2f%% absorbed%s, %.2f%% escaped, %.4f%% unconverged%s\n",
      h.patchCount(), h.size(), h.leafCount(), s.links().size(), s.clusterLinks().size(),
      h.maxDepth(), st.secondsTotal, st.secondsLinking, st.secondsSolving, st.refinePasses,
      st.iterations, (unsigned long long)st.rays, emitted, pct(e.absorbed), back.c_str(),
      pct(e.escaped), std::abs(pct(e.unconverged)),
      st.cancelled ? " (interrupted)" : (st.converged ? "" : " (not converged)"));
}

std::unique_ptr<Solver> solveScene(const SolveArgs &args, const Scene &scene, SolveEnvironment &env,
                                   const std::function<void(Solver &)> &prepare) {
  SolverOptions options = resolveSolverOptions(args, scene);
  options.cancel = env.cancel();
  auto solver = std::make_unique<Solver>(scene, options);
  if (prepare) prepare(*solver);
  solver->solve();
  printSolveSummary(*solver);
  refuseImpossibleBalance(*solver);
  if (solver->stats().cancelled) {
    logWarning("interrupted: nothing written");
    return nullptr;
  }
  return solver;
}

}  // namespace hrad::cli
