// The parallel loops on TBB (the desktop build): its work-stealing scheduler and
// the same ranges the loops used before they went through parallel.h.
#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include "boldcast/parallel.h"

namespace boldcast {

void parallelChunks(int64_t begin, int64_t end, int64_t grain, const std::function<void(int64_t, int64_t)>& body) {
    if (begin >= end) return;
    tbb::parallel_for(tbb::blocked_range<int64_t>(begin, end, static_cast<size_t>(grain < 1 ? 1 : grain)),
                      [&](const tbb::blocked_range<int64_t>& r) { body(r.begin(), r.end()); });
}

void parallelTiles(int rowBegin, int rowEnd, int rowGrain, int colBegin, int colEnd, int colGrain,
                   const std::function<void(int, int, int, int)>& body) {
    if (rowBegin >= rowEnd || colBegin >= colEnd) return;
    tbb::parallel_for(tbb::blocked_range2d<int>(rowBegin, rowEnd, static_cast<size_t>(rowGrain), colBegin, colEnd,
                                                static_cast<size_t>(colGrain)),
                      [&](const tbb::blocked_range2d<int>& t) {
                          body(t.rows().begin(), t.rows().end(), t.cols().begin(), t.cols().end());
                      });
}

}  // namespace boldcast
