// In-memory dense volumes on a voxel grid with an index->world affine; what
// prep produces and what the .bcv and .vdb writers and readers exchange.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "boldcast/affine.h"

namespace boldcast {

// A voxel grid: dims (i fastest, then j, then k) and where voxel centres lie
// in world space (RAS+, mm): world = indexToWorld * (i, j, k, 1).
struct Grid {
    std::array<int64_t, 3> dims{};
    Mat4 indexToWorld = identity4();

    uint64_t voxelCount() const {
        return static_cast<uint64_t>(dims[0]) * static_cast<uint64_t>(dims[1]) * static_cast<uint64_t>(dims[2]);
    }
    uint64_t index(int64_t i, int64_t j, int64_t k) const {
        return static_cast<uint64_t>(i + dims[0] * (j + dims[1] * k));
    }
    bool operator==(const Grid& o) const { return dims == o.dims && indexToWorld == o.indexToWorld; }
};

// A dense float volume over a grid.
struct FloatVolume {
    Grid grid;
    std::vector<float> voxels;  // grid.voxelCount() values, i fastest

    FloatVolume() = default;
    explicit FloatVolume(const Grid& g, float fill = 0.0f) : grid(g), voxels(g.voxelCount(), fill) {}
    float& at(int64_t i, int64_t j, int64_t k) { return voxels[grid.index(i, j, k)]; }
    float at(int64_t i, int64_t j, int64_t k) const { return voxels[grid.index(i, j, k)]; }
};

}  // namespace boldcast
