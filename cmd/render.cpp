// boldcast render IN.bcv -o OUT.png [scene options]: the CPU renderer as a batch tool.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <memory>

#include "boldcast/annotation_image.h"
#include "boldcast/error.h"
#include "boldcast/image_io.h"
#include "boldcast/raycast.h"
#include "boldcast/sequence.h"
#include "boldcast/stereo.h"
#include "commands.h"
#include "scene_options.h"

namespace boldcast::cmd {

namespace {

struct RenderCli {
    std::string input, output;
    SceneOptions scene;
    bool contactSheet = false;
    bool annotate = false;
};

// `-o` with several frames is a printf pattern such as frame_%04d.png.
std::string framePath(const std::string& pattern, int frame, int frames) {
    if (frames == 1 && pattern.find('%') == std::string::npos) return pattern;
    if (pattern.find('%') == std::string::npos)
        throw FormatError("-o", "", pattern, "several frames need a printf-style pattern such as frame_%04d.png");
    char buf[4096];
    const int n = std::snprintf(buf, sizeof buf, pattern.c_str(), frame);
    if (n <= 0 || n >= static_cast<int>(sizeof buf)) throw FormatError("-o", "", pattern, "is not a usable printf pattern");
    return buf;
}

bool isFloatFormat(const std::string& path) {
    const auto dot = path.find_last_of('.');
    std::string ext = dot == std::string::npos ? "" : path.substr(dot);
    for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return ext == ".exr" || ext == ".hdr" || ext == ".tif" || ext == ".tiff";
}

}  // namespace

Action addRender(CLI::App& app) {
    auto c = std::make_shared<RenderCli>();
    CLI::App* sub = app.add_subcommand("render", "Render a .bcv with the CPU raycaster to PNG (or any OpenImageIO format)");
    sub->add_option("input", c->input, "The .bcv from prep")->required();
    sub->add_option("-o,--output", c->output, "Image file (.png 8-bit; .exr/.tif float; .rgba the raw premultiplied bytes), or a printf pattern (frame_%04d.png) for sequences")->required();
    addSceneOptions(*sub, c->scene);
    sub->add_flag("--contact-sheet", c->contactSheet, "One image: a grid of time steps (every --time-step, --frames of them)");
    sub->add_flag("--annotate", c->annotate,
                  "Draw the colour bar (thresholds, units), the time stamp and orientation letters on each frame; on a "
                  "contact sheet each tile's time, one bar and one set of letters (per tile with --orbit)");
    return [c]() {
        const SceneOptions& o = c->scene;
        RenderSettings st = sceneSettings(o);
        const StereoSettings stereo = sceneStereo(o, st);
        const auto file = BcvFile::open(c->input);
        CpuRenderer renderer(file);
        const int64_t steps = std::max<int64_t>(file->timesteps(), 1);
        checkStartTime(st, *file);
        SequenceStats stats;
        const int W = st.width, H = st.height;
        std::vector<uint8_t> frame(static_cast<size_t>(W) * H * 4);
        const bool floatOut = isFloatFormat(c->output);
        std::vector<float> frameF(floatOut ? frame.size() : 0);
        const int cols = c->contactSheet ? static_cast<int>(std::ceil(std::sqrt(static_cast<double>(o.frames)))) : 1;
        const int rows = c->contactSheet ? (o.frames + cols - 1) / cols : 1;
        std::vector<uint8_t> sheet(c->contactSheet ? static_cast<size_t>(W) * cols * H * rows * 4 : 0, 0);
        std::vector<float> sheetF(c->contactSheet && floatOut ? sheet.size() : 0, 0.0f);
        const int64_t time0 = st.time;
        const double azimuth0 = st.camera.azimuthDeg;
        std::vector<RenderSettings> tiles;  // a contact sheet's, resolved, for its annotations
        for (int f = 0; f < o.frames; ++f) {
            st.time = sequenceTime(time0, f, o.timeStep, steps);
            st.camera.azimuthDeg = sequenceAzimuth(azimuth0, f, o.frames, o.orbit);
            RenderStats rs;
            // A stereo frame's time is both eyes' and their composition.
            renderStereo(renderer, st, stereo, frame.data(), &rs, floatOut ? frameF.data() : nullptr);
            stats.add(rs);
            if (c->annotate && !c->contactSheet) {
                const AnnotationLayout layout = annotationLayout(*file, renderer.resolved(st));
                drawAnnotations(layout, frame.data(), W, H);
                if (floatOut) drawAnnotations(layout, frameF.data(), W, H);
            }
            if (c->annotate && c->contactSheet) tiles.push_back(renderer.resolved(st));
            if (c->contactSheet) {
                const int cx = f % cols, cy = f / cols;
                for (int y = 0; y < H; ++y) {
                    const std::ptrdiff_t from = static_cast<std::ptrdiff_t>(y) * W * 4;
                    const std::ptrdiff_t to = ((static_cast<std::ptrdiff_t>(cy) * H + y) * W * cols + static_cast<std::ptrdiff_t>(cx) * W) * 4;
                    std::copy(frame.begin() + from, frame.begin() + from + W * 4, sheet.begin() + to);
                    if (floatOut) std::copy(frameF.begin() + from, frameF.begin() + from + W * 4, sheetF.begin() + to);
                }
            } else {
                writeImage(framePath(c->output, f, o.frames), frame, frameF, W, H);
            }
        }
        if (c->contactSheet && c->annotate) {
            // The tiles in a frame that holds the bar and, when they share the camera, the letters.
            const SheetLayout a = contactSheetLayout(*file, tiles, cols, o.orbit != 0);
            std::vector<uint8_t> framed(static_cast<size_t>(a.width) * a.height * 4, 0);
            std::vector<float> framedF(floatOut ? framed.size() : 0, 0.0f);
            for (int y = 0; y < H * rows; ++y) {
                const std::ptrdiff_t from = static_cast<std::ptrdiff_t>(y) * W * cols * 4;
                const std::ptrdiff_t to = (static_cast<std::ptrdiff_t>(a.tilesY + y) * a.width + a.tilesX) * 4;
                std::copy(sheet.begin() + from, sheet.begin() + from + W * cols * 4, framed.begin() + to);
                if (floatOut) std::copy(sheetF.begin() + from, sheetF.begin() + from + W * cols * 4, framedF.begin() + to);
            }
            drawAnnotations(a.layout, framed.data(), a.width, a.height);
            if (floatOut) drawAnnotations(a.layout, framedF.data(), a.width, a.height);
            writeImage(c->output, framed, framedF, a.width, a.height);
        } else if (c->contactSheet) {
            writeImage(c->output, sheet, sheetF, W * cols, H * rows);
        }
        if (!o.statsJson.empty()) {
            Json extra = Json::object();
            extra.set("reuse", st.reuse);
            if (stereo.on()) {
                extra.set("stereo", stereoLayoutName(stereo.layout));
                extra.set("eye_separation_mm", stereo.eyeSeparationMm);
            }
            writeStatsJson(o.statsJson, stats, W, H, st.skip, st.useErt, extra);
        }
        return 0;
    };
}

}  // namespace boldcast::cmd
