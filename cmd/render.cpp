// boldcast render IN.bcv -o OUT.png [scene options]: the CPU renderer as a batch tool.
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>

#include "boldcast/error.h"
#include "boldcast/raycast.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {

struct RenderCli {
    std::string input, output, size = "512x512", mode = "combined", blend = "additive", window, opacity, lut, threshold;
    std::string posLut, negLut, statsJson;
    std::vector<std::string> clips;
    RenderSettings s;
    int frames = 1, timeStep = 0, contactColumns = 0;
    double orbit = 0.0;
    bool noErt = false, noSkip = false, ortho = false, contactSheet = false;
};

int modeFromName(const std::string& m) {
    if (m == "combined") return shared::kModeCombined;
    if (m == "structural") return shared::kModeStructural;
    if (m == "activity") return shared::kModeActivity;
    if (m == "mip") return shared::kModeMip;
    if (m == "minip") return shared::kModeMinIp;
    throw FormatError("--mode", "", m, "expected combined, structural, activity, mip or minip");
}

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

// Written under a temporary name and renamed; float formats (EXR, ...) get the unquantized image.
// rgbaFloat is empty unless the output is a float format.
void writeImage(const std::string& path, const std::vector<uint8_t>& rgba, const std::vector<float>& rgbaFloat, int w, int h) {
    const auto dot = path.find_last_of('.');
    const std::string tmp = path + ".tmp-render" + (dot == std::string::npos ? std::string() : path.substr(dot));
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw IoError(path, "no image writer for this file type (" + OIIO::geterror() + ")");
    const bool asFloat = !rgbaFloat.empty();
    OIIO::ImageSpec spec(w, h, 4, asFloat ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    if (!out->open(tmp, spec)) throw IoError(path, "cannot write: " + out->geterror());
    const bool ok = asFloat ? out->write_image(OIIO::TypeDesc::FLOAT, rgbaFloat.data())
                            : out->write_image(OIIO::TypeDesc::UINT8, rgba.data());
    out->close();
    if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
        std::remove(tmp.c_str());
        throw IoError(path, "cannot write: " + out->geterror());
    }
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

Action addRender(CLI::App& app) {
    auto c = std::make_shared<RenderCli>();
    RenderSettings& s = c->s;
    CLI::App* sub = app.add_subcommand("render", "Render a .bcv with the CPU raycaster to PNG (or any OpenImageIO format)");
    sub->add_option("input", c->input, "The .bcv from prep")->required();
    sub->add_option("-o,--output", c->output, "Image file (.png 8-bit; .exr/.tif float), or a printf pattern (frame_%04d.png) for sequences")->required();
    sub->add_option("--size", c->size, "WIDTHxHEIGHT")->capture_default_str();
    sub->add_option("--time", s.time, "Time step")->capture_default_str();
    sub->add_option("--azimuth", s.camera.azimuthDeg, "Degrees about the superior axis (0: facing the face)")->capture_default_str();
    sub->add_option("--elevation", s.camera.elevationDeg, "Degrees above the axial plane")->capture_default_str();
    sub->add_option("--zoom", s.camera.zoom, "Magnification")->capture_default_str();
    sub->add_flag("--ortho", c->ortho, "Orthographic projection (default perspective)");
    sub->add_option("--mode", c->mode, "combined | structural | activity | mip | minip")->capture_default_str();
    sub->add_option("--blend", c->blend, "additive | over (activity over anatomy)")->capture_default_str();
    sub->add_option("--window", c->window, "Structural window LO,HI (default: the file's)");
    sub->add_option("--opacity", c->opacity, "skin | brain | translucent | seed | gauss:MU,SIGMA[,PEAK] | X:A,X:A,...");
    sub->add_option("--lut", c->lut, "Structural colours: gray, nih, hot, ... or a .lut file");
    sub->add_option("--pos-lut", c->posLut, "Positive activity colours (default warm)");
    sub->add_option("--neg-lut", c->negLut, "Negative activity colours (default cool)");
    sub->add_option("--threshold", c->threshold, "Activity threshold POS[,NEG] (default: the file's)");
    sub->add_option("--step", s.step, "Sample spacing in voxels")->capture_default_str();
    sub->add_option("--ert", s.ert, "Early ray termination opacity")->capture_default_str();
    sub->add_flag("--no-ert", c->noErt, "Turn early ray termination off");
    sub->add_flag("--no-skip", c->noSkip, "Turn empty-space skipping off (the images are identical)");
    sub->add_option("--clip", c->clips, "Clip plane NX,NY,NZ,OFFSET (world mm; keeps n·p <= offset); repeatable");
    sub->add_option("--frames", c->frames, "Number of frames")->capture_default_str();
    sub->add_option("--orbit", c->orbit, "Degrees of azimuth covered over the frames")->capture_default_str();
    sub->add_option("--time-step", c->timeStep, "Time steps advanced per frame")->capture_default_str();
    sub->add_flag("--contact-sheet", c->contactSheet, "One image: a grid of time steps (every --time-step, --frames of them)");
    sub->add_option("--stats-json", c->statsJson, "Write timing and sample statistics to this file");
    return [c]() {
        RenderSettings& st = c->s;
        const auto x = c->size.find('x');
        if (x == std::string::npos) throw FormatError("--size", "", c->size, "expected WIDTHxHEIGHT");
        const std::vector<double> wh = parseNumbers(c->size.substr(0, x) + "," + c->size.substr(x + 1), "--size", 2, 2);
        st.width = static_cast<int>(wh[0]);
        st.height = static_cast<int>(wh[1]);
        if (wh[0] != st.width || wh[1] != st.height) throw FormatError("--size", "", c->size, "needs whole numbers");
        st.mode = modeFromName(c->mode);
        if (c->blend == "additive") st.blend = shared::kBlendAdditive;
        else if (c->blend == "over") st.blend = shared::kBlendActivityOverAnatomy;
        else throw FormatError("--blend", "", c->blend, "expected additive or over");
        if (!c->window.empty()) {
            const auto w = parseNumbers(c->window, "--window", 2, 2);
            st.windowLo = w[0];
            st.windowHi = w[1];
        }
        if (!c->opacity.empty()) st.tf = parseTf(c->opacity);
        if (!c->lut.empty()) st.lut = resolveLut(c->lut);
        if (!c->posLut.empty()) st.posLut = resolveLut(c->posLut);
        if (!c->negLut.empty()) st.negLut = resolveLut(c->negLut);
        if (!c->threshold.empty()) {
            const auto t = parseNumbers(c->threshold, "--threshold", 1, 2);
            st.thresholdPos = t[0];
            st.thresholdNeg = t.size() > 1 ? t[1] : t[0];
        }
        for (const std::string& cp : c->clips) {
            const auto v = parseNumbers(cp, "--clip", 4, 4);
            if (v[0] == 0 && v[1] == 0 && v[2] == 0) throw FormatError("--clip", "", cp, "the normal must not be zero");
            st.clips.push_back({{v[0], v[1], v[2]}, v[3]});
        }
        st.useErt = !c->noErt;
        st.skip = !c->noSkip;
        st.camera.perspective = !c->ortho;
        if (c->frames < 1 || c->frames > 100000) throw FormatError("--frames", "", toString(c->frames), "must be 1..100000");
        if (c->timeStep < 0) throw FormatError("--time-step", "", toString(c->timeStep), "must be >= 0");

        const auto file = BcvFile::open(c->input);
        CpuRenderer renderer(file);
        const int64_t steps = std::max<int64_t>(file->timesteps(), 1);
        // The start time must exist; only the frames of a sequence wrap around the run.
        if (st.time < 0 || st.time >= steps)
            throw FormatError("--time", "", toString(st.time), "outside 0.." + toString(steps - 1) + " of " + c->input);
        std::vector<double> ms;
        RenderStats total;
        double visible = 0;
        const int W = st.width, H = st.height;
        std::vector<uint8_t> frame(static_cast<size_t>(W) * H * 4);
        const bool floatOut = isFloatFormat(c->output);
        std::vector<float> frameF(floatOut ? frame.size() : 0);
        const int cols = c->contactSheet ? static_cast<int>(std::ceil(std::sqrt(static_cast<double>(c->frames)))) : 1;
        const int rows = c->contactSheet ? (c->frames + cols - 1) / cols : 1;
        std::vector<uint8_t> sheet(c->contactSheet ? static_cast<size_t>(W) * cols * H * rows * 4 : 0, 0);
        std::vector<float> sheetF(c->contactSheet && floatOut ? sheet.size() : 0, 0.0f);
        const int64_t time0 = st.time;
        const double azimuth0 = st.camera.azimuthDeg;
        for (int f = 0; f < c->frames; ++f) {
            st.time = (time0 + static_cast<int64_t>(f) * c->timeStep) % steps;
            st.camera.azimuthDeg = azimuth0 + (c->frames > 1 ? c->orbit * f / c->frames : 0.0);
            RenderStats rs;
            renderer.render(st, frame.data(), &rs, floatOut ? frameF.data() : nullptr);
            ms.push_back(rs.milliseconds);
            total.rays += rs.rays;
            total.samples += rs.samples;
            total.zeroOpacitySamples += rs.zeroOpacitySamples;
            visible += rs.bricksVisibleFraction;
            if (c->contactSheet) {
                const int cx = f % cols, cy = f / cols;
                for (int y = 0; y < H; ++y) {
                    const std::ptrdiff_t from = static_cast<std::ptrdiff_t>(y) * W * 4;
                    const std::ptrdiff_t to = ((static_cast<std::ptrdiff_t>(cy) * H + y) * W * cols + static_cast<std::ptrdiff_t>(cx) * W) * 4;
                    std::copy(frame.begin() + from, frame.begin() + from + W * 4, sheet.begin() + to);
                    if (floatOut) std::copy(frameF.begin() + from, frameF.begin() + from + W * 4, sheetF.begin() + to);
                }
            } else {
                writeImage(framePath(c->output, f, c->frames), frame, frameF, W, H);
            }
        }
        if (c->contactSheet) writeImage(c->output, sheet, sheetF, W * cols, H * rows);
        if (!c->statsJson.empty()) {
            Json j = Json::object();
            j.set("frames", c->frames);
            j.set("width", W);
            j.set("height", H);
            const double med = median(ms);
            j.set("fps_median", med > 0 ? 1000.0 / med : 0.0);
            Json m = Json::object();
            m.set("min", *std::min_element(ms.begin(), ms.end()));
            m.set("median", med);
            m.set("max", *std::max_element(ms.begin(), ms.end()));
            j.set("ms_per_frame", m);
            j.set("rays", static_cast<unsigned long long>(total.rays));
            j.set("samples_total", static_cast<unsigned long long>(total.samples));
            j.set("samples_per_ray_mean", total.rays ? static_cast<double>(total.samples) / static_cast<double>(total.rays) : 0.0);
            j.set("bricks_visible_fraction", visible / c->frames);
            j.set("zero_opacity_samples", static_cast<unsigned long long>(total.zeroOpacitySamples));
            j.set("skip", st.skip);
            j.set("ert", st.useErt);
            std::ofstream out(c->statsJson);
            out << j.dump(2) << "\n";
            if (!out) throw IoError(c->statsJson, "cannot write");
        }
        return 0;
    };
}

}  // namespace boldcast::cmd
