// The CPU renderer's volume samplers and the lane-parallel (4 or 8 lanes) uses
// of the shared classification formulas (render_shared.h). Internal to the
// player core; the tests include it to pin every lane-parallel form to its
// scalar original, lane for lane and bit for bit.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "boldcast/render_shared.h"

namespace boldcast {
namespace cpu {

#define BC_INLINE inline __attribute__((always_inline))

// GCC/Clang vector extensions: SSE on x86 (AVX in the x86-64-v3 copy of the tile
// loop), NEON on ARM, scalar code elsewhere. Everything here is inlined into its
// caller, so the vectors never cross a call (no ABI concerns).
typedef float F4 __attribute__((vector_size(16)));
typedef int32_t I4 __attribute__((vector_size(16)));
template <int W>
struct Lanes {
    typedef float F __attribute__((vector_size(4 * W)));
    typedef int32_t I __attribute__((vector_size(4 * W)));
};

// shared::clamp lane by lane (render_shared.h), in the operand order of maxps/minps.
template <class V>
BC_INLINE V clampV(V x, float lo, float hi) {
    return shared::clamp(x, lo, hi);
}
template <class V>
BC_INLINE V minV(V x, float hi) {
    const V h = V{} + hi;
    return x < h ? x : h;
}
BC_INLINE F4 clamp4(F4 x, float lo, float hi) { return clampV(x, lo, hi); }
// shared::windowValue and shared::tableIndex, lane by lane: the shared formulas on
// the lane vectors, each lane's table coordinate truncated as tableIndex does it.
BC_INLINE F4 windowValue4(F4 v, float lo, float invWidth) { return shared::windowValue(v, lo, invWidth); }
BC_INLINE I4 tableIndex4(F4 x) { return __builtin_convertvector(shared::tableCoordinate(clamp4(x, 0.0f, 1.0f)), I4); }
// shared::tableIndex(shared::windowValue(v, lo, invWidth)): tableIndex's own clamp is
// the identity on windowValue's output, so it is left out.
template <int W>
BC_INLINE typename Lanes<W>::I windowedIndex(typename Lanes<W>::F v, float lo, float invWidth) {
    return __builtin_convertvector(shared::tableCoordinate(shared::windowValue(v, lo, invWidth)), typename Lanes<W>::I);
}
BC_INLINE I4 windowedIndex4(F4 v, float lo, float invWidth) { return windowedIndex<4>(v, lo, invWidth); }

// A voxel and its +x neighbour in one unaligned load (the bytes are assembled in
// order, which compilers fuse into one load on little-endian machines).
BC_INLINE int load2(const uint8_t* p) { return p[0] | (p[1] << 8); }
BC_INLINE int load4(const uint16_t* p) { return static_cast<int>(p[0] | (static_cast<uint32_t>(p[1]) << 16)); }

// Trilinear structural sample, clamp-to-edge (as GL_CLAMP_TO_EDGE), then the
// file's dequantization. The cell's low corner is clamped to the second-last
// voxel, so the far face is reached with a weight of exactly 1 on the last voxel
// and no read leaves the volume; an axis of one voxel has a neighbour stride of 0.
// Each voxel and its +x neighbour are adjacent in memory: one 16-bit (uint8
// voxels) or 32-bit (uint16) load fetches both, and the four x-interpolations of
// a sample run as one vector operation. Copied by value into each kernel so that
// its fields live in registers. Index arithmetic is 32-bit: the renderer refuses
// volumes of 2³¹ voxels or more.
template <class Vox>
struct StructuralSampler {
    const Vox* vox;
    int32_t lastX, lastY, lastZ;  // max(n - 2, 0): the highest low corner per axis
    int32_t rowY, rowZ;           // index strides
    int32_t dX, dY, dZ;           // +1-neighbour strides (0 on an axis of one voxel)
    float maxX, maxY, maxZ, scale, offset;

    // The sampler of a volume of dims n (each below 2³¹ voxels in all) dequantized as
    // offset + scale·q.
    static StructuralSampler forVolume(const Vox* vox, const std::array<int64_t, 3>& n, float scale, float offset) {
        const auto n32 = [](int64_t v) { return static_cast<int32_t>(v); };
        return {vox,
                n32(std::max<int64_t>(n[0] - 2, 0)),
                n32(std::max<int64_t>(n[1] - 2, 0)),
                n32(std::max<int64_t>(n[2] - 2, 0)),
                n32(n[0]),
                n32(n[0] * n[1]),
                n[0] > 1 ? 1 : 0,
                n[1] > 1 ? n32(n[0]) : 0,
                n[2] > 1 ? n32(n[0] * n[1]) : 0,
                static_cast<float>(n[0] - 1),
                static_cast<float>(n[1] - 1),
                static_cast<float>(n[2] - 1),
                scale,
                offset};
    }

    // The four x-interpolations of the cell at p: (c00, c10, c01, c11) for the rows
    // (j, k) = (0,0), (1,0), (0,1), (1,1).
    BC_INLINE F4 xLerp(const Vox* p, float fx) const {
#if defined(__SSE2__)
        if (dX == 1) {
            __m128i w;  // 32-bit lane per row: the voxel in the low half, its +x neighbour above
            if constexpr (sizeof(Vox) == 1) {
                w = _mm_cvtsi32_si128(load2(p));
                w = _mm_insert_epi16(w, load2(p + dY), 2);
                w = _mm_insert_epi16(w, load2(p + dZ), 4);
                w = _mm_insert_epi16(w, load2(p + dY + dZ), 6);
            } else {
                w = _mm_set_epi32(load4(p + dY + dZ), load4(p + dZ), load4(p + dY), load4(p));
            }
            constexpr int kBits = 8 * sizeof(Vox);
            const F4 lo = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_and_si128(w, _mm_set1_epi32((1 << kBits) - 1))));
            const F4 hi = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_srli_epi32(w, kBits)));
            return lo + fx * (hi - lo);
        }
#endif
        const F4 lo = {static_cast<float>(p[0]), static_cast<float>(p[dY]), static_cast<float>(p[dZ]), static_cast<float>(p[dY + dZ])};
        const F4 hi = {static_cast<float>(p[dX]), static_cast<float>(p[dY + dX]), static_cast<float>(p[dZ + dX]),
                       static_cast<float>(p[dY + dZ + dX])};
        return lo + fx * (hi - lo);
    }

    BC_INLINE float operator()(float x, float y, float z) const {
        x = shared::clamp(x, 0.0f, maxX);
        y = shared::clamp(y, 0.0f, maxY);
        z = shared::clamp(z, 0.0f, maxZ);
        const int32_t i0 = std::min(static_cast<int32_t>(x), lastX), j0 = std::min(static_cast<int32_t>(y), lastY),
                      k0 = std::min(static_cast<int32_t>(z), lastZ);
        const float fx = x - static_cast<float>(i0), fy = y - static_cast<float>(j0), fz = z - static_cast<float>(k0);
        const F4 c = xLerp(vox + i0 + j0 * rowY + k0 * rowZ, fx);
        const float c0 = c[0] + fy * (c[1] - c[0]), c1 = c[2] + fy * (c[3] - c[2]);
        return offset + scale * (c0 + fz * (c1 - c0));
    }

    // W samples (one per lane of x, y, z; W = 4 or 8): operator() lane by lane, with
    // the position arithmetic and the interpolations W-wide.
    template <int W>
    BC_INLINE typename Lanes<W>::F sampleN(typename Lanes<W>::F x, typename Lanes<W>::F y, typename Lanes<W>::F z) const {
        typedef typename Lanes<W>::F FW;
        typedef typename Lanes<W>::I IW;
        x = clampV(x, 0.0f, maxX);
        y = clampV(y, 0.0f, maxY);
        z = clampV(z, 0.0f, maxZ);
        // min before truncating equals truncating before min (both non-negative).
        const IW i0 = __builtin_convertvector(minV(x, static_cast<float>(lastX)), IW);
        const IW j0 = __builtin_convertvector(minV(y, static_cast<float>(lastY)), IW);
        const IW k0 = __builtin_convertvector(minV(z, static_cast<float>(lastZ)), IW);
        const FW fx = x - __builtin_convertvector(i0, FW), fy = y - __builtin_convertvector(j0, FW),
                 fz = z - __builtin_convertvector(k0, FW);
        const IW base = i0 + j0 * rowY + k0 * rowZ;
        // Per row (j, k) = (0,0), (1,0), (0,1), (1,1): each sample's voxel (lo) and its +x
        // neighbour (hi), W-wide, then the x, y and z interpolations.
        FW lo[4] = {}, hi[4] = {};
#if defined(__SSE2__)
        if (dX == 1) {
            // The (voxel, +x neighbour) pairs, one load each, four samples per group,
            // loaded lane-major per row so that each row's samples come out as one vector.
            for (int g = 0; g < W / 4; ++g) {
                const Vox* p0 = vox + base[4 * g];
                const Vox* p1 = vox + base[4 * g + 1];
                const Vox* p2 = vox + base[4 * g + 2];
                const Vox* p3 = vox + base[4 * g + 3];
                F4 l4[4], h4[4];
                if constexpr (sizeof(Vox) == 1) {
                    // 16-bit pairs: rows (0,0) and (1,0) in one register, (0,1) and (1,1) in the other.
                    auto rows = [&](int32_t a, int32_t b) {
                        __m128i w = _mm_cvtsi32_si128(load2(p0 + a));
                        w = _mm_insert_epi16(w, load2(p1 + a), 1);
                        w = _mm_insert_epi16(w, load2(p2 + a), 2);
                        w = _mm_insert_epi16(w, load2(p3 + a), 3);
                        w = _mm_insert_epi16(w, load2(p0 + b), 4);
                        w = _mm_insert_epi16(w, load2(p1 + b), 5);
                        w = _mm_insert_epi16(w, load2(p2 + b), 6);
                        return _mm_insert_epi16(w, load2(p3 + b), 7);
                    };
                    const __m128i zero = _mm_setzero_si128(), mask = _mm_set1_epi16(0xff);
                    const __m128i w01 = rows(0, dY), w23 = rows(dZ, dY + dZ);
                    const __m128i l01 = _mm_and_si128(w01, mask), h01 = _mm_srli_epi16(w01, 8);
                    const __m128i l23 = _mm_and_si128(w23, mask), h23 = _mm_srli_epi16(w23, 8);
                    l4[0] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(l01, zero)));
                    l4[1] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(l01, zero)));
                    l4[2] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(l23, zero)));
                    l4[3] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(l23, zero)));
                    h4[0] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(h01, zero)));
                    h4[1] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(h01, zero)));
                    h4[2] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(h23, zero)));
                    h4[3] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(h23, zero)));
                } else {
                    const int32_t off[4] = {0, dY, dZ, dY + dZ};
                    for (int r = 0; r < 4; ++r) {
                        const __m128i w =
                            _mm_set_epi32(load4(p3 + off[r]), load4(p2 + off[r]), load4(p1 + off[r]), load4(p0 + off[r]));
                        l4[r] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_and_si128(w, _mm_set1_epi32(0xffff))));
                        h4[r] = reinterpret_cast<F4>(_mm_cvtepi32_ps(_mm_srli_epi32(w, 16)));
                    }
                }
                for (int r = 0; r < 4; ++r)
                    for (int l = 0; l < 4; ++l) {
                        lo[r][4 * g + l] = l4[r][l];
                        hi[r][4 * g + l] = h4[r][l];
                    }
            }
        } else
#endif
        {
            for (int l = 0; l < W; ++l) {
                const Vox* p = vox + base[l];
                const int32_t off[4] = {0, dY, dZ, dY + dZ};
                for (int r = 0; r < 4; ++r) {
                    lo[r][l] = static_cast<float>(p[off[r]]);
                    hi[r][l] = static_cast<float>(p[off[r] + dX]);
                }
            }
        }
        const FW c00 = lo[0] + fx * (hi[0] - lo[0]), c10 = lo[1] + fx * (hi[1] - lo[1]);
        const FW c01 = lo[2] + fx * (hi[2] - lo[2]), c11 = lo[3] + fx * (hi[3] - lo[3]);
        const FW c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
        return offset + scale * (c0 + fz * (c1 - c0));
    }
    BC_INLINE F4 sample4(F4 x, F4 y, F4 z) const { return sampleN<4>(x, y, z); }
};

// Trilinear activity sample, zero outside the functional grid (as
// GL_CLAMP_TO_BORDER with border 0). Rarely on the hot path: only cells whose
// bounds reach a threshold sample it.
struct ActivitySampler {
    const uint8_t* act;
    bool act16;
    int64_t nx, ny, nz, sy, sz;
    float scale;

    float at(int64_t i, int64_t j, int64_t k) const {
        if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) return 0.0f;
        const int64_t idx = i + sy * j + sz * k;
        if (act16) {
            int16_t q;
            std::memcpy(&q, act + 2 * idx, 2);
            return static_cast<float>(q);
        }
        return static_cast<float>(static_cast<int8_t>(act[idx]));
    }
    float operator()(float x, float y, float z) const {
        if (x <= -1.0f || y <= -1.0f || z <= -1.0f || x >= static_cast<float>(nx) || y >= static_cast<float>(ny) ||
            z >= static_cast<float>(nz))
            return 0.0f;
        // x > -1 here, so truncating x + 1 is floor(x) + 1 (no libm floor call in the loop).
        const int64_t i0 = static_cast<int64_t>(x + 1.0f) - 1, j0 = static_cast<int64_t>(y + 1.0f) - 1,
                      k0 = static_cast<int64_t>(z + 1.0f) - 1;
        const float fx = x - static_cast<float>(i0), fy = y - static_cast<float>(j0), fz = z - static_cast<float>(k0);
        float v[8];
        if (act16 && i0 >= 0 && j0 >= 0 && k0 >= 0 && i0 + 1 < nx && j0 + 1 < ny && k0 + 1 < nz) {
            const int64_t base = i0 + sy * j0 + sz * k0;
            const int64_t off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
            for (int c = 0; c < 8; ++c) {
                int16_t q;
                std::memcpy(&q, act + 2 * (base + off[c]), 2);
                v[c] = static_cast<float>(q);
            }
        } else {
            for (int c = 0; c < 8; ++c) v[c] = at(i0 + (c & 1), j0 + ((c >> 1) & 1), k0 + ((c >> 2) & 1));
        }
        const float c00 = v[0] + fx * (v[1] - v[0]), c10 = v[2] + fx * (v[3] - v[2]);
        const float c01 = v[4] + fx * (v[5] - v[4]), c11 = v[6] + fx * (v[7] - v[6]);
        const float c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
        return scale * (c0 + fz * (c1 - c0));
    }
};

}  // namespace cpu
}  // namespace boldcast
