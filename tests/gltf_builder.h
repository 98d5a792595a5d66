// A small glTF 2.0 writer for the tests: meshes from float positions and uint32 indices in one
// buffer (a data URI, a .bin beside the file, or a .glb's BIN chunk), with the document open to
// edits so that each malformed case is one change to a valid file.
#pragma once

#include "core/math.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace hrad::test {

inline std::string base64(const std::string &bytes) {
  static const char *k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | uint32_t(uint8_t(bytes[i + 1])) << 8 |
                 uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += k[(v >> s) & 63];
  }
  if (i + 1 == bytes.size()) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | uint32_t(uint8_t(bytes[i + 1])) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

inline std::string fromBase64(const std::string &text) {
  static const std::string k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : text) {
    const size_t v = k.find(c);
    if (v == std::string::npos) continue;  // '=' padding
    acc = acc << 6 | uint32_t(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += char((acc >> bits) & 255);
    }
  }
  return out;
}

class GltfBuilder {
 public:
  using json = nlohmann::json;
  json doc;
  std::string bin;

  GltfBuilder() {
    doc = {{"asset", {{"version", "2.0"}}},
           {"scene", 0},
           {"scenes", {{{"nodes", json::array()}}}},
           {"nodes", json::array()},
           {"meshes", json::array()},
           {"accessors", json::array()},
           {"bufferViews", json::array()},
           {"materials", json::array()}};
  }

  // A buffer view of raw bytes; returns its index.
  size_t view(const std::string &bytes) {
    while (bin.size() % 4) bin += '\0';
    doc["bufferViews"].push_back(
        {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes.size()}});
    bin += bytes;
    return doc["bufferViews"].size() - 1;
  }
  size_t accessor(size_t view, int componentType, size_t count, const char *type) {
    doc["accessors"].push_back(
        {{"bufferView", view}, {"componentType", componentType}, {"count", count}, {"type", type}});
    return doc["accessors"].size() - 1;
  }
  size_t positions(const std::vector<Vec3> &p) {
    std::string bytes;
    json lo = {1e30, 1e30, 1e30}, hi = {-1e30, -1e30, -1e30};
    for (const Vec3 &v : p)
      for (int k = 0; k < 3; ++k) {
        float f = float(v[k]);
        bytes.append(reinterpret_cast<const char *>(&f), 4);
        lo[k] = std::min(lo[k].get<double>(), double(f));
        hi[k] = std::max(hi[k].get<double>(), double(f));
      }
    size_t a = accessor(view(bytes), 5126, p.size(), "VEC3");
    doc["accessors"][a]["min"] = lo;
    doc["accessors"][a]["max"] = hi;
    return a;
  }
  size_t uvs(const std::vector<Vec2> &t) {
    std::string bytes;
    for (const Vec2 &v : t)
      for (int k = 0; k < 2; ++k) {
        float f = float(v[k]);
        bytes.append(reinterpret_cast<const char *>(&f), 4);
      }
    return accessor(view(bytes), 5126, t.size(), "VEC2");
  }
  size_t indices(const std::vector<uint32_t> &i) {
    std::string bytes(i.size() * 4, '\0');
    std::memcpy(bytes.data(), i.data(), bytes.size());
    return accessor(view(bytes), 5125, i.size(), "SCALAR");
  }
  size_t material(json m) {
    doc["materials"].push_back(std::move(m));
    return doc["materials"].size() - 1;
  }
  // A mesh of one primitive; returns the mesh index.
  size_t mesh(const std::string &name, const std::vector<Vec3> &p, const std::vector<uint32_t> &idx,
              int material, const std::vector<Vec2> &t = {}) {
    json prim = {{"attributes", {{"POSITION", positions(p)}}}};
    if (!idx.empty()) prim["indices"] = indices(idx);
    if (!t.empty()) prim["attributes"]["TEXCOORD_0"] = uvs(t);
    if (material >= 0) prim["material"] = material;
    doc["meshes"].push_back({{"name", name}, {"primitives", {prim}}});
    return doc["meshes"].size() - 1;
  }
  // A node (a root of the scene unless it is made a child); returns its index.
  size_t node(json n, bool root = true) {
    doc["nodes"].push_back(std::move(n));
    size_t i = doc["nodes"].size() - 1;
    if (root) doc["scenes"][0]["nodes"].push_back(i);
    return i;
  }

  // An emitting square (y = 2, facing down) and a white floor square (y = 0, facing up), one
  // mesh each, under one root node each.
  void lightAndFloor() {
    size_t white = material(
        {{"name", "white"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 0.5, 0.5, 1}}}}});
    size_t lamp = material({{"name", "lamp"},
                            {"pbrMetallicRoughness", {{"baseColorFactor", {0, 0, 0, 1}}}},
                            {"emissiveFactor", {1, 1, 1}}});
    size_t floor = mesh("floor", {{-1, 0, -1}, {-1, 0, 1}, {1, 0, 1}, {1, 0, -1}},
                        {0, 1, 2, 0, 2, 3}, int(white));
    size_t light = mesh("light", {{-0.2, 2, -0.2}, {0.2, 2, -0.2}, {0.2, 2, 0.2}, {-0.2, 2, 0.2}},
                        {0, 1, 2, 0, 2, 3}, int(lamp));
    node({{"name", "floor"}, {"mesh", floor}});
    node({{"name", "light"}, {"mesh", light}});
  }

  // The buffer as a data URI inside the document
  std::string gltfText() const {
    json d = doc;
    d["buffers"] = {{{"byteLength", bin.size()},
                     {"uri", "data:application/octet-stream;base64," + base64(bin)}}};
    return d.dump(1);
  }
  // The document and its buffer in a .bin file named binName beside it
  std::string gltfTextWithBin(const std::string &binName) const {
    json d = doc;
    d["buffers"] = {{{"byteLength", bin.size()}, {"uri", binName}}};
    return d.dump(1);
  }
  std::string glb() const {
    json d = doc;
    d["buffers"] = {{{"byteLength", bin.size()}}};
    std::string text = d.dump();
    while (text.size() % 4) text += ' ';
    std::string b = bin;
    while (b.size() % 4) b += '\0';
    std::string out = "glTF";
    auto u32 = [&](uint32_t v) { out.append(reinterpret_cast<const char *>(&v), 4); };
    u32(2);
    u32(uint32_t(12 + 8 + text.size() + 8 + b.size()));
    u32(uint32_t(text.size()));
    out += "JSON";
    out += text;
    u32(uint32_t(b.size()));
    out.append("BIN\0", 4);
    out += b;
    return out;
  }
};

}  // namespace hrad::test
