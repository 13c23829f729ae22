// --offscreen: the orbit/time sequence of `boldcast render`, drawn by GlRenderer in
// a hidden window, written as frames and the same statistics (GPU time per frame).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/gl_renderer.h"
#include "boldcast/gl_stereo.h"
#include "boldcast/image_io.h"
#include "boldcast/sequence.h"
#include "boldcast/stereo.h"
#include "gl_window.h"
#include "player_modes.h"

namespace boldcast::app {

int runOffscreen(const PlayerOptions& o) {
    namespace fs = std::filesystem;
    // The file and the start time first: their errors need no display.
    const auto file = BcvFile::open(o.input);
    RenderSettings s = o.scene;
    checkStartTime(s, *file);

    GlfwSession glfw;
    // GlRenderer::render draws into its own framebuffer, so the hidden window's size does not matter.
    GlWindow window(64, 64, "boldcast-player --offscreen", false);
    GlOptions glOptions;
    glOptions.activityBudgetMB = o.activityBudgetMB;
    GlRenderer renderer(file, glOptions);
    renderer.resolved(s);  // every settings error before the first output file
    checkStereo(s, o.stereo);

    if (!o.outDir.empty()) {
        std::error_code ec;
        fs::create_directories(o.outDir, ec);
        if (ec || !fs::is_directory(o.outDir))
            throw IoError(o.outDir, "cannot create the --out directory" + (ec ? ": " + ec.message() : std::string()));
    }
    const int64_t steps = std::max<int64_t>(file->timesteps(), 1);
    const int64_t time0 = s.time;
    const double azimuth0 = s.camera.azimuthDeg;
    std::vector<uint8_t> rgba(static_cast<size_t>(s.width) * s.height * 4);
    SequenceStats stats;
    for (int f = 0; f < o.frames; ++f) {
        s.time = sequenceTime(time0, f, o.timeStep, steps);
        s.camera.azimuthDeg = sequenceAzimuth(azimuth0, f, o.frames, o.orbitDeg);
        RenderStats rs;
        // A stereo frame: both eyes through the one renderer, read back and composed.
        renderStereo(renderer, s, o.stereo, rgba.data(), &rs);
        stats.add(rs);
        if (!o.outDir.empty()) {
            char name[32];
            std::snprintf(name, sizeof name, "frame_%04d.png", f);
            writeImage((fs::path(o.outDir) / name).string(), rgba, {}, s.width, s.height);
        }
        // As during playback: the steps after this one stream in while it is shown.
        renderer.prefetch(s.time);
    }
    if (!o.statsJson.empty()) {
        Json extra = Json::object();
        extra.set("renderer", renderer.rendererName());
        extra.set("gl_version", renderer.versionString());
        extra.set("activity_resident", renderer.activityResident());
        extra.set("activity_uploads", static_cast<unsigned long long>(renderer.counters().activityUploads));
        if (o.stereo.on()) {
            extra.set("stereo", stereoLayoutName(o.stereo.layout));
            extra.set("eye_separation_mm", o.stereo.eyeSeparationMm);
        }
        writeStatsJson(o.statsJson, stats, s.width, s.height, s.skip, s.useErt, extra);
    }
    return 0;
}

}  // namespace boldcast::app
