// The GL backend against the CPU renderer (the oracle), on Mesa llvmpipe under
// xvfb-run: the same scenes give the same images within a stated tolerance,
// skipping changes no pixel, a time change uploads nothing when the activity is
// resident, resizing, and shader errors that point at file and line.
#include <GLFW/glfw3.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/gl_renderer.h"
#include "boldcast/gl_stereo.h"
#include "boldcast/prep.h"
#include "boldcast/raycast.h"
#include "boldcast/simulate.h"
#include "gl/gl_api.h"
#include "gl/program.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;

namespace {

// One hidden window with a GL 3.3 core context for the whole run.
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
        window = glfwCreateWindow(64, 64, "boldcast tests", nullptr, nullptr);
        if (!window) FAIL("no OpenGL 3.3 core context");
        glfwMakeContextCurrent(window);
    }
};
void requireContext() { static GlContext context; }

// Colin27 with simulated activity, prepped once for every test here.
const std::string& runBcv() {
    static const std::string path = [] {
        const std::string dir = test::scratchDir("gl_run");
        SimulateOptions so;
        so.seed = 1;
        writeSimulatedRun(simulateRun(so), dir);
        PrepOptions po;
        po.func = dir + "/func.nii.gz";
        po.structural = dir + "/struct.nii.gz";
        po.output = dir + "/run.bcv";
        po.vdb = dir + "/run.vdb";
        po.quiet = true;
        po.progress = false;
        runPrep(po);
        test::verifyOutput(po.output, po.vdb);
        return po.output;
    }();
    return path;
}

using Image = std::vector<uint8_t>;

Image cpuImage(CpuRenderer& r, const RenderSettings& s, RenderStats* st = nullptr) {
    Image img(static_cast<size_t>(s.width) * s.height * 4);
    r.render(s, img.data(), st);
    return img;
}
Image glImage(GlRenderer& r, const RenderSettings& s, RenderStats* st = nullptr) {
    Image img(static_cast<size_t>(s.width) * s.height * 4);
    r.render(s, img.data(), st);
    return img;
}

// Channel differences: mean, 99th percentile and largest |Δ| (0..255).
struct Diff {
    double mean = 0;
    int p99 = 0, max = 0;
};
Diff diff(const Image& a, const Image& b) {
    REQUIRE(a.size() == b.size());
    std::vector<int> hist(256, 0);
    double sum = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        const int d = std::abs(int(a[i]) - int(b[i]));
        ++hist[static_cast<size_t>(d)];
        sum += d;
    }
    Diff r;
    r.mean = sum / static_cast<double>(a.size());
    const size_t need = static_cast<size_t>(std::ceil(0.99 * static_cast<double>(a.size())));
    size_t seen = 0;
    bool found = false;
    for (int d = 0; d < 256; ++d) {
        const size_t h = static_cast<size_t>(hist[static_cast<size_t>(d)]);
        seen += h;
        if (!found && seen >= need) {
            r.p99 = d;
            found = true;
        }
        if (h) r.max = d;
    }
    return r;
}

double covered(const Image& im) {
    size_t n = 0;
    for (size_t i = 3; i < im.size(); i += 4) n += im[i] > 0;
    return static_cast<double>(n) / static_cast<double>(im.size() / 4);
}

struct Scene {
    const char* name;
    RenderSettings s;
    double minCovered;  // fraction of pixels with any opacity, so that agreement is not agreement on black
};

std::vector<Scene> scenes() {
    std::vector<Scene> out;
    auto add = [&](const char* name, double minCovered, auto&& edit) {
        RenderSettings s;
        s.width = 160;
        s.height = 128;
        s.time = 17;  // inside an activation block
        edit(s);
        out.push_back({name, s, minCovered});
    };
    add("combined, translucent, front", 0.15, [](RenderSettings&) {});
    add("combined over anatomy, brain, cut at x = -40 mm, from the left", 0.15, [](RenderSettings& s) {
        s.camera.azimuthDeg = -90;
        s.camera.elevationDeg = 10;
        s.blend = shared::kBlendActivityOverAnatomy;
        s.tf = presetTf("brain");
        s.clips.push_back({{-1, 0, 0}, 40.0});
    });
    add("structural skin, oblique", 0.15, [](RenderSettings& s) {
        s.mode = shared::kModeStructural;
        s.tf = presetTf("skin");
        s.camera.azimuthDeg = 35;
        s.camera.elevationDeg = 25;
    });
    add("activity only, gain 2, from above", 0.002, [](RenderSettings& s) {
        s.mode = shared::kModeActivity;
        s.activityOpacity = 2.0;
        s.camera.elevationDeg = 80;
    });
    add("MIP, side, hot", 0.15, [](RenderSettings& s) {
        s.mode = shared::kModeMip;
        s.camera.azimuthDeg = 90;
        s.lut = builtinLut("hot");
    });
    add("MinIP, orthographic", 0.15, [](RenderSettings& s) {
        s.mode = shared::kModeMinIp;
        s.camera.perspective = false;
        s.windowLo = 20;
        s.windowHi = 120;
    });
    add("orthographic, zoom and pan, half steps, no ERT", 0.15, [](RenderSettings& s) {
        s.camera.perspective = false;
        s.camera.zoom = 1.6;
        s.camera.panX = 0.2;
        s.camera.panY = -0.1;
        s.step = 0.5;
        s.useErt = false;
    });
    return out;
}

}  // namespace

TEST_CASE("gl: images agree with the CPU renderer on every mode", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    CpuRenderer cpu(file);
    GlRenderer gpu(file);
    INFO("renderer: " << gpu.rendererName());
    for (const Scene& sc : scenes()) {
        INFO(sc.name);
        const Image a = cpuImage(cpu, sc.s), b = glImage(gpu, sc.s);
        CHECK(covered(a) >= sc.minCovered);
        const Diff d = diff(a, b);
        INFO("mean " << d.mean << " p99 " << d.p99 << " max " << d.max);
        // Tolerance: the GPU filters textures with its own weight precision (8 bits of
        // sub-voxel position on llvmpipe) and rounds differently (fused multiply-adds),
        // so a few channel levels move at tissue edges, and a MIP ray grazing the
        // window's low end may find something on one side only; structure does not
        // move. Measured on llvmpipe: mean <= 0.09, 99th percentile <= 3 levels.
        CHECK(d.mean <= 0.25);
        CHECK(d.p99 <= 4);
    }
}

TEST_CASE("gl: skipping changes no pixel", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    GlRenderer gpu(file);
    uint64_t skipped = 0, brute = 0;
    for (const Scene& sc : scenes()) {
        INFO(sc.name);
        RenderSettings off = sc.s;
        off.skip = false;
        RenderStats a, b;
        const Image on = glImage(gpu, sc.s, &a), all = glImage(gpu, off, &b);
        CHECK(diff(on, all).max == 0);
        // The same again without sample counting (the programs differ by their outputs only).
        CHECK(diff(on, glImage(gpu, sc.s)).max == 0);
        CHECK(a.rays == b.rays);
        // Skipping removes samples, never adds them.
        CHECK(a.samples <= b.samples);
        skipped += a.samples;
        brute += b.samples;
    }
    CHECK(double(skipped) < 0.8 * double(brute));
}

TEST_CASE("gl: skipping changes no pixel on axis-aligned and odd-sized views", "[gl]") {
    // Rays parallel to an index axis (orthographic views along the axes, the centre row
    // and column of odd sizes) meet cell faces exactly and take the leaps' "never" branch.
    requireContext();
    const auto file = BcvFile::open(runBcv());
    CpuRenderer cpu(file);
    GlRenderer gpu(file);
    for (const bool ortho : {true, false})
        for (const double az : {0.0, 90.0, 180.0})
            for (const double el : {0.0, 89.9}) {
                for (const int mode : {shared::kModeCombined, shared::kModeMip}) {
                    RenderSettings s;
                    s.width = 131;
                    s.height = 97;
                    s.time = 17;
                    s.mode = mode;
                    s.camera.perspective = !ortho;
                    s.camera.azimuthDeg = az;
                    s.camera.elevationDeg = el;
                    INFO((ortho ? "orthographic" : "perspective") << " azimuth " << az << " elevation " << el << " mode " << mode);
                    RenderSettings off = s;
                    off.skip = false;
                    const Image on = glImage(gpu, s);
                    CHECK(diff(on, glImage(gpu, off)).max == 0);
                    const Diff d = diff(cpuImage(cpu, s), on);
                    INFO("against the CPU: mean " << d.mean << " p99 " << d.p99 << " max " << d.max);
                    CHECK(d.mean <= 0.25);
                    CHECK(d.p99 <= 4);
                }
            }
}

TEST_CASE("gl: sample statistics agree with the CPU renderer", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    CpuRenderer cpu(file);
    GlRenderer gpu(file);
    for (const Scene& sc : scenes()) {
        INFO(sc.name);
        RenderSettings off = sc.s;
        off.skip = false;
        RenderStats c, g, cAll, gAll;
        cpuImage(cpu, sc.s, &c);
        glImage(gpu, sc.s, &g);
        cpuImage(cpu, off, &cAll);
        glImage(gpu, off, &gAll);
        INFO("rays " << c.rays << " / " << g.rays << "; samples, skipping " << c.samples << " / " << g.samples << ", brute force "
                     << cAll.samples << " / " << gAll.samples);
        // Rays and lattices are the same up to float rounding at the box's silhouette.
        CHECK(std::abs(double(c.rays) - double(g.rays)) <= 0.002 * double(c.rays));
        CHECK(g.rays == gAll.rays);
        CHECK(std::abs(double(cAll.samples) - double(gAll.samples)) <= 0.01 * double(cAll.samples));
        CHECK(std::abs(double(cAll.zeroOpacitySamples) - double(gAll.zeroOpacitySamples)) <= 0.01 * double(cAll.samples));
        // Skipping: the CPU drops every sample of an empty cell, the GL march every sample
        // outside the span from the first flagged cell to the last (and activity outside
        // its own span), so it keeps at least the CPU's samples and at most all of them.
        CHECK(double(g.samples) >= 0.99 * double(c.samples));
        CHECK(g.samples <= gAll.samples);
        CHECK(g.bricksVisibleFraction == c.bricksVisibleFraction);
    }
}

TEST_CASE("gl: MIP and MinIP skipping changes no pixel with the window's edge on a voxel value", "[gl]") {
    // A uniform background at level q with a bright block in it, the window's low end
    // (MIP) or high end (MinIP, with a dark block) exactly at q: the background cells hold
    // nothing for the CPU (q - lo = 0), but the GL dequantization (texel · 255 · scale)
    // lands an ulp above or below q for some q. The cells keep a margin for that.
    requireContext();
    const std::string dir = test::scratchDir("gl_mip_edge");
    Grid g;
    g.dims = {40, 36, 30};
    g.indexToWorld = {{{1.0, 0, 0, -20}, {0, 1.2, 0, -21}, {0, 0, 1.5, -22}, {0, 0, 0, 1}}};
    int failures = 0;
    for (int q = 1; q < 255; q += 3) {
        for (const int mode : {shared::kModeMip, shared::kModeMinIp}) {
            FloatVolume v(g, static_cast<float>(q));
            // The block, and one voxel of each end of the range so that the file stores levels as they are.
            for (int64_t k = 12; k < 18; ++k)
                for (int64_t j = 14; j < 20; ++j)
                    for (int64_t i = 16; i < 24; ++i) v.voxels[g.index(i, j, k)] = mode == shared::kModeMip ? 254.0f : 0.0f;
            v.voxels[0] = 0.0f;
            v.voxels[1] = 254.0f;
            const std::string path = dir + "/edge.bcv";
            {
                BcvWriter w(path, {});
                w.setStructural(v);
                w.finish(Json::object());
            }
            const auto file = BcvFile::open(path);
            REQUIRE(file->structuralScale() == 1.0);
            GlRenderer gpu(file);
            RenderSettings s;
            s.width = s.height = 40;
            s.mode = mode;
            s.windowLo = mode == shared::kModeMip ? q : 0;
            s.windowHi = mode == shared::kModeMip ? 254 : q;
            s.camera.azimuthDeg = 3.7 * q;
            RenderSettings off = s;
            off.skip = false;
            const int d = diff(glImage(gpu, s), glImage(gpu, off)).max;
            if (d) INFO("level " << q << " mode " << mode << ": max |delta| " << d);
            failures += d != 0;
        }
    }
    CHECK(failures == 0);
}

TEST_CASE("gl: a time change uploads nothing when the activity is resident", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    GlRenderer gpu(file);
    REQUIRE(gpu.activityResident());
    // Every step went up once, when the file was opened.
    CHECK(gpu.counters().activityUploads == static_cast<uint64_t>(file->timesteps()));
    RenderSettings s;
    s.width = s.height = 64;
    const uint64_t before = gpu.counters().activityUploads;
    for (int64_t t = 0; t < file->timesteps(); t += 5) {
        s.time = t;
        glImage(gpu, s);
        gpu.prefetch(t);
    }
    CHECK(gpu.counters().activityUploads == before);
    // What a time change does send: the skip cells, when the activity bits moved.
    CHECK(gpu.counters().flagUploads >= 1);
}

TEST_CASE("gl: streaming through a small budget uploads ahead and gives the resident images", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    GlRenderer resident(file);
    GlOptions small;
    const double stepMB = double(file->functionalGrid().voxelCount()) * 4.0 / (1024.0 * 1024.0);
    small.activityBudgetMB = 6.5 * stepMB;  // six steps of the run
    small.prefetchSteps = 2;
    GlRenderer streaming(file, small);
    REQUIRE(!streaming.activityResident());
    CHECK(streaming.counters().activityUploads == 0);
    RenderSettings s;
    s.width = s.height = 96;
    for (int64_t t = 10; t < 20; ++t) {
        s.time = t;
        INFO("time " << t);
        CHECK(diff(glImage(resident, s), glImage(streaming, s)).max == 0);
        streaming.prefetch(t);
    }
    // Each step once: the first on demand, the rest (and two beyond) prefetched.
    CHECK(streaming.counters().activityUploads == 12);
    // Showing a prefetched step uploads nothing more.
    const uint64_t before = streaming.counters().activityUploads;
    s.time = 21;
    glImage(streaming, s);
    CHECK(streaming.counters().activityUploads == before);
}

TEST_CASE("gl: resizing the target keeps agreeing with the CPU", "[gl]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    CpuRenderer cpu(file);
    GlRenderer gpu(file);
    RenderSettings s;
    s.time = 17;
    Image first;
    for (const auto& wh : std::vector<std::array<int, 2>>{{96, 64}, {203, 131}, {64, 160}, {96, 64}}) {
        s.width = wh[0];
        s.height = wh[1];
        INFO(s.width << "x" << s.height);
        const Image g = glImage(gpu, s);
        const Diff d = diff(cpuImage(cpu, s), g);
        INFO("mean " << d.mean << " p99 " << d.p99 << " max " << d.max);
        CHECK(d.mean <= 0.25);
        CHECK(d.p99 <= 4);
        if (first.empty()) first = g;
        else if (g.size() == first.size()) CHECK(diff(first, g).max == 0);
    }
}

TEST_CASE("gl: a shader that does not compile is reported by file and line", "[gl]") {
    requireContext();
    const std::vector<gl::SourcePart> vs = {{"fullscreen.vert", "void main() { gl_Position = vec4(0.0); }\n"}};
    const std::vector<gl::SourcePart> fs = {{"good.glsl", "out vec4 c;\n"},
                                            {"broken.frag", "void main() {\n    c = vec4(1.0);\n    c = nonsense;\n}\n"}};
    try {
        gl::buildProgram(vs, fs);
        FAIL("the broken shader compiled");
    } catch (const ShaderError& e) {
        const std::string m = e.what();
        INFO(m);
        CHECK(m.find("broken.frag:3") != std::string::npos);
        CHECK(m.find("nonsense") != std::string::npos);
    }
}

TEST_CASE("gl: driver log positions map back to the part's file name", "[gl]") {
    const std::vector<gl::SourcePart> parts = {{"render_shared.h", ""}, {"prelude.glsl", ""}, {"composite.frag", ""}};
    // Part N's line L is reported as line N·kLineStride + L, whatever source number the
    // driver prints (Mesa prints 0 for errors found after parsing).
    CHECK(gl::mapLog("2:200014(7): error: `x' undeclared", parts) == "composite.frag:14(7): error: `x' undeclared");
    CHECK(gl::mapLog("0:200014(7): error: `x' undeclared", parts) == "composite.frag:14(7): error: `x' undeclared");
    CHECK(gl::mapLog("1(100003) : error C0000: syntax error", parts) == "prelude.glsl:3 : error C0000: syntax error");
    CHECK(gl::mapLog("ERROR: 0:12: 'foo' : undeclared identifier", parts) == "ERROR: render_shared.h:12: 'foo' : undeclared identifier");
    // A position naming no part, and lines without one, stay as they are.
    CHECK(gl::mapLog("0:700001(1): error: x\nplain line", parts) == "0:700001(1): error: x\nplain line");
    // The joined source: a #version line, then each part behind its #line directive.
    CHECK(gl::joinSources({{"a", "x"}, {"b", "y\n"}}) == "#version 330 core\n#line 1 0\nx\n#line 100001 1\ny\n");
}

namespace {

// GlStereo's frame read back from a framebuffer of its own (row 0 at the top).
Image glStereoImage(GlStereo& stereo, GlRenderer& r, const RenderSettings& s, const StereoSettings& st) {
    GLuint fbo = 0, tex = 0;
    glGenFramebuffers(1, &fbo);
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D, tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, s.width, s.height, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex, 0);
    REQUIRE(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE);
    stereo.draw(r, s, st, fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    const size_t w = static_cast<size_t>(s.width), h = static_cast<size_t>(s.height);
    Image rows(w * h * 4), img(w * h * 4);
    glReadPixels(0, 0, s.width, s.height, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
    for (size_t y = 0; y < h; ++y) std::copy_n(rows.begin() + static_cast<std::ptrdiff_t>((h - 1 - y) * w * 4), w * 4, img.begin() + static_cast<std::ptrdiff_t>(y * w * 4));
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glDeleteTextures(1, &tex);
    glDeleteFramebuffers(1, &fbo);
    return img;
}

}  // namespace

TEST_CASE("gl: stereo frames agree with the CPU's, and compose the GL eyes byte for byte", "[gl][stereo]") {
    requireContext();
    const auto file = BcvFile::open(runBcv());
    CpuRenderer cpu(file);
    GlRenderer gpu(file);
    GlStereo stereo;
    RenderSettings s;
    s.width = 160;
    s.height = 128;
    s.time = 17;
    s.camera.azimuthDeg = -60;
    s.camera.elevationDeg = 15;
    s.blend = shared::kBlendActivityOverAnatomy;
    s.tf = presetTf("brain");
    s.clips.push_back({{-1, 0, 0}, 40.0});
    for (const StereoLayout layout : {StereoLayout::SideBySide, StereoLayout::TopBottom, StereoLayout::Anaglyph}) {
        INFO(stereoLayoutName(layout));
        const StereoSettings st{layout, 64.0};
        Image expected(static_cast<size_t>(s.width) * s.height * 4);
        renderStereo(cpu, s, st, expected.data());
        const Image frame = glStereoImage(stereo, gpu, s, st);
        // Top-bottom halves the height, and the head with it.
        CHECK(covered(expected) >= (layout == StereoLayout::TopBottom ? 0.08 : 0.15));
        const Diff d = diff(expected, frame);
        INFO("mean " << d.mean << " p99 " << d.p99 << " max " << d.max);
        // The tolerance of the mono scenes above.
        CHECK(d.mean <= 0.25);
        CHECK(d.p99 <= 4);
        // The composition pass is the CPU's composeStereo, to the byte, on the GL's own eyes.
        const Image left = glImage(gpu, eyeSettings(s, st, Eye::Left)), right = glImage(gpu, eyeSettings(s, st, Eye::Right));
        Image composed(frame.size());
        composeStereo(layout, left.data(), right.data(), s.width, s.height, composed.data());
        CHECK(diff(composed, frame).max == 0);
    }
}
