// OpenEXR output and input of an Image (the only place that includes OpenEXR).
//
// Files are scanline, ZIP-compressed (lossless). The main image is stored as channels R, G, B;
// each Layer "name" as name.<suffix> with the suffixes of layerChannelNames (R G B for 3
// channels, Y for 1). Reading accepts any scanline or tiled EXR: R, G, B (or a lone Y, copied to
// all three) become Image::rgb, missing channels read as 0, and every "prefix.suffix" group of up
// to 4 channels becomes a Layer, ordered R G B A, X Y Z W, U V, then by name.
#pragma once

#include "image/image.h"

#include <string>

namespace hrad {

// Writes img atomically (a crash never leaves a partial file). halfFloat: 16-bit channels (half
// the size, ~3 significant digits, max 65504) except layers marked alwaysFloat; otherwise 32-bit,
// bit-exact. Throws hrad::Error naming path if the file cannot be written or the image is empty.
void writeEXR(const std::string &path, const Image &img, bool halfFloat);

// Reads an EXR file into float channels. Throws hrad::Error naming path for a missing, unreadable
// or corrupt file.
Image readEXR(const std::string &path);

}  // namespace hrad
