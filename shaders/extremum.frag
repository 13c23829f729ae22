// MIP and MinIP of the window-normalised structural value (extremum of raycast.cpp):
// the extreme's colour from the structural LUT, opaque where the ray found anything.

void main() {
    Ray r;
    if (!makeRay(r)) {
        outColour = vec4(0.0f);
        COUNTS(vec4(0.0f));
        return;
    }
    float ext = BC_MAX != 0 ? 0.0f : 1.0f;
    float samples = 0.0f, zeros = 0.0f;
    int k, kLast;
    raySamples(r, k, kLast);
#if BC_SKIP
    // The span between the first and the last flagged sample, as in composite.frag.
    flaggedSpan(r, 0, k, kLast, k, kLast);
#endif
    for (; k <= kLast; ++k) {
        float t = r.t0 + float(k) * uDt;
        samples += 1.0f;
        // A hundredth of a quantization step toward "nothing": the dequantization here
        // (texel · 255 · scale) can land an ulp past a voxel's value, and a cell whose
        // extreme is exactly the window's edge holds nothing (SkipGrid, the CPU).
        float w = windowValue(structuralValue(r.o + t * r.d) - (BC_MAX != 0 ? uQuantSlack : -uQuantSlack), uWinLo, uWinInv);
        if (BC_MAX != 0 ? w > ext : w < ext) ext = w;
        if (BC_MAX != 0 ? w <= 0.0f : w >= 1.0f) zeros += 1.0f;
        if (BC_MAX != 0 ? ext >= 1.0f : ext <= 0.0f) break;
    }
    bool found = BC_MAX != 0 ? ext > 0.0f : ext < 1.0f;
    outColour = found ? vec4(tableEntry(tableIndex(ext), kTableLut).rgb, 1.0f) : vec4(0.0f);
    COUNTS(vec4(1.0f, samples, zeros, 0.0f));
}
