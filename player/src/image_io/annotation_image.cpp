// Annotation layouts drawn with OpenImageIO's render_text over premultiplied images.
#include "boldcast/annotation_image.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

#include "boldcast/error.h"

namespace boldcast {

namespace {

// One channel of a premultiplied pixel under a source of premultiplied value s and
// opacity a: s + (1 - a)·p.
inline void over(uint8_t& p, float s, float a) {
    p = static_cast<uint8_t>(std::clamp(std::lround(s * 255.0f + (1.0f - a) * static_cast<float>(p)), 0L, 255L));
}
inline void over(float& p, float s, float a) { p = s + (1.0f - a) * p; }

template <class T>
void blendPixel(T* rgba, int width, int x, int y, const Rgba8& colour, float coverage) {
    const float a = coverage * static_cast<float>(colour[3]) / 255.0f;
    if (!(a > 0)) return;
    T* p = rgba + (static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 4;
    for (int c = 0; c < 3; ++c) over(p[c], a * static_cast<float>(colour[static_cast<size_t>(c)]) / 255.0f, a);
    over(p[3], a, a);
}

void checkFont(const std::string& font) {
    if (!std::filesystem::is_regular_file(font))
        throw IoError(font, "the annotation font is missing (Debian's fonts-dejavu-core installs it; ./run does)");
}

// A text's coverage, one float a pixel, and where its top-left pixel lands in the image.
struct Coverage {
    OIIO::ImageBuf buf;
    int x0 = 0, y0 = 0;
};

Coverage coverageOf(const AnnotationText& t, const std::string& font) {
    const int size = std::max(1, static_cast<int>(std::lround(t.size)));
    // The box of the text relative to the left end of its baseline (y down).
    const OIIO::ROI box = OIIO::ImageBufAlgo::text_size(t.text, size, font);
    if (!box.defined()) throw IoError(font, "OpenImageIO cannot render text with this font: " + OIIO::geterror());
    const float ax = t.alignX == AlignX::Left ? static_cast<float>(box.xbegin)
                     : t.alignX == AlignX::Right ? static_cast<float>(box.xend)
                                                 : static_cast<float>(box.xbegin + box.xend) / 2.0f;
    const float ay = t.alignY == AlignY::Top ? static_cast<float>(box.ybegin)
                     : t.alignY == AlignY::Bottom ? static_cast<float>(box.yend)
                                                  : static_cast<float>(box.ybegin + box.yend) / 2.0f;
    Coverage c;
    const int pad = 1;
    c.buf.reset(OIIO::ImageSpec(box.width() + 2 * pad, box.height() + 2 * pad, 1, OIIO::TypeDesc::FLOAT));
    OIIO::ImageBufAlgo::zero(c.buf);
    // Over a zero image with colour 1 the result is the glyphs' coverage.
    const float one = 1.0f;
    if (!OIIO::ImageBufAlgo::render_text(c.buf, pad - box.xbegin, pad - box.ybegin, t.text, size, font, {&one, 1}))
        throw IoError(font, "OpenImageIO could not render \"" + t.text + "\": " + c.buf.geterror());
    // The image pixel under the buffer's (0, 0): the anchor minus the aligned point of the box.
    c.x0 = static_cast<int>(std::lround(t.x - ax)) + box.xbegin - pad;
    c.y0 = static_cast<int>(std::lround(t.y - ay)) + box.ybegin - pad;
    return c;
}

template <class T>
void composite(const Coverage& c, T* rgba, int width, int height, const Rgba8& colour, int dx, int dy) {
    const OIIO::ImageSpec& spec = c.buf.spec();
    std::vector<float> cov(static_cast<size_t>(spec.width) * static_cast<size_t>(spec.height));
    c.buf.get_pixels(OIIO::ROI(0, spec.width, 0, spec.height, 0, 1, 0, 1), OIIO::TypeDesc::FLOAT, cov.data());
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            const int ix = c.x0 + x + dx, iy = c.y0 + y + dy;
            if (ix < 0 || iy < 0 || ix >= width || iy >= height) continue;
            blendPixel(rgba, width, ix, iy, colour, std::clamp(cov[static_cast<size_t>(y) * static_cast<size_t>(spec.width) + static_cast<size_t>(x)], 0.0f, 1.0f));
        }
}

template <class T>
void draw(const AnnotationLayout& layout, T* rgba, int width, int height, const std::string& font) {
    if (!layout.texts.empty()) checkFont(font);
    for (const AnnotationFill& f : layout.fills) {
        const int x0 = std::max(0, static_cast<int>(std::lround(f.rect.x))), x1 = std::min(width, static_cast<int>(std::lround(f.rect.x + f.rect.w)));
        const int y0 = std::max(0, static_cast<int>(std::lround(f.rect.y))), y1 = std::min(height, static_cast<int>(std::lround(f.rect.y + f.rect.h)));
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) blendPixel(rgba, width, x, y, f.colour, 1.0f);
    }
    for (const AnnotationText& t : layout.texts) {
        if (t.text.empty()) continue;
        const Coverage c = coverageOf(t, font);
        if (t.shadow[3] > 0) composite(c, rgba, width, height, t.shadow, 1, 1);
        composite(c, rgba, width, height, t.colour, 0, 0);
    }
}

}  // namespace

void drawAnnotations(const AnnotationLayout& layout, uint8_t* rgba, int width, int height, const std::string& font) {
    draw(layout, rgba, width, height, font);
}

void drawAnnotations(const AnnotationLayout& layout, float* rgba, int width, int height, const std::string& font) {
    draw(layout, rgba, width, height, font);
}

}  // namespace boldcast
