// What every backend derives from the render settings once per frame, in one
// place so that the CPU renderer and the GL shaders march the same rays over the
// same tables: the settings with their defaults resolved against the file, the
// rays of the camera in the brick grid's index space, the clip planes there, and
// the classification tables.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"
#include "boldcast/render_shared.h"

namespace boldcast {

using shared::kMaxClipPlanes;

// The settings with every default resolved against the file (window, TF, LUTs,
// thresholds), validated by checkSettings() and against the file: SettingsErrors
// name the field and the value.
RenderSettings resolveSettings(const BcvFile& file, const RenderSettings& settings);

// The camera's rays in brick index space (render_shared.h): computed in double,
// handed over in float, so that both backends start from these exact floats.
using shared::ViewRays;
ViewRays viewRays(const BcvFile& file, const RenderSettings& resolved);

// More lattice steps than any ray through a brick grid of these dims has at this step
// (voxels): firstSample's bound.
int maxLatticeSteps(const std::array<int64_t, 3>& dims, double step);

// The per-frame scalars both backends' loops read (the CPU's Frame, the GL's uniform
// block), derived once here from resolved settings so that the two cannot differ.
struct FrameScalars {
    float winLo, winInv;     // the structural window's low end and 1 / its width
    float thrPos, thrNeg;    // activity thresholds
    float dt, invDt;         // the sample step (voxels) and its inverse
    float ert;               // early-termination opacity (shared::kErtOff when off)
    float actGain;           // the activity-opacity gain
    int maxSteps;            // maxLatticeSteps of the brick grid
};
FrameScalars frameScalars(const RenderSettings& resolved, const std::array<int64_t, 3>& brickDims);

// The frame's tables over the window-normalised value, colours in [0, 1]: the
// structural part's step-corrected opacity α with its colour premultiplied by it
// (α·r, α·g, α·b, α), the structural LUT (for MIP/MinIP) and the activity maps.
struct FrameTables {
    float structural[shared::kTfSize][4];
    float lut[shared::kTfSize][3], pos[shared::kTfSize][3], neg[shared::kTfSize][3];
};
void frameTables(const RenderSettings& resolved, FrameTables& out);

}  // namespace boldcast
