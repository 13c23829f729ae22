// The web player's module: the render core, the GL renderer (WebGL2) and the
// desktop player's state (PlayerState and its one table of key bindings), behind a
// small C interface the page calls (web/js/). The page owns the network and the
// DOM; this side owns the file, the scene and the pixels. The contract, function by
// function, is docs/web.md ("The module's interface").
//
// Every function returns at once and none throws: an error is -1 (or an empty
// result) with its one-line message in bc_error(), the desktop's text.
#include <emscripten/emscripten.h>
#include <emscripten/html5.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/key_bindings.h"
#include "app/player_state.h"
#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/gl_renderer.h"
#include "boldcast/gl_stereo.h"
#include "boldcast/lut.h"
#include "boldcast/raycast.h"
#include "boldcast/scene_text.h"
#include "boldcast/sequence.h"
#include "boldcast/stereo.h"
#include "boldcast/transfer.h"
#include "boldcast/version.h"
#include "boldcast/view.h"

using namespace boldcast;

namespace {

// A frame's budget for the adaptive resolution, as the desktop player's default (30 fps).
constexpr double kFrameBudgetMs = 33.0;

enum Backend { kWebGl2 = 0, kCpu = 1 };

struct Web {
    std::string error;
    std::string out;  // the last string handed to the page
    ByteRange need{};

    std::string name;
    std::shared_ptr<BcvRanges> ranges;
    std::shared_ptr<const BcvFile> file;

    int backend = kWebGl2;
    std::string canvas;
    EMSCRIPTEN_WEBGL_CONTEXT_HANDLE gl = 0;
    std::unique_ptr<GlRenderer> glr;
    std::unique_ptr<GlStereo> glStereo;  // in glr's context
    std::unique_ptr<CpuRenderer> cpu;

    std::unique_ptr<app::PlayerState> state;
    int width = 512, height = 512;  // the canvas' drawing buffer, as the page sized it
    int canvasW = 0, canvasH = 0;   // what the GL canvas is set to now (lower while moving)
    double lastNow = -1.0;
    int64_t wanted = -1;       // a step the state asked for that is not loaded yet
    int64_t lastDrawn = -1;    // the step of the last frame (the CPU renderer may hold a view of it)
    double frameMs = 0.0, scale = 1.0;

    std::vector<uint8_t> pixels;  // CPU frames and shots: premultiplied RGBA, row 0 at the top
    int pixelsW = 0, pixelsH = 0;

    SequenceStats script;
    int scriptW = 0, scriptH = 0;
    bool scriptSkip = true, scriptErt = true;
    RenderSettings lastScriptFrame;
};

Web& web() {
    static Web w;
    return w;
}

const char* hand(std::string s) {
    web().out = std::move(s);
    return web().out.c_str();
}

// Runs f; an exception becomes bc_error() and `failed`.
template <typename F>
auto guarded(F&& f, decltype(f()) failed) -> decltype(f()) {
    try {
        return f();
    } catch (const std::exception& e) {
        web().error = e.what();
    } catch (...) {
        web().error = "unknown error";
    }
    return failed;
}

double now(double t) { return t / 1000.0; }  // the page's performance.now() is in ms; the state counts seconds

void needFile() {
    if (!web().file) throw Error("no file is open");
}
void needRenderer() {
    needFile();
    if (!web().glr && !web().cpu) throw Error("no renderer: open a file first");
}

void closeAll() {
    Web& w = web();
    w.state.reset();
    w.cpu.reset();
    if (w.glr) {
        emscripten_webgl_make_context_current(w.gl);
        w.glStereo.reset();
        w.glr.reset();
    }
    if (w.gl > 0) emscripten_webgl_destroy_context(w.gl);
    w.gl = 0;
    w.file.reset();
    w.ranges.reset();
    w.wanted = w.lastDrawn = -1;
    w.canvasW = w.canvasH = 0;
}

// A scene parameter of the page (its URL's names, as `boldcast render`'s flags).
struct Param {
    const Json& value;
    std::string key;
    double number() const {
        if (value.isNumber()) return value.asNumber();
        if (value.isString()) {
            const std::string& s = value.asString();
            char* end = nullptr;
            const double v = std::strtod(s.c_str(), &end);
            if (!s.empty() && end && *end == '\0' && std::isfinite(v)) return v;
        }
        throw SettingsError("", key, value.isString() ? value.asString() : value.dump(), "must be a number");
    }
    bool flag() const {
        if (value.isBool()) return value.asBool();
        if (value.isNumber() && (value.asNumber() == 0 || value.asNumber() == 1)) return value.asNumber() == 1;
        if (value.isString()) {
            const std::string& s = value.asString();
            if (s == "1" || s == "true" || s == "on") return true;
            if (s == "0" || s == "false" || s == "off") return false;
        }
        throw SettingsError("", key, value.isString() ? value.asString() : value.dump(), "must be 0 or 1");
    }
    std::string text() const {
        if (value.isString()) return value.asString();
        if (value.isNumber()) return value.dump();
        throw SettingsError("", key, value.dump(), "must be text");
    }
    int64_t integer() const {
        const double v = number();
        if (v != std::floor(v) || std::fabs(v) > 1e15) throw SettingsError("", key, value.dump(), "must be a whole number");
        return static_cast<int64_t>(v);
    }
};

// One member of the page's scene that sets a RenderSettings field directly (the URL's
// names, read as `boldcast render` reads its flags); false for a key that is not one.
bool applySceneKey(const std::string& key, const Json& value, RenderSettings& s) {
    const Param p{value, key};
    if (key == "time") s.time = p.integer();
    else if (key == "azimuth") s.camera.azimuthDeg = p.number();
    else if (key == "elevation") s.camera.elevationDeg = p.number();
    else if (key == "zoom") {
        s.camera.zoom = p.number();
        if (!(s.camera.zoom >= 0.05 && s.camera.zoom <= 50)) throw SettingsError("", key, value.dump(), "must be 0.05..50");
    } else if (key == "mode") s.mode = modeFromName(p.text(), key);
    else if (key == "blend") s.blend = blendFromName(p.text(), key);
    else if (key == "threshold") {
        parseThreshold(p.text(), key, s.thresholdPos, s.thresholdNeg);
        if (s.thresholdPos < 0 || s.thresholdNeg < 0) throw SettingsError("", key, p.text(), "must be >= 0");
    } else if (key == "threshold_pos") s.thresholdPos = p.number();
    else if (key == "threshold_neg") s.thresholdNeg = p.number();
    else if (key == "preset" || key == "opacity") s.tf = parseTf(p.text());
    else if (key == "lut") s.lut = builtinLut(p.text());
    else if (key == "skip") s.skip = p.flag();
    else if (key == "ert") s.useErt = p.flag();
    else if (key == "reuse") s.reuse = p.flag();
    else if (key == "activity_opacity") s.activityOpacity = p.number();
    else if (key == "step") s.step = p.number();
    else if (key == "ortho") s.camera.perspective = !p.flag();
    else if (key == "clip") {
        s.clips.clear();
        if (!value.isNull() && !(value.isString() && value.asString().empty())) s.clips.push_back(parseClipPlane(p.text(), key));
    } else {
        return false;
    }
    return true;
}

// The page's stereo keys, `stereo` (off, sbs, top-bottom, anaglyph) and `eye_separation`
// (mm), onto the state; false for a key that is not one.
bool applyStereoKey(const std::string& key, const Json& value, app::PlayerState& st, double now) {
    const Param p{value, key};
    if (key == "stereo") {
        st.setStereoLayout(stereoLayoutFromName(p.text(), key), now);
    } else if (key == "eye_separation") {
        StereoSettings check;
        check.eyeSeparationMm = p.number();
        try {
            checkStereo(RenderSettings{}, check);
        } catch (const SettingsError& e) {
            throw SettingsError("", key, e.settingsValue(), e.reason());
        }
        st.setEyeSeparation(check.eyeSeparationMm, now);
    } else {
        return false;
    }
    return true;
}

std::string presetName(const OpacityTf& tf) {
    const int i = app::presetIndex(tf);
    return i >= 0 ? app::kPresetNames[i] : tf.description;
}

Json rangesJson(const std::vector<ByteRange>& rs) {
    Json a = Json::array();
    for (const ByteRange& r : rs) a.push(Json::arrayOf(std::vector<double>{static_cast<double>(r.offset), static_cast<double>(r.size)}));
    return a;
}

bool stepReady(int64_t t) {
    const BcvFile& f = *web().file;
    return f.timesteps() == 0 || f.stepLoaded(t);
}

// Draws a frame of s.width x s.height (WebGL2: into the canvas, sized to it; CPU: into
// pixels), a stereo pair when the state has one on, and returns its statistics.
RenderStats drawFrame(const RenderSettings& s) {
    Web& w = web();
    RenderStats st;
    const StereoSettings stereo = w.state ? w.state->stereo() : StereoSettings{};
    if (w.glr) {
        emscripten_webgl_make_context_current(w.gl);
        if (s.width != w.canvasW || s.height != w.canvasH) {
            // Lower resolution while moving: a smaller drawing buffer the page's CSS scales up.
            emscripten_set_canvas_element_size(w.canvas.c_str(), s.width, s.height);
            w.canvasW = s.width;
            w.canvasH = s.height;
        }
        if (stereo.on()) {
            if (!w.glStereo) w.glStereo = std::make_unique<GlStereo>();
            w.glStereo->draw(*w.glr, s, stereo, 0, &st);
        } else {
            w.glr->draw(s, 0, &st);
        }
    } else {
        w.pixels.resize(static_cast<size_t>(s.width) * s.height * 4);
        renderStereo(*w.cpu, s, stereo, w.pixels.data(), &st);
        w.pixelsW = s.width;
        w.pixelsH = s.height;
    }
    w.lastDrawn = s.time;
    return st;
}

}  // namespace

extern "C" {

EMSCRIPTEN_KEEPALIVE const char* bc_error() { return web().error.c_str(); }
EMSCRIPTEN_KEEPALIVE const char* bc_version() { return kVersion; }

// ---- the file, in byte ranges -------------------------------------------------------

EMSCRIPTEN_KEEPALIVE int bc_file_begin(double size, const char* name) {
    return guarded(
        [&] {
            closeAll();
            if (!(size >= 0) || size > 9.0e15 || size != std::floor(size))
                throw Error(std::string(name) + ": impossible file size " + std::to_string(size));
            web().name = name;
            web().ranges = std::make_shared<BcvRanges>(static_cast<uint64_t>(size));
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE int bc_file_supply(double offset, const uint8_t* bytes, double size) {
    return guarded(
        [&] {
            if (!web().ranges) throw Error("no file: call bc_file_begin first");
            if (!(offset >= 0) || !(size >= 0)) throw Error(web().name + ": bad byte range");
            web().ranges->supply(static_cast<uint64_t>(offset), bytes, static_cast<uint64_t>(size));
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE int bc_file_open() {
    Web& w = web();
    try {
        if (!w.ranges) throw Error("no file: call bc_file_begin first");
        w.file = BcvFile::open(w.ranges, w.name);
        return 0;
    } catch (const BytesMissing& e) {
        w.need = e.range();
        return 1;
    } catch (const std::exception& e) {
        w.error = e.what();
        return -1;
    }
}

EMSCRIPTEN_KEEPALIVE double bc_need_offset() { return static_cast<double>(web().need.offset); }
EMSCRIPTEN_KEEPALIVE double bc_need_size() { return static_cast<double>(web().need.size); }

EMSCRIPTEN_KEEPALIVE const char* bc_file_json() {
    return guarded(
        [&] {
            needFile();
            const BcvFile& f = *web().file;
            Json j = Json::object();
            j.set("name", f.path());
            j.set("size", static_cast<double>(f.fileSize()));
            j.set("timesteps", static_cast<double>(f.timesteps()));
            j.set("tr_seconds", f.trSeconds());
            j.set("has_structural", f.hasStructural());
            const auto dims = [](const Grid& g) { return Json::arrayOf(std::vector<double>(g.dims.begin(), g.dims.end())); };
            j.set("dims", dims(f.brickSpace()));
            if (f.timesteps() > 0) j.set("functional_dims", dims(f.functionalGrid()));
            j.set("codec", bcvCodecName(f.activityCodec()));
            j.set("static_ranges", rangesJson(f.staticRanges()));
            uint64_t stepBytes = 0;
            if (f.timesteps() > 0)
                for (const ByteRange& r : f.stepRanges(0)) stepBytes += r.size;
            j.set("step_bytes", static_cast<double>(stepBytes));
            Json modes = Json::array();
            for (size_t i = 0; i < std::size(kModeNames); ++i) {
                app::FileFacts facts;
                facts.steps = f.timesteps();
                facts.hasStructural = f.hasStructural();
                if (app::modeAvailable(facts, static_cast<int>(i))) modes.push(kModeNames[i]);
            }
            j.set("modes", modes);
            j.set("luts", Json::arrayOf(builtinLutNames()));
            Json presets = Json::array();
            for (const char* p : app::kPresetNames) presets.push(p);
            j.set("presets", presets);
            return hand(j.dump());
        },
        "");
}

EMSCRIPTEN_KEEPALIVE const char* bc_step_ranges(int t) {
    return guarded([&] { needFile(); return hand(rangesJson(web().file->stepRanges(t)).dump()); }, "");
}

EMSCRIPTEN_KEEPALIVE int bc_step_resident(int t) {
    return guarded([&] { needFile(); return web().file->stepLoaded(t) ? 1 : 0; }, -1);
}

// The step on screen, and the one the CPU renderer last read, stay: views of them may be in use.
EMSCRIPTEN_KEEPALIVE int bc_evict_step(int t) {
    return guarded(
        [&] {
            needFile();
            Web& w = web();
            if (t == w.lastDrawn || (w.state && t == w.state->settings().time)) return 0;
            w.file->releaseStep(t);
            return 1;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE double bc_resident_bytes() { return web().ranges ? static_cast<double>(web().ranges->heldBytes()) : 0.0; }

// ---- the renderer -------------------------------------------------------------------

EMSCRIPTEN_KEEPALIVE int bc_renderer_create(int backend, const char* canvasSelector) {
    return guarded(
        [&] {
            needFile();
            Web& w = web();
            w.glStereo.reset();
            w.glr.reset();
            w.cpu.reset();
            if (w.gl > 0) emscripten_webgl_destroy_context(w.gl);
            w.gl = 0;
            w.backend = backend;
            w.canvas = canvasSelector;
            w.canvasW = w.canvasH = 0;
            if (backend == kCpu) {
                w.cpu = std::make_unique<CpuRenderer>(w.file);
                return 0;
            }
            if (backend != kWebGl2) throw Error("backend " + std::to_string(backend) + ": must be 0 (webgl2) or 1 (cpu)");
            EmscriptenWebGLContextAttributes a;
            emscripten_webgl_init_context_attributes(&a);
            a.majorVersion = 2;
            a.minorVersion = 0;
            a.alpha = true;
            a.premultipliedAlpha = true;  // the renderer's colour is premultiplied, as the page composites it
            a.antialias = false;
            a.depth = false;
            a.stencil = false;
            a.enableExtensionsByDefault = true;  // float filtering and float render targets
            a.powerPreference = EM_WEBGL_POWER_PREFERENCE_HIGH_PERFORMANCE;
            w.gl = emscripten_webgl_create_context(canvasSelector, &a);
            if (w.gl <= 0) {
                w.gl = 0;
                throw GlError(std::string(canvasSelector) + ": this browser gives no WebGL2 context");
            }
            emscripten_webgl_make_context_current(w.gl);
            GlOptions o;
            o.uploadAtOpen = false;  // the steps are arriving from the network
            o.activityBudgetMB = 256.0;
            w.glr = std::make_unique<GlRenderer>(w.file, o);
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE const char* bc_renderer_json() {
    return guarded(
        [&] {
            needRenderer();
            Web& w = web();
            Json j = Json::object();
            j.set("backend", w.glr ? "webgl2" : "cpu");
            if (w.glr) {
                j.set("renderer", w.glr->rendererName());
                j.set("version", w.glr->versionString());
            } else {
#ifdef __EMSCRIPTEN_PTHREADS__
                const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
#else
                const unsigned threads = 1;  // this build has no threads (the page is not cross-origin isolated)
#endif
                j.set("renderer", "boldcast CPU, wasm SIMD, " + std::to_string(threads) + (threads == 1 ? " thread" : " threads"));
                j.set("version", kVersion);
            }
            return hand(j.dump());
        },
        "");
}

// ---- the player's state -------------------------------------------------------------

EMSCRIPTEN_KEEPALIVE int bc_state_reset(const char* sceneJson, double nowMs) {
    return guarded(
        [&] {
            needRenderer();
            Web& w = web();
            RenderSettings scene;
            const Json j = Json::parse(sceneJson ? sceneJson : "{}", "the page's scene");
            if (!j.isObject()) throw Error("the page's scene must be a JSON object");
            for (const auto& [key, value] : j.members()) applySceneKey(key, value, scene);  // "cut" follows
            checkSettings(scene);
            checkStartTime(scene, *w.file);
            const RenderSettings resolved = resolveSettings(*w.file, scene);
            w.state = std::make_unique<app::PlayerState>(scene, 0.0, kFrameBudgetMs);
            w.state->adopt(app::factsOf(*w.file, resolved), resolved, now(nowMs));
            w.state->setFramebufferSize(w.width, w.height, now(nowMs));
            if (const Json* cut = j.find("cut")) w.state->setCut(Param{*cut, "cut"}.flag(), now(nowMs));
            for (const char* key : {"stereo", "eye_separation"})
                if (const Json* v = j.find(key)) applyStereoKey(key, *v, *w.state, now(nowMs));
            w.lastNow = nowMs;
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE int bc_set(const char* json, double nowMs) {
    return guarded(
        [&] {
            if (!web().state) throw Error("no file is open");
            app::PlayerState& st = *web().state;
            const double t = now(nowMs);
            const Json j = Json::parse(json ? json : "{}", "the page's settings");
            if (!j.isObject()) throw Error("the page's settings must be a JSON object");
            // The scene's fields on a copy first, so that a bad value changes nothing; time
            // and mode go through the state (it clamps the one and checks the file can show
            // the other), as do the keys that are the state's own.
            RenderSettings s = st.settings();
            std::vector<std::pair<std::string, Json>> stateKeys;
            for (const auto& [key, value] : j.members())
                if (key == "time" || key == "mode" || !applySceneKey(key, value, s)) stateKeys.emplace_back(key, value);
            checkSettings(s);
            resolveSettings(*web().file, s);
            st.editSettings() = s;
            st.setPerspective(s.camera.perspective, t);  // a change; orthographic turns a stereo pair off, as P does
            for (const auto& [key, value] : stateKeys) {
                const Param p{value, key};
                if (key == "time") st.setTime(p.integer(), t);
                else if (key == "mode") st.setMode(modeFromName(p.text(), key), t);
                else if (key == "playing") {
                    if (p.flag() != st.playing()) st.togglePlay(t);
                } else if (key == "rate") st.setRate(p.number());
                else if (key == "loop") st.setLoop(p.flag());
                else if (key == "cut") st.setCut(p.flag(), t);
                else if (key == "cut_depth") st.setCutDepth(p.number(), t);
                else if (key == "help") st.setShowHelp(p.flag());
                else if (key == "panel") st.setShowPanel(p.flag());
                else if (key == "message") st.clearMessage();
                else if (applyStereoKey(key, value, st, t)) continue;
                else throw SettingsError("", key, value.dump(), "is not a setting of the player");
            }
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE const char* bc_get() {
    return guarded(
        [&] {
            Web& w = web();
            if (!w.state) throw Error("no file is open");
            const app::PlayerState& st = *w.state;
            const RenderSettings& s = st.settings();
            const app::FileFacts& f = st.facts();
            Json j = Json::object();
            j.set("time", static_cast<double>(s.time));
            j.set("timesteps", static_cast<double>(f.steps));
            j.set("tr_seconds", f.trSeconds);
            j.set("seconds", static_cast<double>(s.time) * f.trSeconds);
            j.set("playing", st.playing());
            j.set("loop", st.loop());
            j.set("rate", st.playbackRate());
            j.set("real_tr", st.atRealTr());
            j.set("mode", kModeNames[s.mode]);
            j.set("blend", s.blend == shared::kBlendActivityOverAnatomy ? "over" : "additive");
            j.set("preset", presetName(s.tf));
            j.set("lut", s.lut.name);
            j.set("threshold_pos", s.thresholdPos);
            j.set("threshold_neg", s.thresholdNeg);
            j.set("threshold_max_pos", static_cast<double>(f.posMax));
            j.set("threshold_max_neg", static_cast<double>(f.negMax));
            j.set("threshold_floor", static_cast<double>(f.floorThreshold));
            j.set("activity_opacity", s.activityOpacity);
            j.set("azimuth", s.camera.azimuthDeg);
            j.set("elevation", s.camera.elevationDeg);
            j.set("zoom", s.camera.zoom);
            j.set("ortho", !s.camera.perspective);
            j.set("skip", s.skip);
            j.set("ert", s.useErt);
            j.set("reuse", s.reuse);
            j.set("step", s.step);
            j.set("cut", st.cut());
            j.set("cut_depth", st.cutDepth());
            j.set("stereo", stereoLayoutName(st.stereo().layout));
            j.set("eye_separation", st.stereo().eyeSeparationMm);
            j.set("radius", f.radius);
            j.set("message", st.message());
            j.set("panel", st.showPanel());
            j.set("help", st.showHelp());
            j.set("frame_ms", w.frameMs);
            j.set("scale", w.scale);
            j.set("waiting_step", static_cast<double>(w.wanted));
            return hand(j.dump());
        },
        "");
}

EMSCRIPTEN_KEEPALIVE int bc_key(int key, int shift, int repeat, double nowMs) {
    return guarded(
        [&] {
            if (!web().state || key < 0 || key > static_cast<int>(app::Key::U)) return 0;
            return web().state->key(static_cast<app::Key>(key), shift != 0, repeat != 0, now(nowMs)) ? 1 : 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE const char* bc_key_bindings() {
    return guarded(
        [&] {
            Json rows = Json::array();
            app::forEachInputRow(false, [&](const std::string& input, const char* description) {
                rows.push(Json::arrayOf(std::vector<std::string>{input, description}));
            });
            return hand(rows.dump());
        },
        "");
}

EMSCRIPTEN_KEEPALIVE void bc_press(int button, double x, double y) {
    if (web().state && button >= 0 && button <= 2) web().state->press(static_cast<app::PointerButton>(button), x, y);
}
EMSCRIPTEN_KEEPALIVE void bc_release(int button) {
    if (web().state && button >= 0 && button <= 2) web().state->release(static_cast<app::PointerButton>(button));
}
EMSCRIPTEN_KEEPALIVE void bc_move(double x, double y, int viewHeight, double nowMs) {
    if (web().state) web().state->moveTo(x, y, std::max(viewHeight, 1), now(nowMs));
}
EMSCRIPTEN_KEEPALIVE void bc_zoom_by(double factor, double nowMs) {
    if (web().state && factor > 0 && std::isfinite(factor)) web().state->zoomBy(factor, now(nowMs));
}
EMSCRIPTEN_KEEPALIVE void bc_scroll(double notches, double nowMs) {
    if (web().state && std::isfinite(notches)) web().state->scroll(notches, now(nowMs));
}

EMSCRIPTEN_KEEPALIVE void bc_resize(int width, int height, double nowMs) {
    Web& w = web();
    w.width = std::clamp(width, 1, 8192);
    w.height = std::clamp(height, 1, 8192);
    if (w.state) w.state->setFramebufferSize(w.width, w.height, now(nowMs));
}

// The annotations (colour bar, time stamp, orientation letters: boldcast/annotation.h) of
// the view at the page's full drawing-buffer size, as the primitives the page draws on a
// 2D canvas over the volume: {"width", "height", "fills": [[x, y, w, h, r, g, b, a]...],
// "texts": [{text, x, y, size, align_x, align_y, rgba, shadow}...]}; no primitives when
// they are off (I toggles them).
EMSCRIPTEN_KEEPALIVE const char* bc_annotations() {
    return guarded(
        [&] {
            Web& w = web();
            if (!w.state) throw Error("no file is open");
            Json j = Json::object();
            j.set("width", w.width);
            j.set("height", w.height);
            Json fills = Json::array(), texts = Json::array();
            if (w.state->showAnnotations()) {
                const RenderSettings s = resolveSettings(*w.file, w.state->frameSettings(*w.file, w.width, w.height));
                const AnnotationLayout a = annotationLayout(*w.file, s);
                const auto rgba = [](const Rgba8& c) {
                    return Json::arrayOf(std::vector<double>{double(c[0]), double(c[1]), double(c[2]), double(c[3]) / 255.0});
                };
                for (const AnnotationFill& f : a.fills)
                    fills.push(Json::arrayOf(std::vector<double>{f.rect.x, f.rect.y, f.rect.w, f.rect.h, double(f.colour[0]),
                                                                 double(f.colour[1]), double(f.colour[2]), double(f.colour[3]) / 255.0}));
                static const char* const kX[] = {"left", "center", "right"};
                static const char* const kY[] = {"top", "middle", "bottom"};
                for (const AnnotationText& t : a.texts) {
                    Json o = Json::object();
                    o.set("text", t.text);
                    o.set("x", t.x);
                    o.set("y", t.y);
                    o.set("size", t.size);
                    o.set("align_x", kX[static_cast<int>(t.alignX)]);
                    o.set("align_y", kY[static_cast<int>(t.alignY)]);
                    o.set("rgba", rgba(t.colour));
                    o.set("shadow", rgba(t.shadow));
                    texts.push(o);
                }
            }
            j.set("fills", fills);
            j.set("texts", texts);
            return hand(j.dump());
        },
        "");
}

EMSCRIPTEN_KEEPALIVE int bc_wanted_step() {
    Web& w = web();
    if (w.wanted >= 0) return static_cast<int>(w.wanted);
    return w.state ? static_cast<int>(w.state->settings().time) : 0;
}

// One animation frame: playback advances (holding at a step that has not arrived),
// then the state's plan draws the frame, smaller while the view moves.
EMSCRIPTEN_KEEPALIVE int bc_frame(double nowMs) {
    return guarded(
        [&] {
            Web& w = web();
            if (!w.state || (!w.glr && !w.cpu)) return 0;
            app::PlayerState& st = *w.state;
            const double t = now(nowMs);
            const double seconds = w.lastNow < 0 ? 0.0 : std::max(0.0, (nowMs - w.lastNow) / 1000.0);
            w.lastNow = nowMs;
            const int64_t before = st.settings().time;
            st.advancePlayback(seconds, t);
            const int64_t shown = st.settings().time;
            if (!stepReady(shown)) {
                w.wanted = shown;
                // Playback waits at the last step it has; a step chosen by hand waits on screen.
                if (st.playing() && stepReady(before)) st.setTime(before, t);
                else return 2;
            } else {
                w.wanted = -1;
            }
            const app::FramePlan plan = st.planFrame(t);
            if (!plan.draw) return w.wanted >= 0 ? 2 : 0;
            const auto [fw, fh] = st.stereoFrameSize(std::clamp(static_cast<int>(std::lround(w.width * plan.scale)), 1, 8192),
                                                     std::clamp(static_cast<int>(std::lround(w.height * plan.scale)), 1, 8192));
            w.frameMs = drawFrame(st.frameSettings(*w.file, fw, fh)).milliseconds;
            w.scale = plan.scale;
            st.frameDrawn(plan, w.frameMs);
            return w.wanted >= 0 ? 2 : 1;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE const uint8_t* bc_pixels() { return web().pixels.data(); }
EMSCRIPTEN_KEEPALIVE int bc_pixels_width() { return web().pixelsW; }
EMSCRIPTEN_KEEPALIVE int bc_pixels_height() { return web().pixelsH; }

EMSCRIPTEN_KEEPALIVE int bc_lut_load(const char* name, const uint8_t* bytes, int size) {
    return guarded(
        [&] {
            if (!web().state) throw Error("no file is open");
            if (size < 0 || size > (1 << 20)) throw FormatError(name, "", std::to_string(size) + " bytes", "is not a .lut file");
            // readLutFile reads a path: the bytes go to the module's in-memory file system.
            std::string base = name;
            base = base.substr(base.find_last_of('/') + 1);
            const std::string path = "/tmp/" + (base.empty() ? std::string("table.lut") : base);
            {
                std::ofstream out(path, std::ios::binary | std::ios::trunc);
                out.write(reinterpret_cast<const char*>(bytes), size);
            }
            ColourLut lut;
            try {
                lut = readLutFile(path);
            } catch (...) {
                std::remove(path.c_str());
                throw;
            }
            std::remove(path.c_str());
            web().state->editSettings().lut = lut;
            web().state->changed(now(emscripten_get_now()));
            return 0;
        },
        -1);
}

// ---- the scripted mode (tests and bench) --------------------------------------------

namespace {

struct Script {
    int frames = 1, timeStep = 0, width = 512, height = 512;
    double orbit = 0.0;
    std::optional<bool> skip, ert, reuse;
};

Script parseScript(const char* json) {
    const Json j = Json::parse(json ? json : "{}", "the page's scripted sequence");
    Script s;
    for (const auto& [key, value] : j.members()) {
        const Param p{value, key};
        if (key == "frames") s.frames = static_cast<int>(p.integer());
        else if (key == "orbit") s.orbit = p.number();
        else if (key == "timestep") s.timeStep = static_cast<int>(p.integer());
        else if (key == "width") s.width = static_cast<int>(p.integer());
        else if (key == "height") s.height = static_cast<int>(p.integer());
        else if (key == "skip") s.skip = p.flag();
        else if (key == "ert") s.ert = p.flag();
        else if (key == "reuse") s.reuse = p.flag();
        else throw SettingsError("", key, value.dump(), "is not a parameter of the scripted mode");
    }
    if (s.frames < 1 || s.frames > 100000) throw SettingsError("", "frames", std::to_string(s.frames), "must be 1..100000");
    if (s.timeStep < 0) throw SettingsError("", "timestep", std::to_string(s.timeStep), "must be >= 0");
    if (s.width < 1 || s.width > 8192 || s.height < 1 || s.height > 8192)
        throw SettingsError("", "size", std::to_string(s.width) + "x" + std::to_string(s.height), "must be 1..8192 a side");
    return s;
}

RenderSettings scriptBase(const Script& sc) {
    Web& w = web();
    if (!w.state) throw Error("no file is open");
    RenderSettings s = w.state->frameSettings(*w.file, sc.width, sc.height);
    if (sc.skip) s.skip = *sc.skip;
    if (sc.ert) s.useErt = *sc.ert;
    if (sc.reuse) s.reuse = *sc.reuse;
    checkSettings(s);
    try {
        checkStereo(s, w.state->stereo());
    } catch (const SettingsError& e) {
        throw SettingsError("", "size", std::to_string(s.width) + "x" + std::to_string(s.height), e.reason());
    }
    return s;
}

}  // namespace

EMSCRIPTEN_KEEPALIVE const char* bc_script_steps(const char* json) {
    return guarded(
        [&] {
            const Script sc = parseScript(json);
            const RenderSettings s = scriptBase(sc);
            const int64_t steps = std::max<int64_t>(web().file->timesteps(), 1);
            std::vector<double> list;
            if (web().file->timesteps() > 0)
                for (int f = 0; f < sc.frames; ++f) {
                    const double t = static_cast<double>(sequenceTime(s.time, f, sc.timeStep, steps));
                    if (std::find(list.begin(), list.end(), t) == list.end()) list.push_back(t);
                }
            return hand(Json::arrayOf(list).dump());
        },
        "");
}

// The sequence `boldcast render --frames N --orbit D --time-step K` renders, each
// frame finished before it is timed.
EMSCRIPTEN_KEEPALIVE int bc_script(const char* json) {
    return guarded(
        [&] {
            needRenderer();
            Web& w = web();
            const Script sc = parseScript(json);
            RenderSettings s = scriptBase(sc);
            checkStartTime(s, *w.file);
            const int64_t steps = std::max<int64_t>(w.file->timesteps(), 1);
            const int64_t time0 = s.time;
            const double azimuth0 = s.camera.azimuthDeg;
            w.script = SequenceStats{};
            for (int f = 0; f < sc.frames; ++f) {
                s.time = sequenceTime(time0, f, sc.timeStep, steps);
                s.camera.azimuthDeg = sequenceAzimuth(azimuth0, f, sc.frames, sc.orbit);
                if (!stepReady(s.time)) throw Error(w.file->path() + ": time step " + std::to_string(s.time) + " is not loaded");
                w.script.add(drawFrame(s));
            }
            w.scriptW = s.width;
            w.scriptH = s.height;
            w.scriptSkip = s.skip;
            w.scriptErt = s.useErt;
            w.lastScriptFrame = s;
            return 0;
        },
        -1);
}

EMSCRIPTEN_KEEPALIVE const char* bc_script_stats(const char* extraJson) {
    return guarded(
        [&] {
            Web& w = web();
            Json extra = Json::parse(extraJson ? extraJson : "{}", "the page's extra statistics");
            if (!extra.isObject()) throw Error("the page's extra statistics must be a JSON object");
            // As `boldcast render` writes them.
            if (w.scriptW) extra.set("reuse", w.lastScriptFrame.reuse);
            if (w.state && w.state->stereo().on()) {
                extra.set("stereo", stereoLayoutName(w.state->stereo().layout));
                extra.set("eye_separation_mm", w.state->stereo().eyeSeparationMm);
            }
            return hand(statsJson(w.script, w.scriptW, w.scriptH, w.scriptSkip, w.scriptErt, extra).dump(2));
        },
        "");
}

// The last scripted frame as pixels (premultiplied RGBA, row 0 at the top): the CPU's
// are already there; the GL's are drawn again offscreen and read back.
EMSCRIPTEN_KEEPALIVE int bc_script_shot() {
    return guarded(
        [&] {
            Web& w = web();
            needRenderer();
            if (w.scriptW == 0) throw Error("no scripted sequence has run");
            if (w.glr) {
                emscripten_webgl_make_context_current(w.gl);
                const RenderSettings& s = w.lastScriptFrame;
                w.pixels.resize(static_cast<size_t>(s.width) * s.height * 4);
                renderStereo(*w.glr, s, w.state->stereo(), w.pixels.data());
                w.pixelsW = s.width;
                w.pixelsH = s.height;
            }
            return 0;
        },
        -1);
}

}  // extern "C"
