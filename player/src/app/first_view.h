// What a newcomer sees on opening the player: a window of a useful size, the panel in
// a column beside the volume, and for a run with activity a scene in which the activity
// shows at once (the README's cut-away picture, found for any file), rather than
// `boldcast render`'s defaults (a translucent, additive head). Plain C++ over the render
// core, so that tests check it without a window (tests/player_app).
#pragma once

#include <utility>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"

namespace boldcast::app {

inline constexpr double kFirstViewAzimuthDeg = 60.0;    // oblique: the side of the activity, and the face
inline constexpr double kFirstViewElevationDeg = 15.0;

struct FirstView {
    RenderSettings scene;
    bool cut = false;         // the cut-away plane (PlayerState::setCut) on
    double cutDepthMm = 0.0;  // at this depth (PlayerState::setCutDepth)
};

// `scene` (the command line's) with the first view's look for `file`: the time step of
// the run's strongest positive activity (else its strongest negative), the camera
// kFirstViewAzimuthDeg to the side of that step's peak voxel and kFirstViewElevationDeg
// above, the brain opacity preset, activity over anatomy, and the cut-away plane through
// the peak, facing the viewer. A file without activity keeps `scene` as it is.
FirstView firstView(const BcvFile& file, const RenderSettings& scene);

// The window's starting size (screen units): 85% of the screen's work area, at least
// 640 × 480; 1280 × 800 when the work area is unknown (0 × 0).
std::pair<int, int> firstWindowSize(int workWidth, int workHeight);

// The panel docked in a column at the window's left, the volume beside it, in
// framebuffer pixels: the panel `panelWidth` wide (at most 40% of the window; 0 when
// hidden), the volume from volumeX to the right edge.
struct WindowLayout {
    int panelWidth = 0;
    int volumeX = 0, volumeWidth = 0;
};
WindowLayout windowLayout(int framebufferWidth, int panelWidth, bool panelShown);

}  // namespace boldcast::app
