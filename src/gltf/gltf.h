// glTF 2.0 writing shared by the mesh export and hrad bake: one binary buffer of buffer views,
// accessors, unlit triangle meshes, and the file itself (.gltf beside a .bin, or one .glb).
//
// What the meshes, nodes and extras carry is the caller's; this module knows only the format.
// The output is deterministic: nlohmann::json keeps object keys sorted, so the order in which a
// caller fills the document does not show in the file. Binary data is little-endian, as glTF
// requires.
#pragma once

#include "core/color.h"
#include "core/math.h"

#include <nlohmann/json.hpp>

#include <bit>
#include <cstdint>
#include <string>
#include <vector>

namespace hrad::gltf {

using json = nlohmann::json;

// Values are appended in the host's byte order
static_assert(std::endian::native == std::endian::little, "glTF buffers are little endian");

// Enumerations of the glTF 2.0 specification
inline constexpr int kFloat = 5126, kUnsignedInt = 5125;
inline constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

// Appends the components of a GLM vector (Vec2, Vec3) as float32.
template <typename V>
void appendFloats(std::string &bytes, const V &v) {
  for (int k = 0; k < V::length(); ++k) {
    float f = float(v[k]);
    bytes.append(reinterpret_cast<const char *>(&f), sizeof f);
  }
}
void appendU32(std::string &bytes, uint32_t v);

// The file's one binary buffer, built view by view.
class Buffer {
 public:
  // Appends data as the next buffer view (target: kArrayBuffer for vertex attributes,
  // kElementArrayBuffer for indices) and returns its index. Every view starts 4-byte aligned, as
  // accessors of float and uint32 components require.
  size_t addView(const std::string &data, int target);

  // A VEC3 float accessor of count positions from position first of view, with the min and max
  // glTF requires of POSITION, taken from the stored floats so that they match the data exactly.
  json positions(size_t view, size_t first, size_t count) const;

  const std::string &bytes() const { return bytes_; }
  const json &views() const { return views_; }

 private:
  std::string bytes_;
  json views_ = json::array();
  std::vector<size_t> offsets_;  // per view, its first byte
};

// An accessor of count elements of type ("SCALAR", "VEC2", "VEC3") starting byteOffset bytes
// into view.
json accessor(size_t view, size_t byteOffset, int componentType, size_t count, const char *type);

// A mesh of one triangle-list primitive.
json triangleMesh(const std::string &name, json attributes, size_t indices, size_t material);

// A KHR_materials_unlit material: viewers show the base colour as it is, the light being in the
// colours already. The scene material's reflectance and emission are kept in extras.
json unlitMaterial(const std::string &name, const RGB &baseColor, const RGB &reflectance,
                   const RGB &emission);

// A document of one scene with the given root nodes, declaring the unlit extension every hrad
// material uses; the caller adds nodes, meshes, materials, accessors and the rest.
json document(const std::string &generator, json assetExtras, const std::string &sceneName,
              json sceneNodes);

// Writes doc with buffer's views and bytes to path: ".glb" (any case) as one binary file,
// otherwise as JSON with the bytes in "<stem>.bin" beside it. Atomically, like every hrad output.
void write(json doc, const Buffer &buffer, const std::string &path);

}  // namespace hrad::gltf
