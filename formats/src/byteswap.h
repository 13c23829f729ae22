// Byte order helpers shared by the reader, the writer and value access.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "boldcast/nifti.h"

namespace boldcast {

inline ByteOrder nativeByteOrder() {
    const uint16_t probe = 1;
    uint8_t first;
    std::memcpy(&first, &probe, 1);
    return first == 1 ? ByteOrder::Little : ByteOrder::Big;
}

// Reverses each `width`-byte unit of [data, data + count*width) in place.
inline void swapUnits(uint8_t* data, size_t count, int width) {
    switch (width) {
        case 2:
            for (size_t i = 0; i < count; ++i) {
                uint16_t v;
                std::memcpy(&v, data + 2 * i, 2);
                v = __builtin_bswap16(v);
                std::memcpy(data + 2 * i, &v, 2);
            }
            break;
        case 4:
            for (size_t i = 0; i < count; ++i) {
                uint32_t v;
                std::memcpy(&v, data + 4 * i, 4);
                v = __builtin_bswap32(v);
                std::memcpy(data + 4 * i, &v, 4);
            }
            break;
        case 8:
            for (size_t i = 0; i < count; ++i) {
                uint64_t v;
                std::memcpy(&v, data + 8 * i, 8);
                v = __builtin_bswap64(v);
                std::memcpy(data + 8 * i, &v, 8);
            }
            break;
        default: break;  // single bytes need no swapping
    }
}

}  // namespace boldcast
