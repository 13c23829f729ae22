#include "boldcast/bricks.h"

#include <algorithm>
#include <cmath>

#include "boldcast/error.h"

namespace boldcast {

BrickGrid::BrickGrid(const std::array<int64_t, 3>& dims, int size) : volumeDims(dims), brickSize(size) {
    if (size < 2 || size > 256) throw Error("brick size " + toString(size) + " must be 2..256");
    for (int a = 0; a < 3; ++a) {
        if (dims[a] <= 0) throw Error("brick grid: dimension " + toString(dims[a]) + " must be > 0");
        bricks[a] = (dims[a] + size - 1) / size;
    }
}

void BrickGrid::apronRange(int64_t bx, int64_t by, int64_t bz, std::array<int64_t, 3>& lo,
                           std::array<int64_t, 3>& hi) const {
    const int64_t b[3] = {bx, by, bz};
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max<int64_t>(0, b[a] * brickSize - 1);
        hi[a] = std::min<int64_t>(volumeDims[a] - 1, (b[a] + 1) * brickSize);
    }
}

namespace {

template <class T>
std::vector<bcv::MinMax16> brickMinMaxT(const T* v, const BrickGrid& g) {
    std::vector<bcv::MinMax16> out(g.count());
    const int64_t nx = g.volumeDims[0], ny = g.volumeDims[1];
    std::array<int64_t, 3> lo, hi;
    for (int64_t bz = 0; bz < g.bricks[2]; ++bz)
        for (int64_t by = 0; by < g.bricks[1]; ++by)
            for (int64_t bx = 0; bx < g.bricks[0]; ++bx) {
                g.apronRange(bx, by, bz, lo, hi);
                T mn = v[lo[0] + nx * (lo[1] + ny * lo[2])], mx = mn;
                for (int64_t k = lo[2]; k <= hi[2]; ++k)
                    for (int64_t j = lo[1]; j <= hi[1]; ++j) {
                        const T* row = v + nx * (j + ny * k);
                        for (int64_t i = lo[0]; i <= hi[0]; ++i) {
                            mn = std::min(mn, row[i]);
                            mx = std::max(mx, row[i]);
                        }
                    }
                out[g.index(bx, by, bz)] = {static_cast<uint16_t>(mn), static_cast<uint16_t>(mx)};
            }
    return out;
}

}  // namespace

std::vector<bcv::MinMax16> brickMinMax(const uint8_t* voxels, const BrickGrid& grid) { return brickMinMaxT(voxels, grid); }
std::vector<bcv::MinMax16> brickMinMax(const uint16_t* voxels, const BrickGrid& grid) { return brickMinMaxT(voxels, grid); }

MinMaxOctree buildOctree(const BrickGrid& grid, std::vector<bcv::MinMax16> level0) {
    if (level0.size() != grid.count()) throw Error("octree: level 0 has " + toString(level0.size()) + " bricks, grid has " + toString(grid.count()));
    MinMaxOctree t;
    t.brickSize = grid.brickSize;
    t.dims.push_back(grid.bricks);
    t.levels.push_back(std::move(level0));
    while (t.dims.back()[0] > 1 || t.dims.back()[1] > 1 || t.dims.back()[2] > 1) {
        const auto& cd = t.dims.back();
        const std::array<int64_t, 3> pd = {(cd[0] + 1) / 2, (cd[1] + 1) / 2, (cd[2] + 1) / 2};
        const auto& child = t.levels.back();
        std::vector<bcv::MinMax16> parent(static_cast<size_t>(pd[0] * pd[1] * pd[2]), bcv::MinMax16{0xffff, 0});
        for (int64_t z = 0; z < cd[2]; ++z)
            for (int64_t y = 0; y < cd[1]; ++y)
                for (int64_t x = 0; x < cd[0]; ++x) {
                    const bcv::MinMax16 c = child[static_cast<size_t>(x + cd[0] * (y + cd[1] * z))];
                    bcv::MinMax16& p = parent[static_cast<size_t>(x / 2 + pd[0] * (y / 2 + pd[1] * (z / 2)))];
                    p.min = std::min(p.min, c.min);
                    p.max = std::max(p.max, c.max);
                }
        t.dims.push_back(pd);
        t.levels.push_back(std::move(parent));
    }
    return t;
}

std::vector<VoxelBox> activityFootprints(const Grid& brickSpace, const BrickGrid& bricks, const Grid& functional) {
    const Mat4 toFunc = multiply(inverseAffine(functional.indexToWorld), brickSpace.indexToWorld);
    std::vector<VoxelBox> out(bricks.count());
    // Generous against float rounding in the renderers: a sample a hair outside a brick is still bounded.
    const double eps = 1e-3;
    for (int64_t bz = 0; bz < bricks.bricks[2]; ++bz)
        for (int64_t by = 0; by < bricks.bricks[1]; ++by)
            for (int64_t bx = 0; bx < bricks.bricks[0]; ++bx) {
                // The brick's region in continuous index space: voxel-centred cells.
                const int64_t b[3] = {bx, by, bz};
                double lo[3], hi[3];
                for (int a = 0; a < 3; ++a) {
                    lo[a] = static_cast<double>(b[a] * bricks.brickSize) - 0.5;
                    hi[a] = static_cast<double>(std::min<int64_t>((b[a] + 1) * bricks.brickSize, bricks.volumeDims[a])) - 0.5;
                }
                double fmin[3] = {INFINITY, INFINITY, INFINITY}, fmax[3] = {-INFINITY, -INFINITY, -INFINITY};
                for (int c = 0; c < 8; ++c) {
                    const Vec3 p = {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]};
                    const Vec3 f = transformPoint(toFunc, p);
                    for (int a = 0; a < 3; ++a) {
                        fmin[a] = std::min(fmin[a], f[a]);
                        fmax[a] = std::max(fmax[a], f[a]);
                    }
                }
                VoxelBox& box = out[bricks.index(bx, by, bz)];
                for (int a = 0; a < 3; ++a) {
                    // Trilinear reads floor(p) and floor(p) + 1. Clamp as doubles first so that
                    // extreme affines cannot overflow the integer conversion.
                    if (!std::isfinite(fmin[a]) || !std::isfinite(fmax[a])) {  // degenerate mapping: be conservative
                        box.lo[a] = 0;
                        box.hi[a] = functional.dims[a] - 1;
                        continue;
                    }
                    const double n = static_cast<double>(functional.dims[a]);
                    const double l = std::clamp(std::floor(fmin[a] - eps), -1.0, n);
                    const double h = std::clamp(std::floor(fmax[a] + eps) + 1.0, -1.0, n);
                    box.lo[a] = std::max<int64_t>(static_cast<int64_t>(l), 0);
                    box.hi[a] = std::min<int64_t>(static_cast<int64_t>(h), functional.dims[a] - 1);
                }
            }
    return out;
}

template <class Q>
std::vector<bcv::ActivityBound> activityBounds(const std::vector<VoxelBox>& footprints, const Q* q,
                                               const std::array<int64_t, 3>& d, float scale) {
    std::vector<bcv::ActivityBound> out(footprints.size(), bcv::ActivityBound{0.0f, 0.0f});
    for (size_t b = 0; b < footprints.size(); ++b) {
        const VoxelBox& box = footprints[b];
        if (box.empty()) continue;
        int mx = 0, mn = 0;
        for (int64_t k = box.lo[2]; k <= box.hi[2]; ++k)
            for (int64_t j = box.lo[1]; j <= box.hi[1]; ++j) {
                const Q* row = q + d[0] * (j + d[1] * k);
                for (int64_t i = box.lo[0]; i <= box.hi[0]; ++i) {
                    mx = std::max<int>(mx, row[i]);
                    mn = std::min<int>(mn, row[i]);
                }
            }
        out[b] = {static_cast<float>(mx) * scale, static_cast<float>(mn) * scale};
    }
    return out;
}

template std::vector<bcv::ActivityBound> activityBounds<int8_t>(const std::vector<VoxelBox>&, const int8_t*,
                                                                const std::array<int64_t, 3>&, float);
template std::vector<bcv::ActivityBound> activityBounds<int16_t>(const std::vector<VoxelBox>&, const int16_t*,
                                                                 const std::array<int64_t, 3>&, float);

}  // namespace boldcast
