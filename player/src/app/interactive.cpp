// The interactive player: a GLFW window with the volume drawn by GlRenderer into
// an app-owned target at an adaptive resolution, composited over the background,
// and a Dear ImGui panel over it. Input arrives in GLFW callbacks, which only
// change the player's state; drawing happens once per loop iteration, and not at
// all while nothing changes.
#include <GL/gl.h>
#include <GL/glext.h>

#include "gl_window.h"

#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/gl_renderer.h"
#include "boldcast/image_io.h"
#include "boldcast/sequence.h"
#include "boldcast/view.h"
#include "compositor.h"
#include "player_modes.h"

namespace boldcast::app {

namespace {

using Clock = std::chrono::steady_clock;

constexpr double kStillSeconds = 0.3;  // this long without a change: one frame at full resolution
constexpr double kMinScale = 0.25;     // adaptive resolution: the lowest fraction of the framebuffer
constexpr double kScaleStep = 0.75;
constexpr double kDegreesPerPixel = 0.4;  // orbit speed of a drag
constexpr std::array<float, 3> kBackground{0.08f, 0.08f, 0.10f};

// Indexed by shared::kMode* and shared::kBlend*.
const char* const kModeNames[] = {"combined", "structural", "activity", "mip", "minip"};
const char* const kBlendNames[] = {"additive", "activity over anatomy"};
// What O cycles through (presetTf names).
const char* const kPresetNames[] = {"skin", "brain", "translucent", "seed"};

struct Shortcut {
    const char* keys;
    const char* what;
};
// The help overlay (H); docs/player.md lists the same.
const Shortcut kShortcuts[] = {
    {"Left drag", "orbit (azimuth, elevation)"},
    {"Right / middle drag", "pan"},
    {"Scroll, + / -", "zoom in / out"},
    {"Space", "play / pause"},
    {"Left / Right", "one time step back / forward"},
    {"Home / End", "first / last time step"},
    {"L", "loop on / off"},
    {"[ / ]", "playback slower / faster (x1.25)"},
    {"T", "playback at the run's real TR"},
    {"Up / Down", "activity thresholds higher / lower (x1.1)"},
    {"A / Shift+A", "activity opacity up / down (0.25)"},
    {"W / Shift+W", "structural window narrower / wider"},
    {", / .", "sample step finer / coarser (x1.25)"},
    {"M / Shift+M", "next / previous render mode"},
    {"C / Shift+C", "next / previous colour table"},
    {"O / Shift+O", "next / previous opacity preset"},
    {"B", "blend: additive / activity over anatomy"},
    {"K", "empty-space skipping on / off"},
    {"E", "early ray termination on / off"},
    {"X", "cut-away clip plane on / off"},
    {"P", "perspective / orthographic"},
    {"R", "reset the view"},
    {"S, F12", "screenshot (PNG in the current directory)"},
    {"Tab", "show / hide the panel"},
    {"H", "this help"},
    {"Q, Esc", "quit"},
};

double secondsBetween(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

bool modeAvailable(const BcvFile& file, int mode) {
    if (mode == shared::kModeActivity) return file.timesteps() > 0;
    if (mode == shared::kModeCombined) return true;
    return file.hasStructural();
}

// The `step`-th mode after `mode` (negative: before) that the file can show.
int cycledMode(const BcvFile& file, int mode, int step) {
    const int n = static_cast<int>(std::size(kModeNames));
    for (int i = 1; i <= n; ++i) {
        const int m = ((mode + step * i) % n + n) % n;
        if (modeAvailable(file, m)) return m;
    }
    return mode;
}

// What the sliders' ranges and the cut-away plane need from a file.
struct FileFacts {
    int64_t steps = 0;
    double trSeconds = 0.0;
    float valueLo = 0.0f, valueHi = 1.0f;  // the structural value range
    float posMax = 1.0f, negMax = 1.0f;    // the largest activity above / below 0 over all steps
    float floorThreshold = 0.0f;           // prep zeroed what lies below it
    Vec3 centre{};                         // of the volume box (world, mm): the camera's pivot
    double radius = 1.0;                   // of its bounding sphere
};

FileFacts factsOf(const BcvFile& file, const RenderSettings& resolved) {
    FileFacts f;
    f.steps = file.timesteps();
    f.trSeconds = file.trSeconds();
    const Json& meta = file.metadata();
    const Json* structural = meta.find("structural");
    const Json* range = structural ? structural->find("value_range") : nullptr;
    if (range && range->isArray() && range->size() == 2) {
        f.valueLo = static_cast<float>((*range)[0].asNumber());
        f.valueHi = static_cast<float>((*range)[1].asNumber());
    }
    f.valueLo = std::min(f.valueLo, static_cast<float>(resolved.windowLo));
    f.valueHi = std::max({f.valueHi, static_cast<float>(resolved.windowHi), f.valueLo + 1e-3f});
    float pos = 0.0f, neg = 0.0f;
    for (int64_t t = 0; t < f.steps; ++t) {
        pos = std::max(pos, file.stepInfo(t).maxValue);
        neg = std::max(neg, -file.stepInfo(t).minValue);
    }
    const Json* activity = meta.find("activity");
    const Json* floorValue = activity ? activity->find("floor_threshold") : nullptr;
    if (floorValue && floorValue->isNumber()) f.floorThreshold = static_cast<float>(floorValue->asNumber());
    // Room above the data, so a threshold can hide everything; never below the current one.
    f.posMax = std::max({pos, static_cast<float>(resolved.thresholdPos), f.floorThreshold, 1e-3f}) * 1.05f;
    f.negMax = std::max({neg, static_cast<float>(resolved.thresholdNeg), f.floorThreshold, 1e-3f}) * 1.05f;
    // The orbit's pivot and sphere, as the renderers place the camera (view.cpp).
    const Grid& g = file.brickSpace();
    const double nx = static_cast<double>(g.dims[0]), ny = static_cast<double>(g.dims[1]), nz = static_cast<double>(g.dims[2]);
    f.centre = transformPoint(g.indexToWorld, {(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0});
    f.radius = 0.0;
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner = transformPoint(g.indexToWorld, {c & 1 ? nx - 0.5 : -0.5, c & 2 ? ny - 0.5 : -0.5, c & 4 ? nz - 0.5 : -0.5});
        double d2 = 0.0;
        for (size_t a = 0; a < 3; ++a) d2 += (corner[a] - f.centre[a]) * (corner[a] - f.centre[a]);
        f.radius = std::max(f.radius, std::sqrt(d2));
    }
    return f;
}

int presetIndex(const OpacityTf& tf) {
    for (int i = 0; i < static_cast<int>(std::size(kPresetNames)); ++i) {
        const std::string name = kPresetNames[i];
        if (tf.description.rfind(name + " (", 0) == 0) return i;
    }
    return -1;
}

// boldcast-<date>-<n>.png in the current directory, n the first number not taken.
std::string nextScreenshotPath() {
    const std::time_t now = std::time(nullptr);
    std::tm local{};
    localtime_r(&now, &local);
    char date[16];
    std::strftime(date, sizeof date, "%Y-%m-%d", &local);
    for (int n = 1;; ++n) {
        const std::string path = std::string("boldcast-") + date + "-" + std::to_string(n) + ".png";
        if (!std::filesystem::exists(path)) return path;
    }
}

// Dear ImGui with its GLFW and OpenGL 3 backends, for the life of the object. It
// installs its GLFW callbacks over (and calling) those already set.
class ImGuiSession {
public:
    ImGuiSession(GLFWwindow* window, float uiScale) {
        IMGUI_CHECKVERSION();
        ImGui::CreateContext();
        ImGuiIO& io = ImGui::GetIO();
        io.IniFilename = nullptr;  // no imgui.ini left in the user's directory
        if (uiScale > 1.0f) {
            ImFontConfig font;
            font.SizePixels = 13.0f * uiScale;
            io.Fonts->AddFontDefault(&font);
            ImGui::GetStyle().ScaleAllSizes(uiScale);
        }
        ImGui::StyleColorsDark();
        ImGui_ImplGlfw_InitForOpenGL(window, true);
        ImGui_ImplOpenGL3_Init("#version 330 core");
    }
    ~ImGuiSession() {
        ImGui_ImplOpenGL3_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
    }
    ImGuiSession(const ImGuiSession&) = delete;
    ImGuiSession& operator=(const ImGuiSession&) = delete;
};

// Beyond the pixels the framebuffer already scales by (macOS), how much larger the
// panel must be for the screen's DPI (X11, Windows).
float uiScaleOf(GLFWwindow* window) {
    float xScale = 1.0f, yScale = 1.0f;
    glfwGetWindowContentScale(window, &xScale, &yScale);
    int ww = 0, wh = 0, fw = 0, fh = 0;
    glfwGetWindowSize(window, &ww, &wh);
    glfwGetFramebufferSize(window, &fw, &fh);
    const float pixelRatio = ww > 0 ? static_cast<float>(fw) / static_cast<float>(ww) : 1.0f;
    return std::clamp(xScale / std::max(pixelRatio, 1.0f), 1.0f, 4.0f);
}

class Player {
public:
    Player(const PlayerOptions& options, GLFWwindow* window) : options_(options), window_(window) {
        settings_ = options.scene;
        home_ = options.scene.camera;
        rate_ = options.playbackRate;
        if (!options.input.empty()) openFromCommandLine(options.input);
        updateTitle();
    }

    void run();

    // GLFW callbacks: they only change state. An exception may not unwind through
    // GLFW's C frames, so it is kept and rethrown from the loop.
    static void onKey(GLFWwindow* w, int key, int, int action, int mods) {
        guarded(w, [&](Player& p) {
            if (action != GLFW_RELEASE && !ImGui::GetIO().WantCaptureKeyboard) p.key(key, mods, action == GLFW_REPEAT);
        });
    }
    static void onMouseButton(GLFWwindow* w, int button, int action, int) {
        guarded(w, [&](Player& p) {
            if (action == GLFW_PRESS && p.dragButton_ < 0 && !ImGui::GetIO().WantCaptureMouse) {
                p.dragButton_ = button;
                glfwGetCursorPos(w, &p.lastX_, &p.lastY_);
            } else if (action == GLFW_RELEASE && button == p.dragButton_) {
                p.dragButton_ = -1;
            }
        });
    }
    static void onCursor(GLFWwindow* w, double x, double y) {
        guarded(w, [&](Player& p) { p.drag(x, y); });
    }
    static void onScroll(GLFWwindow* w, double, double dy) {
        guarded(w, [&](Player& p) {
            if (!ImGui::GetIO().WantCaptureMouse) p.zoomBy(std::pow(1.1, dy));
        });
    }
    static void onDrop(GLFWwindow* w, int count, const char** paths) {
        guarded(w, [&](Player& p) {
            if (count > 0) p.openDropped(paths[0]);
        });
    }

private:
    template <class F>
    static void guarded(GLFWwindow* w, F&& body) {
        auto* p = static_cast<Player*>(glfwGetWindowUserPointer(w));
        if (!p || p->pending_) return;
        try {
            body(*p);
        } catch (...) {
            p->pending_ = std::current_exception();
        }
    }

    struct Loaded {
        std::shared_ptr<const BcvFile> file;
        std::unique_ptr<GlRenderer> renderer;
    };
    Loaded load(const std::string& path) const;
    void adopt(Loaded loaded, const RenderSettings& resolved);
    void openFromCommandLine(const std::string& path);
    void openDropped(const std::string& path);
    void updateTitle();

    void changed() {
        dirty_ = true;
        lastChange_ = Clock::now();
    }
    void key(int key, int mods, bool repeat);
    void drag(double x, double y);
    void zoomBy(double factor);
    void setTime(int64_t t);
    void stepTime(int64_t delta);
    void togglePlay();
    void advancePlayback(double seconds);
    double realRate() const { return facts_.trSeconds > 0 ? 1.0 / facts_.trSeconds : 1.0; }
    double playbackRate() const { return rate_ > 0 ? rate_ : realRate(); }
    void setMode(int mode);
    void cycleLut(int step);
    void setPreset(int index);
    void scaleThresholds(double factor);
    void scaleWindow(double factor);
    void setCut(bool on);

    RenderSettings frameSettings(int width, int height) const;
    void drawScene(int fbWidth, int fbHeight);
    void screenshot();
    void panel();
    void helpOverlay();
    void messages();

    const PlayerOptions& options_;
    GLFWwindow* window_;
    Compositor compositor_;
    std::shared_ptr<const BcvFile> file_;
    std::unique_ptr<GlRenderer> renderer_;
    FileFacts facts_;
    RenderSettings settings_;  // resolved against file_ once one is open
    Camera home_;              // R returns here
    std::string message_;      // an error for the user, shown until dismissed
    std::string status_;       // the last screenshot's path
    std::exception_ptr pending_;

    bool playing_ = false, loop_ = true, showPanel_ = true, showHelp_ = false, quit_ = false;
    double timeF_ = 0.0;  // playback position in steps; settings_.time is its floor
    double rate_ = 0.0;   // steps per second; 0: the run's real TR
    bool cut_ = false;
    double cutDepth_ = 0.0;  // mm from the centre toward the viewer
    bool screenshotWanted_ = false;

    int dragButton_ = -1;
    double lastX_ = 0.0, lastY_ = 0.0;

    // Adaptive resolution.
    Clock::time_point lastChange_;
    bool dirty_ = true;
    double motionScale_ = 1.0;  // of the framebuffer, while the view moves; kept for the next motion
    double drawnScale_ = 0.0;   // of the frame on screen
    int framesAtScale_ = 0;     // consecutive frames drawn moving at motionScale_
    int lastFbWidth_ = 0, lastFbHeight_ = 0;
    double gpuMs_ = 0.0, cpuMs_ = 0.0;
};

Player::Loaded Player::load(const std::string& path) const {
    Loaded l;
    l.file = BcvFile::open(path);
    GlOptions glOptions;
    glOptions.activityBudgetMB = options_.activityBudgetMB;
    l.renderer = std::make_unique<GlRenderer>(l.file, glOptions);
    return l;
}

void Player::adopt(Loaded loaded, const RenderSettings& resolved) {
    renderer_ = std::move(loaded.renderer);
    file_ = std::move(loaded.file);
    settings_ = resolved;
    facts_ = factsOf(*file_, settings_);
    timeF_ = static_cast<double>(settings_.time);
    playing_ = false;
    if (cut_ && cutDepth_ > facts_.radius) cutDepth_ = 0.0;
    updateTitle();
    changed();
}

// A file that cannot be opened (or uploaded) is reported in the window, which then
// waits for a dropped one; a flag that does not fit the file is an error.
void Player::openFromCommandLine(const std::string& path) {
    Loaded l;
    try {
        l = load(path);
    } catch (const Error& e) {
        message_ = e.what();
        std::fprintf(stderr, "boldcast-player: %s\n", e.what());
        return;
    }
    checkStartTime(settings_, *l.file);
    const RenderSettings resolved = l.renderer->resolved(settings_);
    adopt(std::move(l), resolved);
}

// A dropped file replaces the current one with the current scene (its window and
// thresholds the new file's defaults); on any error the old one stays.
void Player::openDropped(const std::string& path) {
    try {
        Loaded l = load(path);
        RenderSettings s = settings_;
        s.windowLo = s.windowHi = 0.0;
        s.thresholdPos = s.thresholdNeg = -1.0;
        s.time = 0;
        if (!modeAvailable(*l.file, s.mode)) s.mode = shared::kModeCombined;
        const RenderSettings resolved = l.renderer->resolved(s);
        adopt(std::move(l), resolved);
        message_.clear();
    } catch (const Error& e) {
        message_ = e.what();
        std::fprintf(stderr, "boldcast-player: %s\n", e.what());
    }
}

void Player::updateTitle() {
    const std::string name = file_ ? std::filesystem::path(file_->path()).filename().string() : "drop a .bcv file here";
    glfwSetWindowTitle(window_, ("boldcast-player - " + name).c_str());
}

void Player::zoomBy(double factor) {
    settings_.camera.zoom = std::clamp(settings_.camera.zoom * factor, 0.05, 50.0);
    changed();
}

void Player::drag(double x, double y) {
    if (dragButton_ < 0) return;
    const double dx = x - lastX_, dy = y - lastY_;
    lastX_ = x;
    lastY_ = y;
    if (dx == 0 && dy == 0) return;
    Camera& c = settings_.camera;
    if (dragButton_ == GLFW_MOUSE_BUTTON_LEFT) {
        // The surface under the cursor follows it: dragging right brings the subject's right into view.
        c.azimuthDeg = std::remainder(c.azimuthDeg + dx * kDegreesPerPixel, 360.0);
        c.elevationDeg = std::clamp(c.elevationDeg + dy * kDegreesPerPixel, -89.9, 89.9);
    } else {
        // Pan is in half view heights; the image spans two of them over the window's height.
        int ww = 0, wh = 0;
        glfwGetWindowSize(window_, &ww, &wh);
        const double perPixel = 2.0 / std::max(wh, 1);
        c.panX -= dx * perPixel;
        c.panY += dy * perPixel;
    }
    changed();
}

void Player::setTime(int64_t t) {
    if (facts_.steps < 1) return;
    t = std::clamp<int64_t>(t, 0, facts_.steps - 1);
    timeF_ = static_cast<double>(t);
    if (t != settings_.time) {
        settings_.time = t;
        changed();
    }
}

void Player::stepTime(int64_t delta) {
    playing_ = false;
    if (facts_.steps < 1) return;
    int64_t t = settings_.time + delta;
    if (loop_) t = ((t % facts_.steps) + facts_.steps) % facts_.steps;
    setTime(t);
}

void Player::togglePlay() {
    if (!file_ || facts_.steps < 2) return;
    playing_ = !playing_;
    // At the end without looping, playing starts again from the first step.
    if (playing_ && !loop_ && settings_.time >= facts_.steps - 1) setTime(0);
    changed();
}

// The time advances by wall clock; it wraps when looping, else stops at the last step.
void Player::advancePlayback(double seconds) {
    if (facts_.steps < 2) {
        playing_ = false;
        return;
    }
    const double steps = static_cast<double>(facts_.steps);
    timeF_ += seconds * playbackRate();
    if (timeF_ >= steps) {
        if (loop_) {
            timeF_ = std::fmod(timeF_, steps);
        } else {
            timeF_ = steps - 1;
            playing_ = false;
        }
    }
    const auto t = static_cast<int64_t>(std::floor(timeF_));
    if (t != settings_.time) {
        settings_.time = t;
        changed();
    }
}

void Player::setMode(int mode) {
    if (!file_ || !modeAvailable(*file_, mode)) return;
    settings_.mode = mode;
    changed();
}

void Player::cycleLut(int step) {
    const std::vector<std::string> names = builtinLutNames();
    const int n = static_cast<int>(names.size());
    const auto at = std::find(names.begin(), names.end(), settings_.lut.name);
    // A table from a file is not among the built-in ones: cycling starts at the first.
    const int current = at == names.end() ? (step > 0 ? -1 : 0) : static_cast<int>(at - names.begin());
    settings_.lut = builtinLut(names[static_cast<size_t>(((current + step) % n + n) % n)]);
    changed();
}

void Player::setPreset(int index) {
    settings_.tf = presetTf(kPresetNames[index]);
    changed();
}

void Player::scaleThresholds(double factor) {
    const double lowest = std::max<double>(facts_.floorThreshold, 1e-3);
    settings_.thresholdPos = std::clamp(settings_.thresholdPos * factor, lowest, static_cast<double>(facts_.posMax));
    settings_.thresholdNeg = std::clamp(settings_.thresholdNeg * factor, lowest, static_cast<double>(facts_.negMax));
    changed();
}

void Player::scaleWindow(double factor) {
    const double centre = (settings_.windowLo + settings_.windowHi) / 2.0;
    const double half = std::max((settings_.windowHi - settings_.windowLo) / 2.0 * factor, 1e-3 * (facts_.valueHi - facts_.valueLo));
    settings_.windowLo = centre - half;
    settings_.windowHi = centre + half;
    changed();
}

void Player::setCut(bool on) {
    // The cut-away plane is one more clip plane; the shaders hold kMaxClipPlanes.
    if (on && settings_.clips.size() >= static_cast<size_t>(kMaxClipPlanes)) {
        message_ = "the cut-away plane needs a free clip plane, and --clip gave all " + std::to_string(kMaxClipPlanes);
        return;
    }
    cut_ = on;
    changed();
}

void Player::key(int key, int mods, bool repeat) {
    const bool shift = (mods & GLFW_MOD_SHIFT) != 0;
    // Keys that step a value repeat while held; toggles do not.
    switch (key) {
        case GLFW_KEY_LEFT: stepTime(-1); return;
        case GLFW_KEY_RIGHT: stepTime(1); return;
        case GLFW_KEY_UP: scaleThresholds(1.1); return;
        case GLFW_KEY_DOWN: scaleThresholds(1 / 1.1); return;
        case GLFW_KEY_LEFT_BRACKET: rate_ = std::max(playbackRate() / 1.25, 0.05); return;
        case GLFW_KEY_RIGHT_BRACKET: rate_ = std::min(playbackRate() * 1.25, 1000.0); return;
        case GLFW_KEY_A:
            settings_.activityOpacity = std::clamp(settings_.activityOpacity + (shift ? -0.25 : 0.25), 0.0, 4.0);
            changed();
            return;
        case GLFW_KEY_W: scaleWindow(shift ? 1 / 0.9 : 0.9); return;
        case GLFW_KEY_COMMA: settings_.step = std::max(settings_.step / 1.25, 0.05); changed(); return;
        case GLFW_KEY_PERIOD: settings_.step = std::min(settings_.step * 1.25, 8.0); changed(); return;
        case GLFW_KEY_EQUAL:
        case GLFW_KEY_KP_ADD: zoomBy(1.1); return;
        case GLFW_KEY_MINUS:
        case GLFW_KEY_KP_SUBTRACT: zoomBy(1 / 1.1); return;
        default: break;
    }
    if (repeat) return;
    switch (key) {
        case GLFW_KEY_SPACE: togglePlay(); break;
        case GLFW_KEY_HOME: playing_ = false; setTime(0); break;
        case GLFW_KEY_END: playing_ = false; setTime(facts_.steps - 1); break;
        case GLFW_KEY_L: loop_ = !loop_; break;
        case GLFW_KEY_T: rate_ = 0.0; break;
        case GLFW_KEY_M: if (file_) setMode(cycledMode(*file_, settings_.mode, shift ? -1 : 1)); break;
        case GLFW_KEY_C: cycleLut(shift ? -1 : 1); break;
        case GLFW_KEY_O: {
            const int n = static_cast<int>(std::size(kPresetNames)), at = presetIndex(settings_.tf);
            setPreset(at < 0 ? (shift ? n - 1 : 0) : ((at + (shift ? -1 : 1)) % n + n) % n);
            break;
        }
        case GLFW_KEY_B:
            settings_.blend = settings_.blend == shared::kBlendAdditive ? shared::kBlendActivityOverAnatomy : shared::kBlendAdditive;
            changed();
            break;
        case GLFW_KEY_K: settings_.skip = !settings_.skip; changed(); break;
        case GLFW_KEY_E: settings_.useErt = !settings_.useErt; changed(); break;
        case GLFW_KEY_X: setCut(!cut_); break;
        case GLFW_KEY_P: settings_.camera.perspective = !settings_.camera.perspective; changed(); break;
        case GLFW_KEY_R: settings_.camera = home_; changed(); break;
        case GLFW_KEY_S:
        case GLFW_KEY_F12: screenshotWanted_ = true; break;
        case GLFW_KEY_TAB: showPanel_ = !showPanel_; break;
        case GLFW_KEY_H: showHelp_ = !showHelp_; break;
        case GLFW_KEY_Q:
        case GLFW_KEY_ESCAPE: quit_ = true; break;
        default: break;
    }
}

RenderSettings Player::frameSettings(int width, int height) const {
    RenderSettings s = settings_;
    s.width = width;
    s.height = height;
    if (cut_ && file_) {
        // Through the centre (moved cutDepth_ toward the viewer), facing the viewer; the
        // far side is kept, so the cut turns with the camera and always shows the inside.
        const ViewRays rays = viewRays(*file_, s);
        const Vec3 eye = transformPoint(file_->brickSpace().indexToWorld, {rays.eye[0], rays.eye[1], rays.eye[2]});
        const Vec3& c = facts_.centre;
        Vec3 n{eye[0] - c[0], eye[1] - c[1], eye[2] - c[2]};
        const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (double& x : n) x /= length;
        s.clips.push_back({n, n[0] * c[0] + n[1] * c[1] + n[2] * c[2] + cutDepth_});
    }
    return s;
}

void Player::drawScene(int fbWidth, int fbHeight) {
    if (fbWidth != lastFbWidth_ || fbHeight != lastFbHeight_) {
        lastFbWidth_ = fbWidth;
        lastFbHeight_ = fbHeight;
        changed();
    }
    const bool moving = playing_ || dragButton_ >= 0 || secondsBetween(lastChange_, Clock::now()) < kStillSeconds;
    // The GPU time arrives two draws late: the motion's scale is judged only on the
    // third consecutive frame drawn at it.
    if (moving && dirty_ && framesAtScale_ >= 3) {
        if (gpuMs_ > options_.frameBudgetMs && motionScale_ > kMinScale) {
            motionScale_ = std::max(kMinScale, motionScale_ * kScaleStep);
            framesAtScale_ = 0;
        } else if (motionScale_ < 1.0 && gpuMs_ / (kScaleStep * kScaleStep) < 0.8 * options_.frameBudgetMs) {
            motionScale_ = std::min(1.0, motionScale_ / kScaleStep);
            framesAtScale_ = 0;
        }
    }
    if (!moving && drawnScale_ < 1.0) dirty_ = true;  // still: once at full resolution
    if (!dirty_) return;
    const double scale = moving ? motionScale_ : 1.0;
    const int w = std::clamp(static_cast<int>(std::lround(fbWidth * scale)), 1, 16384);
    const int h = std::clamp(static_cast<int>(std::lround(fbHeight * scale)), 1, 16384);
    compositor_.resize(w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, compositor_.framebuffer());
    glViewport(0, 0, w, h);
    glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    RenderStats stats;
    renderer_->draw(frameSettings(w, h), compositor_.framebuffer(), &stats);
    if (stats.milliseconds > 0) gpuMs_ = stats.milliseconds;  // 0: no timing has arrived yet
    drawnScale_ = scale;
    framesAtScale_ = moving ? framesAtScale_ + 1 : 0;
    dirty_ = false;
}

// The current view at the window's full framebuffer size, as `boldcast render`
// writes an image: premultiplied colour over a transparent background.
void Player::screenshot() {
    if (!renderer_) {
        status_ = "no volume to capture";
        return;
    }
    int w = 0, h = 0;
    glfwGetFramebufferSize(window_, &w, &h);
    if (w < 1 || h < 1) return;
    w = std::min(w, 16384);
    h = std::min(h, 16384);
    std::vector<uint8_t> rgba(static_cast<size_t>(w) * h * 4);
    renderer_->render(frameSettings(w, h), rgba.data());
    const std::string path = nextScreenshotPath();
    try {
        writeImage(path, rgba, {}, w, h);
    } catch (const IoError& e) {
        message_ = e.what();
        return;
    }
    std::printf("%s\n", path.c_str());
    std::fflush(stdout);
    status_ = "saved " + path;
}

void Player::panel() {
    if (!showPanel_) return;
    ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(ImGui::GetFontSize() * 25.0f, 0), ImGuiCond_FirstUseEver);
    // Never taller than the window: the panel scrolls instead.
    ImGui::SetNextWindowSizeConstraints(ImVec2(0, 0), ImVec2(FLT_MAX, std::max(ImGui::GetMainViewport()->WorkSize.y - 20.0f, 100.0f)));
    if (!ImGui::Begin("boldcast-player (Tab hides, H: help)", &showPanel_)) {
        ImGui::End();
        return;
    }
    if (!renderer_) {
        ImGui::TextWrapped("No volume: drop a .bcv file on the window.");
        ImGui::End();
        return;
    }
    ImGui::PushItemWidth(ImGui::GetFontSize() * 14.0f);
    // Frames are drawn only while something changes, so a rate means something only then.
    if (playing_ || dragButton_ >= 0 || secondsBetween(lastChange_, Clock::now()) < kStillSeconds)
        ImGui::Text("%.0f fps | CPU %.2f ms | GPU %.2f ms", static_cast<double>(ImGui::GetIO().Framerate), cpuMs_, gpuMs_);
    else
        ImGui::Text("still | CPU %.2f ms | GPU %.2f ms", cpuMs_, gpuMs_);
    ImGui::Text("resolution %.0f%% (%dx%d of %dx%d)", drawnScale_ * 100, compositor_.width(), compositor_.height(), lastFbWidth_,
                lastFbHeight_);
    ImGui::TextWrapped("%s", file_->path().c_str());
    ImGui::TextWrapped("%s | activity %s, %llu step uploads", renderer_->rendererName().c_str(),
                       renderer_->activityResident() ? "resident" : "streaming",
                       static_cast<unsigned long long>(renderer_->counters().activityUploads));

    const auto lutCombo = [&](const char* label, ColourLut& lut) {
        if (!ImGui::BeginCombo(label, lut.name.c_str())) return;
        for (const std::string& name : builtinLutNames())
            if (ImGui::Selectable(name.c_str(), name == lut.name)) {
                lut = builtinLut(name);
                changed();
            }
        ImGui::EndCombo();
    };

    if (facts_.steps > 0 && ImGui::CollapsingHeader("Time", ImGuiTreeNodeFlags_DefaultOpen)) {
        int t = static_cast<int>(settings_.time);
        if (ImGui::SliderInt("time step", &t, 0, static_cast<int>(facts_.steps - 1))) setTime(t);
        if (ImGui::Button(playing_ ? "pause (Space)" : "play (Space)")) togglePlay();
        ImGui::SameLine();
        ImGui::Checkbox("loop (L)", &loop_);
        float rate = static_cast<float>(playbackRate());
        if (ImGui::SliderFloat("steps / s", &rate, 0.05f, 100.0f, "%.2f", ImGuiSliderFlags_Logarithmic)) rate_ = rate;
        ImGui::SameLine();
        if (ImGui::Button("TR (T)")) rate_ = 0.0;
        ImGui::Text("TR %.3g s%s", facts_.trSeconds, rate_ > 0 ? "" : " (playing at the real TR)");
    }

    if (ImGui::CollapsingHeader("Scene", ImGuiTreeNodeFlags_DefaultOpen)) {
        if (ImGui::BeginCombo("mode (M)", kModeNames[settings_.mode])) {
            for (int m = 0; m < static_cast<int>(std::size(kModeNames)); ++m)
                if (modeAvailable(*file_, m) && ImGui::Selectable(kModeNames[m], m == settings_.mode)) setMode(m);
            ImGui::EndCombo();
        }
        if (ImGui::BeginCombo("blend (B)", kBlendNames[settings_.blend])) {
            for (int b = 0; b < static_cast<int>(std::size(kBlendNames)); ++b)
                if (ImGui::Selectable(kBlendNames[b], b == settings_.blend)) {
                    settings_.blend = b;
                    changed();
                }
            ImGui::EndCombo();
        }
        const int preset = presetIndex(settings_.tf);
        if (ImGui::BeginCombo("opacity (O)", preset >= 0 ? kPresetNames[preset] : settings_.tf.description.c_str())) {
            for (int i = 0; i < static_cast<int>(std::size(kPresetNames)); ++i)
                if (ImGui::Selectable(kPresetNames[i], i == preset)) setPreset(i);
            ImGui::EndCombo();
        }
        lutCombo("colours (C)", settings_.lut);
        if (file_->hasStructural()) {
            float lo = static_cast<float>(settings_.windowLo), hi = static_cast<float>(settings_.windowHi);
            const float span = facts_.valueHi - facts_.valueLo;
            if (ImGui::DragFloatRange2("window (W)", &lo, &hi, span / 500.0f, facts_.valueLo, facts_.valueHi, "lo %.4g", "hi %.4g")) {
                // The renderers need LO < HI.
                settings_.windowLo = lo;
                settings_.windowHi = std::max(static_cast<double>(hi), lo + 1e-3 * static_cast<double>(span));
                changed();
            }
        }
        float step = static_cast<float>(settings_.step);
        if (ImGui::SliderFloat("step (, .)", &step, 0.05f, 8.0f, "%.3f voxels", ImGuiSliderFlags_Logarithmic)) {
            settings_.step = step;
            changed();
        }
        if (ImGui::Checkbox("skipping (K)", &settings_.skip)) changed();
        ImGui::SameLine();
        if (ImGui::Checkbox("early termination (E)", &settings_.useErt)) changed();
    }

    if (facts_.steps > 0 && ImGui::CollapsingHeader("Activity", ImGuiTreeNodeFlags_DefaultOpen)) {
        const float lowest = std::max(facts_.floorThreshold, 1e-3f);
        float pos = static_cast<float>(settings_.thresholdPos), neg = static_cast<float>(settings_.thresholdNeg);
        if (ImGui::SliderFloat("pos. threshold", &pos, lowest, facts_.posMax, "%.3f", ImGuiSliderFlags_Logarithmic)) {
            settings_.thresholdPos = std::max(pos, lowest);
            changed();
        }
        if (ImGui::SliderFloat("neg. threshold", &neg, lowest, facts_.negMax, "%.3f", ImGuiSliderFlags_Logarithmic)) {
            settings_.thresholdNeg = std::max(neg, lowest);
            changed();
        }
        float gain = static_cast<float>(settings_.activityOpacity);
        if (ImGui::SliderFloat("opacity gain (A)", &gain, 0.0f, 4.0f, "%.2f")) {
            settings_.activityOpacity = gain;
            changed();
        }
        lutCombo("pos. colours", settings_.posLut);
        lutCombo("neg. colours", settings_.negLut);
    }

    if (ImGui::CollapsingHeader("View")) {
        Camera& c = settings_.camera;
        float az = static_cast<float>(c.azimuthDeg), el = static_cast<float>(c.elevationDeg), zoom = static_cast<float>(c.zoom);
        if (ImGui::SliderFloat("azimuth", &az, -180.0f, 180.0f, "%.1f deg")) {
            c.azimuthDeg = az;
            changed();
        }
        if (ImGui::SliderFloat("elevation", &el, -89.9f, 89.9f, "%.1f deg")) {
            c.elevationDeg = el;
            changed();
        }
        if (ImGui::SliderFloat("zoom", &zoom, 0.05f, 50.0f, "%.2f", ImGuiSliderFlags_Logarithmic)) {
            c.zoom = zoom;
            changed();
        }
        bool ortho = !c.perspective;
        if (ImGui::Checkbox("orthographic (P)", &ortho)) {
            c.perspective = !ortho;
            changed();
        }
        ImGui::SameLine();
        if (ImGui::Button("reset view (R)")) {
            c = home_;
            changed();
        }
        bool cut = cut_;
        if (ImGui::Checkbox("cut-away (X)", &cut)) setCut(cut);
        if (cut_) {
            float depth = static_cast<float>(cutDepth_);
            const float r = static_cast<float>(facts_.radius);
            if (ImGui::SliderFloat("cut depth", &depth, -r, r, "%.1f mm")) {
                cutDepth_ = depth;
                changed();
            }
        }
    }
    if (ImGui::Button("screenshot (S)")) screenshotWanted_ = true;
    if (!status_.empty()) {
        ImGui::SameLine();
        ImGui::TextUnformatted(status_.c_str());
    }
    ImGui::PopItemWidth();
    ImGui::End();
}

void Player::helpOverlay() {
    if (!showHelp_) return;
    const ImGuiViewport* view = ImGui::GetMainViewport();
    ImGui::SetNextWindowPos(ImVec2(view->WorkPos.x + view->WorkSize.x * 0.5f, view->WorkPos.y + view->WorkSize.y * 0.5f),
                            ImGuiCond_Always, ImVec2(0.5f, 0.5f));
    ImGui::SetNextWindowBgAlpha(0.85f);
    if (ImGui::Begin("Keys and mouse (H closes)", &showHelp_, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove)) {
        if (ImGui::BeginTable("shortcuts", 2)) {
            for (const Shortcut& s : kShortcuts) {
                ImGui::TableNextRow();
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(s.keys);
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(s.what);
            }
            ImGui::EndTable();
        }
        ImGui::TextUnformatted("Drop a .bcv file on the window to open it.");
    }
    ImGui::End();
}

void Player::messages() {
    const ImGuiViewport* view = ImGui::GetMainViewport();
    if (!renderer_) {
        ImGui::SetNextWindowPos(ImVec2(view->WorkPos.x + view->WorkSize.x * 0.5f, view->WorkPos.y + view->WorkSize.y * 0.5f),
                                ImGuiCond_Always, ImVec2(0.5f, 0.5f));
        ImGui::Begin("##drop", nullptr,
                     ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove |
                         ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoFocusOnAppearing);
        ImGui::TextUnformatted("Drop a .bcv file on this window (H: help)");
        ImGui::End();
    }
    if (message_.empty()) return;
    ImGui::SetNextWindowPos(ImVec2(view->WorkPos.x + view->WorkSize.x * 0.5f, view->WorkPos.y + view->WorkSize.y - 20.0f),
                            ImGuiCond_Always, ImVec2(0.5f, 1.0f));
    ImGui::SetNextWindowSizeConstraints(ImVec2(0, 0), ImVec2(view->WorkSize.x * 0.9f, view->WorkSize.y * 0.5f));
    bool open = true;
    if (ImGui::Begin("Error", &open, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove)) {
        ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.55f, 0.5f, 1.0f));
        ImGui::PushTextWrapPos(view->WorkSize.x * 0.85f);
        ImGui::TextUnformatted(message_.c_str());
        ImGui::PopTextWrapPos();
        ImGui::PopStyleColor();
        if (ImGui::Button("dismiss")) open = false;
    }
    ImGui::End();
    if (!open) message_.clear();
}

void Player::run() {
    auto last = Clock::now();
    while (!glfwWindowShouldClose(window_) && !quit_) {
        // Idle (nothing moving, the full-resolution frame shown): sleep until an event.
        const bool idle = !playing_ && !dirty_ && drawnScale_ >= 1.0 && dragButton_ < 0 &&
                          secondsBetween(lastChange_, Clock::now()) >= kStillSeconds;
        if (idle) glfwWaitEventsTimeout(0.25);
        else glfwPollEvents();
        if (pending_) std::rethrow_exception(pending_);
        const auto frameStart = Clock::now();
        const double seconds = secondsBetween(last, frameStart);
        last = frameStart;
        int fbWidth = 0, fbHeight = 0;
        glfwGetFramebufferSize(window_, &fbWidth, &fbHeight);
        if (fbWidth < 1 || fbHeight < 1) {  // minimised
            glfwWaitEventsTimeout(0.25);
            continue;
        }
        // A stall (a dragged window, a slow disk) skips at most a second of playback.
        if (playing_) advancePlayback(std::min(seconds, 1.0));

        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        panel();
        helpOverlay();
        messages();
        ImGui::Render();

        if (renderer_) drawScene(fbWidth, fbHeight);
        if (screenshotWanted_) {
            screenshotWanted_ = false;
            screenshot();
        }
        compositor_.present(fbWidth, fbHeight, kBackground, renderer_ != nullptr);
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
        cpuMs_ = secondsBetween(frameStart, Clock::now()) * 1000.0;
        glfwSwapBuffers(window_);
        if (playing_ && renderer_) renderer_->prefetch(settings_.time);
    }
}

}  // namespace

int runInteractive(const PlayerOptions& options) {
    GlfwSession glfw;
    GlWindow window(options.scene.width, options.scene.height, "boldcast-player", true);
    GLFWwindow* w = window.get();
    glfwSwapInterval(1);
    // Ours first: ImGui's backend chains to the callbacks set before it starts.
    glfwSetKeyCallback(w, Player::onKey);
    glfwSetMouseButtonCallback(w, Player::onMouseButton);
    glfwSetCursorPosCallback(w, Player::onCursor);
    glfwSetScrollCallback(w, Player::onScroll);
    glfwSetDropCallback(w, Player::onDrop);
    ImGuiSession imgui(w, uiScaleOf(w));
    Player player(options, w);
    glfwSetWindowUserPointer(w, &player);
    player.run();
    glfwSetWindowUserPointer(w, nullptr);
    return 0;
}

}  // namespace boldcast::app
