// The render core's parallel loops, behind one interface so that the core builds
// with TBB on the desktop and with std::thread where TBB is not available; the
// implementation is chosen at configure time (BOLDCAST_PARALLEL). Each loop body
// writes outputs of its own indices only, so the split of a range into chunks,
// which is the implementation's, changes no result.
#pragma once

#include <cstdint>
#include <functional>

namespace boldcast {

// body(lo, hi) for disjoint chunks [lo, hi) that together cover [begin, end), in
// parallel; `grain` is the fewest indices worth a chunk of their own. The first
// exception a body throws is rethrown here once every chunk has finished.
void parallelChunks(int64_t begin, int64_t end, int64_t grain, const std::function<void(int64_t, int64_t)>& body);

// body(i) for every i in [begin, end), in parallel (in chunks as parallelChunks()).
template <class Body>
void parallelFor(int64_t begin, int64_t end, int64_t grain, const Body& body) {
    parallelChunks(begin, end, grain, [&body](int64_t lo, int64_t hi) {
        for (int64_t i = lo; i < hi; ++i) body(i);
    });
}

// body(row0, row1, col0, col1) for disjoint tiles that cover rows [rowBegin,
// rowEnd) × columns [colBegin, colEnd), in parallel (the CPU renderer's image
// tiles); rowGrain × colGrain is the smallest tile worth running on its own.
void parallelTiles(int rowBegin, int rowEnd, int rowGrain, int colBegin, int colEnd, int colGrain,
                   const std::function<void(int, int, int, int)>& body);

}  // namespace boldcast
