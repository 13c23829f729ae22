#include "codec.h"

#include <lz4.h>
#include <lz4hc.h>
#include <zstd.h>

#include <climits>
#include <cstring>

#include "boldcast/error.h"

namespace boldcast {

const char* codecName(bcv::Codec c) {
    switch (c) {
        case bcv::Codec::None: return "none";
        case bcv::Codec::Lz4: return "lz4";
        case bcv::Codec::Zstd: return "zstd";
    }
    return "unknown";
}

bcv::Codec codecFromName(const std::string& name) {
    if (name == "none") return bcv::Codec::None;
    if (name == "lz4") return bcv::Codec::Lz4;
    if (name == "zstd") return bcv::Codec::Zstd;
    throw Error("unknown compression '" + name + "' (expected none, lz4 or zstd)");
}

std::vector<uint8_t> compressBlock(bcv::Codec c, const uint8_t* data, size_t size, int level) {
    std::vector<uint8_t> out;
    switch (c) {
        case bcv::Codec::None: out.assign(data, data + size); break;
        case bcv::Codec::Lz4: {
            if (size > static_cast<size_t>(LZ4_MAX_INPUT_SIZE)) throw Error("lz4: block of " + toString(size) + " bytes is too large");
            out.resize(static_cast<size_t>(LZ4_compressBound(static_cast<int>(size))));
            // HC at the given level: slower to write, same fast decode.
            const int n = LZ4_compress_HC(reinterpret_cast<const char*>(data), reinterpret_cast<char*>(out.data()),
                                          static_cast<int>(size), static_cast<int>(out.size()), level);
            if (n <= 0) throw Error("lz4: compression failed");
            out.resize(static_cast<size_t>(n));
            break;
        }
        case bcv::Codec::Zstd: {
            out.resize(ZSTD_compressBound(size));
            const size_t n = ZSTD_compress(out.data(), out.size(), data, size, level);
            if (ZSTD_isError(n)) throw Error(std::string("zstd: ") + ZSTD_getErrorName(n));
            out.resize(n);
            break;
        }
    }
    return out;
}

void decompressBlock(bcv::Codec c, const uint8_t* data, size_t size, uint8_t* out, size_t rawSize,
                     const std::string& file, const std::string& what) {
    switch (c) {
        case bcv::Codec::None:
            if (size != rawSize)
                throw FormatError(file, what, toString(size), "stored size differs from raw size " + toString(rawSize));
            std::memcpy(out, data, size);
            return;
        case bcv::Codec::Lz4: {
            if (size > INT_MAX || rawSize > INT_MAX) throw FormatError(file, what, toString(rawSize), "lz4 block too large");
            const int n = LZ4_decompress_safe(reinterpret_cast<const char*>(data), reinterpret_cast<char*>(out),
                                              static_cast<int>(size), static_cast<int>(rawSize));
            if (n < 0 || static_cast<size_t>(n) != rawSize)
                throw FormatError(file, what, "", "lz4 data is corrupt (decoded " + toString(n) + " of " + toString(rawSize) + " bytes)");
            return;
        }
        case bcv::Codec::Zstd: {
            const size_t n = ZSTD_decompress(out, rawSize, data, size);
            if (ZSTD_isError(n)) throw FormatError(file, what, "", std::string("zstd data is corrupt: ") + ZSTD_getErrorName(n));
            if (n != rawSize) throw FormatError(file, what, "", "zstd decoded " + toString(n) + " of " + toString(rawSize) + " bytes");
            return;
        }
    }
    throw FormatError(file, what, toString(static_cast<uint32_t>(c)), "unknown codec");
}

}  // namespace boldcast
