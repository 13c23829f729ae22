#include "player_state.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <vector>

#include "boldcast/annotation.h"
#include "boldcast/json.h"
#include "boldcast/lut.h"
#include "boldcast/transfer.h"
#include "boldcast/view.h"

#include <glm/geometric.hpp>

namespace boldcast::app {

namespace {

glm::dvec3 toGlm(const Vec3& v) { return {v[0], v[1], v[2]}; }

bool modeAvailableIn(bool hasStructural, int64_t steps, int mode) {
    if (mode == shared::kModeActivity) return steps > 0;
    if (mode == shared::kModeCombined) return true;
    return hasStructural;
}

}  // namespace

FileFacts factsOf(const BcvFile& file, const RenderSettings& resolved) {
    FileFacts f;
    f.steps = file.timesteps();
    f.hasStructural = file.hasStructural();
    f.trSeconds = file.trSeconds();
    f.inference = asciiText(inferenceLegend(fileInference(file)));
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
    const Json* activity = meta.find("activity");
    // The writer records the extremes over all steps (activity.range, from the same
    // floats as the steps' infos), so a player streaming the steps need not read every
    // step's info first; a file without it has them read.
    const Json* valueRange = activity ? activity->find("range") : nullptr;
    if (valueRange && valueRange->isArray() && valueRange->size() == 2 && (*valueRange)[0].isNumber() && (*valueRange)[1].isNumber()) {
        pos = std::max(pos, static_cast<float>((*valueRange)[1].asNumber()));
        neg = std::max(neg, -static_cast<float>((*valueRange)[0].asNumber()));
    } else {
        for (int64_t t = 0; t < f.steps; ++t) {
            pos = std::max(pos, file.stepInfo(t).maxValue);
            neg = std::max(neg, -file.stepInfo(t).minValue);
        }
    }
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
        f.radius = std::max(f.radius, glm::distance(toGlm(corner), toGlm(f.centre)));
    }
    return f;
}

bool modeAvailable(const FileFacts& facts, int mode) { return modeAvailableIn(facts.hasStructural, facts.steps, mode); }

int cycledMode(const FileFacts& facts, int mode, int step) {
    const int n = static_cast<int>(std::size(kModeNames));
    for (int i = 1; i <= n; ++i) {
        const int m = ((mode + step * i) % n + n) % n;
        if (modeAvailable(facts, m)) return m;
    }
    return mode;
}

int presetIndex(const OpacityTf& tf) {
    for (int i = 0; i < static_cast<int>(std::size(kPresetNames)); ++i) {
        const std::string name = kPresetNames[i];
        if (tf.description.rfind(name + " (", 0) == 0) return i;
    }
    return -1;
}

void AdaptiveResolution::judge() {
    if (framesAtScale_ < kFramesToJudge) return;
    if (gpuMs_ > budgetMs_ && motionScale_ > kMinScale) {
        motionScale_ = std::max(kMinScale, motionScale_ * kScaleStep);
        framesAtScale_ = 0;
    } else if (motionScale_ < 1.0 && gpuMs_ / (kScaleStep * kScaleStep) < 0.8 * budgetMs_) {
        motionScale_ = std::min(1.0, motionScale_ / kScaleStep);
        framesAtScale_ = 0;
    }
}

void AdaptiveResolution::drawn(double scale, bool moving, double gpuMs) {
    if (gpuMs > 0) gpuMs_ = gpuMs;
    drawnScale_ = scale;
    framesAtScale_ = moving ? framesAtScale_ + 1 : 0;
}

PlayerState::PlayerState(const RenderSettings& scene, double playbackRate, double frameBudgetMs)
    : settings_(scene),
      home_(scene.camera),
      rate_(playbackRate),
      lastChange_(-std::numeric_limits<double>::infinity()),
      resolution_(frameBudgetMs) {}

void PlayerState::adopt(const FileFacts& facts, const RenderSettings& resolved, double now) {
    settings_ = resolved;
    facts_ = facts;
    hasFile_ = true;
    timeF_ = static_cast<double>(settings_.time);
    playing_ = false;
    if (cut_ && cutDepth_ > facts_.radius) cutDepth_ = 0.0;
    changed(now);
}

RenderSettings PlayerState::sceneFor(const BcvFile& file) const {
    RenderSettings s = settings_;
    s.windowLo = s.windowHi = 0.0;
    s.thresholdPos = s.thresholdNeg = -1.0;
    s.time = 0;
    if (!modeAvailableIn(file.hasStructural(), file.timesteps(), s.mode)) s.mode = shared::kModeCombined;
    return s;
}

void PlayerState::changed(double now) {
    dirty_ = true;
    lastChange_ = now;
}

bool PlayerState::key(Key key, bool shift, bool repeat, double now) {
    const KeyBinding* b = findKeyBinding(key, shift);
    if (!b || (repeat && !b->repeats)) return false;
    dispatch(b->action, now);
    return true;
}

void PlayerState::dispatch(Action action, double now) {
    switch (action) {
        case Action::TogglePlay: togglePlay(now); return;
        case Action::StepBack: stepTime(-1, now); return;
        case Action::StepForward: stepTime(1, now); return;
        case Action::FirstStep: playing_ = false; setTime(0, now); return;
        case Action::LastStep: playing_ = false; setTime(facts_.steps - 1, now); return;
        case Action::ToggleLoop: loop_ = !loop_; return;
        case Action::Slower: rate_ = std::max(playbackRate() / 1.25, 0.05); return;
        case Action::Faster: rate_ = std::min(playbackRate() * 1.25, 1000.0); return;
        case Action::RealTr: rate_ = 0.0; return;
        case Action::ThresholdsUp: scaleThresholds(1.1, now); return;
        case Action::ThresholdsDown: scaleThresholds(1 / 1.1, now); return;
        case Action::ActivityOpacityUp:
        case Action::ActivityOpacityDown:
            settings_.activityOpacity =
                std::clamp(settings_.activityOpacity + (action == Action::ActivityOpacityDown ? -0.25 : 0.25), 0.0, 4.0);
            changed(now);
            return;
        case Action::WindowNarrower: scaleWindow(0.9, now); return;
        case Action::WindowWider: scaleWindow(1 / 0.9, now); return;
        case Action::StepFiner: settings_.step = std::max(settings_.step / 1.25, 0.05); changed(now); return;
        case Action::StepCoarser: settings_.step = std::min(settings_.step * 1.25, 8.0); changed(now); return;
        case Action::ZoomIn: zoomBy(1.1, now); return;
        case Action::ZoomOut: zoomBy(1 / 1.1, now); return;
        case Action::NextMode: if (hasFile_) setMode(cycledMode(facts_, settings_.mode, 1), now); return;
        case Action::PreviousMode: if (hasFile_) setMode(cycledMode(facts_, settings_.mode, -1), now); return;
        case Action::NextLut: cycleLut(1, now); return;
        case Action::PreviousLut: cycleLut(-1, now); return;
        case Action::NextPreset: cyclePreset(1, now); return;
        case Action::PreviousPreset: cyclePreset(-1, now); return;
        case Action::ToggleBlend:
            settings_.blend = settings_.blend == shared::kBlendAdditive ? shared::kBlendActivityOverAnatomy : shared::kBlendAdditive;
            changed(now);
            return;
        case Action::ToggleSkip: settings_.skip = !settings_.skip; changed(now); return;
        case Action::ToggleReuse: settings_.reuse = !settings_.reuse; changed(now); return;
        case Action::ToggleErt: settings_.useErt = !settings_.useErt; changed(now); return;
        case Action::ToggleCut: setCut(!cut_, now); return;
        case Action::ToggleProjection: setPerspective(!settings_.camera.perspective, now); return;
        case Action::NextStereo: cycleStereo(1, now); return;
        case Action::ResetView: resetView(now); return;
        case Action::Screenshot: screenshotWanted_ = true; return;
        case Action::TogglePanel: showPanel_ = !showPanel_; return;
        case Action::ToggleHelp: showHelp_ = !showHelp_; return;
        case Action::ToggleAnnotations: showAnnotations_ = !showAnnotations_; return;
        case Action::Quit: quit_ = true; return;
    }
}

void PlayerState::press(PointerButton button, double x, double y) {
    if (dragging_) return;
    dragging_ = true;
    dragButton_ = button;
    lastX_ = x;
    lastY_ = y;
}

void PlayerState::release(PointerButton button) {
    if (dragging_ && button == dragButton_) dragging_ = false;
}

void PlayerState::moveTo(double x, double y, int windowHeight, double now) {
    if (!dragging_) return;
    const double dx = x - lastX_, dy = y - lastY_;
    lastX_ = x;
    lastY_ = y;
    if (dx == 0 && dy == 0) return;
    Camera& c = settings_.camera;
    const PointerBinding* binding = findPointerBinding(dragButton_);
    if (!binding) return;
    if (binding->action == DragAction::Orbit) {
        // The surface under the cursor follows it: dragging right brings the subject's right into view.
        c.azimuthDeg = std::remainder(c.azimuthDeg + dx * kDegreesPerPixel, 360.0);
        c.elevationDeg = std::clamp(c.elevationDeg + dy * kDegreesPerPixel, -89.9, 89.9);
    } else {
        // Pan is in half view heights; the image spans two of them over the window's height.
        const double perPixel = 2.0 / std::max(windowHeight, 1);
        c.panX -= dx * perPixel;
        c.panY += dy * perPixel;
    }
    changed(now);
}

void PlayerState::zoomBy(double factor, double now) {
    settings_.camera.zoom = std::clamp(settings_.camera.zoom * factor, 0.05, 50.0);
    changed(now);
}

void PlayerState::scroll(double notches, double now) { zoomBy(std::pow(1.1, notches), now); }

void PlayerState::setTime(int64_t t, double now) {
    if (facts_.steps < 1) return;
    t = std::clamp<int64_t>(t, 0, facts_.steps - 1);
    timeF_ = static_cast<double>(t);
    if (t != settings_.time) {
        settings_.time = t;
        changed(now);
    }
}

void PlayerState::stepTime(int64_t delta, double now) {
    playing_ = false;
    if (facts_.steps < 1) return;
    int64_t t = settings_.time + delta;
    if (loop_) t = ((t % facts_.steps) + facts_.steps) % facts_.steps;
    setTime(t, now);
}

void PlayerState::togglePlay(double now) {
    if (!hasFile_ || facts_.steps < 2) return;
    playing_ = !playing_;
    // At the end without looping, playing starts again from the first step.
    if (playing_ && !loop_ && settings_.time >= facts_.steps - 1) setTime(0, now);
    changed(now);
}

void PlayerState::advancePlayback(double seconds, double now) {
    if (!playing_) return;
    if (facts_.steps < 2) {
        playing_ = false;
        return;
    }
    const double steps = static_cast<double>(facts_.steps);
    timeF_ += std::min(seconds, kMaxStallSeconds) * playbackRate();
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
        changed(now);
    }
}

void PlayerState::setMode(int mode, double now) {
    if (!hasFile_ || !modeAvailable(facts_, mode)) return;
    settings_.mode = mode;
    changed(now);
}

void PlayerState::cycleLut(int step, double now) {
    const std::vector<std::string> names = builtinLutNames();
    const int n = static_cast<int>(names.size());
    const auto at = std::find(names.begin(), names.end(), settings_.lut.name);
    // A table from a file is not among the built-in ones: cycling starts at the first.
    const int current = at == names.end() ? (step > 0 ? -1 : 0) : static_cast<int>(at - names.begin());
    settings_.lut = builtinLut(names[static_cast<size_t>(((current + step) % n + n) % n)]);
    changed(now);
}

void PlayerState::setPreset(int index, double now) {
    settings_.tf = presetTf(kPresetNames[index]);
    changed(now);
}

void PlayerState::cyclePreset(int step, double now) {
    const int n = static_cast<int>(std::size(kPresetNames)), at = presetIndex(settings_.tf);
    // A table not made from a preset: forward starts at the first, backward at the last.
    setPreset(at < 0 ? (step > 0 ? 0 : n - 1) : ((at + step) % n + n) % n, now);
}

void PlayerState::scaleThresholds(double factor, double now) {
    const double lowest = std::max<double>(facts_.floorThreshold, 1e-3);
    settings_.thresholdPos = std::clamp(settings_.thresholdPos * factor, lowest, static_cast<double>(facts_.posMax));
    settings_.thresholdNeg = std::clamp(settings_.thresholdNeg * factor, lowest, static_cast<double>(facts_.negMax));
    changed(now);
}

void PlayerState::scaleWindow(double factor, double now) {
    const double centre = (settings_.windowLo + settings_.windowHi) / 2.0;
    const double half = std::max((settings_.windowHi - settings_.windowLo) / 2.0 * factor, 1e-3 * (facts_.valueHi - facts_.valueLo));
    settings_.windowLo = centre - half;
    settings_.windowHi = centre + half;
    changed(now);
}

void PlayerState::resetView(double now) {
    settings_.camera = home_;
    changed(now);
}

void PlayerState::setCut(bool on, double now) {
    // The cut-away plane is one more clip plane; the shaders hold kMaxClipPlanes.
    if (on && settings_.clips.size() >= static_cast<size_t>(kMaxClipPlanes)) {
        message_ = "the cut-away plane needs a free clip plane, and --clip gave all " + std::to_string(kMaxClipPlanes);
        return;
    }
    cut_ = on;
    changed(now);
}

void PlayerState::setCutDepth(double mm, double now) {
    cutDepth_ = mm;
    changed(now);
}

void PlayerState::setStereoLayout(StereoLayout layout, double now) {
    stereo_.layout = layout;
    if (stereo_.on()) settings_.camera.perspective = true;
    changed(now);
}

void PlayerState::cycleStereo(int step, double now) {
    const int n = static_cast<int>(std::size(kStereoLayoutNames));
    setStereoLayout(static_cast<StereoLayout>(((static_cast<int>(stereo_.layout) + step) % n + n) % n), now);
}

void PlayerState::setEyeSeparation(double mm, double now) {
    stereo_.eyeSeparationMm = std::clamp(mm, 0.0, kMaxEyeSeparationMm);
    changed(now);
}

void PlayerState::setPerspective(bool on, double now) {
    settings_.camera.perspective = on;
    if (!on) stereo_.layout = StereoLayout::Off;
    changed(now);
}

std::pair<int, int> PlayerState::stereoFrameSize(int width, int height) const {
    if (stereo_.layout == StereoLayout::SideBySide) width = std::max(2, width - width % 2);
    if (stereo_.layout == StereoLayout::TopBottom) height = std::max(2, height - height % 2);
    return {width, height};
}

bool PlayerState::takeScreenshotRequest() {
    const bool wanted = screenshotWanted_;
    screenshotWanted_ = false;
    return wanted;
}

RenderSettings PlayerState::frameSettings(const BcvFile& file, int width, int height) const {
    RenderSettings s = settings_;
    s.width = width;
    s.height = height;
    if (cut_) {
        // Through the centre (moved cutDepth_ toward the viewer), facing the viewer; the
        // far side is kept, so the cut turns with the camera and always shows the inside.
        const ViewRays rays = viewRays(file, s);
        const glm::dvec3 eye = toGlm(transformPoint(file.brickSpace().indexToWorld, {rays.eye[0], rays.eye[1], rays.eye[2]}));
        const glm::dvec3 c = toGlm(facts_.centre);
        const glm::dvec3 n = (eye - c) / glm::length(eye - c);
        s.clips.push_back({{n.x, n.y, n.z}, glm::dot(n, c) + cutDepth_});
    }
    return s;
}

void PlayerState::setFramebufferSize(int width, int height, double now) {
    if (width == fbWidth_ && height == fbHeight_) return;
    fbWidth_ = width;
    fbHeight_ = height;
    changed(now);
}

bool PlayerState::moving(double now) const { return playing_ || dragging_ || now - lastChange_ < kStillSeconds; }

FramePlan PlayerState::planFrame(double now) {
    FramePlan plan;
    plan.moving = moving(now);
    if (plan.moving && dirty_) resolution_.judge();
    if (!plan.moving && resolution_.drawnScale() < 1.0) dirty_ = true;  // still: once at full resolution
    plan.draw = dirty_;
    plan.scale = plan.moving ? resolution_.motionScale() : 1.0;
    return plan;
}

void PlayerState::frameDrawn(const FramePlan& plan, double gpuMs) {
    resolution_.drawn(plan.scale, plan.moving, gpuMs);
    dirty_ = false;
}

bool PlayerState::idle(double now) const { return !moving(now) && !dirty_ && resolution_.drawnScale() >= 1.0; }

}  // namespace boldcast::app
