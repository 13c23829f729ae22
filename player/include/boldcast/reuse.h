// Frame-to-frame reuse at a still view, for every backend: what the next time step
// can change, so that a frame redraws only that and keeps the rest of the last one.
//
// Two rules, both exact (each frame the same bytes as a full redraw):
//  - A pixel can change between steps a and b only if its ray passes through a cell
//    whose activity bit is set at a or at b (SkipGrid's rule: a sample in a cell
//    without it has no visible activity, so its colour is the structure's alone,
//    the same at both steps); more finely, only if it passes where activity is
//    visible at a or b. changedRects() bounds the first on screen (the projected
//    reach of every brick visible at a or b), visibleActivityRects() the second
//    (the projected reach of the functional voxels at or above the threshold).
//  - Along a ray, every sample before the first cell where activity is visible at
//    any step of the run (the union bounds) composites the same at every step: a
//    backend caches each pixel's composite there (colour, transmittance and the
//    lattice index to resume from) and marches only from it.
#pragma once

#include <cstdint>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"
#include "boldcast/render_shared.h"

namespace boldcast {

// Whether two resolved settings draw the same picture at the same time step: every
// field but `time` (and `reuse`, which changes no pixel) is the same.
bool sameView(const RenderSettings& a, const RenderSettings& b);

// Pixels [x0, x1) × [y0, y1) of a frame (row 0 at the top).
struct ScreenRect {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    bool empty() const { return x1 <= x0 || y1 <= y0; }
};

// Where on screen (pixel coordinates of the rays' frame, pixel centres at integers)
// the brick-index-space point p lies; false when it is not in front of the eye.
bool projectPoint(const shared::ViewRays& rays, const double p[3], double& px, double& py);

// The rectangles of a width × height frame that rays through the reach of a brick
// flagged (non-zero) in `bricksA` or `bricksB` (activityBricks of two steps, one per
// brick of the file) can cover: each brick's box widened by the skip cell a sample's
// activity bit comes from (cellSize voxels, SkipGrid::cellSize) and one voxel for
// rounding, projected, and a pixel added around. A box the eye is inside or behind
// covers the whole frame. Clipped to the frame; empty rectangles are left out.
std::vector<ScreenRect> changedRects(const BcvFile& file, const shared::ViewRays& rays, int width, int height, int cellSize,
                                    const std::vector<uint8_t>& bricksA, const std::vector<uint8_t>& bricksB);

// Finer, from the step's activity itself: the rectangles that rays through a sample of
// visible activity can cover. A trilinear sample is a convex combination of its eight
// functional voxels, so it reaches a threshold only within one voxel (on each axis) of
// a voxel whose |value| reaches the lower threshold; each such voxel has its box
// (i − 1, i + 1)³ (functional index space, a little wider for rounding)
// mapped to the brick grid and projected as changedRects does. `voxels` are the step's
// decoded values (BcvFile::stepVolume: int16, or int8 for BcvActivityType::Int8) and
// `scale` its StepInfo scale; the frame is resolved.width × resolved.height.
std::vector<ScreenRect> visibleActivityRects(const BcvFile& file, const RenderSettings& resolved, const shared::ViewRays& rays,
                                            const uint8_t* voxels, float scale);

// The union of `rects` as a width × height mask (1 inside), and the pixels set.
int64_t rectMask(const std::vector<ScreenRect>& rects, int width, int height, std::vector<uint8_t>& mask);

}  // namespace boldcast
