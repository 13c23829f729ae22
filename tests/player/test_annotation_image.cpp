// Annotation layouts drawn into premultiplied images with OpenImageIO's text rendering.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "boldcast/annotation_image.h"
#include "boldcast/error.h"

using namespace boldcast;

TEST_CASE("annotation image: fills and glyphs go over a premultiplied image and keep it premultiplied", "[annotation]") {
    const int W = 100, H = 80;
    std::vector<uint8_t> img(W * H * 4, 0);
    // A half-covered background pixel: premultiplied (100, 50, 0) at alpha 128.
    for (size_t i = 0; i < img.size(); i += 4) {
        img[i] = 100;
        img[i + 1] = 50;
        img[i + 3] = 128;
    }
    AnnotationLayout l;
    l.fills.push_back({{10, 10, 5, 4}, {20, 200, 90, 255}});   // opaque: exactly its colour
    l.fills.push_back({{30, 10, 2, 2}, {255, 0, 0, 128}});     // half: over
    AnnotationText t;
    t.text = "L";
    t.x = 60;
    t.y = 50;
    t.size = 24;
    t.alignX = AlignX::Centre;
    t.alignY = AlignY::Centre;
    t.colour = {255, 255, 96, 255};
    l.texts.push_back(t);
    std::vector<float> imgF(img.size());
    for (size_t i = 0; i < img.size(); ++i) imgF[i] = img[i] / 255.0f;
    drawAnnotations(l, img.data(), W, H);
    drawAnnotations(l, imgF.data(), W, H);
    const auto px = [&](int x, int y) { return &img[(static_cast<size_t>(y) * W + x) * 4]; };
    const auto pf = [&](int x, int y) { return &imgF[(static_cast<size_t>(y) * W + x) * 4]; };
    for (int y = 10; y < 14; ++y)
        for (int x = 10; x < 15; ++x) {
            CHECK(px(x, y)[0] == 20);
            CHECK(px(x, y)[1] == 200);
            CHECK(px(x, y)[2] == 90);
            CHECK(px(x, y)[3] == 255);
            CHECK(pf(x, y)[1] == Approx(200 / 255.0));
        }
    CHECK(px(15, 10)[0] == 100);  // the fill's edge
    CHECK(px(9, 13)[3] == 128);
    // Over: a·c + (1 − a)·p with a = 128/255.
    const double a = 128 / 255.0;
    CHECK(px(30, 10)[0] == static_cast<int>(std::lround(a * 255 + (1 - a) * 100)));
    CHECK(px(30, 10)[1] == static_cast<int>(std::lround((1 - a) * 50)));
    CHECK(px(30, 10)[3] == static_cast<int>(std::lround(a * 255 + (1 - a) * 128)));
    CHECK(pf(30, 10)[0] == Approx(a + (1 - a) * 100 / 255.0));
    // The glyph: yellow pixels about its anchor, the image premultiplied throughout.
    double sx = 0, sy = 0, n = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const uint8_t* p = px(x, y);
            for (int c = 0; c < 3; ++c) CHECK(p[c] <= p[3]);
            if (p[0] > 200 && p[1] > 200 && p[2] < 120) {
                sx += x;
                sy += y;
                ++n;
            }
        }
    REQUIRE(n > 10);
    CHECK(std::fabs(sx / n - 60) < 3);
    CHECK(std::fabs(sy / n - 50) < 4);
    CHECK(px(5, 70)[0] == 100);  // far from everything: untouched

    SECTION("a missing font is an error naming it") {
        std::vector<uint8_t> small(16 * 16 * 4, 0);
        CHECK_THROWS_AS(drawAnnotations(l, small.data(), 16, 16, "/no/such/font.ttf"), IoError);
        CHECK_THROWS_WITH(drawAnnotations(l, small.data(), 16, 16, "/no/such/font.ttf"),
                          Catch::Contains("/no/such/font.ttf") && Catch::Contains("fonts-dejavu-core"));
    }
}
