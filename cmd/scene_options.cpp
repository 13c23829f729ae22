// The scene options shared by `boldcast render` and `boldcast-player`, and the outputs both write.
#include "scene_options.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "boldcast/error.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {

int modeFromName(const std::string& m) {
    if (m == "combined") return shared::kModeCombined;
    if (m == "structural") return shared::kModeStructural;
    if (m == "activity") return shared::kModeActivity;
    if (m == "mip") return shared::kModeMip;
    if (m == "minip") return shared::kModeMinIp;
    throw FormatError("--mode", "", m, "expected combined, structural, activity, mip or minip");
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

void addSceneOptions(CLI::App& app, SceneOptions& o) {
    app.add_option("--size", o.size, "WIDTHxHEIGHT")->capture_default_str();
    app.add_option("--time", o.time, "Time step")->capture_default_str();
    app.add_option("--azimuth", o.azimuth, "Degrees about the superior axis (0: facing the face)")->capture_default_str();
    app.add_option("--elevation", o.elevation, "Degrees above the axial plane")->capture_default_str();
    app.add_option("--zoom", o.zoom, "Magnification")->capture_default_str();
    app.add_option("--pan", o.pan, "Pan X,Y in units of the view's half height (default 0,0)");
    app.add_flag("--ortho", o.ortho, "Orthographic projection (default perspective)");
    app.add_option("--mode", o.mode, "combined | structural | activity | mip | minip")->capture_default_str();
    app.add_option("--blend", o.blend, "additive | over (activity over anatomy)")->capture_default_str();
    app.add_option("--window", o.window, "Structural window LO,HI (default: the file's)");
    app.add_option("--opacity", o.opacity, "skin | brain | translucent | seed | gauss:MU,SIGMA[,PEAK] | X:A,X:A,...");
    app.add_option("--lut", o.lut, "Structural colours: gray, nih, hot, ... or a .lut file");
    app.add_option("--pos-lut", o.posLut, "Positive activity colours (default warm)");
    app.add_option("--neg-lut", o.negLut, "Negative activity colours (default cool)");
    app.add_option("--threshold", o.threshold, "Activity threshold POS[,NEG] (default: the file's)");
    app.add_option("--activity-opacity", o.activityOpacity, "Gain on the activity's opacity, 0..4")->capture_default_str();
    app.add_option("--step", o.step, "Sample spacing in voxels")->capture_default_str();
    app.add_option("--ert", o.ert, "Early ray termination opacity")->capture_default_str();
    app.add_flag("--no-ert", o.noErt, "Turn early ray termination off");
    app.add_flag("--no-skip", o.noSkip, "Turn empty-space skipping off (the images are identical)");
    app.add_option("--clip", o.clips, "Clip plane NX,NY,NZ,OFFSET (world mm; keeps n·p <= offset); repeatable");
    app.add_option("--frames", o.frames, "Number of frames")->capture_default_str();
    app.add_option("--orbit", o.orbit, "Degrees of azimuth covered over the frames")->capture_default_str();
    app.add_option("--time-step", o.timeStep, "Time steps advanced per frame")->capture_default_str();
    app.add_option("--stats-json", o.statsJson, "Write timing and sample statistics to this file");
}

RenderSettings sceneSettings(const SceneOptions& o) {
    RenderSettings st;
    const auto x = o.size.find('x');
    if (x == std::string::npos) throw FormatError("--size", "", o.size, "expected WIDTHxHEIGHT");
    const std::vector<double> wh = parseNumbers(o.size.substr(0, x) + "," + o.size.substr(x + 1), "--size", 2, 2);
    // The renderers check the range too; here it comes first because the player sizes its windows from it.
    if (!(wh[0] >= 1 && wh[0] <= 16384 && wh[1] >= 1 && wh[1] <= 16384))
        throw FormatError("--size", "", o.size, "each side must be 1..16384 pixels");
    if (wh[0] != std::floor(wh[0]) || wh[1] != std::floor(wh[1])) throw FormatError("--size", "", o.size, "needs whole numbers");
    st.width = static_cast<int>(wh[0]);
    st.height = static_cast<int>(wh[1]);
    st.time = o.time;
    st.camera.azimuthDeg = o.azimuth;
    st.camera.elevationDeg = o.elevation;
    st.camera.zoom = o.zoom;
    st.step = o.step;
    st.ert = o.ert;
    st.mode = modeFromName(o.mode);
    if (o.blend == "additive") st.blend = shared::kBlendAdditive;
    else if (o.blend == "over") st.blend = shared::kBlendActivityOverAnatomy;
    else throw FormatError("--blend", "", o.blend, "expected additive or over");
    if (!o.window.empty()) {
        const auto w = parseNumbers(o.window, "--window", 2, 2);
        st.windowLo = w[0];
        st.windowHi = w[1];
    }
    if (!o.opacity.empty()) st.tf = parseTf(o.opacity);
    if (!o.lut.empty()) st.lut = resolveLut(o.lut);
    if (!o.posLut.empty()) st.posLut = resolveLut(o.posLut);
    if (!o.negLut.empty()) st.negLut = resolveLut(o.negLut);
    if (!o.threshold.empty()) {
        const auto t = parseNumbers(o.threshold, "--threshold", 1, 2);
        st.thresholdPos = t[0];
        st.thresholdNeg = t.size() > 1 ? t[1] : t[0];
    }
    if (!(o.activityOpacity >= 0.0 && o.activityOpacity <= 4.0))
        throw FormatError("--activity-opacity", "", toString(o.activityOpacity), "must be 0..4");
    st.activityOpacity = o.activityOpacity;
    if (!o.pan.empty()) {
        const auto p = parseNumbers(o.pan, "--pan", 2, 2);
        st.camera.panX = p[0];
        st.camera.panY = p[1];
    }
    for (const std::string& cp : o.clips) {
        const auto v = parseNumbers(cp, "--clip", 4, 4);
        if (v[0] == 0 && v[1] == 0 && v[2] == 0) throw FormatError("--clip", "", cp, "the normal must not be zero");
        st.clips.push_back({{v[0], v[1], v[2]}, v[3]});
    }
    st.useErt = !o.noErt;
    st.skip = !o.noSkip;
    st.camera.perspective = !o.ortho;
    if (o.frames < 1 || o.frames > 100000) throw FormatError("--frames", "", toString(o.frames), "must be 1..100000");
    if (o.timeStep < 0) throw FormatError("--time-step", "", toString(o.timeStep), "must be >= 0");
    return st;
}

void checkStartTime(const RenderSettings& s, const BcvFile& file) {
    const int64_t steps = std::max<int64_t>(file.timesteps(), 1);
    if (s.time < 0 || s.time >= steps)
        throw FormatError("--time", "", toString(s.time), "outside 0.." + toString(steps - 1) + " of " + file.path());
}

double sequenceAzimuth(double azimuth0, int f, int frames, double orbitDeg) {
    return azimuth0 + (frames > 1 ? orbitDeg * f / frames : 0.0);
}

int64_t sequenceTime(int64_t time0, int f, int timeStep, int64_t steps) {
    return (time0 + static_cast<int64_t>(f) * timeStep) % steps;
}

void SequenceStats::add(const RenderStats& frame) {
    msPerFrame.push_back(frame.milliseconds);
    rays += frame.rays;
    samples += frame.samples;
    zeroOpacitySamples += frame.zeroOpacitySamples;
    visibleFractionSum += frame.bricksVisibleFraction;
}

void writeStatsJson(const std::string& path, const SequenceStats& st, int width, int height, bool skip, bool ert,
                    const Json& extra) {
    const std::vector<double>& ms = st.msPerFrame;
    const int frames = static_cast<int>(ms.size());
    Json j = Json::object();
    j.set("frames", frames);
    j.set("width", width);
    j.set("height", height);
    const double med = median(ms);
    j.set("fps_median", med > 0 ? 1000.0 / med : 0.0);
    Json m = Json::object();
    m.set("min", ms.empty() ? 0.0 : *std::min_element(ms.begin(), ms.end()));
    m.set("median", med);
    m.set("max", ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end()));
    j.set("ms_per_frame", m);
    j.set("rays", static_cast<unsigned long long>(st.rays));
    j.set("samples_total", static_cast<unsigned long long>(st.samples));
    j.set("samples_per_ray_mean", st.rays ? static_cast<double>(st.samples) / static_cast<double>(st.rays) : 0.0);
    j.set("bricks_visible_fraction", frames ? st.visibleFractionSum / frames : 0.0);
    j.set("zero_opacity_samples", static_cast<unsigned long long>(st.zeroOpacitySamples));
    j.set("skip", skip);
    j.set("ert", ert);
    for (const auto& [key, value] : extra.members()) j.set(key, value);

    const std::string tmp = path + ".tmp-stats";
    {
        std::ofstream out(tmp);
        out << j.dump(2) << "\n";
        out.close();
        if (!out) {
            std::remove(tmp.c_str());
            throw IoError(path, "cannot write");
        }
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        std::remove(tmp.c_str());
        throw IoError(path, "cannot write");
    }
}

void writeImage(const std::string& path, const std::vector<uint8_t>& rgba, const std::vector<float>& rgbaFloat, int w,
                int h) {
    const auto dot = path.find_last_of('.');
    // The temporary keeps the extension: OpenImageIO picks the format by it.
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

}  // namespace boldcast::cmd
