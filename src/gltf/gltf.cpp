// glTF 2.0 buffer, accessors, materials and the .gltf / .glb file.
#include "gltf/gltf.h"

#include "core/atomic_file.h"
#include "core/error.h"

#include <cctype>
#include <cstring>
#include <filesystem>

namespace hrad::gltf {

namespace {

void padTo4(std::string &s, char fill) {
  while (s.size() % 4) s += fill;
}

json rgb(const RGB &c) {
  return {c.r, c.g, c.b};
}

}  // namespace

void appendU32(std::string &bytes, uint32_t v) {
  bytes.append(reinterpret_cast<const char *>(&v), sizeof v);
}

size_t Buffer::addView(const std::string &data, int target) {
  offsets_.push_back(bytes_.size());
  views_.push_back({{"buffer", 0},
                    {"byteOffset", bytes_.size()},
                    {"byteLength", data.size()},
                    {"target", target}});
  bytes_ += data;
  padTo4(bytes_, '\0');
  return offsets_.size() - 1;
}

// Read back from the buffer rather than kept by the caller as it appends: the bounds are then those
// of the floats as stored, with no double -> float -> double round trip for the optimiser to drop.
json Buffer::positions(size_t view, size_t first, size_t count) const {
  HRAD_CHECK(view < offsets_.size() &&
             12 * (first + count) <= views_[view]["byteLength"].get<size_t>());
  Vec3 lo(std::numeric_limits<double>::infinity()), hi(-lo);
  for (size_t v = first; v < first + count; ++v) {
    float f[3];
    std::memcpy(f, bytes_.data() + offsets_[view] + 12 * v, sizeof f);
    Vec3 x(f[0], f[1], f[2]);
    lo = glm::min(lo, x), hi = glm::max(hi, x);
  }
  json a = accessor(view, 12 * first, kFloat, count, "VEC3");
  a["min"] = {lo.x, lo.y, lo.z};
  a["max"] = {hi.x, hi.y, hi.z};
  return a;
}

json accessor(size_t view, size_t byteOffset, int componentType, size_t count, const char *type) {
  return {{"bufferView", view},
          {"byteOffset", byteOffset},
          {"componentType", componentType},
          {"count", count},
          {"type", type}};
}

json triangleMesh(const std::string &name, json attributes, size_t indices, size_t material) {
  constexpr int kTriangles = 4;
  return {{"name", name},
          {"primitives",
           {{{"attributes", std::move(attributes)},
             {"indices", indices},
             {"material", material},
             {"mode", kTriangles}}}}};
}

json unlitMaterial(const std::string &name, const RGB &baseColor, const RGB &reflectance,
                   const RGB &emission) {
  return {{"name", name},
          {"pbrMetallicRoughness",
           {{"baseColorFactor", {baseColor.r, baseColor.g, baseColor.b, 1.0}},
            {"metallicFactor", 0.0},
            {"roughnessFactor", 1.0}}},
          {"extensions", {{"KHR_materials_unlit", json::object()}}},
          {"extras", {{"reflectance", rgb(reflectance)}, {"emission", rgb(emission)}}}};
}

json document(const std::string &generator, json assetExtras, const std::string &sceneName,
              json sceneNodes) {
  return {
      {"asset", {{"version", "2.0"}, {"generator", generator}, {"extras", std::move(assetExtras)}}},
      {"extensionsUsed", {"KHR_materials_unlit"}},
      {"scene", 0},
      {"scenes", {{{"name", sceneName}, {"nodes", std::move(sceneNodes)}}}}};
}

void write(json doc, const Buffer &buffer, const std::string &path) {
  const std::filesystem::path fsPath(path);
  std::string ext = fsPath.extension().string();
  for (char &c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  const bool glb = ext == ".glb";
  const std::string &bin = buffer.bytes();
  const std::string binName = fsPath.stem().string() + ".bin";
  json buf = {{"byteLength", bin.size()}};
  if (!glb) buf["uri"] = binName;
  doc["bufferViews"] = buffer.views();
  doc["buffers"] = json::array({buf});

  if (!glb) {
    writeFileAtomically((fsPath.parent_path() / binName).string(),
                        [&](std::ostream &out) { out << bin; }, true);
    writeFileAtomically(path, [&](std::ostream &out) { out << doc.dump(1) << '\n'; });
    return;
  }
  // GLB: 12-byte header, JSON chunk padded with spaces, BIN chunk (padded with zeros already, as
  // every view is)
  std::string text = doc.dump();
  padTo4(text, ' ');
  std::string file;
  appendU32(file, 0x46546C67u);  // "glTF"
  appendU32(file, 2);
  appendU32(file, uint32_t(12 + 8 + text.size() + 8 + bin.size()));
  appendU32(file, uint32_t(text.size()));
  appendU32(file, 0x4E4F534Au);  // "JSON"
  file += text;
  appendU32(file, uint32_t(bin.size()));
  appendU32(file, 0x004E4942u);  // "BIN\0"
  file += bin;
  writeFileAtomically(
      path, [&](std::ostream &out) { out << file; }, true);
}

}  // namespace hrad::gltf
