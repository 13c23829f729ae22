// The CPU raycaster: leaps over the skip cells (SkipGrid) on a fixed sample
// lattice per ray, four or eight samples per step, front-to-back compositing
// with the formulas of render_shared.h, early ray termination.
#include "boldcast/raycast.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <type_traits>

#include "boldcast/error.h"
#include "boldcast/parallel.h"
#include "boldcast/reuse.h"
#include "boldcast/skip_grid.h"
#include "boldcast/view.h"
#include "samplers.h"

namespace boldcast {

namespace {

using shared::Ray;

using cpu::ActivitySampler;
using cpu::F4;
using cpu::I4;
using cpu::StructuralSampler;

struct Accum {
    uint64_t rays = 0, samples = 0, zero = 0, leaps = 0, unavoidable = 0;
};

// Classification tables and scalars of one frame.
struct Frame {
    const F4* structural;  // per table entry: step-corrected opacity α and colour premultiplied by it (αr, αg, αb, α)
    const float (*lut)[3];
    const float (*pos)[3];
    const float (*neg)[3];
    float winLo, winInv, thrPos, thrNeg, dt, invDt, ert, actGain;
    int maxSteps;  // more than any ray's lattice samples (see shared::firstSample)
};

// The skip cells of the frame (see SkipGrid).
struct SkipView {
    float cellSize, invCell;          // the level-0 cell edge (voxels) and its inverse
    const uint8_t* padded;            // level 0, padded, as codes (SkipGrid::paddedCodes)
    int shiftY, shiftZ;
    int64_t padDimZ;
    int leapLevel = 0;  // the level whose cells first span the leap voxels (or the top)

    SkipView(SkipGrid& grid, int leapVoxels)
        : cellSize(static_cast<float>(grid.cellSize())),
          invCell(1.0f / static_cast<float>(grid.cellSize())),
          padded(grid.paddedCodes()),
          shiftY(grid.paddedShiftY()),
          shiftZ(grid.paddedShiftZ()),
          padDimZ(grid.paddedDimZ()) {
        // Dims below 2³¹ (checked when opened) make at most 32 levels: every code fits a byte.
        while (leapLevel + 1 < grid.levels() && (int64_t(grid.cellSize()) << leapLevel) < leapVoxels) ++leapLevel;
    }
};

// A ray's running state.
struct RayAcc {
    F4 c = {0, 0, 0, 0};  // premultiplied colour and opacity
    float transmittance = 1.0f;
    float extreme = 0;
    uint64_t samples = 0, zero = 0, leaps = 0;
    int64_t resume = -1;  // the front pass's stop: the lattice index to march on from (-1: none)
    bool hit = false;     // some sample showed activity
};

// The first lattice index k with t0 + k·dt >= ta (render_shared.h).
BC_INLINE int64_t firstSample(const Frame& fr, float t0, float ta) { return shared::firstSample(t0, fr.dt, fr.invDt, fr.maxSteps, ta); }

// Where the ray leaves the largest empty cell around level-0 cell c (render_shared.h).
BC_INLINE float leapExit(const SkipView& sk, const Ray& r, glm::ivec3 c, int code) { return shared::leapExit(c, code, sk.cellSize, r); }

// The level-0 cell of a sample position (index space; cell c spans [c·S, (c+1)·S),
// and cell 0 also the half voxel [−½, 0) of the volume box below it, where
// truncation toward zero gives 0; a rounding step past the far faces lands in a
// flagged pad cell of the padded level 0); returns its code.
BC_INLINE uint8_t cellOf(const SkipView& sk, float x, float y, float z, glm::ivec3& c) {
    c = glm::ivec3(static_cast<int32_t>(x * sk.invCell), static_cast<int32_t>(y * sk.invCell), static_cast<int32_t>(z * sk.invCell));
    return sk.padded[c.x | (c.y << sk.shiftY) | (c.z << sk.shiftZ)];
}

// Front-to-back compositing of one ray's samples t0 + k·dt in [c0, c1), W
// lattice samples per step: positions, cell flags, trilinear fetches and
// classification run W-wide, then the samples are composited one by one in
// order (so early termination stops at the same sample as a one-at-a-time loop).
// With kSkip, each sample's cell flags say which parts (structural, activity)
// can be non-zero there; samples in cells with none are skipped, and a step
// that begins in a wide empty region leaps over it. Without, every sample
// classifies the parts in `want`: the brute-force reference, the same
// arithmetic sample for sample.
//
// The march starts at lattice index kStart (< 0: the ray's first sample) from the
// state in acc. With kFront, sk holds the cells of the run's union bounds (reuse.h)
// and the march is a reuse front pass: it classifies structure only (activity is
// invisible in every cell it passes at every step) and stops before the first sample
// in a cell where activity can ever be visible, leaving its index in acc.resume.
template <class Vox, bool kSkip, bool kOver, int W, bool kFront = false>
BC_INLINE void composite(const Frame& fr, const StructuralSampler<Vox> structural, const ActivitySampler& activity, const SkipView& sk,
               uint8_t want, const Ray& r, RayAcc& acc, int64_t kStart) {
    const float dt = fr.dt, t0 = r.t0, tEnd = r.c1, winLo = fr.winLo, winInv = fr.winInv, ert = fr.ert;
    const F4* table = fr.structural;
    const float ox = r.o.x, oy = r.o.y, oz = r.o.z, dx = r.d.x, dy = r.d.y, dz = r.d.z;
    const uint8_t* padded = sk.padded;
    const int shiftY = sk.shiftY, shiftZ = sk.shiftZ;
    const float invCell = sk.invCell;
    const float padMaxX = static_cast<float>((1 << shiftY) - 1), padMaxY = static_cast<float>((1 << (shiftZ - shiftY)) - 1),
                padMaxZ = static_cast<float>(sk.padDimZ - 1);
    typedef typename cpu::Lanes<W>::F FW;
    typedef typename cpu::Lanes<W>::I IW;
    FW lane;
    for (int l = 0; l < W; ++l) lane[l] = static_cast<float>(l);
    F4 C = acc.c;
    float T = acc.transmittance;
    uint64_t nSamples = 0, nZero = 0, nLeaps = 0;
    bool hit = false;
    int64_t resume = -1;
    for (int64_t k = kStart >= 0 ? kStart : firstSample(fr, t0, r.c0);;) {
        // float(k) + lane is float(k + lane) exactly (k stays far below 2²⁴).
        const FW t = t0 + (static_cast<float>(k) + lane) * dt;
        if (!(t[0] < tEnd)) break;
        const FW x = ox + t * dx, y = oy + t * dy, z = oz + t * dz;
        uint8_t bits[W];
        for (int l = 0; l < W; ++l) bits[l] = want;
        int n = W;
        if constexpr (kSkip || kFront) {
            // Level-0 cells, as cellOf does it, W at once. Lanes past the ray's end lie outside
            // the volume box: clamped into the padded grid (their flags go unused), which leaves
            // every lane inside the box as it was.
            const IW cx = __builtin_convertvector(cpu::clampV(x * invCell, 0.0f, padMaxX), IW);
            const IW cy = __builtin_convertvector(cpu::clampV(y * invCell, 0.0f, padMaxY), IW);
            const IW cz = __builtin_convertvector(cpu::clampV(z * invCell, 0.0f, padMaxZ), IW);
            const IW cell = cx | (cy << shiftY) | (cz << shiftZ);
            const int code0 = padded[cell[0]];
            bits[0] = static_cast<uint8_t>(code0 & shared::kCellFlagBits);
            for (int l = 1; l < W; ++l) bits[l] = padded[cell[l]] & shared::kCellFlagBits;
            // Empty cells inside a non-empty region of the leap voxels are stepped through
            // (their samples skipped lane by lane, nothing fetched when a whole step is
            // empty); a leap costs more than the steps it would save there.
            if (kSkip && !bits[0] && shared::emptyCellLevel(code0) >= sk.leapLevel) {
                // Leap from empty cell to empty cell (one position each, not W) until a
                // sample lands in a flagged cell; the step then restarts there.
                glm::ivec3 c(cx[0], cy[0], cz[0]);
                int code = code0;
                bool end = false;
                for (;;) {
                    ++nLeaps;
                    const float tLeap = leapExit(sk, r, c, code);
                    if (!(tLeap < tEnd)) {
                        end = true;
                        break;
                    }
                    k = std::max(k + 1, firstSample(fr, t0, tLeap));
                    const float tk = t0 + static_cast<float>(k) * dt;
                    if (!(tk < tEnd)) {
                        end = true;
                        break;
                    }
                    code = cellOf(sk, ox + tk * dx, oy + tk * dy, oz + tk * dz, c);
                    if (code & shared::kCellFlagBits) break;
                }
                if (end) break;
                continue;
            }
        }
        while (n > 1 && !(t[n - 1] < tEnd)) --n;
        int stop = n;  // the lanes composited this step
        if constexpr (kFront) {
            for (int l = 0; l < n; ++l)
                if (bits[l] & kCellActivity) {
                    stop = l;
                    break;
                }
            for (int l = 0; l < W; ++l) bits[l] = kSkip ? (bits[l] & kCellStructural) : (want & kCellStructural);
        }
        uint8_t any = 0;
        for (int l = 0; l < stop; ++l) any |= bits[l];
        IW idx = IW{};
        if (any & kCellStructural) idx = cpu::windowedIndex<W>(structural.template sampleN<W>(x, y, z), winLo, winInv);
        bool done = false;
        for (int l = 0; l < stop; ++l) {
            // A lane in an empty cell is skipped like any leapt-over sample (its fetch, if
            // another lane needed one, came free in the same vector operations).
            if (kSkip && !bits[l]) continue;
            F4 K = (bits[l] & kCellStructural) ? table[idx[l]] : F4{0, 0, 0, 0};
            if (bits[l] & kCellActivity) {
                const float tl = t[l];
                const float v = activity(r.fo.x + tl * r.fd.x, r.fo.y + tl * r.fd.y, r.fo.z + tl * r.fd.z);
                float level, aa;
                bool positive;
                if (shared::activityHit(v, fr.thrPos, fr.thrNeg, fr.actGain, dt, level, positive, aa)) {
                    hit = true;
                    const float* rgb = positive ? fr.pos[shared::tableIndex(level)] : fr.neg[shared::tableIndex(level)];
                    const glm::vec4 b = shared::blendActivity(glm::vec4(K[0], K[1], K[2], K[3]), aa, glm::vec3(rgb[0], rgb[1], rgb[2]), kOver);
                    K = F4{b.r, b.g, b.b, b.a};
                }
            }
            ++nSamples;
            // No branch on zero opacity (it mispredicts at every tissue boundary): adding
            // T·0 leaves the colour, opacity and transmittance exactly as they were.
            nZero += K[3] == 0.0f;
            // Front to back in transmittance form (render_shared.h): one multiply carries
            // from sample to sample, so the step's additions overlap.
            C += T * K;
            T *= 1.0f - K[3];
            if (C[3] >= ert) {
                done = true;
                break;
            }
        }
        if (done) break;
        if (kFront && stop < n) {
            resume = k + stop;
            break;
        }
        k += n;
    }
    acc.c = C;
    acc.transmittance = T;
    acc.samples += nSamples;
    acc.zero += nZero;
    acc.leaps += nLeaps;
    acc.resume = resume;
    acc.hit = acc.hit || hit;
}

// MIP (kMax) or MinIP of the window-normalised structural value along one ray;
// stops once the extreme reaches the window's end (nothing can pass it).
template <class Vox, bool kSkip, bool kMax>
BC_INLINE void extremum(const Frame& fr, const StructuralSampler<Vox> structural, const ActivitySampler&, const SkipView& sk, uint8_t,
              const Ray& r, RayAcc& acc) {
    const float dt = fr.dt, t0 = r.t0, tEnd = r.c1, winLo = fr.winLo, winInv = fr.winInv;
    const float ox = r.o.x, oy = r.o.y, oz = r.o.z, dx = r.d.x, dy = r.d.y, dz = r.d.z;
    float ext = acc.extreme;
    uint64_t nSamples = 0, nZero = 0, nLeaps = 0;
    for (int64_t k = firstSample(fr, t0, r.c0);;) {
        const float t = t0 + static_cast<float>(k) * dt;
        if (!(t < tEnd)) break;
        const float x = ox + t * dx, y = oy + t * dy, z = oz + t * dz;
        if constexpr (kSkip) {
            glm::ivec3 c;
            const int code = cellOf(sk, x, y, z, c);
            if (!(code & shared::kCellFlagBits)) {
                ++nLeaps;
                const float tLeap = leapExit(sk, r, c, code);
                if (!(tLeap < tEnd)) break;
                k = std::max(k + 1, firstSample(fr, t0, tLeap));
                continue;
            }
        }
        ++k;
        ++nSamples;
        const float w = shared::windowValue(structural(x, y, z), winLo, winInv);
        if (kMax ? w > ext : w < ext) ext = w;
        if (kMax ? w <= 0.0f : w >= 1.0f) ++nZero;
        if (kMax ? ext >= 1.0f : ext <= 0.0f) break;
    }
    acc.extreme = ext;
    acc.samples += nSamples;
    acc.zero += nZero;
    acc.leaps += nLeaps;
}

// A pixel's composite where its ray first meets a cell where activity can ever be
// visible (the reuse front, reuse.h): the premultiplied colour, the transmittance and
// the lattice index to march on from; resume kDone when nothing after it can change
// (no ray, or it ended, stopped early or never meets such a cell), kUnknown until the
// pixel is first drawn from its front.
struct PixelFront {
    float c[4];
    float transmittance;
    int32_t resume;
};
constexpr int32_t kDone = -1, kUnknown = -2;

// How a frame's pixels are drawn: every ray from its start (kFull: a view drawn for the
// first time, or reuse off), or only the pixels of the mask, each from its front (found
// the first time it is needed), the others left as the caller's buffer has them (kResume).
// A view's fronts are found only when the view is drawn again, so that a moving camera
// costs nothing more than a full redraw.
enum class Pass { kFull, kResume };

// Everything one frame's tiles read.
struct TileJob {
    ViewRays rays;
    Frame fr;
    SkipView sk;
    ActivitySampler activity;
    StructuralSampler<uint8_t> s8;
    StructuralSampler<uint16_t> s16;
    bool use16, skip, over, mip, minip;
    uint8_t want;
    int width;
    uint8_t* rgba;
    float* rgbaFloat;
    Pass pass;
    const SkipView* reach;       // kResume: the cells of the run's union bounds (for fronts not yet found)
    PixelFront* front;           // kResume: read, and written where kUnknown
    const uint8_t* mask;         // kResume: the pixels to draw
    uint8_t* hit;                // per pixel, whether it showed activity (written where drawn; null: not kept)
};

// The pixels of one tile with one march: kKind 0 additive compositing, 1 activity
// over anatomy, 2 MIP, 3 MinIP; with or without skipping.
template <class Vox, int kKind, bool kSkip, int W>
BC_INLINE void tilePixels(const TileJob& j, const StructuralSampler<Vox>& structural, int y0, int y1, int x0, int x1, Accum& a) {
    for (int py = y0; py < y1; ++py)
        for (int px = x0; px < x1; ++px) {
            const size_t pixel = static_cast<size_t>(py) * static_cast<size_t>(j.width) + static_cast<size_t>(px);
            uint8_t* out = j.rgba + pixel * 4;
            float* outF = j.rgbaFloat ? j.rgbaFloat + pixel * 4 : nullptr;
            if (kKind < 2 && j.pass == Pass::kResume && (!j.mask[pixel] || j.front[pixel].resume == kDone)) continue;
            Ray r;
            if (!shared::pixelRay(j.rays, static_cast<float>(px), static_cast<float>(py), r)) {
                std::memset(out, 0, 4);
                if (outF) std::fill(outF, outF + 4, 0.0f);
                if (kKind < 2 && j.pass == Pass::kResume) j.front[pixel].resume = kDone;
                if (kKind < 2 && j.hit) j.hit[pixel] = 0;
                continue;
            }
            ++a.rays;
            RayAcc ray;
            float C[4];
            if constexpr (kKind >= 2) {
                ray.extreme = kKind == 3 ? 1.0f : 0.0f;
                extremum<Vox, kSkip, kKind == 2>(j.fr, structural, j.activity, j.sk, j.want, r, ray);
                const bool any = kKind == 2 ? ray.extreme > 0.0f : ray.extreme < 1.0f;
                const int idx = shared::tableIndex(ray.extreme);
                for (int c = 0; c < 3; ++c) C[c] = any ? j.fr.lut[idx][c] : 0.0f;
                C[3] = any ? 1.0f : 0.0f;
            } else if (j.pass == Pass::kFull) {
                composite<Vox, kSkip, kKind == 1, W>(j.fr, structural, j.activity, j.sk, j.want, r, ray, -1);
                if (j.hit) j.hit[pixel] = ray.hit ? 1 : 0;
                for (int c = 0; c < 4; ++c) C[c] = ray.c[c];
            } else {
                PixelFront& f = j.front[pixel];
                if (f.resume == kUnknown) {
                    // Its first frame from the front: the march up to it, recorded.
                    composite<Vox, kSkip, kKind == 1, W, true>(j.fr, structural, j.activity, *j.reach, j.want, r, ray, -1);
                    for (int c = 0; c < 4; ++c) f.c[c] = ray.c[c];
                    f.transmittance = ray.transmittance;
                    f.resume = ray.resume >= 0 ? static_cast<int32_t>(ray.resume) : kDone;
                } else {
                    ray.c = F4{f.c[0], f.c[1], f.c[2], f.c[3]};
                    ray.transmittance = f.transmittance;
                }
                const uint64_t before = ray.samples;
                if (f.resume >= 0) composite<Vox, kSkip, kKind == 1, W>(j.fr, structural, j.activity, j.sk, j.want, r, ray, f.resume);
                // What the march from the front classified is unavoidable where the pixel shows
                // activity now or did in the frame it replaces (else it could have been kept).
                if (ray.hit || j.hit[pixel]) a.unavoidable += ray.samples - before;
                j.hit[pixel] = ray.hit ? 1 : 0;
                for (int c = 0; c < 4; ++c) C[c] = ray.c[c];
            }
            a.samples += ray.samples;
            a.zero += ray.zero;
            a.leaps += ray.leaps;
            // Rounded to nearest (the value is non-negative, so + 0.5 and truncation is lround).
            for (int c = 0; c < 4; ++c) out[c] = static_cast<uint8_t>(shared::clamp(C[c], 0.0f, 1.0f) * 255.0f + 0.5f);
            if (outF) std::copy(C, C + 4, outF);
        }
}

template <class Vox, int W>
BC_INLINE void tileFor(const TileJob& j, const StructuralSampler<Vox>& st, int y0, int y1, int x0, int x1, Accum& a) {
    const int kind = j.mip ? 2 : (j.minip ? 3 : (j.over ? 1 : 0));
    switch (kind * 2 + (j.skip ? 1 : 0)) {
    case 0: return tilePixels<Vox, 0, false, W>(j, st, y0, y1, x0, x1, a);
    case 1: return tilePixels<Vox, 0, true, W>(j, st, y0, y1, x0, x1, a);
    case 2: return tilePixels<Vox, 1, false, W>(j, st, y0, y1, x0, x1, a);
    case 3: return tilePixels<Vox, 1, true, W>(j, st, y0, y1, x0, x1, a);
    case 4: return tilePixels<Vox, 2, false, W>(j, st, y0, y1, x0, x1, a);
    case 5: return tilePixels<Vox, 2, true, W>(j, st, y0, y1, x0, x1, a);
    case 6: return tilePixels<Vox, 3, false, W>(j, st, y0, y1, x0, x1, a);
    default: return tilePixels<Vox, 3, true, W>(j, st, y0, y1, x0, x1, a);
    }
}

// One tile, every loop inlined: four samples per step with the baseline instruction
// set (SSE2 on x86-64, NEON on ARM).
void renderTileBaseline(const TileJob& j, int y0, int y1, int x0, int x1, Accum& a) {
    if (j.use16) tileFor<uint16_t, 4>(j, j.s16, y0, y1, x0, x1, a);
    else tileFor<uint8_t, 4>(j, j.s8, y0, y1, x0, x1, a);
}

using TileFn = void (*)(const TileJob&, int, int, int, int, Accum&);

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(BOLDCAST_NO_CPU_DISPATCH)
// The same with x86-64-v3 (AVX2, FMA) and eight samples per step (bench/README.md
// has the figures). Only this function and what it inlines are compiled
// for v3, so no baseline path can reach an AVX instruction.
__attribute__((target("arch=x86-64-v3"))) void renderTileV3(const TileJob& j, int y0, int y1, int x0, int x1, Accum& a) {
    if (j.use16) tileFor<uint16_t, 8>(j, j.s16, y0, y1, x0, x1, a);
    else tileFor<uint8_t, 8>(j, j.s8, y0, y1, x0, x1, a);
}
// BOLDCAST_CPU_BASELINE=1 in the environment keeps the baseline loop (for tests of
// that path, and for comparing the two).
TileFn tileFunction() {
    static const TileFn fn = [] {
        const char* forced = std::getenv("BOLDCAST_CPU_BASELINE");
        if (forced && *forced && std::strcmp(forced, "0") != 0) return &renderTileBaseline;
        return __builtin_cpu_supports("x86-64-v3") ? &renderTileV3 : &renderTileBaseline;
    }();
    return fn;
}
#else
TileFn tileFunction() { return &renderTileBaseline; }
#endif

}  // namespace

struct CpuRenderer::Impl {
    const BcvFile* f = nullptr;
    Grid space;  // the brick grid's space: structural, or functional when there is none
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
    std::unique_ptr<SkipGrid> skip;
    int leapVoxels = CpuRenderer::kDefaultLeapVoxels;

    // Reuse (reuse.h): the last views drawn, each with its last frame and the fronts of
    // its rays. Two, so that alternating views (a stereo pair's eyes) each keep theirs.
    struct ViewCache {
        bool valid = false;
        RenderSettings view;  // resolved; its time is the frame's
        uint64_t lastUse = 0;
        bool fronts = false;   // front[] allocated (kUnknown until a pixel is first drawn from it)
        std::vector<uint8_t> rgba;
        std::vector<float> rgbaFloat;  // empty when the frame was drawn without it
        std::vector<PixelFront> front;
        std::vector<uint8_t> hit;
        std::vector<ScreenRect> visible;  // visibleActivityRects at the frame's time
    };
    std::array<ViewCache, 2> caches;
    uint64_t useClock = 0;
    std::unique_ptr<SkipGrid> reach;  // the cells of the run's union bounds
    std::vector<uint8_t> mask;
};

CpuRenderer::CpuRenderer(std::shared_ptr<const BcvFile> file) : impl_(std::make_unique<Impl>()), file_(std::move(file)) {
    Impl& m = *impl_;
    m.f = file_.get();
    m.hasStruct = file_->hasStructural();
    m.hasFunc = file_->timesteps() > 0;
    m.space = file_->brickSpace();
    m.n = m.space.dims;
    if (m.hasStruct) {
        const uint8_t* v = file_->structuralVoxels();
        if (file_->structuralType() == BcvStructuralType::UInt8) m.s8 = v;
        else m.s16 = reinterpret_cast<const uint16_t*>(v);
        m.sScale = static_cast<float>(file_->structuralScale());
        m.sOffset = static_cast<float>(file_->structuralOffset());
    }
    if (m.hasFunc) {
        m.fn = file_->functionalGrid().dims;
        m.act16 = file_->activityType() == BcvActivityType::Int16;
    }
    // The CPU renderer's index arithmetic is 32-bit (a quarter of the work of 64-bit in its
    // vector loops); a structural volume of 2³¹ voxels would be 2 GiB even at 8 bits.
    if (m.space.voxelCount() >= (uint64_t(1) << 31))
        throw FormatError(file_->path(), "brick space dims",
                          toString(m.n[0]) + "x" + toString(m.n[1]) + "x" + toString(m.n[2]),
                          "2^31 voxels or more: too large for the CPU renderer");
    m.skip = std::make_unique<SkipGrid>(*file_);
}

CpuRenderer::~CpuRenderer() = default;

void CpuRenderer::setLeapVoxels(int voxels) {
    if (voxels < 1) throw Error("leap voxels = " + std::to_string(voxels) + ": must be at least 1");
    impl_->leapVoxels = voxels;
}

RenderSettings CpuRenderer::resolved(const RenderSettings& in) const { return resolveSettings(*file_, in); }

void CpuRenderer::render(const RenderSettings& settings, uint8_t* rgba, RenderStats* stats, float* rgbaFloat) {
    const auto start = std::chrono::steady_clock::now();
    Impl& m = *impl_;
    const RenderSettings s = resolved(settings);
    FrameTables tables;
    frameTables(s, tables);
    alignas(16) F4 structuralTable[shared::kTfSize];
    for (int i = 0; i < shared::kTfSize; ++i)
        structuralTable[i] = F4{tables.structural[i][0], tables.structural[i][1], tables.structural[i][2], tables.structural[i][3]};
    // Without skipping, every sample classifies the parts the mode uses.
    const uint8_t want = sampledParts(*m.f, s.mode);
    const bool wantAct = want & kCellActivity;
    if (wantAct && m.cachedTime != s.time) {
        m.act = m.f->stepVolume(s.time, m.scratch);
        m.actScale = m.f->stepInfo(s.time).scale;
        m.cachedTime = s.time;
    }
    // Which cells can hold non-zero samples, for these settings and this time step.
    m.skip->update(s);

    const ViewRays view = viewRays(*m.f, s);

    const FrameScalars sc = frameScalars(s, m.n);
    const Frame fr{structuralTable, tables.lut, tables.pos, tables.neg, sc.winLo, sc.winInv, sc.thrPos, sc.thrNeg,
                   sc.dt, sc.invDt, sc.ert, sc.actGain, sc.maxSteps};
    const ActivitySampler activity{m.act, m.act16, m.fn[0], m.fn[1], m.fn[2], m.fn[0], m.fn[0] * m.fn[1], m.actScale};
    // Reuse: the cached view this frame may draw from, else the one it replaces.
    Impl::ViewCache* cache = nullptr;
    Pass pass = Pass::kFull;
    uint64_t pixelsRedrawn = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height);
    const size_t pixels = static_cast<size_t>(pixelsRedrawn);
    std::vector<ScreenRect> visibleNow;
    bool haveVisible = false;  // visibleNow is this frame's
    if (s.reuse) {
        for (Impl::ViewCache& c : m.caches)
            if (c.valid && sameView(c.view, s) && (!rgbaFloat || !c.rgbaFloat.empty())) cache = &c;
        if (cache) {
            std::memcpy(rgba, cache->rgba.data(), pixels * 4);
            if (rgbaFloat) std::memcpy(rgbaFloat, cache->rgbaFloat.data(), pixels * 4 * sizeof(float));
            pass = Pass::kResume;
            pixelsRedrawn = 0;
            // Without activity, or at the same step, nothing can change; else the rays that
            // pass where activity is visible at either step are marched on from their fronts.
            if (wantAct && cache->view.time != s.time) {
                visibleNow = visibleActivityRects(*m.f, s, view, m.act, m.actScale);
                haveVisible = true;
                std::vector<ScreenRect> rects = cache->visible;
                rects.insert(rects.end(), visibleNow.begin(), visibleNow.end());
                pixelsRedrawn = static_cast<uint64_t>(rectMask(rects, s.width, s.height, m.mask));
                if (pixelsRedrawn > 0) {
                    if (!cache->fronts) {
                        cache->front.assign(pixels, PixelFront{{0, 0, 0, 0}, 1.0f, kUnknown});
                        cache->fronts = true;
                    }
                    // The union's cells as a skip grid would flag them (skipping on, whatever the
                    // settings say: the front pass classifies every sample when it is off).
                    if (!m.reach) m.reach = std::make_unique<SkipGrid>(*m.skip);
                    RenderSettings u = s;
                    u.skip = true;
                    m.reach->update(u, m.f->unionBounds());
                }
            }
        } else {
            cache = &*std::min_element(m.caches.begin(), m.caches.end(),
                                       [](const Impl::ViewCache& a, const Impl::ViewCache& b) { return a.lastUse < b.lastUse; });
            cache->valid = false;
            cache->fronts = false;  // found when the view is drawn again
            if (wantAct) {
                cache->hit.assign(pixels, 0);
                visibleNow = visibleActivityRects(*m.f, s, view, m.act, m.actScale);
                haveVisible = true;
            }
        }
        cache->lastUse = ++m.useClock;
    }
    // A frame drawn whole skips by this step's cells; one drawn from the fronts by the cells of
    // the union bounds (a superset: the same image, and no codes to recompute for the step).
    // A reused frame that draws nothing reads no cells.
    const bool resumeMarch = pass == Pass::kResume && pixelsRedrawn > 0;
    const SkipView sk(resumeMarch || (pass == Pass::kResume && m.reach) ? *m.reach : *m.skip, m.leapVoxels);
    const bool mip = s.mode == shared::kModeMip, minip = s.mode == shared::kModeMinIp;
    const bool over = s.blend == shared::kBlendActivityOverAnatomy;
    // The structural sampler for the file's voxel type (uint8 with no voxels when the file
    // has no structural volume: its loops then never sample it).
    // (the constructor checked the sizes against the 32-bit index arithmetic).
    const TileJob job0{view,
                      fr,
                      sk,
                      activity,
                      StructuralSampler<uint8_t>::forVolume(m.s8, m.n, m.sScale, m.sOffset),
                      StructuralSampler<uint16_t>::forVolume(m.s16, m.n, m.sScale, m.sOffset),
                      m.s16 != nullptr,
                      s.skip,
                      over,
                      mip,
                      minip,
                      want,
                      s.width,
                      rgba,
                      rgbaFloat,
                      Pass::kFull,
                      nullptr,
                      nullptr,
                      nullptr,
                      nullptr};
    TileJob job = job0;
    job.pass = pass;
    job.reach = &job.sk;
    job.front = resumeMarch ? cache->front.data() : nullptr;
    job.mask = m.mask.data();
    job.hit = cache && wantAct ? cache->hit.data() : nullptr;

    // Each tile counts on its own, then adds to the frame's totals: integer sums, in any order the same.
    std::atomic<uint64_t> rays{0}, samples{0}, zero{0}, leaps{0}, unavoidable{0};
    const TileFn renderTile = tileFunction();
    if (pass == Pass::kFull || resumeMarch)
        parallelTiles(0, s.height, 16, 0, s.width, 16, [&](int row0, int row1, int col0, int col1) {
            Accum a;
            renderTile(job, row0, row1, col0, col1, a);
            rays.fetch_add(a.rays, std::memory_order_relaxed);
            samples.fetch_add(a.samples, std::memory_order_relaxed);
            zero.fetch_add(a.zero, std::memory_order_relaxed);
            leaps.fetch_add(a.leaps, std::memory_order_relaxed);
            unavoidable.fetch_add(a.unavoidable, std::memory_order_relaxed);
        });

    if (cache) {
        Impl::ViewCache& c = *cache;
        c.view = s;
        c.rgba.assign(rgba, rgba + pixels * 4);
        if (rgbaFloat) c.rgbaFloat.assign(rgbaFloat, rgbaFloat + pixels * 4);
        else c.rgbaFloat.clear();  // (a frame that wants them again draws whole)
        if (haveVisible) c.visible = std::move(visibleNow);
        c.valid = true;
    }

    if (stats) {
        RenderStats st;
        st.rays = rays.load();
        st.samples = samples.load();
        st.zeroOpacitySamples = zero.load();
        st.leaps = leaps.load();
        st.bricksVisibleFraction = m.skip->bricksVisibleFraction();
        st.pixelsRedrawn = pixelsRedrawn;
        st.reused = pass == Pass::kResume;
        // A frame drawn whole reuses nothing: every sample of it was needed.
        st.unavoidableSamples = pass == Pass::kFull ? st.samples : unavoidable.load();
        st.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        *stats = st;
    }
}

}  // namespace boldcast
