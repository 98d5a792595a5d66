// The files of hrad bake: EXR and PNG pages, the glTF scene using them, and the JSON manifest.
#include "bake/bake.h"

#include "core/atomic_file.h"
#include "core/error.h"
#include "image/exr.h"
#include "image/png.h"
#include "mesh/polygon2d.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

namespace hrad {

namespace {

using json = nlohmann::json;

constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kLinear = 9729, kLinearMipmapLinear = 9987, kClampToEdge = 33071;

template <typename V>
void appendFloats(std::string &bin, const V &v) {
  for (int k = 0; k < V::length(); ++k) {
    float f = float(v[k]);
    bin.append(reinterpret_cast<const char *>(&f), sizeof f);
  }
}

void padTo4(std::string &s) {
  while (s.size() % 4) s += '\0';
}

json vec(const Vec3 &v) {
  return {v.x, v.y, v.z};
}

// One exposure for all pages, from the log-average of their covered texels
double sharedExposure(const LightMap &map) {
  Image all;
  for (size_t p = 0; p < map.pages.size(); ++p)
    for (size_t t = 0; t < map.state[p].size(); ++t)
      if (map.state[p][t] == kTexelCovered)
        all.rgb.insert(all.rgb.end(), &map.pages[p].rgb[3 * t], &map.pages[p].rgb[3 * t + 3]);
  all.width = int(all.rgb.size() / 3), all.height = all.width > 0 ? 1 : 0;
  ToneMap tm;
  tm.autoExposure = true;
  return exposureScale(all, tm);
}

std::string pageName(size_t page, const char *ext) {
  return "page_" + std::to_string(page) + ext;
}

void writeGLTF(const LightMap &map, const Solver &solver, const std::filesystem::path &dir) {
  const Scene &scene = solver.scene();
  const Atlas &atlas = map.atlas;

  // Per patch: a triangle list (unindexed corners) with both UV sets
  std::string positions, normals, uv0, uv1, indices;
  struct Part {
    uint32_t patch, first, count;
    Vec3 lo, hi;
  };
  std::vector<Part> parts;
  uint32_t corner = 0;
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const Patch &P = scene.patches[p];
    Part part{p, corner, 0, Vec3(std::numeric_limits<double>::infinity()),
              Vec3(-std::numeric_limits<double>::infinity())};
    for (const mesh::Triangle2 &tri : mesh::triangulatePolygon(P.polygon))
      for (const Vec2 &q : tri) {
        Vec3 x = P.to3D(q);
        Vec3 f = Vec3(glm::vec3(x));
        part.lo = glm::min(part.lo, f), part.hi = glm::max(part.hi, f);
        appendFloats(positions, x);
        appendFloats(normals, P.normal);
        appendFloats(uv0, q);
        appendFloats(uv1, atlas.uv(p, x));
        uint32_t local = corner - part.first;
        indices.append(reinterpret_cast<const char *>(&local), 4);
        ++corner;
      }
    part.count = corner - part.first;
    if (part.count > 0) parts.push_back(part);
  }
  std::string bin;
  json views = json::array();
  for (auto [data, target] : {std::pair{&positions, kArrayBuffer},
                              {&normals, kArrayBuffer},
                              {&uv0, kArrayBuffer},
                              {&uv1, kArrayBuffer},
                              {&indices, kElementArrayBuffer}}) {
    views.push_back({{"buffer", 0},
                     {"byteOffset", bin.size()},
                     {"byteLength", data->size()},
                     {"target", target}});
    bin += *data;
    padTo4(bin);
  }

  // Materials: one per (page, scene material) pair, created on first use
  const bool irradiance = map.options.quantity == BakeQuantity::Irradiance;
  json materials = json::array();
  std::map<std::pair<int, uint32_t>, size_t> materialIndex;
  auto materialFor = [&](int page, uint32_t m) {
    auto [it, inserted] = materialIndex.try_emplace({page, m}, materials.size());
    if (!inserted) return it->second;
    const Material &mat = scene.materials[m];
    RGB factor = irradiance ? glm::clamp(mat.reflectance, 0.0, 1.0) : RGB(1.0);
    materials.push_back({{"name", mat.name + "@page_" + std::to_string(page)},
                         {"pbrMetallicRoughness",
                          {{"baseColorFactor", {factor.r, factor.g, factor.b, 1.0}},
                           {"baseColorTexture", {{"index", page}, {"texCoord", 1}}},
                           {"metallicFactor", 0.0},
                           {"roughnessFactor", 1.0}}},
                         {"extensions", {{"KHR_materials_unlit", json::object()}}},
                         {"extras",
                          {{"reflectance", vec(mat.reflectance)},
                           {"emission", vec(mat.emission)},
                           {"lightmap_page", pageName(size_t(page), ".exr")}}}});
    return it->second;
  };

  json accessors = json::array(), meshes = json::array(), nodes = json::array();
  json sceneNodes = json::array();
  for (const Part &part : parts) {
    const Patch &P = scene.patches[part.patch];
    size_t a = accessors.size();
    auto accessor = [&](int view, int bytes, const char *type) {
      return json{{"bufferView", view},
                  {"byteOffset", size_t(part.first) * size_t(bytes)},
                  {"componentType", kFloat},
                  {"count", part.count},
                  {"type", type}};
    };
    json pos = accessor(0, 12, "VEC3");
    pos["min"] = vec(part.lo);
    pos["max"] = vec(part.hi);
    accessors.push_back(pos);
    accessors.push_back(accessor(1, 12, "VEC3"));
    accessors.push_back(accessor(2, 8, "VEC2"));
    accessors.push_back(accessor(3, 8, "VEC2"));
    accessors.push_back({{"bufferView", 4},
                         {"byteOffset", size_t(part.first) * 4},
                         {"componentType", kUnsignedInt},
                         {"count", part.count},
                         {"type", "SCALAR"}});
    const uint32_t chart = atlas.chartOf[part.patch];
    const int page = atlas.charts[chart].page;
    std::string name = scene.objects[P.object] + "#" + std::to_string(part.patch);
    meshes.push_back(
        {{"name", name},
         {"primitives",
          {{{"attributes",
             {{"POSITION", a}, {"NORMAL", a + 1}, {"TEXCOORD_0", a + 2}, {"TEXCOORD_1", a + 3}}},
            {"indices", a + 4},
            {"material", materialFor(page, P.material)},
            {"mode", 4}}}}});
    sceneNodes.push_back(nodes.size());
    nodes.push_back({{"name", name},
                     {"mesh", meshes.size() - 1},
                     {"extras", {{"patch", part.patch}, {"chart", chart}, {"page", page}}}});
  }

  json images = json::array(), textures = json::array();
  for (size_t p = 0; p < map.pages.size(); ++p) {
    images.push_back({{"uri", pageName(p, ".png")}, {"mimeType", "image/png"}});
    textures.push_back({{"sampler", 0}, {"source", p}});
  }
  json doc = {
      {"asset",
       {{"version", "2.0"},
        {"generator", "hrad bake"},
        {"extras",
         {{"scene", scene.path},
          {"quantity", bakeQuantityName(map.options.quantity)},
          {"note",
           "glTF cannot reference EXR: the textures are the tone-mapped PNG previews; the linear "
           "values are in the page_<k>.exr files (see manifest.json)"}}}}},
      {"extensionsUsed", {"KHR_materials_unlit"}},
      {"scene", 0},
      {"scenes", {{{"name", "hrad light map"}, {"nodes", sceneNodes}}}},
      {"nodes", nodes},
      {"meshes", meshes},
      {"materials", materials},
      {"textures", textures},
      {"images", images},
      {"samplers",
       {{{"magFilter", kLinear},
         {"minFilter", kLinearMipmapLinear},
         {"wrapS", kClampToEdge},
         {"wrapT", kClampToEdge}}}},
      {"accessors", accessors},
      {"bufferViews", views},
      {"buffers", {{{"byteLength", bin.size()}, {"uri", "scene.bin"}}}}};
  writeFileAtomically((dir / "scene.bin").string(), [&](std::ostream &out) { out << bin; }, true);
  writeFileAtomically((dir / "scene.gltf").string(),
                      [&](std::ostream &out) { out << doc.dump(1) << '\n'; });
}

void writeManifest(const LightMap &map, const Solver &solver, const std::filesystem::path &dir,
                   double pngScale) {
  const Scene &scene = solver.scene();
  const Atlas &atlas = map.atlas;
  json pages = json::array(), charts = json::array(), patches = json::array();
  for (size_t p = 0; p < map.pages.size(); ++p)
    pages.push_back(
        {{"exr", pageName(p, ".exr")}, {"png", pageName(p, ".png")}, {"size", atlas.pageSizes[p]}});
  auto rect = [&](uint32_t chart, const Bounds2 &b) {
    const int side = atlas.pageSizes[size_t(atlas.charts[chart].page)];
    Vec2 a = atlas.toPage(chart, Vec2(b.lo.x, b.hi.y)),
         z = atlas.toPage(chart, Vec2(b.hi.x, b.lo.y));
    return json{
        {"texels", {{"x", a.x}, {"y", a.y}, {"w", z.x - a.x}, {"h", z.y - a.y}}},
        {"uv", {{"u0", a.x / side}, {"v0", a.y / side}, {"u1", z.x / side}, {"v1", z.y / side}}}};
  };
  for (uint32_t ci = 0; ci < atlas.charts.size(); ++ci) {
    const Chart &c = atlas.charts[ci];
    Bounds2 full;
    full.extend(c.bounds.lo);
    full.extend(c.bounds.lo + Vec2(c.width, c.height) * atlas.texelSize);
    json j = rect(ci, full);
    j["chart"] = ci;
    j["name"] = chartName(scene, c);
    j["page"] = c.page;
    j["patches"] = c.patches;
    j["material"] = scene.materials[c.material].name;
    j["frame"] = {{"origin", vec(c.origin)},
                  {"tangent", vec(c.tangent)},
                  {"bitangent", vec(c.bitangent)},
                  {"normal", vec(c.normal)}};
    charts.push_back(j);
  }
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const uint32_t ci = atlas.chartOf[p];
    const Chart &c = atlas.charts[ci];
    Bounds2 b;
    for (const Vec3 &v : scene.patches[p].vertices) b.extend(c.to2D(v));
    json j = rect(ci, b);
    j["patch"] = p;
    j["object"] = scene.objects[scene.patches[p].object];
    j["chart"] = ci;
    j["page"] = c.page;
    patches.push_back(j);
  }
  json doc = {{"version", 1},
              {"generator", "hrad bake"},
              {"scene", scene.path},
              {"quantity", bakeQuantityName(map.options.quantity)},
              {"mode", bakeModeName(map.options.mode)},
              {"units",
               {{"length", "scene units"},
                {"value", "W/m^2 (linear, in the EXR pages)"},
                {"texel_rect", "page texels, x right, y down from the top-left corner"}}},
              {"texel_size", atlas.texelSize},
              {"padding", atlas.padding},
              {"png_scale", pngScale},
              {"pages", pages},
              {"charts", charts},
              {"patches", patches}};
  writeFileAtomically((dir / "manifest.json").string(),
                      [&](std::ostream &out) { out << doc.dump(1) << '\n'; });
}

}  // namespace

std::vector<std::string> writeLightMap(const LightMap &map, const Solver &solver,
                                       const std::string &dir) {
  const std::filesystem::path d(dir);
  std::error_code ec;
  std::filesystem::create_directories(d, ec);
  if (ec || !std::filesystem::is_directory(d))
    throw Error(FileLoc{dir}, "cannot create the output directory: " + ec.message());
  std::vector<std::string> written;
  const double scale = sharedExposure(map);
  ToneMap tm;
  tm.exposureEV = std::log2(scale);
  for (size_t p = 0; p < map.pages.size(); ++p) {
    written.push_back((d / pageName(p, ".exr")).string());
    writeEXR(written.back(), map.pages[p], true);
    written.push_back((d / pageName(p, ".png")).string());
    writePNG(written.back(), map.pages[p], tm);
  }
  writeGLTF(map, solver, d);
  written.push_back((d / "scene.gltf").string());
  written.push_back((d / "scene.bin").string());
  writeManifest(map, solver, d, scale);
  written.push_back((d / "manifest.json").string());
  return written;
}

}  // namespace hrad
