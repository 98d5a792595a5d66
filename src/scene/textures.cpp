// Loader::textureFromFile / textureFromMemory: texture images decoded once per scene.
#include "image/texture_file.h"
#include "scene/readers.h"

#include <filesystem>

namespace hrad::detail {

int32_t Loader::addTexture(const std::string &key, bool isFile, const FileLoc &loc,
                           const unsigned char *data, size_t size) {
  auto warnMissing = [&](const std::string &reason) {
    warn("missing-texture",
         "texture " + inQuotes(key, 200) + " is not used (" + reason +
             "); the material keeps its flat reflectance",
         loc);
    return int32_t(-1);
  };
  if (auto it = textureIndex_.find(key); it != textureIndex_.end()) {
    if (it->second >= 0) return it->second;
    return warnMissing(textureFailure_[key]);
  }
  TextureImage decoded;
  try {
    decoded = isFile ? decodeTextureFile(key) : decodeTextureMemory(data, size, key);
  } catch (const Error &e) {
    textureIndex_.emplace(key, -1);
    textureFailure_.emplace(key, e.message());
    return warnMissing(e.message());
  }
  Texture texture;
  texture.file = key;
  texture.width = decoded.width;
  texture.height = decoded.height;
  texture.hasAlpha = decoded.hasAlpha;
  texture.rgba = std::move(decoded.rgba);
  texture.loc = loc;
  auto index = int32_t(scene.textures.size());
  scene.textures.push_back(std::move(texture));
  textureIndex_.emplace(key, index);
  if (isFile) scene.inputFiles.push_back(key);
  return index;
}

int32_t Loader::textureFromFile(const std::string &path, const FileLoc &loc) {
  std::error_code ec;
  std::filesystem::path canonical = std::filesystem::weakly_canonical(path, ec);
  std::string key =
      ec ? std::filesystem::absolute(path, ec).lexically_normal().string() : canonical.string();
  if (key.empty()) key = path;
  return addTexture(key, true, loc, nullptr, 0);
}

int32_t Loader::textureFromMemory(const std::string &name, const unsigned char *data, size_t size,
                                  const FileLoc &loc) {
  return addTexture(name, false, loc, data, size);
}

}  // namespace hrad::detail
