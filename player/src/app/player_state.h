// The interactive player's state, plain C++ over the render core's types with no
// window, GL or UI behind it: playback at the run's TR, the orbit camera, the scene
// edits the keys and the panel make, and the adaptive-resolution controller. The
// window's callbacks and panel (interactive.cpp) only translate their input into
// calls here. Time comes in as arguments, in seconds on any one clock, so that the
// state can be driven exactly (tests/player_app).
#pragma once

#include <cstdint>
#include <string>
#include <utility>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"
#include "boldcast/scene_text.h"
#include "boldcast/stereo.h"
#include "key_bindings.h"

namespace boldcast::app {

// Indexed by shared::kMode* (the names every front end reads) and shared::kBlend*.
using boldcast::kModeNames;
inline constexpr const char* kBlendNames[] = {"additive", "activity over anatomy"};
// What O cycles through (presetTf names).
inline constexpr const char* kPresetNames[] = {"skin", "brain", "translucent", "seed"};

inline constexpr double kStillSeconds = 0.3;     // this long without a change: one frame at full resolution
inline constexpr double kDegreesPerPixel = 0.4;  // orbit speed of a drag
inline constexpr double kMaxStallSeconds = 1.0;  // the most playback one frame advances

// What the sliders' ranges, the mode list and the cut-away plane need from a file.
struct FileFacts {
    int64_t steps = 0;
    bool hasStructural = false;
    double trSeconds = 0.0;
    float valueLo = 0.0f, valueHi = 1.0f;  // the structural value range
    float posMax = 1.0f, negMax = 1.0f;    // the largest activity above / below 0 over all steps
    float floorThreshold = 0.0f;           // prep zeroed what lies below it
    Vec3 centre{};                         // of the volume box (world, mm): the camera's pivot
    double radius = 1.0;                   // of its bounding sphere
    std::string inference;                 // which test made the map (prep's legend, ASCII); "" without the record
};

FileFacts factsOf(const BcvFile& file, const RenderSettings& resolved);

bool modeAvailable(const FileFacts& facts, int mode);
// The `step`-th mode after `mode` (negative: before) that the file can show.
int cycledMode(const FileFacts& facts, int mode, int step);
// The kPresetNames entry `tf` was made from, or -1.
int presetIndex(const OpacityTf& tf);

// The fraction of the framebuffer the volume is drawn at while the view moves,
// from the GPU times of the frames drawn at it.
class AdaptiveResolution {
public:
    static constexpr double kMinScale = 0.25;  // the lowest fraction of the framebuffer
    static constexpr double kScaleStep = 0.75;
    // The GPU time arrives two draws late: a scale is judged only on the third
    // consecutive frame drawn moving at it.
    static constexpr int kFramesToJudge = 3;

    explicit AdaptiveResolution(double frameBudgetMs) : budgetMs_(frameBudgetMs) {}

    // Before a frame drawn while moving: lowers the scale (×kScaleStep, down to
    // kMinScale) when the last GPU time exceeded the budget, raises it (÷kScaleStep,
    // up to 1) when the frame would fit the budget at the higher scale.
    void judge();
    // After a frame drawn at `scale`. gpuMs 0: no timing has arrived yet (the last is kept).
    void drawn(double scale, bool moving, double gpuMs);

    double motionScale() const { return motionScale_; }  // kept from one motion to the next
    double drawnScale() const { return drawnScale_; }    // of the frame on screen; 0 before the first
    double gpuMs() const { return gpuMs_; }

private:
    double budgetMs_;
    double motionScale_ = 1.0;
    double drawnScale_ = 0.0;
    int framesAtScale_ = 0;  // consecutive frames drawn moving at motionScale_
    double gpuMs_ = 0.0;
};

// Whether to draw the volume this frame, and at which fraction of the framebuffer.
struct FramePlan {
    bool draw = false;
    bool moving = false;
    double scale = 1.0;
};

class PlayerState {
public:
    // `scene`: the command line's settings (its camera is the view R returns to);
    // `playbackRate`: time steps per second, 0 for the run's real TR.
    PlayerState(const RenderSettings& scene, double playbackRate, double frameBudgetMs);

    // A file is open, its default settings resolved: playback stops at their time step,
    // and the cut-away depth returns to the centre when it lies outside the new volume.
    void adopt(const FileFacts& facts, const RenderSettings& resolved, double now);
    // The current scene for another file (one dropped on the window): its window and
    // thresholds that file's defaults, time step 0, and the combined mode when the
    // file cannot show the current one.
    RenderSettings sceneFor(const BcvFile& file) const;
    bool hasFile() const { return hasFile_; }
    const FileFacts& facts() const { return facts_; }

    const RenderSettings& settings() const { return settings_; }
    // For the panel's widgets, which edit settings in place; changed() after an edit.
    RenderSettings& editSettings() { return settings_; }
    // Something on screen changed: the next frame is drawn, and the view counts as
    // moving for kStillSeconds.
    void changed(double now);

    // Keys: the binding of `key` (findKeyBinding) acts, unless it is a toggle and the
    // key repeats. Returns whether it acted.
    bool key(Key key, bool shift, bool repeat, double now);
    void dispatch(Action action, double now);

    // The pointer: a press starts a drag when none is under way; moves drag by the
    // button's binding; only the same button's release ends it. Pan moves the image
    // with the pointer over a window `windowHeight` screen units high.
    void press(PointerButton button, double x, double y);
    void release(PointerButton button);
    void moveTo(double x, double y, int windowHeight, double now);
    bool dragging() const { return dragging_; }
    void zoomBy(double factor, double now);  // zoom 0.05..50
    void scroll(double notches, double now);

    // Playback.
    bool playing() const { return playing_; }
    bool loop() const { return loop_; }
    void setLoop(bool on) { loop_ = on; }
    bool atRealTr() const { return !(rate_ > 0); }
    double realRate() const { return facts_.trSeconds > 0 ? 1.0 / facts_.trSeconds : 1.0; }
    double playbackRate() const { return rate_ > 0 ? rate_ : realRate(); }  // time steps per second
    void setRate(double stepsPerSecond) { rate_ = stepsPerSecond; }        // 0: the real TR
    void togglePlay(double now);
    void setTime(int64_t t, double now);      // clamped to the run
    void stepTime(int64_t delta, double now);  // pauses; wraps when looping
    // While playing: the time advances by `seconds` of wall clock (at most
    // kMaxStallSeconds of them) at the playback rate, wrapping when looping, else
    // stopping at the last step.
    void advancePlayback(double seconds, double now);

    // The scene.
    void setMode(int mode, double now);  // a mode the file cannot show is ignored
    void cycleLut(int step, double now);
    void setPreset(int index, double now);
    void cyclePreset(int step, double now);
    void scaleThresholds(double factor, double now);  // both, from prep's floor to the facts' maxima
    void scaleWindow(double factor, double now);      // about its centre
    void resetView(double now);
    // The cut-away plane needs a free clip plane; without one it stays off and says so (message()).
    void setCut(bool on, double now);
    void setCutDepth(double mm, double now);
    bool cut() const { return cut_; }
    double cutDepth() const { return cutDepth_; }

    // Stereo pairs (boldcast/stereo.h). A layout other than off needs the perspective
    // camera: turning one on makes the camera perspective, turning it orthographic turns
    // stereo off. The separation is clamped to 0..kMaxEyeSeparationMm.
    const StereoSettings& stereo() const { return stereo_; }
    void setStereoLayout(StereoLayout layout, double now);
    void cycleStereo(int step, double now);
    void setEyeSeparation(double mm, double now);
    void setPerspective(bool on, double now);
    // The frame size the layout can split, within the framebuffer's: sbs an even width,
    // top-bottom an even height (one pixel less at most).
    std::pair<int, int> stereoFrameSize(int width, int height) const;
    // The camera R returns to (the command line's, or the first view's).
    void setHome(const Camera& camera) { home_ = camera; }

    // The window around the volume.
    bool showPanel() const { return showPanel_; }
    void setShowPanel(bool show) { showPanel_ = show; }
    bool showHelp() const { return showHelp_; }
    void setShowHelp(bool show) { showHelp_ = show; }
    // The colour bar, time stamp and orientation letters over the volume (boldcast/annotation.h).
    bool showAnnotations() const { return showAnnotations_; }
    void setShowAnnotations(bool show) { showAnnotations_ = show; }
    bool quitRequested() const { return quit_; }
    void requestScreenshot() { screenshotWanted_ = true; }
    // Whether a screenshot was asked for since the last call.
    bool takeScreenshotRequest();
    // An error for the user, shown until dismissed.
    const std::string& message() const { return message_; }
    void setMessage(std::string message) { message_ = std::move(message); }
    void clearMessage() { message_.clear(); }

    // Frames. The settings of a frame of `width` × `height` pixels: the state's, with
    // the cut-away plane (through the centre, facing the viewer) when it is on.
    RenderSettings frameSettings(const BcvFile& file, int width, int height) const;
    // The window's framebuffer; a new size is a change.
    void setFramebufferSize(int width, int height, double now);
    int framebufferWidth() const { return fbWidth_; }
    int framebufferHeight() const { return fbHeight_; }
    // Playing, dragging, or changed within kStillSeconds.
    bool moving(double now) const;
    // Before a frame: whether to draw, at which scale. Still, the view is drawn once
    // at full resolution, then not until something changes.
    FramePlan planFrame(double now);
    void frameDrawn(const FramePlan& plan, double gpuMs);
    // Nothing moving and the full-resolution frame on screen: the loop may sleep.
    bool idle(double now) const;
    const AdaptiveResolution& resolution() const { return resolution_; }

private:
    RenderSettings settings_;  // resolved against the file once one is open
    Camera home_;
    FileFacts facts_;
    bool hasFile_ = false;
    std::string message_;

    bool playing_ = false, loop_ = true;
    double timeF_ = 0.0;  // playback position in steps; settings_.time is its floor
    double rate_ = 0.0;   // steps per second; 0: the run's real TR
    bool cut_ = false;
    double cutDepth_ = 0.0;  // mm from the centre toward the viewer
    StereoSettings stereo_;

    bool showPanel_ = true, showHelp_ = false, quit_ = false, screenshotWanted_ = false;
    bool showAnnotations_ = true;

    bool dragging_ = false;
    PointerButton dragButton_ = PointerButton::Left;
    double lastX_ = 0.0, lastY_ = 0.0;

    double lastChange_;  // when changed() last ran; long ago at the start
    bool dirty_ = true;  // changed since the last frame drawn
    int fbWidth_ = 0, fbHeight_ = 0;
    AdaptiveResolution resolution_;
};

}  // namespace boldcast::app
