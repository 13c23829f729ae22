// PNG bytes in memory (image_io's, for the reports' data: URIs): what is encoded decodes
// to the same pixels, and bytes that are no PNG are an error naming them.
#include <catch2/catch.hpp>
#include <cstdlib>

#include "boldcast/error.h"
#include "boldcast/image_memory.h"

using namespace boldcast;

TEST_CASE("png in memory: RGB and RGBA images decode to the pixels encoded") {
    const int w = 5, h = 3;
    std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 37 % 256);
    const std::vector<uint8_t> png = encodePng(rgb.data(), w, h, 3, "test image");
    REQUIRE(png.size() > 8);
    CHECK(png[1] == 'P');
    const DecodedImage d = decodePng(png, "test image");
    CHECK(d.width == w);
    CHECK(d.height == h);
    CHECK(d.channels == 3);
    CHECK(d.pixels == rgb);

    // Premultiplied RGBA, as the renderers write it: opaque and empty pixels come back
    // exactly; a translucent one through PNG's straight alpha, within a level.
    std::vector<uint8_t> rgba(static_cast<size_t>(w * h * 4), 0);
    for (size_t p = 0; p < static_cast<size_t>(w * h); ++p) {
        const uint8_t a = p % 3 == 0 ? 255 : p % 3 == 1 ? 0 : 128;
        for (size_t c = 0; c < 3; ++c) rgba[p * 4 + c] = static_cast<uint8_t>((p * 41 + c * 67) % 256 * a / 255);
        rgba[p * 4 + 3] = a;
    }
    const DecodedImage back = decodePng(encodePng(rgba.data(), w, h, 4, "rgba"), "rgba");
    REQUIRE(back.pixels.size() == rgba.size());
    CHECK(back.channels == 4);
    for (size_t i = 0; i < rgba.size(); ++i) {
        INFO("byte " << i);
        const uint8_t a = rgba[i / 4 * 4 + 3];
        if (a == 255 || a == 0) CHECK(back.pixels[i] == rgba[i]);
        else CHECK(std::abs(int(back.pixels[i]) - int(rgba[i])) <= 1);
    }
}

TEST_CASE("png in memory: bytes that are no PNG, and a size that cannot be encoded, are errors naming them") {
    const std::vector<uint8_t> junk = {'<', 'h', 't', 'm', 'l', '>', 0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    try {
        decodePng(junk, "thumbnail of sub-01");
        FAIL("decoded bytes that are no PNG");
    } catch (const FormatError& e) {
        CHECK(e.file() == "thumbnail of sub-01");
    }
    const uint8_t one[3] = {0, 0, 0};
    CHECK_THROWS_AS(encodePng(one, 0, 1, 3, "empty"), IoError);
    CHECK_THROWS_AS(encodePng(one, 1, 1, 5, "five channels"), IoError);
}
