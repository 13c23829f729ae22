// The raycaster's shared prelude: uniforms, rays, samplers and skip cells, the GLSL
// twin of player/src/raycast.cpp. render_shared.h (the constants and per-sample
// formulas) comes before this file; one file per mode follows it.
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

// Rays: q = uBase + u·uDu + v·uDv is the direction (perspective, from uEye) or the
// origin (orthographic, along uDir), u and v affine in the pixel (see ViewRays).
uniform vec3 uBase, uDu, uDv, uEye, uDir;
uniform bool uPerspective;
uniform float uUScale, uUOffset, uVScale, uVOffset;
uniform float uHeight;  // pixels: row 0 is the image's top, as on the CPU
uniform vec3 uBoxHi;    // the volume box is [-0.5, uBoxHi]
uniform int uPlaneCount;
uniform vec4 uPlanes[kMaxClipPlanes];  // xyz normal, w offset (keeps dot(n, p) <= w)
uniform bool uHasFunc;
uniform vec4 uToFunc[3];  // rows of the brick index -> functional index affine map

// Volumes: the structural texels (unsigned normalised) dequantize as
// texel · uSQuant + uSOffset; activity texels hold the values themselves.
uniform sampler3D uStructural;
uniform vec3 uInvDims;  // 1 / structural (brick space) dims
uniform float uSQuant, uSOffset;
uniform sampler3D uActivity;
uniform vec3 uInvFuncDims;

// Tables (kTfSize × 4, fetched, never filtered): row 0 the structural opacity and
// premultiplied colour, 1 the structural LUT, 2 and 3 the positive and negative maps.
uniform sampler2D uTables;
uniform float uWinLo, uWinInv, uThrPos, uThrNeg, uDt, uInvDt, uErt, uActGain;
uniform int uMaxSteps;  // more loop iterations than any ray has lattice samples

// Skip cells (SkipGrid's padded level 0, a cell edge of uCellSize voxels), two codes
// per cell (render_shared.h's emptyCellCode). Red, for any part; green, for the
// activity part alone.
uniform usampler3D uCells;
uniform float uInvCell;
uniform float uCellSize;
uniform ivec3 uCellMax;  // the padded level 0's last cell

// Outputs: premultiplied colour, and per pixel (ray hit, samples, zero-opacity samples).
layout(location = 0) out vec4 outColour;
#if BC_COUNT
layout(location = 1) out vec4 outCounts;
#define COUNTS(v) outCounts = (v)
#else
#define COUNTS(v)
#endif

// Stands in for the CPU's +infinity of 1/d on an axis the ray runs parallel to.
const float kHuge = 1e30f;

struct Ray {
    vec3 o, d;
    vec3 invD, ahead, inward;
    vec3 fo, fd;  // the ray in functional index space
    float t0, c0, c1;
};

// The pixel's ray, clipped to the volume box and the clip planes (RayGen of raycast.cpp).
bool makeRay(out Ray r) {
    float px = gl_FragCoord.x - 0.5f, py = uHeight - 0.5f - gl_FragCoord.y;
    float u = px * uUScale + uUOffset, v = py * uVScale + uVOffset;
    vec3 q = uBase + u * uDu + v * uDv;
    if (uPerspective) {
        r.o = uEye;
        r.d = q * (1.0f / sqrt(dot(q, q)));
    } else {
        r.o = q;
        r.d = uDir;
    }
    float t0 = 0.0f, t1 = kHuge;
    for (int a = 0; a < 3; ++a) {
        if (abs(r.d[a]) < 1e-12f) {
            if (r.o[a] < -0.5f || r.o[a] > uBoxHi[a]) return false;
            r.invD[a] = kHuge;
            r.ahead[a] = 1.0f;
            r.inward[a] = kLeapMargin;
            continue;
        }
        r.invD[a] = 1.0f / r.d[a];
        r.ahead[a] = r.invD[a] > 0.0f ? 1.0f : 0.0f;
        r.inward[a] = r.invD[a] > 0.0f ? kLeapMargin : -kLeapMargin;
        float ta = (-0.5f - r.o[a]) * r.invD[a], tb = (uBoxHi[a] - r.o[a]) * r.invD[a];
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    if (!(t1 > t0)) return false;
    float c0 = t0, c1 = t1;
    for (int i = 0; i < uPlaneCount; ++i) {
        float a = dot(uPlanes[i].xyz, r.o), b = dot(uPlanes[i].xyz, r.d);
        if (abs(b) < 1e-12f) {
            if (a > uPlanes[i].w) return false;
            continue;
        }
        float t = (uPlanes[i].w - a) / b;
        if (b > 0.0f) c1 = min(c1, t);
        else c0 = max(c0, t);
    }
    r.t0 = t0;
    r.c0 = c0;
    r.c1 = c1;
    r.fo = vec3(0.0f);
    r.fd = vec3(0.0f);
    if (uHasFunc) {
        for (int i = 0; i < 3; ++i) {
            r.fo[i] = dot(uToFunc[i].xyz, r.o) + uToFunc[i].w;
            r.fd[i] = dot(uToFunc[i].xyz, r.d);
        }
    }
    return c1 > c0;
}

// The first lattice index k with t0 + k·dt >= ta (firstSample of raycast.cpp), at
// most uMaxSteps: a leap's "never" (a face the ray runs parallel to, kHuge away) must
// not overflow the conversion to int.
int firstSample(float t0, float ta) {
    float u = clamp((ta - t0) * uInvDt, 0.0f, float(uMaxSteps));
    int k = int(u);
    for (int i = 0; i < 4 && k > 0 && t0 + float(k - 1) * uDt >= ta; ++i) --k;
    for (int i = 0; i < 4 && t0 + float(k) * uDt < ta; ++i) ++k;
    return k;
}

// The level-0 cell of a position (cellOf of raycast.cpp) and its code in a channel
// (0: any part, 1: activity).
ivec3 cellOf(vec3 p) { return clamp(ivec3(p * uInvCell), ivec3(0), uCellMax); }
int cellCode(ivec3 c, int channel) { return int(texelFetch(uCells, c, 0)[channel]); }

// From an empty level-0 cell of code `code`, forward: where the ray is about to leave
// the largest empty cell around it (leapExit of raycast.cpp). The far face on each
// axis is moved kLeapMargin back inside, so that every lattice sample before it lies
// in the cell whatever the rounding of its position.
float leapExit(ivec3 c, int code, Ray r) {
    int L = emptyCellLevel(code);
    vec3 face = (vec3(c >> L) + r.ahead) * (uCellSize * float(1 << L)) - r.inward;
    vec3 t = (face - r.o) * r.invD;
    return min(t.x, min(t.y, t.z));
}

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

// The ray's lattice samples inside [c0, c1).
void raySamples(Ray r, out int kFrom, out int kTo) {
    kFrom = firstSample(r.t0, r.c0);
    kTo = firstSample(r.t0, r.c1) - 1;
}

// Trilinear structural value (clamp to edge) and activity value (zero outside). At
// level 0 explicitly: the volumes have no mip levels, and an implicit level would make
// software rasterizers compute derivatives for every sample.
float structuralValue(vec3 p) { return textureLod(uStructural, (p + 0.5f) * uInvDims, 0.0f).r * uSQuant + uSOffset; }
float activityValue(vec3 f) { return textureLod(uActivity, (f + 0.5f) * uInvFuncDims, 0.0f).r; }
vec4 tableEntry(int index, int row) { return texelFetch(uTables, ivec2(index, row), 0); }
