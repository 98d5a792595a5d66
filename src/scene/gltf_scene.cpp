// glTF 2.0 scenes (docs/scene-format.md#gltf): the node hierarchy of the default scene with its
// transforms, triangle primitives, materials, perspective cameras and KHR_lights_punctual lights,
// read from the checked document of gltf_reader.cpp into the loader's model.
#include "scene/gltf_load.h"

#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

namespace hrad::detail {
namespace {

namespace fs = std::filesystem;
using Mat4 = glm::dmat4;

// Extensions whose meaning hrad reads or may ignore without changing the geometry
const std::set<std::string> kKnownExtensions = {
    "KHR_lights_punctual",        "KHR_materials_emissive_strength",
    "KHR_texture_transform",      "KHR_materials_unlit",
    "KHR_materials_ior",          "KHR_materials_specular",
    "KHR_materials_clearcoat",    "KHR_materials_sheen",
    "KHR_materials_transmission", "KHR_materials_volume",
    "KHR_materials_iridescence",  "KHR_materials_anisotropy",
    "KHR_texture_basisu",         "EXT_texture_webp",
    "KHR_materials_variants"};

bool finite(const std::vector<double> &v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

const tinygltf::Value *extensionMember(const tinygltf::ExtensionMap &ext, const char *name,
                                       const char *key) {
  auto it = ext.find(name);
  if (it == ext.end() || !it->second.IsObject() || !it->second.Has(key)) return nullptr;
  return &it->second.Get(key);
}

class GltfReader {
 public:
  GltfReader(Loader &loader, const std::string &path, const tinygltf::Model &doc)
      : loader_(loader), path_(path), doc_(doc), loc_{path} {}

  GltfModel run() {
    checkExtensions();
    materials_.assign(doc_.materials.size(), std::nullopt);
    traverse();
    reportSkipped();
    if (out_.faces.empty())
      loader_.warn("no-faces", "this glTF file has no triangles in its scene", loc_);
    return std::move(out_);
  }

 private:
  [[noreturn]] void fail(const std::string &message) const { throw Error(loc_, message); }

  void checkExtensions() {
    for (const std::string &e : doc_.extensionsRequired)
      if (!kKnownExtensions.count(e))
        fail("the file requires the extension " + inQuotes(e) +
             ", which hrad does not read (e.g. compressed geometry: decompress it first)");
    for (const std::string &e : doc_.extensionsUsed)
      if (!kKnownExtensions.count(e) && ignoredExtensions_.insert(e).second)
        loader_.diagnose(Severity::Info, "ignored-extension",
                         "glTF extension " + inQuotes(e) + " is not read; it is ignored", loc_);
  }

  // ---- nodes ----------------------------------------------------------------------------------

  Mat4 localMatrix(size_t n) const {
    const tinygltf::Node &node = doc_.nodes[n];
    const std::string what = gltfObject("nodes", n, node.name);
    if (!finite(node.matrix) || !finite(node.rotation) || !finite(node.scale) ||
        !finite(node.translation))
      fail(what + ": its transform has a number that is not finite");
    if (node.matrix.size() == 16) return glm::make_mat4(node.matrix.data());
    Mat4 m(1.0);
    if (node.translation.size() == 3)
      m = glm::translate(m, Vec3(node.translation[0], node.translation[1], node.translation[2]));
    if (node.rotation.size() == 4) {
      glm::dquat q(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
      const double len = glm::length(q);
      if (!(len > 0.0)) fail(what + ": \"rotation\" is the zero quaternion");
      m = m * glm::mat4_cast(q / len);
    }
    if (node.scale.size() == 3)
      m = glm::scale(m, Vec3(node.scale[0], node.scale[1], node.scale[2]));
    return m;
  }

  // The nodes of the default scene (or of the first; or every root node when there is no
  // scene), depth first with their world transforms
  void traverse() {
    std::vector<int> roots;
    if (!doc_.scenes.empty()) {
      const size_t s = doc_.defaultScene >= 0 ? size_t(doc_.defaultScene) : 0;
      roots = doc_.scenes[s].nodes;
    } else {
      std::vector<bool> child(doc_.nodes.size(), false);
      for (const tinygltf::Node &node : doc_.nodes)
        for (int c : node.children) child[size_t(c)] = true;
      for (size_t n = 0; n < doc_.nodes.size(); ++n)
        if (!child[n]) roots.push_back(int(n));
    }
    std::vector<bool> seen(doc_.nodes.size(), false);
    std::vector<std::pair<size_t, Mat4>> stack;
    for (auto it = roots.rbegin(); it != roots.rend(); ++it)
      stack.push_back({size_t(*it), Mat4(1.0)});
    size_t visited = 0;
    while (!stack.empty()) {
      auto [n, parent] = stack.back();
      stack.pop_back();
      const tinygltf::Node &node = doc_.nodes[n];
      if (seen[n])
        fail(gltfObject("nodes", n, node.name) +
             " is reached twice from the scene (a cycle, or a node with two parents)");
      seen[n] = true;
      if (++visited % 1024 == 0) loader_.poll();
      const Mat4 world = parent * localMatrix(n);
      if (node.mesh >= 0) addMesh(size_t(node.mesh), world, node.name);
      if (node.camera >= 0) addCamera(size_t(node.camera), world, n);
      if (const tinygltf::Value *light =
              extensionMember(node.extensions, "KHR_lights_punctual", "light"))
        addLight(*light, world, n);
      if (node.skin >= 0) ++skinned_;
      for (auto c = node.children.rbegin(); c != node.children.rend(); ++c)
        stack.push_back({size_t(*c), world});
    }
  }

  // ---- meshes ---------------------------------------------------------------------------------

  const tinygltf::Accessor &accessorOf(int a) const { return doc_.accessors[size_t(a)]; }

  void requireType(int a, const std::string &what, int type,
                   std::initializer_list<int> componentTypes, bool normalizedIntegers) const {
    const tinygltf::Accessor &acc = accessorOf(a);
    static const std::pair<int, const char *> kTypes[] = {
        {TINYGLTF_TYPE_SCALAR, "SCALAR"}, {TINYGLTF_TYPE_VEC2, "VEC2"},
        {TINYGLTF_TYPE_VEC3, "VEC3"},     {TINYGLTF_TYPE_VEC4, "VEC4"},
        {TINYGLTF_TYPE_MAT2, "MAT2"},     {TINYGLTF_TYPE_MAT3, "MAT3"},
        {TINYGLTF_TYPE_MAT4, "MAT4"}};
    auto typeName = [&](int t) -> std::string {
      for (const auto &[k, n] : kTypes)
        if (k == t) return n;
      return "?";
    };
    const bool typeOk = acc.type == type;
    bool componentOk = false;
    for (int c : componentTypes)
      componentOk |= acc.componentType == c &&
                     (c == TINYGLTF_COMPONENT_TYPE_FLOAT || !normalizedIntegers || acc.normalized);
    if (!typeOk || !componentOk)
      fail(what + ", " + gltfObject("accessors", size_t(a), acc.name) + ": expected a " +
           typeName(type) + " accessor of " + componentList(componentTypes, normalizedIntegers) +
           ", got " + typeName(acc.type) + " of componentType " +
           std::to_string(acc.componentType) + (acc.normalized ? " (normalized)" : ""));
  }

  static std::string componentList(std::initializer_list<int> types, bool normalized) {
    std::string s;
    for (int c : types) {
      const char *n = c == TINYGLTF_COMPONENT_TYPE_FLOAT            ? "FLOAT"
                      : c == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE  ? "UNSIGNED_BYTE"
                      : c == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? "UNSIGNED_SHORT"
                                                                    : "UNSIGNED_INT";
      s += (s.empty() ? "" : ", ") + std::string(n);
      if (normalized && c != TINYGLTF_COMPONENT_TYPE_FLOAT) s += " (normalized)";
    }
    return s;
  }

  // The triangles of a primitive as vertex indices, by its mode
  std::vector<std::array<uint32_t, 3>> triangles(const tinygltf::Primitive &prim, size_t vertices,
                                                 const std::string &what) const {
    std::vector<uint32_t> idx;
    if (prim.indices >= 0) {
      requireType(prim.indices, what + ": indices", TINYGLTF_TYPE_SCALAR,
                  {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                   TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
                  false);
      const std::vector<double> raw = readAccessor(doc_, size_t(prim.indices));
      idx.reserve(raw.size());
      for (size_t i = 0; i < raw.size(); ++i) {
        if (raw[i] >= double(vertices))
          fail(what + ": index " + std::to_string(i) + " of its indices, " +
               gltfObject("accessors", size_t(prim.indices), accessorOf(prim.indices).name) +
               ", is " + fmtNumber(raw[i]) + ", out of range (POSITION has " +
               std::to_string(vertices) + " vertices)");
        idx.push_back(uint32_t(raw[i]));
      }
    } else {
      idx.resize(vertices);
      for (size_t i = 0; i < vertices; ++i) idx[i] = uint32_t(i);
    }
    std::vector<std::array<uint32_t, 3>> tris;
    const int mode = prim.mode;
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      if (idx.size() % 3 != 0)
        fail(what + ": TRIANGLES with " + std::to_string(idx.size()) +
             " vertices, not a multiple of 3");
      for (size_t i = 0; i + 2 < idx.size(); i += 3)
        tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP || mode == TINYGLTF_MODE_TRIANGLE_FAN) {
      // strips alternate their winding; their degenerate joining triangles are dropped
      for (size_t i = 0; i + 2 < idx.size(); ++i) {
        std::array<uint32_t, 3> t = mode == TINYGLTF_MODE_TRIANGLE_FAN
                                        ? std::array<uint32_t, 3>{idx[i + 1], idx[i + 2], idx[0]}
                                    : i % 2 == 0
                                        ? std::array<uint32_t, 3>{idx[i], idx[i + 1], idx[i + 2]}
                                        : std::array<uint32_t, 3>{idx[i + 1], idx[i], idx[i + 2]};
        if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) tris.push_back(t);
      }
    } else {
      static const char *const kModes[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
      if (mode >= 0 && mode <= 3)
        fail(what + ": mode " + kModes[mode] +
             " is not a surface; hrad reads triangles (TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN)");
      fail(what + ": unknown primitive mode " + std::to_string(mode));
    }
    return tris;
  }

  void addMesh(size_t m, const Mat4 &world, const std::string &nodeName) {
    const tinygltf::Mesh &mesh = doc_.meshes[m];
    const std::string object = !nodeName.empty()    ? nodeName
                               : !mesh.name.empty() ? mesh.name
                                                    : "mesh" + std::to_string(m);
    const glm::dmat3 linear(world);
    const bool mirrors = glm::determinant(linear) < 0.0;
    if (!mesh.weights.empty()) ++morphed_;
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      loader_.poll();
      const tinygltf::Primitive &prim = mesh.primitives[p];
      const std::string what =
          gltfObject("meshes", m, mesh.name) + " primitives[" + std::to_string(p) + "]";
      auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) fail(what + ": no POSITION attribute");
      requireType(pos->second, what + ": POSITION", TINYGLTF_TYPE_VEC3,
                  {TINYGLTF_COMPONENT_TYPE_FLOAT}, false);
      const size_t vertices = accessorOf(pos->second).count;
      const auto tris = triangles(prim, vertices, what);
      if (tris.empty()) continue;

      uint32_t material = kInvalidId;
      const MaterialInfo *info = nullptr;
      if (prim.material >= 0) {
        info = &materialInfo(size_t(prim.material));
        if (info->hidden) {
          ++hiddenFaces_;
          continue;
        }
        material = info->id;
      } else {
        if (unmaterialled_++ == 0) firstUnmaterialled_ = what;
        material = loader_.defaultMaterial();
      }

      GltfModel &into = out_;
      if (into.positions.size() + vertices >= kInvalidId - 1 ||
          into.faces.size() + tris.size() >= kInvalidId - 1)
        fail(what + ": too many vertices or triangles in the scene");
      const auto base = uint32_t(into.positions.size());
      const std::vector<double> raw = readAccessor(doc_, size_t(pos->second));
      for (size_t v = 0; v < vertices; ++v) {
        const glm::dvec4 q = world * glm::dvec4(raw[3 * v], raw[3 * v + 1], raw[3 * v + 2], 1.0);
        into.positions.push_back(Vec3(q));
      }
      uint32_t uvBase = kInvalidId;
      const int set = info ? info->uvSet : 0;
      auto uv = prim.attributes.find("TEXCOORD_" + std::to_string(set));
      if (uv != prim.attributes.end() && accessorOf(uv->second).count == vertices) {
        requireType(uv->second, what + ": TEXCOORD_" + std::to_string(set), TINYGLTF_TYPE_VEC2,
                    {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                     TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
                    true);
        const std::vector<double> t = readAccessor(doc_, size_t(uv->second));
        uvBase = uint32_t(into.uvs.size());
        const glm::dmat3 &tt = info ? info->uvTransform : glm::dmat3(1.0);
        for (size_t v = 0; v < vertices; ++v) {
          const Vec3 g = tt * Vec3(t[2 * v], t[2 * v + 1], 1.0);
          into.uvs.push_back(Vec2(g.x, 1.0 - g.y));  // glTF's v runs down the image, hrad's up
        }
      } else if (uv != prim.attributes.end()) {
        fail(what + ": TEXCOORD_" + std::to_string(set) + " has " +
             std::to_string(accessorOf(uv->second).count) + " elements, POSITION " +
             std::to_string(vertices));
      }
      const uint32_t objectId = loader_.objectId(object);
      for (const auto &t : tris) {
        InputFace face;
        face.vertices = {base + t[0], base + t[1], base + t[2]};
        if (uvBase != kInvalidId) face.uvs = {uvBase + t[0], uvBase + t[1], uvBase + t[2]};
        if (mirrors) {
          std::reverse(face.vertices.begin(), face.vertices.end());
          std::reverse(face.uvs.begin(), face.uvs.end());
        }
        face.material = material;
        face.object = objectId;
        face.loc = loc_;
        into.faces.push_back(std::move(face));
      }
    }
  }

  // ---- materials ------------------------------------------------------------------------------

  struct MaterialInfo {
    uint32_t id = kInvalidId;
    bool hidden = false;  // MASK with a coverage below the cutoff everywhere: no faces
    int uvSet = 0;
    glm::dmat3 uvTransform{1.0};  // KHR_texture_transform, on glTF texture coordinates
  };

  std::string uniqueMaterialName(size_t i) {
    const std::string &given = doc_.materials[i].name;
    std::string name = given.empty() ? "material" + std::to_string(i) : given;
    if (!loader_.hasMaterial(name)) return name;
    for (int k = 2;; ++k) {
      std::string candidate = name + "#" + std::to_string(k);
      if (!loader_.hasMaterial(candidate)) return candidate;
    }
  }

  const MaterialInfo &materialInfo(size_t i) {
    if (!materials_[i]) materials_[i] = makeMaterial(i);
    return *materials_[i];
  }

  MaterialInfo makeMaterial(size_t i) {
    const tinygltf::Material &g = doc_.materials[i];
    const std::string what = gltfObject("materials", i, g.name);
    MaterialInfo info;
    Material m;
    m.name = uniqueMaterialName(i);
    m.loc = loc_;
    const std::vector<double> &base = g.pbrMetallicRoughness.baseColorFactor;
    if (base.size() != 4 || !finite(base)) fail(what + ": baseColorFactor needs 4 finite numbers");
    m.reflectance = RGB(base[0], base[1], base[2]);
    const tinygltf::TextureInfo &tex = g.pbrMetallicRoughness.baseColorTexture;
    if (tex.index >= 0) readBaseColorTexture(tex, what, m, info);
    // with a texture the factor multiplies it (the product is clamped to [0, 0.999] where the
    // texture is sampled, scene/texturing.h): the default factor 1 is no warning
    const bool inUnit = std::min({base[0], base[1], base[2]}) >= 0.0 &&
                        std::max({base[0], base[1], base[2]}) <= 1.0;
    if (!m.diffuseMap.present() || !inUnit) checkReflectance(loader_, m.reflectance, m.name, loc_);
    const double alpha = std::clamp(base[3], 0.0, 1.0);

    RGB emissive(0.0);
    if (!g.emissiveFactor.empty()) {
      if (g.emissiveFactor.size() != 3 || !finite(g.emissiveFactor))
        fail(what + ": emissiveFactor needs 3 finite numbers");
      emissive = RGB(g.emissiveFactor[0], g.emissiveFactor[1], g.emissiveFactor[2]);
    }
    double strength = 1.0;
    if (const tinygltf::Value *s =
            extensionMember(g.extensions, "KHR_materials_emissive_strength", "emissiveStrength")) {
      if (!s->IsNumber() || !std::isfinite(s->GetNumberAsDouble()) || s->GetNumberAsDouble() < 0.0)
        fail(what + ": KHR_materials_emissive_strength.emissiveStrength must be a number >= 0");
      strength = s->GetNumberAsDouble();
    }
    if (std::min({emissive.r, emissive.g, emissive.b}) < 0.0)
      fail(what + ": emissiveFactor must be >= 0");
    m.emission = emissive * strength;
    if (g.emissiveTexture.index >= 0 && m.isEmitter())
      loader_.diagnose(Severity::Warning, "ignored-texture",
                       "material " + inQuotes(m.name) +
                           ": its emissiveTexture is not read; the material emits emissiveFactor "
                           "x emissiveStrength uniformly",
                       loc_, m.name);
    m.twoSided = g.doubleSided;
    // KHR_materials_transmission: a thin-walled glass (no KHR_materials_volume is read) that
    // passes transmissionFactor of the light, tinted by the base colour, and reflects the rest
    // of it diffusely: the MTL dissolve's rule with d = 1 - transmissionFactor
    if (const tinygltf::Value *t =
            extensionMember(g.extensions, "KHR_materials_transmission", "transmissionFactor")) {
      const double f = t->IsNumber() ? t->GetNumberAsDouble() : -1.0;
      if (!(f >= 0.0 && f <= 1.0))
        fail(what + ": KHR_materials_transmission.transmissionFactor must be a number in [0, 1]");
      if (f > 0.0) {
        m.transmittance = f * glm::clamp(RGB(base[0], base[1], base[2]), RGB(0.0), RGB(1.0));
        m.reflectance = (1.0 - f) * m.reflectance;
        const RGB &tau = m.transmittance;
        loader_.diagnose(
            Severity::Info, "gltf-transmission",
            "material " + inQuotes(m.name) + ": KHR_materials_transmission " + fmtNumber(f) +
                " makes it thin glass passing (" + fmtNumber(tau.r) + ", " + fmtNumber(tau.g) +
                ", " + fmtNumber(tau.b) + ") and reflecting " + fmtNumber(1.0 - f) +
                " times its base colour" +
                (m.diffuseMap.present() ? " (the transmittance takes the factor, not the texture)"
                                        : ""),
            loc_, m.name, -1, f);
        const auto ext = g.extensions.find("KHR_materials_transmission");
        if (ext->second.IsObject() && ext->second.Has("transmissionTexture"))
          loader_.diagnose(Severity::Warning, "ignored-texture",
                           "material " + inQuotes(m.name) +
                               ": its transmissionTexture is not read; it passes "
                               "transmissionFactor uniformly",
                           loc_, m.name);
      }
    }

    if (g.alphaMode == "MASK" || g.alphaMode == "BLEND") {
      double cutoff = 0.5;
      if (g.alphaMode == "MASK") {
        if (!std::isfinite(g.alphaCutoff) || g.alphaCutoff < 0.0)
          fail(what + ": alphaCutoff must be a number >= 0");
        cutoff = g.alphaCutoff;
      } else {
        loader_.diagnose(Severity::Warning, "alpha-blend",
                         "material " + inQuotes(m.name) +
                             ": alphaMode BLEND is taken as MASK with alphaCutoff 0.5 (a "
                             "radiosity solution has no partial transparency)",
                         loc_, m.name);
      }
      // coverage = alpha x texture alpha < cutoff  <=>  texture alpha < cutoff / alpha
      if (alpha < cutoff && !m.diffuseMap.present()) {
        info.hidden = true;
        loader_.diagnose(Severity::Warning, "cut-out-material",
                         "material " + inQuotes(m.name) + ": alpha " + fmtNumber(alpha) +
                             " is below its cutoff " + fmtNumber(cutoff) +
                             " everywhere; its faces are left out",
                         loc_, m.name);
        return info;
      }
      if (m.diffuseMap.present()) {
        m.alphaFromDiffuse = true;
        m.alphaCutoff = alpha > 0.0 ? cutoff / alpha : std::numeric_limits<double>::infinity();
      }
    } else if (g.alphaMode != "OPAQUE") {
      fail(what + ": unknown alphaMode " + inQuotes(g.alphaMode) +
           " (expected OPAQUE, MASK or BLEND)");
    }
    info.id = loader_.addMaterial(std::move(m));
    return info;
  }

  // The base colour texture: its image (decoded once per image), coordinate set and transform
  void readBaseColorTexture(const tinygltf::TextureInfo &tex, const std::string &what, Material &m,
                            MaterialInfo &info) {
    readTextureInfo(tex, what, info);
    const tinygltf::Texture &t = doc_.textures[size_t(tex.index)];
    const std::string name = gltfObject("textures", size_t(tex.index), t.name);
    if (t.source < 0) {
      loader_.warn("missing-texture",
                   what + ": " + name +
                       " has no image hrad reads (an extension's source, e.g. KTX2 or WebP); "
                       "the material keeps its baseColorFactor",
                   loc_);
      return;
    }
    if (t.sampler >= 0 && size_t(t.sampler) < doc_.samplers.size()) {
      const tinygltf::Sampler &s = doc_.samplers[size_t(t.sampler)];
      if ((s.wrapS != TINYGLTF_TEXTURE_WRAP_REPEAT || s.wrapT != TINYGLTF_TEXTURE_WRAP_REPEAT) &&
          wrapNoted_++ == 0)
        loader_.diagnose(Severity::Info, "texture-wrap",
                         name +
                             ": its sampler's clamping or mirrored wrapping is read as "
                             "repeat (hrad wraps every texture so)",
                         loc_);
    }
    m.diffuseMap.texture = image(size_t(t.source));
  }

  int32_t image(size_t i) {
    if (images_.empty()) images_.assign(doc_.images.size(), std::nullopt);
    if (images_[i]) return *images_[i];
    const tinygltf::Image &img = doc_.images[i];
    int32_t id = -1;
    if (!img.image.empty())
      id = loader_.textureFromMemory(path_ + "#image" + std::to_string(i), img.image.data(),
                                     img.image.size(), loc_);
    else if (!img.uri.empty())
      id = loader_.textureFromFile(gltfUriPath(path_, img.uri), loc_);
    else
      loader_.warn("missing-texture",
                   gltfObject("images", i, img.name) + " has neither data nor a uri", loc_);
    images_[i] = id;
    return id;
  }

  // The base colour texture's coordinate set and transform (KHR_texture_transform)
  void readTextureInfo(const tinygltf::TextureInfo &tex, const std::string &what,
                       MaterialInfo &info) {
    if (size_t(tex.index) >= doc_.textures.size())
      fail(what + ": baseColorTexture index " + std::to_string(tex.index) +
           " is out of range (the file has " + std::to_string(doc_.textures.size()) + " textures)");
    if (tex.texCoord < 0 || tex.texCoord > 7)
      fail(what + ": baseColorTexture texCoord " + std::to_string(tex.texCoord) +
           " is out of range");
    info.uvSet = tex.texCoord;
    auto it = tex.extensions.find("KHR_texture_transform");
    if (it == tex.extensions.end() || !it->second.IsObject()) return;
    const tinygltf::Value &t = it->second;
    auto pair = [&](const char *key, Vec2 fallback) {
      if (!t.Has(key)) return fallback;
      const tinygltf::Value &v = t.Get(key);
      if (!v.IsArray() || v.ArrayLen() != 2 || !v.Get(0).IsNumber() || !v.Get(1).IsNumber())
        fail(what + ": KHR_texture_transform." + key + " needs 2 numbers");
      const Vec2 r(v.Get(0).GetNumberAsDouble(), v.Get(1).GetNumberAsDouble());
      if (!std::isfinite(r.x) || !std::isfinite(r.y))
        fail(what + ": KHR_texture_transform." + key + " must be finite");
      return r;
    };
    const Vec2 offset = pair("offset", Vec2(0.0)), scale = pair("scale", Vec2(1.0));
    double rotation = 0.0;
    if (t.Has("rotation")) {
      const tinygltf::Value &r = t.Get("rotation");
      if (!r.IsNumber() || !std::isfinite(r.GetNumberAsDouble()))
        fail(what + ": KHR_texture_transform.rotation must be a finite number");
      rotation = r.GetNumberAsDouble();
    }
    if (t.Has("texCoord")) {
      const tinygltf::Value &c = t.Get("texCoord");
      if (!c.IsInt() || c.GetNumberAsInt() < 0 || c.GetNumberAsInt() > 7)
        fail(what + ": KHR_texture_transform.texCoord must be an integer in [0, 7]");
      info.uvSet = c.GetNumberAsInt();
    }
    // uv' = T * R * S * uv, rotation counter-clockwise in glTF's uv space (v down): the
    // matrix of implementations and the extension's sample model, whose listing in the
    // extension's text has the opposite sign (KhronosGroup/glTF#1563)
    const double c = std::cos(rotation), s = std::sin(rotation);
    const glm::dmat3 T(1, 0, 0, 0, 1, 0, offset.x, offset.y, 1);
    const glm::dmat3 R(c, -s, 0, s, c, 0, 0, 0, 1);
    const glm::dmat3 S(scale.x, 0, 0, 0, scale.y, 0, 0, 0, 1);
    info.uvTransform = T * R * S;
  }

  // ---- cameras and lights ---------------------------------------------------------------------

  static Vec3 point(const Mat4 &m, const Vec3 &p) { return Vec3(m * glm::dvec4(p, 1.0)); }
  static Vec3 direction(const Mat4 &m, const Vec3 &d) { return Vec3(m * glm::dvec4(d, 0.0)); }

  void addCamera(size_t c, const Mat4 &world, size_t n) {
    const tinygltf::Camera &cam = doc_.cameras[c];
    const std::string what = gltfObject("cameras", c, cam.name);
    if (cam.type != "perspective") {
      loader_.warn("camera-skipped",
                   what + ": an " + (cam.type.empty() ? "untyped" : cam.type) +
                       " camera is skipped (hrad renders perspective views)",
                   loc_);
      return;
    }
    const double yfov = cam.perspective.yfov;
    if (!(yfov > 0.0 && yfov < kPi)) fail(what + ": yfov must be in (0, pi) radians");
    Camera out;
    out.name = !cam.name.empty()             ? cam.name
               : !doc_.nodes[n].name.empty() ? doc_.nodes[n].name
                                             : "camera" + std::to_string(c);
    out.vfovDeg = yfov * 180.0 / kPi;
    out.eye = point(world, Vec3(0.0));
    const Vec3 forward = direction(world, Vec3(0.0, 0.0, -1.0));
    out.up = direction(world, Vec3(0.0, 1.0, 0.0));
    if (!(glm::length(forward) > 0.0) || !(glm::length(glm::cross(forward, out.up)) > 0.0) ||
        !isFinite(out.eye))
      fail(what + ": the transform of " + gltfObject("nodes", n, doc_.nodes[n].name) +
           " leaves the camera without a view direction");
    out.target = out.eye + glm::normalize(forward);
    out.up = glm::normalize(out.up);
    out.loc = loc_;
    out_.cameras.push_back(std::move(out));
  }

  void addLight(const tinygltf::Value &ref, const Mat4 &world, size_t n) {
    const std::string node = gltfObject("nodes", n, doc_.nodes[n].name);
    if (!ref.IsInt() || ref.GetNumberAsInt() < 0 ||
        size_t(ref.GetNumberAsInt()) >= doc_.lights.size())
      fail(node + ": KHR_lights_punctual.light is not the index of one of the file's " +
           std::to_string(doc_.lights.size()) + " lights");
    const size_t l = size_t(ref.GetNumberAsInt());
    const tinygltf::Light &light = doc_.lights[l];
    const std::string what = gltfObject("KHR_lights_punctual.lights", l, light.name);
    if (!std::isfinite(light.intensity) || light.intensity < 0.0)
      fail(what + ": intensity must be a number >= 0");
    RGB color(1.0);
    if (!light.color.empty()) {
      if (light.color.size() != 3 || !finite(light.color))
        fail(what + ": color needs 3 finite numbers");
      color = RGB(light.color[0], light.color[1], light.color[2]);
    }
    if (std::min({color.r, color.g, color.b}) < 0.0 || !(luminance(color) > 0.0)) {
      loader_.warn("light-skipped", what + ": a black or negative color emits nothing; skipped",
                   loc_);
      return;
    }
    if (light.range > 0.0 && rangeNoted_++ == 0)
      loader_.diagnose(Severity::Info, "light-range-ignored",
                       what +
                           ": \"range\" is ignored (an idealised source falls off as 1/d^2 "
                           "to any distance)",
                       loc_);
    const Vec3 axis = direction(world, Vec3(0.0, 0.0, -1.0));  // where the light points
    if (light.type == "directional") {
      if (out_.sun) {
        loader_.warn("light-skipped",
                     what + ": a second directional light is skipped (hrad has one sun)", loc_);
        return;
      }
      if (!(glm::length(axis) > 0.0)) fail(node + ": its transform has no direction");
      out_.sun = GltfModel::Sun{-glm::normalize(axis), light.intensity, color, what};
      return;
    }
    light::Luminaire lum;
    lum.position = point(world, Vec3(0.0));
    lum.color = color;
    lum.name = light.type;
    if (light.type == "point") {
      lum.distribution = std::make_shared<light::IsotropicDistribution>(light.intensity);
    } else if (light.type == "spot") {
      const double inner = light.spot.innerConeAngle, outer = light.spot.outerConeAngle;
      if (!(outer > 0.0 && outer <= 0.5 * kPi && inner >= 0.0 && inner < outer))
        fail(what + ": spot angles need 0 <= innerConeAngle < outerConeAngle <= pi/2");
      const double coneDeg = outer * 180.0 / kPi, falloffDeg = (outer - inner) * 180.0 / kPi;
      lum.distribution =
          std::make_shared<light::SpotDistribution>(light.intensity, coneDeg, falloffDeg);
    } else {
      fail(what + ": unknown light type " + inQuotes(light.type) +
           " (expected point, spot or directional)");
    }
    if (!(glm::length(axis) > 0.0) || !isFinite(lum.position))
      fail(node + ": its transform leaves the light without a position or direction");
    lum.frame = light::makeLuminaireFrame(glm::normalize(axis), Vec3(0.0), 0.0);
    out_.luminaires.push_back(std::move(lum));
  }

  void reportSkipped() {
    if (unmaterialled_ > 0)
      loader_.warn("no-material",
                   std::to_string(unmaterialled_) + " primitive" +
                       (unmaterialled_ == 1 ? " has" : "s have") +
                       " no material (the first: " + firstUnmaterialled_ +
                       "); they get the default white material (reflectance 0.5)",
                   loc_);
    if (skinned_ > 0 || morphed_ > 0 || !doc_.animations.empty())
      loader_.diagnose(Severity::Info, "animation-ignored",
                       "skins, morph targets and animations are ignored: the meshes are read in "
                       "their rest pose",
                       loc_);
    if (hiddenFaces_ > 0)
      loader_.diagnose(
          Severity::Info, "cut-out-material",
          std::to_string(hiddenFaces_) + " primitives of fully cut-out materials were left out",
          loc_);
  }

  Loader &loader_;
  const std::string &path_;
  const tinygltf::Model &doc_;
  const FileLoc loc_;
  GltfModel out_;
  std::vector<std::optional<MaterialInfo>> materials_;
  std::vector<std::optional<int32_t>> images_;  // per glTF image: its texture, -1 if missing
  size_t wrapNoted_ = 0;
  std::set<std::string> ignoredExtensions_;
  size_t unmaterialled_ = 0, skinned_ = 0, morphed_ = 0, hiddenFaces_ = 0, rangeNoted_ = 0;
  std::string firstUnmaterialled_;
};

}  // namespace

GltfModel parseGltf(Loader &loader, const std::string &path) {
  const tinygltf::Model doc = loadGltfDocument(loader, path);
  return GltfReader(loader, path, doc).run();
}

void addGltfInstance(Loader &loader, const GltfModel &model, const std::string &path,
                     const Transform &transform, bool withCameras) {
  Scene &scene = loader.scene;
  // glTF lengths are metres; the listing's transform is in scene units
  const double toUnits = 1.0 / scene.metresPerUnit;
  auto place = [&](const Vec3 &p) { return transform.apply(p * toUnits); };
  auto turn = [&](const Vec3 &d) { return glm::normalize(transform.scale * d); };
  appendInputFaces(loader, path, model.positions, model.uvs, model.faces, place,
                   transform.mirrors());
  for (const light::Luminaire &l : model.luminaires) {
    light::Luminaire lum = l;
    lum.position = place(l.position);
    lum.frame = light::makeLuminaireFrame(turn(l.frame.aim()), turn(l.frame.x), 0.0);
    scene.luminaires.push_back(std::move(lum));
  }
  if (model.sun) {
    const FileLoc loc{path};
    const Vec3 toward = scene.daylight.frame.toLocal(turn(model.sun->toward));
    if (scene.daylight.sun) {
      loader.warn("light-skipped",
                  model.sun->what +
                      ": the scene has a sun already; this directional light is "
                      "skipped",
                  loc);
    } else if (!(toward.z > 0.0)) {
      loader.warn("light-skipped",
                  model.sun->what +
                      ": a directional light shining upward would be a sun below the horizon; "
                      "skipped",
                  loc);
    } else {
      light::Sun sun;
      sun.direction = glm::normalize(toward);
      sun.normalIlluminance = model.sun->illuminance;
      sun.color = model.sun->color;
      scene.daylight.sun = sun;
    }
  }
  if (!withCameras) return;
  for (const Camera &c : model.cameras) {
    Camera cam = c;
    cam.eye = place(c.eye);
    cam.target = cam.eye + turn(c.target - c.eye);
    cam.up = turn(c.up);
    for (int k = 2; scene.findCamera(cam.name) || cam.name.empty(); ++k)
      cam.name = c.name + "#" + std::to_string(k);
    scene.cameras.push_back(std::move(cam));
  }
}

void readGltf(Loader &loader, const std::string &path, const Transform &transform) {
  addGltfInstance(loader, parseGltf(loader, path), path, transform, true);
}

}  // namespace hrad::detail
