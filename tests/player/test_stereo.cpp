// Stereo pairs (boldcast/stereo.h): the off-axis eye cameras against their geometry
// (parallel axes, the eyes the separation apart along the right, the plane of zero
// parallax through the volume's centre), eye images against mono renders, and the
// composition formulas on known pixels.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"
#include "boldcast/stereo.h"
#include "boldcast/view.h"
#include "test_paths.h"

namespace {

using namespace boldcast;

// A 40³ head-sized phantom (2 mm voxels, off the world origin): an off-centre ellipsoid
// with texture, so that a moved eye sees a different image, and activity on one side.
std::shared_ptr<const BcvFile> stereoScene(const std::string& path) {
    Grid g;
    g.dims = {40, 40, 40};
    g.indexToWorld = identity4();
    for (int a = 0; a < 3; ++a) {
        g.indexToWorld[static_cast<size_t>(a)][static_cast<size_t>(a)] = 2.0;
        g.indexToWorld[static_cast<size_t>(a)][3] = -39.0 + 5.0 * a;
    }
    FloatVolume v(g, 0.0f);
    for (int k = 0; k < 40; ++k)
        for (int j = 0; j < 40; ++j)
            for (int i = 0; i < 40; ++i) {
                const double x = (i - 21.0) / 14.0, y = (j - 19.0) / 16.0, z = (k - 20.0) / 12.0;
                if (x * x + y * y + z * z <= 1.0)
                    v.at(i, j, k) = static_cast<float>(60.0 + 180.0 * (0.5 + 0.5 * std::sin(0.7 * i + 0.3 * j - 0.5 * k)));
            }
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(v);
    std::vector<float> step(g.voxelCount(), 0.0f);
    for (int64_t k = 16; k < 24; ++k)
        for (int64_t j = 12; j < 20; ++j)
            for (int64_t i = 24; i < 30; ++i) step[g.index(i, j, k)] = 4.0f;
    w.beginActivity(g, 1, 2.0);
    w.addStep(step.data(), 0.0);
    w.finish(Json::object());
    return BcvFile::open(path);
}

RenderSettings frameOf(int w, int h) {
    RenderSettings s;
    s.width = w;
    s.height = h;
    s.camera.azimuthDeg = -35.0;
    s.camera.elevationDeg = 20.0;
    s.tf = presetTf("skin");
    return s;
}

std::vector<uint8_t> render(CpuRenderer& r, const RenderSettings& s) {
    std::vector<uint8_t> rgba(static_cast<size_t>(s.width) * s.height * 4, 0xAB);
    r.render(s, rgba.data());
    return rgba;
}

std::vector<uint8_t> renderFrame(CpuRenderer& r, const RenderSettings& s, const StereoSettings& st) {
    std::vector<uint8_t> rgba(static_cast<size_t>(s.width) * s.height * 4, 0xAB);
    renderStereo(r, s, st, rgba.data());
    return rgba;
}

// The w × h block of a frame `frameW` wide at (x0, y0).
std::vector<uint8_t> block(const std::vector<uint8_t>& frame, int frameW, int x0, int y0, int w, int h) {
    std::vector<uint8_t> out;
    for (int y = y0; y < y0 + h; ++y)
        out.insert(out.end(), frame.begin() + (static_cast<ptrdiff_t>(y) * frameW + x0) * 4,
                   frame.begin() + (static_cast<ptrdiff_t>(y) * frameW + x0 + w) * 4);
    return out;
}

glm::dvec3 toWorld(const BcvFile& f, const glm::vec3& index) {
    const Vec3 p = transformPoint(f.brickSpace().indexToWorld, {index.x, index.y, index.z});
    return {p[0], p[1], p[2]};
}
glm::dvec3 linearToWorld(const BcvFile& f, const glm::vec3& v) {
    const Mat4& m = f.brickSpace().indexToWorld;
    glm::dvec3 r;
    for (int i = 0; i < 3; ++i) r[i] = m[static_cast<size_t>(i)][0] * v.x + m[static_cast<size_t>(i)][1] * v.y + m[static_cast<size_t>(i)][2] * v.z;
    return r;
}

// The pixel (px, py) whose ray passes through `p` (brick index space): p − eye = λ·(base + u·du + w·dv) solved for u, w.
std::array<double, 2> project(const shared::ViewRays& v, const glm::dvec3& p) {
    const glm::dmat3 m(glm::dvec3(v.base), glm::dvec3(v.du), glm::dvec3(v.dv));
    const glm::dvec3 c = glm::inverse(m) * (p - glm::dvec3(v.eye));  // λ·(1, u, w)
    const double u = c.y / c.x, w = c.z / c.x;
    return {(u - v.uOffset) / v.uScale, (w - v.vOffset) / v.vScale};
}

}  // namespace

TEST_CASE("stereo: with zero separation both eyes are the mono image", "[stereo]") {
    const auto file = stereoScene(test::scratchDir("stereo_zero") + "/s.bcv");
    CpuRenderer r(file);
    const RenderSettings frame = frameOf(96, 64);
    for (const StereoLayout layout : {StereoLayout::SideBySide, StereoLayout::TopBottom, StereoLayout::Anaglyph}) {
        INFO(stereoLayoutName(layout));
        const StereoSettings st{layout, 0.0};
        const RenderSettings left = eyeSettings(frame, st, Eye::Left), right = eyeSettings(frame, st, Eye::Right);
        RenderSettings mono = frame;
        mono.width = left.width;
        mono.height = left.height;
        const std::vector<uint8_t> expected = render(r, mono);
        CHECK(render(r, left) == expected);
        CHECK(render(r, right) == expected);
        const std::vector<uint8_t> composed = renderFrame(r, frame, st);
        if (layout == StereoLayout::SideBySide) {
            CHECK(block(composed, 96, 0, 0, 48, 64) == expected);
            CHECK(block(composed, 96, 48, 0, 48, 64) == expected);
        } else if (layout == StereoLayout::TopBottom) {
            CHECK(block(composed, 96, 0, 0, 96, 32) == expected);
            CHECK(block(composed, 96, 0, 32, 96, 32) == expected);
        }
    }
}

TEST_CASE("stereo: each eye of the frame is a mono render with that eye's off-axis camera", "[stereo]") {
    const auto file = stereoScene(test::scratchDir("stereo_eyes") + "/s.bcv");
    CpuRenderer r(file);
    const RenderSettings frame = frameOf(96, 64);
    const StereoSettings sbs{StereoLayout::SideBySide, 64.0};
    const RenderSettings left = eyeSettings(frame, sbs, Eye::Left), right = eyeSettings(frame, sbs, Eye::Right);
    CHECK(left.width == 48);
    CHECK(left.height == 64);
    CHECK(left.camera.eyeOffsetMm == -32.0);
    CHECK(right.camera.eyeOffsetMm == 32.0);
    const std::vector<uint8_t> l = render(r, left), rr = render(r, right);
    RenderSettings mono = left;
    mono.camera.eyeOffsetMm = 0.0;
    // The eyes see different images (the scene has depth), both different from the middle.
    CHECK(l != rr);
    CHECK(l != render(r, mono));
    const std::vector<uint8_t> composed = renderFrame(r, frame, sbs);
    CHECK(block(composed, 96, 0, 0, 48, 64) == l);
    CHECK(block(composed, 96, 48, 0, 48, 64) == rr);

    const StereoSettings tb{StereoLayout::TopBottom, 40.0};
    const RenderSettings top = eyeSettings(frame, tb, Eye::Left), bottom = eyeSettings(frame, tb, Eye::Right);
    CHECK(top.width == 96);
    CHECK(top.height == 32);
    const std::vector<uint8_t> tbFrame = renderFrame(r, frame, tb);
    CHECK(block(tbFrame, 96, 0, 0, 96, 32) == render(r, top));
    CHECK(block(tbFrame, 96, 0, 32, 96, 32) == render(r, bottom));

    const StereoSettings ana{StereoLayout::Anaglyph, 64.0};
    const std::vector<uint8_t> al = render(r, eyeSettings(frame, ana, Eye::Left)), ar = render(r, eyeSettings(frame, ana, Eye::Right));
    std::vector<uint8_t> expected(al.size());
    composeStereo(StereoLayout::Anaglyph, al.data(), ar.data(), 96, 64, expected.data());
    CHECK(renderFrame(r, frame, ana) == expected);
}

TEST_CASE("stereo: parallel eye cameras, the separation apart, zero parallax at the volume centre", "[stereo]") {
    const auto file = stereoScene(test::scratchDir("stereo_geometry") + "/s.bcv");
    const RenderSettings frame = frameOf(96, 64);
    for (const double pan : {0.0, 0.3}) {
        RenderSettings f = frame;
        f.camera.panX = pan;
        f.camera.zoom = 1.7;
        const StereoSettings st{StereoLayout::SideBySide, 64.0};
        const RenderSettings rl = resolveSettings(*file, eyeSettings(f, st, Eye::Left));
        const RenderSettings rr = resolveSettings(*file, eyeSettings(f, st, Eye::Right));
        RenderSettings rm = rl;
        rm.camera.eyeOffsetMm = 0.0;
        const shared::ViewRays vl = viewRays(*file, rl), vr = viewRays(*file, rr), vm = viewRays(*file, rm);
        // Not toe-in: one forward direction, the eyes 64 mm apart along the camera's right.
        CHECK(vl.dir == vm.dir);
        CHECK(vr.dir == vm.dir);
        const glm::dvec3 el = toWorld(*file, vl.eye), er = toWorld(*file, vr.eye), em = toWorld(*file, vm.eye);
        const glm::dvec3 right = glm::normalize(linearToWorld(*file, vm.du));
        CHECK(glm::length(er - el) == Approx(64.0).epsilon(1e-5));
        CHECK(glm::dot(glm::normalize(er - el), right) == Approx(1.0).epsilon(1e-6));
        CHECK(glm::length((el + er) / 2.0 - em) == Approx(0.0).margin(1e-3));
        // The volume's centre lands on one pixel in both eyes and the mono view; a point in
        // front of it (toward the camera) lies further right in the left eye (crossed parallax).
        const auto& dims = file->brickSpace().dims;
        const glm::dvec3 centre(static_cast<double>(dims[0] - 1) / 2.0, static_cast<double>(dims[1] - 1) / 2.0, static_cast<double>(dims[2] - 1) / 2.0);
        const std::array<double, 2> pl = project(vl, centre), pr = project(vr, centre), pm = project(vm, centre);
        CHECK(pl[0] == Approx(pm[0]).margin(1e-3));
        CHECK(pl[1] == Approx(pm[1]).margin(1e-3));
        CHECK(pr[0] == Approx(pm[0]).margin(1e-3));
        CHECK(pr[1] == Approx(pm[1]).margin(1e-3));
        const glm::dvec3 near = centre - 10.0 * glm::dvec3(vm.dir);
        CHECK(project(vl, near)[0] > project(vr, near)[0] + 1.0);
    }
}

TEST_CASE("stereo: composition formulas on known pixels", "[stereo]") {
    // Rec.709 luma in 1/10000 weights, rounded half up.
    CHECK(luma709(255, 255, 255) == 255);
    CHECK(luma709(255, 0, 0) == 54);    // 0.2126 · 255 = 54.21
    CHECK(luma709(0, 255, 0) == 182);   // 0.7152 · 255 = 182.38
    CHECK(luma709(0, 0, 255) == 18);    // 0.0722 · 255 = 18.41
    CHECK(luma709(100, 50, 200) == 71);  // 21.26 + 35.76 + 14.44 = 71.46

    // Anaglyph, 2 × 1: red the left eye's luma, green and blue the right eye's, alpha the larger.
    const uint8_t left[8] = {255, 0, 0, 255, 100, 50, 200, 210};
    const uint8_t right[8] = {0, 255, 0, 200, 0, 0, 0, 0};
    uint8_t out[8] = {};
    composeStereo(StereoLayout::Anaglyph, left, right, 2, 1, out);
    const uint8_t anaglyph[8] = {54, 182, 182, 255, 71, 0, 0, 210};
    CHECK(std::vector<uint8_t>(out, out + 8) == std::vector<uint8_t>(anaglyph, anaglyph + 8));

    const float lf[4] = {1.0f, 0.0f, 0.0f, 1.0f}, rf[4] = {0.0f, 0.0f, 1.0f, 0.5f};
    float of[4] = {};
    composeStereo(StereoLayout::Anaglyph, lf, rf, 1, 1, of);
    CHECK(of[0] == Approx(0.2126f));
    CHECK(of[1] == Approx(0.0722f));
    CHECK(of[2] == Approx(0.0722f));
    CHECK(of[3] == 1.0f);

    // Side by side: the left eye's 1 × 2 column, then the right eye's; top-bottom: the left eye's 2 × 1 row on top.
    const uint8_t a[8] = {1, 2, 3, 4, 5, 6, 7, 8}, b[8] = {11, 12, 13, 14, 15, 16, 17, 18};
    uint8_t sbs[16] = {};
    composeStereo(StereoLayout::SideBySide, a, b, 2, 2, sbs);
    const uint8_t sbsExpected[16] = {1, 2, 3, 4, 11, 12, 13, 14, 5, 6, 7, 8, 15, 16, 17, 18};
    CHECK(std::vector<uint8_t>(sbs, sbs + 16) == std::vector<uint8_t>(sbsExpected, sbsExpected + 16));
    uint8_t tb[16] = {};
    composeStereo(StereoLayout::TopBottom, a, b, 2, 2, tb);
    const uint8_t tbExpected[16] = {1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13, 14, 15, 16, 17, 18};
    CHECK(std::vector<uint8_t>(tb, tb + 16) == std::vector<uint8_t>(tbExpected, tbExpected + 16));
}

TEST_CASE("stereo: bad layouts, separations and sizes throw naming the field and value", "[stereo]") {
    CHECK(stereoLayoutFromName("sbs", "--stereo") == StereoLayout::SideBySide);
    CHECK(stereoLayoutFromName("top-bottom", "--stereo") == StereoLayout::TopBottom);
    CHECK(stereoLayoutFromName("anaglyph", "--stereo") == StereoLayout::Anaglyph);
    CHECK(stereoLayoutFromName("off", "--stereo") == StereoLayout::Off);
    CHECK_THROWS_WITH(stereoLayoutFromName("side-by-side", "--stereo"), Catch::Contains("--stereo = side-by-side"));

    const RenderSettings frame = frameOf(96, 64);
    auto fails = [&](RenderSettings f, StereoSettings st, const std::string& what) {
        INFO(what);
        CHECK_THROWS_AS(eyeSettings(f, st, Eye::Left), SettingsError);
        CHECK_THROWS_WITH(eyeSettings(f, st, Eye::Left), Catch::Contains(what));
    };
    fails(frame, {StereoLayout::SideBySide, -1.0}, "StereoSettings::eyeSeparationMm = -1");
    fails(frame, {StereoLayout::Anaglyph, 201.0}, "StereoSettings::eyeSeparationMm = 201");
    fails(frame, {StereoLayout::Anaglyph, std::nan("")}, "StereoSettings::eyeSeparationMm = nan");
    RenderSettings odd = frame;
    odd.width = 95;
    odd.height = 63;
    fails(odd, {StereoLayout::SideBySide, 64.0}, "RenderSettings::width = 95");
    fails(odd, {StereoLayout::TopBottom, 64.0}, "RenderSettings::height = 63");
    CHECK_NOTHROW(eyeSettings(odd, {StereoLayout::Anaglyph, 64.0}, Eye::Left));
    RenderSettings ortho = frame;
    ortho.camera.perspective = false;
    fails(ortho, {StereoLayout::Anaglyph, 64.0}, "StereoSettings::layout = anaglyph");
    fails(frame, {StereoLayout::Off, 64.0}, "StereoSettings::layout = off");
    // The camera's own check, for a front end that sets an eye by hand.
    RenderSettings eye = frame;
    eye.camera.eyeOffsetMm = 101.0;
    CHECK_THROWS_WITH(checkSettings(eye), Catch::Contains("Camera::eyeOffsetMm = 101"));
    eye.camera.eyeOffsetMm = 20.0;
    eye.camera.perspective = false;
    CHECK_THROWS_WITH(checkSettings(eye), Catch::Contains("orthographic"));
}
