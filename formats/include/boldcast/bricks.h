// Bricks for empty-space skipping: min/max of a volume per brick (with the
// 1-voxel apron that makes the range bound every trilinear sample inside the
// brick), the min-max octree above them, and conservative activity bounds for
// bricks of one grid seen through another grid's affine.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "boldcast/bcv_layout.h"
#include "boldcast/volume.h"

namespace boldcast {

struct BrickGrid {
    std::array<int64_t, 3> volumeDims{};
    int brickSize = 16;
    std::array<int64_t, 3> bricks{};  // ceil(volumeDims / brickSize)

    BrickGrid() = default;
    BrickGrid(const std::array<int64_t, 3>& dims, int brickSize);
    uint64_t count() const {
        return static_cast<uint64_t>(bricks[0]) * static_cast<uint64_t>(bricks[1]) * static_cast<uint64_t>(bricks[2]);
    }
    uint64_t index(int64_t bx, int64_t by, int64_t bz) const {
        return static_cast<uint64_t>(bx + bricks[0] * (by + bricks[1] * bz));
    }
    // Voxels whose values a trilinear sample inside brick (bx,by,bz) can read:
    // [lo, hi] inclusive per axis, the brick plus one voxel each side, clamped.
    void apronRange(int64_t bx, int64_t by, int64_t bz, std::array<int64_t, 3>& lo, std::array<int64_t, 3>& hi) const;
};

// Level 0 of the min-max octree over quantized voxels (uint8 or uint16).
std::vector<bcv::MinMax16> brickMinMax(const uint8_t* voxels, const BrickGrid& grid);
std::vector<bcv::MinMax16> brickMinMax(const uint16_t* voxels, const BrickGrid& grid);

// The octree: levels[0] is the bricks; each next level halves the brick counts
// (rounding up) until one node remains. dims[L] are the node counts.
struct MinMaxOctree {
    int brickSize = 16;
    std::vector<std::array<int64_t, 3>> dims;
    std::vector<std::vector<bcv::MinMax16>> levels;
};
MinMaxOctree buildOctree(const BrickGrid& grid, std::vector<bcv::MinMax16> level0);

// For each brick of `bricks` (over `brickSpace`), the box of `functional`
// voxels that a trilinear sample anywhere in the brick's world-space box can
// read: the brick's 8 corners mapped through functional⁻¹·brickSpace, the
// bounding box widened to the trilinear footprint and clamped. Empty boxes
// (lo > hi on some axis) mean the brick lies outside the functional grid.
struct VoxelBox {
    std::array<int64_t, 3> lo{}, hi{};
    bool empty() const { return lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]; }
};
std::vector<VoxelBox> activityFootprints(const Grid& brickSpace, const BrickGrid& bricks, const Grid& functional);

// Per-brick positive max and negative min of scale·q over each footprint box
// (0 included: activity is 0 outside the functional grid and between samples).
template <class Q>
std::vector<bcv::ActivityBound> activityBounds(const std::vector<VoxelBox>& footprints, const Q* q,
                                               const std::array<int64_t, 3>& funcDims, float scale);

}  // namespace boldcast
