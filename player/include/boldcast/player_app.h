// boldcast-player: the interactive GLFW window (orbit, playback, sliders) and the
// offscreen mode that renders the same orbit/time sequence as `boldcast render`
// through GL, for tests and benchmarks.
#pragma once

#include <string>

#include "boldcast/raycast.h"
#include "boldcast/stereo.h"

namespace boldcast {

struct PlayerOptions {
    std::string input;          // .bcv to open (interactive: may be empty, then drop a file on the window)
    RenderSettings scene;       // the scene options shared with `boldcast render` (width/height: the image size)
    StereoSettings stereo;      // --stereo, --eye-separation (interactive: the starting pair; V and the panel change it)
    // Interactive: the window's starting size in screen units; 0 × 0 (no --size): most of
    // the screen (firstWindowSize). The volume is drawn at the size of its part of the window.
    int windowWidth = 0, windowHeight = 0;
    // Interactive: open the file at its first view (app/first_view.h) rather than at
    // `scene`: set when the command line gives no option of the scene's look.
    bool firstView = false;
    // Offscreen: render `frames` frames (the camera orbiting `orbitDeg` degrees over
    // them, the time advancing `timeStep` steps per frame, as `boldcast render`
    // does) into a hidden window, write them as DIR/frame_%04d.png when outDir is
    // set, and the stats JSON (render's keys plus "renderer") when statsJson is set.
    bool offscreen = false;
    int frames = 1;
    double orbitDeg = 0.0;
    int timeStep = 0;
    std::string outDir, statsJson;
    double activityBudgetMB = 512.0;  // see GlOptions
    // Playback rate in time steps per second; 0: the run's real TR.
    double playbackRate = 0.0;
    // Interactive: while the view moves, a frame whose GPU time exceeds this budget
    // lowers the render resolution (refined again when the view is still).
    double frameBudgetMs = 50.0;
};

// Runs the player; returns the process exit status. Throws boldcast::Error
// (GlError when the context is too old) with a message for the user.
int runPlayer(const PlayerOptions& options);

}  // namespace boldcast
