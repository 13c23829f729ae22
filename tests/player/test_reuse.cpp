// Reuse at a still view (boldcast/reuse.h) in the CPU renderer: every frame of a
// played sequence the same bytes as a full redraw, across the settings that change
// what a ray meets (thresholds, LUTs, clip planes, modes, blends, steps, ERT, skipping),
// time steps that skip and wrap, float output and alternating views; anything but the
// time changing draws whole again; the screen rectangles bound every pixel that changes.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/lut.h"
#include "boldcast/raycast.h"
#include "boldcast/reuse.h"
#include "boldcast/sequence.h"
#include "boldcast/skip_grid.h"
#include "boldcast/transfer.h"
#include "boldcast/view.h"
#include "test_paths.h"

namespace {

using namespace boldcast;

double dbl(int64_t v) { return static_cast<double>(v); }

// A head-like scene: air, a bright scalp shell, a textured brain inside it, on 1 mm
// voxels; activity on a 2 mm functional grid (slightly rotated) in blobs that move
// from step to step, one step with nothing above the threshold and one with a
// negative blob. Threshold 1.
std::shared_ptr<const BcvFile> headScene(const std::string& path, int64_t& steps) {
    const std::array<int64_t, 3> dims{40, 44, 36};
    Grid g;
    g.dims = dims;
    g.indexToWorld = identity4();
    for (int a = 0; a < 3; ++a) g.indexToWorld[a][3] = -(dbl(dims[a]) - 1.0) / 2.0;
    FloatVolume v(g, 0.0f);
    for (int64_t k = 0; k < dims[2]; ++k)
        for (int64_t j = 0; j < dims[1]; ++j)
            for (int64_t i = 0; i < dims[0]; ++i) {
                const double x = (dbl(i) - 19.5) / 17.0, y = (dbl(j) - 21.5) / 19.0, z = (dbl(k) - 17.5) / 15.0;
                const double r = std::sqrt(x * x + y * y + z * z);
                if (r > 1.0) continue;
                const double tex = 0.5 + 0.5 * std::sin(0.7 * dbl(i) + 0.3 * dbl(k)) * std::cos(0.5 * dbl(j));
                v.at(i, j, k) = static_cast<float>(r > 0.85 ? 200.0 : std::floor(50.0 + 90.0 * tex));
            }
    Grid f;
    f.dims = {20, 22, 18};
    f.indexToWorld = identity4();
    const double a = 0.1, c = std::cos(a), s = std::sin(a);
    const double R[3][3] = {{2 * c, -2 * s, 0}, {2 * s, 2 * c, 0}, {0, 0, 2}};
    for (int r = 0; r < 3; ++r) {
        for (int q = 0; q < 3; ++q) f.indexToWorld[r][q] = R[r][q];
        double t = 0;
        for (int q = 0; q < 3; ++q) t -= R[r][q] * (dbl(f.dims[q]) - 1.0) / 2.0;
        f.indexToWorld[r][3] = t;
    }
    steps = 10;
    std::vector<std::vector<float>> act(static_cast<size_t>(steps));
    const size_t n = static_cast<size_t>(f.dims[0] * f.dims[1] * f.dims[2]);
    for (int64_t t = 0; t < steps; ++t) {
        std::vector<float>& a3 = act[static_cast<size_t>(t)];
        a3.assign(n, 0.0f);
        if (t == 4) continue;  // nothing above the threshold
        const double bx = 5.0 + 1.1 * dbl(t), by = 8.0 + 0.6 * dbl(t % 5), bz = 9.0;
        for (int64_t k = 0; k < f.dims[2]; ++k)
            for (int64_t j = 0; j < f.dims[1]; ++j)
                for (int64_t i = 0; i < f.dims[0]; ++i) {
                    const double d2 = (dbl(i) - bx) * (dbl(i) - bx) + (dbl(j) - by) * (dbl(j) - by) + (dbl(k) - bz) * (dbl(k) - bz);
                    const double e2 = (dbl(i) - 13) * (dbl(i) - 13) + (dbl(j) - 14) * (dbl(j) - 14) + (dbl(k) - 6) * (dbl(k) - 6);
                    float val = static_cast<float>(3.0 * std::exp(-d2 / 6.0));
                    if (t % 3 == 1) val -= static_cast<float>(2.5 * std::exp(-e2 / 4.0));
                    a3[static_cast<size_t>(i + f.dims[0] * (j + f.dims[1] * k))] = std::fabs(val) < 0.2f ? 0.0f : val;
                }
    }
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(v);
    w.beginActivity(f, steps, 2.0);
    for (int64_t t = 0; t < steps; ++t) w.addStep(act[static_cast<size_t>(t)].data(), 2.0 * dbl(t));
    w.finish(Json::object());
    return BcvFile::open(path);
}

struct Played {
    int reusedFrames = 0;
    uint64_t pixelsRedrawn = 0, pixels = 0, samplesReuse = 0, samplesFull = 0, unavoidable = 0;
};

// `frames` frames from s.time, `timeStep` apart (wrapping): reuse on and off, each frame
// compared byte for byte (and float for float when `floats`).
Played play(CpuRenderer& reuse, CpuRenderer& full, RenderSettings s, int frames, int timeStep, int64_t steps, bool floats = false) {
    Played p;
    const size_t n = static_cast<size_t>(s.width) * static_cast<size_t>(s.height) * 4;
    std::vector<uint8_t> a(n), b(n);
    std::vector<float> af(floats ? n : 0), bf(floats ? n : 0);
    const int64_t time0 = s.time;
    for (int f = 0; f < frames; ++f) {
        s.time = sequenceTime(time0, f, timeStep, steps);
        RenderSettings off = s;
        off.reuse = false;
        s.reuse = true;
        RenderStats ra, rb;
        // The buffer given holds garbage: a reused frame must not depend on what the caller kept.
        std::fill(a.begin(), a.end(), uint8_t(0x5a));
        reuse.render(s, a.data(), &ra, floats ? af.data() : nullptr);
        full.render(off, b.data(), &rb, floats ? bf.data() : nullptr);
        INFO("frame " << f << " time " << s.time);
        REQUIRE(a == b);
        if (floats) REQUIRE(af == bf);
        CHECK(!rb.reused);
        CHECK(rb.pixelsRedrawn == n / 4);
        CHECK(rb.unavoidableSamples == rb.samples);
        CHECK(ra.unavoidableSamples <= ra.samples);
        CHECK(ra.reused == (f > 0));
        if (f == 0) CHECK(ra.pixelsRedrawn == n / 4);
        p.reusedFrames += ra.reused;
        p.pixelsRedrawn += ra.pixelsRedrawn;
        p.pixels += n / 4;
        p.samplesReuse += ra.samples;
        p.samplesFull += rb.samples;
        p.unavoidable += ra.unavoidableSamples;
    }
    return p;
}

}  // namespace

TEST_CASE("reuse: every frame of a still view playing equals the full redraw", "[reuse]") {
    int64_t steps = 0;
    const auto file = headScene(test::scratchDir("reuse_play") + "/head.bcv", steps);
    CpuRenderer reuse(file), full(file);
    struct Case {
        const char* name;
        void (*edit)(RenderSettings&);
    };
    const Case cases[] = {
        {"default", [](RenderSettings&) {}},
        {"over, brain", [](RenderSettings& s) {
             s.blend = shared::kBlendActivityOverAnatomy;
             s.tf = presetTf("brain");
         }},
        {"clip plane", [](RenderSettings& s) { s.clips.push_back({{-1, 0, 0}, 2.0}); }},
        {"two clips, orthographic", [](RenderSettings& s) {
             s.clips.push_back({{0, 1, 0.3}, 4.0});
             s.clips.push_back({{0, 0, 1}, 6.0});
             s.camera.perspective = false;
         }},
        {"activity mode", [](RenderSettings& s) { s.mode = shared::kModeActivity; }},
        {"structural mode", [](RenderSettings& s) { s.mode = shared::kModeStructural; }},
        {"mip", [](RenderSettings& s) { s.mode = shared::kModeMip; }},
        {"luts, thresholds", [](RenderSettings& s) {
             s.lut = builtinLut("nih");
             s.posLut = builtinLut("hot");
             s.negLut = builtinLut("winter");
             s.thresholdPos = 1.7;
             s.thresholdNeg = 0.6;
         }},
        {"threshold above everything", [](RenderSettings& s) { s.thresholdPos = s.thresholdNeg = 50.0; }},
        {"no skipping", [](RenderSettings& s) { s.skip = false; }},
        {"no ERT, step 0.5", [](RenderSettings& s) {
             s.useErt = false;
             s.step = 0.5;
         }},
        {"low ERT, step 1.7, gain 3", [](RenderSettings& s) {
             s.ert = 0.5;
             s.step = 1.7;
             s.activityOpacity = 3.0;
         }},
        {"window, skin", [](RenderSettings& s) {
             s.windowLo = 40;
             s.windowHi = 160;
             s.tf = presetTf("skin");
         }},
    };
    int caseNo = 0;
    uint64_t redrawn = 0, pixels = 0;
    for (const Case& c : cases)
        for (const int timeStep : {1, 3, 0}) {
            RenderSettings s;
            s.width = 61;
            s.height = 47;
            s.camera.azimuthDeg = -50.0 + 17.0 * caseNo;
            s.camera.elevationDeg = 15.0 - 3.0 * caseNo;
            s.camera.zoom = 1.2;
            s.thresholdPos = s.thresholdNeg = 1.0;
            s.time = caseNo % steps;
            c.edit(s);
            INFO(c.name << ", time step " << timeStep);
            const Played p = play(reuse, full, s, 14, timeStep, steps);
            CHECK(p.reusedFrames == 13);
            redrawn += p.pixelsRedrawn;
            pixels += p.pixels;
            // Resumed rays classify what the full redraw would from their fronts on, by the union's
            // cells: no more in all, except where activity is all there is to sample (activity
            // mode), where the union's wider activity cells cost samples the step's would skip.
            if (std::string(c.name) != "activity mode") CHECK(p.samplesReuse <= p.samplesFull);
            if (timeStep == 0 || c.edit == cases[6].edit || c.edit == cases[5].edit) CHECK(p.pixelsRedrawn == 61u * 47u);
            ++caseNo;
        }
    // Over the matrix, most pixels were kept.
    CHECK(redrawn < pixels / 2);
}

TEST_CASE("reuse: float output, and a stereo-like pair of alternating views, each keep their frames", "[reuse]") {
    int64_t steps = 0;
    const auto file = headScene(test::scratchDir("reuse_float") + "/head.bcv", steps);
    CpuRenderer reuse(file), full(file);
    RenderSettings s;
    s.width = 40;
    s.height = 36;
    s.camera.azimuthDeg = 30;
    const Played p = play(reuse, full, s, 12, 1, steps, true);
    CHECK(p.reusedFrames == 11);
    // Two views by turns (the eyes of a pair): after one frame each, every frame reuses.
    RenderSettings left = s, right = s;
    left.camera.azimuthDeg = 28;
    right.camera.azimuthDeg = 32;
    const size_t n = 40u * 36u * 4u;
    std::vector<uint8_t> a(n), b(n);
    for (int f = 0; f < 12; ++f) {
        RenderSettings e = f % 2 ? right : left;
        e.time = f / 2;
        RenderStats st;
        reuse.render(e, a.data(), &st);
        e.reuse = false;
        full.render(e, b.data());
        REQUIRE(a == b);
        CHECK(st.reused == (f >= 2));
    }
}

TEST_CASE("reuse: a camera move, a resize or a settings change draws the whole frame again", "[reuse]") {
    int64_t steps = 0;
    const auto file = headScene(test::scratchDir("reuse_invalidate") + "/head.bcv", steps);
    CpuRenderer reuse(file), full(file);
    RenderSettings s;
    s.width = 48;
    s.height = 40;
    s.camera.azimuthDeg = -20;
    struct Change {
        const char* name;
        void (*edit)(RenderSettings&);
    };
    const Change changes[] = {
        {"azimuth", [](RenderSettings& r) { r.camera.azimuthDeg += 0.5; }},
        {"elevation", [](RenderSettings& r) { r.camera.elevationDeg += 1; }},
        {"zoom", [](RenderSettings& r) { r.camera.zoom *= 1.1; }},
        {"pan", [](RenderSettings& r) { r.camera.panX += 0.05; }},
        {"projection", [](RenderSettings& r) { r.camera.perspective = !r.camera.perspective; }},
        {"field of view", [](RenderSettings& r) { r.camera.fovDeg += 2; }},
        {"eye offset", [](RenderSettings& r) { r.camera.eyeOffsetMm = 32; }},
        {"width", [](RenderSettings& r) { r.width += 8; }},
        {"height", [](RenderSettings& r) { r.height -= 4; }},
        {"threshold", [](RenderSettings& r) { r.thresholdPos = 1.3; }},
        {"negative threshold", [](RenderSettings& r) { r.thresholdNeg = 1.3; }},
        {"LUT", [](RenderSettings& r) { r.lut = builtinLut("hot"); }},
        {"positive LUT", [](RenderSettings& r) { r.posLut = builtinLut("redyell"); }},
        {"negative LUT", [](RenderSettings& r) { r.negLut = builtinLut("bluegrn"); }},
        {"window", [](RenderSettings& r) {
             r.windowLo = 20;
             r.windowHi = 180;
         }},
        {"opacity", [](RenderSettings& r) { r.tf = presetTf("seed"); }},
        {"mode", [](RenderSettings& r) { r.mode = shared::kModeActivity; }},
        {"blend", [](RenderSettings& r) { r.blend = shared::kBlendActivityOverAnatomy; }},
        {"gain", [](RenderSettings& r) { r.activityOpacity = 2; }},
        {"step", [](RenderSettings& r) { r.step = 0.8; }},
        {"ERT", [](RenderSettings& r) { r.ert = 0.7; }},
        {"ERT off", [](RenderSettings& r) { r.useErt = false; }},
        {"skip", [](RenderSettings& r) { r.skip = false; }},
        {"clip", [](RenderSettings& r) { r.clips.push_back({{1, 0, 0}, 0.0}); }},
    };
    for (const Change& c : changes) {
        INFO(c.name);
        RenderSettings a = s;
        a.time = 2;
        std::vector<uint8_t> img(static_cast<size_t>(a.width) * a.height * 4);
        RenderStats st;
        reuse.render(a, img.data(), &st);
        a.time = 3;
        reuse.render(a, img.data(), &st);
        REQUIRE(st.reused);
        RenderSettings b = a;
        c.edit(b);
        std::vector<uint8_t> got(static_cast<size_t>(b.width) * b.height * 4), want(got.size());
        reuse.render(b, got.data(), &st);
        CHECK(!st.reused);
        CHECK(st.pixelsRedrawn == static_cast<uint64_t>(b.width) * static_cast<uint64_t>(b.height));
        RenderSettings off = b;
        off.reuse = false;
        full.render(off, want.data());
        CHECK(got == want);
        // Neither of the last two views is the one before the change: the cache holds both.
        reuse.render(a, img.data(), &st);
        CHECK(st.reused);
    }
    // reuse = false itself keeps nothing and is no change of view.
    RenderSettings a = s;
    std::vector<uint8_t> img(static_cast<size_t>(a.width) * a.height * 4);
    RenderStats st;
    reuse.render(a, img.data(), &st);
    a.reuse = false;
    reuse.render(a, img.data(), &st);
    CHECK(!st.reused);
    a.reuse = true;
    a.time = 5;
    reuse.render(a, img.data(), &st);
    CHECK(st.reused);
    CHECK(sameView(reuse.resolved(a), reuse.resolved(s)));
}

TEST_CASE("reuse: the bricks' and the visible voxels' rectangles hold every pixel that differs between two steps", "[reuse]") {
    int64_t steps = 0;
    const auto file = headScene(test::scratchDir("reuse_rects") + "/head.bcv", steps);
    CpuRenderer r(file);
    SkipGrid grid(*file);
    int differing = 0, outside = 0, outsideFine = 0;
    int64_t masked = 0, fineMasked = 0, total = 0;
    std::vector<uint8_t> scratch;
    for (int v = 0; v < 8; ++v) {
        RenderSettings s;
        s.width = 57;
        s.height = 45;
        s.reuse = false;
        s.camera.azimuthDeg = 45.0 * v;
        s.camera.elevationDeg = v % 2 ? 30 : -10;
        s.camera.perspective = v % 3 != 0;
        s.camera.zoom = v == 5 ? 3.0 : 1.0;  // zoomed in: boxes that leave the frame are clipped
        s.thresholdPos = s.thresholdNeg = 1.0;
        for (int64_t t = 0; t + 1 < steps; ++t) {
            RenderSettings a = s, b = s;
            a.time = t;
            b.time = t + 1;
            std::vector<uint8_t> ia(57u * 45u * 4u), ib(ia.size());
            r.render(a, ia.data());
            r.render(b, ib.data());
            const RenderSettings ra = r.resolved(a), rb = r.resolved(b);
            const auto rects = changedRects(*file, viewRays(*file, ra), s.width, s.height, grid.cellSize(),
                                            activityBricks(*file, ra, file->stepBounds(a.time)),
                                            activityBricks(*file, rb, file->stepBounds(b.time)));
            std::vector<ScreenRect> fine = visibleActivityRects(*file, ra, viewRays(*file, ra), file->stepVolume(a.time, scratch),
                                                              file->stepInfo(a.time).scale);
            const std::vector<ScreenRect> fineB = visibleActivityRects(*file, rb, viewRays(*file, rb), file->stepVolume(b.time, scratch),
                                                                      file->stepInfo(b.time).scale);
            fine.insert(fine.end(), fineB.begin(), fineB.end());
            std::vector<uint8_t> mask, fineMask;
            masked += rectMask(rects, s.width, s.height, mask);
            fineMasked += rectMask(fine, s.width, s.height, fineMask);
            total += int64_t(s.width) * s.height;
            for (size_t p = 0; p < mask.size(); ++p) {
                const bool differs = !std::equal(ia.begin() + 4 * p, ia.begin() + 4 * p + 4, ib.begin() + 4 * p);
                differing += differs;
                outside += differs && !mask[p];
                outsideFine += differs && !fineMask[p];
            }
        }
    }
    CHECK(differing > 500);  // the steps do change the picture
    CHECK(outside == 0);
    CHECK(outsideFine == 0);
    CHECK(masked < total);  // and the rectangles leave some of it alone
    CHECK(fineMasked < masked);
}

TEST_CASE("reuse: projectPoint inverts the pixel rays", "[reuse]") {
    int64_t steps = 0;
    const auto file = headScene(test::scratchDir("reuse_project") + "/head.bcv", steps);
    for (const bool persp : {true, false}) {
        RenderSettings s;
        s.width = 80;
        s.height = 50;
        s.camera.azimuthDeg = 37;
        s.camera.elevationDeg = 21;
        s.camera.perspective = persp;
        s.camera.panX = 0.1;
        const auto rays = viewRays(*file, resolveSettings(*file, s));
        for (const auto& pix : {std::array<float, 2>{30, 18}, {40, 25}, {52, 31}}) {
            shared::Ray ray{};
            REQUIRE(shared::pixelRay(rays, pix[0], pix[1], ray));
            const float t = 0.5f * (ray.c0 + ray.c1);
            const double p[3] = {ray.o.x + t * ray.d.x, ray.o.y + t * ray.d.y, ray.o.z + t * ray.d.z};
            double px = 0, py = 0;
            REQUIRE(projectPoint(rays, p, px, py));
            CHECK(px == Approx(pix[0]).margin(1e-3));
            CHECK(py == Approx(pix[1]).margin(1e-3));
        }
        // Behind the eye (perspective): no pixel.
        if (persp) {
            const double behind[3] = {2.0 * rays.eye.x - 20.0, 2.0 * rays.eye.y - 22.0, 2.0 * rays.eye.z - 18.0};
            double px, py;
            CHECK(!projectPoint(rays, behind, px, py));
        }
    }
}
