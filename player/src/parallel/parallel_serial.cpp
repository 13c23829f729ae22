// The parallel loops as plain loops on the calling thread (BOLDCAST_PARALLEL=serial), for
// the single-threaded wasm build of the web player, which starts no thread and so needs no
// SharedArrayBuffer. A range is one chunk (parallel.h lets the split be anything); tiles
// stay grain-sized, in rows, as the std::thread backend cuts them: the CPU renderer's rays
// of one tile share cache lines. The first exception leaves at once.
#include <algorithm>

#include "boldcast/parallel.h"

namespace boldcast {

void parallelChunks(int64_t begin, int64_t end, int64_t /*grain*/, const std::function<void(int64_t, int64_t)>& body) {
    if (begin < end) body(begin, end);
}

void parallelTiles(int rowBegin, int rowEnd, int rowGrain, int colBegin, int colEnd, int colGrain,
                   const std::function<void(int, int, int, int)>& body) {
    const int rh = std::max(rowGrain, 1), cw = std::max(colGrain, 1);
    for (int r0 = rowBegin; r0 < rowEnd; r0 += rh)
        for (int c0 = colBegin; c0 < colEnd; c0 += cw) body(r0, std::min(rowEnd, r0 + rh), c0, std::min(colEnd, c0 + cw));
}

}  // namespace boldcast
