// Bricks for empty-space skipping, checked by brute force: the apron min/max
// of each brick equals a direct scan and bounds every clamp-to-edge trilinear
// sample inside the brick; the octree's parents bound their children up to a
// single node; and the activity footprints and bounds of bricks of one grid,
// seen through another grid related by a rotated, flipped, anisotropically
// scaled affine, bound every trilinear sample (zero outside the functional grid).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/bcv_layout.h"
#include "boldcast/bricks.h"
#include "boldcast/error.h"
#include "boldcast/volume.h"

namespace {

using namespace boldcast;
using Dims = std::array<int64_t, 3>;

double dbl(int64_t v) { return static_cast<double>(v); }

uint64_t voxelCount(const Dims& d) {
    return static_cast<uint64_t>(d[0]) * static_cast<uint64_t>(d[1]) * static_cast<uint64_t>(d[2]);
}

size_t linear(const Dims& d, int64_t i, int64_t j, int64_t k) { return static_cast<size_t>(i + d[0] * (j + d[1] * k)); }

// A smooth field with noise and a few spikes, so bricks have different ranges.
template <class T>
std::vector<T> randomVolume(const Dims& d, uint32_t seed, int maxValue) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> noise(-12, 12);
    std::uniform_int_distribution<int> any(0, maxValue);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<T> v(voxelCount(d));
    const int step = std::max(1, maxValue / 255);
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const double base = 0.5 * maxValue * (1.0 + std::sin(0.41 * dbl(i) + 0.17 * dbl(j)) * std::cos(0.29 * dbl(k)));
                long x = std::lround(base) + noise(rng) * step;
                if (u(rng) < 0.01) x = any(rng);
                v[linear(d, i, j, k)] = static_cast<T>(std::clamp<long>(x, 0, maxValue));
            }
    return v;
}

// The apron range written out independently of BrickGrid::apronRange.
void expectedApron(const Dims& d, int B, const Dims& b, Dims& lo, Dims& hi) {
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max<int64_t>(0, b[a] * B - 1);
        hi[a] = std::min<int64_t>(d[a] - 1, (b[a] + 1) * B);
    }
}

template <class T>
bcv::MinMax16 bruteMinMax(const std::vector<T>& v, const Dims& d, const Dims& lo, const Dims& hi) {
    int mn = 1 << 20, mx = -1;
    for (int64_t k = lo[2]; k <= hi[2]; ++k)
        for (int64_t j = lo[1]; j <= hi[1]; ++j)
            for (int64_t i = lo[0]; i <= hi[0]; ++i) {
                const int x = v[linear(d, i, j, k)];
                mn = std::min(mn, x);
                mx = std::max(mx, x);
            }
    return {static_cast<uint16_t>(mn), static_cast<uint16_t>(mx)};
}

// Trilinear interpolation with clamp-to-edge addressing (GL_CLAMP_TO_EDGE
// with voxel centres at integer index coordinates).
template <class T>
double trilinearClamp(const std::vector<T>& v, const Dims& d, const std::array<double, 3>& p) {
    int64_t i0[3], i1[3];
    double w[3];
    for (int a = 0; a < 3; ++a) {
        const double f = std::floor(p[a]);
        w[a] = p[a] - f;
        const int64_t base = static_cast<int64_t>(f);
        i0[a] = std::clamp<int64_t>(base, 0, d[a] - 1);
        i1[a] = std::clamp<int64_t>(base + 1, 0, d[a] - 1);
    }
    double s = 0.0;
    for (int c = 0; c < 8; ++c) {
        const int64_t i = c & 1 ? i1[0] : i0[0], j = c & 2 ? i1[1] : i0[1], k = c & 4 ? i1[2] : i0[2];
        const double wt = (c & 1 ? w[0] : 1 - w[0]) * (c & 2 ? w[1] : 1 - w[1]) * (c & 4 ? w[2] : 1 - w[2]);
        s += wt * static_cast<double>(v[linear(d, i, j, k)]);
    }
    return s;
}

// A brick's region in continuous index space, [b·B − 0.5, min((b+1)·B, n) − 0.5] per axis.
void brickRegion(const Dims& d, int B, const Dims& b, std::array<double, 3>& lo, std::array<double, 3>& hi) {
    for (int a = 0; a < 3; ++a) {
        lo[a] = dbl(b[a] * B) - 0.5;
        hi[a] = dbl(std::min<int64_t>((b[a] + 1) * B, d[a])) - 0.5;
    }
}

// Random points in the region plus its 8 corners.
std::vector<std::array<double, 3>> samplePoints(const std::array<double, 3>& lo, const std::array<double, 3>& hi,
                                                int n, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<std::array<double, 3>> pts;
    for (int c = 0; c < 8; ++c) pts.push_back({c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]});
    for (int s = 0; s < n; ++s) pts.push_back({lo[0] + u(rng) * (hi[0] - lo[0]), lo[1] + u(rng) * (hi[1] - lo[1]),
                                               lo[2] + u(rng) * (hi[2] - lo[2])});
    return pts;
}

template <class T>
void checkBrickMinMax(const Dims& d, int B, uint32_t seed, int maxValue) {
    CAPTURE(d[0], d[1], d[2], B, maxValue);
    const std::vector<T> v = randomVolume<T>(d, seed, maxValue);
    const BrickGrid g(d, B);
    for (int a = 0; a < 3; ++a) REQUIRE(g.bricks[a] == (d[a] + B - 1) / B);
    const std::vector<bcv::MinMax16> mm = brickMinMax(v.data(), g);
    REQUIRE(mm.size() == g.count());
    std::mt19937 rng(seed + 99);
    for (int64_t bz = 0; bz < g.bricks[2]; ++bz)
        for (int64_t by = 0; by < g.bricks[1]; ++by)
            for (int64_t bx = 0; bx < g.bricks[0]; ++bx) {
                CAPTURE(bx, by, bz);
                const Dims b = {bx, by, bz};
                Dims lo, hi, glo, ghi;
                expectedApron(d, B, b, lo, hi);
                g.apronRange(bx, by, bz, glo, ghi);
                CHECK(glo == lo);
                CHECK(ghi == hi);
                const bcv::MinMax16 want = bruteMinMax(v, d, lo, hi);
                const bcv::MinMax16 got = mm[g.index(bx, by, bz)];
                REQUIRE(got.min == want.min);
                REQUIRE(got.max == want.max);

                std::array<double, 3> rlo, rhi;
                brickRegion(d, B, b, rlo, rhi);
                for (const auto& p : samplePoints(rlo, rhi, 60, rng)) {
                    const double s = trilinearClamp(v, d, p);
                    CAPTURE(p[0], p[1], p[2], s, got.min, got.max);
                    REQUIRE(s >= static_cast<double>(got.min) - 1e-9);
                    REQUIRE(s <= static_cast<double>(got.max) + 1e-9);
                }
            }
}

Mat4 obliqueAffine(Vec3 axis, double angle, Vec3 voxel, const Dims& dims, Vec3 centre) {
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const Vec3 u = {axis[0] / n, axis[1] / n, axis[2] / n};
    const double c = std::cos(angle), s = std::sin(angle);
    const double K[3][3] = {{0, -u[2], u[1]}, {u[2], 0, -u[0]}, {-u[1], u[0], 0}};
    Mat4 m = identity4();
    for (int r = 0; r < 3; ++r)
        for (int q = 0; q < 3; ++q) {
            const double rot = (r == q ? c : 0.0) + (1 - c) * u[r] * u[q] + s * K[r][q];
            m[r][q] = rot * voxel[q];
        }
    for (int r = 0; r < 3; ++r) {
        double t = centre[r];
        for (int q = 0; q < 3; ++q) t -= m[r][q] * (dbl(dims[q]) - 1) / 2;
        m[r][3] = t;
    }
    return m;
}

// Trilinear with zero outside the grid: neighbours outside contribute 0.
template <class Q>
double trilinearZero(const std::vector<Q>& q, const Dims& d, const Vec3& p) {
    int64_t i0[3];
    double w[3];
    for (int a = 0; a < 3; ++a) {
        const double f = std::floor(p[a]);
        i0[a] = static_cast<int64_t>(f);
        w[a] = p[a] - f;
    }
    double s = 0.0;
    for (int c = 0; c < 8; ++c) {
        const int64_t i = i0[0] + (c & 1), j = i0[1] + ((c >> 1) & 1), k = i0[2] + ((c >> 2) & 1);
        if (i < 0 || j < 0 || k < 0 || i >= d[0] || j >= d[1] || k >= d[2]) continue;
        const double wt = (c & 1 ? w[0] : 1 - w[0]) * (c & 2 ? w[1] : 1 - w[1]) * (c & 4 ? w[2] : 1 - w[2]);
        s += wt * static_cast<double>(q[linear(d, i, j, k)]);
    }
    return s;
}

template <class Q>
std::vector<Q> randomActivity(const Dims& d, uint32_t seed, int qmax) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::uniform_int_distribution<int> val(-qmax, qmax);
    std::vector<Q> q(voxelCount(d));
    for (auto& x : q) x = u(rng) < 0.3 ? Q(0) : static_cast<Q>(val(rng));
    return q;
}

// Samples each brick of `bricks` over `space` at random points, maps them to
// `functional` index space and checks the trilinear value (zero outside)
// against the brick's bounds, and the voxels it reads against its footprint.
template <class Q>
void checkActivityBounds(const Grid& space, int B, const Grid& functional, const std::vector<Q>& q, float scale,
                         int samplesPerBrick, uint32_t seed, int& outsideBricks, int& insideBricks) {
    const BrickGrid bricks(space.dims, B);
    const std::vector<VoxelBox> fp = activityFootprints(space, bricks, functional);
    REQUIRE(fp.size() == bricks.count());
    const std::vector<bcv::ActivityBound> bounds = activityBounds(fp, q.data(), functional.dims, scale);
    REQUIRE(bounds.size() == bricks.count());
    const Mat4 toFunc = multiply(inverseAffine(functional.indexToWorld), space.indexToWorld);
    const Dims& fd = functional.dims;
    std::mt19937 rng(seed);
    outsideBricks = insideBricks = 0;
    for (int64_t bz = 0; bz < bricks.bricks[2]; ++bz)
        for (int64_t by = 0; by < bricks.bricks[1]; ++by)
            for (int64_t bx = 0; bx < bricks.bricks[0]; ++bx) {
                CAPTURE(bx, by, bz);
                const uint64_t bi = bricks.index(bx, by, bz);
                const VoxelBox& box = fp[bi];
                const bcv::ActivityBound bd = bounds[bi];
                REQUIRE(bd.posMax >= 0.0f);
                REQUIRE(bd.negMin <= 0.0f);
                std::array<double, 3> lo, hi;
                brickRegion(space.dims, B, {bx, by, bz}, lo, hi);

                // Entirely outside: on some axis every corner maps more than one voxel
                // beyond the grid, so no trilinear sample reads a functional voxel.
                bool outside = false;
                for (int a = 0; a < 3 && !outside; ++a) {
                    bool allBelow = true, allAbove = true;
                    for (int c = 0; c < 8; ++c) {
                        const Vec3 f = transformPoint(toFunc, {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]});
                        allBelow = allBelow && f[a] < -1.0 - 1e-3;
                        allAbove = allAbove && f[a] > dbl(fd[a]) + 1e-3;
                    }
                    outside = allBelow || allAbove;
                }
                if (outside) {
                    ++outsideBricks;
                    CHECK(box.empty());
                    CHECK(bd.posMax == 0.0f);
                    CHECK(bd.negMin == 0.0f);
                } else if (!box.empty()) {
                    ++insideBricks;
                }

                const double tol = 1e-5 * std::max({static_cast<double>(bd.posMax), -static_cast<double>(bd.negMin),
                                                    static_cast<double>(scale)});
                for (const auto& p : samplePoints(lo, hi, samplesPerBrick, rng)) {
                    const Vec3 f = transformPoint(toFunc, {p[0], p[1], p[2]});
                    const double value = trilinearZero(q, fd, f) * static_cast<double>(scale);
                    CAPTURE(p[0], p[1], p[2], f[0], f[1], f[2], value, bd.negMin, bd.posMax);
                    REQUIRE(value <= static_cast<double>(bd.posMax) + tol);
                    REQUIRE(value >= static_cast<double>(bd.negMin) - tol);
                    // Every in-grid voxel with weight in the sample is inside the footprint.
                    for (int c = 0; c < 8; ++c) {
                        Dims v;
                        bool inGrid = true, weighted = true;
                        for (int a = 0; a < 3; ++a) {
                            const double fl = std::floor(f[a]);
                            const int up = (c >> a) & 1;
                            v[a] = static_cast<int64_t>(fl) + up;
                            const double wt = up ? f[a] - fl : 1.0 - (f[a] - fl);
                            weighted = weighted && wt > 1e-12;
                            inGrid = inGrid && v[a] >= 0 && v[a] < fd[a];
                        }
                        if (!inGrid || !weighted) continue;
                        CAPTURE(v[0], v[1], v[2]);
                        REQUIRE(!box.empty());
                        for (int a = 0; a < 3; ++a) {
                            REQUIRE(v[a] >= box.lo[a]);
                            REQUIRE(v[a] <= box.hi[a]);
                        }
                    }
                }
            }
}

}  // namespace

TEST_CASE("brickMinMax equals a brute-force scan of each brick with its apron", "[bricks]") {
    const std::vector<Dims> dims = {{7, 5, 3}, {33, 17, 9}, {1, 1, 1}, {17, 1, 16}, {16, 32, 8}, {2, 9, 31}};
    const std::vector<int> sizes = {2, 3, 4, 8, 16};
    uint32_t seed = 1;
    for (const auto& d : dims)
        for (int B : sizes) {
            checkBrickMinMax<uint8_t>(d, B, seed++, 255);
            checkBrickMinMax<uint16_t>(d, B, seed++, 65535);
            checkBrickMinMax<uint16_t>(d, B, seed++, 1000);
        }
}

TEST_CASE("brick grid rejects bad brick sizes and empty volumes", "[bricks]") {
    CHECK_THROWS_AS(BrickGrid({8, 8, 8}, 1), Error);
    CHECK_THROWS_AS(BrickGrid({8, 8, 8}, 257), Error);
    CHECK_THROWS_AS(BrickGrid({0, 8, 8}, 16), Error);
    CHECK_THROWS_AS(BrickGrid({8, -1, 8}, 16), Error);
    const BrickGrid g({33, 17, 9}, 16);
    CHECK(g.bricks == Dims{3, 2, 1});
    CHECK(g.count() == 6);
    CHECK(g.index(2, 1, 0) == 5);
}

TEST_CASE("min-max octree: parents bound their children up to a single node", "[bricks]") {
    const std::vector<Dims> dims = {{7, 5, 3}, {33, 17, 9}, {1, 1, 1}, {100, 3, 45}, {64, 64, 64}};
    const std::vector<int> sizes = {2, 4, 8, 16};
    uint32_t seed = 500;
    for (const auto& d : dims)
        for (int B : sizes) {
            CAPTURE(d[0], d[1], d[2], B);
            const std::vector<uint16_t> v = randomVolume<uint16_t>(d, seed++, 65535);
            const BrickGrid g(d, B);
            std::vector<bcv::MinMax16> level0 = brickMinMax(v.data(), g);
            const std::vector<bcv::MinMax16> copy = level0;
            const MinMaxOctree t = buildOctree(g, std::move(level0));
            CHECK(t.brickSize == B);
            REQUIRE(t.levels.size() == t.dims.size());
            REQUIRE(!t.levels.empty());
            REQUIRE(t.levels.size() <= static_cast<size_t>(bcv::kMaxOctreeLevels));
            CHECK(t.dims[0] == g.bricks);
            CHECK(t.levels[0].size() == copy.size());
            for (size_t b = 0; b < copy.size(); ++b) {
                CHECK(t.levels[0][b].min == copy[b].min);
                CHECK(t.levels[0][b].max == copy[b].max);
            }
            for (size_t l = 0; l < t.levels.size(); ++l) REQUIRE(t.levels[l].size() == voxelCount(t.dims[l]));
            for (size_t l = 1; l < t.levels.size(); ++l) {
                const Dims& cd = t.dims[l - 1];
                const Dims& pd = t.dims[l];
                for (int a = 0; a < 3; ++a) CHECK(pd[a] == (cd[a] + 1) / 2);
                for (int64_t z = 0; z < cd[2]; ++z)
                    for (int64_t y = 0; y < cd[1]; ++y)
                        for (int64_t x = 0; x < cd[0]; ++x) {
                            const bcv::MinMax16 c = t.levels[l - 1][linear(cd, x, y, z)];
                            const bcv::MinMax16 p = t.levels[l][linear(pd, x / 2, y / 2, z / 2)];
                            CAPTURE(l, x, y, z);
                            REQUIRE(p.min <= c.min);
                            REQUIRE(p.max >= c.max);
                        }
            }
            // Only the top level is a single node.
            for (size_t l = 0; l + 1 < t.dims.size(); ++l) CHECK(t.dims[l] != Dims{1, 1, 1});
            CHECK(t.dims.back() == Dims{1, 1, 1});
            uint16_t mn = 0xffff, mx = 0;
            for (const auto& m : copy) {
                mn = std::min(mn, m.min);
                mx = std::max(mx, m.max);
            }
            CHECK(t.levels.back()[0].min == mn);
            CHECK(t.levels.back()[0].max == mx);
        }
    const BrickGrid g({20, 20, 20}, 8);
    CHECK_THROWS_AS(buildOctree(g, std::vector<bcv::MinMax16>(5)), Error);
}

TEST_CASE("activity footprints over the brick grid's own grid are the apron ranges", "[bricks]") {
    for (const Dims& d : std::vector<Dims>{{7, 5, 3}, {33, 17, 9}, {64, 64, 24}})
        for (int B : {4, 8, 16}) {
            CAPTURE(d[0], d[1], d[2], B);
            Grid g;
            g.dims = d;
            g.indexToWorld = obliqueAffine({1, 2, 3}, 0.7, {-0.9, 1.1, 1.4}, d, {2, -10, 15});
            const BrickGrid bricks(d, B);
            const std::vector<VoxelBox> fp = activityFootprints(g, bricks, g);
            for (int64_t bz = 0; bz < bricks.bricks[2]; ++bz)
                for (int64_t by = 0; by < bricks.bricks[1]; ++by)
                    for (int64_t bx = 0; bx < bricks.bricks[0]; ++bx) {
                        Dims lo, hi;
                        expectedApron(d, B, {bx, by, bz}, lo, hi);
                        const VoxelBox& box = fp[bricks.index(bx, by, bz)];
                        CAPTURE(bx, by, bz);
                        // Conservative by at most one voxel of rounding slack.
                        for (int a = 0; a < 3; ++a) {
                            CHECK(box.lo[a] <= lo[a]);
                            CHECK(box.lo[a] >= std::max<int64_t>(0, lo[a] - 1));
                            CHECK(box.hi[a] >= hi[a]);
                            CHECK(box.hi[a] <= std::min<int64_t>(d[a] - 1, hi[a] + 1));
                        }
                    }
        }
}

TEST_CASE("activity bounds hold every trilinear sample across oblique, flipped, scaled grids", "[bricks]") {
    // A structural grid larger than the functional one, so that some bricks
    // lie entirely outside it, some straddle its edge and some are inside.
    Grid s;
    s.dims = {64, 56, 48};
    s.indexToWorld = obliqueAffine({1, 2, 3}, 0.7, {-1.0, 1.1, 0.9}, s.dims, {0, 0, 0});
    Grid f;
    f.dims = {10, 8, 6};
    f.indexToWorld = obliqueAffine({-2, 1, 0.5}, 0.4, {3.0, -2.5, 3.5}, f.dims, {1.5, -2, 1});

    SECTION("int16") {
        const auto q = randomActivity<int16_t>(f.dims, 11, 32767);
        int outside = 0, inside = 0;
        checkActivityBounds(s, 8, f, q, 1.7e-4f, 120, 12, outside, inside);
        CHECK(outside > 0);
        CHECK(inside > 0);
    }
    SECTION("int8, brick size 4, odd dims") {
        Grid s2 = s;
        s2.dims = {33, 17, 29};
        s2.indexToWorld = obliqueAffine({0.3, -1, 2}, 2.1, {1.3, 0.8, -1.9}, s2.dims, {0.5, 0, -1});
        const auto q = randomActivity<int8_t>(f.dims, 13, 127);
        int outside = 0, inside = 0;
        checkActivityBounds(s2, 4, f, q, 0.031f, 60, 14, outside, inside);
        CHECK(outside > 0);
        CHECK(inside > 0);
    }
    SECTION("functional finer than the brick grid") {
        Grid coarse;
        coarse.dims = {9, 7, 5};
        coarse.indexToWorld = obliqueAffine({1, -1, 0.2}, -0.9, {4.0, 3.5, -5.0}, coarse.dims, {0, 1, 0});
        Grid fine;
        fine.dims = {23, 19, 17};
        fine.indexToWorld = obliqueAffine({0, 0, 1}, 0.3, {-0.7, 0.9, 1.2}, fine.dims, {1, 0, 0.5});
        const auto q = randomActivity<int16_t>(fine.dims, 15, 20000);
        int outside = 0, inside = 0;
        checkActivityBounds(coarse, 2, fine, q, 2.5e-3f, 80, 16, outside, inside);
        CHECK(inside > 0);
    }
    SECTION("a brick entirely outside the functional grid gets {0, 0}") {
        const auto q = randomActivity<int16_t>(f.dims, 17, 32767);
        const BrickGrid bricks(s.dims, 8);
        Grid far = f;
        far.indexToWorld[0][3] += 1000.0;  // the functional grid moved far away
        const auto fp = activityFootprints(s, bricks, far);
        const auto b = activityBounds(fp, q.data(), far.dims, 1e-3f);
        for (size_t i = 0; i < fp.size(); ++i) {
            CHECK(fp[i].empty());
            CHECK(b[i].posMax == 0.0f);
            CHECK(b[i].negMin == 0.0f);
        }
    }
}

TEST_CASE("activity bounds stay conservative when the grids' voxel sizes differ by many orders", "[bricks]") {
    // A valid (finite, non-singular) functional grid whose voxels are 1e-25 mm:
    // it lies wholly inside brick (0,0,0) of the structural grid, whose corners
    // map to functional index coordinates of order 1e25 (beyond int64).
    Grid s;
    s.dims = {16, 16, 16};
    Grid f;
    f.dims = {4, 4, 4};
    f.indexToWorld = identity4();
    for (int a = 0; a < 3; ++a) {
        f.indexToWorld[a][a] = 1e-25;
        f.indexToWorld[a][3] = 4.0;
    }
    std::vector<int16_t> q(64, 0);
    q[21] = 1000;  // voxel (1,1,1)
    q[42] = -500;  // voxel (2,2,2)
    const BrickGrid bricks(s.dims, 8);
    const auto fp = activityFootprints(s, bricks, f);
    const auto b = activityBounds(fp, q.data(), f.dims, 0.01f);
    // Samples in brick (0,0,0) within 3e-25 mm of structural voxel (4,4,4) lie on
    // the functional grid and see its voxels, so the brick's bounds must cover them.
    const VoxelBox& box = fp[bricks.index(0, 0, 0)];
    CHECK_FALSE(box.empty());
    CHECK(b[bricks.index(0, 0, 0)].posMax >= 10.0f);
    CHECK(b[bricks.index(0, 0, 0)].negMin <= -5.0f);
}
