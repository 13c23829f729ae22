// bench_gl: GL renderer frame rates, skip vs no-skip and ERT on/off, in one run
// (the GL twin of bench_render; run it under xvfb-run for Mesa llvmpipe).
//
//   bench_gl OUT_DIR [COMBINED.bcv] [FRAMES] [SIZE]
//
// Scenes as bench_render's (SIZE² pixels, the camera orbiting 360° over FRAMES frames):
// ch2 translucent (the VTK peer's ramp), ch2 opaque (its scalp bump), and with a prep'd
// .bcv the combined and activity-only scenes with the time step advancing every frame.
// A frame's time is the wall time of GlRenderer::draw into an offscreen framebuffer and
// glFinish (what a window's frame costs before the swap), after two warm-up frames;
// the GPU column is the timer-query time. Samples per ray come from a second,
// counted pass over the same frames, whose last images also say whether skip and
// no-skip agree. Prints a markdown table.
//
// With a prep'd .bcv, a second table: playing with the camera still (the time step
// advancing every frame), reuse on (RenderSettings::reuse: only what the step can change
// is redrawn) against the full redraw, with skipping on and off, in the same run; the
// time is the mean over the frames after a warm-up that primes the view, so that it is
// the rate of steady playback. The frames of reuse on and off alternate, so that both
// see the same machine load; a last row orbits the camera, where every frame primes.
#include <GLFW/glfw3.h>
#include <GL/glcorearb.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bench_scenes.h"
#include "boldcast/error.h"
#include "boldcast/gl_renderer.h"

using namespace boldcast;

namespace {

struct Result {
    double ms = 0, gpuMs = 0, samplesPerRay = 0, zero = 0;
    uint64_t samples = 0;
    std::vector<uint8_t> last;
};

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

Result run(GlRenderer& r, RenderSettings s, int frames, bool advanceTime, unsigned fbo) {
    Result out;
    const double az0 = s.camera.azimuthDeg;
    const int64_t steps = std::max<int64_t>(1, r.file().timesteps());
    auto frame = [&](int f) {
        s.camera.azimuthDeg = az0 + 360.0 * f / frames;
        if (advanceTime) s.time = f % steps;
    };
    std::vector<double> wall, gpu;
    for (int f = -2; f < frames; ++f) {
        frame(std::max(f, 0));
        const auto t0 = std::chrono::steady_clock::now();
        RenderStats st;
        r.draw(s, fbo, &st);
        glFinish();
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        if (f >= 0) wall.push_back(ms);
        if (f >= 1) gpu.push_back(st.milliseconds);  // the previous frame's
        r.prefetch(s.time);
    }
    out.ms = median(wall);
    out.gpuMs = median(gpu);
    std::vector<uint8_t> img(static_cast<size_t>(s.width) * s.height * 4);
    uint64_t rays = 0;
    for (int f = 0; f < frames; ++f) {
        frame(f);
        RenderStats st;
        r.render(s, img.data(), &st);
        out.samples += st.samples;
        out.zero += static_cast<double>(st.zeroOpacitySamples);
        rays += st.rays;
    }
    out.samplesPerRay = rays ? static_cast<double>(out.samples) / static_cast<double>(rays) : 0;
    out.last = img;
    return out;
}

void row(const char* scene, GlRenderer& r, RenderSettings s, int frames, bool advance, unsigned fbo) {
    RenderSettings noSkip = s, noErt = s;
    noSkip.skip = false;
    noErt.useErt = false;
    const Result a = run(r, s, frames, advance, fbo), b = run(r, noSkip, frames, advance, fbo), e = run(r, noErt, frames, advance, fbo);
    const double removed = b.zero > 0 ? (static_cast<double>(b.samples) - static_cast<double>(a.samples)) / b.zero : 0.0;
    std::printf("| %s | %.1f ms (%.1f fps) | %.1f ms (%.1f fps) | %.2fx | %.1f ms | %.0f / %.0f | %.1f / %.1f ms | %.0f %% | %.0f %% | %s |\n",
                scene, a.ms, 1000.0 / a.ms, b.ms, 1000.0 / b.ms, b.ms / a.ms, e.ms, a.samplesPerRay, b.samplesPerRay, a.gpuMs, b.gpuMs,
                100.0 * b.zero / static_cast<double>(b.samples), 100.0 * removed, a.last == b.last ? "yes" : "NO");
    std::fflush(stdout);
}

struct Playing {
    double ms = 0, redrawn = 0;  // mean frame time; mean fraction of the pixels redrawn
    int reusedFrames = 0, frames = 0;
    std::vector<uint8_t> last;  // the last frame, read back from the framebuffer
};

// `frames` frames of settings a and b in turn (so that both see the same machine load),
// the time step advancing by one each frame, the camera still or (`orbit`) turning 360°.
std::array<Playing, 2> play(GlRenderer& r, const RenderSettings& a, const RenderSettings& b, int frames, bool orbit, unsigned fbo) {
    std::array<Playing, 2> out;
    const int64_t steps = std::max<int64_t>(1, r.file().timesteps());
    for (int f = -2; f < frames; ++f) {
        for (int i = 0; i < 2; ++i) {
            RenderSettings s = i == 0 ? a : b;
            s.time = (f + 2) % steps;
            if (orbit) s.camera.azimuthDeg += 360.0 * std::max(f, 0) / frames;
            const auto t0 = std::chrono::steady_clock::now();
            RenderStats st;
            r.draw(s, fbo, &st);
            glFinish();
            const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            r.prefetch(s.time);
            Playing& p = out[static_cast<size_t>(i)];
            if (f == frames - 1) {
                p.last.resize(static_cast<size_t>(s.width) * s.height * 4);
                glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
                glReadPixels(0, 0, s.width, s.height, GL_RGBA, GL_UNSIGNED_BYTE, p.last.data());
                glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
            }
            if (f < 0) continue;
            p.ms += ms / frames;
            p.redrawn += static_cast<double>(st.pixelsRedrawn) / (static_cast<double>(s.width) * s.height) / frames;
            p.reusedFrames += st.reused ? 1 : 0;
            ++p.frames;
        }
    }
    return out;
}

void reuseRow(const char* scene, GlRenderer& r, const RenderSettings& s, int frames, bool orbit, unsigned fbo) {
    RenderSettings full = s, reuseNoSkip = s, fullNoSkip = s;
    full.reuse = false;
    reuseNoSkip.skip = false;
    fullNoSkip.reuse = false;
    fullNoSkip.skip = false;
    const auto ab = play(r, s, full, frames, orbit, fbo), cd = play(r, reuseNoSkip, fullNoSkip, frames, orbit, fbo);
    const Playing &a = ab[0], &b = ab[1], &c = cd[0], &d = cd[1];
    std::printf("| %s | %.1f ms (%.1f fps) | %.1f ms (%.1f fps) | %.2fx | %.1f ms (%.1f fps) | %.1f ms (%.1f fps) | %.2fx | %.1f %% | %d / %d | %s |\n",
                scene, a.ms, 1000.0 / a.ms, b.ms, 1000.0 / b.ms, b.ms / a.ms, c.ms, 1000.0 / c.ms, d.ms, 1000.0 / d.ms, d.ms / c.ms,
                100.0 * a.redrawn, a.reusedFrames, a.frames, a.last == b.last && c.last == d.last && a.last == c.last ? "yes" : "NO");
    std::fflush(stdout);
}

// A framebuffer with one RGBA8 colour texture, as a window's back buffer.
unsigned makeTarget(int size) {
    GLuint tex = 0, fbo = 0;
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D, tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, size, size, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex, 0);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) throw GlError("no RGBA8 framebuffer");
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    return fbo;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc < 2) {
            std::fprintf(stderr, "usage: bench_gl OUT_DIR [COMBINED.bcv] [FRAMES] [SIZE]\n");
            return 2;
        }
        const std::string dir = argv[1];
        const std::string combined = argc > 2 ? argv[2] : "";
        const int frames = argc > 3 ? std::max(1, std::atoi(argv[3])) : 20;
        const int size = argc > 4 ? std::max(16, std::atoi(argv[4])) : 512;
        if (!glfwInit()) throw GlError("glfwInit failed: no display (run under xvfb-run)");
        glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
        glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
        glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
        glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
        glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
        GLFWwindow* window = glfwCreateWindow(64, 64, "bench_gl", nullptr, nullptr);
        if (!window) throw GlError("no OpenGL 3.3 core context");
        glfwMakeContextCurrent(window);
        const unsigned fbo = makeTarget(size);

        {  // the renderers go before the context
            float hi = 0;
            const std::string ch2Path = bench::writeCh2Bcv(dir, hi);
            GlRenderer ch2(BcvFile::open(ch2Path));
            std::printf("renderer: %s (%s)\n\n", ch2.rendererName().c_str(), ch2.versionString().c_str());
            RenderSettings s;
            s.width = s.height = size;
            s.windowLo = 0;
            s.windowHi = hi;
            std::printf("| scene | skip | no skip | speed-up | ERT off | samples/ray skip / no-skip | GPU ms skip / no-skip | zero-opacity samples | of them skipped | identical |\n");
            std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
            s.tf = parseTf(bench::kTranslucentTf);
            row("ch2 translucent (VTK peer's ramp)", ch2, s, frames, false, fbo);
            s.tf = parseTf(bench::kOpaqueTf);
            row("ch2 opaque (VTK peer's bump)", ch2, s, frames, false, fbo);
            if (!combined.empty()) {
                GlRenderer cr(BcvFile::open(combined));
                RenderSettings c;
                c.width = c.height = size;
                row("combined: ch2 + activity, time advancing", cr, c, frames, true, fbo);
                c.mode = shared::kModeActivity;
                row("activity only, time advancing", cr, c, frames, true, fbo);

                std::printf("\n| playing, camera still | reuse, skip | full redraw, skip | speed-up | reuse, no skip | full redraw, no skip | speed-up | pixels redrawn (reuse) | reused frames | identical |\n");
                std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
                RenderSettings still;
                still.width = still.height = size;
                still.camera.azimuthDeg = -60;
                still.camera.elevationDeg = 15;
                reuseRow("combined, translucent (the demo's view)", cr, still, frames, false, fbo);
                still.blend = shared::kBlendActivityOverAnatomy;
                still.tf = presetTf("brain");
                still.camera.azimuthDeg = -90;
                still.camera.elevationDeg = 10;
                still.clips.push_back({{-1, 0, 0}, 40.0});
                reuseRow("combined over anatomy, brain, cut at x = -40 mm", cr, still, frames, false, fbo);
                still = RenderSettings{};
                still.width = still.height = size;
                still.mode = shared::kModeActivity;
                reuseRow("activity only", cr, still, frames, false, fbo);
                // What reuse costs where there is nothing to reuse: every frame primes its view.
                still.mode = shared::kModeCombined;
                reuseRow("combined, camera orbiting (nothing to reuse)", cr, still, frames, true, fbo);
            }
        }
        glfwDestroyWindow(window);
        glfwTerminate();
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "bench_gl: error: %s\n", e.what());
        return 1;
    }
}
