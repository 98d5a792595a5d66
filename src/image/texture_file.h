// Decoding of texture images (material colour and coverage maps) into linear RGBA floats.
//
// PNG, JPEG, TGA, BMP, GIF, PSD, PNM (through stb_image) and Radiance HDR and OpenEXR. 8- and
// 16-bit colour channels are sRGB-encoded by convention and decoded to linear (IEC 61966-2-1);
// alpha is kept linear. HDR and EXR values are linear as stored. Grey images fill R, G and B alike.
// Layout: row-major, top row first (as the file stores it), 4 floats per pixel.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace hrad {

struct TextureImage {
  int width = 0;
  int height = 0;
  bool hasAlpha = false;    // the file carried an alpha channel (else every alpha is 1)
  std::vector<float> rgba;  // 4 * width * height, linear
};

// Decodes an image file, choosing the decoder by its content (not its extension). Throws
// hrad::Error naming path and the reason for a missing, unreadable, corrupt or empty image.
TextureImage decodeTextureFile(const std::string &path);

// The same for an image held in memory; `name` labels errors.
TextureImage decodeTextureMemory(const unsigned char *data, size_t size, const std::string &name);

}  // namespace hrad
