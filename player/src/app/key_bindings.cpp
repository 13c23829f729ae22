#include "key_bindings.h"

#include <cstring>

namespace boldcast::app {

// Plain ASCII: the panel's built-in font has no arrows or dashes.
const std::vector<KeyBinding>& keyBindings() {
    static const std::vector<KeyBinding> table = {
        {Key::Space, Shift::Any, Action::TogglePlay, false,
         "play / pause (at the end of a run that does not loop, play starts again at step 0)"},
        {Key::Left, Shift::Any, Action::StepBack, true, "one time step back (pauses; wraps to the last step when looping)"},
        {Key::Right, Shift::Any, Action::StepForward, true, "one time step forward (pauses; wraps to step 0 when looping)"},
        {Key::Home, Shift::Any, Action::FirstStep, false, "first time step (pauses)"},
        {Key::End, Shift::Any, Action::LastStep, false, "last time step (pauses)"},
        {Key::L, Shift::Any, Action::ToggleLoop, false, "loop on / off (on at start)"},
        {Key::LeftBracket, Shift::Any, Action::Slower, true, "playback slower (/1.25, down to 0.05 steps per second)"},
        {Key::RightBracket, Shift::Any, Action::Faster, true, "playback faster (x1.25, up to 1000 steps per second)"},
        {Key::T, Shift::Any, Action::RealTr, false, "playback at the run's real TR again"},
        {Key::Up, Shift::Any, Action::ThresholdsUp, true,
         "both activity thresholds higher (x1.1, up to just above the run's strongest activity)"},
        {Key::Down, Shift::Any, Action::ThresholdsDown, true, "both activity thresholds lower (/1.1, never below prep's floor)"},
        {Key::A, Shift::Off, Action::ActivityOpacityUp, true, "activity opacity gain up by 0.25 (up to 4)"},
        {Key::A, Shift::On, Action::ActivityOpacityDown, true, "activity opacity gain down by 0.25 (down to 0)"},
        {Key::W, Shift::Off, Action::WindowNarrower, true, "structural window narrower (x0.9 about its centre)"},
        {Key::W, Shift::On, Action::WindowWider, true, "structural window wider (/0.9 about its centre)"},
        {Key::Comma, Shift::Any, Action::StepFiner, true, "sample step finer (/1.25, down to 0.05 voxels)"},
        {Key::Period, Shift::Any, Action::StepCoarser, true, "sample step coarser (x1.25, up to 8 voxels)"},
        {Key::Plus, Shift::Any, Action::ZoomIn, true, "zoom in (x1.1; the = key and the keypad's + too)"},
        {Key::Minus, Shift::Any, Action::ZoomOut, true, "zoom out (/1.1; the keypad's - too)"},
        {Key::M, Shift::Off, Action::NextMode, false, "next render mode (modes the file cannot show are skipped)"},
        {Key::M, Shift::On, Action::PreviousMode, false, "previous render mode"},
        {Key::C, Shift::Off, Action::NextLut, false, "next structural colour table"},
        {Key::C, Shift::On, Action::PreviousLut, false, "previous structural colour table"},
        {Key::O, Shift::Off, Action::NextPreset, false, "next opacity preset: skin, brain, translucent, seed"},
        {Key::O, Shift::On, Action::PreviousPreset, false, "previous opacity preset"},
        {Key::B, Shift::Any, Action::ToggleBlend, false, "blend: additive / activity over anatomy"},
        {Key::K, Shift::Any, Action::ToggleSkip, false, "empty-space skipping on / off (the image does not change; the speed does)"},
        {Key::E, Shift::Any, Action::ToggleErt, false, "early ray termination on / off"},
        {Key::U, Shift::Any, Action::ToggleReuse, false,
         "reuse at a still view on / off: playing, redraw only what the time step changes (the image does not change; the speed does)"},
        {Key::X, Shift::Any, Action::ToggleCut, false, "cut-away plane on / off"},
        {Key::P, Shift::Any, Action::ToggleProjection, false, "perspective / orthographic"},
        {Key::V, Shift::Any, Action::NextStereo, false,
         "stereo pair: off, side by side, top-bottom, red-cyan anaglyph (perspective only: P turns it off)"},
        {Key::R, Shift::Any, Action::ResetView, false, "reset the view to the starting camera (the command line's, or the first view's)"},
        {Key::S, Shift::Any, Action::Screenshot, false, "screenshot (a PNG in the current directory)"},
        {Key::F12, Shift::Any, Action::Screenshot, false, "screenshot, as S"},
        {Key::Tab, Shift::Any, Action::TogglePanel, false, "show / hide the panel"},
        {Key::H, Shift::Any, Action::ToggleHelp, false, "show / hide the help overlay (this list)"},
        {Key::I, Shift::Any, Action::ToggleAnnotations, false,
         "annotations on / off: colour bar with thresholds and units, time stamp, orientation letters (on at start)"},
        {Key::Q, Shift::Any, Action::Quit, false, "quit"},
        {Key::Escape, Shift::Any, Action::Quit, false, "quit"},
    };
    return table;
}

const std::vector<PointerBinding>& pointerBindings() {
    static const std::vector<PointerBinding> table = {
        {PointerButton::Left, DragAction::Orbit,
         "orbit: right / left turns the azimuth (the surface under the pointer follows it), up / down the elevation "
         "(-89.9 to 89.9 degrees)"},
        {PointerButton::Right, DragAction::Pan, "pan (the image follows the pointer)"},
        {PointerButton::Middle, DragAction::Pan, "pan, as the right button"},
    };
    return table;
}

const char* const kScrollDescription = "zoom in / out (x1.1 a notch)";

const KeyBinding* findKeyBinding(Key key, bool shift) {
    for (const KeyBinding& b : keyBindings())
        if (b.key == key && (b.shift == Shift::Any || (b.shift == Shift::On) == shift)) return &b;
    return nullptr;
}

const PointerBinding* findPointerBinding(PointerButton button) {
    for (const PointerBinding& b : pointerBindings())
        if (b.button == button) return &b;
    return nullptr;
}

const char* keyName(Key key) {
    switch (key) {
        case Key::Space: return "Space";
        case Key::Left: return "Left";
        case Key::Right: return "Right";
        case Key::Up: return "Up";
        case Key::Down: return "Down";
        case Key::Home: return "Home";
        case Key::End: return "End";
        case Key::Tab: return "Tab";
        case Key::Escape: return "Esc";
        case Key::F12: return "F12";
        case Key::LeftBracket: return "[";
        case Key::RightBracket: return "]";
        case Key::Comma: return ",";
        case Key::Period: return ".";
        case Key::Plus: return "+";
        case Key::Minus: return "-";
        case Key::A: return "A";
        case Key::B: return "B";
        case Key::C: return "C";
        case Key::E: return "E";
        case Key::H: return "H";
        case Key::I: return "I";
        case Key::K: return "K";
        case Key::L: return "L";
        case Key::M: return "M";
        case Key::O: return "O";
        case Key::P: return "P";
        case Key::Q: return "Q";
        case Key::R: return "R";
        case Key::S: return "S";
        case Key::T: return "T";
        case Key::U: return "U";
        case Key::V: return "V";
        case Key::W: return "W";
        case Key::X: return "X";
    }
    return "?";
}

std::string inputName(const KeyBinding& binding, bool markdown) {
    const char* name = keyName(binding.key);
    std::string key = markdown && std::strlen(name) == 1 ? std::string("`") + name + "`" : std::string(name);
    return binding.shift == Shift::On ? "Shift+" + key : key;
}

const char* pointerName(PointerButton button) {
    switch (button) {
        case PointerButton::Left: return "left drag";
        case PointerButton::Right: return "right drag";
        case PointerButton::Middle: return "middle drag";
    }
    return "?";
}

void forEachInputRow(bool markdown, const std::function<void(const std::string& input, const char* description)>& row) {
    for (const PointerBinding& b : pointerBindings()) row(pointerName(b.button), b.description);
    row("scroll", kScrollDescription);
    for (const KeyBinding& b : keyBindings()) row(inputName(b, markdown), b.description);
}

std::string keyBindingsMarkdown() {
    std::string md = "| input | action |\n|---|---|\n";
    forEachInputRow(true, [&](const std::string& input, const char* description) { md += "| " + input + " | " + description + " |\n"; });
    return md;
}

}  // namespace boldcast::app
