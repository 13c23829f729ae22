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

// Composites samples [kFrom, kTo] of the ray, front to back in transmittance form
// (render_shared.h), with or without their activity part; returns true once early
// termination stops the ray. `activity` is a constant at every call, so each call
// compiles to its own loop: a software rasterizer runs both sides of a branch for a
// whole SIMD group, so activity left out must be left out of the loop, not skipped in it.
bool march(int kFrom, int kTo, const bool activity, Ray r, inout vec4 C, inout float T, inout vec2 counts) {
    for (int k = kFrom; k <= kTo; ++k) {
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

void main() {
    Ray r;
    if (!makeRay(r)) {
        outColour = vec4(0.0f);
        COUNTS(vec4(0.0f));
        return;
    }
    vec4 C = vec4(0.0f);
    float T = 1.0f;
    vec2 counts = vec2(0.0f);  // samples, zero-opacity samples
    int k, kLast;
    raySamples(r, k, kLast);
#if BC_SKIP
    // Only the span between the first and the last flagged sample is marched, every
    // sample in it: a GPU runs a SIMD group's branches for all its lanes, so a test
    // per sample costs more than the samples it would drop (as measured on llvmpipe).
    flaggedSpan(r, 0, k, kLast, k, kLast);
#if BC_PARTS == 3
    // Activity, the costly part, only over its own span within it: structural before,
    // both, structural after.
    int kAct, kActLast;
    flaggedSpan(r, 1, k, kLast, kAct, kActLast);
    if (kAct > kActLast) {
        march(k, kLast, false, r, C, T, counts);
    } else if (!march(k, kAct - 1, false, r, C, T, counts) && !march(kAct, kActLast, true, r, C, T, counts)) {
        march(kActLast + 1, kLast, false, r, C, T, counts);
    }
#else
    march(k, kLast, true, r, C, T, counts);
#endif
#else
    march(k, kLast, true, r, C, T, counts);
#endif
    outColour = clamp(C, 0.0f, 1.0f);
    COUNTS(vec4(1.0f, counts, 0.0f));
}
