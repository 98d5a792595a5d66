// glTF 2.0 export of the leaf mesh (.gltf + .bin, or .glb).
#include "export/export.h"

#include "core/atomic_file.h"
#include "image/png.h"

#include <nlohmann/json.hpp>

#include <cstring>
#include <filesystem>

namespace hrad {

namespace {

using json = nlohmann::json;

constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

void appendFloats(std::string &bin, const Vec3 &v) {
  float f[3] = {float(v.x), float(v.y), float(v.z)};
  bin.append(reinterpret_cast<const char *>(f), sizeof f);
}

void padTo4(std::string &s, char fill) {
  while (s.size() % 4) s += fill;
}

}  // namespace

void writeGLTF(const Diagnostics &d, const std::string &path) {
  const Solver &s = *d.solver;
  const Scene &scene = s.scene();
  const LeafMesh &m = d.mesh;
  const std::filesystem::path fsPath(path);
  std::string ext = fsPath.extension().string();
  for (char &c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  const bool glb = ext == ".glb";

  // Binary payload: one buffer view per attribute, all patches back to back
  std::string positions, normals, colors, indices;
  for (size_t v = 0; v < m.positions.size(); ++v) {
    appendFloats(positions, m.positions[v]);
    appendFloats(normals, m.normals[v]);
    const RGB &c = m.colors[v];
    appendFloats(colors, Vec3(srgbDecode(c.r), srgbDecode(c.g), srgbDecode(c.b)));
  }
  for (const LeafMesh::Part &part : m.parts)
    for (uint32_t t = part.firstTriangle; t < part.firstTriangle + part.triangleCount; ++t)
      for (uint32_t v : m.triangles[t]) {
        uint32_t local = v - part.firstVertex;
        indices.append(reinterpret_cast<const char *>(&local), 4);
      }
  std::string bin;
  json views = json::array();
  for (auto [data, target] : {std::pair{&positions, kArrayBuffer},
                              {&normals, kArrayBuffer},
                              {&colors, kArrayBuffer},
                              {&indices, kElementArrayBuffer}}) {
    views.push_back({{"buffer", 0},
                     {"byteOffset", bin.size()},
                     {"byteLength", data->size()},
                     {"target", target}});
    bin += *data;
    padTo4(bin, '\0');
  }

  json accessors = json::array(), meshes = json::array(), nodes = json::array();
  json sceneNodes = json::array();
  for (const LeafMesh::Part &part : m.parts) {
    if (part.triangleCount == 0) continue;
    const Patch &P = scene.patches[part.patch];
    Vec3 lo(std::numeric_limits<double>::infinity()), hi(-lo);
    for (uint32_t v = part.firstVertex; v < part.firstVertex + part.vertexCount; ++v) {
      Vec3 f = Vec3(glm::vec3(m.positions[v]));  // bounds of the stored floats
      lo = glm::min(lo, f), hi = glm::max(hi, f);
    }
    size_t a = accessors.size();
    auto vec3Accessor = [&](int view) {
      return json{{"bufferView", view},
                  {"byteOffset", size_t(part.firstVertex) * 12},
                  {"componentType", kFloat},
                  {"count", part.vertexCount},
                  {"type", "VEC3"}};
    };
    json pos = vec3Accessor(0);
    pos["min"] = {float(lo.x), float(lo.y), float(lo.z)};
    pos["max"] = {float(hi.x), float(hi.y), float(hi.z)};
    accessors.push_back(pos);
    accessors.push_back(vec3Accessor(1));
    accessors.push_back(vec3Accessor(2));
    accessors.push_back({{"bufferView", 3},
                         {"byteOffset", size_t(part.firstTriangle) * 12},
                         {"componentType", kUnsignedInt},
                         {"count", size_t(part.triangleCount) * 3},
                         {"type", "SCALAR"}});
    std::string name = scene.objects[P.object] + "#" + std::to_string(part.patch);
    meshes.push_back({{"name", name},
                      {"primitives",
                       {{{"attributes", {{"POSITION", a}, {"NORMAL", a + 1}, {"COLOR_0", a + 2}}},
                         {"indices", a + 3},
                         {"material", P.material},
                         {"mode", 4}}}}});
    sceneNodes.push_back(nodes.size());
    nodes.push_back({{"name", name},
                     {"mesh", meshes.size() - 1},
                     {"extras",
                      {{"patch", part.patch},
                       {"object", scene.objects[P.object]},
                       {"face", P.face},
                       {"material", scene.materials[P.material].name},
                       {"flagged", d.flagged[part.patch] != 0},
                       {"findings", d.findingCodes[part.patch]}}}});
  }

  json materials = json::array();
  for (const Material &mat : scene.materials)
    materials.push_back(
        {{"name", mat.name},
         {"pbrMetallicRoughness",
          {{"baseColorFactor", {1.0, 1.0, 1.0, 1.0}},
           {"metallicFactor", 0.0},
           {"roughnessFactor", 1.0}}},
         {"extensions", {{"KHR_materials_unlit", json::object()}}},
         {"extras",
          {{"reflectance", {mat.reflectance.r, mat.reflectance.g, mat.reflectance.b}},
           {"emission", {mat.emission.r, mat.emission.g, mat.emission.b}}}}});

  json buffer = {{"byteLength", bin.size()}};
  const std::string binName = fsPath.stem().string() + ".bin";
  if (!glb) buffer["uri"] = binName;
  json doc = {{"asset",
               {{"version", "2.0"},
                {"generator", "hrad"},
                {"extras", {{"scene", scene.path}, {"display_scale", d.displayScale}}}}},
              {"extensionsUsed", {"KHR_materials_unlit"}},
              {"scene", 0},
              {"scenes", {{{"name", "hrad solution"}, {"nodes", sceneNodes}}}},
              {"nodes", nodes},
              {"meshes", meshes},
              {"materials", materials},
              {"accessors", accessors},
              {"bufferViews", views},
              {"buffers", {buffer}}};

  if (!glb) {
    writeFileAtomically((fsPath.parent_path() / binName).string(),
                        [&](std::ostream &out) { out << bin; }, true);
    writeFileAtomically(path, [&](std::ostream &out) { out << doc.dump(1) << '\n'; });
    return;
  }
  // GLB: 12-byte header, JSON chunk padded with spaces, BIN chunk padded with zeros
  std::string text = doc.dump();
  padTo4(text, ' ');
  auto u32 = [](std::string &out, uint32_t v) {
    out.append(reinterpret_cast<const char *>(&v), 4);
  };
  std::string file;
  u32(file, 0x46546C67u);
  u32(file, 2);
  u32(file, uint32_t(12 + 8 + text.size() + 8 + bin.size()));
  u32(file, uint32_t(text.size()));
  u32(file, 0x4E4F534Au);
  file += text;
  u32(file, uint32_t(bin.size()));
  u32(file, 0x004E4942u);
  file += bin;
  writeFileAtomically(
      path, [&](std::ostream &out) { out << file; }, true);
}

}  // namespace hrad
