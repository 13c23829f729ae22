// The GL backend of the raycasting core: OpenGL 3.3 core, GLSL 330, or built with
// BOLDCAST_GLES, OpenGL ES 3.0 / WebGL2 and GLSL ES 3.00 from the same files. The shaders
// (shaders/, embedded at build time) include render_shared.h, take their rays
// and tables from view.h exactly as the CPU renderer does, and skip with the
// same SkipGrid cells, so for the same settings the two backends give the same
// image up to texture-filtering precision (see tests/player_gl).
//
// Every call needs the GL context the renderer was created in to be current.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/raycast.h"

namespace boldcast {

// The GL context cannot do what the renderer needs (too old a version, a missing
// format or limit); the message names it and the renderer.
class GlError : public Error {
public:
    explicit GlError(const std::string& message) : Error(message) {}
};

// A shader did not compile or link: "shaders/composite.frag:42: <the driver's log line>".
class ShaderError : public Error {
public:
    explicit ShaderError(const std::string& message) : Error(message) {}
};

struct GlOptions {
    // GPU memory the activity of all time steps may take before the renderer
    // switches from resident (every step uploaded once, a time change is a
    // texture binding) to streaming through a ring of steps.
    double activityBudgetMB = 512.0;
    // Streaming: how many steps after the current one are uploaded ahead (through
    // pixel-buffer objects) while the current one is shown.
    int prefetchSteps = 2;
    // false: no step is uploaded when the renderer is made; each goes up when it is first
    // shown (or prefetched), into up to the budget's worth of slots — for a player whose
    // steps arrive over the network (the web player) and are not all there yet.
    bool uploadAtOpen = true;
};

// The options' ranges; throws SettingsError naming the field (GlOptions::activityBudgetMB).
// The renderer checks them when it is made; a front end that takes them from its
// users can check them before it opens a window.
void checkGlOptions(const GlOptions& options);

// What the renderer has sent to the GPU so far (for tests and the readout).
struct GlCounters {
    uint64_t activityUploads = 0;  // time steps uploaded (resident: each once)
    uint64_t activityBytes = 0;
    uint64_t flagUploads = 0;  // skip-cell texture refreshes (window/TF/threshold/time changes)
    uint64_t flagBytes = 0;
};

class GlRenderer {
public:
    // Uploads the structural volume and (when it fits the budget) every time
    // step. Throws GlError naming what is missing when the context lacks
    // something the renderer needs, and ShaderError (file:line and the log) when
    // a shader does not compile.
    GlRenderer(std::shared_ptr<const BcvFile> file, const GlOptions& options = {});
    ~GlRenderer();
    GlRenderer(const GlRenderer&) = delete;
    GlRenderer& operator=(const GlRenderer&) = delete;

    const BcvFile& file() const { return *file_; }
    RenderSettings resolved(const RenderSettings& settings) const;

    // Draws settings.width × settings.height pixels into framebuffer `fbo` (0: the
    // window's) at its origin. Premultiplied RGBA, as the CPU renderer's.
    // With settings.reuse (boldcast/reuse.h) the frame is rendered into a target the
    // renderer keeps per view (two views, least recently used replaced) and copied into
    // `fbo`: at the view of one of them, only the pixels the time step can change are
    // drawn, each ray from its cached front; without it, straight into `fbo`.
    // stats->pixelsRedrawn and stats->reused say which.
    // stats (optional) gets in `milliseconds` the GPU time of the frame drawn two calls
    // ago (timer queries, read without stalling the pipeline); on a software
    // rasterizer, whose timer queries do not see the rasterization, the wall time of
    // this frame to glFinish. No sample counts.
    void draw(const RenderSettings& settings, unsigned fbo, RenderStats* stats = nullptr);
    // Renders into the renderer's own framebuffer and reads the image back (row 0 at
    // the top), with stats as CpuRenderer's: rays, samples, zero-opacity samples
    // counted on the GPU, and in `milliseconds` the GPU time of this frame (software
    // rasterizers: the wall time of the call). Reuse as draw()'s, in the same targets;
    // a frame that reuses counts the rays and samples of the pixels it draws.
    void render(const RenderSettings& settings, uint8_t* rgba, RenderStats* stats = nullptr);
    // True on a software rasterizer (Mesa llvmpipe, softpipe).
    bool software() const;

    // Streaming: uploads the steps after `time` that the ring lacks (a no-op when
    // resident). The player calls it after each frame during playback.
    void prefetch(int64_t time);
    bool activityResident() const;
    const GlCounters& counters() const;
    std::string rendererName() const;  // GL_RENDERER
    std::string versionString() const;  // GL_VERSION

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::shared_ptr<const BcvFile> file_;
};

}  // namespace boldcast
