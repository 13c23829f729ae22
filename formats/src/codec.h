// Block compression for .bcv sections (lz4 for the fastest decode on weak
// devices, zstd for the smallest files). Deterministic for a given input.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/bcv_layout.h"

namespace boldcast {

const char* codecName(bcv::Codec c);                        // "none", "lz4", "zstd"
bcv::Codec codecFromName(const std::string& name);          // throws on an unknown name
std::vector<uint8_t> compressBlock(bcv::Codec c, const uint8_t* data, size_t size, int level);
// Decodes exactly rawSize bytes into out; throws FormatError naming `what` on any mismatch.
void decompressBlock(bcv::Codec c, const uint8_t* data, size_t size, uint8_t* out, size_t rawSize,
                     const std::string& file, const std::string& what);

}  // namespace boldcast
