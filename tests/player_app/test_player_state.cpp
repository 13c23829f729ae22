// PlayerState without a window: playback at the run's TR, the camera under drags,
// zoom and pan, the scene edits, and the adaptive resolution from given GPU times.
#include <catch2/catch.hpp>

#include "app/player_state.h"
#include "state_fixture.h"

using namespace boldcast;
using namespace boldcast::app;
using boldcast::app::test::midState;
using boldcast::app::test::tenStepFacts;

TEST_CASE("playback: at the run's real TR the step after n seconds is floor(n / TR)", "[state][playback]") {
    PlayerState p = midState();  // 10 steps, TR 2 s, at step 3
    REQUIRE(p.atRealTr());
    REQUIRE(p.playbackRate() == 0.5);
    p.setTime(0, 1.0);
    p.togglePlay(1.0);
    REQUIRE(p.playing());
    // Quarter seconds add up exactly: after 3.75 s the position is 1.875 steps.
    for (int i = 0; i < 15; ++i) p.advancePlayback(0.25, 1.0 + 0.25 * i);
    CHECK(p.settings().time == 1);
    p.advancePlayback(0.25, 5.0);  // 4 s: step 2 exactly
    CHECK(p.settings().time == 2);
    for (int i = 0; i < 13; ++i) p.advancePlayback(1.0, 6.0 + i);  // 17 s: 8.5 steps
    CHECK(p.settings().time == 8);
    CHECK(p.playing());
}

TEST_CASE("playback: looping wraps past the last step, else it stops there", "[state][playback]") {
    PlayerState p = midState();
    p.setRate(4.0);  // steps per second
    REQUIRE_FALSE(p.atRealTr());
    p.setTime(8, 0.0);
    p.togglePlay(0.0);
    p.advancePlayback(0.5, 0.5);  // 8 + 2 = 10: wraps to 0
    CHECK(p.settings().time == 0);
    p.advancePlayback(0.75, 1.25);  // 3 steps
    CHECK(p.settings().time == 3);
    CHECK(p.playing());

    p.setLoop(false);
    p.setTime(8, 2.0);
    p.advancePlayback(0.75, 2.75);  // 8 + 3 = 11: stops at 9
    CHECK(p.settings().time == 9);
    CHECK_FALSE(p.playing());
    // Play at the end without looping starts again from the first step.
    p.togglePlay(3.0);
    CHECK(p.playing());
    CHECK(p.settings().time == 0);
}

TEST_CASE("playback: a stall advances at most a second and a paused run stays", "[state][playback]") {
    PlayerState p = midState();
    p.setRate(2.0);
    p.setTime(0, 0.0);
    p.togglePlay(0.0);
    p.advancePlayback(30.0, 30.0);  // counts as kMaxStallSeconds
    CHECK(p.settings().time == static_cast<int64_t>(2.0 * kMaxStallSeconds));
    p.togglePlay(31.0);
    REQUIRE_FALSE(p.playing());
    p.advancePlayback(1.0, 32.0);
    CHECK(p.settings().time == 2);
}

TEST_CASE("playback: stepping pauses and wraps when looping, and a one-step run does not play", "[state][playback]") {
    PlayerState p = midState();
    p.togglePlay(0.0);
    p.stepTime(1, 0.0);
    CHECK_FALSE(p.playing());
    CHECK(p.settings().time == 4);
    p.setTime(0, 0.0);
    p.stepTime(-1, 0.0);
    CHECK(p.settings().time == 9);
    p.stepTime(1, 0.0);
    CHECK(p.settings().time == 0);
    p.setLoop(false);
    p.stepTime(-1, 0.0);
    CHECK(p.settings().time == 0);
    p.setTime(42, 0.0);
    CHECK(p.settings().time == 9);

    FileFacts one = tenStepFacts();
    one.steps = 1;
    PlayerState q = midState(one);
    q.togglePlay(0.0);
    CHECK_FALSE(q.playing());
    // Before a file is open nothing plays.
    PlayerState none(RenderSettings{}, 0.0, 50.0);
    none.togglePlay(0.0);
    CHECK_FALSE(none.playing());
    CHECK_FALSE(none.hasFile());
}

TEST_CASE("playback: the rate steps by 1.25 within 0.05..1000 steps per second and T returns to the TR", "[state][playback]") {
    PlayerState p = midState();
    p.dispatch(Action::Faster, 0.0);
    CHECK(p.playbackRate() == 0.5 * 1.25);
    for (int i = 0; i < 100; ++i) p.dispatch(Action::Slower, 0.0);
    CHECK(p.playbackRate() == 0.05);
    for (int i = 0; i < 100; ++i) p.dispatch(Action::Faster, 0.0);
    CHECK(p.playbackRate() == 1000.0);
    p.dispatch(Action::RealTr, 0.0);
    CHECK(p.atRealTr());
    CHECK(p.playbackRate() == 0.5);
}

TEST_CASE("camera: a left drag orbits 0.4 degrees a pixel, the elevation clamped, the azimuth wrapped", "[state][camera]") {
    PlayerState p = midState();
    p.editSettings().camera.azimuthDeg = 0.0;
    p.press(PointerButton::Left, 100.0, 100.0);
    REQUIRE(p.dragging());
    p.moveTo(150.0, 75.0, 600, 1.0);
    CHECK(p.settings().camera.azimuthDeg == Approx(20.0).margin(1e-12));
    CHECK(p.settings().camera.elevationDeg == Approx(-10.0).margin(1e-12));
    p.moveTo(150.0, 1075.0, 600, 1.0);  // +400 degrees of elevation
    CHECK(p.settings().camera.elevationDeg == 89.9);
    p.moveTo(150.0, -2000.0, 600, 1.0);
    CHECK(p.settings().camera.elevationDeg == -89.9);
    p.moveTo(550.0, -2000.0, 600, 1.0);  // 20 + 160 = 180: remainder keeps it in [-180, 180]
    CHECK(std::abs(p.settings().camera.azimuthDeg) == Approx(180.0));
    p.moveTo(600.0, -2000.0, 600, 1.0);  // 200 -> -160
    CHECK(p.settings().camera.azimuthDeg == Approx(-160.0));
    p.release(PointerButton::Left);
    CHECK_FALSE(p.dragging());
    p.moveTo(0.0, 0.0, 600, 2.0);  // no drag: no change
    CHECK(p.settings().camera.azimuthDeg == Approx(-160.0));
}

TEST_CASE("camera: right and middle drags pan in half view heights, and only the pressed button ends the drag", "[state][camera]") {
    PlayerState p = midState();
    p.press(PointerButton::Right, 10.0, 10.0);
    p.press(PointerButton::Left, 10.0, 10.0);  // a second button does not take over
    p.moveTo(70.0, 40.0, 600, 1.0);
    CHECK(p.settings().camera.panX == Approx(-60.0 * 2.0 / 600.0));
    CHECK(p.settings().camera.panY == Approx(30.0 * 2.0 / 600.0));
    CHECK(p.settings().camera.azimuthDeg == 30.0);
    p.release(PointerButton::Left);
    CHECK(p.dragging());
    p.release(PointerButton::Right);
    CHECK_FALSE(p.dragging());
    p.press(PointerButton::Middle, 0.0, 0.0);
    p.moveTo(0.0, -300.0, 600, 2.0);
    CHECK(p.settings().camera.panY == Approx(30.0 * 2.0 / 600.0 - 1.0));
}

TEST_CASE("camera: zoom by 1.1 a notch within 0.05..50, and R returns to the command line's camera", "[state][camera]") {
    PlayerState p = midState();
    p.scroll(2.0, 0.0);
    CHECK(p.settings().camera.zoom == Approx(1.21));
    p.scroll(-2.0, 0.0);
    CHECK(p.settings().camera.zoom == Approx(1.0));
    p.zoomBy(1e6, 0.0);
    CHECK(p.settings().camera.zoom == 50.0);
    p.zoomBy(1e-9, 0.0);
    CHECK(p.settings().camera.zoom == 0.05);
    p.editSettings().camera.panX = 0.5;
    p.dispatch(Action::ToggleProjection, 0.0);
    p.resetView(0.0);
    const Camera home;
    CHECK(p.settings().camera.zoom == home.zoom);
    CHECK(p.settings().camera.azimuthDeg == home.azimuthDeg);
    CHECK(p.settings().camera.panX == home.panX);
    CHECK(p.settings().camera.perspective == home.perspective);
}

TEST_CASE("scene: thresholds stay between prep's floor and the maxima, and the window narrows about its centre", "[state][scene]") {
    PlayerState p = midState();  // thresholds 1 and 2, floor 0.5, maxima 5
    p.scaleThresholds(1.1, 0.0);
    CHECK(p.settings().thresholdPos == Approx(1.1));
    CHECK(p.settings().thresholdNeg == Approx(2.2));
    for (int i = 0; i < 50; ++i) p.dispatch(Action::ThresholdsDown, 0.0);
    CHECK(p.settings().thresholdPos == 0.5);
    CHECK(p.settings().thresholdNeg == 0.5);
    for (int i = 0; i < 50; ++i) p.dispatch(Action::ThresholdsUp, 0.0);
    CHECK(p.settings().thresholdPos == 5.0);
    CHECK(p.settings().thresholdNeg == 5.0);

    p.dispatch(Action::WindowNarrower, 0.0);  // 20..80 -> half 27 about 50
    CHECK(p.settings().windowLo == Approx(23.0));
    CHECK(p.settings().windowHi == Approx(77.0));
    for (int i = 0; i < 500; ++i) p.dispatch(Action::WindowNarrower, 0.0);
    CHECK(p.settings().windowHi - p.settings().windowLo == Approx(2e-3 * 100.0));
}

TEST_CASE("scene: M skips the modes the file cannot show, and O and C cycle the presets and tables", "[state][scene]") {
    FileFacts noStructural = tenStepFacts();
    noStructural.hasStructural = false;
    PlayerState p = midState(noStructural);
    p.dispatch(Action::NextMode, 0.0);
    CHECK(p.settings().mode == shared::kModeActivity);
    p.dispatch(Action::NextMode, 0.0);
    CHECK(p.settings().mode == shared::kModeCombined);
    p.dispatch(Action::PreviousMode, 0.0);
    CHECK(p.settings().mode == shared::kModeActivity);
    p.setMode(shared::kModeMip, 0.0);  // not in this file
    CHECK(p.settings().mode == shared::kModeActivity);
    CHECK(cycledMode(tenStepFacts(), shared::kModeMinIp, 1) == shared::kModeCombined);

    PlayerState q = midState();  // translucent, gray
    q.dispatch(Action::NextPreset, 0.0);
    CHECK(presetIndex(q.settings().tf) == 3);  // seed
    q.dispatch(Action::NextPreset, 0.0);
    CHECK(presetIndex(q.settings().tf) == 0);  // skin: wrapped
    q.dispatch(Action::PreviousPreset, 0.0);
    CHECK(presetIndex(q.settings().tf) == 3);
    q.editSettings().tf = parseTf("gauss:0.5,0.1");
    REQUIRE(presetIndex(q.settings().tf) == -1);
    q.dispatch(Action::PreviousPreset, 0.0);
    CHECK(presetIndex(q.settings().tf) == 3);

    q.dispatch(Action::PreviousLut, 0.0);
    CHECK(q.settings().lut.name == "bluegrn");
    q.dispatch(Action::NextLut, 0.0);
    CHECK(q.settings().lut.name == "gray");
}

TEST_CASE("scene: the cut-away plane needs a free clip plane, and a smaller volume puts it back through the centre", "[state][scene]") {
    PlayerState p = midState();
    p.editSettings().clips.assign(static_cast<size_t>(shared::kMaxClipPlanes), ClipPlane{{1.0, 0.0, 0.0}, 0.0});
    p.setCut(true, 0.0);
    CHECK_FALSE(p.cut());
    CHECK(p.message() == "the cut-away plane needs a free clip plane, and --clip gave all 8");
    p.clearMessage();
    p.editSettings().clips.clear();
    p.dispatch(Action::ToggleCut, 0.0);
    CHECK(p.cut());
    CHECK(p.message().empty());
    p.setCutDepth(150.0, 0.0);
    // A new file whose sphere does not reach the depth puts the plane back through the centre.
    p.adopt(tenStepFacts(), boldcast::app::test::midSettings(), 1.0);
    CHECK(p.cut());
    CHECK(p.cutDepth() == 0.0);
}

TEST_CASE("adaptive resolution: over budget it lowers the scale by 0.75 down to 0.25, judged every third frame", "[state][resolution]") {
    AdaptiveResolution r(50.0);
    CHECK(r.motionScale() == 1.0);
    CHECK(r.drawnScale() == 0.0);
    const auto frame = [&](double gpuMs) {
        r.judge();
        r.drawn(r.motionScale(), true, gpuMs);
    };
    frame(80.0);
    frame(80.0);
    frame(80.0);
    CHECK(r.motionScale() == 1.0);  // three frames drawn, none judged yet
    frame(80.0);
    CHECK(r.motionScale() == 0.75);
    CHECK(r.drawnScale() == 0.75);
    for (int i = 0; i < 2; ++i) frame(80.0);
    CHECK(r.motionScale() == 0.75);
    frame(80.0);
    frame(80.0);
    CHECK(r.motionScale() == 0.75 * 0.75);
    for (int i = 0; i < 40; ++i) frame(80.0);
    CHECK(r.motionScale() == AdaptiveResolution::kMinScale);
    CHECK(r.gpuMs() == 80.0);
}

TEST_CASE("adaptive resolution: it rises by 1/0.75 only while the frame would fit the budget at the higher scale", "[state][resolution]") {
    AdaptiveResolution r(50.0);
    const auto frame = [&](double gpuMs) {
        r.judge();
        r.drawn(r.motionScale(), true, gpuMs);
    };
    for (int i = 0; i < 4; ++i) frame(80.0);
    REQUIRE(r.motionScale() == 0.75);
    // 24 ms / 0.5625 = 42.7 ms is above 0.8 × 50: no rise.
    for (int i = 0; i < 10; ++i) frame(24.0);
    CHECK(r.motionScale() == 0.75);
    // 20 ms / 0.5625 = 35.6 ms fits: one rise, back to 1, and never above.
    for (int i = 0; i < 10; ++i) frame(20.0);
    CHECK(r.motionScale() == 1.0);
    // A frame without a timing (0) keeps the last one.
    r.drawn(1.0, true, 0.0);
    CHECK(r.gpuMs() == 20.0);
    // A still frame restarts the count: the next motion is judged after three frames again.
    r.drawn(1.0, false, 90.0);
    frame(90.0);
    frame(90.0);
    frame(90.0);
    CHECK(r.motionScale() == 1.0);
    frame(90.0);
    CHECK(r.motionScale() == 0.75);
}

TEST_CASE("adaptive resolution: moving frames at the motion's scale, once still one at full resolution, then idle", "[state][resolution]") {
    PlayerState p = midState(tenStepFacts(), 10.0);  // adopted (a change) at t = 0
    p.setFramebufferSize(800, 600, 0.0);
    CHECK(p.framebufferWidth() == 800);
    FramePlan plan{};
    for (int i = 0; i < 4; ++i) {
        p.changed(0.1 * i);
        plan = p.planFrame(0.1 * i);
        REQUIRE(plan.draw);
        REQUIRE(plan.moving);
        p.frameDrawn(plan, 30.0);  // over the 10 ms budget
    }
    CHECK(plan.scale == 0.75);
    CHECK(p.resolution().drawnScale() == 0.75);
    CHECK_FALSE(p.idle(0.35));
    // Within kStillSeconds of the last change and nothing new: no frame.
    plan = p.planFrame(0.35);
    CHECK_FALSE(plan.draw);
    // Still: one frame at full resolution, then nothing until a change.
    plan = p.planFrame(0.3 + kStillSeconds + 0.01);
    REQUIRE(plan.draw);
    CHECK_FALSE(plan.moving);
    CHECK(plan.scale == 1.0);
    p.frameDrawn(plan, 40.0);
    CHECK(p.idle(1.0));
    CHECK_FALSE(p.planFrame(1.0).draw);
    // The next motion starts at the scale the last one settled on.
    p.setFramebufferSize(1024, 600, 2.0);
    CHECK_FALSE(p.idle(2.0));
    plan = p.planFrame(2.0);
    CHECK(plan.draw);
    CHECK(plan.scale == 0.75);
    // Dragging or playing counts as moving long after the last change.
    p.frameDrawn(plan, 5.0);
    p.press(PointerButton::Left, 0.0, 0.0);
    CHECK(p.moving(100.0));
    p.release(PointerButton::Left);
    CHECK_FALSE(p.moving(100.0));
    p.togglePlay(100.0);
    CHECK(p.moving(200.0));
}

TEST_CASE("window: I turns the annotations off and on, on at start, without redrawing the volume", "[state][annotation]") {
    PlayerState p = midState();
    CHECK(p.showAnnotations());
    p.setFramebufferSize(64, 48, 0.0);
    // Still, drawn once at full resolution: nothing more to draw.
    REQUIRE(p.planFrame(1.0).draw);
    p.frameDrawn({true, false, 1.0}, 1.0);
    REQUIRE_FALSE(p.planFrame(2.0).draw);
    REQUIRE(p.key(Key::I, false, false, 2.0));
    CHECK_FALSE(p.showAnnotations());
    // The annotations are drawn over the volume, which stays as it is.
    CHECK_FALSE(p.planFrame(2.1).draw);
    CHECK(p.idle(2.1));
    CHECK_FALSE(p.key(Key::I, false, true, 2.2));  // a held key toggles once
    CHECK_FALSE(p.showAnnotations());
    REQUIRE(p.key(Key::I, true, false, 2.3));  // Shift or not
    CHECK(p.showAnnotations());
}
