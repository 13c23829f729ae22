// Constants and per-sample and per-ray formulas shared by the CPU renderer (C++)
// and the GLSL raycaster: the GL player prepends this file to its shaders, so the
// two backends set up rays, leap and classify with the same code and cannot drift.
//
// One source for two languages, in the manner of NanoVDB's PNanoVDB.h: GLM gives
// C++ GLSL's vector types and functions (vec3, ivec3, vec4, min, max; dot is written
// out, see there), and the few places where the syntax differs go through macros:
//   BC_FN            a function (C++: inline, always)
//   BC_CONST         a constant (C++: constexpr)
//   BC_IN(T) x       a read-only parameter (C++: const T&; GLSL: in T)
//   BC_OUT(T) x      an output parameter (C++: T&; GLSL: out T)
//   BC_GENFN / BC_GENTYPE  a float formula that the CPU also runs on its vectors of
//                    4 or 8 lanes (samplers.h): in C++ a template over the lane type
//                    (float, or a GCC vector of floats), in GLSL a float function.
// The rest is the subset common to C++17 with GLM and GLSL 3.30: `f`-suffixed
// literals, constructors (vec3(ivec3), vec4(vec3, float)), no swizzles (GLM's need
// a macro), no overloading.
#ifdef __cplusplus
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

// GLM's functions always inlined, as BC_FN is: the CPU's loops are also compiled for
// x86-64-v3, so a formula must compile there exactly as in the baseline loop, whatever
// the inliner chose (the core is built with -ffp-contract=off, so neither fuses
// multiplies and adds: the browser's wasm has no fused operation). The build defines
// GLM_FORCE_INLINE for every user of the render core; a build that does not must
// include this header before any other GLM header.
#if defined(GLM_SETUP_INCLUDED) && !defined(GLM_FORCE_INLINE)
#error "boldcast/render_shared.h must come before any other GLM include (or define GLM_FORCE_INLINE)"
#endif
#ifndef GLM_FORCE_INLINE
#define GLM_FORCE_INLINE
#endif
#include <glm/glm.hpp>
namespace boldcast {
namespace shared {
#define BC_FN inline __attribute__((always_inline))
#define BC_CONST constexpr
#define BC_IN(T) const T&
#define BC_OUT(T) T&
#define BC_GENTYPE GenType
#define BC_GENFN                                                                                                   \
    template <class GenType,                                                                                        \
              std::enable_if_t<std::is_same<GenType, float>::value || !std::is_arithmetic<GenType>::value, int> = 0> \
    inline __attribute__((always_inline))
using glm::ivec3;
using glm::max;  // (y < x ? y : x, x < y ? y : x: std::min's and std::max's results)
using glm::min;
using glm::vec3;
using glm::vec4;
using std::abs;
using std::pow;
using std::sqrt;
// In the operand order of x86's maxss/minss, so that compilers emit them instead of
// a branch (which mispredicts at every tissue boundary the window cuts). Not
// glm::clamp, which keeps a NaN where this gives lo.
BC_FN float clamp(float x, float lo, float hi) { return min(hi, max(lo, x)); }
// The same lane by lane for the CPU's vectors (GCC vector extensions, samplers.h).
template <class V>
BC_FN V clamp(V x, float lo, float hi) {
    const V l = V{} + lo, h = V{} + hi;
    x = l < x ? x : l;
    return x < h ? x : h;
}
// GLSL's dot, summed left to right as the CPU's ray set-up always has (glm::dot's
// order of operations is GLM's to choose).
BC_FN float dot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
// A ray parameter beyond any crossing: where a ray runs parallel to an axis, 1/d.
BC_CONST float kFar = std::numeric_limits<float>::infinity();
#else
#define BC_FN
#define BC_CONST const
#define BC_IN(T) in T
#define BC_OUT(T) out T
#define BC_GENTYPE float
#define BC_GENFN
// GLSL 3.30 promises no infinity: a parameter beyond any crossing, as kFar is in C++.
const float kFar = 1e30f;
#endif

// Transfer-function and colour tables: entries over the window-normalised value.
BC_CONST int kTfSize = 256;
// Rendering modes and activity blends (uniform values in GLSL).
BC_CONST int kModeCombined = 0;
BC_CONST int kModeStructural = 1;
BC_CONST int kModeActivity = 2;
BC_CONST int kModeMip = 3;
BC_CONST int kModeMinIp = 4;
BC_CONST int kBlendAdditive = 0;            // the seed's: structural and activity colours added
BC_CONST int kBlendActivityOverAnatomy = 1;  // activity's colour wins where it is present
BC_CONST float kDefaultErt = 0.99f;         // early ray termination opacity
BC_CONST float kErtOff = 2.0f;              // the early-termination opacity with it off: no ray reaches it
BC_CONST int kMaxClipPlanes = 8;             // clip planes a scene may have (a fixed array in GLSL)
// How far inside a cell's face a leap ends (voxels): several times the float rounding
// of sample positions even at 16384 voxels a side (an ulp there is 0.002), and more
// than a GPU's fixed-point texel addressing (llvmpipe: 1/256 voxel).
BC_CONST float kLeapMargin = 1e-2f;
// A skip cell's code (SkipGrid::paddedCodes, the GL's cell texture): a flagged cell's
// flags (bits 0-1: structural, activity), or for an empty cell 4·(L + 1) with L the
// level of the largest empty cell holding it (edge cellSize << L), so that a leap
// needs one fetch, not a climb. Code 0 (an empty cell of unknown level) leaps level 0.
BC_CONST int kCellFlagBits = 3;
BC_FN int emptyCellCode(int level) { return 4 * (level + 1); }
BC_FN int emptyCellLevel(int code) { return max(0, (code >> 2) - 1); }
BC_CONST float kActivityMinOpacity = 0.25f;  // opacity just above threshold ...
BC_CONST float kActivityMaxOpacity = 0.9f;   // ... rising linearly to this at the colour map's top
// A direction component (or a clip plane's normal · direction) below this counts as
// parallel: the ray never crosses that face (plane).
BC_CONST float kParallel = 1e-12f;
// The rows of the GL's table texture (kTfSize × kTableRows, RGBA): the structural
// opacity and premultiplied colour (FrameTables::structural), the structural LUT
// (for MIP and MinIP), the positive and the negative activity maps.
BC_CONST int kTableStructural = 0;
BC_CONST int kTableLut = 1;
BC_CONST int kTablePositive = 2;
BC_CONST int kTableNegative = 3;
BC_CONST int kTableRows = 4;

// Window: structural intensity -> [0, 1]. invWidth = 1 / (hi - lo), computed once per
// frame (a multiply per sample instead of a divide).
BC_FN float windowInverse(float lo, float hi) { return 1.0f / (hi - lo); }
BC_GENFN BC_GENTYPE windowValue(BC_GENTYPE v, float lo, float invWidth) { return clamp((v - lo) * invWidth, 0.0f, 1.0f); }

// Nearest table entry for a normalised value (tables are sampled, never interpolated,
// so a brick's range test over whole entries is exact): the truncation of its table
// coordinate. (int() truncates, which is floor for the non-negative argument, in C++
// and GLSL alike.)
BC_GENFN BC_GENTYPE tableCoordinate(BC_GENTYPE x) { return x * float(kTfSize - 1) + 0.5f; }
BC_FN int tableIndex(float x) { return int(tableCoordinate(clamp(x, 0.0f, 1.0f))); }

// Compositing, front to back, with premultiplied sample colour K = (α·rgb, α) and
// the transmittance T (1 at the eye): C += T·K, then T *= 1 − α; a ray stops once
// C.a >= the early-termination opacity. A sample of α = 0 leaves C and T exactly as
// they were, which is why skipping such samples changes no pixel.

// Opacity of one table entry corrected for a step of `stepVoxels` (defined for 1 voxel).
BC_FN float correctOpacity(float alpha, float stepVoxels) { return 1.0f - pow(1.0f - clamp(alpha, 0.0f, 1.0f), stepVoxels); }

// How far an activity value lies above its threshold, 0 at the threshold and 1 at
// twice the threshold (or more); < 0 when below it.
BC_FN float activityLevel(float magnitude, float threshold) {
    if (magnitude < threshold) return -1.0f;
    return clamp((magnitude - threshold) / threshold, 0.0f, 1.0f);
}

// Opacity of an activity sample at a given level (before step correction); gain is
// the user's activity-opacity factor (1: the defaults above), the result capped at 1.
BC_FN float activityOpacity(float level, float gain) {
    return level < 0.0f ? 0.0f : min(1.0f, gain * (kActivityMinOpacity + (kActivityMaxOpacity - kActivityMinOpacity) * level));
}

// Activity blended into a sample. Additive (the seed's): each premultiplied colour
// channel s gains aa·c (c the activity colour's), and the opacity aa, both capped at
// 1: additiveBlend(s, aa, c), opacity additiveBlend(sa, aa, 1.0). Activity over
// anatomy: the opacity overOpacity(aa, sa), the colour that opacity times c.
BC_FN float additiveBlend(float s, float aa, float c) { return min(1.0f, s + aa * c); }
BC_FN float overOpacity(float aa, float sa) { return max(aa, sa); }

// The activity part of a sample of activity value v: false below both thresholds;
// else the level above the threshold it passes (the positive one first), which map
// it takes its colour from, and its step-corrected opacity.
BC_FN bool activityHit(float v, float thrPos, float thrNeg, float gain, float dt, BC_OUT(float) level, BC_OUT(bool) positive,
                       BC_OUT(float) opacity) {
    float lp = activityLevel(v, thrPos), ln = activityLevel(-v, thrNeg);
    if (!(lp >= 0.0f || ln >= 0.0f)) return false;
    positive = lp >= 0.0f;
    level = positive ? lp : ln;
    opacity = correctOpacity(activityOpacity(level, gain), dt);
    return true;
}

// A sample's premultiplied colour K with activity of opacity aa and colour rgb
// blended in: over anatomy, or added (see additiveBlend).
BC_FN vec4 blendActivity(vec4 K, float aa, vec3 rgb, bool over) {
    if (over) {
        float alpha = overOpacity(aa, K.a);
        return vec4(alpha * rgb, alpha);
    }
    return vec4(additiveBlend(K.r, aa, rgb.r), additiveBlend(K.g, aa, rgb.g), additiveBlend(K.b, aa, rgb.b), additiveBlend(K.a, aa, 1.0f));
}

// The camera's rays of one frame in brick index space (voxel centres at integers; |d|
// = 1 voxel per unit of t), affine in the pixel: for pixel (px, py), row 0 at the top,
// u = px·uScale + uOffset, v = py·vScale + vOffset (pixel centres), and q = base +
// u·du + v·dv is the ray's direction before normalisation (perspective, origin eye)
// or its origin (orthographic, direction dir). viewRays (view.h) fills it; the GL
// uploads it as it is, the first member of its uniform block (prelude.glsl), so it is
// laid out as std140 lays out a struct: each vec3 followed by a 4-byte scalar in the
// rest of its 16 bytes, vec4 arrays at a stride of 16, ints for bools. Byte offsets:
//
//     0 +-----------------------+---------------+
//       | base (vec3)           | uScale        |
//    16 | du                    | uOffset       |
//    32 | dv                    | vScale        |
//    48 | eye                   | vOffset       |
//    64 | dir                   | perspective   |  (int: 1 perspective, 0 orthographic)
//    80 | boxHi                 | planeCount    |  (the box is [-0.5, boxHi] per axis)
//    96 | planes[kMaxClipPlanes] (vec4 each)    |  (xyz normal n, w offset c: keeps n·p <= c)
//   224 | toFunc[3] (vec4 each)                 |  (rows of brick index -> functional index)
//   272 | hasFunc | pad0   | pad1  | pad2       |
//   288 +---------------------------------------+
struct ViewRays {
    vec3 base;
    float uScale;
    vec3 du;
    float uOffset;
    vec3 dv;
    float vScale;
    vec3 eye;
    float vOffset;
    vec3 dir;
    int perspective;
    vec3 boxHi;
    int planeCount;
    vec4 planes[kMaxClipPlanes];
    vec4 toFunc[3];
    int hasFunc;
    int pad0, pad1, pad2;
};

// One ray, clipped: samples lie at t0 + k·dt (the lattice starts at the volume box's
// entry t0) within [c0, c1), what the box and the clip planes leave of it.
struct Ray {
    vec3 o, d;  // brick index space
    vec3 invD;  // 1 / d per axis (kFar where the ray runs parallel to the axis), for the leaps
    vec3 ahead;   // 1 where invD > 0, else 0: which face of a cell the ray leaves by
    vec3 inward;  // ±kLeapMargin: that face moved back inside the cell
    vec3 fo, fd;  // the same ray in functional index space (zero without activity)
    float t0, c0, c1;
};

// The ray of pixel (px, py) (pixel indices, row 0 at the top), clipped to the volume
// box and the clip planes; false when nothing of it is left.
BC_FN bool pixelRay(BC_IN(ViewRays) v, float px, float py, BC_OUT(Ray) r) {
    float u = px * v.uScale + v.uOffset, w = py * v.vScale + v.vOffset;
    vec3 q = v.base + u * v.du + w * v.dv;
    if (v.perspective != 0) {
        r.o = v.eye;
        r.d = q * (1.0f / sqrt(dot(q, q)));  // t in voxels of the brick space
    } else {
        r.o = q;
        r.d = v.dir;
    }
    float t0 = 0.0f, t1 = kFar;
    for (int a = 0; a < 3; ++a) {
        if (abs(r.d[a]) < kParallel) {
            if (r.o[a] < -0.5f || r.o[a] > v.boxHi[a]) return false;
            r.invD[a] = kFar;
            r.ahead[a] = 1.0f;
            r.inward[a] = kLeapMargin;
            continue;
        }
        r.invD[a] = 1.0f / r.d[a];
        r.ahead[a] = r.invD[a] > 0.0f ? 1.0f : 0.0f;
        r.inward[a] = r.invD[a] > 0.0f ? kLeapMargin : -kLeapMargin;
        float ta = (-0.5f - r.o[a]) * r.invD[a], tb = (v.boxHi[a] - r.o[a]) * r.invD[a];
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    if (!(t1 > t0)) return false;
    float c0 = t0, c1 = t1;
    for (int i = 0; i < v.planeCount; ++i) {
        float a = dot(vec3(v.planes[i]), r.o), b = dot(vec3(v.planes[i]), r.d);
        if (abs(b) < kParallel) {
            if (a > v.planes[i].w) return false;
            continue;
        }
        float t = (v.planes[i].w - a) / b;
        if (b > 0.0f) c1 = min(c1, t);
        else c0 = max(c0, t);
    }
    r.t0 = t0;
    r.c0 = c0;
    r.c1 = c1;
    r.fo = vec3(0.0f);
    r.fd = vec3(0.0f);
    if (v.hasFunc != 0) {
        for (int i = 0; i < 3; ++i) {
            r.fo[i] = dot(vec3(v.toFunc[i]), r.o) + v.toFunc[i].w;
            r.fd[i] = dot(vec3(v.toFunc[i]), r.d);
        }
    }
    return c1 > c0;
}

// The first lattice index k with t0 + k·dt >= ta, in the float arithmetic the loops
// use (so a leap never drops a sample it should keep), at most maxSteps (more than
// any ray has samples): a leap's "never" (kFar away) must not overflow the conversion
// to int. The estimate is off by less than a step (the rounding of two products), so
// the corrections are bounded for the GPU's sake, not the result's.
BC_FN int firstSample(float t0, float dt, float invDt, int maxSteps, float ta) {
    float u = clamp((ta - t0) * invDt, 0.0f, float(maxSteps));
    int k = int(u);
    for (int i = 0; i < 4 && k > 0 && t0 + float(k - 1) * dt >= ta; ++i) --k;
    for (int i = 0; i < 4 && t0 + float(k) * dt < ta; ++i) ++k;
    return k;
}

// Empty-space leaping. A sample lies in level-0 cell c (an edge of cellSize voxels),
// whose code says it is empty and the level L of the largest empty cell holding it:
// returns the ray parameter where the ray is about to leave that cell. Every sample
// before it lies inside the empty cell, so its opacity is exactly zero: skipping
// changes no pixel. The far face on each axis is moved kLeapMargin back inside the
// cell: a sample's footprint stays in the cell's range only while its computed
// position does, and rounding could carry one a hair past the face. An axis the ray
// runs parallel to has invD = kFar and counts as ascending: its face lies strictly
// ahead, so its t is kFar-large.
BC_FN float leapExit(ivec3 c, int code, float cellSize, BC_IN(Ray) r) {
    int L = emptyCellLevel(code);
    vec3 face = (vec3(c >> L) + r.ahead) * (cellSize * float(1 << L)) - r.inward;
    vec3 t = (face - r.o) * r.invD;
    return min(t.x, min(t.y, t.z));
}

#ifdef __cplusplus
}  // namespace shared
}  // namespace boldcast
#endif
