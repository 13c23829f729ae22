// Binary morphology on the structural grid for the simulator's head and brain
// masks: exact Euclidean erosion and dilation, the largest component, hole filling.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "simulate_internal.h"

namespace boldcast {
namespace sim {

namespace {

constexpr double kFar = 1e20;  // "no such voxel on this line" in squared distances

// One line of Felzenszwalb and Huttenlocher's squared distance transform:
// out[p] = min_q f[q] + w2·(p - q)², with scratch v (n) and z (n + 1).
void distanceLine(const double* f, int64_t n, double w2, double* out, int64_t* v, double* z) {
    int64_t k = 0;
    v[0] = 0;
    z[0] = -std::numeric_limits<double>::infinity();
    z[1] = std::numeric_limits<double>::infinity();
    auto intersect = [&](int64_t q, int64_t p) {
        return ((f[q] + w2 * static_cast<double>(q * q)) - (f[p] + w2 * static_cast<double>(p * p))) /
               (2.0 * w2 * static_cast<double>(q - p));
    };
    for (int64_t q = 1; q < n; ++q) {
        double s = intersect(q, v[k]);
        while (s <= z[k]) {  // never past k = 0: z[0] is -inf
            --k;
            s = intersect(q, v[k]);
        }
        ++k;
        v[k] = q;
        z[k] = s;
        z[k + 1] = std::numeric_limits<double>::infinity();
    }
    k = 0;
    for (int64_t q = 0; q < n; ++q) {
        while (z[k + 1] < static_cast<double>(q)) ++k;
        const double dq = static_cast<double>(q - v[k]);
        out[q] = std::min(kFar, w2 * dq * dq + f[v[k]]);
    }
}

// Exact squared Euclidean distance (mm²) from each voxel to the nearest voxel
// where mask == target (kFar when there is none): three separable passes,
// each parallel over independent lines, the strided passes gathering tiles of
// neighbouring lines so that reads stay in whole cache lines.
std::vector<float> squaredDistance(const std::vector<uint8_t>& mask, const Dims& d, const Vec3& spacing, uint8_t target) {
    const size_t n = voxelCount(d);
    std::vector<float> dist(n);
    for (size_t v = 0; v < n; ++v) dist[v] = mask[v] == target ? 0.0f : static_cast<float>(kFar);
    const int64_t stride[3] = {1, d[0], d[0] * d[1]};
    constexpr int64_t kTile = 16;
    for (int axis = 0; axis < 3; ++axis) {
        // Lines along `axis`, indexed by the other two axes: a1 (tiled when axis > 0) and a2.
        const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
        const int64_t len = d[axis];
        const int64_t tile = axis == 0 ? 1 : kTile;
        const int64_t tiles = (d[a1] + tile - 1) / tile;
        const double w2 = spacing[axis] * spacing[axis];
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[a2] * tiles), [&](const tbb::blocked_range<int64_t>& range) {
            const size_t L = static_cast<size_t>(len);
            std::vector<double> f(L * static_cast<size_t>(tile)), out(L), z(L + 1);
            std::vector<int64_t> v(L);
            for (int64_t r = range.begin(); r != range.end(); ++r) {
                const int64_t c2 = r / tiles, first = (r % tiles) * tile;
                const int64_t count = std::min(tile, d[a1] - first);
                float* base = dist.data() + first * stride[a1] + c2 * stride[a2];
                for (int64_t q = 0; q < len; ++q)
                    for (int64_t t = 0; t < count; ++t)
                        f[static_cast<size_t>(t) * L + static_cast<size_t>(q)] = base[q * stride[axis] + t * stride[a1]];
                for (int64_t t = 0; t < count; ++t) {
                    distanceLine(f.data() + static_cast<size_t>(t) * L, len, w2, out.data(), v.data(), z.data());
                    std::copy(out.begin(), out.end(), f.begin() + static_cast<std::ptrdiff_t>(static_cast<size_t>(t) * L));
                }
                for (int64_t q = 0; q < len; ++q)
                    for (int64_t t = 0; t < count; ++t)
                        base[q * stride[axis] + t * stride[a1]] = static_cast<float>(f[static_cast<size_t>(t) * L + static_cast<size_t>(q)]);
            }
        });
    }
    return dist;
}

}  // namespace

std::vector<uint8_t> erode(const std::vector<uint8_t>& m, const Dims& d, const Vec3& s, double radius) {
    const std::vector<float> dist = squaredDistance(m, d, s, 0);
    const float r2 = static_cast<float>(radius * radius);
    std::vector<uint8_t> out(m.size());
    for (size_t v = 0; v < m.size(); ++v) out[v] = m[v] && dist[v] > r2 ? 1 : 0;
    return out;
}

std::vector<uint8_t> dilate(const std::vector<uint8_t>& m, const Dims& d, const Vec3& s, double radius) {
    const std::vector<float> dist = squaredDistance(m, d, s, 1);
    const float r2 = static_cast<float>(radius * radius);
    std::vector<uint8_t> out(m.size());
    for (size_t v = 0; v < m.size(); ++v) out[v] = dist[v] <= r2 ? 1 : 0;
    return out;
}

// Keeps the largest 6-connected component of the set voxels (the first in
// raster order among equals). Works on a copy padded by one background voxel
// on every side, so neighbours need no bounds checks.
void keepLargestComponent(std::vector<uint8_t>& m, const Dims& d) {
    const int64_t px = d[0] + 2, py = d[1] + 2, pz = d[2] + 2;
    std::vector<uint8_t> p(static_cast<size_t>(px * py * pz), 0);  // 0 background, 1 set, 2 visited, 3 kept
    auto padded = [&](int64_t i, int64_t j, int64_t k) { return static_cast<size_t>((i + 1) + px * ((j + 1) + py * (k + 1))); };
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) p[padded(i, j, k)] = m[static_cast<size_t>(i + d[0] * (j + d[1] * k))];
    const int64_t offsets[6] = {-1, 1, -px, px, -px * py, px * py};
    std::vector<size_t> stack;
    auto flood = [&](size_t seed, uint8_t from, uint8_t to) {
        size_t size = 0;
        p[seed] = to;
        stack.push_back(seed);
        while (!stack.empty()) {
            const size_t v = stack.back();
            stack.pop_back();
            ++size;
            for (int64_t o : offsets) {
                const size_t u = static_cast<size_t>(static_cast<int64_t>(v) + o);
                if (p[u] == from) {
                    p[u] = to;
                    stack.push_back(u);
                }
            }
        }
        return size;
    };
    size_t best = 0, bestSeed = 0;
    for (size_t v = 0; v < p.size(); ++v) {
        if (p[v] != 1) continue;
        const size_t size = flood(v, 1, 2);
        if (size > best) {
            best = size;
            bestSeed = v;
        }
    }
    if (best > 0) flood(bestSeed, 2, 3);
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) m[static_cast<size_t>(i + d[0] * (j + d[1] * k))] = p[padded(i, j, k)] == 3 ? 1 : 0;
}

// Fills holes slice by slice (k fixed): unset voxels not 4-connected to the
// slice's border are set. A cavity enclosed in 3D is enclosed in each of its
// slices too, so this fills those as well. Parallel over slices.
void fillHoles(std::vector<uint8_t>& m, const Dims& d) {
    const int64_t px = d[0] + 2, py = d[1] + 2;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& range) {
        std::vector<uint8_t> p(static_cast<size_t>(px * py));
        std::vector<size_t> stack;
        const int64_t offsets[4] = {-1, 1, -px, px};
        for (int64_t k = range.begin(); k != range.end(); ++k) {
            uint8_t* slice = m.data() + k * d[0] * d[1];
            std::fill(p.begin(), p.end(), 0);  // 0 unset, 1 set, 2 outside
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) p[static_cast<size_t>((i + 1) + px * (j + 1))] = slice[i + d[0] * j] ? 1 : 0;
            p[0] = 2;
            stack.push_back(0);
            while (!stack.empty()) {
                const int64_t v = static_cast<int64_t>(stack.back());
                stack.pop_back();
                for (int64_t o : offsets) {
                    const int64_t u = v + o;
                    // Stepping off a row's end wraps onto the padding ring: harmless.
                    if (u < 0 || u >= px * py) continue;
                    if (p[static_cast<size_t>(u)] == 0) {
                        p[static_cast<size_t>(u)] = 2;
                        stack.push_back(static_cast<size_t>(u));
                    }
                }
            }
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i)
                    if (p[static_cast<size_t>((i + 1) + px * (j + 1))] != 2) slice[i + d[0] * j] = 1;
        }
    });
}

}  // namespace sim
}  // namespace boldcast
