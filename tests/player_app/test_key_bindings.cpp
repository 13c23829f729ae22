// The one binding table: every key reaches its action and each action does what its
// description says, no two bindings share a key and Shift state, and docs/player.md
// lists exactly the table.
#include <catch2/catch.hpp>

#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include "app/key_bindings.h"
#include "app/player_state.h"
#include "state_fixture.h"
#include "test_paths.h"

using namespace boldcast;
using namespace boldcast::app;
using boldcast::app::test::midState;
using boldcast::app::test::snapshot;

namespace {

// The Shift states a binding answers to.
std::vector<bool> shiftsOf(const KeyBinding& b) {
    if (b.shift == Shift::Any) return {false, true};
    return {b.shift == Shift::On};
}

// What `action` must have done to the mid-range state `before` (midState at step 3 of
// 10, TR 2 s, thresholds 1 and 2, window 20..80, translucent, gray, camera turned 30°).
void checkEffect(Action action, const PlayerState& before, PlayerState& after) {
    const RenderSettings& b = before.settings();
    const RenderSettings& a = after.settings();
    switch (action) {
        case Action::TogglePlay: CHECK(after.playing() != before.playing()); return;
        case Action::StepBack: CHECK(a.time == b.time - 1); return;
        case Action::StepForward: CHECK(a.time == b.time + 1); return;
        case Action::FirstStep: CHECK(a.time == 0); return;
        case Action::LastStep: CHECK(a.time == 9); return;
        case Action::ToggleLoop: CHECK(after.loop() != before.loop()); return;
        case Action::Slower: CHECK(after.playbackRate() == before.playbackRate() / 1.25); return;
        case Action::Faster: CHECK(after.playbackRate() == before.playbackRate() * 1.25); return;
        case Action::RealTr:
            CHECK(after.atRealTr());
            CHECK(after.playbackRate() == 0.5);
            return;
        case Action::ThresholdsUp:
            CHECK(a.thresholdPos == Approx(b.thresholdPos * 1.1));
            CHECK(a.thresholdNeg == Approx(b.thresholdNeg * 1.1));
            return;
        case Action::ThresholdsDown:
            CHECK(a.thresholdPos == Approx(b.thresholdPos / 1.1));
            CHECK(a.thresholdNeg == Approx(b.thresholdNeg / 1.1));
            return;
        case Action::ActivityOpacityUp: CHECK(a.activityOpacity == b.activityOpacity + 0.25); return;
        case Action::ActivityOpacityDown: CHECK(a.activityOpacity == b.activityOpacity - 0.25); return;
        case Action::WindowNarrower:
            CHECK(a.windowHi - a.windowLo == Approx((b.windowHi - b.windowLo) * 0.9));
            CHECK(a.windowHi + a.windowLo == Approx(b.windowHi + b.windowLo));
            return;
        case Action::WindowWider:
            CHECK(a.windowHi - a.windowLo == Approx((b.windowHi - b.windowLo) / 0.9));
            CHECK(a.windowHi + a.windowLo == Approx(b.windowHi + b.windowLo));
            return;
        case Action::StepFiner: CHECK(a.step == b.step / 1.25); return;
        case Action::StepCoarser: CHECK(a.step == b.step * 1.25); return;
        case Action::ZoomIn: CHECK(a.camera.zoom == Approx(b.camera.zoom * 1.1)); return;
        case Action::ZoomOut: CHECK(a.camera.zoom == Approx(b.camera.zoom / 1.1)); return;
        case Action::NextMode: CHECK(a.mode == shared::kModeStructural); return;
        case Action::PreviousMode: CHECK(a.mode == shared::kModeMinIp); return;
        case Action::NextLut: CHECK(a.lut.name == "nih"); return;
        case Action::PreviousLut: CHECK(a.lut.name == "bluegrn"); return;
        case Action::NextPreset: CHECK(a.tf.description.rfind("seed (", 0) == 0); return;
        case Action::PreviousPreset: CHECK(a.tf.description.rfind("brain (", 0) == 0); return;
        case Action::ToggleBlend: CHECK(a.blend == shared::kBlendActivityOverAnatomy); return;
        case Action::ToggleSkip: CHECK(a.skip != b.skip); return;
        case Action::ToggleErt: CHECK(a.useErt != b.useErt); return;
        case Action::ToggleReuse: CHECK(a.reuse != b.reuse); return;
        case Action::ToggleCut: CHECK(after.cut() != before.cut()); return;
        case Action::ToggleProjection: CHECK(a.camera.perspective != b.camera.perspective); return;
        case Action::NextStereo: CHECK(after.stereo().layout == StereoLayout::SideBySide); return;
        case Action::ResetView: CHECK(a.camera.azimuthDeg == 0.0); return;
        case Action::Screenshot: CHECK(after.takeScreenshotRequest()); return;
        case Action::TogglePanel: CHECK(after.showPanel() != before.showPanel()); return;
        case Action::ToggleHelp: CHECK(after.showHelp() != before.showHelp()); return;
        case Action::ToggleAnnotations: CHECK(after.showAnnotations() != before.showAnnotations()); return;
        case Action::Quit: CHECK(after.quitRequested()); return;
    }
    FAIL("an action without a check");
}

std::string readFile(const std::string& path) {
    std::ifstream in(path);
    REQUIRE(in.good());
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

}  // namespace

TEST_CASE("key bindings: every key, with each Shift state it takes, dispatches its action", "[keys]") {
    for (const KeyBinding& binding : keyBindings()) {
        for (const bool shift : shiftsOf(binding)) {
            INFO(inputName(binding, false) << (shift ? " with Shift" : "") << ": " << binding.description);
            REQUIRE(findKeyBinding(binding.key, shift) == &binding);
            const PlayerState before = midState();
            PlayerState byKey = midState();
            REQUIRE(byKey.key(binding.key, shift, false, 1.0));
            PlayerState byAction = midState();
            byAction.dispatch(binding.action, 1.0);
            CHECK(snapshot(byKey) == snapshot(byAction));
            checkEffect(binding.action, before, byKey);
            // A held key repeats the steps, not the toggles.
            PlayerState repeated = midState();
            CHECK(repeated.key(binding.key, shift, true, 1.0) == binding.repeats);
            if (!binding.repeats) CHECK(snapshot(repeated) == snapshot(before));
        }
    }
}

TEST_CASE("key bindings: no two bindings share a key and Shift state, and every action and button has one", "[keys]") {
    std::set<std::pair<int, bool>> taken;
    std::set<int> actions;
    for (const KeyBinding& b : keyBindings()) {
        for (const bool shift : shiftsOf(b)) {
            INFO(inputName(b, false) << (shift ? " with Shift" : ""));
            CHECK(taken.insert({static_cast<int>(b.key), shift}).second);
        }
        actions.insert(static_cast<int>(b.action));
    }
    CHECK(actions.size() == static_cast<size_t>(Action::Quit) + 1);
    // Shift picks the other half of a pair.
    for (const Key k : {Key::A, Key::W, Key::M, Key::C, Key::O}) {
        INFO(keyName(k));
        REQUIRE(findKeyBinding(k, false));
        REQUIRE(findKeyBinding(k, true));
        CHECK(findKeyBinding(k, false)->shift == Shift::Off);
        CHECK(findKeyBinding(k, true)->shift == Shift::On);
    }

    std::set<int> buttons;
    for (const PointerBinding& b : pointerBindings()) CHECK(buttons.insert(static_cast<int>(b.button)).second);
    for (const PointerButton button : {PointerButton::Left, PointerButton::Right, PointerButton::Middle})
        CHECK(findPointerBinding(button) != nullptr);
    CHECK(findPointerBinding(PointerButton::Left)->action == DragAction::Orbit);
    CHECK(findPointerBinding(PointerButton::Right)->action == DragAction::Pan);
    CHECK(findPointerBinding(PointerButton::Middle)->action == DragAction::Pan);
}

TEST_CASE("key bindings: names for the overlay and the docs", "[keys]") {
    const KeyBinding* shiftA = findKeyBinding(Key::A, true);
    REQUIRE(shiftA);
    CHECK(inputName(*shiftA, false) == "Shift+A");
    CHECK(inputName(*shiftA, true) == "Shift+`A`");
    CHECK(inputName(*findKeyBinding(Key::Space, false), true) == "Space");
    CHECK(inputName(*findKeyBinding(Key::LeftBracket, true), true) == "`[`");
    CHECK(inputName(*findKeyBinding(Key::Escape, false), false) == "Esc");
    const std::string md = keyBindingsMarkdown();
    CHECK(md.rfind("| input | action |\n|---|---|\n| left drag | orbit: ", 0) == 0);
    CHECK(md.find("\n| scroll | zoom in / out (x1.1 a notch) |\n") != std::string::npos);
    CHECK(md.find("\n| Shift+`W` | structural window wider (/0.9 about its centre) |\n") != std::string::npos);
    const std::string last = "\n| Esc | quit |\n";
    CHECK(md.compare(md.size() - last.size(), last.size(), last) == 0);
}

TEST_CASE("key bindings: docs/player.md's input table is exactly keyBindingsMarkdown()", "[keys][docs]") {
    const std::string docs = readFile(boldcast::test::sourceDir() + "/docs/player.md");
    const std::string header = "| input | action |\n";
    const size_t at = docs.find(header);
    REQUIRE(at != std::string::npos);
    CHECK(docs.find(header, at + 1) == std::string::npos);
    // The table: the header and every line after it that starts with '|'.
    size_t end = at;
    while (end < docs.size() && docs[end] == '|') {
        const size_t nl = docs.find('\n', end);
        end = nl == std::string::npos ? docs.size() : nl + 1;
    }
    const std::string table = docs.substr(at, end - at), expected = keyBindingsMarkdown();
    // On a mismatch, the table to paste into the docs, unwrapped.
    if (table != expected) std::cout << "docs/player.md's input table should read:\n\n" << expected << "\n";
    CHECK(table == expected);
}
