// `boldcast simulate`: a deterministic phantom fMRI run with known truth.
//
// The pipeline: a structural (Colin27, another NIfTI, or an analytic head) and
// its head and brain masks; a T2*-like map derived from them; an oblique,
// i-flipped functional grid centred on the brain; per functional voxel a
// baseline (the T2* map averaged over the voxel's footprint, plus Rayleigh
// background outside the head), an activation weight and drift parameters;
// then, volume by volume (in parallel over volumes), white and spatially
// coloured Gaussian noise, drift and the block design's BOLD response, stored
// straight into the int16 run.
//
// Every random number comes from a counter-based hash of (seed, stream, a, b),
// so no value depends on which thread computes it or in what order: the
// output is byte-identical at any thread count.
#include "boldcast/simulate.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "boldcast/affine.h"
#include "boldcast/error.h"

#include <unistd.h>

namespace boldcast {

namespace {

constexpr const char* kColin27 = "/usr/share/mricron/templates/ch2.nii.gz";
constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------
// Counter-based random numbers.

inline uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ULL;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31);
}

// A 64-bit hash of (seed, stream, a, b): three SplitMix64 rounds.
inline uint64_t counterHash(uint64_t seed, uint64_t stream, uint64_t a, uint64_t b) {
    uint64_t x = splitmix64(seed ^ (stream * 0xD1B54A32D192ED03ULL));
    x = splitmix64(x ^ a);
    return splitmix64(x ^ (b * 0x8CB92BA72F3D8DD7ULL));
}

// Uniform in (0, 1) from the top 53 bits.
inline double uniformOpen(uint64_t h) { return (static_cast<double>(h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

// Two independent standard normals from one hash (Box-Muller on its two halves).
inline void normalPair(uint64_t h, double& n1, double& n2) {
    const double u1 = (static_cast<double>(h >> 32) + 0.5) * (1.0 / 4294967296.0);
    const double u2 = static_cast<double>(h & 0xFFFFFFFFULL) * (1.0 / 4294967296.0);
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 2.0 * kPi * u2;
    n1 = r * std::cos(a);
    n2 = r * std::sin(a);
}

// The same in single precision (24-bit uniforms: tails to 5.9 sigma), for the
// per-voxel, per-volume noise where it is most of the run's cost.
inline void normalPairFloat(uint64_t h, float& n1, float& n2) {
    const float u1 = (static_cast<float>(h >> 40) + 0.5f) * (1.0f / 16777216.0f);
    const float u2 = static_cast<float>((h >> 8) & 0xFFFFFFULL) * (1.0f / 16777216.0f);
    const float r = std::sqrt(-2.0f * std::log(u1));
    const float a = 6.28318530718f * u2;
    n1 = r * std::cos(a);
    n2 = r * std::sin(a);
}

enum Stream : uint64_t {
    kStreamNoise = 1,      // (voxel, t): white noise and the coloured field
    kStreamAir = 2,        // (voxel): Rayleigh background outside the head
    kStreamDriftAmp = 3,   // (voxel)
    kStreamDriftPhase = 4, // (voxel)
    kStreamGlobal = 5,     // (k, 0): run-wide drift shape
    kStreamTexture = 6,    // (voxel): analytic head texture
};

// ---------------------------------------------------------------------------
// Small geometry functions.

// Rotation by `degrees` in the plane of axes a -> b (a = 1, b = 2: about x; a = 0, b = 1: about z).
Mat4 rotation(int a, int b, double degrees) {
    const double r = degrees * kPi / 180.0, c = std::cos(r), s = std::sin(r);
    Mat4 m = identity4();
    m[a][a] = c;
    m[a][b] = -s;
    m[b][a] = s;
    m[b][b] = c;
    return m;
}

double columnNorm(const Mat4& a, int c) { return std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]); }

Json affineRows(const Mat4& a) {
    Json rows = Json::array();
    for (int r = 0; r < 4; ++r) {
        std::vector<double> row(a[r].begin(), a[r].end());
        for (double& v : row)
            if (v == 0.0) v = 0.0;  // no "-0" in the JSON
        rows.push(Json::arrayOf(row));
    }
    return rows;
}

Json vec3Json(const Vec3& v) { return Json::arrayOf(std::vector<double>(v.begin(), v.end())); }

// Trilinear interpolation of two volumes on one grid at continuous index
// (x, y, z). Outside the grid (beyond half a voxel of the outer centres) both
// are 0; within that half voxel the edge values are used.
template <class A, class B>
void trilinear2(const A* a, const B* b, const std::array<int64_t, 3>& d, double x, double y, double z, double& va,
                double& vb) {
    va = vb = 0.0;
    if (x < -0.5 || y < -0.5 || z < -0.5 || x > static_cast<double>(d[0]) - 0.5 || y > static_cast<double>(d[1]) - 0.5 ||
        z > static_cast<double>(d[2]) - 0.5)
        return;
    auto split = [](double c, int64_t n, int64_t& i0, int64_t& i1, double& f) {
        const double fl = std::floor(c);
        i0 = static_cast<int64_t>(fl);
        f = c - fl;
        i1 = std::clamp<int64_t>(i0 + 1, 0, n - 1);
        i0 = std::clamp<int64_t>(i0, 0, n - 1);
    };
    int64_t x0, x1, y0, y1, z0, z1;
    double fx, fy, fz;
    split(x, d[0], x0, x1, fx);
    split(y, d[1], y0, y1, fy);
    split(z, d[2], z0, z1, fz);
    const int64_t idx[8] = {x0 + d[0] * (y0 + d[1] * z0), x1 + d[0] * (y0 + d[1] * z0), x0 + d[0] * (y1 + d[1] * z0),
                            x1 + d[0] * (y1 + d[1] * z0), x0 + d[0] * (y0 + d[1] * z1), x1 + d[0] * (y0 + d[1] * z1),
                            x0 + d[0] * (y1 + d[1] * z1), x1 + d[0] * (y1 + d[1] * z1)};
    const double w[8] = {(1 - fx) * (1 - fy) * (1 - fz), fx * (1 - fy) * (1 - fz), (1 - fx) * fy * (1 - fz), fx * fy * (1 - fz),
                         (1 - fx) * (1 - fy) * fz,       fx * (1 - fy) * fz,       (1 - fx) * fy * fz,       fx * fy * fz};
    for (int c = 0; c < 8; ++c) {
        va += w[c] * static_cast<double>(a[idx[c]]);
        vb += w[c] * static_cast<double>(b[idx[c]]);
    }
}

// ---------------------------------------------------------------------------
// Binary morphology on the structural grid (masks are 0/1 bytes).

using Dims = std::array<int64_t, 3>;

size_t voxelCount(const Dims& d) { return static_cast<size_t>(d[0] * d[1] * d[2]); }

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

// ---------------------------------------------------------------------------
// The structural and its masks.

struct Structural {
    std::string source;            // "colin27", "analytic" or "nifti"
    std::string path;              // the file read ("" for analytic)
    Dims dims{};
    Mat4 affine = identity4();
    Vec3 spacing{1, 1, 1};
    std::vector<float> t1;         // T1-like intensities on Colin27's scale (0..255)
    std::vector<uint8_t> head, brain;
    DataType storedType = DataType::UInt8;
    std::vector<float> stored;     // intensities as read (unnormalised), for the output image
    int formCode = 2;
};

// An analytic head on Colin27's grid: an ellipsoidal brain (grey ribbon of
// varying thickness over white matter, sulci, a midline fissure, ventricles),
// a CSF layer, skull and scalp; T1-like intensities on Colin27's scale.
Structural analyticHead(uint64_t seed) {
    Structural s;
    s.source = "analytic";
    s.dims = {181, 217, 181};
    s.affine = {{{1, 0, 0, -90}, {0, 1, 0, -125}, {0, 0, 1, -71}, {0, 0, 0, 1}}};
    s.spacing = {1, 1, 1};
    s.formCode = 2;
    const size_t n = voxelCount(s.dims);
    s.t1.assign(n, 0.0f);
    s.head.assign(n, 0);
    s.brain.assign(n, 0);
    const Vec3 c{0.0, -17.0, 6.0}, r{68.0, 86.0, 70.0};
    const Dims d = s.dims;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                    const double x = static_cast<double>(i) - 90.0, y = static_cast<double>(j) - 125.0,
                                 z = static_cast<double>(k) - 71.0;
                    const double px = x - c[0], py = y - c[1], pz = z - c[2];
                    const double len = std::sqrt(px * px + py * py + pz * pz);
                    const double rho = std::sqrt((px / r[0]) * (px / r[0]) + (py / r[1]) * (py / r[1]) + (pz / r[2]) * (pz / r[2]));
                    // Distance from the brain surface along the ray from the centre (+ outside).
                    const double outsideMm = rho > 1e-9 ? (rho - 1.0) * len / rho : -len;
                    const double texture = 8.0 * (uniformOpen(counterHash(seed, kStreamTexture, v, 0)) - 0.5);
                    double value;
                    if (outsideMm > 14.0) {
                        value = 0.0;
                    } else if (outsideMm > 8.0) {
                        value = 150.0 + 2.0 * texture;  // scalp
                    } else if (outsideMm > 2.5) {
                        value = 18.0 + 0.5 * texture;  // skull
                    } else if (outsideMm > 0.0) {
                        value = 32.0 + 0.5 * texture;  // CSF over the brain
                    } else {
                        const double depth = -outsideMm;
                        // Folding: where g > 0 grey matter reaches fold mm deeper
                        // (a gyrus seen from below: a sulcus), CSF down its middle.
                        const double g1 = std::sin(0.34 * x + 0.7) * std::sin(0.29 * y) * std::sin(0.31 * z + 1.3);
                        const double g2 = std::sin(0.13 * x - 0.17 * y + 0.11 * z + 0.4);
                        const double g = 0.7 * g1 + 0.3 * g2;
                        const double fold = 12.0 * std::max(0.0, g + 0.15);
                        const double thickness = 2.5 + (1.0 + g2);
                        auto inEllipsoid = [&](double cx, double cy, double cz, double rx, double ry, double rz) {
                            const double ex = (std::fabs(x) - cx) / rx, ey = (y - cy) / ry, ez = (z - cz) / rz;
                            return ex * ex + ey * ey + ez * ez <= 1.0;
                        };
                        const bool ventricle = inEllipsoid(9.0, -8.0, 14.0, 5.0, 22.0, 8.0);
                        const bool deepGrey = inEllipsoid(11.0, -18.0, 4.0, 7.0, 10.0, 7.0) ||  // thalamus
                                              inEllipsoid(24.0, 2.0, 2.0, 5.0, 12.0, 8.0);      // putamen
                        const bool sulcus = g > 0.72 && depth < fold;
                        const bool fissure = std::fabs(x) < 1.5 && depth < 30.0;
                        if (ventricle || sulcus || fissure)
                            value = 34.0 + 0.5 * texture;
                        else if (deepGrey || depth < thickness + fold)
                            value = 85.0 + texture;  // grey matter
                        else
                            value = 112.0 + texture;  // white matter
                        s.brain[v] = 1;
                    }
                    if (outsideMm <= 14.0) s.head[v] = 1;
                    s.t1[v] = static_cast<float>(std::clamp(std::round(value), 0.0, 255.0));
                }
    });
    s.stored = s.t1;
    s.storedType = DataType::UInt8;
    return s;
}

// Head and brain masks of a T1 on Colin27's scale: head = the largest
// component above 30, holes filled; brain = the grey/white range (55..140)
// eroded by 5 mm so the scalp and skull fall away, its largest component
// dilated back by 6 mm within the head's voxels above 40, then closed by 3 mm
// and filled so sulcal and ventricular CSF belong to it. On Colin27 this
// agrees with ch2bet.nii.gz at Dice 0.96.
void deriveMasks(Structural& s) {
    const size_t n = voxelCount(s.dims);
    s.head.assign(n, 0);
    for (size_t v = 0; v < n; ++v) s.head[v] = s.t1[v] > 30.0f ? 1 : 0;
    keepLargestComponent(s.head, s.dims);
    fillHoles(s.head, s.dims);

    // Grey and white matter lie between CSF/bone (dark) and scalp fat (bright).
    std::vector<uint8_t> tissue(n);
    for (size_t v = 0; v < n; ++v) tissue[v] = s.head[v] && s.t1[v] > 55.0f && s.t1[v] < 140.0f ? 1 : 0;
    std::vector<uint8_t> core = erode(tissue, s.dims, s.spacing, 5.0);
    keepLargestComponent(core, s.dims);
    std::vector<uint8_t> brain = dilate(core, s.dims, s.spacing, 6.0);
    for (size_t v = 0; v < n; ++v) brain[v] = brain[v] && s.head[v] && s.t1[v] > 40.0f ? 1 : 0;
    brain = erode(dilate(brain, s.dims, s.spacing, 3.0), s.dims, s.spacing, 3.0);
    for (size_t v = 0; v < n; ++v) brain[v] = brain[v] && s.head[v] ? 1 : 0;
    fillHoles(brain, s.dims);
    s.brain = std::move(brain);
}

Structural loadStructural(const SimulateOptions& o) {
    std::string path = o.structural;
    bool colin = false;
    if (path.empty()) {
        std::error_code ec;
        if (!std::filesystem::exists(kColin27, ec)) return analyticHead(o.seed);
        path = kColin27;
        colin = true;
    } else if (path == "analytic") {
        return analyticHead(o.seed);
    }
    const NiftiImage img = readNifti(path);
    const NiftiHeader& h = img.header;
    if (isColour(h.datatype) || isComplex(h.datatype))
        throw FormatError(path, "datatype", dataTypeName(h.datatype), "the structural must be a scalar image");
    Structural s;
    s.source = colin ? "colin27" : "nifti";
    s.path = path;
    s.dims = {h.dims[0], h.dims[1], h.dims[2]};
    s.affine = h.bestAffine();
    for (int c = 0; c < 3; ++c) s.spacing[c] = columnNorm(s.affine, c);
    s.formCode = h.sformCode > 0 ? h.sformCode : (h.qformCode > 0 ? h.qformCode : 2);
    const size_t n = voxelCount(s.dims);
    s.stored.resize(n);
    img.valuesToFloat(s.stored.data(), 0, n);  // the first volume
    for (float& v : s.stored)
        if (!std::isfinite(v)) v = 0.0f;
    s.storedType = h.datatype == DataType::UInt8 && h.slope() == 1.0 && h.inter() == 0.0 ? DataType::UInt8 : DataType::Float32;

    // Put the intensities on Colin27's scale: its 99th percentile of non-zero
    // voxels is 175 (scalp and white matter), so other T1s are scaled to match.
    std::vector<float> nonzero;
    nonzero.reserve(n);
    for (float v : s.stored)
        if (v > 0.0f) nonzero.push_back(v);
    if (nonzero.empty()) throw FormatError(path, "voxels", "all <= 0", "the structural has no positive intensities");
    const size_t at = static_cast<size_t>(0.99 * static_cast<double>(nonzero.size() - 1));
    std::nth_element(nonzero.begin(), nonzero.begin() + static_cast<std::ptrdiff_t>(at), nonzero.end());
    const double p99 = nonzero[at];
    const double scale = colin ? 1.0 : 175.0 / p99;
    s.t1.resize(n);
    for (size_t v = 0; v < n; ++v) s.t1[v] = static_cast<float>(s.stored[v] * scale);
    deriveMasks(s);
    return s;
}

// T2*-like intensity of a structural voxel: in the brain, white matter (T1
// bright) 650, grey 900, CSF (T1 dark) 1300; other head tissue 60 + 0.8·T1;
// outside the head 0 (the background is added on the functional grid).
float t2StarOf(float t1, bool head, bool brain) {
    if (brain) {
        const double x = t1;
        if (x <= 35.0) return 1300.0f;
        if (x <= 85.0) return static_cast<float>(1300.0 - (x - 35.0) * 8.0);
        if (x <= 115.0) return static_cast<float>(900.0 - (x - 85.0) * (250.0 / 30.0));
        return 650.0f;
    }
    if (head) return static_cast<float>(std::min(60.0 + 0.8 * t1, 300.0));
    return 0.0f;
}

// The structural as the run's image: its own grid (Seed) or resampled
// trilinearly to 0.7 mm over the same box (Hcp).
NiftiImage structuralImage(const Structural& s, SimulateSize size, Json& info) {
    Dims dims = s.dims;
    Mat4 affine = s.affine;
    std::vector<float> values;
    const std::vector<float>* src = &s.stored;
    if (size == SimulateSize::Hcp) {
        // World bounding box of the voxel centres, padded by one source voxel.
        Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
        for (int corner = 0; corner < 8; ++corner) {
            const Vec3 idx{(corner & 1) ? static_cast<double>(s.dims[0] - 1) : 0.0,
                           (corner & 2) ? static_cast<double>(s.dims[1] - 1) : 0.0,
                           (corner & 4) ? static_cast<double>(s.dims[2] - 1) : 0.0};
            const Vec3 w = transformPoint(s.affine, idx);
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], w[a]);
                hi[a] = std::max(hi[a], w[a]);
            }
        }
        const double step = 0.7;
        for (int a = 0; a < 3; ++a) {
            const double extent = hi[a] - lo[a] + s.spacing[a];
            dims[a] = static_cast<int64_t>(std::ceil(extent / step - 1e-9)) + 1;
        }
        affine = {{{step, 0, 0, lo[0]}, {0, step, 0, lo[1]}, {0, 0, step, lo[2]}, {0, 0, 0, 1}}};
        const Mat4 toSource = multiply(inverseAffine(s.affine), affine);
        values.resize(voxelCount(dims));
        const Dims sd = s.dims;
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, dims[2]), [&](const tbb::blocked_range<int64_t>& range) {
            for (int64_t k = range.begin(); k != range.end(); ++k)
                for (int64_t j = 0; j < dims[1]; ++j)
                    for (int64_t i = 0; i < dims[0]; ++i) {
                        const Vec3 q = transformPoint(toSource, {static_cast<double>(i), static_cast<double>(j),
                                                                 static_cast<double>(k)});
                        double value, unused;
                        trilinear2(s.stored.data(), s.stored.data(), sd, q[0], q[1], q[2], value, unused);
                        values[static_cast<size_t>(i + dims[0] * (j + dims[1] * k))] = static_cast<float>(value);
                    }
        });
        src = &values;
    }
    NiftiHeader h = makeHeader({dims[0], dims[1], dims[2]}, s.storedType);
    setAffine(h, affine, s.formCode, s.formCode);
    h.description = s.source == "analytic" ? "boldcast simulate: analytic head" : "boldcast simulate: structural";
    const size_t n = voxelCount(dims);
    std::vector<uint8_t> bytes(n * static_cast<size_t>(bytesPerVoxel(s.storedType)));
    if (s.storedType == DataType::UInt8) {
        for (size_t v = 0; v < n; ++v) bytes[v] = static_cast<uint8_t>(std::clamp(std::round((*src)[v]), 0.0f, 255.0f));
    } else {
        std::memcpy(bytes.data(), src->data(), n * sizeof(float));
    }
    info = Json::object();
    info.set("dims", Json::arrayOf(std::vector<int64_t>{dims[0], dims[1], dims[2]}));
    info.set("voxelSizeMm", Json::arrayOf(std::vector<double>{columnNorm(affine, 0), columnNorm(affine, 1), columnNorm(affine, 2)}));
    info.set("affine", affineRows(affine));
    info.set("datatype", dataTypeName(s.storedType));
    return NiftiImage(std::move(h), std::move(bytes));
}

// ---------------------------------------------------------------------------
// The functional run.

struct Region {
    const char* name;
    Vec3 centre;
    double radiusMm;
    double sign;
    double amplitudeScale;  // of activationPercent
};

constexpr double kRegionEdgeMm = 2.0;  // the weight tapers (cosine) over radius ± this

const Region kRegions[] = {
    {"left primary motor cortex", {-38.0, -22.0, 56.0}, 8.0, 1.0, 1.0},
    {"right visual cortex", {12.0, -88.0, 4.0}, 8.0, 1.0, 1.0},
    {"posterior cingulate (default mode)", {0.0, -52.0, 28.0}, 8.0, -1.0, 0.75},
};

double regionWeight(double r, double radius) {
    if (r <= radius - kRegionEdgeMm) return 1.0;
    if (r >= radius + kRegionEdgeMm) return 0.0;
    return 0.5 * (1.0 + std::cos(kPi * (r - (radius - kRegionEdgeMm)) / (2.0 * kRegionEdgeMm)));
}

struct FunctionalGeometry {
    Dims dims{};
    Vec3 voxelMm{};
    int64_t timepoints = 0;
    double tr = 0.0;
    double blockSeconds = 0.0;
    double firstOnset = 0.0;
};

FunctionalGeometry functionalGeometry(SimulateSize size) {
    FunctionalGeometry g;
    if (size == SimulateSize::Hcp) {
        g.dims = {104, 104, 72};
        g.voxelMm = {2.0, 2.0, 2.0};
        g.timepoints = 1200;
        g.tr = 0.72;
        g.blockSeconds = 21.6;  // 30 volumes
        g.firstOnset = 21.6;
    } else {
        // 24 slices of 6.5 mm (156 mm) cover Colin27's brain, cerebellum
        // included, along the tilted slice normal (about 150 mm).
        g.dims = {64, 64, 24};
        g.voxelMm = {3.5, 3.5, 6.5};
        g.timepoints = 126;
        g.tr = 3.0;
        g.blockSeconds = 30.0;  // 10 volumes
        g.firstOnset = 30.0;
    }
    return g;
}

constexpr double kTiltLeftRightDeg = 12.0;
constexpr double kTiltSuperiorDeg = 5.0;

// The functional affine: rotation R = Rz(5°)·Rx(12°) applied to voxel axes
// (-x, +y, +z) scaled by the voxel size, so i runs toward the left; the grid
// is centred on the brain in-plane, and along the slice normal too when the
// slab covers it (else the top of the brain is kept with 4 mm to spare).
Mat4 functionalAffine(const Structural& s, const FunctionalGeometry& g) {
    const Mat4 R = multiply(rotation(0, 1, kTiltSuperiorDeg), rotation(1, 2, kTiltLeftRightDeg));
    // Brain extent in the rotated frame (sampled every other voxel: enough for a bounding box).
    Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    bool any = false;
    for (int64_t k = 0; k < s.dims[2]; k += 2)
        for (int64_t j = 0; j < s.dims[1]; j += 2)
            for (int64_t i = 0; i < s.dims[0]; i += 2) {
                if (!s.brain[static_cast<size_t>(i + s.dims[0] * (j + s.dims[1] * k))]) continue;
                const Vec3 w = transformPoint(s.affine, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                for (int c = 0; c < 3; ++c) {
                    const double p = R[0][c] * w[0] + R[1][c] * w[1] + R[2][c] * w[2];  // Rᵀ·w
                    lo[c] = std::min(lo[c], p);
                    hi[c] = std::max(hi[c], p);
                }
                any = true;
            }
    if (!any) throw Error("simulate: the structural's brain mask is empty");
    Vec3 centreRot{};
    for (int c = 0; c < 3; ++c) {
        const double fov = static_cast<double>(g.dims[c]) * g.voxelMm[c];
        const double margin = 4.0;
        centreRot[c] = 0.5 * (lo[c] + hi[c]);
        if (c == 2 && hi[c] - lo[c] + 2.0 * margin > fov) centreRot[c] = hi[c] + margin - 0.5 * fov;
    }
    Mat4 a = identity4();
    const double axisSign[3] = {-1.0, 1.0, 1.0};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) a[r][c] = R[r][c] * axisSign[c] * g.voxelMm[c];
    const Vec3 centreWorld = transformPoint(R, centreRot);
    for (int r = 0; r < 3; ++r) {
        double off = centreWorld[r];
        for (int c = 0; c < 3; ++c) off -= a[r][c] * 0.5 * static_cast<double>(g.dims[c] - 1);
        a[r][3] = off;
    }
    return a;
}

// The block design's predicted response at each volume (t·TR): the boxcar at
// TR/16 convolved with the canonical HRF, normalised to peak 1.
std::vector<double> blockResponse(const std::vector<Event>& events, int64_t timepoints, double tr) {
    const int micro = 16;
    const double dt = tr / micro;
    const size_t bins = static_cast<size_t>(timepoints) * micro;
    std::vector<double> box(bins, 0.0);
    for (const Event& e : events)
        for (size_t b = 0; b < bins; ++b) {
            const double t = static_cast<double>(b) * dt;
            if (t >= e.onset - 1e-9 && t < e.onset + e.duration - 1e-9) box[b] = 1.0;
        }
    const std::vector<double> hrf = canonicalHrf(dt);
    std::vector<double> out(static_cast<size_t>(timepoints), 0.0);
    double peak = 0.0;
    for (int64_t t = 0; t < timepoints; ++t) {
        const size_t b = static_cast<size_t>(t) * micro;
        double acc = 0.0;
        for (size_t m = 0; m < hrf.size() && m <= b; ++m) acc += hrf[m] * box[b - m];
        out[static_cast<size_t>(t)] = acc;
        peak = std::max(peak, acc);
    }
    if (peak > 0.0)
        for (double& v : out) v /= peak;
    return out;
}

// A 1D Gaussian smoothing operator over n positions, renormalised at the
// borders: weights[i * taps + m] for source position i + m - radius, and the
// per-position variance Σw² that it gives white noise of unit variance.
struct AxisKernel {
    int radius = 0;
    int taps = 1;
    std::vector<float> weights;
    std::vector<double> variance;
};

AxisKernel axisKernel(int64_t n, double sigma) {
    AxisKernel k;
    k.radius = sigma > 0.0 ? static_cast<int>(std::ceil(3.0 * sigma)) : 0;
    k.taps = 2 * k.radius + 1;
    std::vector<double> g(static_cast<size_t>(k.taps));
    for (int m = 0; m < k.taps; ++m) {
        const double x = m - k.radius;
        g[static_cast<size_t>(m)] = sigma > 0.0 ? std::exp(-0.5 * x * x / (sigma * sigma)) : 1.0;
    }
    k.weights.assign(static_cast<size_t>(n) * static_cast<size_t>(k.taps), 0.0f);
    k.variance.assign(static_cast<size_t>(n), 0.0);
    for (int64_t i = 0; i < n; ++i) {
        double sum = 0.0;
        for (int m = 0; m < k.taps; ++m) {
            const int64_t src = i + m - k.radius;
            if (src >= 0 && src < n) sum += g[static_cast<size_t>(m)];
        }
        double var = 0.0;
        for (int m = 0; m < k.taps; ++m) {
            const int64_t src = i + m - k.radius;
            if (src < 0 || src >= n) continue;
            const double w = g[static_cast<size_t>(m)] / sum;
            k.weights[static_cast<size_t>(i) * static_cast<size_t>(k.taps) + static_cast<size_t>(m)] = static_cast<float>(w);
            var += w * w;
        }
        k.variance[static_cast<size_t>(i)] = var;
    }
    return k;
}

// Separable smoothing of one volume: in -> out, with tmp scratch (all n voxels).
void smoothVolume(const float* in, float* out, float* tmp, const Dims& d, const AxisKernel (&k)[3]) {
    const int64_t nx = d[0], ny = d[1], nz = d[2];
    const int64_t plane = nx * ny;
    // x: in -> tmp
    for (int64_t row = 0; row < ny * nz; ++row) {
        const float* src = in + row * nx;
        float* dst = tmp + row * nx;
        for (int64_t i = 0; i < nx; ++i) {
            const float* w = k[0].weights.data() + i * k[0].taps;
            float acc = 0.0f;
            for (int m = 0; m < k[0].taps; ++m) {
                const int64_t s = i + m - k[0].radius;
                if (s >= 0 && s < nx) acc += w[m] * src[s];
            }
            dst[i] = acc;
        }
    }
    // y: tmp -> out (row-wise accumulation)
    for (int64_t z = 0; z < nz; ++z)
        for (int64_t j = 0; j < ny; ++j) {
            float* dst = out + z * plane + j * nx;
            std::fill(dst, dst + nx, 0.0f);
            const float* w = k[1].weights.data() + j * k[1].taps;
            for (int m = 0; m < k[1].taps; ++m) {
                const int64_t s = j + m - k[1].radius;
                if (s < 0 || s >= ny || w[m] == 0.0f) continue;
                const float* src = tmp + z * plane + s * nx;
                const float wm = w[m];
                for (int64_t i = 0; i < nx; ++i) dst[i] += wm * src[i];
            }
        }
    // z: out -> tmp (plane-wise), then copy back to out
    for (int64_t z = 0; z < nz; ++z) {
        float* dst = tmp + z * plane;
        std::fill(dst, dst + plane, 0.0f);
        const float* w = k[2].weights.data() + z * k[2].taps;
        for (int m = 0; m < k[2].taps; ++m) {
            const int64_t s = z + m - k[2].radius;
            if (s < 0 || s >= nz || w[m] == 0.0f) continue;
            const float* src = out + s * plane;
            const float wm = w[m];
            for (int64_t i = 0; i < plane; ++i) dst[i] += wm * src[i];
        }
    }
    std::memcpy(out, tmp, static_cast<size_t>(plane * nz) * sizeof(float));
}

constexpr double kColouredFwhmMm = 6.0;
constexpr double kDriftPeriodSeconds = 256.0;
constexpr double kAirRayleighSigma = 32.0;

SimulatedRun simulate(const SimulateOptions& o) {
    if (!(o.noisePercent >= 0.0) || !(o.colouredPercent >= 0.0) || !(o.driftPercent >= 0.0) ||
        !std::isfinite(o.noisePercent + o.colouredPercent + o.driftPercent + o.activationPercent))
        throw Error("simulate: noise, coloured and drift percentages must be finite and >= 0, activation finite");
    SimulatedRun run;
    const Structural s = loadStructural(o);
    Json structInfo;
    run.structural = structuralImage(s, o.size, structInfo);

    const FunctionalGeometry g = functionalGeometry(o.size);
    const Mat4 A = functionalAffine(s, g);
    const Dims fd = g.dims;
    const size_t V = voxelCount(fd);
    const int64_t T = g.timepoints;

    // Events: blocks of blockSeconds on / off from firstOnset, whole blocks only.
    const double runSeconds = static_cast<double>(T) * g.tr;
    for (int b = 0;; ++b) {
        // Rounded to the microsecond so that 3 * 21.6 prints as 64.8.
        const double onset = std::round((g.firstOnset + 2.0 * g.blockSeconds * b) * 1e6) / 1e6;
        if (onset + g.blockSeconds > runSeconds + 1e-9) break;
        Event e;
        e.onset = onset;
        e.duration = g.blockSeconds;
        e.trialType = "task";
        e.line = static_cast<size_t>(b) + 2;  // events.tsv: header on line 1
        run.events.push_back(e);
    }
    const std::vector<double> response = blockResponse(run.events, T, g.tr);

    // Per functional voxel: baseline, activation weight, truth, drift parameters.
    run.truth = FloatVolume(Grid{fd, A}, 0.0f);
    std::vector<float> baseline(V), activation(V), driftCos(V), driftSin(V), driftAmp(V);
    const Mat4 toStruct = multiply(inverseAffine(s.affine), A);
    int sub[3];
    for (int c = 0; c < 3; ++c)
        sub[c] = std::max(2, static_cast<int>(std::ceil(g.voxelMm[c] / (2.0 * std::min({s.spacing[0], s.spacing[1], s.spacing[2]})) - 1e-9)));
    std::vector<float> t2(voxelCount(s.dims));
    for (size_t v = 0; v < t2.size(); ++v) t2[v] = t2StarOf(s.t1[v], s.head[v] != 0, s.brain[v] != 0);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, fd[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + fd[0] * (j + fd[1] * k));
                    // Average of the T2* map and the head mask over the voxel's footprint.
                    double sumT2 = 0.0, sumHead = 0.0;
                    for (int c = 0; c < sub[2]; ++c)
                        for (int b = 0; b < sub[1]; ++b)
                            for (int a = 0; a < sub[0]; ++a) {
                                const Vec3 idx{static_cast<double>(i) + (a + 0.5) / sub[0] - 0.5,
                                               static_cast<double>(j) + (b + 0.5) / sub[1] - 0.5,
                                               static_cast<double>(k) + (c + 0.5) / sub[2] - 0.5};
                                const Vec3 q = transformPoint(toStruct, idx);
                                double t2Value, headValue;
                                trilinear2(t2.data(), s.head.data(), s.dims, q[0], q[1], q[2], t2Value, headValue);
                                sumT2 += t2Value;
                                sumHead += headValue;
                            }
                    const double count = static_cast<double>(sub[0] * sub[1] * sub[2]);
                    const double headFraction = sumHead / count;
                    double n1, n2;
                    normalPair(counterHash(o.seed, kStreamAir, v, 0), n1, n2);
                    const double air = kAirRayleighSigma * std::sqrt(n1 * n1 + n2 * n2);
                    baseline[v] = static_cast<float>(sumT2 / count + (1.0 - headFraction) * air);

                    const Vec3 w = transformPoint(A, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                    double act = 0.0;
                    float truth = 0.0f;
                    for (const Region& r : kRegions) {
                        const double dx = w[0] - r.centre[0], dy = w[1] - r.centre[1], dz = w[2] - r.centre[2];
                        const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
                        act += r.sign * r.amplitudeScale * regionWeight(dist, r.radiusMm);
                        if (dist <= r.radiusMm) truth = static_cast<float>(r.sign);
                    }
                    activation[v] = static_cast<float>(act * o.activationPercent / 100.0);
                    run.truth.voxels[v] = truth;

                    const double amp = 0.5 + 0.5 * uniformOpen(counterHash(o.seed, kStreamDriftAmp, v, 0));
                    const double phase = 2.0 * kPi * uniformOpen(counterHash(o.seed, kStreamDriftPhase, v, 0));
                    driftAmp[v] = static_cast<float>(amp);
                    driftCos[v] = static_cast<float>(amp * std::cos(phase));
                    driftSin[v] = static_cast<float>(amp * std::sin(phase));
                }
    });

    // Run-wide drift shape: linear and quadratic (Legendre) terms with random
    // signs and sizes, plus a slow sinusoid (per-voxel phase), scaled so that
    // |drift| <= driftPercent of the baseline.
    const double u1 = uniformOpen(counterHash(o.seed, kStreamGlobal, 0, 0));
    const double u2 = uniformOpen(counterHash(o.seed, kStreamGlobal, 1, 0));
    const double g1 = (u1 < 0.5 ? -1.0 : 1.0) * (0.6 + 0.8 * std::fabs(u1 - 0.5));
    const double g2 = (u2 < 0.5 ? -1.0 : 1.0) * (0.2 + 0.6 * std::fabs(u2 - 0.5));
    const double g3 = 0.35;
    const double driftScale = o.driftPercent / 100.0 / (std::fabs(g1) + std::fabs(g2) + g3);
    std::vector<float> driftPoly(static_cast<size_t>(T)), driftSinT(static_cast<size_t>(T)), driftCosT(static_cast<size_t>(T));
    for (int64_t t = 0; t < T; ++t) {
        const double tau = T > 1 ? 2.0 * static_cast<double>(t) / static_cast<double>(T - 1) - 1.0 : 0.0;
        const double p2 = 1.5 * tau * tau - 0.5;
        const double wt = 2.0 * kPi * static_cast<double>(t) * g.tr / kDriftPeriodSeconds;
        driftPoly[static_cast<size_t>(t)] = static_cast<float>(driftScale * (g1 * tau + g2 * p2));
        // sin(wt + phase) = sin(wt)·cos(phase) + cos(wt)·sin(phase)
        driftSinT[static_cast<size_t>(t)] = static_cast<float>(driftScale * g3 * std::sin(wt));
        driftCosT[static_cast<size_t>(t)] = static_cast<float>(driftScale * g3 * std::cos(wt));
    }

    // Coloured noise: white field smoothed to 6 mm FWHM, rescaled to unit
    // variance exactly (per position, the borders included).
    const double sigmaMm = kColouredFwhmMm / (2.0 * std::sqrt(2.0 * std::log(2.0)));
    const AxisKernel kernels[3] = {axisKernel(fd[0], sigmaMm / g.voxelMm[0]), axisKernel(fd[1], sigmaMm / g.voxelMm[1]),
                                   axisKernel(fd[2], sigmaMm / g.voxelMm[2])};
    std::vector<float> fieldScale(V);
    for (int64_t k = 0; k < fd[2]; ++k)
        for (int64_t j = 0; j < fd[1]; ++j)
            for (int64_t i = 0; i < fd[0]; ++i)
                fieldScale[static_cast<size_t>(i + fd[0] * (j + fd[1] * k))] = static_cast<float>(
                    1.0 / std::sqrt(kernels[0].variance[static_cast<size_t>(i)] * kernels[1].variance[static_cast<size_t>(j)] *
                                    kernels[2].variance[static_cast<size_t>(k)]));

    // The run, volume by volume.
    NiftiHeader h = makeHeader({fd[0], fd[1], fd[2], T}, DataType::Int16);
    setAffine(h, A, 1, 1);
    h.pixdim[4] = g.tr;
    h.xyztUnits = 2 | 8;  // mm, s
    h.sclSlope = 1.0;
    h.sclInter = 0.0;
    h.description = "boldcast simulate seed " + std::to_string(o.seed);
    std::vector<uint8_t> bytes(V * static_cast<size_t>(T) * sizeof(int16_t));
    struct Scratch {
        std::vector<float> white, field, smooth, tmp;
        std::vector<int16_t> out;
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    const float white = static_cast<float>(o.noisePercent / 100.0);
    const float coloured = static_cast<float>(o.colouredPercent / 100.0);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, T, 1), [&](const tbb::blocked_range<int64_t>& range) {
        Scratch& sc = scratch.local();
        if (sc.white.size() != V) {
            sc.white.resize(V);
            sc.field.resize(V);
            sc.smooth.resize(V);
            sc.tmp.resize(V);
            sc.out.resize(V);
        }
        for (int64_t t = range.begin(); t != range.end(); ++t) {
            for (size_t v = 0; v < V; ++v) {
                normalPairFloat(counterHash(o.seed, kStreamNoise, v, static_cast<uint64_t>(t)), sc.white[v], sc.field[v]);
            }
            smoothVolume(sc.field.data(), sc.smooth.data(), sc.tmp.data(), fd, kernels);
            const size_t ts = static_cast<size_t>(t);
            const float bold = static_cast<float>(response[ts]);
            const float poly = driftPoly[ts], st = driftSinT[ts], ct = driftCosT[ts];
            for (size_t v = 0; v < V; ++v) {
                const float b = baseline[v];
                const float rel = 1.0f + activation[v] * bold + driftAmp[v] * poly + driftCos[v] * st + driftSin[v] * ct +
                                  white * sc.white[v] + coloured * fieldScale[v] * sc.smooth[v];
                const float y = std::round(b * rel);
                sc.out[v] = static_cast<int16_t>(std::clamp(y, -32768.0f, 32767.0f));
            }
            std::memcpy(bytes.data() + ts * V * sizeof(int16_t), sc.out.data(), V * sizeof(int16_t));
        }
    });
    run.functional = NiftiImage(std::move(h), std::move(bytes));

    // Description.
    Json d = Json::object();
    d.set("generator", "boldcast simulate");
    d.set("size", o.size == SimulateSize::Hcp ? "hcp" : "seed");
    if (o.seed <= (1ULL << 53))
        d.set("seed", Json(static_cast<unsigned long long>(o.seed)));
    else
        d.set("seed", std::to_string(o.seed));
    Json src = Json::object();
    src.set("kind", s.source);
    if (!s.path.empty()) src.set("path", s.path);
    d.set("structuralSource", src);
    d.set("structural", structInfo);

    Json f = Json::object();
    f.set("dims", Json::arrayOf(std::vector<int64_t>{fd[0], fd[1], fd[2]}));
    f.set("timepoints", T);
    f.set("trSeconds", g.tr);
    f.set("voxelSizeMm", vec3Json(g.voxelMm));
    f.set("affine", affineRows(A));
    f.set("orientation", axisOrientation(A).code());
    Json tilt = Json::object();
    tilt.set("aboutLeftRightDegrees", kTiltLeftRightDeg);
    tilt.set("aboutSuperiorDegrees", kTiltSuperiorDeg);
    tilt.set("iAxisFlipped", true);
    f.set("obliquity", tilt);
    f.set("datatype", "int16");
    d.set("functional", f);
    d.set("trSeconds", g.tr);
    d.set("timepoints", T);

    Json design = Json::object();
    design.set("trialType", "task");
    design.set("blockSeconds", g.blockSeconds);
    design.set("restSeconds", g.blockSeconds);
    design.set("blockVolumes", static_cast<int64_t>(std::llround(g.blockSeconds / g.tr)));
    design.set("firstOnsetSeconds", g.firstOnset);
    Json onsets = Json::array();
    for (const Event& e : run.events) onsets.push(e.onset);
    design.set("onsetsSeconds", onsets);
    design.set("response", "boxcar (TR/16) convolved with the canonical HRF, sampled at t*TR, peak 1");
    d.set("design", design);

    Json regions = Json::array();
    for (const Region& r : kRegions) {
        Json j = Json::object();
        j.set("name", r.name);
        j.set("centreMm", vec3Json(r.centre));
        j.set("radiusMm", r.radiusMm);
        j.set("edgeMm", kRegionEdgeMm);
        j.set("sign", static_cast<int>(r.sign));
        j.set("amplitudePercent", r.sign * r.amplitudeScale * o.activationPercent);
        int64_t count = 0;
        for (int64_t k = 0; k < fd[2]; ++k)
            for (int64_t jj = 0; jj < fd[1]; ++jj)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const Vec3 w = transformPoint(A, {static_cast<double>(i), static_cast<double>(jj), static_cast<double>(k)});
                    const double dx = w[0] - r.centre[0], dy = w[1] - r.centre[1], dz = w[2] - r.centre[2];
                    if (std::sqrt(dx * dx + dy * dy + dz * dz) <= r.radiusMm) ++count;
                }
        j.set("truthVoxels", count);
        regions.push(j);
    }
    d.set("regions", regions);
    d.set("truth", "voxel centres within a region's radius: +1 positive, -1 negative; the signal tapers (cosine) over radius +/- edgeMm");

    Json noise = Json::object();
    noise.set("whitePercent", o.noisePercent);
    noise.set("colouredPercent", o.colouredPercent);
    noise.set("colouredFwhmMm", kColouredFwhmMm);
    noise.set("driftPercent", o.driftPercent);
    noise.set("driftLinear", g1);
    noise.set("driftQuadratic", g2);
    noise.set("driftSinusoid", g3);
    noise.set("driftPeriodSeconds", kDriftPeriodSeconds);
    noise.set("driftPerVoxelAmplitude", "uniform [0.5, 1]");
    noise.set("backgroundRayleighSigma", kAirRayleighSigma);
    d.set("noise", noise);
    d.set("activationPercent", o.activationPercent);
    d.set("rng", "SplitMix64 counter hash of (seed, stream, voxel, t); Box-Muller normals");
    run.description = d;
    return run;
}

void writeTextAtomically(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp." + std::to_string(static_cast<long long>(::getpid()));
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw IoError(tmp, std::string("cannot create: ") + std::strerror(errno));
    const size_t written = std::fwrite(text.data(), 1, text.size(), f);
    const bool ok = written == text.size() && std::fflush(f) == 0;
    const int err = errno;
    if (std::fclose(f) != 0 || !ok) {
        std::remove(tmp.c_str());
        throw IoError(tmp, std::string("write failed: ") + std::strerror(err));
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = errno;
        std::remove(tmp.c_str());
        throw IoError(path, std::string("cannot rename into place: ") + std::strerror(e));
    }
}

std::string formatSeconds(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

}  // namespace

SimulatedRun simulateRun(const SimulateOptions& options) {
    if (options.threads < 0) throw Error("simulate: threads = " + std::to_string(options.threads) + ": must be >= 0");
    if (options.threads > 0) {
        tbb::task_arena arena(options.threads);
        return arena.execute([&] { return simulate(options); });
    }
    return simulate(options);
}

std::vector<std::string> writeSimulatedRun(const SimulatedRun& run, const std::string& directory) {
    namespace fs = std::filesystem;
    const std::string where = directory.empty() ? std::string(".") : directory;
    std::error_code ec;
    fs::create_directories(where, ec);
    if (ec || !fs::is_directory(where)) throw IoError(where, "cannot create the directory: " + ec.message());
    const std::string dir = where.back() == '/' ? where : where + "/";
    std::vector<std::string> paths;

    const std::string structPath = dir + "struct.nii.gz";
    writeNifti(structPath, run.structural);
    paths.push_back(structPath);

    const std::string funcPath = dir + "func.nii.gz";
    writeNifti(funcPath, run.functional);
    paths.push_back(funcPath);

    std::string tsv = "onset\tduration\ttrial_type\n";
    for (const Event& e : run.events)
        tsv += formatSeconds(e.onset) + "\t" + formatSeconds(e.duration) + "\t" + (e.trialType.empty() ? "n/a" : e.trialType) + "\n";
    const std::string eventsPath = dir + "events.tsv";
    writeTextAtomically(eventsPath, tsv);
    paths.push_back(eventsPath);

    const Grid& grid = run.truth.grid;
    NiftiHeader th = makeHeader({grid.dims[0], grid.dims[1], grid.dims[2]}, DataType::Float32);
    const int code = run.functional.header.sformCode > 0 ? run.functional.header.sformCode : 2;
    setAffine(th, grid.indexToWorld, code, code);
    th.description = "boldcast simulate truth: +1 positive, -1 negative";
    std::vector<uint8_t> truthBytes(run.truth.voxels.size() * sizeof(float));
    if (!truthBytes.empty()) std::memcpy(truthBytes.data(), run.truth.voxels.data(), truthBytes.size());
    const std::string truthPath = dir + "truth.nii.gz";
    writeNifti(truthPath, NiftiImage(std::move(th), std::move(truthBytes)));
    paths.push_back(truthPath);

    const std::string jsonPath = dir + "simulation.json";
    writeTextAtomically(jsonPath, run.description.dump(2) + "\n");
    paths.push_back(jsonPath);
    return paths;
}

}  // namespace boldcast
