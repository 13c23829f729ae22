// The simulator's functional grid: its size and TR, the oblique affine centred
// on the brain, and the structural's T2*-like map resampled onto it as the
// run's baseline.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "boldcast/error.h"
#include "simulate_internal.h"

namespace boldcast {
namespace sim {

Mat4 rotation(int a, int b, double degrees) {
    const double r = degrees * kPi / 180.0, c = std::cos(r), s = std::sin(r);
    Mat4 m = identity4();
    m[a][a] = c;
    m[a][b] = -s;
    m[b][a] = s;
    m[b][b] = c;
    return m;
}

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

std::vector<float> functionalBaseline(const Structural& s, const FunctionalGeometry& g, const Mat4& A, uint64_t seed) {
    const Dims fd = g.dims;
    std::vector<float> baseline(voxelCount(fd));
    const Mat4 toStruct = multiply(inverseAffine(s.affine), A);
    // Footprint samples per axis: at least two, and at most half a structural voxel apart.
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
                    normalPair(counterHash(seed, kStreamAir, v, 0), n1, n2);
                    const double air = kAirRayleighSigma * std::sqrt(n1 * n1 + n2 * n2);
                    baseline[v] = static_cast<float>(sumT2 / count + (1.0 - headFraction) * air);
                }
    });
    return baseline;
}

std::vector<Tissue> functionalTissue(const Structural& s, const Dims& fd, const Mat4& A) {
    std::vector<Tissue> tissue(voxelCount(fd), Tissue::Outside);
    const Mat4 toStruct = multiply(inverseAffine(s.affine), A);
    std::vector<float> brain(s.brain.begin(), s.brain.end());
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, fd[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const Vec3 q = transformPoint(toStruct, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                    double t1, inBrain;
                    trilinear2(s.t1.data(), brain.data(), s.dims, q[0], q[1], q[2], t1, inBrain);
                    Tissue c = Tissue::Outside;
                    if (inBrain >= 0.5) c = t1 < 60.0 ? Tissue::Csf : (t1 >= 100.0 ? Tissue::White : Tissue::Grey);
                    tissue[static_cast<size_t>(i + fd[0] * (j + fd[1] * k))] = c;
                }
    });
    return tissue;
}

}  // namespace sim
}  // namespace boldcast
