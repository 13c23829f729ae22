// Combined, structural and activity modes: front-to-back compositing with early ray
// termination (composite of raycast.cpp, one sample at a time).

// The classified, premultiplied colour of the sample at p (parameter t), for the
// parts the mode uses (activity only when `activity`).
vec4 classify(vec3 p, float t, bool activity, Ray r) {
    vec4 K = vec4(0.0f);
#if (BC_PARTS & 1) != 0
    K = tableEntry(tableIndex(windowValue(structuralValue(p), uWinLo, uWinInv)), kTableStructural);
#endif
#if (BC_PARTS & 2) != 0
    if (activity) {
        float level, aa;
        bool positive;
        if (activityHit(activityValue(r.fo + t * r.fd), uThrPos, uThrNeg, uActGain, uDt, level, positive, aa)) {
            vec3 rgb = tableEntry(tableIndex(level), positive ? kTablePositive : kTableNegative).rgb;
            K = blendActivity(K, aa, rgb, BC_OVER != 0);
        }
    }
#endif
    return K;
}

#if BC_FRONT == 1
// The ray's front, taken in the march (a test per sample, where a march of its own up to
// it would split the SIMD group's loop in two): the composite before the first sample
// marched at or after gFrontK, which equals that at gFrontK itself, the samples skipped
// in between being exactly 0.
int gFrontK;
bool gFrontTaken = false;
vec4 gFrontC = vec4(0.0f);
float gFrontT = 1.0f;
void takeFront(int k, vec4 C, float T) {
    if (!gFrontTaken && k >= gFrontK) {
        gFrontTaken = true;
        gFrontC = C;
        gFrontT = T;
    }
}
#define TAKE_FRONT(k, C, T) takeFront(k, C, T);
#else
#define TAKE_FRONT(k, C, T)
#endif

// Composites samples [kFrom, kTo] of the ray, front to back in transmittance form
// (render_shared.h), with or without their activity part; returns true once early
// termination stops the ray. `activity` is a constant at every call, so each call
// compiles to its own loop: a software rasterizer runs both sides of a branch for a
// whole SIMD group, so activity left out must be left out of the loop, not skipped in it.
bool march(int kFrom, int kTo, const bool activity, Ray r, inout vec4 C, inout float T, inout vec2 counts) {
    for (int k = kFrom; k <= kTo; ++k) {
        TAKE_FRONT(k, C, T)
        float t = r.t0 + float(k) * uDt;
        vec4 K = classify(r.o + t * r.d, t, activity, r);
#if BC_COUNT
        counts += vec2(1.0f, K.a == 0.0f ? 1.0f : 0.0f);
#endif
        C += T * K;
        T *= 1.0f - K.a;
        if (C.a >= uErt) return true;
    }
    return false;
}

// Samples [kFrom, kTo] of the ray as a frame composites them: with BC_SKIP only the span
// between the first and the last flagged sample, every sample in it (a GPU runs a SIMD
// group's branches for all its lanes, so a test per sample costs more than the samples
// it would drop, as measured on llvmpipe); true once early termination stops the ray.
// Starting later than a ray's first sample changes no float of the result as long as
// the samples left out have no activity visible at any step (BC_FRONT): the same
// samples are composited in the same order, one at a time.
bool composite(int kFrom, int kTo, Ray r, inout vec4 C, inout float T, inout vec2 counts) {
#if BC_SKIP
    int k, kLast;
    flaggedSpan(r, 0, kFrom, kTo, k, kLast);
#if BC_PARTS == 3
    // Activity, the costly part, only over its own span within it: structural before,
    // both, structural after.
    int kAct, kActLast;
    flaggedSpan(r, 1, k, kLast, kAct, kActLast);
    if (kAct > kActLast) return march(k, kLast, false, r, C, T, counts);
    return march(k, kAct - 1, false, r, C, T, counts) || march(kAct, kActLast, true, r, C, T, counts) ||
           march(kActLast + 1, kLast, false, r, C, T, counts);
#else
    return march(k, kLast, true, r, C, T, counts);
#endif
#else
    return march(kFrom, kTo, true, r, C, T, counts);
#endif
}

#if BC_FRONT == 2
// From the ray's front: only rays whose pixels the time step can change are drawn. uCells
// holds the union's cells here (a superset of the step's flags: the same image, and no
// update of the cells at each step).
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 C = texelFetch(uFront, px, 0);
    vec2 state = texelFetch(uFrontState, px, 0).rg;
    vec2 counts = vec2(0.0f);
    Ray r;
    if (state.y >= 0.0f && makeRay(r)) {
        float T = state.x;
        int kFrom, kTo;
        raySamples(r, kFrom, kTo);
        composite(int(state.y), kTo, r, C, T, counts);
    }
    outColour = clamp(C, 0.0f, 1.0f);
    COUNTS(vec4(state.y != kFrontNoRay ? 1.0f : 0.0f, counts, 0.0f));
}
#else
void main() {
    Ray r;
    if (!makeRay(r)) {
        outColour = vec4(0.0f);
        COUNTS(vec4(0.0f));
#if BC_FRONT == 1
        outFront = vec4(0.0f);
        outFrontState = vec2(1.0f, kFrontNoRay);
#endif
        return;
    }
    vec4 C = vec4(0.0f);
    float T = 1.0f;
    vec2 counts = vec2(0.0f);  // samples, zero-opacity samples
    int kFrom, kTo;
    raySamples(r, kFrom, kTo);
#if BC_FRONT == 1
    // The front: at the first sample in a cell where activity is ever visible. Before it
    // every sample is structure alone at every step; from it on, the frame resumes.
    gFrontK = firstUnionFlagged(r, 1, kFrom, kTo);
    bool done = composite(kFrom, kTo, r, C, T, counts);
    if (gFrontTaken) {
        outFront = gFrontC;
        outFrontState = vec2(gFrontT, float(gFrontK));
    } else {
        // Every sample marched came before the front: the ray ended there (or met no such
        // cell), or the samples from the front on were all skipped.
        outFront = C;
        outFrontState = vec2(T, done || gFrontK > kTo ? kFrontDone : float(gFrontK));
    }
#else
    composite(kFrom, kTo, r, C, T, counts);
#endif
    outColour = clamp(C, 0.0f, 1.0f);
    COUNTS(vec4(1.0f, counts, 0.0f));
}
#endif
