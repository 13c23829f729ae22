// The interactive player: a GLFW window with the volume drawn by GlRenderer into
// an app-owned target at an adaptive resolution (a stereo pair through GlStereo),
// composited over the background, and a Dear ImGui panel in a column beside it.
// Input arrives in GLFW callbacks, which translate it into calls on PlayerState
// (player_state.h: playback, camera, scene edits, adaptive resolution) through the
// binding table (key_bindings.h); drawing happens once per loop iteration, and not at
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
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "annotation_overlay.h"
#include "boldcast/annotation_image.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/gl_renderer.h"
#include "boldcast/gl_stereo.h"
#include "boldcast/image_io.h"
#include "boldcast/sequence.h"
#include "boldcast/stereo.h"
#include "boldcast/view.h"
#include "compositor.h"
#include "first_view.h"
#include "key_bindings.h"
#include "player_modes.h"
#include "player_state.h"

namespace boldcast::app {

namespace {

using Clock = std::chrono::steady_clock;

constexpr std::array<float, 3> kBackground{0.08f, 0.08f, 0.10f};

double secondsBetween(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The binding table's key for a GLFW key (by what it types: = and keypad + are both
// Plus), or none for a key the player does not bind.
std::optional<Key> keyOf(int glfwKey) {
    switch (glfwKey) {
        case GLFW_KEY_SPACE: return Key::Space;
        case GLFW_KEY_LEFT: return Key::Left;
        case GLFW_KEY_RIGHT: return Key::Right;
        case GLFW_KEY_UP: return Key::Up;
        case GLFW_KEY_DOWN: return Key::Down;
        case GLFW_KEY_HOME: return Key::Home;
        case GLFW_KEY_END: return Key::End;
        case GLFW_KEY_TAB: return Key::Tab;
        case GLFW_KEY_ESCAPE: return Key::Escape;
        case GLFW_KEY_F12: return Key::F12;
        case GLFW_KEY_LEFT_BRACKET: return Key::LeftBracket;
        case GLFW_KEY_RIGHT_BRACKET: return Key::RightBracket;
        case GLFW_KEY_COMMA: return Key::Comma;
        case GLFW_KEY_PERIOD: return Key::Period;
        case GLFW_KEY_EQUAL:
        case GLFW_KEY_KP_ADD: return Key::Plus;
        case GLFW_KEY_MINUS:
        case GLFW_KEY_KP_SUBTRACT: return Key::Minus;
        case GLFW_KEY_A: return Key::A;
        case GLFW_KEY_B: return Key::B;
        case GLFW_KEY_C: return Key::C;
        case GLFW_KEY_E: return Key::E;
        case GLFW_KEY_H: return Key::H;
        case GLFW_KEY_K: return Key::K;
        case GLFW_KEY_L: return Key::L;
        case GLFW_KEY_M: return Key::M;
        case GLFW_KEY_O: return Key::O;
        case GLFW_KEY_P: return Key::P;
        case GLFW_KEY_Q: return Key::Q;
        case GLFW_KEY_R: return Key::R;
        case GLFW_KEY_S: return Key::S;
        case GLFW_KEY_T: return Key::T;
        case GLFW_KEY_V: return Key::V;
        case GLFW_KEY_U: return Key::U;
        case GLFW_KEY_W: return Key::W;
        case GLFW_KEY_X: return Key::X;
        case GLFW_KEY_I: return Key::I;
        default: return std::nullopt;
    }
}

std::optional<PointerButton> buttonOf(int glfwButton) {
    switch (glfwButton) {
        case GLFW_MOUSE_BUTTON_LEFT: return PointerButton::Left;
        case GLFW_MOUSE_BUTTON_RIGHT: return PointerButton::Right;
        case GLFW_MOUSE_BUTTON_MIDDLE: return PointerButton::Middle;
        default: return std::nullopt;
    }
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
    Player(const PlayerOptions& options, GLFWwindow* window)
        : options_(options), window_(window), state_(options.scene, options.playbackRate, options.frameBudgetMs) {
        state_.setStereoLayout(options.stereo.layout, now());
        state_.setEyeSeparation(options.stereo.eyeSeparationMm, now());
        if (!options.input.empty()) openFromCommandLine(options.input);
        updateTitle();
    }

    void run();

    // GLFW callbacks: they only change state. An exception may not unwind through
    // GLFW's C frames, so it is kept and rethrown from the loop.
    static void onKey(GLFWwindow* w, int key, int, int action, int mods) {
        guarded(w, [&](Player& p) {
            if (action == GLFW_RELEASE || ImGui::GetIO().WantCaptureKeyboard) return;
            if (const std::optional<Key> k = keyOf(key))
                p.state_.key(*k, (mods & GLFW_MOD_SHIFT) != 0, action == GLFW_REPEAT, p.now());
        });
    }
    static void onMouseButton(GLFWwindow* w, int button, int action, int) {
        guarded(w, [&](Player& p) {
            const std::optional<PointerButton> b = buttonOf(button);
            if (!b) return;
            if (action == GLFW_PRESS && !ImGui::GetIO().WantCaptureMouse) {  // PlayerState ignores a press mid-drag
                double x = 0.0, y = 0.0;
                glfwGetCursorPos(w, &x, &y);
                p.state_.press(*b, x, y);
            } else if (action == GLFW_RELEASE) {
                p.state_.release(*b);
            }
        });
    }
    static void onCursor(GLFWwindow* w, double x, double y) {
        guarded(w, [&](Player& p) {
            if (!p.state_.dragging()) return;
            int ww = 0, wh = 0;
            glfwGetWindowSize(w, &ww, &wh);
            p.state_.moveTo(x, y, wh, p.now());
        });
    }
    static void onScroll(GLFWwindow* w, double, double dy) {
        guarded(w, [&](Player& p) {
            if (!ImGui::GetIO().WantCaptureMouse) p.state_.scroll(dy, p.now());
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

    // Seconds on the steady clock: the time PlayerState is told.
    double now() const { return secondsBetween(start_, Clock::now()); }

    struct Loaded {
        std::shared_ptr<const BcvFile> file;
        std::unique_ptr<GlRenderer> renderer;
    };
    Loaded load(const std::string& path) const;
    void adopt(Loaded loaded, const RenderSettings& resolved);
    void openFromCommandLine(const std::string& path);
    void openDropped(const std::string& path);
    void updateTitle();

    void drawScene(int width, int height);
    void screenshot(int width, int height);

    // The panel, a section per header.
    void panel();
    void readout();
    void timeSection();
    void sceneSection();
    void activitySection();
    void viewSection();
    void lutCombo(const char* label, ColourLut& lut);
    void helpOverlay();
    void messages();
    void annotations(int fbWidth, int fbHeight);

    const PlayerOptions& options_;
    GLFWwindow* window_;
    const Clock::time_point start_ = Clock::now();
    PlayerState state_;
    Compositor compositor_;
    GlStereo stereo_;
    int panelWidth_ = 0;  // the panel's column, screen units (0: hidden)
    std::shared_ptr<const BcvFile> file_;
    std::unique_ptr<GlRenderer> renderer_;
    std::string status_;  // the last screenshot's path
    std::exception_ptr pending_;
    double cpuMs_ = 0.0;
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
    state_.adopt(factsOf(*file_, resolved), resolved, now());
    updateTitle();
}

// A file that cannot be opened (or uploaded) is reported in the window, which then
// waits for a dropped one; a flag that does not fit the file is an error.
void Player::openFromCommandLine(const std::string& path) {
    Loaded l;
    try {
        l = load(path);
    } catch (const Error& e) {
        state_.setMessage(e.what());
        std::fprintf(stderr, "boldcast-player: %s\n", e.what());
        return;
    }
    checkStartTime(state_.settings(), *l.file);
    if (!options_.firstView) {
        const RenderSettings resolved = l.renderer->resolved(state_.settings());
        adopt(std::move(l), resolved);
        return;
    }
    const FirstView view = firstView(*l.file, state_.settings());
    const RenderSettings resolved = l.renderer->resolved(view.scene);
    adopt(std::move(l), resolved);
    state_.setHome(resolved.camera);
    state_.setCut(view.cut, now());
    state_.setCutDepth(view.cutDepthMm, now());
}

// A dropped file replaces the current one with the current scene (its window and
// thresholds the new file's defaults); on any error the old one stays.
void Player::openDropped(const std::string& path) {
    try {
        Loaded l = load(path);
        const RenderSettings resolved = l.renderer->resolved(state_.sceneFor(*l.file));
        adopt(std::move(l), resolved);
        state_.clearMessage();
    } catch (const Error& e) {
        state_.setMessage(e.what());
        std::fprintf(stderr, "boldcast-player: %s\n", e.what());
    }
}

void Player::updateTitle() {
    const std::string name = file_ ? std::filesystem::path(file_->path()).filename().string() : "drop a .bcv file here";
    glfwSetWindowTitle(window_, ("boldcast-player - " + name).c_str());
}

// The volume's part of the framebuffer, width × height pixels.
void Player::drawScene(int width, int height) {
    state_.setFramebufferSize(width, height, now());
    const FramePlan plan = state_.planFrame(now());
    if (!plan.draw) return;
    const auto [w, h] = state_.stereoFrameSize(std::clamp(static_cast<int>(std::lround(width * plan.scale)), 1, 16384),
                                               std::clamp(static_cast<int>(std::lround(height * plan.scale)), 1, 16384));
    compositor_.resize(w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, compositor_.framebuffer());
    glViewport(0, 0, w, h);
    glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    RenderStats stats;
    const RenderSettings frame = state_.frameSettings(*file_, w, h);
    if (state_.stereo().on()) stereo_.draw(*renderer_, frame, state_.stereo(), compositor_.framebuffer(), &stats);
    else renderer_->draw(frame, compositor_.framebuffer(), &stats);
    state_.frameDrawn(plan, stats.milliseconds);
}

// The current view at the full resolution of the volume's part of the framebuffer
// (width × height), as `boldcast render` writes an image: premultiplied colour over a
// transparent background; a stereo pair composed as the CPU's frames are.
void Player::screenshot(int width, int height) {
    if (!renderer_) {
        status_ = "no volume to capture";
        return;
    }
    if (width < 1 || height < 1) return;
    const auto [w, h] = state_.stereoFrameSize(std::min(width, 16384), std::min(height, 16384));
    std::vector<uint8_t> rgba(static_cast<size_t>(w) * h * 4);
    const RenderSettings s = state_.frameSettings(*file_, w, h);
    renderStereo(*renderer_, s, state_.stereo(), rgba.data());
    const std::string path = nextScreenshotPath();
    try {
        // What the window shows: with the annotations when they are on.
        if (state_.showAnnotations()) drawAnnotations(annotationLayout(*file_, renderer_->resolved(s)), rgba.data(), w, h);
        writeImage(path, rgba, {}, w, h);
    } catch (const IoError& e) {
        state_.setMessage(e.what());
        return;
    }
    std::printf("%s\n", path.c_str());
    std::fflush(stdout);
    status_ = "saved " + path;
}

// A column at the window's left, its full height (it scrolls), the volume beside it.
void Player::panel() {
    panelWidth_ = 0;
    if (!state_.showPanel()) return;
    const ImGuiViewport* view = ImGui::GetMainViewport();
    const int width = windowLayout(static_cast<int>(view->WorkSize.x), static_cast<int>(ImGui::GetFontSize() * 26.0f), true).panelWidth;
    ImGui::SetNextWindowPos(view->WorkPos, ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(static_cast<float>(width), view->WorkSize.y), ImGuiCond_Always);
    bool open = true;
    const bool expanded = ImGui::Begin("boldcast-player (Tab hides, H: help)", &open,
                                       ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
    panelWidth_ = open ? width : 0;
    state_.setShowPanel(open);
    if (!expanded) {
        ImGui::End();
        return;
    }
    if (!renderer_) {
        ImGui::TextWrapped("No volume: drop a .bcv file on the window.");
        ImGui::End();
        return;
    }
    ImGui::PushItemWidth(ImGui::GetFontSize() * 14.0f);
    readout();
    if (state_.facts().steps > 0 && ImGui::CollapsingHeader("Time", ImGuiTreeNodeFlags_DefaultOpen)) timeSection();
    if (ImGui::CollapsingHeader("Scene", ImGuiTreeNodeFlags_DefaultOpen)) sceneSection();
    if (state_.facts().steps > 0 && ImGui::CollapsingHeader("Activity", ImGuiTreeNodeFlags_DefaultOpen)) activitySection();
    if (ImGui::CollapsingHeader("View")) viewSection();
    if (ImGui::Button("screenshot (S)")) state_.requestScreenshot();
    if (!status_.empty()) {
        ImGui::SameLine();
        ImGui::TextUnformatted(status_.c_str());
    }
    ImGui::PopItemWidth();
    ImGui::End();
}

// Frame rate and times, the resolution, the file and the renderer.
void Player::readout() {
    const double gpuMs = state_.resolution().gpuMs();
    // Frames are drawn only while something changes, so a rate means something only then.
    if (state_.moving(now()))
        ImGui::Text("%.0f fps | CPU %.2f ms | GPU %.2f ms", static_cast<double>(ImGui::GetIO().Framerate), cpuMs_, gpuMs);
    else
        ImGui::Text("still | CPU %.2f ms | GPU %.2f ms", cpuMs_, gpuMs);
    ImGui::Text("resolution %.0f%% (%dx%d of %dx%d)", state_.resolution().drawnScale() * 100, compositor_.width(),
                compositor_.height(), state_.framebufferWidth(), state_.framebufferHeight());
    ImGui::TextWrapped("%s", file_->path().c_str());
    ImGui::TextWrapped("%s | activity %s, %llu step uploads", renderer_->rendererName().c_str(),
                       renderer_->activityResident() ? "resident" : "streaming",
                       static_cast<unsigned long long>(renderer_->counters().activityUploads));
}

void Player::lutCombo(const char* label, ColourLut& lut) {
    if (!ImGui::BeginCombo(label, lut.name.c_str())) return;
    for (const std::string& name : builtinLutNames())
        if (ImGui::Selectable(name.c_str(), name == lut.name)) {
            lut = builtinLut(name);
            state_.changed(now());
        }
    ImGui::EndCombo();
}

// Time step, play, loop and rate.
void Player::timeSection() {
    const FileFacts& facts = state_.facts();
    int t = static_cast<int>(state_.settings().time);
    if (ImGui::SliderInt("time step", &t, 0, static_cast<int>(facts.steps - 1))) state_.setTime(t, now());
    if (ImGui::Button(state_.playing() ? "pause (Space)" : "play (Space)")) state_.togglePlay(now());
    ImGui::SameLine();
    bool loop = state_.loop();
    if (ImGui::Checkbox("loop (L)", &loop)) state_.setLoop(loop);
    float rate = static_cast<float>(state_.playbackRate());
    if (ImGui::SliderFloat("steps / s", &rate, 0.05f, 100.0f, "%.2f", ImGuiSliderFlags_Logarithmic)) state_.setRate(rate);
    ImGui::SameLine();
    if (ImGui::Button("TR (T)")) state_.setRate(0.0);
    ImGui::Text("TR %.3g s%s", facts.trSeconds, state_.atRealTr() ? " (playing at the real TR)" : "");
}

// Mode, blend, opacity preset, colours, window, step, skipping and early termination.
void Player::sceneSection() {
    const FileFacts& facts = state_.facts();
    RenderSettings& s = state_.editSettings();
    if (ImGui::BeginCombo("mode (M)", kModeNames[s.mode])) {
        for (int m = 0; m < static_cast<int>(std::size(kModeNames)); ++m)
            if (modeAvailable(facts, m) && ImGui::Selectable(kModeNames[m], m == s.mode)) state_.setMode(m, now());
        ImGui::EndCombo();
    }
    if (ImGui::BeginCombo("blend (B)", kBlendNames[s.blend])) {
        for (int b = 0; b < static_cast<int>(std::size(kBlendNames)); ++b)
            if (ImGui::Selectable(kBlendNames[b], b == s.blend)) {
                s.blend = b;
                state_.changed(now());
            }
        ImGui::EndCombo();
    }
    const int preset = presetIndex(s.tf);
    if (ImGui::BeginCombo("opacity (O)", preset >= 0 ? kPresetNames[preset] : s.tf.description.c_str())) {
        for (int i = 0; i < static_cast<int>(std::size(kPresetNames)); ++i)
            if (ImGui::Selectable(kPresetNames[i], i == preset)) state_.setPreset(i, now());
        ImGui::EndCombo();
    }
    lutCombo("colours (C)", s.lut);
    if (file_->hasStructural()) {
        float lo = static_cast<float>(s.windowLo), hi = static_cast<float>(s.windowHi);
        const float span = facts.valueHi - facts.valueLo;
        if (ImGui::DragFloatRange2("window (W)", &lo, &hi, span / 500.0f, facts.valueLo, facts.valueHi, "lo %.4g", "hi %.4g")) {
            // The renderers need LO < HI.
            s.windowLo = lo;
            s.windowHi = std::max(static_cast<double>(hi), lo + 1e-3 * static_cast<double>(span));
            state_.changed(now());
        }
    }
    float step = static_cast<float>(s.step);
    if (ImGui::SliderFloat("step (, .)", &step, 0.05f, 8.0f, "%.3f voxels", ImGuiSliderFlags_Logarithmic)) {
        s.step = step;
        state_.changed(now());
    }
    if (ImGui::Checkbox("skipping (K)", &s.skip)) state_.changed(now());
    ImGui::SameLine();
    if (ImGui::Checkbox("early termination (E)", &s.useErt)) state_.changed(now());
    if (ImGui::Checkbox("reuse at a still view (U)", &s.reuse)) state_.changed(now());
}

// The map's inference legend, thresholds, opacity gain and the activity's colours.
void Player::activitySection() {
    const FileFacts& facts = state_.facts();
    RenderSettings& s = state_.editSettings();
    // The test that made the map, as the colour bar's legend reads it.
    if (!facts.inference.empty()) ImGui::TextWrapped("map: %s", facts.inference.c_str());
    const float lowest = std::max(facts.floorThreshold, 1e-3f);
    float pos = static_cast<float>(s.thresholdPos), neg = static_cast<float>(s.thresholdNeg);
    if (ImGui::SliderFloat("pos. threshold", &pos, lowest, facts.posMax, "%.3f", ImGuiSliderFlags_Logarithmic)) {
        s.thresholdPos = std::max(pos, lowest);
        state_.changed(now());
    }
    if (ImGui::SliderFloat("neg. threshold", &neg, lowest, facts.negMax, "%.3f", ImGuiSliderFlags_Logarithmic)) {
        s.thresholdNeg = std::max(neg, lowest);
        state_.changed(now());
    }
    float gain = static_cast<float>(s.activityOpacity);
    if (ImGui::SliderFloat("opacity gain (A)", &gain, 0.0f, 4.0f, "%.2f")) {
        s.activityOpacity = gain;
        state_.changed(now());
    }
    lutCombo("pos. colours", s.posLut);
    lutCombo("neg. colours", s.negLut);
}

// The camera, the projection and the cut-away plane.
void Player::viewSection() {
    Camera& c = state_.editSettings().camera;
    float az = static_cast<float>(c.azimuthDeg), el = static_cast<float>(c.elevationDeg), zoom = static_cast<float>(c.zoom);
    if (ImGui::SliderFloat("azimuth", &az, -180.0f, 180.0f, "%.1f deg")) {
        c.azimuthDeg = az;
        state_.changed(now());
    }
    if (ImGui::SliderFloat("elevation", &el, -89.9f, 89.9f, "%.1f deg")) {
        c.elevationDeg = el;
        state_.changed(now());
    }
    if (ImGui::SliderFloat("zoom", &zoom, 0.05f, 50.0f, "%.2f", ImGuiSliderFlags_Logarithmic)) {
        c.zoom = zoom;
        state_.changed(now());
    }
    bool ortho = !c.perspective;
    if (ImGui::Checkbox("orthographic (P)", &ortho)) state_.setPerspective(!ortho, now());
    ImGui::SameLine();
    if (ImGui::Button("reset view (R)")) state_.resetView(now());
    const StereoSettings& stereo = state_.stereo();
    if (ImGui::BeginCombo("stereo (V)", stereoLayoutName(stereo.layout))) {
        for (int i = 0; i < static_cast<int>(std::size(kStereoLayoutNames)); ++i)
            if (ImGui::Selectable(kStereoLayoutNames[i], i == static_cast<int>(stereo.layout)))
                state_.setStereoLayout(static_cast<StereoLayout>(i), now());
        ImGui::EndCombo();
    }
    if (stereo.on()) {
        float mm = static_cast<float>(stereo.eyeSeparationMm);
        if (ImGui::SliderFloat("eye separation", &mm, 0.0f, static_cast<float>(kMaxEyeSeparationMm), "%.1f mm"))
            state_.setEyeSeparation(mm, now());
    }
    bool cut = state_.cut();
    if (ImGui::Checkbox("cut-away (X)", &cut)) state_.setCut(cut, now());
    if (state_.cut()) {
        float depth = static_cast<float>(state_.cutDepth());
        const float r = static_cast<float>(state_.facts().radius);
        if (ImGui::SliderFloat("cut depth", &depth, -r, r, "%.1f mm")) state_.setCutDepth(depth, now());
    }
}

// The binding table: pointer, scroll, keys.
void Player::helpOverlay() {
    if (!state_.showHelp()) return;
    const ImGuiViewport* view = ImGui::GetMainViewport();
    ImGui::SetNextWindowPos(ImVec2(view->WorkPos.x + view->WorkSize.x * 0.5f, view->WorkPos.y + view->WorkSize.y * 0.5f),
                            ImGuiCond_Always, ImVec2(0.5f, 0.5f));
    ImGui::SetNextWindowBgAlpha(0.85f);
    bool open = true;
    if (ImGui::Begin("Keys and mouse (H closes)", &open, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove)) {
        if (ImGui::BeginTable("shortcuts", 2)) {
            forEachInputRow(false, [](const std::string& input, const char* what) {
                ImGui::TableNextRow();
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(input.c_str());
                ImGui::TableNextColumn();
                ImGui::TextUnformatted(what);
            });
            ImGui::EndTable();
        }
        ImGui::TextUnformatted("Drop a .bcv file on the window to open it.");
    }
    ImGui::End();
    state_.setShowHelp(open);
}

// The colour bar, time stamp and letters of the frame at full resolution, under the panel.
void Player::annotations(int fbWidth, int fbHeight) {
    const RenderSettings s = renderer_->resolved(state_.frameSettings(*file_, fbWidth, fbHeight));
    drawAnnotationOverlay(*ImGui::GetBackgroundDrawList(), annotationLayout(*file_, s), ImGui::GetIO().DisplayFramebufferScale.x);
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
    if (state_.message().empty()) return;
    ImGui::SetNextWindowPos(ImVec2(view->WorkPos.x + view->WorkSize.x * 0.5f, view->WorkPos.y + view->WorkSize.y - 20.0f),
                            ImGuiCond_Always, ImVec2(0.5f, 1.0f));
    ImGui::SetNextWindowSizeConstraints(ImVec2(0, 0), ImVec2(view->WorkSize.x * 0.9f, view->WorkSize.y * 0.5f));
    bool open = true;
    if (ImGui::Begin("Error", &open, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove)) {
        ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.55f, 0.5f, 1.0f));
        ImGui::PushTextWrapPos(view->WorkSize.x * 0.85f);
        ImGui::TextUnformatted(state_.message().c_str());
        ImGui::PopTextWrapPos();
        ImGui::PopStyleColor();
        if (ImGui::Button("dismiss")) open = false;
    }
    ImGui::End();
    if (!open) state_.clearMessage();
}

void Player::run() {
    auto last = Clock::now();
    while (!glfwWindowShouldClose(window_) && !state_.quitRequested()) {
        // Idle (nothing moving, the full-resolution frame shown): sleep until an event.
        if (state_.idle(now())) glfwWaitEventsTimeout(0.25);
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
        // A stall (a dragged window, a slow disk) skips at most kMaxStallSeconds of playback.
        state_.advancePlayback(seconds, now());

        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        if (renderer_ && state_.showAnnotations()) annotations(fbWidth, fbHeight);
        panel();
        helpOverlay();
        messages();
        ImGui::Render();

        // The panel's column in framebuffer pixels (HiDPI screens have more than screen units).
        int winWidth = 0, winHeight = 0;
        glfwGetWindowSize(window_, &winWidth, &winHeight);
        const WindowLayout layout =
            windowLayout(fbWidth, static_cast<int>(std::lround(panelWidth_ * static_cast<double>(fbWidth) / std::max(winWidth, 1))), panelWidth_ > 0);
        if (renderer_) drawScene(layout.volumeWidth, fbHeight);
        if (state_.takeScreenshotRequest()) screenshot(layout.volumeWidth, fbHeight);
        compositor_.present(fbWidth, fbHeight, layout.volumeX, layout.volumeWidth, kBackground, renderer_ != nullptr);
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
        cpuMs_ = secondsBetween(frameStart, Clock::now()) * 1000.0;
        glfwSwapBuffers(window_);
        if (state_.playing() && renderer_) renderer_->prefetch(state_.settings().time);
    }
}

}  // namespace

int runInteractive(const PlayerOptions& options) {
    GlfwSession glfw;
    int workX = 0, workY = 0, workWidth = 0, workHeight = 0;
    if (GLFWmonitor* monitor = glfwGetPrimaryMonitor()) glfwGetMonitorWorkarea(monitor, &workX, &workY, &workWidth, &workHeight);
    const auto [width, height] = options.windowWidth > 0 ? std::pair<int, int>(options.windowWidth, options.windowHeight)
                                                         : firstWindowSize(workWidth, workHeight);
    GlWindow window(width, height, "boldcast-player", true);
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
