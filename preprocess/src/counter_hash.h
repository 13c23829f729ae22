// Counter-based random numbers: a hash of (seed, stream, a, b), so that any thread count draws the
// same numbers (the simulator's noise, prep's permutation sign flips).
#pragma once

#include <cstdint>

namespace boldcast {

inline uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ULL;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31);
}

// A 64-bit hash of (seed, stream, a, b): three SplitMix64 rounds.
inline uint64_t counterHash(uint64_t seed, uint64_t stream, uint64_t a, uint64_t b) {
    uint64_t x = splitmix64(seed ^ (stream * 0xD1B54A32D192ED03ULL));
    x = splitmix64(x ^ a);
    return splitmix64(x ^ (b * 0x8CB92BA72F3D8DD7ULL));
}

}  // namespace boldcast
