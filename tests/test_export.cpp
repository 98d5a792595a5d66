// hrad_export: PLY/glTF exports re-read by assimp, area and power round trips through the PLY
// face properties, the JSON summary's schema, link selection and the wireframe's alignment.
#include <doctest/doctest.h>

#include "check/check.h"
#include "export/export.h"
#include "export/views.h"
#include "scene/scene.h"
#include "test_util.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <set>

using namespace hrad;
using hrad::test::relDiff;
using json = nlohmann::json;

namespace {

using V = glm::dvec3;

// A floor lit by a small light above it, a blocker casting a shadow, and a bent back wall
// (non-planar: hrad check flags it, the loader splits it).
std::string shadowScene() {
  test::ObjBuilder b;
  b.material("white", V(0.6));
  b.material("red", V(0.6, 0.1, 0.1));
  b.material("light", V(0.0), V(5.0));
  b.rect("white", V(-1, 0, -1), V(0, 0, 2), V(2, 0, 0));            // floor, normal +y
  b.rect("light", V(-0.2, 1.5, -0.2), V(0.4, 0, 0), V(0, 0, 0.4));  // light, normal -y
  b.rect("red", V(-0.3, 0.5, -0.3), V(0, 0, 0.6), V(0.6, 0, 0));    // blocker top, +y
  b.rect("red", V(-0.3, 0.5, -0.3), V(0.6, 0, 0), V(0, 0, 0.6));    // blocker bottom, -y
  b.polygon("white", {V(-1, 0, -1), V(1, 0, -1), V(1, 1, -1), V(-1, 1, -1.08)});  // bent wall
  return b.write("export-scene");
}

struct Solved {
  std::unique_ptr<Scene> scene;
  std::unique_ptr<Solver> solver;
  std::unique_ptr<Diagnostics> diag;
};

const Solved &solved() {
  static Solved s = [] {
    Solved r;
    r.scene = std::make_unique<Scene>(loadScene(shadowScene()));
    SolverOptions o;
    o.eps = 1e-3;
    o.minArea = 1e-4;
    r.solver = std::make_unique<Solver>(*r.scene, o);
    r.solver->solve();
    r.diag = std::make_unique<Diagnostics>(analyze(*r.solver, checkScene(*r.scene)));
    return r;
  }();
  return s;
}

std::string tmp(const std::string &name) {
  return (test::tempDir() / name).string();
}

// A minimal ASCII PLY reader: per element, its property names and rows of numbers
struct Ply {
  std::map<std::string, std::vector<std::string>> props;
  std::map<std::string, std::vector<std::vector<double>>> rows;
  std::vector<std::string> order;
  double get(const std::string &element, size_t row, const std::string &prop) const {
    const auto &names = props.at(element);
    size_t k = size_t(std::find(names.begin(), names.end(), prop) - names.begin());
    REQUIRE(k < names.size());
    return rows.at(element)[row][k];
  }
};

Ply readAsciiPly(const std::string &path) {
  std::ifstream in(path);
  REQUIRE(in);
  Ply ply;
  std::map<std::string, size_t> counts;
  std::string line, current;
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream ss(line);
    std::string word;
    ss >> word;
    if (word == "element") {
      size_t n = 0;
      ss >> current >> n;
      counts[current] = n;
      ply.order.push_back(current);
    } else if (word == "property") {
      std::string type, name;
      ss >> type;
      if (type == "list") {
        std::string countType, itemType;
        ss >> countType >> itemType;
      }
      ss >> name;
      ply.props[current].push_back(name);
    }
  }
  for (const std::string &e : ply.order)
    for (size_t i = 0; i < counts[e]; ++i) {
      REQUIRE(std::getline(in, line));
      std::istringstream ss(line);
      std::vector<double> row;
      double v;
      bool list = ply.props[e].front() == "vertex_indices";
      if (list) {
        ss >> v;
        REQUIRE(v == 3);
      }
      while (ss >> v) row.push_back(v);
      REQUIRE(row.size() == ply.props[e].size() + (list ? 2 : 0));
      if (list) row.erase(row.begin() + 1, row.begin() + 3);  // keep the first index only
      ply.rows[e].push_back(row);
    }
  return ply;
}

// Triangle corners from the ASCII PLY (re-read, since readAsciiPly keeps the first index only)
std::vector<std::array<uint32_t, 3>> readTriangles(const std::string &path, size_t vertices) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line) && line != "end_header") {
  }
  for (size_t i = 0; i < vertices; ++i) std::getline(in, line);
  std::vector<std::array<uint32_t, 3>> tris;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    uint32_t n, a, b, c;
    ss >> n >> a >> b >> c;
    tris.push_back({a, b, c});
  }
  return tris;
}

std::pair<size_t, size_t> assimpCounts(const std::string &path) {
  Assimp::Importer importer;
  const aiScene *s = importer.ReadFile(path, 0);
  INFO(importer.GetErrorString());
  REQUIRE(s != nullptr);
  REQUIRE((s->mFlags & AI_SCENE_FLAGS_INCOMPLETE) == 0);
  size_t v = 0, f = 0;
  for (unsigned i = 0; i < s->mNumMeshes; ++i) {
    v += s->mMeshes[i]->mNumVertices;
    f += s->mMeshes[i]->mNumFaces;
    for (unsigned k = 0; k < s->mMeshes[i]->mNumFaces; ++k)
      REQUIRE(s->mMeshes[i]->mFaces[k].mNumIndices == 3);
  }
  return {v, f};
}

}  // namespace

TEST_CASE("PLY exports re-read by assimp with the same vertex and face counts") {
  const Diagnostics &d = *solved().diag;
  for (bool ascii : {false, true}) {
    std::string path = tmp(ascii ? "mesh-ascii.ply" : "mesh-binary.ply");
    writeExport(d, path, ascii);
    auto [v, f] = assimpCounts(path);
    CHECK(v == d.mesh.positions.size());
    CHECK(f == d.mesh.triangles.size());
  }
  CHECK(d.mesh.triangles.size() >= solved().solver->hierarchy().leafCount());
}

TEST_CASE("glTF and GLB exports are valid and re-read by assimp") {
  const Diagnostics &d = *solved().diag;
  for (const char *name : {"mesh.gltf", "mesh.glb"}) {
    std::string path = tmp(name);
    writeExport(d, path);
    auto [v, f] = assimpCounts(path);
    CHECK(v == d.mesh.positions.size());
    CHECK(f == d.mesh.triangles.size());
  }
  // Structural rules of the spec that viewers rely on
  std::ifstream in(tmp("mesh.gltf"));
  json g = json::parse(in);
  CHECK(g["asset"]["version"] == "2.0");
  CHECK(g["nodes"].size() == solved().scene->patches.size());
  CHECK(g["materials"].size() == solved().scene->materials.size());
  size_t binBytes = std::filesystem::file_size(tmp("mesh.bin"));
  CHECK(g["buffers"][0]["byteLength"] == binBytes);
  for (const json &view : g["bufferViews"]) {
    CHECK(view["byteOffset"].get<size_t>() % 4 == 0);
    CHECK(view["byteOffset"].get<size_t>() + view["byteLength"].get<size_t>() <= binBytes);
    CHECK(view.contains("target"));
  }
  for (const json &mesh : g["meshes"]) {
    const json &prim = mesh["primitives"][0];
    const json &pos = g["accessors"][prim["attributes"]["POSITION"].get<size_t>()];
    CHECK(pos["min"].size() == 3);
    CHECK(pos["max"].size() == 3);
    CHECK(prim["attributes"].contains("COLOR_0"));
    CHECK(prim["attributes"].contains("NORMAL"));
  }
  // GLB: header length is the file size, chunks 4-byte aligned
  std::ifstream glb(tmp("mesh.glb"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
  uint32_t header[5];
  std::memcpy(header, bytes.data(), sizeof header);
  CHECK(header[0] == 0x46546C67u);
  CHECK(header[2] == bytes.size());
  CHECK(header[3] % 4 == 0);
}

TEST_CASE("PLY face properties: leaf areas sum to the patch areas, sum A B to the solver's power") {
  const Solved &s = solved();
  std::string path = tmp("props.ply");
  writeMeshPLY(*s.diag, path, true);
  Ply ply = readAsciiPly(path);
  auto tris = readTriangles(path, ply.rows["vertex"].size());
  REQUIRE(tris.size() == ply.rows["face"].size());
  auto pos = [&](uint32_t v) {
    return V(ply.get("vertex", v, "x"), ply.get("vertex", v, "y"), ply.get("vertex", v, "z"));
  };
  double area = 0.0;
  RGB power(0.0), expected(0.0);
  std::set<uint32_t> elements;
  for (size_t t = 0; t < tris.size(); ++t) {
    double a = 0.5 * glm::length(glm::cross(pos(tris[t][1]) - pos(tris[t][0]),
                                            pos(tris[t][2]) - pos(tris[t][0])));
    area += a;
    power += a * RGB(ply.get("face", t, "rad_r"), ply.get("face", t, "rad_g"),
                     ply.get("face", t, "rad_b"));
    elements.insert(uint32_t(ply.get("face", t, "element")));
  }
  for (uint32_t p = 0; p < s.scene->patches.size(); ++p)
    expected += s.scene->patches[p].area * s.solver->radiosity(p);
  CHECK(relDiff(area, s.scene->totalArea()) < 1e-6);
  for (int c = 0; c < 3; ++c) CHECK(relDiff(power[c], expected[c]) < 1e-5);
  // Every leaf is in the mesh, and only leaves
  CHECK(elements.size() == s.solver->hierarchy().leafCount());
  for (uint32_t id : elements) CHECK(s.solver->hierarchy()[id].isLeaf());
  // The bent wall's patches are flagged, exactly as the check report says
  std::set<int64_t> faces;
  for (const Diagnostic &f : s.diag->check.findings)
    if (f.severity != Severity::Info && f.face >= 0) faces.insert(f.face);
  CHECK(faces.count(4) == 1);
  for (size_t t = 0; t < tris.size(); ++t) {
    uint32_t patch = uint32_t(ply.get("face", t, "patch"));
    CHECK(ply.get("face", t, "flagged") == double(faces.count(s.scene->patches[patch].face)));
  }
}

TEST_CASE("the JSON summary parses and has the documented keys and types") {
  const Solved &s = solved();
  json j = json::parse(summaryJSON(*s.diag));
  auto require = [&](const json &obj, const char *key, json::value_t type) {
    INFO(key);
    REQUIRE(obj.contains(key));
    bool ok = obj[key].type() == type ||
              (type == json::value_t::number_float && obj[key].is_number()) ||
              (type == json::value_t::number_unsigned && obj[key].is_number_integer());
    CHECK(ok);
  };
  using T = json::value_t;
  for (const char *k : {"patches", "elements", "leaves", "links", "max_depth"})
    require(j, k, T::number_unsigned);
  for (const char *k : {"per_depth", "links_per_level", "worst_elements", "flagged_patches"})
    require(j, k, T::array);
  for (const char *k :
       {"memory_bytes", "refinement_reasons", "error", "energy", "check", "options", "stats"})
    require(j, k, T::object);
  CHECK(j["elements"] == s.solver->hierarchy().size());
  CHECK(j["leaves"] == s.solver->hierarchy().leafCount());
  CHECK(j["links"] == s.solver->links().size());
  size_t elements = 0, leaves = 0, links = 0;
  for (const json &d : j["per_depth"]) {
    require(d, "depth", T::number_unsigned);
    elements += d["elements"].get<size_t>();
    leaves += d["leaves"].get<size_t>();
  }
  for (const json &l : j["links_per_level"]) {
    require(l, "receiver_depth", T::number_unsigned);
    require(l, "source_depth", T::number_unsigned);
    links += l["links"].get<size_t>();
  }
  CHECK(elements == j["elements"]);
  CHECK(leaves == j["leaves"]);
  CHECK(links == j["links"]);
  for (const char *k : {"hierarchy", "links", "solver_total", "peak_rss"})
    require(j["memory_bytes"], k, T::number_unsigned);
  size_t reasonLeaves = 0;
  for (auto &[name, count] : j["refinement_reasons"]["leaves"].items())
    reasonLeaves += count.get<size_t>();
  CHECK(reasonLeaves == j["leaves"]);
  REQUIRE(j["worst_elements"].size() == std::min<size_t>(10, s.solver->hierarchy().size()));
  double previous = 1e300;
  for (const json &w : j["worst_elements"]) {
    for (const char *k : {"element", "patch", "depth"}) require(w, k, T::number_unsigned);
    require(w, "object", T::string);
    require(w, "centroid", T::array);
    require(w, "error", T::number_float);
    CHECK(w["error"].get<double>() <= previous);
    previous = w["error"].get<double>();
  }
  for (const char *k : {"emitted", "absorbed", "escaped", "unconverged"})
    require(j["energy"], k, T::array);
  require(j["check"], "findings", T::array);
  CHECK(j["check"]["findings"].size() == s.diag->check.findings.size());
}

TEST_CASE("--links-of lists exactly the links the solver gathers for the element") {
  const Solved &s = solved();
  const Solver &solver = *s.solver;
  uint32_t best = 0;
  for (uint32_t id = 0; id < solver.hierarchy().size(); ++id)
    if (s.diag->ownLinks[id] > s.diag->ownLinks[best]) best = id;
  REQUIRE(s.diag->ownLinks[best] > 0);
  const LinkSelection selection = selectLinks(solver, std::to_string(best));
  const std::vector<uint32_t> &sel = selection.links;
  REQUIRE(sel.size() == solver.linkEnd(best) - solver.linkBegin(best));
  CHECK(selection.clusterLinks.empty());  // this scene forms none
  std::string path = tmp("links.ply");
  writeLinks(*s.diag, selection, path, true);
  Ply ply = readAsciiPly(path);
  REQUIRE(ply.rows["edge"].size() == sel.size());
  std::multiset<std::pair<uint32_t, float>> fromFile, fromSolver;
  for (size_t i = 0; i < sel.size(); ++i) {
    CHECK(ply.get("edge", i, "cluster") == 0);
    CHECK(ply.get("edge", i, "receiver") == best);
    fromFile.insert(
        {uint32_t(ply.get("edge", i, "source")), float(ply.get("edge", i, "form_factor"))});
    CHECK(ply.get("edge", i, "receiver_level") == solver.hierarchy()[best].depth);
    V a(ply.get("vertex", 2 * i, "x"), ply.get("vertex", 2 * i, "y"),
        ply.get("vertex", 2 * i, "z"));
    CHECK(glm::length(a - solver.hierarchy()[best].centroid) < 1e-5);
  }
  for (uint32_t k = solver.linkBegin(best); k < solver.linkEnd(best); ++k)
    fromSolver.insert({solver.links()[k].source, solver.links()[k].F});
  CHECK(fromFile == fromSolver);

  // patch:P: every link of every element of the patch's quadtree, and nothing else
  uint32_t patch = solver.hierarchy()[best].patch;
  const LinkSelection all = selectLinks(solver, "patch:" + std::to_string(patch));
  size_t expected = 0;
  for (uint32_t id = 0; id < solver.hierarchy().size(); ++id)
    if (solver.hierarchy()[id].patch == patch) expected += s.diag->ownLinks[id];
  CHECK(all.size() == expected);
  for (uint32_t k : all.links) CHECK(solver.hierarchy()[solver.links()[k].receiver].patch == patch);
  writeLinks(*s.diag, all, tmp("links.obj"));
  CHECK_THROWS_AS(selectLinks(solver, "patch:99999"), Error);
  CHECK_THROWS_AS(selectLinks(solver, "12x"), Error);
}

TEST_CASE("--links-of exports a patch's cluster links too, with the form factors it gathers") {
  // A closed room of 8 x 8 quads per face: its patches gather from groups of distant patches
  test::ObjBuilder b;
  b.material("white", V(0.7));
  b.material("light", V(0.0), V(10.0));
  b.rect("light", V(0.4, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));
  const V o[6] = {V(0, 0, 0), V(0, 1, 0), V(0, 0, 0), V(0, 0, 1), V(0, 0, 0), V(1, 0, 0)};
  const V du[6] = {V(0, 0, 1), V(1, 0, 0), V(1, 0, 0), V(0, 1, 0), V(0, 1, 0), V(0, 0, 1)};
  const V dv[6] = {V(1, 0, 0), V(0, 0, 1), V(0, 1, 0), V(1, 0, 0), V(0, 0, 1), V(0, 1, 0)};
  const int n = 8;
  for (int f = 0; f < 6; ++f)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        b.rect("white", o[f] + du[f] * (double(i) / n) + dv[f] * (double(j) / n), du[f] / double(n),
               dv[f] / double(n));
  Scene scene = loadScene(b.write("export-cluster-room"));
  SolverOptions opt;
  opt.eps = 1e-3;
  opt.minArea = 1e-4;
  Solver solver(scene, opt);
  solver.solve();
  Diagnostics diag = analyze(solver, checkScene(scene));
  REQUIRE(!solver.clusterLinks().empty());
  // A patch that stayed one leaf: the links it gathers are all of its links, and in a closed
  // room their form factors sum to 1
  const Hierarchy &h = solver.hierarchy();
  uint32_t patch = kInvalidId;
  for (uint32_t p = 1; p < h.patchCount() && patch == kInvalidId; ++p)
    if (h[p].isLeaf() && solver.clusterLinkCount(p) > 0) patch = p;
  REQUIRE(patch != kInvalidId);
  const LinkSelection sel = selectLinks(solver, "patch:" + std::to_string(patch));
  CHECK(sel.clusterLinks.size() == solver.clusterLinkCount(patch));
  CHECK(sel.links.size() == solver.linkEnd(patch) - solver.linkBegin(patch));
  const std::string path = tmp("cluster-links.ply");
  writeLinks(diag, sel, path, true);
  Ply ply = readAsciiPly(path);
  REQUIRE(ply.rows["edge"].size() == sel.size());
  double F = 0.0, Fclusters = 0.0;
  std::multiset<uint32_t> nodesInFile, nodes;
  for (size_t i = 0; i < sel.size(); ++i) {
    CHECK(ply.get("edge", i, "receiver") == patch);
    F += ply.get("edge", i, "form_factor");
    if (ply.get("edge", i, "cluster") == 1) {
      Fclusters += ply.get("edge", i, "form_factor");
      const uint32_t node = uint32_t(ply.get("edge", i, "source"));
      nodesInFile.insert(node);
      CHECK(ply.get("edge", i, "source_patches") == solver.clusters()[node].count);
      V c(ply.get("vertex", 2 * i + 1, "x"), ply.get("vertex", 2 * i + 1, "y"),
          ply.get("vertex", 2 * i + 1, "z"));
      CHECK(glm::length(c - solver.clusters()[node].center) < 1e-5);
    }
  }
  for (uint32_t k : sel.clusterLinks) nodes.insert(solver.clusterLinks()[k].source);
  CHECK(nodesInFile == nodes);
  MESSAGE("patch " << patch << ": " << sel.links.size() << " links, " << sel.clusterLinks.size()
                   << " cluster links, F sum " << F << " of which cluster links " << Fclusters);
  CHECK(F == doctest::Approx(1.0).epsilon(5e-3));
  CHECK(Fclusters > 0.01);
  // The OBJ form: one l line per link
  writeLinks(diag, sel, tmp("cluster-links.obj"));
  std::ifstream obj(tmp("cluster-links.obj"));
  size_t lines = 0, clusterComments = 0;
  for (std::string line; std::getline(obj, line);) {
    lines += line.rfind("l ", 0) == 0;
    clusterComments += line.rfind("# cluster_link ", 0) == 0;
  }
  CHECK(lines == sel.size());
  CHECK(clusterComments == sel.clusterLinks.size());
}

TEST_CASE("wireframe edges line up with the exported mesh") {
  const Solved &s = solved();
  std::string path = tmp("wire.ply");
  writeMeshPLY(*s.diag, path, true);
  Ply ply = readAsciiPly(path);
  auto tris = readTriangles(path, ply.rows["vertex"].size());
  // Leaf edges of the floor (patch 0): triangle edges with one triangle, or two of different leaves
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edgeLeaves;
  for (size_t t = 0; t < tris.size(); ++t) {
    if (ply.get("face", t, "patch") != 0) continue;
    for (int k = 0; k < 3; ++k) {
      uint32_t a = tris[t][k], b = tris[t][(k + 1) % 3];
      edgeLeaves[{std::min(a, b), std::max(a, b)}].push_back(
          uint32_t(ply.get("face", t, "element")));
    }
  }
  // Looking straight down at the floor from below the blocker
  Camera cam;
  cam.eye = V(0.0, 0.45, 0.0);
  cam.target = V(0.0, 0.0, 0.0);
  cam.up = V(0.0, 0.0, -1.0);
  cam.vfovDeg = 100.0;
  PinholeCamera camera(cam, 400, 400);
  DiagImage img = renderDiagnosticView(*s.diag, camera, DiagView::Wireframe);
  CHECK(img.image.width == 400);
  auto pos = [&](uint32_t v) {
    return V(ply.get("vertex", v, "x"), ply.get("vertex", v, "y"), ply.get("vertex", v, "z"));
  };
  size_t tested = 0, onEdge = 0;
  for (const auto &[edge, leaves] : edgeLeaves) {
    bool leafEdge = leaves.size() == 1 || leaves[0] != leaves[1];
    if (!leafEdge) continue;
    auto r = camera.project(0.5 * (pos(edge.first) + pos(edge.second)));
    if (!r || r->x < 1 || r->y < 1 || r->x >= 399 || r->y >= 399) continue;
    int x = int(r->x), y = int(r->y);
    if (img.element[size_t(y) * 400 + size_t(x)] == kInvalidId) continue;
    if (s.solver->hierarchy()[img.element[size_t(y) * 400 + size_t(x)]].patch != 0) continue;
    ++tested;
    onEdge += img.edge[size_t(y) * 400 + size_t(x)];
  }
  CHECK(tested >= 20);
  CHECK(onEdge == tested);
  // And most pixels are not edges
  size_t edges = 0;
  for (uint8_t e : img.edge) edges += e;
  CHECK(edges < img.edge.size() / 2);
  // False-colour views render with a legend
  DiagImage depth = renderDiagnosticView(*s.diag, camera, DiagView::Depth);
  CHECK(depth.image.width > 400);
  DiagImage err = renderDiagnosticView(*s.diag, camera, DiagView::Error);
  CHECK(err.image.width > 400);
}
