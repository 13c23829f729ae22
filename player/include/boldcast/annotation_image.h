// Draws an annotation layout (boldcast/annotation.h) into a rendered image, with
// OpenImageIO's text rendering (FreeType), apart from the render core so that the core
// needs no image library or font.
#pragma once

#include <cstdint>
#include <string>

#include "boldcast/annotation.h"

namespace boldcast {

// DejaVu Sans from Debian's fonts-dejavu-core (./run installs it).
inline constexpr const char* kAnnotationFont = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

// Composites `layout` "over" a width × height image of premultiplied RGBA (row 0 at the
// top, as the renderers write it), which stays premultiplied: each fill and each
// glyph's coverage c of colour (r, g, b, a) gives p' = c·a·(r, g, b, 1) + (1 − c·a)·p.
// Fills cover whole pixels, so a fill of an opaque colour leaves exactly that colour.
// The 8-bit image rounds to nearest; the float one takes the colours over 255. Throws
// IoError naming the font file when it is missing or OpenImageIO cannot read it.
void drawAnnotations(const AnnotationLayout& layout, uint8_t* rgba, int width, int height,
                     const std::string& font = kAnnotationFont);
void drawAnnotations(const AnnotationLayout& layout, float* rgba, int width, int height,
                     const std::string& font = kAnnotationFont);

}  // namespace boldcast
