// The raycaster's shared prelude: uniforms, rays, samplers and skip cells, the GLSL
// twin of player/src/raycast.cpp. render_shared.h (the constants and per-sample
// formulas) comes before this file; one file per mode follows it.
//
// Space: the brick grid's continuous index space (voxel centres at integers). Rays
// and tables come from view.h exactly as the CPU renderer gets them.

// Rays: q = uBase + u·uDu + v·uDv is the direction (perspective, from uEye) or the
// origin (orthographic, along uDir), u and v affine in the pixel (see ViewRays).
uniform vec3 uBase, uDu, uDv, uEye, uDir;
uniform bool uPerspective;
uniform float uUScale, uUOffset, uVScale, uVOffset;
uniform float uHeight;  // pixels: row 0 is the image's top, as on the CPU
uniform vec3 uBoxHi;    // the volume box is [-0.5, uBoxHi]
uniform int uPlaneCount;
uniform vec4 uPlanes[8];  // kMaxClipPlanes: xyz normal, w offset (keeps dot(n, p) <= w)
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
uniform int uWant;  // the parts every sample classifies without skipping (1 structural, 2 activity)
uniform bool uOver;  // activity over anatomy (else additive)
uniform int uMaxSteps;  // more loop iterations than any ray has lattice samples

// Skip cells (SkipGrid): level L of the mip chain holds the flags of level L, the
// padded level 0 at the base; a cell edge of uCellSize << L voxels.
uniform bool uSkip;
uniform usampler3D uCells;
uniform float uInvCell;
uniform float uCellSize;
uniform int uLevels, uLeapLevel;
uniform ivec3 uCellMax;  // the padded level 0's last cell

// Outputs: premultiplied colour, and per pixel (ray hit, samples, zero-opacity samples).
layout(location = 0) out vec4 outColour;
layout(location = 1) out vec4 outCounts;

// How far inside a cell's face a leap ends (voxels): kLeapMargin of raycast.cpp.
const float kLeapMargin = 1e-2f;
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

// The first lattice index k with t0 + k·dt >= ta (firstSample of raycast.cpp).
int firstSample(float t0, float ta) {
    float u = (ta - t0) * uInvDt;
    int k = u > 0.0f ? int(u) : 0;
    for (int i = 0; i < 4 && k > 0 && t0 + float(k - 1) * uDt >= ta; ++i) --k;
    for (int i = 0; i < 4 && t0 + float(k) * uDt < ta; ++i) ++k;
    return k;
}

// The level-0 cell of a position and its flags (cellOf of raycast.cpp).
ivec3 cellOf(vec3 p) { return clamp(ivec3(p * uInvCell), ivec3(0), uCellMax); }
int cellFlags(ivec3 c, int level) { return int(texelFetch(uCells, c >> level, level).r); }

// From an empty level-0 cell: climb to the largest empty cell holding it and return
// the ray parameter where the ray is about to leave it (leapExit of raycast.cpp).
float leapExit(ivec3 c, Ray r) {
    int L = 0;
    while (L + 1 < uLevels && cellFlags(c, L + 1) == 0) ++L;
    float size = uCellSize * float(1 << L);
    vec3 face = (vec3(c >> L) + r.ahead) * size - r.inward;
    vec3 t = (face - r.o) * r.invD;
    return min(t.x, min(t.y, t.z));
}

// Trilinear structural value (clamp to edge) and activity value (zero outside).
float structuralValue(vec3 p) { return texture(uStructural, (p + 0.5f) * uInvDims).r * uSQuant + uSOffset; }
float activityValue(vec3 f) { return texture(uActivity, (f + 0.5f) * uInvFuncDims).r; }
vec4 tableEntry(int index, int row) { return texelFetch(uTables, ivec2(index, row), 0); }
