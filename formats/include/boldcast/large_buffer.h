// Sizing big voxel buffers so the kernel backs them with 2 MiB pages when it can.
// On the VMs and thin clients we target a 4 KiB page fault costs ~10 µs, so
// first-touching a 200 MB buffer page by page costs half a second; with the
// MADV_HUGEPAGE hint (what numpy does for large arrays) it costs a few ms.
#pragma once

#include <sys/mman.h>

#include <cstdint>
#include <vector>

namespace boldcast {

template <class T, class A>
void resizeLarge(std::vector<T, A>& v, size_t n) {
    constexpr size_t kHuge = size_t(2) << 20;
    if (n * sizeof(T) >= 4 * kHuge && v.capacity() < n) {
        v.reserve(n);
        const auto begin = reinterpret_cast<uintptr_t>(v.data());
        const uintptr_t lo = (begin + kHuge - 1) & ~(kHuge - 1);
        const uintptr_t hi = (begin + n * sizeof(T)) & ~(kHuge - 1);
        if (hi > lo) ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint: failure is harmless
    }
    v.resize(n);
}

}  // namespace boldcast
