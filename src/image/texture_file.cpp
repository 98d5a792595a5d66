#include "image/texture_file.h"

#include "core/error.h"

#include <Imath/ImathBox.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <stb_image.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

namespace hrad {

namespace {

// Textures larger than this (per side) are refused: 16k x 16k RGBA floats is already 4 GiB.
constexpr int kMaxTextureSide = 16384;

float srgbToLinear(double v) {
  return float(v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4));
}

const std::array<float, 256> &srgb8Table() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[size_t(i)] = srgbToLinear(i / 255.0);
    return t;
  }();
  return table;
}

bool isExr(const unsigned char *data, size_t size) {
  return size >= 4 && data[0] == 0x76 && data[1] == 0x2f && data[2] == 0x31 && data[3] == 0x01;
}

// An OpenEXR input stream over bytes in memory.
class MemoryIStream : public Imf::IStream {
 public:
  MemoryIStream(const unsigned char *data, size_t size, const std::string &name)
      : Imf::IStream(name.c_str()), data_(data), size_(size) {}
  bool read(char c[], int n) override {
    if (n < 0 || size_t(n) > size_ - pos_) throw std::runtime_error("unexpected end of file");
    std::memcpy(c, data_ + pos_, size_t(n));
    pos_ += size_t(n);
    return pos_ < size_;
  }
  uint64_t tellg() override { return pos_; }
  void seekg(uint64_t pos) override {
    if (pos > size_) throw std::runtime_error("seek past the end of file");
    pos_ = size_t(pos);
  }
  void clear() override {}

 private:
  const unsigned char *data_;
  size_t size_;
  size_t pos_ = 0;
};

void checkSize(int width, int height, const std::string &name) {
  if (width <= 0 || height <= 0) throw Error(FileLoc{name}, "image is empty");
  if (width > kMaxTextureSide || height > kMaxTextureSide)
    throw Error(FileLoc{name}, "image is " + std::to_string(width) + "x" + std::to_string(height) +
                                   " pixels (at most " + std::to_string(kMaxTextureSide) +
                                   " per side are supported)");
}

TextureImage decodeExr(const unsigned char *data, size_t size, const std::string &name) {
  try {
    MemoryIStream stream(data, size, name);
    Imf::InputFile in(stream);
    const Imath::Box2i window = in.header().dataWindow();
    TextureImage img;
    img.width = window.max.x - window.min.x + 1;
    img.height = window.max.y - window.min.y + 1;
    checkSize(img.width, img.height, name);
    const Imf::ChannelList &channels = in.header().channels();
    bool hasR = channels.findChannel("R"), hasG = channels.findChannel("G"),
         hasB = channels.findChannel("B"), hasY = channels.findChannel("Y");
    img.hasAlpha = channels.findChannel("A") != nullptr;
    if (!hasR && !hasG && !hasB && !hasY)
      throw Error(FileLoc{name}, "EXR image has none of the channels R, G, B, Y");
    size_t n = size_t(img.width) * size_t(img.height);
    img.rgba.assign(4 * n, 0.0f);
    Imf::FrameBuffer frameBuffer;
    auto insert = [&](const char *channel, float *base, size_t stride, double fill) {
      frameBuffer.insert(channel,
                         Imf::Slice::Make(Imf::FLOAT, base, window, sizeof(float) * stride,
                                          sizeof(float) * stride * size_t(img.width), 1, 1, fill));
    };
    std::vector<float> grey;
    if (hasR || hasG || hasB) {
      insert("R", img.rgba.data() + 0, 4, 0.0);
      insert("G", img.rgba.data() + 1, 4, 0.0);
      insert("B", img.rgba.data() + 2, 4, 0.0);
    } else {
      grey.assign(n, 0.0f);
      insert("Y", grey.data(), 1, 0.0);
    }
    insert("A", img.rgba.data() + 3, 4, 1.0);
    in.setFrameBuffer(frameBuffer);
    in.readPixels(window.min.y, window.max.y);
    if (!grey.empty())
      for (size_t i = 0; i < n; ++i)
        img.rgba[4 * i] = img.rgba[4 * i + 1] = img.rgba[4 * i + 2] = grey[i];
    for (float &v : img.rgba)
      if (!std::isfinite(v)) v = 0.0f;
    return img;
  } catch (const Error &) {
    throw;
  } catch (const std::exception &e) {
    throw Error(FileLoc{name}, std::string("cannot decode EXR image: ") + e.what());
  }
}

TextureImage decodeStb(const unsigned char *data, size_t size, const std::string &name) {
  if (size > size_t(std::numeric_limits<int>::max()))
    throw Error(FileLoc{name}, "image file is too large");
  int len = int(size);
  int width = 0, height = 0, channels = 0;
  if (!stbi_info_from_memory(data, len, &width, &height, &channels))
    throw Error(FileLoc{name}, std::string("cannot decode image: ") + stbi_failure_reason());
  checkSize(width, height, name);
  TextureImage img;
  img.width = width;
  img.height = height;
  img.hasAlpha = channels == 2 || channels == 4;
  size_t n = size_t(width) * size_t(height);
  img.rgba.resize(4 * n);
  auto fail = [&] {
    throw Error(FileLoc{name}, std::string("cannot decode image: ") + stbi_failure_reason());
  };
  if (stbi_is_hdr_from_memory(data, len)) {
    float *p = stbi_loadf_from_memory(data, len, &width, &height, &channels, 4);
    if (!p) fail();
    // stbi_loadf applies no gamma to HDR input; its alpha is 1
    for (size_t i = 0; i < 4 * n; ++i) img.rgba[i] = std::isfinite(p[i]) ? p[i] : 0.0f;
    stbi_image_free(p);
  } else if (stbi_is_16_bit_from_memory(data, len)) {
    stbi_us *p = stbi_load_16_from_memory(data, len, &width, &height, &channels, 4);
    if (!p) fail();
    for (size_t i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c)
        img.rgba[4 * i + size_t(c)] = srgbToLinear(p[4 * i + size_t(c)] / 65535.0);
      img.rgba[4 * i + 3] = float(p[4 * i + 3] / 65535.0);
    }
    stbi_image_free(p);
  } else {
    stbi_uc *p = stbi_load_from_memory(data, len, &width, &height, &channels, 4);
    if (!p) fail();
    const std::array<float, 256> &table = srgb8Table();
    for (size_t i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) img.rgba[4 * i + size_t(c)] = table[p[4 * i + size_t(c)]];
      img.rgba[4 * i + 3] = float(p[4 * i + 3] / 255.0);
    }
    stbi_image_free(p);
  }
  return img;
}

}  // namespace

TextureImage decodeTextureMemory(const unsigned char *data, size_t size, const std::string &name) {
  if (!data || size == 0) throw Error(FileLoc{name}, "image is empty (0 bytes)");
  return isExr(data, size) ? decodeExr(data, size, name) : decodeStb(data, size, name);
}

TextureImage decodeTextureFile(const std::string &path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(FileLoc{path}, "no such file");
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(FileLoc{path}, "not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(FileLoc{path}, "cannot open the file");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(FileLoc{path}, "cannot read the file");
  return decodeTextureMemory(bytes.data(), bytes.size(), path);
}

}  // namespace hrad
