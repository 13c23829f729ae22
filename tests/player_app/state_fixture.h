// A PlayerState with a file's facts adopted, every value in the middle of its range
// (so that each key has something to change), and a text snapshot of everything the
// keys can change, to compare states by.
#pragma once

#include <sstream>
#include <string>

#include "app/player_state.h"
#include "boldcast/lut.h"
#include "boldcast/transfer.h"

namespace boldcast::app::test {

// Ten steps at a TR of 2 s, a structural value range 0..100, activity up to 5 with
// prep's floor at 0.5.
inline FileFacts tenStepFacts() {
    FileFacts f;
    f.steps = 10;
    f.hasStructural = true;
    f.trSeconds = 2.0;
    f.valueLo = 0.0f;
    f.valueHi = 100.0f;
    f.posMax = 5.0f;
    f.negMax = 5.0f;
    f.floorThreshold = 0.5f;
    f.centre = {0.0, 0.0, 0.0};
    f.radius = 100.0;
    return f;
}

inline RenderSettings midSettings() {
    RenderSettings s;
    s.windowLo = 20.0;
    s.windowHi = 80.0;
    s.thresholdPos = 1.0;
    s.thresholdNeg = 2.0;
    s.tf = presetTf("translucent");
    s.lut = builtinLut("gray");
    s.time = 3;
    return s;
}

// Adopted at t = 0 s with the camera turned away from home (so a reset shows).
inline PlayerState midState(const FileFacts& facts = tenStepFacts(), double frameBudgetMs = 50.0) {
    PlayerState state(RenderSettings{}, 0.0, frameBudgetMs);
    state.adopt(facts, midSettings(), 0.0);
    state.editSettings().camera.azimuthDeg = 30.0;
    return state;
}

inline std::string snapshot(const PlayerState& p) {
    const RenderSettings& s = p.settings();
    const Camera& c = s.camera;
    std::ostringstream o;
    o.precision(17);
    o << "time " << s.time << " playing " << p.playing() << " loop " << p.loop() << " rate " << p.playbackRate() << " realTr "
      << p.atRealTr() << " | mode " << s.mode << " blend " << s.blend << " tf " << s.tf.description << " lut " << s.lut.name
      << " window " << s.windowLo << ".." << s.windowHi << " thresholds " << s.thresholdPos << "," << s.thresholdNeg
      << " gain " << s.activityOpacity << " step " << s.step << " skip " << s.skip << " ert " << s.useErt << " | camera "
      << c.azimuthDeg << "," << c.elevationDeg << " zoom " << c.zoom << " pan " << c.panX << "," << c.panY << " perspective "
      << c.perspective << " stereo " << stereoLayoutName(p.stereo().layout) << "," << p.stereo().eyeSeparationMm << " | cut " << p.cut() << " panel " << p.showPanel() << " help " << p.showHelp() << " annotations "
      << p.showAnnotations() << " quit "
      << p.quitRequested();
    return o.str();
}

}  // namespace boldcast::app::test
