// glTF 2.0 export of the leaf mesh (.gltf + .bin, or .glb).
#include "export/export.h"

#include "gltf/gltf.h"
#include "image/png.h"

namespace hrad {

void writeGLTF(const Diagnostics &d, const std::string &path) {
  const Solver &s = *d.solver;
  const Scene &scene = s.scene();
  const LeafMesh &m = d.mesh;

  // Binary payload: one buffer view per attribute, all patches back to back
  std::string positions, normals, colors, indices;
  for (size_t v = 0; v < m.positions.size(); ++v) {
    gltf::appendFloats(positions, m.positions[v]);
    gltf::appendFloats(normals, m.normals[v]);
    const RGB &c = m.colors[v];
    gltf::appendFloats(colors, Vec3(srgbDecode(c.r), srgbDecode(c.g), srgbDecode(c.b)));
  }
  for (const LeafMesh::Part &part : m.parts)
    for (uint32_t t = part.firstTriangle; t < part.firstTriangle + part.triangleCount; ++t)
      for (uint32_t v : m.triangles[t]) gltf::appendU32(indices, v - part.firstVertex);
  gltf::Buffer buffer;
  for (auto [data, target] : {std::pair{&positions, gltf::kArrayBuffer},
                              {&normals, gltf::kArrayBuffer},
                              {&colors, gltf::kArrayBuffer},
                              {&indices, gltf::kElementArrayBuffer}})
    buffer.addView(*data, target);

  using json = gltf::json;
  json accessors = json::array(), meshes = json::array(), nodes = json::array();
  json sceneNodes = json::array();
  for (const LeafMesh::Part &part : m.parts) {
    if (part.triangleCount == 0) continue;
    const Patch &P = scene.patches[part.patch];
    size_t a = accessors.size();
    auto vec3s = [&](size_t view) {
      return gltf::accessor(view, size_t(part.firstVertex) * 12, gltf::kFloat, part.vertexCount,
                            "VEC3");
    };
    accessors.push_back(buffer.positions(0, part.firstVertex, part.vertexCount));
    accessors.push_back(vec3s(1));
    accessors.push_back(vec3s(2));
    accessors.push_back(gltf::accessor(3, size_t(part.firstTriangle) * 12, gltf::kUnsignedInt,
                                       size_t(part.triangleCount) * 3, "SCALAR"));
    std::string name = scene.objects[P.object] + "#" + std::to_string(part.patch);
    meshes.push_back(gltf::triangleMesh(
        name, {{"POSITION", a}, {"NORMAL", a + 1}, {"COLOR_0", a + 2}}, a + 3, P.material));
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
    materials.push_back(gltf::unlitMaterial(mat.name, RGB(1.0), mat.reflectance, mat.emission));

  json doc = gltf::document("hrad", {{"scene", scene.path}, {"display_scale", d.displayScale}},
                            "hrad solution", sceneNodes);
  doc["nodes"] = nodes;
  doc["meshes"] = meshes;
  doc["materials"] = materials;
  doc["accessors"] = accessors;
  gltf::write(doc, buffer, path);
}

}  // namespace hrad
