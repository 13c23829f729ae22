// MIP and MinIP of the window-normalised structural value (extremum of raycast.cpp):
// the extreme's colour from the structural LUT, opaque where the ray found anything.
uniform bool uMax;  // MIP (else MinIP)

void main() {
    Ray r;
    if (!makeRay(r)) {
        outColour = vec4(0.0f);
        outCounts = vec4(0.0f);
        return;
    }
    float ext = uMax ? 0.0f : 1.0f;
    float samples = 0.0f, zeros = 0.0f;
    int k = firstSample(r.t0, r.c0);
    for (int step = 0; step < uMaxSteps; ++step) {
        float t = r.t0 + float(k) * uDt;
        if (!(t < r.c1)) break;
        vec3 p = r.o + t * r.d;
        if (uSkip) {
            ivec3 c = cellOf(p);
            if (cellFlags(c, 0) == 0) {
                float tLeap = leapExit(c, r);
                if (!(tLeap < r.c1)) break;
                k = max(k + 1, firstSample(r.t0, tLeap));
                continue;
            }
        }
        ++k;
        samples += 1.0f;
        float w = windowValue(structuralValue(p), uWinLo, uWinInv);
        if (uMax ? w > ext : w < ext) ext = w;
        if (uMax ? w <= 0.0f : w >= 1.0f) zeros += 1.0f;
        if (uMax ? ext >= 1.0f : ext <= 0.0f) break;
    }
    bool found = uMax ? ext > 0.0f : ext < 1.0f;
    outColour = found ? vec4(tableEntry(tableIndex(ext), 1).rgb, 1.0f) : vec4(0.0f);
    outCounts = vec4(1.0f, samples, zeros, 0.0f);
}
