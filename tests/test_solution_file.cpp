// Saved solutions: files round-trip bit for bit, relighting a saved solution equals relighting
// the live solver, bad files are refused.
#include <doctest/doctest.h>

#include "radiosity/exact.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "solver_fixtures.h"

#include <cmath>
#include <cstring>
#include <limits>

using namespace hrad;
using namespace hrad::test;

TEST_CASE("solution file: save, load, save again gives identical bytes") {
  Scene scene = loadScene(roomScene());
  Solver s(scene, testOptions());
  s.solve();
  const std::string p1 = tempPath("toolbox_a.hrad"), p2 = tempPath("toolbox_b.hrad");
  saveSolution(s, p1);
  auto loaded = loadSolution(p1, scene);
  CHECK(radiosities(*loaded) == radiosities(s));
  CHECK(loaded->links().size() == s.links().size());
  CHECK(loaded->hierarchy().size() == s.hierarchy().size());
  saveSolution(*loaded, p2);
  CHECK(readBytes(p1) == readBytes(p2));
  CHECK(solutionScenePath(p1).find("toolbox_room.obj") != std::string::npos);
  // Through the stored scene path
  LoadedSolution full = loadSolution(p1);
  CHECK(radiosities(*full.solver) == radiosities(s));
}

TEST_CASE("relighting a saved solution equals relighting the live solver, bit for bit") {
  Scene scene = loadScene(roomScene());
  Solver fresh(scene, testOptions());
  fresh.solve();
  const std::string path = tempPath("toolbox_relight.hrad");
  saveSolution(fresh, path);
  auto loaded = loadSolution(path, scene);
  const std::vector<RGB> before = radiosities(fresh);
  for (Solver *s : {&fresh, loaded.get()}) {
    s->setMaterialEmission(materialId(scene, "light"), RGB(2.0, 3.0, 4.0));
    s->setMaterialEmission(materialId(scene, "lamp2"), RGB(5.0));
    s->iterateOnly();
  }
  CHECK(radiosities(*loaded) == radiosities(fresh));
  CHECK(radiosities(fresh) != before);
}

TEST_CASE("solution file: corrupt, truncated, foreign and newer files are refused") {
  Scene scene = loadScene(roomScene());
  SolverOptions o = testOptions();
  o.eps = 5e-2;
  Solver s(scene, o);
  s.solve();
  const std::string path = tempPath("toolbox_good.hrad"), bad = tempPath("toolbox_bad.hrad");
  saveSolution(s, path);
  const std::string good = readBytes(path);
  REQUIRE(good.size() > 200);
  auto refused = [&](const std::string &bytes, const char *what) {
    writeBytes(bad, bytes);
    try {
      loadSolution(bad, scene);
      return false;
    } catch (const Error &e) {
      std::string m = e.what();
      CHECK_MESSAGE(m.find(bad) != std::string::npos, m);
      if (what) CHECK_MESSAGE(m.find(what) != std::string::npos, m);
      return true;
    }
  };
  // A flipped byte anywhere (every header byte, then a stride through the payloads)
  size_t flips = 0, caught = 0;
  for (size_t i = 0; i < good.size(); i += (i < 160 ? 1 : 37)) {
    std::string b = good;
    b[i] = char(b[i] ^ 0x10);
    ++flips;
    caught += refused(b, nullptr);
  }
  CHECK(caught == flips);
  for (size_t n : {size_t(0), size_t(5), size_t(23), size_t(30), good.size() / 2, good.size() - 1})
    CHECK(refused(good.substr(0, n), n < 8 ? "not an hrad solution" : "truncated"));
  std::string foreign = good;
  foreign.replace(0, 8, "P6\n1 1\n\n");
  CHECK(refused(foreign, "not an hrad solution"));
  std::string newer = good;
  newer[8] = char(SolutionFile::kVersion + 1);
  CHECK(refused(newer, "newer"));
  std::string older = good;
  older[8] = char(1);  // links without slopes (version 2, without cluster links, is read)
  CHECK(refused(older, "older hrad"));
  // Older versions are read: 3 and 4 as they are, when they hold no cluster link
  // (tests/test_cluster.cpp: refused with), and 2 (no cluster links at all)
  REQUIRE(s.clusterLinks().empty());
  for (uint32_t version = SolutionFile::kOldestVersion; version < SolutionFile::kVersion;
       ++version) {
    CAPTURE(version);
    writeBytes(bad, SolutionFile::encode(s, version));
    auto old = loadSolution(bad, scene);
    CHECK(radiosities(*old) == radiosities(s));
    CHECK(old->options().eps == s.options().eps);
  }
  CHECK(refused(good + "x", "unexpected bytes"));

  // A scene whose patches changed
  test::ObjBuilder b;
  b.material("light", V(0.0), V(10.0));
  b.rect("light", V(0, 1, 0), V(1, 0, 0), V(0, 0, 1));
  b.material("white", V(0.5));
  b.rect("white", V(-1, 0, -1), V(0, 0, 2), V(2, 0, 0));
  Scene other = loadScene(b.write("toolbox_other"));
  try {
    loadSolution(path, other);
    FAIL("no error");
  } catch (const Error &e) {
    CHECK(std::string(e.what()).find("changed") != std::string::npos);
  }
}

namespace {
// Jacobi iterations cancelled as they start, after the initial linking
struct CancelledIteration : JacobiIteration {
  std::atomic<bool> *cancel;
  explicit CancelledIteration(std::atomic<bool> *c) : cancel(c) {}
  void start(Solver &solver) override {
    cancel->store(true);
    JacobiIteration::start(solver);
  }
};
}  // namespace

TEST_CASE("an interrupted gather solve saved after makeConsistent reloads consistently") {
  Scene scene = loadScene(roomScene());
  std::atomic<bool> cancel{false};
  SolverOptions o = testOptions();
  o.cancel = &cancel;
  Solver s(scene, o);
  CancelledIteration method(&cancel);
  s.solve(method);
  CHECK(s.stats().cancelled);
  CHECK(s.stats().iterations == 0);
  makeConsistent(s);
  const std::string path = tempPath("toolbox_interrupted.hrad");
  saveSolution(s, path);
  auto loaded = loadSolution(path, scene);
  for (uint32_t id : loaded->hierarchy().leaves()) {
    RGB expect = loaded->emission(id) + loaded->reflectance(id) * loaded->irradiance(id);
    CHECK(loaded->radiosity(id) == expect);
  }
}

namespace {
// A solution file's sections: where each payload starts and how long it is, and the checksums
// recomputed after an edit, so that a file whose checksums hold can carry any content
struct SectionView {
  size_t payload = 0, size = 0;
};
std::vector<SectionView> sections(const std::string &bytes) {
  std::vector<SectionView> out;
  size_t pos = 24;
  while (pos + 24 <= bytes.size()) {
    uint64_t size = 0;
    for (int i = 0; i < 8; ++i) size |= uint64_t(uint8_t(bytes[pos + 8 + size_t(i)])) << (8 * i);
    out.push_back({pos + 24, size_t(size)});
    pos += 24 + size_t(size);
  }
  return out;
}
void rechecksum(std::string &bytes) {
  for (const SectionView &s : sections(bytes)) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < s.size; ++i) {
      h ^= uint8_t(bytes[s.payload + i]);
      h *= 0x100000001b3ull;
    }
    for (int i = 0; i < 8; ++i) bytes[s.payload - 8 + size_t(i)] = char((h >> (8 * i)) & 0xff);
  }
}
template <class T>
void put(std::string &bytes, size_t at, T v) {
  std::memcpy(&bytes[at], &v, sizeof v);
}
template <class T>
T get(const std::string &bytes, size_t at) {
  T v;
  std::memcpy(&v, &bytes[at], sizeof v);
  return v;
}
}  // namespace

TEST_CASE("solution file: edits with valid checksums are refused by structure and value") {
  // An L-shaped floor (cut cells: clipped regions) under a lamp, beside a wall
  ObjBuilder builder;
  builder.material("light", V(0.0), V(10.0));
  builder.material("white", V(0.7));
  builder.polygon("white", {V(-2, 0, -2), V(-2, 0, 2), V(0, 0, 2), V(0, 0, 0), V(2, 0, 0),
                            V(2, 0, -2)});                              // faces +y
  builder.rect("light", V(-0.4, 2, -0.4), V(0.8, 0, 0), V(0, 0, 0.8));  // faces -y
  builder.rect("white", V(-2, 0, -2), V(0, 2, 0), V(0, 0, 4));          // x = -2, faces +x
  Scene scene = loadScene(builder.write("structure_scene"));
  Solver s(scene, testOptions());
  s.solve();
  const std::string path = tempPath("structure_good.hrad"), bad = tempPath("structure_bad.hrad");
  saveSolution(s, path);
  const std::string good = readBytes(path);
  const std::vector<SectionView> sec = sections(good);
  REQUIRE(sec.size() == 5);
  auto refusedWith = [&](std::string bytes, const char *what) {
    rechecksum(bytes);
    writeBytes(bad, bytes);
    try {
      auto loaded = loadSolution(bad, scene);
      return false;
    } catch (const Error &e) {
      CHECK_MESSAGE(std::string(e.what()).find(what) != std::string::npos, e.what());
      return true;
    }
  };
  {  // unchanged, the checksums recomputed: still good
    std::string same = good;
    rechecksum(same);
    CHECK(same == good);
  }
  // ELEM: u64 count, then 83 bytes per element: cell, centroid, area (at byte 56), patch,
  // parent (68), first child (72), region, child count (80), depth, reason
  const size_t elem = sec[1].payload + 8;
  uint32_t parent = 0;
  const uint64_t elements = get<uint64_t>(good, sec[1].payload);
  while (parent < elements && get<uint8_t>(good, elem + 83 * parent + 80) == 0) ++parent;
  REQUIRE(parent < elements);
  {
    std::string b = good;
    put<uint8_t>(b, elem + 83 * parent + 80, uint8_t(get<uint8_t>(b, elem + 83 * parent + 80) - 1));
    CHECK(refusedWith(b, "inconsistent solution file"));
  }
  {  // a child pointing at another parent
    std::string b = good;
    const uint32_t child = get<uint32_t>(b, elem + 83 * parent + 72);  // firstChild
    put<uint32_t>(b, elem + 83 * child + 68, parent == 0 ? 1u : 0u);   // its parent
    CHECK(refusedWith(b, "inconsistent solution file"));
  }
  {  // a child's cell reaching far outside its parent's (point location then found no child)
    std::string b = good;
    const uint32_t child = get<uint32_t>(b, elem + 83 * parent + 72);
    put<double>(b, elem + 83 * child + 16, 1e300);  // cell.hi.x
    CHECK(refusedWith(b, "not inside its parent's cell"));
  }
  {  // a NaN area
    std::string b = good;
    put<double>(b, elem + 83 * parent + 56, std::nan(""));
    CHECK(refusedWith(b, "area"));
  }
  // REGN: u64 count, then per region u64 rings, u64 points of the first ring, its points
  REQUIRE(get<uint64_t>(good, sec[2].payload) > 0);
  const size_t ring = sec[2].payload + 24;
  REQUIRE(get<uint64_t>(good, sec[2].payload + 16) >= 3);
  {  // the first vertex moved onto the third: not a simple ring
    std::string b = good;
    std::memcpy(&b[ring], &b[ring + 32], 16);
    CHECK(refusedWith(b, "not a simple polygon"));
  }
  {
    std::string b = good;
    put<double>(b, ring, std::numeric_limits<double>::infinity());
    CHECK(refusedWith(b, "not a simple polygon"));
  }
  // RADI: u64 count, then per element 3 RGB, 2 doubles, one byte
  {
    std::string b = good;
    put<double>(b, sec[4].payload + 8, std::nan(""));
    CHECK(refusedWith(b, "not finite"));
  }
  // Finite values so large that the smooth render's vertex averages (sums of area x value)
  // overflowed: an irradiance of 7e307 (found by fuzz_solution), a radiosity of -DBL_MAX
  const size_t radi = sec[4].payload + 8, record = 3 * 24 + 2 * 8 + 1;
  const uint64_t values = get<uint64_t>(good, sec[4].payload);
  REQUIRE(values == elements);
  {
    std::string b = good;
    put<double>(b, radi + record * (values - 1) + 48 + 16, 6.9793652946847598e307);  // Hleaf.b
    CHECK(refusedWith(b, "irradiance of 6.97937e+307 W/m^2, beyond 1e+300"));
  }
  {
    std::string b = good;
    put<double>(b, radi + record * 4, -std::numeric_limits<double>::max());  // B.r
    CHECK(refusedWith(b, "element 4 has a radiosity or irradiance"));
  }
  {  // each value in range, the power they carry over the scene (over 20 m^2) not
    std::string b = good;
    for (uint64_t id = 0; id < values; ++id) put<double>(b, radi + record * id, 1e300);
    CHECK(refusedWith(b, "the power the elements' radiosities or irradiances carry"));
  }
  {  // a root element whose area is not its patch's (1 / area overflowed in the smooth render)
    std::string b = good;
    uint32_t leafRoot = 0;
    while (leafRoot < scene.patches.size() && get<uint8_t>(good, elem + 83 * leafRoot + 80) != 0)
      ++leafRoot;
    REQUIRE(leafRoot < scene.patches.size());
    put<double>(b, elem + 83 * leafRoot + 56, 5e-324);
    CHECK(refusedWith(b, "is not the patch's cell and area"));
  }
  // LINK: u64 count, then 36 bytes per link; F at byte 8
  REQUIRE(get<uint64_t>(good, sec[3].payload) > 0);
  {
    std::string b = good;
    put<float>(b, sec[3].payload + 8 + 8, -1.0f);
    CHECK(refusedWith(b, "form factor"));
  }
  // META: a negative eps (after the scene path, hash and two counts)
  {
    std::string b = good;
    const uint32_t pathBytes = get<uint32_t>(b, sec[0].payload);
    put<double>(b, sec[0].payload + 4 + pathBytes + 8 + 8, -1.0);
    CHECK(refusedWith(b, "out of its range"));
  }
}

TEST_CASE("solution file: every option that changes the links is saved") {
  Scene scene = loadScene(roomScene());
  SolverOptions o = testOptions();
  o.inheritVisibility = true;
  o.shaftCulling = false;
  o.listedRays = false;
  o.normalizeEnclosed = false;
  o.oracle = OracleKind::BFA;
  Solver s(scene, o);
  s.solve();
  const std::string path = tempPath("options.hrad");
  saveSolution(s, path);
  auto loaded = loadSolution(path, scene);
  const SolverOptions &l = loaded->options();
  CHECK(l.inheritVisibility);
  CHECK(!l.shaftCulling);
  CHECK(!l.listedRays);
  CHECK(!l.normalizeEnclosed);
  CHECK(l.oracle == OracleKind::BFA);
  CHECK(l.eps == o.eps);
  CHECK(l.minArea == o.minArea);
  CHECK(l.visibilitySamples == o.visibilitySamples);
  CHECK(l.tolerance == o.tolerance);
  CHECK(l.clusters == o.clusters);
}
