// The raycaster's prelude: the frame's uniform block, the samplers, and what only the
// GPU's march does (the flagged span of a ray, the texture fetches), beside
// player/src/raycast.cpp. render_shared.h (the constants and the per-sample and per-ray
// formulas both backends run) comes before this file; one file per mode follows it.
//
// Space: the brick grid's continuous index space (voxel centres at integers). Rays
// and tables come from view.h exactly as the CPU renderer gets them.
//
// Each program is compiled for one configuration (the host defines these before
// this file), so that no sample pays for a branch its frame cannot take — on a
// software rasterizer every lane of a SIMD group executes every branch any lane takes:
//   BC_SKIP   1: skip cells and leaps; 0: every lattice sample (the brute-force reference)
//   BC_PARTS  the parts the mode samples: 1 structural, 2 activity, 3 both
//   BC_OVER   1: activity over anatomy; 0: additive
//   BC_COUNT  1: write per-pixel sample counts to the second colour attachment
//   BC_MAX    (extremum.frag) 1: MIP, 0: MinIP
//   BC_ACTIVITY_PAD  texels of zero border around the activity textures (GLES: 1; desktop: 0)
//   BC_FRONT  (composite.frag) reuse at a still view (boldcast/reuse.h): 0, a frame on its
//             own; 1, it also stores each ray's front; 2, it starts each ray from its front

// The frame's parameters: one std140 uniform block at binding point 0, mirrored by
// FrameBlock in player/src/gl/gl_renderer.cpp (which pins every offset). Byte offsets:
//
//     0 +---------------------------------------+
//       | uRays (ViewRays, render_shared.h)     |  the camera's rays, the box, the clip planes
//   288 +-----------------------+---------------+
//       | uInvDims (vec3)       | uSQuant       |  1 / structural dims; texel -> value scale
//   304 | uInvFuncDims          | uSOffset      |  1 / functional dims; value offset
//   320 | uCellMax (ivec3)      | uInvCell      |  the padded level 0's last cell; 1 / cell edge
//   336 | uCellSize | uHeight   | uWinLo        | uWinInv
//   352 | uThrPos   | uThrNeg   | uDt           | uInvDt
//   368 | uErt      | uActGain  | uQuantSlack   | uMaxSteps (int)
//   384 +---------------------------------------+
layout(std140) uniform Frame {
    ViewRays uRays;
    vec3 uInvDims;
    float uSQuant;
    vec3 uInvFuncDims;
    float uSOffset;
    ivec3 uCellMax;
    float uInvCell;
    float uCellSize;
    float uHeight;  // pixels: row 0 is the image's top, as on the CPU
    float uWinLo, uWinInv, uThrPos, uThrNeg, uDt, uInvDt, uErt, uActGain;
    float uQuantSlack;  // a hundredth of the structural quantization step (extremum.frag)
    int uMaxSteps;      // more loop iterations than any ray has lattice samples
};

// Volumes: the structural texels (unsigned normalised) dequantize as
// texel · uSQuant + uSOffset; activity texels hold the values themselves.
uniform sampler3D uStructural;
uniform sampler3D uActivity;

// Tables (kTfSize × kTableRows, fetched, never filtered): see kTableStructural.
uniform sampler2D uTables;

// Skip cells (SkipGrid's padded level 0, a cell edge of uCellSize voxels), two codes
// per cell (render_shared.h's emptyCellCode). Red, for any part; green, for the
// activity part alone.
uniform usampler3D uCells;

// Outputs: premultiplied colour, and per pixel (ray hit, samples, zero-opacity samples).
layout(location = 0) out vec4 outColour;
#if BC_COUNT
layout(location = 1) out vec4 outCounts;
#define COUNTS(v) outCounts = (v)
#else
#define COUNTS(v)
#endif

#if BC_FRONT != 0
// A ray's front: its composite at its first sample in a cell where activity is visible at
// some step of the run (the union bounds' activity bits, in uUnionCells as uCells codes
// them), which no time step changes in front of it. Colour: C, premultiplied, unclamped;
// state: (T, k), k the lattice index to resume from, or kFrontDone (the ray ended there, or
// met no such cell: C is its final colour) or kFrontNoRay (no ray).
const float kFrontDone = -1.0f, kFrontNoRay = -2.0f;
uniform usampler3D uUnionCells;
#endif
#if BC_FRONT == 1
layout(location = 2) out vec4 outFront;
layout(location = 3) out vec2 outFrontState;
#elif BC_FRONT == 2
uniform sampler2D uFront;
uniform sampler2D uFrontState;
#endif

// The pixel's ray, clipped to the volume box and the clip planes (render_shared.h).
bool makeRay(out Ray r) { return pixelRay(uRays, gl_FragCoord.x - 0.5f, uHeight - 0.5f - gl_FragCoord.y, r); }

// The first lattice index k with t0 + k·dt >= ta (render_shared.h).
int firstSample(float t0, float ta) { return firstSample(t0, uDt, uInvDt, uMaxSteps, ta); }

// The level-0 cell of a position (cellOf of raycast.cpp) and its code in a channel
// (0: any part, 1: activity).
ivec3 cellOf(vec3 p) { return clamp(ivec3(p * uInvCell), ivec3(0), uCellMax); }
int cellCode(ivec3 c, int channel) { return int(texelFetch(uCells, c, 0)[channel]); }

// From an empty level-0 cell of code `code`, forward: where the ray is about to leave
// the largest empty cell around it (render_shared.h).
float leapExit(ivec3 c, int code, Ray r) { return leapExit(c, code, uCellSize, r); }

// The same backward: where the ray entered that cell (its near faces moved
// kLeapMargin inside), so that every lattice sample after it lies in the cell.
float leapEntry(ivec3 c, int code, Ray r) {
    int L = emptyCellLevel(code);
    vec3 face = (vec3(c >> L) + (1.0f - r.ahead)) * (uCellSize * float(1 << L)) + r.inward;
    vec3 t = (face - r.o) * r.invD;
    return max(t.x, max(t.y, t.z));
}

// The last lattice index k with t0 + k·dt <= ta.
int lastSample(float t0, float ta) {
    int k = firstSample(t0, ta);
    return t0 + float(k) * uDt > ta ? k - 1 : k;
}

// Within samples [kFrom, kTo] of a ray, the span that can be non-zero in a channel's
// flags: from the first lattice sample in a flagged level-0 cell to the last, found
// by leaping over empty cells from both ends. Every sample of [kFrom, kTo] outside
// it lies in a cell where that channel's parts are exactly 0; kFirst > kLast when
// there is none.
void flaggedSpan(Ray r, int channel, int kFrom, int kTo, out int kFirst, out int kLast) {
    int k = kFrom;
    for (int hop = 0; hop < uMaxSteps && k <= kTo; ++hop) {
        ivec3 c = cellOf(r.o + (r.t0 + float(k) * uDt) * r.d);
        int code = cellCode(c, channel);
        if ((code & kCellFlagBits) != 0) break;
        k = max(k + 1, firstSample(r.t0, leapExit(c, code, r)));
    }
    kFirst = k;
    k = kTo;
    for (int hop = 0; hop < uMaxSteps && k >= kFirst; ++hop) {
        ivec3 c = cellOf(r.o + (r.t0 + float(k) * uDt) * r.d);
        int code = cellCode(c, channel);
        if ((code & kCellFlagBits) != 0) break;
        k = min(k - 1, lastSample(r.t0, leapEntry(c, code, r)));
    }
    kLast = k;
}

#if BC_FRONT != 0
// The first of samples [kFrom, kTo] of a ray in a cell of uUnionCells flagged in a
// channel (leaping forward over empty ones, as flaggedSpan does); above kTo when none is.
int firstUnionFlagged(Ray r, int channel, int kFrom, int kTo) {
    int k = kFrom;
    for (int hop = 0; hop < uMaxSteps && k <= kTo; ++hop) {
        ivec3 c = cellOf(r.o + (r.t0 + float(k) * uDt) * r.d);
        int code = int(texelFetch(uUnionCells, c, 0)[channel]);
        if ((code & kCellFlagBits) != 0) return k;
        k = max(k + 1, firstSample(r.t0, leapExit(c, code, r)));
    }
    return k;
}
#endif

// The ray's lattice samples inside [c0, c1).
void raySamples(Ray r, out int kFrom, out int kTo) {
    kFrom = firstSample(r.t0, r.c0);
    kTo = firstSample(r.t0, r.c1) - 1;
}

// Trilinear structural value (clamp to edge) and activity value (zero outside). At
// level 0 explicitly: the volumes have no mip levels, and an implicit level would make
// software rasterizers compute derivatives for every sample.
float structuralValue(vec3 p) { return textureLod(uStructural, (p + 0.5f) * uInvDims, 0.0f).r * uSQuant + uSOffset; }
// GLES has no clamp-to-border: there the activity textures carry BC_ACTIVITY_PAD texels
// of zeros around the grid, and uInvFuncDims is 1 / their size, border included.
float activityValue(vec3 f) { return textureLod(uActivity, (f + (0.5f + float(BC_ACTIVITY_PAD))) * uInvFuncDims, 0.0f).r; }
vec4 tableEntry(int index, int row) { return texelFetch(uTables, ivec2(index, row), 0); }
