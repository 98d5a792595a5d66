// Private to the scene module: a glTF 2.0 file (.gltf with its buffers, or .glb) read into
// tinygltf's document model, with every reference the scene reader follows checked.
//
// After loadGltfDocument returns, these hold (and the reader relies on them): every buffer's data
// has its byteLength; every bufferView lies inside its buffer; every accessor a mesh primitive
// uses (attributes and indices) exists, has a known component type and element type, and its
// elements lie inside its bufferView; node, mesh, material, camera, texture, image and light
// indices are in range. Images are not decoded: an embedded image keeps its encoded bytes in
// Image::image (for Loader::textureFromMemory), an external one its uri.
#pragma once

#include "scene/readers.h"

#include <tiny_gltf.h>

#include <string>

namespace hrad::detail {

inline constexpr size_t kMaxGltfBytes = size_t(1) << 30;  // a .gltf, .glb or .bin file

// "meshes[2] 'Chair'": how messages name an object of the file (the name when it has one).
std::string gltfObject(const char *array, size_t index, const std::string &name);

// The file a relative URI of the glTF file at gltfPath names (%XX escapes decoded).
std::string gltfUriPath(const std::string &gltfPath, const std::string &uri);

// Reads and checks the file; throws hrad::Error naming the file and the object at fault.
// Files read besides it (buffers) are added to Scene::inputFiles.
tinygltf::Model loadGltfDocument(Loader &loader, const std::string &path);

// The accessor's elements as doubles, `components` per element (normalized integers mapped to
// [0, 1] or [-1, 1] as glTF defines). Accessors without a bufferView read as zeros.
std::vector<double> readAccessor(const tinygltf::Model &model, size_t accessor);

}  // namespace hrad::detail
