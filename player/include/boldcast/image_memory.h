// PNG files as bytes in memory (the data: URIs of the cohort reports), through
// OpenImageIO's I/O proxies, apart from the render core as image_io.h is.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace boldcast {

// A width × height image of `channels` 8-bit channels (1 gray, 3 RGB, 4 RGBA; row 0 at
// the top) as the bytes of a PNG file. RGBA is premultiplied, as the renderers write it
// and as writeImage takes it; the PNG holds it straight, as PNG does. Compressed for speed
// (zlib level 1), not size. Throws IoError
// naming `name` when OpenImageIO cannot encode it.
std::vector<uint8_t> encodePng(const uint8_t* pixels, int width, int height, int channels, const std::string& name);

struct DecodedImage {
    int width = 0, height = 0, channels = 0;
    std::vector<uint8_t> pixels;  // 8-bit, row 0 at the top; RGBA premultiplied
};
// The image in the bytes of a PNG file. Throws FormatError naming `name` when they do
// not decode.
DecodedImage decodePng(const std::vector<uint8_t>& bytes, const std::string& name);

}  // namespace boldcast
