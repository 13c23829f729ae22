// Constants and per-sample formulas shared by the CPU renderer (C++) and the
// GLSL raycaster: the GL player prepends this file to its shaders, so the two
// backends classify and composite with the same code and cannot drift.
// Only the subset common to C++17 and GLSL 3.30 is used: float/int scalars,
// `const`, functions of scalars, `f`-suffixed literals, no overloading.
#ifdef __cplusplus
#pragma once
#include <algorithm>
#include <cmath>
namespace boldcast {
namespace shared {
#define BC_FN inline
#define BC_CONST constexpr
using std::floor;
using std::max;
using std::min;
using std::pow;
// In the operand order of x86's maxss/minss, so that compilers emit them instead of
// a branch (which mispredicts at every tissue boundary the window cuts).
inline float clamp(float x, float lo, float hi) { return std::min(hi, std::max(lo, x)); }
#else
#define BC_FN
#define BC_CONST const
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
BC_CONST float kActivityRangeSigmas = 3.0f;  // colour map top = threshold · (1 + this / 3) (see activityLevel)

// Window: structural intensity -> [0, 1]. invWidth = 1 / (hi - lo), computed once per
// frame (a multiply per sample instead of a divide).
BC_FN float windowInverse(float lo, float hi) { return 1.0f / (hi - lo); }
BC_FN float windowValue(float v, float lo, float invWidth) { return clamp((v - lo) * invWidth, 0.0f, 1.0f); }

// Nearest table entry for a normalised value (tables are sampled, never interpolated,
// so a brick's range test over whole entries is exact).
// (int() truncates, which is floor for the non-negative argument, in C++ and GLSL alike.)
BC_FN int tableIndex(float x) { return int(clamp(x, 0.0f, 1.0f) * float(kTfSize - 1) + 0.5f); }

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

#ifdef __cplusplus
}  // namespace shared
}  // namespace boldcast
#endif
