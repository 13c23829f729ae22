// The scene options shared by `boldcast render` and `boldcast-player`.
#include "scene_options.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <map>

#include "boldcast/scene_text.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {

// The core's checkSettings(), its errors under the flags' names; --size as typed.
void checkScene(const RenderSettings& st, const SceneOptions& o) {
    try {
        checkSettings(st);
    } catch (const SettingsError& e) {
        if (e.settingsField() == "RenderSettings::width" || e.settingsField() == "RenderSettings::height")
            throw FormatError("--size", "", o.size, e.reason());
        throw flagError(e);
    }
}

int clampToInt(double v) { return static_cast<int>(std::clamp(v, static_cast<double>(INT_MIN), static_cast<double>(INT_MAX))); }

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
    app.add_flag("--no-reuse", o.noReuse, "Redraw every pixel of every frame, even at a still view (the images are identical)");
    app.add_option("--clip", o.clips, "Clip plane NX,NY,NZ,OFFSET (world mm; keeps n·p <= offset); repeatable");
    app.add_option("--stereo", o.stereo, "Stereo pair: off | sbs (side by side) | top-bottom (left eye on top) | anaglyph (red-cyan)")
        ->capture_default_str();
    app.add_option("--eye-separation", o.eyeSeparation, "Stereo: distance between the eyes in mm (the pair converges on the volume centre)")
        ->capture_default_str();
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
    // The core's range is of whole pixels, and a fractional side lies in it only when
    // both whole numbers around it do: checking both keeps a side out of range reported
    // as such, whole or not, before a fraction is.
    for (const bool up : {false, true}) {
        st.width = clampToInt(up ? std::ceil(wh[0]) : std::floor(wh[0]));
        st.height = clampToInt(up ? std::ceil(wh[1]) : std::floor(wh[1]));
        checkScene(st, o);
    }
    if (wh[0] != std::floor(wh[0]) || wh[1] != std::floor(wh[1])) throw FormatError("--size", "", o.size, "needs whole numbers");
    st.time = o.time;
    st.camera.azimuthDeg = o.azimuth;
    st.camera.elevationDeg = o.elevation;
    st.camera.zoom = o.zoom;
    st.step = o.step;
    st.ert = o.ert;
    st.mode = modeFromName(o.mode, "--mode");
    st.blend = blendFromName(o.blend, "--blend");
    if (!o.window.empty()) {
        const auto w = parseNumbers(o.window, "--window", 2, 2);
        st.windowLo = w[0];
        st.windowHi = w[1];
    }
    if (!o.opacity.empty()) st.tf = parseTf(o.opacity);
    if (!o.lut.empty()) st.lut = resolveLut(o.lut);
    if (!o.posLut.empty()) st.posLut = resolveLut(o.posLut);
    if (!o.negLut.empty()) st.negLut = resolveLut(o.negLut);
    if (!o.threshold.empty()) parseThreshold(o.threshold, "--threshold", st.thresholdPos, st.thresholdNeg);
    st.activityOpacity = o.activityOpacity;
    if (!o.pan.empty()) {
        const auto p = parseNumbers(o.pan, "--pan", 2, 2);
        st.camera.panX = p[0];
        st.camera.panY = p[1];
    }
    for (const std::string& cp : o.clips) st.clips.push_back(parseClipPlane(cp, "--clip"));
    st.useErt = !o.noErt;
    st.skip = !o.noSkip;
    st.reuse = !o.noReuse;
    st.camera.perspective = !o.ortho;
    if (o.frames < 1 || o.frames > 100000) throw FormatError("--frames", "", toString(o.frames), "must be 1..100000");
    if (o.timeStep < 0) throw FormatError("--time-step", "", toString(o.timeStep), "must be >= 0");
    checkScene(st, o);
    return st;
}

StereoSettings sceneStereo(const SceneOptions& o, const RenderSettings& frame) {
    StereoSettings st;
    st.layout = stereoLayoutFromName(o.stereo, "--stereo");
    st.eyeSeparationMm = o.eyeSeparation;
    try {
        checkStereo(frame, st);
    } catch (const SettingsError& e) {
        if (e.settingsField() == "RenderSettings::width" || e.settingsField() == "RenderSettings::height")
            throw FormatError("--size", "", o.size, e.reason());
        throw flagError(e);
    }
    return st;
}

FormatError flagError(const SettingsError& e) {
    static const std::map<std::string, std::string> flags = {
        {"RenderSettings::width", "--size"},
        {"RenderSettings::height", "--size"},
        {"RenderSettings::step", "--step"},
        {"RenderSettings::ert", "--ert"},
        {"RenderSettings::activityOpacity", "--activity-opacity"},
        {"RenderSettings::clips", "--clip"},
        {"RenderSettings::windowLo/windowHi", "--window"},
        {"RenderSettings::thresholdPos/thresholdNeg", "--threshold"},
        {"RenderSettings::time", "--time"},
        {"RenderSettings::mode", "--mode"},
        {"StereoSettings::layout", "--stereo"},
        {"StereoSettings::eyeSeparationMm", "--eye-separation"},
        {"GlOptions::activityBudgetMB", "--budget-mb"},
        {"PlayerOptions::offscreen", "--offscreen"},
        {"PlayerOptions::playbackRate", "--rate"},
        {"PlayerOptions::frameBudgetMs", "--frame-budget-ms"},
    };
    const auto it = flags.find(e.settingsField());
    const std::string& flag = it == flags.end() ? e.settingsField() : it->second;
    // A flag is its own file ("--step = 0: ..."); one that does not fit a file follows its path.
    if (e.settingsFile().empty()) return FormatError(flag, "", e.settingsValue(), e.reason());
    return FormatError(e.settingsFile(), flag, e.settingsValue(), e.reason());
}

}  // namespace boldcast::cmd
