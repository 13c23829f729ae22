// The player's one table of key and pointer bindings. It drives the key handling
// (the GLFW callback translates its key to a Key and dispatches the bound Action on
// PlayerState), the help overlay lists it, and keyBindingsMarkdown() is the table in
// docs/player.md (tests/player_app checks that the two agree, and prints the table
// when they do not).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace boldcast::app {

// The keys the player binds, by what they type (GLFW's = and keypad + are both Plus).
enum class Key {
    Space, Left, Right, Up, Down, Home, End, Tab, Escape, F12,
    LeftBracket, RightBracket, Comma, Period, Plus, Minus,
    A, B, C, E, H, K, L, M, O, P, Q, R, S, T, W, X,
    I,  // after X: the web page's key indices (web/js/gestures.js) follow this order
    V,
    U,
};

// The state of Shift a binding needs; other modifiers are not looked at.
enum class Shift { Any, Off, On };

enum class Action {
    TogglePlay, StepBack, StepForward, FirstStep, LastStep, ToggleLoop, Slower, Faster, RealTr,
    ThresholdsUp, ThresholdsDown, ActivityOpacityUp, ActivityOpacityDown, WindowNarrower, WindowWider,
    StepFiner, StepCoarser, ZoomIn, ZoomOut, NextMode, PreviousMode, NextLut, PreviousLut,
    NextPreset, PreviousPreset, ToggleBlend, ToggleSkip, ToggleErt, ToggleReuse, ToggleCut, ToggleProjection, NextStereo,
    ResetView, Screenshot, TogglePanel, ToggleHelp, ToggleAnnotations, Quit,
};

struct KeyBinding {
    Key key;
    Shift shift;
    Action action;
    bool repeats;  // acts again while held (keys that step a value); toggles do not
    const char* description;
};

enum class PointerButton { Left, Right, Middle };
enum class DragAction { Orbit, Pan };

struct PointerBinding {
    PointerButton button;
    DragAction action;
    const char* description;
};

const std::vector<KeyBinding>& keyBindings();
const std::vector<PointerBinding>& pointerBindings();
// What a scroll notch does (the wheel is not a button, so it has no binding of its own).
extern const char* const kScrollDescription;

// The binding of `key` with Shift held or not, or nullptr when it has none.
const KeyBinding* findKeyBinding(Key key, bool shift);
const PointerBinding* findPointerBinding(PointerButton button);

// How the help overlay and the docs name a key ("A", "Space", "[") and a binding's
// input ("Shift+A"); the docs put a one-character key in backticks.
const char* keyName(Key key);
std::string inputName(const KeyBinding& binding, bool markdown);
const char* pointerName(PointerButton button);

// Every input as a row (input name, description) in the order the help overlay and the
// docs list them: the pointer rows, the scroll row, then the key rows in the table's order.
void forEachInputRow(bool markdown, const std::function<void(const std::string& input, const char* description)>& row);

// The docs/player.md table of every input: a header, the pointer rows, the scroll row,
// then the key rows in the table's order, one line each ending in a newline.
std::string keyBindingsMarkdown();

}  // namespace boldcast::app
