// Reuse at a still view in the GL renderer (RenderSettings::reuse, boldcast/reuse.h): a
// renderer that redraws only what each time step can change gives, frame after frame,
// the bytes of a second renderer that redraws everything; a change of view primes again.
#include <GLFW/glfw3.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/gl_renderer.h"
#include "boldcast/prep.h"
#include "boldcast/raycast.h"
#include "boldcast/simulate.h"
#include "boldcast/skip_grid.h"
#include "gl/gl_api.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;

namespace {

struct GlContext {
    GLFWwindow* window = nullptr;
    GlContext() {
        test::requireDisplay();
        if (!glfwInit()) FAIL("glfwInit failed although a display is set (DISPLAY=" << std::string(std::getenv("DISPLAY") ? std::getenv("DISPLAY") : "") << ")");
        glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
        glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
        glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
        glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
        glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
        window = glfwCreateWindow(64, 64, "boldcast reuse tests", nullptr, nullptr);
        if (!window) FAIL("no OpenGL 3.3 core context");
        glfwMakeContextCurrent(window);
    }
};
void requireContext() { static GlContext context; }

// Colin27 with simulated activity, prepped once per process.
std::shared_ptr<const BcvFile> runFile() {
    static const std::string path = [] {
        const std::string dir = test::scratchDir("gl_reuse_run");
        SimulateOptions so;
        so.seed = 3;
        writeSimulatedRun(simulateRun(so), dir);
        PrepOptions po;
        po.func = dir + "/func.nii.gz";
        po.structural = dir + "/struct.nii.gz";
        po.output = dir + "/run.bcv";
        po.quiet = true;
        po.progress = false;
        runPrep(po);
        return po.output;
    }();
    return BcvFile::open(path);
}

using Image = std::vector<uint8_t>;

Image glImage(GlRenderer& r, const RenderSettings& s, RenderStats* st = nullptr) {
    Image img(static_cast<size_t>(s.width) * s.height * 4);
    r.render(s, img.data(), st);
    return img;
}

// Pixels that differ between two images.
size_t differing(const Image& a, const Image& b) {
    REQUIRE(a.size() == b.size());
    size_t n = 0;
    for (size_t i = 0; i < a.size(); i += 4) n += std::memcmp(a.data() + i, b.data() + i, 4) != 0;
    return n;
}

// The number of bricks visible at step t (activity at or past the resolved thresholds).
size_t visibleBricks(GlRenderer& r, const RenderSettings& s, int64_t t) {
    const RenderSettings rs = r.resolved(s);
    const auto b = activityBricks(r.file(), rs, r.file().stepBounds(t));
    return static_cast<size_t>(std::count_if(b.begin(), b.end(), [](uint8_t v) { return v != 0; }));
}

// A caller's framebuffer for draw(): one RGBA8 colour texture.
struct CallerFbo {
    GLuint fbo = 0, tex = 0;
    int w, h;
    CallerFbo(int width, int height) : w(width), h(height) {
        glGenTextures(1, &tex);
        glBindTexture(GL_TEXTURE_2D, tex);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        glGenFramebuffers(1, &fbo);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex, 0);
        REQUIRE(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE);
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
    }
    ~CallerFbo() {
        glDeleteFramebuffers(1, &fbo);
        glDeleteTextures(1, &tex);
    }
    // Its pixels, row 0 at the top as render() gives them.
    Image read() const {
        Image rows(static_cast<size_t>(w) * h * 4), img(rows.size());
        glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
        glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
        glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
        const size_t row = static_cast<size_t>(w) * 4;
        for (size_t y = 0; y < static_cast<size_t>(h); ++y) std::memcpy(img.data() + y * row, rows.data() + (h - 1 - y) * row, row);
        return img;
    }
};

struct Scene {
    const char* name;
    RenderSettings s;
};

std::vector<Scene> scenes(double lowThreshold) {
    std::vector<Scene> out;
    auto add = [&](const char* name, auto&& edit) {
        RenderSettings s;
        s.width = 120;
        s.height = 104;
        edit(s);
        out.push_back({name, s});
    };
    add("combined, translucent, front", [](RenderSettings&) {});
    add("combined, a threshold at which bricks come and go, hot and winter", [&](RenderSettings& s) {
        s.thresholdPos = s.thresholdNeg = lowThreshold;
        s.posLut = builtinLut("hot");
        s.negLut = builtinLut("winter");
        s.lut = builtinLut("nih");
        s.camera.azimuthDeg = 30;
        s.camera.elevationDeg = 15;
    });
    add("combined over anatomy, brain, cut at x = -20 mm, from the left", [](RenderSettings& s) {
        s.camera.azimuthDeg = -90;
        s.camera.elevationDeg = 10;
        s.blend = shared::kBlendActivityOverAnatomy;
        s.tf = presetTf("brain");
        s.clips.push_back({{-1, 0, 0}, 20.0});
    });
    add("activity only, gain 2, from above", [](RenderSettings& s) {
        s.mode = shared::kModeActivity;
        s.activityOpacity = 2.0;
        s.camera.elevationDeg = 80;
    });
    add("structural skin", [](RenderSettings& s) {
        s.mode = shared::kModeStructural;
        s.tf = presetTf("skin");
    });
    add("MIP, side", [](RenderSettings& s) {
        s.mode = shared::kModeMip;
        s.camera.azimuthDeg = 90;
    });
    add("combined, no skipping", [](RenderSettings& s) { s.skip = false; });
    add("combined, orthographic, zoomed, half steps, no ERT", [](RenderSettings& s) {
        s.camera.perspective = false;
        s.camera.zoom = 1.5;
        s.camera.panX = 0.15;
        s.step = 0.5;
        s.useErt = false;
    });
    add("combined, a threshold no step reaches", [](RenderSettings& s) { s.thresholdPos = s.thresholdNeg = 1e6; });
    return out;
}

// A threshold of the run's activity at which the number of visible bricks changes from
// step to step: a fifth of the way from the smallest to the largest per-step peak.
double comingAndGoing(const BcvFile& f) {
    float lo = 1e30f, hi = 0;
    for (int64_t t = 0; t < f.timesteps(); ++t) {
        const bcv::ActivityBound* b = f.stepBounds(t);
        float peak = 0;
        for (uint64_t i = 0; i < f.bricks().count(); ++i) peak = std::max({peak, b[i].posMax, -b[i].negMin});
        lo = std::min(lo, peak);
        hi = std::max(hi, peak);
    }
    return lo + 0.2 * (hi - lo);
}

}  // namespace

TEST_CASE("gl reuse: every frame of a still view is the full redraw's, byte for byte", "[gl][reuse]") {
    requireContext();
    const auto file = runFile();
    const int64_t steps = file->timesteps();
    REQUIRE(steps >= 12);
    GlRenderer reusing(file), full(file);
    const double low = comingAndGoing(*file);
    uint64_t redrawn = 0, all = 0, partial = 0, copies = 0, changing = 0;
    for (const Scene& sc : scenes(low)) {
        for (const int stride : {1, 3}) {
            INFO(sc.name << ", time step " << stride);
            RenderSettings on = sc.s, off = sc.s;
            off.reuse = false;
            std::vector<size_t> visible;
            Image last;
            uint64_t reusedSamples = 0, fullSamples = 0;
            // Fourteen frames that wrap around the end of the run.
            for (int i = 0; i < 14; ++i) {
                const int64_t t = (steps - 5 + i * stride) % steps;
                on.time = off.time = t;
                INFO("frame " << i << ", time " << t);
                RenderStats a, b;
                const Image got = glImage(reusing, on, &a), want = glImage(full, off, &b);
                CHECK(differing(got, want) == 0);
                const uint64_t pixels = uint64_t(on.width) * uint64_t(on.height);
                CHECK(b.pixelsRedrawn == pixels);
                CHECK(!b.reused);
                // The second sequence of a scene goes on from the first one's view.
                CHECK(a.reused == (i > 0 || stride > 1));
                if (!a.reused) CHECK(a.pixelsRedrawn == pixels);
                if (a.reused) {
                    reusedSamples += a.samples;
                    fullSamples += b.samples;
                }
                if (i > 0) {
                    redrawn += a.pixelsRedrawn;
                    all += pixels;
                    partial += a.pixelsRedrawn > 0 && a.pixelsRedrawn < pixels;
                    copies += a.pixelsRedrawn == 0;
                }
                visible.push_back(visibleBricks(reusing, on, t));
                // Frames the time step changes, so that agreement is not agreement on a still picture.
                if (!last.empty()) changing += differing(last, want) > 0;
                last = want;
            }
            if (sc.s.thresholdPos == low) {
                // The threshold is one at which bricks come and go.
                CHECK(*std::min_element(visible.begin(), visible.end()) < *std::max_element(visible.begin(), visible.end()));
            }
            if (sc.s.thresholdPos == 1e6) CHECK(*std::max_element(visible.begin(), visible.end()) == 0);
            // Reused frames classify fewer samples than full ones. Not so in activity-only mode,
            // where a full frame samples only the step's activity and a resumed ray skips by
            // the union's cells, whose activity spans are wider (it saves the cells' update).
            INFO("samples: reused " << reusedSamples << ", full " << fullSamples);
            if (sc.s.mode != shared::kModeActivity) CHECK(reusedSamples < fullSamples);
        }
    }
    INFO("pixels redrawn " << redrawn << " of " << all);
    // Frames that redraw part of the picture, and frames (structural, MIP, nothing visible)
    // that only copy it.
    CHECK(partial > 20);
    CHECK(changing > 40);
    CHECK(copies > 40);
    CHECK(double(redrawn) < 0.6 * double(all));
}

TEST_CASE("gl reuse: draw() into a caller's framebuffer gives the full redraw's bytes", "[gl][reuse]") {
    requireContext();
    const auto file = runFile();
    const int64_t steps = file->timesteps();
    GlRenderer reusing(file), full(file);
    RenderSettings s;
    s.width = 136;
    s.height = 96;
    s.camera.azimuthDeg = 20;
    CallerFbo target(s.width, s.height);
    RenderSettings off = s;
    off.reuse = false;
    uint64_t partial = 0;
    for (int i = 0; i < 14; ++i) {
        s.time = off.time = (steps - 4 + 2 * i) % steps;
        INFO("frame " << i << ", time " << s.time);
        RenderStats st;
        reusing.draw(s, target.fbo, &st);
        CHECK(differing(target.read(), glImage(full, off)) == 0);
        CHECK(st.reused == (i > 0));
        partial += st.pixelsRedrawn < uint64_t(s.width) * uint64_t(s.height);
        // Reuse off draws straight into the caller's framebuffer, as it did before reuse.
        full.draw(off, target.fbo, &st);
        CHECK(!st.reused);
        CHECK(differing(target.read(), glImage(full, off)) == 0);
    }
    CHECK(partial >= 10);
}

TEST_CASE("gl reuse: a camera move, a resize or a settings change draws the frame whole", "[gl][reuse]") {
    requireContext();
    const auto file = runFile();
    const int64_t steps = file->timesteps();
    GlRenderer reusing(file), full(file);
    RenderSettings s;
    s.width = 112;
    s.height = 96;
    int64_t t = 0;
    // Two frames at a view: the first primes it, the second reuses it.
    const auto twoFrames = [&](const char* what) {
        for (int i = 0; i < 2; ++i) {
            INFO(what << ", frame " << i);
            s.time = t;
            t = (t + 1) % steps;
            RenderSettings off = s;
            off.reuse = false;
            RenderStats st;
            const Image got = glImage(reusing, s, &st);
            CHECK(differing(got, glImage(full, off)) == 0);
            CHECK(st.reused == (i == 1));
            if (i == 0) CHECK(st.pixelsRedrawn == uint64_t(s.width) * uint64_t(s.height));
            else CHECK(st.pixelsRedrawn < uint64_t(s.width) * uint64_t(s.height));
        }
    };
    twoFrames("first view");
    s.camera.azimuthDeg = 12;
    twoFrames("camera turned");
    s.camera.zoom = 1.2;
    twoFrames("camera zoomed");
    s.width = 100;
    twoFrames("resized");
    s.thresholdPos = comingAndGoing(*file);
    twoFrames("threshold changed");
    s.posLut = builtinLut("redyell");
    twoFrames("LUT changed");
    s.windowLo = 10;
    s.windowHi = 150;
    twoFrames("window changed");
    s.clips.push_back({{0, 0, 1}, 10.0});
    twoFrames("clip plane added");
    s.mode = shared::kModeMinIp;
    twoFrames("MinIP");
    // The view before MinIP is still one of the last two: it reuses at once.
    s.mode = shared::kModeCombined;
    s.time = t;
    RenderSettings off = s;
    off.reuse = false;
    RenderStats st;
    CHECK(differing(glImage(reusing, s, &st), glImage(full, off)) == 0);
    CHECK(st.reused);
}

TEST_CASE("gl reuse: two views drawn in turn (a stereo pair) both reuse", "[gl][reuse]") {
    requireContext();
    const auto file = runFile();
    const int64_t steps = file->timesteps();
    GlRenderer reusing(file), full(file);
    RenderSettings left, right;
    left.width = right.width = 96;
    left.height = right.height = 96;
    left.camera.azimuthDeg = -3;
    right.camera.azimuthDeg = 3;
    for (int i = 0; i < 8; ++i) {
        for (RenderSettings* eye : {&left, &right}) {
            eye->time = (steps - 3 + i) % steps;
            INFO("frame " << i << ", azimuth " << eye->camera.azimuthDeg);
            RenderSettings off = *eye;
            off.reuse = false;
            RenderStats st;
            CHECK(differing(glImage(reusing, *eye, &st), glImage(full, off)) == 0);
            CHECK(st.reused == (i > 0));
        }
    }
    // A third view pushes out the least recently used (the left eye's), not the right's.
    RenderSettings third = left;
    third.camera.azimuthDeg = 40;
    RenderStats st;
    glImage(reusing, third, &st);
    CHECK(!st.reused);
    glImage(reusing, right, &st);
    CHECK(st.reused);
    glImage(reusing, left, &st);
    CHECK(!st.reused);
}
