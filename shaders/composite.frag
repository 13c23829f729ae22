// Combined, structural and activity modes: front-to-back compositing with early ray
// termination (composite of raycast.cpp, one sample at a time).

// The classified, premultiplied colour of the sample at p (parameter t), for the
// parts in bits.
vec4 classify(vec3 p, float t, int bits, Ray r) {
    vec4 K = vec4(0.0f);
    if ((bits & 1) != 0) K = tableEntry(tableIndex(windowValue(structuralValue(p), uWinLo, uWinInv)), 0);
    if ((bits & 2) != 0) {
        float v = activityValue(r.fo + t * r.fd);
        float lp = activityLevel(v, uThrPos), ln = activityLevel(-v, uThrNeg);
        if (lp >= 0.0f || ln >= 0.0f) {
            bool positive = lp >= 0.0f;
            float level = positive ? lp : ln;
            float aa = correctOpacity(activityOpacity(level, uActGain), uDt);
            vec3 rgb = tableEntry(tableIndex(level), positive ? 2 : 3).rgb;
            if (uOver) {
                float alpha = overOpacity(aa, K.a);
                K = vec4(alpha * rgb, alpha);
            } else {
                K = vec4(additiveBlend(K.r, aa, rgb.r), additiveBlend(K.g, aa, rgb.g), additiveBlend(K.b, aa, rgb.b),
                         additiveBlend(K.a, aa, 1.0f));
            }
        }
    }
    return K;
}

void main() {
    Ray r;
    if (!makeRay(r)) {
        outColour = vec4(0.0f);
        outCounts = vec4(0.0f);
        return;
    }
    vec4 C = vec4(0.0f);
    float T = 1.0f;
    float samples = 0.0f, zeros = 0.0f;
    int k = firstSample(r.t0, r.c0);
    for (int step = 0; step < uMaxSteps; ++step) {
        float t = r.t0 + float(k) * uDt;
        if (!(t < r.c1)) break;
        vec3 p = r.o + t * r.d;
        int bits = uWant;
        if (uSkip) {
            ivec3 c = cellOf(p);
            bits = cellFlags(c, 0);
            if (bits == 0) {
                if (cellFlags(c, uLeapLevel) == 0) {
                    // A wide empty region: leap from empty cell to empty cell until a lattice
                    // sample lands in a flagged one (the march goes on from there).
                    bool end = false;
                    for (int hop = 0; hop < uMaxSteps; ++hop) {
                        float tLeap = leapExit(c, r);
                        if (!(tLeap < r.c1)) {
                            end = true;
                            break;
                        }
                        k = max(k + 1, firstSample(r.t0, tLeap));
                        float tk = r.t0 + float(k) * uDt;
                        if (!(tk < r.c1)) {
                            end = true;
                            break;
                        }
                        c = cellOf(r.o + tk * r.d);
                        if (cellFlags(c, 0) != 0) break;
                    }
                    if (end) break;
                } else {
                    ++k;  // a narrow gap: its samples are stepped over one by one
                }
                continue;
            }
        }
        ++k;
        vec4 K = classify(p, t, bits, r);
        samples += 1.0f;
        zeros += K.a == 0.0f ? 1.0f : 0.0f;
        // Front to back in transmittance form (render_shared.h).
        C += T * K;
        T *= 1.0f - K.a;
        if (C.a >= uErt) break;
    }
    outColour = clamp(C, 0.0f, 1.0f);
    outCounts = vec4(1.0f, samples, zeros, 0.0f);
}
