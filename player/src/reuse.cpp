#include "boldcast/reuse.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "boldcast/affine.h"

namespace boldcast {

namespace {

bool sameClips(const std::vector<ClipPlane>& a, const std::vector<ClipPlane>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
        if (a[i].normal != b[i].normal || a[i].offset != b[i].offset) return false;
    return true;
}

bool sameCamera(const Camera& a, const Camera& b) {
    return a.azimuthDeg == b.azimuthDeg && a.elevationDeg == b.elevationDeg && a.zoom == b.zoom && a.panX == b.panX &&
           a.panY == b.panY && a.perspective == b.perspective && a.fovDeg == b.fovDeg && a.eyeOffsetMm == b.eyeOffsetMm;
}

// The solution x of M·x = r for M's columns c0, c1, c2 (Cramer's rule); false when M is singular.
bool solve3(const double c0[3], const double c1[3], const double c2[3], const double r[3], double x[3]) {
    const auto det = [](const double a[3], const double b[3], const double c[3]) {
        return a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1]) + c[0] * (a[1] * b[2] - a[2] * b[1]);
    };
    const double d = det(c0, c1, c2);
    if (!(std::fabs(d) > 1e-300)) return false;
    x[0] = det(r, c1, c2) / d;
    x[1] = det(c0, r, c2) / d;
    x[2] = det(c0, c1, r) / d;
    return true;
}

// The pixels whose centres can see a box whose corners project within [x0, x1] × [y0, y1]
// (a convex box wholly in front of the eye projects inside its corners' hull), one
// pixel wider each way (far more than the float rounding of the rays, a small fraction
// of a pixel), clipped to the frame. Pixel centres lie at whole coordinates.
ScreenRect screenRect(double x0, double y0, double x1, double y1, int width, int height) {
    ScreenRect r;
    r.x0 = static_cast<int>(std::max(0.0, std::floor(x0) - 1.0));
    r.y0 = static_cast<int>(std::max(0.0, std::floor(y0) - 1.0));
    r.x1 = static_cast<int>(std::min(static_cast<double>(width), std::ceil(x1) + 2.0));
    r.y1 = static_cast<int>(std::min(static_cast<double>(height), std::ceil(y1) + 2.0));
    return r;
}

// The pixels a box can cover (screenRect of its corners' projections): the box's corners
// in brick index space, or, with toBrick, in a space that maps to it. False when a corner
// is not in front of the eye (the box may then cover any pixel).
bool projectBox(const shared::ViewRays& rays, const double lo[3], const double hi[3], const Mat4* toBrick, int width, int height,
                ScreenRect& out) {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (int c = 0; c < 8; ++c) {
        Vec3 q = {c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]};
        if (toBrick) q = transformPoint(*toBrick, q);
        const double p[3] = {q[0], q[1], q[2]};
        double px, py;
        if (!projectPoint(rays, p, px, py)) return false;
        x0 = std::min(x0, px);
        x1 = std::max(x1, px);
        y0 = std::min(y0, py);
        y1 = std::max(y1, py);
    }
    out = screenRect(x0, y0, x1, y1, width, height);
    return true;
}

}  // namespace

bool sameView(const RenderSettings& a, const RenderSettings& b) {
    return a.width == b.width && a.height == b.height && a.mode == b.mode && a.blend == b.blend && a.windowLo == b.windowLo &&
           a.windowHi == b.windowHi && a.tf.table == b.tf.table && a.lut.rgb == b.lut.rgb && a.thresholdPos == b.thresholdPos &&
           a.thresholdNeg == b.thresholdNeg && a.posLut.rgb == b.posLut.rgb && a.negLut.rgb == b.negLut.rgb &&
           a.activityOpacity == b.activityOpacity && a.step == b.step && a.ert == b.ert && a.useErt == b.useErt && a.skip == b.skip &&
           sameClips(a.clips, b.clips) && sameCamera(a.camera, b.camera);
}

bool projectPoint(const shared::ViewRays& v, const double p[3], double& px, double& py) {
    const double base[3] = {v.base.x, v.base.y, v.base.z}, du[3] = {v.du.x, v.du.y, v.du.z}, dv[3] = {v.dv.x, v.dv.y, v.dv.z};
    double x[3], u, w;
    if (v.perspective != 0) {
        // p − eye = λ·(base + u·du + v·dv): solve for (λ, λu, λv).
        const double r[3] = {p[0] - v.eye.x, p[1] - v.eye.y, p[2] - v.eye.z};
        if (!solve3(base, du, dv, r, x) || !(x[0] > 1e-9)) return false;
        u = x[1] / x[0];
        w = x[2] / x[0];
    } else {
        // p = base + u·du + v·dv + t·dir.
        const double dir[3] = {v.dir.x, v.dir.y, v.dir.z};
        const double r[3] = {p[0] - base[0], p[1] - base[1], p[2] - base[2]};
        if (!solve3(du, dv, dir, r, x)) return false;
        u = x[0];
        w = x[1];
    }
    px = (u - static_cast<double>(v.uOffset)) / static_cast<double>(v.uScale);
    py = (w - static_cast<double>(v.vOffset)) / static_cast<double>(v.vScale);
    return std::isfinite(px) && std::isfinite(py);
}

std::vector<ScreenRect> changedRects(const BcvFile& file, const shared::ViewRays& rays, int width, int height, int cellSize,
                                    const std::vector<uint8_t>& bricksA, const std::vector<uint8_t>& bricksB) {
    const BrickGrid& g = file.bricks();
    std::vector<ScreenRect> out;
    const ScreenRect whole{0, 0, width, height};
    const double B = g.brickSize, S = cellSize;
    for (uint64_t b = 0; b < g.count(); ++b) {
        if (!(bricksA[static_cast<size_t>(b)] || bricksB[static_cast<size_t>(b)])) continue;
        const int64_t bi[3] = {static_cast<int64_t>(b % static_cast<uint64_t>(g.bricks[0])),
                               static_cast<int64_t>((b / static_cast<uint64_t>(g.bricks[0])) % static_cast<uint64_t>(g.bricks[1])),
                               static_cast<int64_t>(b / static_cast<uint64_t>(g.bricks[0] * g.bricks[1]))};
        // Brick b's voxel-centred box [b·B − ½, (b+1)·B − ½) lends its bit to the cells it
        // reaches, the one ending on its lower face included: [b·B − S, (b+1)·B) per axis,
        // then a voxel more for the rounding of sample positions (not clamped to the volume
        // box: rounding past its faces lands in pad cells, which sample activity too).
        double lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = static_cast<double>(bi[a]) * B - S - 1.0;
            hi[a] = (static_cast<double>(bi[a]) + 1) * B + 1.0;
        }
        ScreenRect r;
        if (!projectBox(rays, lo, hi, nullptr, width, height, r)) return {whole};
        if (!r.empty()) out.push_back(r);
    }
    return out;
}

std::vector<ScreenRect> visibleActivityRects(const BcvFile& file, const RenderSettings& s, const shared::ViewRays& rays,
                                            const uint8_t* voxels, float scale) {
    std::vector<ScreenRect> out;
    if (file.timesteps() == 0) return out;
    const Grid& fg = file.functionalGrid();
    const std::array<int64_t, 3> n = fg.dims;
    const bool int16 = file.activityType() == BcvActivityType::Int16;
    // Slightly below the lower threshold, as SkipGrid's brick rule: a trilinear sample may
    // round an ulp past its corners.
    const double thr = std::min(s.thresholdPos, s.thresholdNeg) * (1.0 - 1e-5);
    const auto visible = [&](int64_t i) {
        int v;
        if (int16) {
            int16_t q;
            std::memcpy(&q, voxels + 2 * i, 2);
            v = q;
        } else {
            v = static_cast<int8_t>(voxels[i]);
        }
        return std::fabs(static_cast<double>(scale) * v) >= thr;
    };
    const Mat4 funcToBrick = multiply(inverseAffine(file.brickSpace().indexToWorld), fg.indexToWorld);
    const int width = s.width, height = s.height;
    const ScreenRect whole{0, 0, width, height};
    for (int64_t bz = 0; bz < n[2]; ++bz)
        for (int64_t by = 0; by < n[1]; ++by)
            for (int64_t bx = 0; bx < n[0]; ++bx) {
                if (!visible(bx + n[0] * (by + n[1] * bz))) continue;
                // Samples within one voxel of it: (b − 1, b + 1) per axis, widened.
                const double fx = static_cast<double>(bx), fy = static_cast<double>(by), fz = static_cast<double>(bz);
                const double lo[3] = {fx - 1.01, fy - 1.01, fz - 1.01}, hi[3] = {fx + 1.01, fy + 1.01, fz + 1.01};
                ScreenRect r;
                if (!projectBox(rays, lo, hi, &funcToBrick, width, height, r)) return {whole};
                if (!r.empty()) out.push_back(r);
            }
    return out;
}

int64_t rectMask(const std::vector<ScreenRect>& rects, int width, int height, std::vector<uint8_t>& mask) {
    mask.assign(static_cast<size_t>(width) * static_cast<size_t>(height), 0);
    for (const ScreenRect& r : rects)
        for (int y = r.y0; y < r.y1; ++y)
            std::memset(mask.data() + static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(r.x0), 1,
                        static_cast<size_t>(r.x1 - r.x0));
    return std::count(mask.begin(), mask.end(), uint8_t(1));
}

}  // namespace boldcast
