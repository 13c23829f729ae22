// What every backend derives from the render settings once per frame, in one
// place so that the CPU renderer and the GL shaders march the same rays over the
// same tables: the settings with their defaults resolved against the file, the
// rays of the camera in the brick grid's index space, the clip planes there, and
// the classification tables.
#pragma once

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

// A clip plane in brick index space: points p with dot(n, p) <= c are kept.
struct IndexPlane {
    float n[3];
    float c;
};

// The camera's rays in brick index space (voxel centres at integers; |d| = 1
// voxel per unit of t), affine in the pixel. For pixel (px, py), with row 0 at
// the top: u = px·uScale + uOffset, v = py·vScale + vOffset (pixel centres), and
// q = base + u·du + v·dv is the ray's direction before normalisation
// (perspective, origin `eye`) or its origin (orthographic, direction `dir`).
// Computed in double, handed over in float: both backends start from these
// exact floats.
struct ViewRays {
    float base[3], du[3], dv[3];
    float eye[3], dir[3];
    bool perspective = true;
    float uScale = 0, uOffset = 0, vScale = 0, vOffset = 0;
    float boxHi[3];  // the volume box is [-0.5, boxHi] on each axis
    std::vector<IndexPlane> planes;
    bool hasFunc = false;
    float toFunc[3][4];  // brick index -> functional index (affine)
};
ViewRays viewRays(const BcvFile& file, const RenderSettings& resolved);

// The frame's tables over the window-normalised value, colours in [0, 1]: the
// structural part's step-corrected opacity α with its colour premultiplied by it
// (α·r, α·g, α·b, α), the structural LUT (for MIP/MinIP) and the activity maps.
struct FrameTables {
    float structural[shared::kTfSize][4];
    float lut[shared::kTfSize][3], pos[shared::kTfSize][3], neg[shared::kTfSize][3];
};
void frameTables(const RenderSettings& resolved, FrameTables& out);

}  // namespace boldcast
