// The CPU raycaster: hierarchical brick skipping over the .bcv octree, a fixed
// sample lattice per ray, front-to-back compositing with the formulas of
// render_shared.h, early ray termination.
#include "boldcast/raycast.h"

#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>

#include "boldcast/error.h"

namespace boldcast {

namespace {

constexpr double kPi = 3.14159265358979323846;

struct V3 {
    float x, y, z;
};

struct Ray {
    V3 o, d;        // brick-space index coordinates; |d| = 1 voxel per unit t
    float invD[3];  // 1 / d per axis (infinite where d is 0), for the DDA
    V3 fo, fd;      // the same ray in functional index coordinates
    float t0, t1;   // volume box (the lattice starts at t0)
    float c0, c1;   // after the clip planes
};

double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross3(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalize3(const Vec3& a) {
    const double n = std::sqrt(dot3(a, a));
    return {a[0] / n, a[1] / n, a[2] / n};
}
Vec3 linear(const Mat4& m, const Vec3& v) {
    return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

}  // namespace

struct CpuRenderer::Impl {
    const BcvFile* f = nullptr;
    Grid space;  // the brick grid's space: structural, or functional when there is none
    Mat4 i2w, w2i, toFunc;
    bool hasStruct = false, hasFunc = false;
    std::array<int64_t, 3> n{}, fn{};
    const uint8_t* s8 = nullptr;
    const uint16_t* s16 = nullptr;
    float sScale = 1, sOffset = 0;
    // Activity of the cached time step.
    int64_t cachedTime = -1;
    std::vector<uint8_t> scratch;
    const uint8_t* act = nullptr;
    bool act16 = true;
    float actScale = 1;
    std::mutex cacheMutex;
    // Display window from the file.
    double fileLo = 0, fileHi = 1;

    // Per-render state.
    RenderSettings s;
    float corrected[shared::kTfSize];
    float lutRgb[shared::kTfSize][3], posRgb[shared::kTfSize][3], negRgb[shared::kTfSize][3];
    float winLo = 0, winHi = 1, thrPos = 1, thrNeg = 1, dt = 1;
    std::vector<std::vector<uint8_t>> vis;  // visibility pyramid, level 0 = bricks
    std::vector<std::array<int64_t, 3>> visDims;
    int brick = 16;
};

CpuRenderer::CpuRenderer(std::shared_ptr<const BcvFile> file) : impl_(std::make_unique<Impl>()), file_(std::move(file)) {
    Impl& m = *impl_;
    m.f = file_.get();
    m.hasStruct = file_->hasStructural();
    m.hasFunc = file_->timesteps() > 0;
    m.space = file_->brickSpace();
    m.i2w = m.space.indexToWorld;
    m.w2i = inverseAffine(m.i2w);
    m.n = m.space.dims;
    if (m.hasStruct) {
        const uint8_t* v = file_->structuralVoxels();
        if (file_->structuralType() == BcvStructuralType::UInt8) m.s8 = v;
        else m.s16 = reinterpret_cast<const uint16_t*>(v);
        m.sScale = static_cast<float>(file_->structuralScale());
        m.sOffset = static_cast<float>(file_->structuralOffset());
        const Json& meta = file_->metadata();
        const Json* w = meta.find("display") ? meta["display"].find("window") : nullptr;
        if (w && w->isArray() && w->size() == 2) {
            m.fileLo = (*w)[0].asNumber();
            m.fileHi = (*w)[1].asNumber();
        } else {
            const Json& r = meta["structural"]["value_range"];
            m.fileLo = r[0].asNumber();
            m.fileHi = r[1].asNumber();
        }
        if (!(m.fileHi > m.fileLo)) m.fileHi = m.fileLo + 1;
    }
    if (m.hasFunc) {
        m.toFunc = multiply(inverseAffine(file_->functionalGrid().indexToWorld), m.i2w);
        m.fn = file_->functionalGrid().dims;
        m.act16 = file_->activityType() == BcvActivityType::Int16;
    }
    m.brick = file_->bricks().brickSize;
}

CpuRenderer::~CpuRenderer() = default;

RenderSettings CpuRenderer::resolved(const RenderSettings& in) const {
    const Impl& m = *impl_;
    RenderSettings s = in;
    if (s.width < 1 || s.height < 1 || s.width > 16384 || s.height > 16384)
        throw FormatError("--size", "", toString(s.width) + "x" + toString(s.height), "each side must be 1..16384 pixels");
    if (!(s.step > 0.01) || s.step > 16) throw FormatError("--step", "", toString(s.step), "must be 0.01..16 voxels");
    if (!(s.ert > 0) || s.ert > 1) throw FormatError("--ert", "", toString(s.ert), "must be in (0, 1]");
    if (s.windowLo == 0 && s.windowHi == 0) {
        s.windowLo = m.fileLo;
        s.windowHi = m.fileHi;
    }
    if (!(s.windowHi > s.windowLo)) throw FormatError("--window", "", toString(s.windowLo) + "," + toString(s.windowHi), "needs LO < HI");
    if (s.tf.table.empty()) s.tf = presetTf("translucent");
    if (s.lut.name.empty()) s.lut = builtinLut("gray");
    if (s.posLut.name.empty()) s.posLut = builtinLut("warm");
    if (s.negLut.name.empty()) s.negLut = builtinLut("cool");
    if (m.hasFunc) {
        const double def = m.f->metadata()["activity"].find("default_threshold")
                               ? m.f->metadata()["activity"]["default_threshold"].asNumber()
                               : 1.0;
        const double floorThr = m.f->metadata()["activity"].find("floor_threshold")
                                    ? m.f->metadata()["activity"]["floor_threshold"].asNumber()
                                    : 0.0;
        if (s.thresholdPos < 0) s.thresholdPos = def;
        if (s.thresholdNeg < 0) s.thresholdNeg = s.thresholdPos;
        // The player never goes below prep's floor: below it, prep zeroed the data anyway.
        s.thresholdPos = std::max(s.thresholdPos, floorThr);
        s.thresholdNeg = std::max(s.thresholdNeg, floorThr);
        if (!(s.thresholdPos > 0) || !(s.thresholdNeg > 0))
            throw FormatError("--threshold", "", toString(s.thresholdPos) + "," + toString(s.thresholdNeg), "must be > 0");
        if (s.time < 0 || s.time >= m.f->timesteps())
            throw FormatError("--time", "", toString(s.time), "outside 0.." + toString(m.f->timesteps() - 1));
    }
    if (s.mode < shared::kModeCombined || s.mode > shared::kModeMinIp) throw FormatError("--mode", "", toString(s.mode), "unknown mode");
    if (!m.hasStruct && (s.mode == shared::kModeStructural || s.mode == shared::kModeMip || s.mode == shared::kModeMinIp))
        throw FormatError(m.f->path(), "--mode",
                          s.mode == shared::kModeStructural ? "structural" : (s.mode == shared::kModeMip ? "mip" : "minip"),
                          "needs a structural volume, and this file has none (functional only)");
    if (!m.hasFunc && s.mode == shared::kModeActivity)
        throw FormatError(m.f->path(), "--mode", "activity", "needs activity, and this file has none (structural only)");
    return s;
}

namespace {

struct Accum {
    uint64_t rays = 0, samples = 0, zero = 0;
};

}  // namespace

std::vector<uint8_t> brickFlags(const BcvFile& f, const RenderSettings& s) {
    const bool hasStruct = f.hasStructural(), hasFunc = f.timesteps() > 0;
    const bool wantStruct = hasStruct && s.mode != shared::kModeActivity;
    const bool wantAct = hasFunc && (s.mode == shared::kModeCombined || s.mode == shared::kModeActivity);
    const BrickGrid& g = f.bricks();
    std::vector<uint8_t> flags(g.count(), 0);
    const EmptySpaceTable empty(s.tf);
    const MinMaxOctree* tree = wantStruct ? &f.structuralOctree() : nullptr;
    const bcv::ActivityBound* ab = wantAct ? f.stepBounds(s.time) : nullptr;
    const float sScale = static_cast<float>(f.structuralScale()), sOffset = static_cast<float>(f.structuralOffset());
    const float winLo = static_cast<float>(s.windowLo), winHi = static_cast<float>(s.windowHi);
    const float winInv = shared::windowInverse(winLo, winHi);
    const float thrPos = static_cast<float>(s.thresholdPos), thrNeg = static_cast<float>(s.thresholdNeg);
    for (uint64_t b = 0; b < g.count(); ++b) {
        bool v = false, va = false;
        if (wantStruct) {
            const float lo = sOffset + sScale * static_cast<float>(tree->levels[0][b].min);
            const float hi = sOffset + sScale * static_cast<float>(tree->levels[0][b].max);
            if (s.mode == shared::kModeMip) v = hi > winLo;
            else if (s.mode == shared::kModeMinIp) v = lo < winHi;
            else {
                // Widened by one entry: interpolation rounding may step one ulp outside [lo, hi].
                const int i0 = shared::tableIndex(shared::windowValue(lo, winLo, winInv)) - 1;
                const int i1 = shared::tableIndex(shared::windowValue(hi, winLo, winInv)) + 1;
                v = !empty.allZero(i0, i1);
            }
        }
        if (wantAct) va = ab[b].posMax >= thrPos || -ab[b].negMin >= thrNeg;
        // Without skipping every sample is classified in full (the brute-force reference).
        flags[b] = s.skip ? static_cast<uint8_t>((v ? 1 : 0) | (va ? 2 : 0)) : uint8_t(3);
    }
    return flags;
}

void CpuRenderer::render(const RenderSettings& settings, uint8_t* rgba, RenderStats* stats, float* rgbaFloat) {
    const auto start = std::chrono::steady_clock::now();
    Impl& m = *impl_;
    m.s = resolved(settings);
    const RenderSettings& s = m.s;
    m.dt = static_cast<float>(s.step);
    m.winLo = static_cast<float>(s.windowLo);
    m.winHi = static_cast<float>(s.windowHi);
    m.thrPos = static_cast<float>(s.thresholdPos);
    m.thrNeg = static_cast<float>(s.thresholdNeg);
    const float winInv = shared::windowInverse(m.winLo, m.winHi);
    for (int i = 0; i < shared::kTfSize; ++i) {
        m.corrected[i] = shared::correctOpacity(s.tf.table[static_cast<size_t>(i)], m.dt);
        for (int c = 0; c < 3; ++c) {
            m.lutRgb[i][c] = s.lut.rgb[static_cast<size_t>(i)][static_cast<size_t>(c)] / 255.0f;
            m.posRgb[i][c] = s.posLut.rgb[static_cast<size_t>(i)][static_cast<size_t>(c)] / 255.0f;
            m.negRgb[i][c] = s.negLut.rgb[static_cast<size_t>(i)][static_cast<size_t>(c)] / 255.0f;
        }
    }
    const bool wantStruct = m.hasStruct && s.mode != shared::kModeActivity;
    const bool wantAct = m.hasFunc && (s.mode == shared::kModeCombined || s.mode == shared::kModeActivity);
    if (wantAct) {
        std::lock_guard<std::mutex> lock(m.cacheMutex);
        if (m.cachedTime != s.time) {
            m.act = m.f->stepVolume(s.time, m.scratch);
            m.actScale = m.f->stepInfo(s.time).scale;
            m.cachedTime = s.time;
        }
    }

    // Brick visibility for these settings and this time step, then the pyramid above it.
    const BrickGrid& g = m.f->bricks();
    m.vis.assign(1, brickFlags(*m.f, s));
    m.visDims.assign(1, g.bricks);
    const uint64_t visibleBricks =
        static_cast<uint64_t>(std::count_if(m.vis[0].begin(), m.vis[0].end(), [](uint8_t b) { return b != 0; }));
    while (m.visDims.back()[0] > 1 || m.visDims.back()[1] > 1 || m.visDims.back()[2] > 1) {
        const auto cd = m.visDims.back();
        const std::array<int64_t, 3> pd = {(cd[0] + 1) / 2, (cd[1] + 1) / 2, (cd[2] + 1) / 2};
        std::vector<uint8_t> parent(static_cast<size_t>(pd[0] * pd[1] * pd[2]), 0);
        const auto& child = m.vis.back();
        for (int64_t z = 0; z < cd[2]; ++z)
            for (int64_t y = 0; y < cd[1]; ++y)
                for (int64_t x = 0; x < cd[0]; ++x)
                    if (child[static_cast<size_t>(x + cd[0] * (y + cd[1] * z))])
                        parent[static_cast<size_t>(x / 2 + pd[0] * (y / 2 + pd[1] * (z / 2)))] = 1;
        m.vis.push_back(std::move(parent));
        m.visDims.push_back(pd);
    }

    // Camera.
    const double nx = static_cast<double>(m.n[0]), ny = static_cast<double>(m.n[1]), nz = static_cast<double>(m.n[2]);
    const Vec3 centreIdx = {(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0};
    const Vec3 centre = transformPoint(m.i2w, centreIdx);
    double radius = 0;
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner = transformPoint(m.i2w, {c & 1 ? nx - 0.5 : -0.5, c & 2 ? ny - 0.5 : -0.5, c & 4 ? nz - 0.5 : -0.5});
        const Vec3 d = {corner[0] - centre[0], corner[1] - centre[1], corner[2] - centre[2]};
        radius = std::max(radius, std::sqrt(dot3(d, d)));
    }
    const double az = s.camera.azimuthDeg * kPi / 180.0;
    const double el = std::clamp(s.camera.elevationDeg, -89.9, 89.9) * kPi / 180.0;
    const Vec3 back = {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};  // centre -> eye
    const Vec3 forward = {-back[0], -back[1], -back[2]};
    const Vec3 right = normalize3(cross3(forward, {0, 0, 1}));
    const Vec3 up = cross3(right, forward);
    const double halfFov = s.camera.fovDeg * kPi / 360.0;
    const double dist = radius / std::sin(halfFov);
    const Vec3 eye = {centre[0] + back[0] * dist, centre[1] + back[1] * dist, centre[2] + back[2] * dist};
    const double zoom = s.camera.zoom > 0 ? s.camera.zoom : 1.0;
    const double halfH = s.camera.perspective ? std::tan(halfFov) / zoom : radius / zoom;
    const double aspect = static_cast<double>(s.width) / s.height;
    // Clip planes in brick-index space: (Lᵀn)·p <= offset - n·T.
    struct IdxPlane {
        Vec3 n;
        double c;
    };
    std::vector<IdxPlane> planes;
    for (const ClipPlane& cp : s.clips) {
        const Vec3 nw = normalize3(cp.normal);
        Vec3 ni{};
        for (int a = 0; a < 3; ++a) ni[a] = m.i2w[0][a] * nw[0] + m.i2w[1][a] * nw[1] + m.i2w[2][a] * nw[2];
        const double c = cp.offset / std::sqrt(dot3(cp.normal, cp.normal)) -
                         (nw[0] * m.i2w[0][3] + nw[1] * m.i2w[1][3] + nw[2] * m.i2w[2][3]);
        planes.push_back({ni, c});
    }

    auto makeRay = [&](int px, int py, Ray& r) -> bool {
        const double u = ((px + 0.5) / s.width * 2.0 - 1.0) * aspect + s.camera.panX;
        const double v = 1.0 - (py + 0.5) / s.height * 2.0 + s.camera.panY;
        Vec3 ow, dw;
        if (s.camera.perspective) {
            ow = eye;
            dw = normalize3({forward[0] + (u * right[0] + v * up[0]) * halfH, forward[1] + (u * right[1] + v * up[1]) * halfH,
                             forward[2] + (u * right[2] + v * up[2]) * halfH});
        } else {
            ow = {eye[0] + (u * right[0] + v * up[0]) * halfH, eye[1] + (u * right[1] + v * up[1]) * halfH,
                  eye[2] + (u * right[2] + v * up[2]) * halfH};
            dw = forward;
        }
        const Vec3 oi = transformPoint(m.w2i, ow);
        Vec3 di = linear(m.w2i, dw);
        di = normalize3(di);  // t in voxels of the brick space
        double t0 = 0.0, t1 = 1e30;
        for (int a = 0; a < 3; ++a) {
            const double lo = -0.5, hi = static_cast<double>(m.n[a]) - 0.5;
            if (std::fabs(di[a]) < 1e-12) {
                if (oi[a] < lo || oi[a] > hi) return false;
                continue;
            }
            double ta = (lo - oi[a]) / di[a], tb = (hi - oi[a]) / di[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        if (!(t1 > t0)) return false;
        double c0 = t0, c1 = t1;
        for (const IdxPlane& p : planes) {
            const double a = dot3(p.n, oi), b = dot3(p.n, di);
            if (std::fabs(b) < 1e-12) {
                if (a > p.c) return false;
                continue;
            }
            const double t = (p.c - a) / b;
            if (b > 0) c1 = std::min(c1, t);
            else c0 = std::max(c0, t);
        }
        r.o = {static_cast<float>(oi[0]), static_cast<float>(oi[1]), static_cast<float>(oi[2])};
        r.d = {static_cast<float>(di[0]), static_cast<float>(di[1]), static_cast<float>(di[2])};
        r.invD[0] = 1.0f / r.d.x;
        r.invD[1] = 1.0f / r.d.y;
        r.invD[2] = 1.0f / r.d.z;
        if (m.hasFunc) {
            const Vec3 fo = transformPoint(m.toFunc, oi), fd = linear(m.toFunc, di);
            r.fo = {static_cast<float>(fo[0]), static_cast<float>(fo[1]), static_cast<float>(fo[2])};
            r.fd = {static_cast<float>(fd[0]), static_cast<float>(fd[1]), static_cast<float>(fd[2])};
        }
        r.t0 = static_cast<float>(t0);
        r.t1 = static_cast<float>(t1);
        r.c0 = static_cast<float>(c0);
        r.c1 = static_cast<float>(c1);
        return c1 > c0;
    };

    const float maxX = static_cast<float>(m.n[0] - 1), maxY = static_cast<float>(m.n[1] - 1), maxZ = static_cast<float>(m.n[2] - 1);
    const int64_t sy = m.n[0], sz = m.n[0] * m.n[1];
    // always_inline: these run once per sample; a call per sample costs a third of the frame.
    auto trilinear = [&](const auto* vox, float x, float y, float z) __attribute__((always_inline)) -> float {
        // Trilinear, clamp-to-edge (as GL_CLAMP_TO_EDGE).
        x = shared::clamp(x, 0.0f, maxX);
        y = shared::clamp(y, 0.0f, maxY);
        z = shared::clamp(z, 0.0f, maxZ);
        const int64_t i0 = static_cast<int64_t>(x), j0 = static_cast<int64_t>(y), k0 = static_cast<int64_t>(z);
        const int64_t di = i0 + 1 < m.n[0] ? 1 : 0, dj = j0 + 1 < m.n[1] ? sy : 0, dk = k0 + 1 < m.n[2] ? sz : 0;
        const float fx = x - static_cast<float>(i0), fy = y - static_cast<float>(j0), fz = z - static_cast<float>(k0);
        const auto* p = vox + i0 + j0 * sy + k0 * sz;
        const float v000 = static_cast<float>(p[0]), v100 = static_cast<float>(p[di]);
        const float v010 = static_cast<float>(p[dj]), v110 = static_cast<float>(p[dj + di]);
        const float v001 = static_cast<float>(p[dk]), v101 = static_cast<float>(p[dk + di]);
        const float v011 = static_cast<float>(p[dk + dj]), v111 = static_cast<float>(p[dk + dj + di]);
        const float c00 = v000 + fx * (v100 - v000), c10 = v010 + fx * (v110 - v010);
        const float c01 = v001 + fx * (v101 - v001), c11 = v011 + fx * (v111 - v011);
        const float c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
        return c0 + fz * (c1 - c0);
    };
    auto structural = [&](float x, float y, float z) __attribute__((always_inline)) -> float {
        const float q = m.s8 ? trilinear(m.s8, x, y, z) : trilinear(m.s16, x, y, z);
        return m.sOffset + m.sScale * q;
    };
    const int64_t fsy = m.fn[0], fsz = m.fn[0] * m.fn[1];
    auto actAt = [&](int64_t i, int64_t j, int64_t k) -> float {
        if (i < 0 || j < 0 || k < 0 || i >= m.fn[0] || j >= m.fn[1] || k >= m.fn[2]) return 0.0f;
        const int64_t idx = i + fsy * j + fsz * k;
        if (m.act16) {
            int16_t q;
            std::memcpy(&q, m.act + 2 * idx, 2);
            return static_cast<float>(q);
        }
        return static_cast<float>(static_cast<int8_t>(m.act[idx]));
    };
    auto activity = [&](float x, float y, float z) __attribute__((always_inline)) -> float {
        // Trilinear with zero outside the functional grid (as GL_CLAMP_TO_BORDER, border 0).
        if (x <= -1.0f || y <= -1.0f || z <= -1.0f || x >= static_cast<float>(m.fn[0]) || y >= static_cast<float>(m.fn[1]) ||
            z >= static_cast<float>(m.fn[2]))
            return 0.0f;
        // x > -1 here, so truncating x + 1 is floor(x) + 1 (no libm floor call in the loop).
        const int64_t i0 = static_cast<int64_t>(x + 1.0f) - 1, j0 = static_cast<int64_t>(y + 1.0f) - 1,
                      k0 = static_cast<int64_t>(z + 1.0f) - 1;
        const float flx = static_cast<float>(i0), fly = static_cast<float>(j0), flz = static_cast<float>(k0);
        const float fx = x - flx, fy = y - fly, fz = z - flz;
        float v[8];
        if (i0 >= 0 && j0 >= 0 && k0 >= 0 && i0 + 1 < m.fn[0] && j0 + 1 < m.fn[1] && k0 + 1 < m.fn[2] && m.act16) {
            const int64_t base = i0 + fsy * j0 + fsz * k0;
            const int64_t off[8] = {0, 1, fsy, fsy + 1, fsz, fsz + 1, fsz + fsy, fsz + fsy + 1};
            for (int c = 0; c < 8; ++c) {
                int16_t q;
                std::memcpy(&q, m.act + 2 * (base + off[c]), 2);
                v[c] = static_cast<float>(q);
            }
        } else {
            for (int c = 0; c < 8; ++c) v[c] = actAt(i0 + (c & 1), j0 + ((c >> 1) & 1), k0 + ((c >> 2) & 1));
        }
        const float c00 = v[0] + fx * (v[1] - v[0]), c10 = v[2] + fx * (v[3] - v[2]);
        const float c01 = v[4] + fx * (v[5] - v[4]), c11 = v[6] + fx * (v[7] - v[6]);
        const float c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
        return m.actScale * (c0 + fz * (c1 - c0));
    };

    const bool mip = s.mode == shared::kModeMip, minip = s.mode == shared::kModeMinIp;
    const float ert = s.useErt ? static_cast<float>(s.ert) : 2.0f;
    tbb::enumerable_thread_specific<Accum> acc;

    tbb::parallel_for(tbb::blocked_range2d<int>(0, s.height, 16, 0, s.width, 16), [&](const tbb::blocked_range2d<int>& tile) {
        Accum& a = acc.local();
        for (int py = tile.rows().begin(); py < tile.rows().end(); ++py)
            for (int px = tile.cols().begin(); px < tile.cols().end(); ++px) {
                uint8_t* out = rgba + (static_cast<size_t>(py) * s.width + px) * 4;
                Ray r;
                float* outF = rgbaFloat ? rgbaFloat + (static_cast<size_t>(py) * s.width + px) * 4 : nullptr;
                if (!makeRay(px, py, r)) {
                    std::memset(out, 0, 4);
                    if (outF) std::fill(outF, outF + 4, 0.0f);
                    continue;
                }
                ++a.rays;
                float C[3] = {0, 0, 0}, A = 0, extreme = minip ? 1.0f : 0.0f;
                bool done = false;
                uint64_t raySamples = 0, rayZero = 0;
                // Samples k with ta <= t0 + k·dt < tb: one lattice for the whole ray.
                auto samples = [&](float ta, float tb, uint8_t bits) {
                    if (done || !(tb > ta)) return;
                    // Parts a brick's bounds rule out are exactly zero there: not evaluated.
                    const bool doStruct = wantStruct && (bits & 1), doAct = wantAct && (bits & 2);
                    // The ray's accumulators and the tables in locals: stores to captured floats would
                    // otherwise force the compiler to reload every table after each sample.
                    float c0 = C[0], c1 = C[1], c2 = C[2], opacity = A, ext = extreme;
                    uint64_t nSamples = 0, nZero = 0;
                    const float dt = m.dt, tBase = r.t0, winLo = m.winLo, thrP = m.thrPos, thrN = m.thrNeg;
                    const float* corr = m.corrected;
                    const float(*lut)[3] = m.lutRgb;
                    const bool over = s.blend == shared::kBlendActivityOverAnatomy;
                    int64_t k = static_cast<int64_t>(std::ceil((ta - tBase) / dt));
                    while (k > 0 && tBase + static_cast<float>(k - 1) * dt >= ta) --k;
                    while (tBase + static_cast<float>(k) * dt < ta) ++k;
                    for (;; ++k) {
                        const float t = tBase + static_cast<float>(k) * dt;
                        if (!(t < tb)) break;
                        ++nSamples;
                        const float x = r.o.x + t * r.d.x, y = r.o.y + t * r.d.y, z = r.o.z + t * r.d.z;
                        if (mip || minip) {
                            const float w = shared::windowValue(structural(x, y, z), winLo, winInv);
                            if (mip ? w > ext : w < ext) ext = w;
                            if (mip ? w <= 0.0f : w >= 1.0f) ++nZero;
                            if (mip ? ext >= 1.0f : ext <= 0.0f) {
                                done = true;
                                break;
                            }
                            continue;
                        }
                        float sa = 0, s0 = 0, s1 = 0, s2 = 0;
                        if (doStruct) {
                            const int idx = shared::tableIndex(shared::windowValue(structural(x, y, z), winLo, winInv));
                            sa = corr[idx];
                            s0 = lut[idx][0];
                            s1 = lut[idx][1];
                            s2 = lut[idx][2];
                        }
                        float aa = 0, a0 = 0, a1 = 0, a2 = 0;
                        if (doAct) {
                            const float v = activity(r.fo.x + t * r.fd.x, r.fo.y + t * r.fd.y, r.fo.z + t * r.fd.z);
                            const float lp = shared::activityLevel(v, thrP), ln = shared::activityLevel(-v, thrN);
                            if (lp >= 0.0f || ln >= 0.0f) {
                                const bool positive = lp >= 0.0f;
                                const float level = positive ? lp : ln;
                                aa = shared::correctOpacity(shared::activityOpacity(level), dt);
                                const int li = shared::tableIndex(level);
                                const float* rgb = positive ? m.posRgb[li] : m.negRgb[li];
                                a0 = rgb[0];
                                a1 = rgb[1];
                                a2 = rgb[2];
                            }
                        }
                        float alpha, k0, k1, k2;
                        if (aa > 0 && over) {
                            alpha = std::max(aa, sa);
                            k0 = alpha * a0;
                            k1 = alpha * a1;
                            k2 = alpha * a2;
                        } else {
                            alpha = std::min(1.0f, sa + aa);
                            k0 = std::min(1.0f, sa * s0 + aa * a0);
                            k1 = std::min(1.0f, sa * s1 + aa * a1);
                            k2 = std::min(1.0f, sa * s2 + aa * a2);
                        }
                        if (alpha == 0.0f) {
                            ++nZero;
                            continue;
                        }
                        const float w = 1.0f - opacity;
                        c0 += w * k0;
                        c1 += w * k1;
                        c2 += w * k2;
                        opacity += w * alpha;
                        if (opacity >= ert) {
                            done = true;
                            break;
                        }
                    }
                    C[0] = c0;
                    C[1] = c1;
                    C[2] = c2;
                    A = opacity;
                    extreme = ext;
                    raySamples += nSamples;
                    rayZero += nZero;
                };
                if (!s.skip) {
                    samples(r.c0, r.c1, uint8_t(3));
                } else {
                    // Hierarchical DDA over the visibility pyramid, from the top level down.
                    struct Walk {
                        static void level(const Impl& im, const Ray& ray, int L, float ta, float tb, const std::array<int64_t, 3>& lo,
                                          const std::array<int64_t, 3>& hi, bool& stop, const decltype(samples)& fn) {
                            const float size = static_cast<float>(im.brick) * static_cast<float>(int64_t(1) << L);
                            const float invSize = 1.0f / size;  // a power of two times 1/brick
                            const auto& dims = im.visDims[static_cast<size_t>(L)];
                            const auto& vis = im.vis[static_cast<size_t>(L)];
                            const float o[3] = {ray.o.x, ray.o.y, ray.o.z}, d[3] = {ray.d.x, ray.d.y, ray.d.z};
                            int64_t c[3], step[3];
                            for (int a = 0; a < 3; ++a) {
                                const float p = o[a] + ta * d[a];
                                c[a] = std::clamp(static_cast<int64_t>(std::floor((p + 0.5f) * invSize)), lo[a], hi[a]);
                                step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
                            }
                            // The cell boundary ahead on each axis, recomputed from the cell index (never
                            // accumulated), so parent and child levels agree on shared boundaries exactly.
                            auto boundary = [&](int a) -> float {
                                if (step[a] == 0) return INFINITY;
                                const float edge = static_cast<float>(c[a] + (step[a] > 0 ? 1 : 0)) * size - 0.5f;
                                return (edge - o[a]) * ray.invD[a];
                            };
                            float tm[3] = {boundary(0), boundary(1), boundary(2)};
                            float t = ta;
                            while (t < tb && !stop) {
                                const int axis = tm[0] < tm[1] ? (tm[0] < tm[2] ? 0 : 2) : (tm[1] < tm[2] ? 1 : 2);
                                const bool last = c[axis] + step[axis] < lo[axis] || c[axis] + step[axis] > hi[axis];
                                // The last cell in range takes the rest of the interval: segments always cover [ta, tb).
                                const float tNext = last ? tb : std::min(tm[axis], tb);
                                const uint8_t bits = vis[static_cast<size_t>(c[0] + dims[0] * (c[1] + dims[1] * c[2]))];
                                if (tNext > t && bits) {
                                    if (L == 0) {
                                        fn(t, tNext, bits);
                                    } else {
                                        std::array<int64_t, 3> clo, chi;
                                        const auto& cd = im.visDims[static_cast<size_t>(L - 1)];
                                        for (int a = 0; a < 3; ++a) {
                                            clo[a] = 2 * c[a];
                                            chi[a] = std::min(2 * c[a] + 1, cd[a] - 1);
                                        }
                                        level(im, ray, L - 1, t, tNext, clo, chi, stop, fn);
                                    }
                                }
                                t = std::max(t, tNext);
                                if (last) break;
                                c[axis] += step[axis];
                                tm[axis] = boundary(axis);  // only the crossed axis's boundary moves
                            }
                        }
                    };
                    const int top = static_cast<int>(m.vis.size()) - 1;
                    Walk::level(m, r, top, r.c0, r.c1, {0, 0, 0}, {0, 0, 0}, done, samples);
                }
                a.samples += raySamples;
                a.zero += rayZero;
                if (mip || minip) {
                    const bool any = mip ? extreme > 0.0f : extreme < 1.0f;
                    const int idx = shared::tableIndex(extreme);
                    for (int c = 0; c < 3; ++c) C[c] = any ? m.lutRgb[idx][c] : 0.0f;
                    A = any ? 1.0f : 0.0f;
                }
                for (int c = 0; c < 3; ++c) out[c] = static_cast<uint8_t>(std::lround(shared::clamp(C[c], 0.0f, 1.0f) * 255.0f));
                out[3] = static_cast<uint8_t>(std::lround(shared::clamp(A, 0.0f, 1.0f) * 255.0f));
                if (outF) {
                    for (int c = 0; c < 3; ++c) outF[c] = C[c];
                    outF[3] = A;
                }
            }
    });
    if (stats) {
        RenderStats st;
        for (const Accum& a : acc) {
            st.rays += a.rays;
            st.samples += a.samples;
            st.zeroOpacitySamples += a.zero;
        }
        st.bricksVisibleFraction = g.count() ? static_cast<double>(visibleBricks) / static_cast<double>(g.count()) : 0.0;
        st.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        *stats = st;
    }
}

}  // namespace boldcast
