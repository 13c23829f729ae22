// Image files (PNG, EXR, TIFF, any format OpenImageIO writes), apart from the
// render core so that the core needs no image library.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace boldcast {

// Writes a width × height RGBA image (row 0 at the top) through AtomicFile, the
// format chosen by the path's extension. rgbaFloat, when not empty, is written
// instead of rgba, as floats (for .exr and other float formats). A path ending in
// .rgba gets the bytes of rgba as they are (premultiplied, no header), for
// byte-for-byte comparisons with other renderers (the web player's tests).
void writeImage(const std::string& path, const std::vector<uint8_t>& rgba, const std::vector<float>& rgbaFloat, int width,
                int height);

}  // namespace boldcast
